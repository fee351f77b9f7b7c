"""What the suite's PettingZoo parallel envs share: seeding, checks, rendering, AEC view."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils import BaseWrapper, parallel_to_aec, wrappers

from soc_envs.core.rng import BatchUniforms
from soc_envs.envs._checks import check_action, check_joint_action, check_render_mode, check_seed
from soc_envs.render import FrameRendering

RENDER_MODES = ["human", "rgb_array", "ansi"]


class SoCParallelEnv(FrameRendering, ParallelEnv):
    """Base of the suite's parallel envs (one game, B = 1, on a batched core).

    Subclasses set ``possible_agents`` and implement ``_core_reset``, ``_core_step``,
    ``_rgb`` and ``_ansi``. This class owns the random streams: ``np_random`` (the
    game's, seeded by ``reset(seed=...)`` as in PettingZoo) and a child stream for the
    aggregator's ties and exploration, so the aggregator never shifts the game's draws.
    """

    metadata: dict[str, Any] = {"render_modes": RENDER_MODES, "is_parallelizable": True, "render_fps": 10}

    def __init__(self, render_mode: str | None = None) -> None:
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.agents: list[str] = []
        self.np_random: np.random.Generator | None = None
        self.np_random_seed: int | None = None
        self._uniforms: BatchUniforms | None = None
        self._aggregator_uniforms: BatchUniforms | None = None
        self._has_reset = False
        self._window = None

    # -- spaces ----------------------------------------------------------------------------
    def observation_space(self, agent: str) -> spaces.Space:
        """The observation space of ``agent`` (any possible agent); the same object on every call."""
        return self._cached_space("_observation_spaces_cache", self._make_observation_space, agent)

    def action_space(self, agent: str) -> spaces.Space:
        """The action space of ``agent`` (any possible agent); the same object on every call."""
        return self._cached_space("_action_spaces_cache", self._make_action_space, agent)

    def _cached_space(self, name: str, make: Any, agent: str) -> spaces.Space:
        # cached per instance (a functools.cache on the method would keep every env alive),
        # and always the same object, so that seeding a space sticks
        cache = self.__dict__.get(name)
        if cache is not None:
            space = cache.get(agent) if isinstance(agent, str) else None
            if space is not None:  # only a validated agent is ever cached
                return space
        validate_agent(self, agent)
        cache = self.__dict__.setdefault(name, {})
        if agent not in cache:
            cache[agent] = make(agent)
        return cache[agent]

    def _make_observation_space(self, agent: str) -> spaces.Space:
        raise NotImplementedError

    def _make_action_space(self, agent: str) -> spaces.Space:
        raise NotImplementedError

    def dependency_graph(self) -> Any:
        """The :class:`soc_envs.dependency.DependencyGraph` of this env's decomposition."""
        raise NotImplementedError

    # -- seeding and the episode loop -------------------------------------------------
    def _seed(self, seed: int | None) -> None:
        self.np_random, self.np_random_seed = seeding.np_random(check_seed(seed))
        self._uniforms = BatchUniforms([self.np_random])
        self._aggregator_uniforms = BatchUniforms(self.np_random.spawn(1))

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode; ``seed`` re-seeds every random stream, ``None`` continues them.

        ``options`` (None or a dict) is accepted for API compatibility; no option is used.
        """
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        if seed is not None or self._uniforms is None:
            self._seed(seed)
        self._has_reset = True
        observations, infos = self._core_reset()
        if self.render_mode == "human":
            self.render()
        return observations, infos

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        """Advance one step; bad input raises before anything changes (see module docs)."""
        if not self._has_reset:
            raise ValueError("step() called before reset(); call reset() first")
        if not self.agents:
            raise ValueError("step() called after the episode ended; call reset() to start a new one")
        result = self._core_step(self._check_actions(actions))
        if self.render_mode == "human":
            self.render()
        return result

    # -- hooks ---------------------------------------------------------------------------
    def _check_actions(self, actions: object) -> Any:
        """Validate a joint action, raising before any change; returns what ``_core_step`` takes.

        The default is :func:`check_joint_action`'s dict of canonical actions; a subclass
        may return a faster form, provided every bad input still raises the same error.
        """
        return check_joint_action(actions, self.agents, self.possible_agents, self.action_space)

    def _core_reset(self) -> tuple[dict, dict]:
        raise NotImplementedError

    def _core_step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        raise NotImplementedError

    def _window_title(self) -> str:
        return self.metadata["name"]


class CheckedAEC(BaseWrapper):
    """Outermost AEC wrapper: the same clear errors as the parallel env, before any change.

    PettingZoo's own wrappers (kept underneath) assert, and ``parallel_to_aec`` drops the
    pending action before asserting; this wrapper raises ``ValueError`` / ``TypeError``
    first, so a rejected call leaves the env exactly as it was.
    """

    def __init__(self, env: AECEnv) -> None:
        super().__init__(env)
        self._has_reset = False

    def reset(self, seed: int | None = None, options: dict | None = None) -> None:
        """Reset the wrapped env."""
        self.env.reset(seed=seed, options=options)
        self._has_reset = True

    def step(self, action: Any) -> None:
        """Check ``action`` for the selected agent, then step."""
        if not self._has_reset:
            raise ValueError("step() called before reset(); call reset() first")
        if not self.env.agents:
            raise ValueError("step() called after the episode ended; call reset() to start a new one")
        agent = self.env.agent_selection
        if self.env.terminations[agent] or self.env.truncations[agent]:
            if action is not None:
                raise ValueError(f"agent {agent!r} is done; its only legal action is None, got {action!r}")
        else:
            if action is None:
                raise ValueError(f"missing action for live agent {agent!r}")
            action = check_action(agent, self.env.action_space(agent), action)
        self.env.step(action)

    def observe(self, agent: str) -> Any:
        """The observation of ``agent``; ValueError for an unknown agent."""
        validate_agent(self.unwrapped, agent)
        return self.env.observe(agent)

    def __str__(self) -> str:
        return str(self.env)


def to_aec(parallel: SoCParallelEnv, checked: bool = True) -> AECEnv:
    """The AEC view of ``parallel``; with PettingZoo's standard wrappers when ``checked``."""
    aec = parallel_to_aec(parallel)
    if not checked:
        return aec
    return CheckedAEC(wrappers.OrderEnforcingWrapper(wrappers.AssertOutOfBoundsWrapper(aec)))


def validate_agent(env: ParallelEnv, agent: str) -> None:
    """ValueError unless ``agent`` is one of ``env.possible_agents`` (for the space methods)."""
    if agent not in env._agent_index:  # noqa: SLF001 - subclasses build this dict
        raise ValueError(f"unknown agent {agent!r}; possible agents: {env.possible_agents[:3]} ...")

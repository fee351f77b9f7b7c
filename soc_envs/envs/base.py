"""What the suite's PettingZoo parallel envs share: seeding, checks, state, rendering, AEC view."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils import BaseWrapper, parallel_to_aec, wrappers

from soc_envs.core._validate import check_int
from soc_envs.core.rng import BatchUniforms
from soc_envs.envs import _state
from soc_envs.envs._checks import check_action, check_joint_action, check_render_mode, check_seed
from soc_envs.render import FrameRendering

RENDER_MODES = ["human", "rgb_array", "ansi"]
_STATE_KEYS = ("identity", "has_reset", "np_random_seed", "agents", "uniforms", "aggregator_uniforms", "core", "spaces")
_SPACE_KINDS = ("action", "observation")


class SoCParallelEnv(FrameRendering, ParallelEnv):
    """Base of the suite's parallel envs (one game, B = 1, on a batched core).

    Subclasses set ``possible_agents`` and ``config`` (the game's frozen config dataclass,
    with a ``max_steps`` field) and implement ``_core_reset``, ``_core_step``, ``_rgb`` and
    ``_ansi``. This class owns the random streams: ``np_random`` (the game's, seeded by
    ``reset(seed=...)`` as in PettingZoo) and a child stream for the aggregator's ties and
    exploration, so the aggregator never shifts the game's draws.

    **State** (for checkpoints): :meth:`state_dict` returns everything that decides the
    env's future as plain data, and :meth:`load_state_dict` puts it back in place, so a
    restored env continues bit for bit like the original (observations, rewards, infos),
    mid-episode, after the episode ended, or before the first reset. Subclasses implement
    ``_state_identity``, ``_core_state``, ``_core_from_state`` and ``_set_core``.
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

    @property
    def max_cycles(self) -> int | None:
        """Truncation in steps (None: none), the config's ``max_steps``; settable, as ``parallel_api_test`` does."""
        return self.config.max_steps

    @max_cycles.setter
    def max_cycles(self, value: int | None) -> None:
        checked = None if value is None else check_int("max_cycles", value, minimum=1)  # named as the user named it
        self.config = dataclasses.replace(self.config, max_steps=checked)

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

    # -- state ----------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything that decides the env's future, as plain data (a new dict of copies).

        Keys: ``identity`` (the env's name, config fields and options: what a state must
        match to be loaded), ``has_reset``, ``np_random_seed``, ``agents`` (the live agents),
        ``uniforms`` and ``aggregator_uniforms`` (the game's and the aggregator's random
        streams, :meth:`BatchUniforms.state_dict`; None before the first reset), ``core``
        (the game's state arrays and the env's episode bookkeeping; None before the first
        reset) and ``spaces`` (the states of the spaces' own generators, which only
        ``space.sample()`` uses, for the spaces that have one). Generators appear as their
        bit generator's state (a dict of ints). The aggregator's settings are part of
        ``identity``: it holds no state of its own.
        """
        return {
            "identity": self._state_identity(),
            "has_reset": self._has_reset,
            "np_random_seed": self.np_random_seed,
            "agents": list(self.agents),
            "uniforms": _state.uniforms_state(self._uniforms),
            "aggregator_uniforms": _state.uniforms_state(self._aggregator_uniforms),
            "core": self._core_state() if self._has_reset else None,
            "spaces": {kind: _state.space_rngs(self._space_cache(kind)) for kind in _SPACE_KINDS},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned, in place (``np_random`` stays the same object).

        Raises:
            ValueError: ``state`` is not a state of an env of this class, config and options,
                or a piece of it does not fit; nothing has changed then.
        """
        _state.check_state(state, self._state_identity(), _STATE_KEYS)
        has_reset = state["has_reset"]
        if type(has_reset) is not bool:
            raise ValueError(f"has_reset must be a bool, got {has_reset!r}")
        uniforms = _state.uniforms_from_state(state["uniforms"])
        aggregator_uniforms = _state.uniforms_from_state(state["aggregator_uniforms"])
        if (uniforms is not None, aggregator_uniforms is not None, state["core"] is not None) != (has_reset,) * 3:
            raise ValueError("an env state has random streams and a core state exactly when it has been reset")
        agents = _state.check_agent_list(state["agents"], self._agent_index, "agents")
        seed = state["np_random_seed"]
        if seed is not None and type(seed) is not int:
            raise ValueError(f"np_random_seed must be an int or None, got {seed!r}")
        core = self._core_from_state(state["core"]) if has_reset else None
        rngs = state["spaces"]
        if not isinstance(rngs, dict) or sorted(rngs) != sorted(_SPACE_KINDS):
            raise ValueError(f"spaces must be a dict with keys {_SPACE_KINDS}")
        space_rngs = {kind: _state.space_rngs_from_state(rngs[kind], self._agent_index) for kind in _SPACE_KINDS}
        # everything is checked: from here on nothing raises
        self._uniforms = _state.adopt_uniforms(self._uniforms, uniforms)
        self._aggregator_uniforms = _state.adopt_uniforms(self._aggregator_uniforms, aggregator_uniforms)
        self.np_random = None if self._uniforms is None else self._uniforms.generators[0]
        self.np_random_seed = seed
        self._has_reset = has_reset
        self.agents = agents
        self._set_core(core)
        for kind, generators in space_rngs.items():
            space_of = self.action_space if kind == "action" else self.observation_space
            for agent in generators:
                space_of(agent)  # built and cached, so that it can take its generator
            _state.load_space_rngs(self._space_cache(kind), generators)

    def _space_cache(self, kind: str) -> dict[str, spaces.Space]:
        return self.__dict__.get(f"_{kind}_spaces_cache", {})

    def _state_identity(self) -> dict[str, Any]:
        """What a state must match to be loaded: see :func:`soc_envs.envs._state.identity`."""
        raise NotImplementedError

    def _core_state(self) -> dict[str, Any]:
        """The game's state and the env's episode bookkeeping as plain data (copies); after a reset only."""
        raise NotImplementedError

    def _core_from_state(self, core: object) -> Any:
        """What :meth:`_set_core` takes, built from ``_core_state()``'s data; ValueError if it does not fit."""
        raise NotImplementedError

    def _set_core(self, core: Any) -> None:
        """Install ``_core_from_state``'s result (None: the env as before its first reset)."""
        raise NotImplementedError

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


class ArrayCoreEnv(SoCParallelEnv):
    """A :class:`SoCParallelEnv` whose core is one game state of its batched core (B = 1), ``self._state``.

    The state hooks come from here: the state dict's core part is the arrays of
    ``_state`` (:func:`soc_envs.envs._state.arrays_of`). Subclasses set ``_state = None``
    (no game before the first reset) and implement :meth:`_reset_game` besides the other
    hooks of :class:`SoCParallelEnv`.
    """

    _state: Any

    @property
    def state_arrays(self) -> Any:
        """The core state (B = 1); a copy."""
        if self._state is None:
            raise ValueError("no state before reset()")
        return self._state.copy()

    def _reset_game(self, uniforms: BatchUniforms) -> Any:
        """The game's state at reset under ``self.config``, drawn from ``uniforms`` (B = 1)."""
        raise NotImplementedError

    def _core_state(self) -> dict[str, Any]:
        return _state.arrays_of(self._state)

    def _core_from_state(self, core: object) -> Any:
        # a reset from throwaway streams is the template of the arrays' fields, shapes and dtypes
        return _state.arrays_into(self._reset_game(_state.scratch_uniforms()), core)

    def _set_core(self, core: Any) -> None:
        self._state = core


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

"""Catch's SoC model as a PettingZoo parallel env (documentation: :mod:`soc_envs.catch_v0`)."""

from __future__ import annotations

import dataclasses
import numbers
from typing import Any

import numpy as np
from gymnasium import spaces

from soc_envs import render
from soc_envs.aggregators import PARTIAL, Aggregator, Projection, make_aggregator
from soc_envs.core import catch_soc
from soc_envs.core._validate import check_int
from soc_envs.core.catch import NUM_ACTIONS, CatchConfig
from soc_envs.dependency import FLAT, AgentSpec, Decomposition, DependencyGraph
from soc_envs.envs import _state
from soc_envs.envs.base import SoCParallelEnv

HIGH_AGENT, LOW_AGENT = "high_0", "low_0"
NO_ACTION = -1
"""``flat_action`` of the reset infos: no action has been taken yet."""


class _Unset:
    """The default of a Catch keyword: not given, so :class:`CatchConfig`'s own default applies."""

    def __repr__(self) -> str:
        return "<CatchConfig default>"


UNSET: Any = _Unset()
"""Marks a Catch keyword as not given (see :func:`catch_config`)."""
CATCH_FIELDS = tuple(f.name for f in dataclasses.fields(CatchConfig))
"""The parameters of Catch: the fields of :class:`CatchConfig`."""


def catch_config(config: CatchConfig | None = None, **params: Any) -> CatchConfig:
    """``config`` itself, or the :class:`CatchConfig` of the given ``params``; never both.

    Args:
        config: a whole config, or None.
        **params: fields of :class:`CatchConfig` (:data:`CATCH_FIELDS`); a value
            :data:`UNSET` counts as not given (CatchConfig's default applies).

    Raises:
        ValueError: ``config`` and a parameter are both given.
        TypeError: ``config`` is not a CatchConfig, or a parameter is not a Catch field.
    """
    given = {name: value for name, value in params.items() if value is not UNSET}
    unknown = sorted(set(given) - set(CATCH_FIELDS))
    if unknown:
        raise TypeError(f"unknown Catch parameter(s) {unknown}; Catch takes {list(CATCH_FIELDS)}")
    if config is None:
        return CatchConfig(**given)
    if not isinstance(config, CatchConfig):
        raise TypeError(f"config must be a CatchConfig, got {type(config).__name__}")
    if given:
        raise ValueError(f"give either config= or the Catch parameters {sorted(given)}, not both")
    return config


class CatchEnv(SoCParallelEnv):
    """Catch with a high agent (messages) and a low agent (paddle), B = 1 on the batched core.

    Args:
        size, asi, comm_reward, comm_penalty, bbox, high_gamma, low_gamma: see
            :class:`soc_envs.core.catch.CatchConfig` (not given: its defaults).
        max_cycles: truncate after this many steps (None, the default: the episode's
            natural N - 1); the config's ``max_steps``.
        aggregator: how the low agent's output becomes the flat action (default
            ``"projection"``: its action passes through). A vote or preference
            aggregator changes the low agent's action space accordingly.
        render_mode: None, "human", "rgb_array" or "ansi".
        config: a whole :class:`~soc_envs.core.catch.CatchConfig` instead of the keywords
            above (``ValueError`` if both are given).

    State: ``state_dict()`` / ``load_state_dict(state)`` (see
    :class:`~soc_envs.envs.base.SoCParallelEnv`); the core part is the one-env state
    ``(ball_x, ball_y, paddle_x, t, message, interval_return, interval_length)`` as a list.
    """

    metadata = {**SoCParallelEnv.metadata, "name": "catch_v0", "render_fps": 15}

    def __init__(
        self,
        size: int = UNSET,
        asi: int = UNSET,
        comm_reward: float = UNSET,
        comm_penalty: float | None = UNSET,
        bbox: int | None = UNSET,
        high_gamma: float = UNSET,
        low_gamma: float = UNSET,
        max_cycles: int | None = UNSET,
        aggregator: str | Aggregator | None = None,
        render_mode: str | None = None,
        config: CatchConfig | None = None,
    ) -> None:
        super().__init__(render_mode)
        if max_cycles is not UNSET and max_cycles is not None:
            max_cycles = check_int("max_cycles", max_cycles, minimum=1)  # named as the user named it
        self.config = catch_config(
            config,
            size=size,
            max_steps=max_cycles,
            asi=asi,
            comm_reward=comm_reward,
            comm_penalty=comm_penalty,
            bbox=bbox,
            high_gamma=high_gamma,
            low_gamma=low_gamma,
        )
        self.aggregator = Projection() if aggregator is None else make_aggregator(aggregator)
        if self.aggregator.input_kind == PARTIAL and not isinstance(self.aggregator, Projection):
            raise ValueError(f"Catch has one acting agent; {self.aggregator!r} does not apply (use projection)")
        self.possible_agents = [HIGH_AGENT, LOW_AGENT]
        self._agent_index = {a: i for i, a in enumerate(self.possible_agents)}
        self.metadata = {
            **self.metadata,
            "discounts": {HIGH_AGENT: self.config.high_gamma, LOW_AGENT: self.config.low_gamma},
            "asi": self.config.asi,
            "num_flat_actions": NUM_ACTIONS,
        }
        self._one: catch_soc.StateOne | None = None
        self._tables: catch_soc.StepTables | None = None
        self._tables_config: CatchConfig | None = None
        # int actions for low_0 (projection or a vote): step() can take its quick check
        self._int_low_actions = isinstance(self.action_space(LOW_AGENT), spaces.Discrete)
        self._num_messages = self.config.num_messages
        self._low_width = self.config.bbox**2 + self._num_messages
        self._screen_bytes = self.config.size**2
        self._screen_shape = (1, self.config.size, self.config.size)
        n = self.config.size
        self.state_space = spaces.Box(0, 1, shape=(1, n, n), dtype=np.uint8)

    def _make_observation_space(self, agent: str) -> spaces.Box:
        """high_0: uint8[1, N, N] screen; low_0: uint8[bbox * bbox + messages] box + one-hot."""
        if agent == HIGH_AGENT:
            n = self.config.size
            return spaces.Box(0, 1, shape=(1, n, n), dtype=np.uint8)
        return spaces.Box(0, 1, shape=(self.config.bbox**2 + self.config.num_messages,), dtype=np.uint8)

    def _make_action_space(self, agent: str) -> spaces.Space:
        """high_0: Discrete(3) messages (4 with the silent one); low_0: the aggregator's input."""
        if agent == HIGH_AGENT:
            return spaces.Discrete(self.config.num_messages)
        if isinstance(self.aggregator, Projection):
            return spaces.Discrete(NUM_ACTIONS)
        return self.aggregator.agent_action_space(NUM_ACTIONS)

    def dependency_graph(self) -> DependencyGraph:
        """Cyclic: the low agent sees the high agent's message, the high agent sees the paddle the low agent moves."""
        return decomposition_spec().graph()

    def state(self) -> np.ndarray:
        """uint8[1, N, N]: the global state, the whole screen (what ``high_0`` sees)."""
        if self._one is None:
            raise ValueError("state() called before reset()")
        return self._observations()[HIGH_AGENT]

    @property
    def state_arrays(self) -> catch_soc.CatchSoCState:
        """The core state (B = 1); a copy, so it can be stored."""
        if self._one is None:
            raise ValueError("no state before reset()")
        return catch_soc.state_of([self._one])

    # The env runs the core's one-env path (catch_soc.step_one on Python numbers, tested
    # equal to the batched step at B = 1) and builds fresh observation arrays each step:
    # a user may keep what step() returned, and at B = 1 a zeroed array and a few byte
    # writes cost less than updating a buffer in place and copying it out.
    def _observations(self) -> dict[str, np.ndarray]:
        screen_ball, screen_paddle, box_ball, box_paddle, message = catch_soc.pixels_one(self.config, self._one)
        screen = np.zeros(self._screen_bytes, dtype=np.uint8)
        screen[screen_ball] = 1
        screen[screen_paddle] = 1
        low = np.zeros(self._low_width, dtype=np.uint8)
        low[box_ball] = 1
        low[box_paddle] = 1
        low[message] = 1
        return {HIGH_AGENT: screen.reshape(self._screen_shape), LOW_AGENT: low}

    def _core_reset(self) -> tuple[dict, dict]:
        self._one = catch_soc.reset_one(self.config, self._uniforms)
        self.agents = list(self.possible_agents)
        # the step infos' keys with neutral values (no action yet: flat_action -1), so that
        # wrappers that read the info spec off the reset (TorchRL's PettingZooWrapper) see every key
        message = self.config.initial_message
        infos = {
            HIGH_AGENT: {
                "flat_action": NO_ACTION,
                "flat_reward": 0.0,
                "decision_step": True,
                "interval_end": False,
                "interval_reward": 0.0,
                "interval_length": 0,
            },
            LOW_AGENT: {"flat_action": NO_ACTION, "flat_reward": 0.0, "message": message},
        }
        return self._observations(), infos

    def _check_actions(self, actions: object) -> tuple[int, int | np.ndarray]:
        """(high action, low action), checked; bad input raises before any change."""
        # The usual call (both agents, plain int actions in range) is checked here in a few
        # comparisons; anything else takes the base class's full check, which gives the
        # same canonical actions for these inputs and raises its errors for the others.
        if type(actions) is dict and len(actions) == 2 and self._int_low_actions:
            high, low = actions.get(HIGH_AGENT), actions.get(LOW_AGENT)
            if type(high) is int and type(low) is int and 0 <= high < self._num_messages and 0 <= low < 3:
                return high, low
        checked = super()._check_actions(actions)
        return checked[HIGH_AGENT], checked[LOW_AGENT]

    def _core_step(self, actions: tuple[int, int | np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        high_action, low_action = actions
        config = self.config
        if self._tables_config is not config:  # max_cycles= replaces the config
            self._tables, self._tables_config = catch_soc.step_tables(config), config
        aggregator = self.aggregator
        if type(aggregator) is Projection and aggregator.index == 0 and aggregator.epsilon == 0.0:
            flat = low_action  # what the aggregator returns, without its arrays (it draws nothing)
        else:
            low = np.asarray(low_action)[None, None]  # [B=1, n=1(, A)]
            flat = int(aggregator(low, np.ones((1, 1), dtype=bool), NUM_ACTIONS, self._aggregator_uniforms)[0])
        state, high_reward, low_reward, flat_reward, terminated, truncated, interval_end = catch_soc.step_one(
            config, self._tables, self._one, high_action, flat
        )
        self._one = state
        _, _, _, t, message, interval_return, interval_length = state  # the StateOne fields
        done = terminated or truncated
        infos = {
            HIGH_AGENT: {
                "flat_action": flat,
                "flat_reward": flat_reward,
                "decision_step": t % config.asi == 0 and not done,
                "interval_end": interval_end,
                "interval_reward": interval_return,
                "interval_length": interval_length,
            },
            LOW_AGENT: {"flat_action": flat, "flat_reward": flat_reward, "message": message},
        }
        # both agents act at every step of an episode: the dicts are keyed by both
        result = (
            self._observations(),
            {HIGH_AGENT: high_reward, LOW_AGENT: low_reward},
            {HIGH_AGENT: terminated, LOW_AGENT: terminated},
            {HIGH_AGENT: truncated, LOW_AGENT: truncated},
            infos,
        )
        if done:
            self.agents = []
        return result

    # -- state ---------------------------------------------------------------------------
    def _state_identity(self) -> dict:
        return _state.identity(self.metadata["name"], self.config, self.aggregator)

    def _core_state(self) -> dict:
        return {"one": list(self._one)}

    def _core_from_state(self, core: object) -> catch_soc.StateOne:
        one = core.get("one") if isinstance(core, dict) else None
        if not isinstance(one, list) or len(one) != 7:
            raise ValueError(f"Catch core state must be {{'one': [7 numbers]}}, got {core!r:.80}")
        ints = [one[i] for i in (0, 1, 2, 3, 4, 6)]
        if not all(isinstance(v, numbers.Integral) and not isinstance(v, bool) for v in ints):
            raise ValueError(f"Catch core state: positions, t, message and interval length must be ints, got {one}")
        if not isinstance(one[5], numbers.Real) or isinstance(one[5], bool):
            raise ValueError(f"Catch core state: interval_return must be a number, got {one[5]!r}")
        ball_x, ball_y, paddle_x, t, message, length = map(int, ints)
        return (ball_x, ball_y, paddle_x, t, message, float(one[5]), length)

    def _set_core(self, core: catch_soc.StateOne | None) -> None:
        self._one = core

    def _rgb(self) -> np.ndarray:
        message = self._one[4]  # StateOne: (ball_x, ball_y, paddle_x, t, message, ...)
        return render.catch_rgb(self.config, self.state_arrays.game, message)

    def _ansi(self) -> str:
        return render.catch_ansi(self.config, self.state_arrays.game)


def decomposition_spec() -> Decomposition:
    """Catch's SoC model declared as data (paper, "Catch").

    The high agent sees the screen (ball and paddle) and chooses messages; the low agent
    sees the box (ball and paddle) and the message, and chooses the flat action, which
    moves the paddle. Its reward depends on the message (the communication bonus).
    """
    agents = (
        AgentSpec(HIGH_AGENT, {"ball", "paddle_x"}, {"ball", "paddle_x", "message"}, {"message"}),
        AgentSpec(LOW_AGENT, {"ball", "paddle_x", "message"}, {"ball", "paddle_x", "message"}, {FLAT}),
    )
    return Decomposition("catch", agents, {"message": {"message"}, FLAT: {"paddle_x"}})

"""Pac-Boy's SoC model as a PettingZoo parallel env (documentation: :mod:`soc_envs.pac_boy_v0`)."""

from __future__ import annotations

import dataclasses

import numpy as np
from gymnasium import spaces

from soc_envs import render
from soc_envs.aggregators import (
    PREFERENCES,
    VOTE,
    Aggregator,
    MajorityVote,
    Projection,
    SumQ,
    argmax_one,
    explore_one,
    make_aggregator,
)
from soc_envs.core import pac_boy, pac_boy_soc
from soc_envs.core import pac_boy_maze as maze
from soc_envs.core._validate import check_choice, check_int
from soc_envs.core.pac_boy import PacBoyConfig
from soc_envs.dependency import FLAT, AgentSpec, Decomposition, DependencyGraph
from soc_envs.envs import _state
from soc_envs.envs._checks import check_joint_action
from soc_envs.envs.base import SoCParallelEnv

FRUIT_AGENTS = [f"fruit_{i}" for i in range(maze.NUM_FRUITS)]
GHOST_AGENTS = [f"ghost_{j}" for j in range(maze.NUM_GHOSTS)]
_VOTE_TYPES = frozenset({np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16, np.uint32})
"""numpy integer scalars a vote may be besides int: each converts to int64 exactly."""
OBS_TYPES = ("index", "one_hot")
ACTION_TYPES = ("vote", "q_values")


class PacBoyEnv(SoCParallelEnv):
    """Pac-Boy with one agent per fruit cell and one per ghost, B = 1 on the batched core.

    Args:
        obs_type: "index" (Discrete / MultiDiscrete local states) or "one_hot".
        action_type: "vote" (Discrete(4) flat actions) or "q_values" (Box(4)
            preferences); None: "vote", or what ``aggregator`` takes.
        aggregator: name or instance; default majority vote for votes, sum for Q-values.
        fruit_probability, fruit_reward, ghost_reward: see
            :class:`soc_envs.core.pac_boy.PacBoyConfig`.
        max_cycles: truncation in steps (default 300, the paper's).
        render_mode: None, "human", "rgb_array" or "ansi".

    State: ``state_dict()`` / ``load_state_dict(state)`` (see
    :class:`~soc_envs.envs.base.SoCParallelEnv`); the core part is the game's arrays
    (:class:`~soc_envs.core.pac_boy.PacBoyState`) and the live agents.
    """

    metadata = {**SoCParallelEnv.metadata, "name": "pac_boy_v0", "render_fps": 8}

    def __init__(
        self,
        obs_type: str = "index",
        action_type: str | None = None,
        aggregator: str | Aggregator | None = None,
        fruit_probability: float = 0.5,
        fruit_reward: float = 1.0,
        ghost_reward: float = -10.0,
        max_cycles: int = 300,
        render_mode: str | None = None,
    ) -> None:
        super().__init__(render_mode)
        self.obs_type = check_choice("obs_type", obs_type, OBS_TYPES)
        self.aggregator = resolve_aggregator(action_type, aggregator)
        self.action_type = "vote" if self.aggregator.input_kind != PREFERENCES else "q_values"
        self.config = PacBoyConfig(
            fruit_probability=fruit_probability,
            max_steps=check_int("max_cycles", max_cycles, minimum=1),
            fruit_reward=fruit_reward,
            ghost_reward=ghost_reward,
        )
        self.possible_agents = FRUIT_AGENTS + GHOST_AGENTS
        self._agent_index = {a: i for i, a in enumerate(self.possible_agents)}
        self.metadata = {**self.metadata, "num_flat_actions": maze.NUM_ACTIONS}
        self._state: pac_boy.PacBoyState | None = None
        self._live: list[str] = []  # the live agents as the state says (``agents`` is a copy for users)
        self._fast_spaces: bool | None = None  # every agent's space is the aggregator's plain one
        self.state_space = spaces.Box(0, 1, shape=(4, maze.HEIGHT, maze.WIDTH), dtype=np.uint8)

    @property
    def max_cycles(self) -> int:
        """Truncation in steps; settable, as ``parallel_api_test`` does."""
        return self.config.max_steps

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        self.config = dataclasses.replace(self.config, max_steps=check_int("max_cycles", value, minimum=1))

    def _make_observation_space(self, agent: str) -> spaces.Space:
        """Fruit agents: Pac-Boy's cell; ghost agents: (Pac-Boy cell, ghost cell)."""
        is_ghost = self._agent_index[agent] >= pac_boy_soc.FIRST_GHOST
        if self.obs_type == "index":
            if is_ghost:
                return spaces.MultiDiscrete([maze.NUM_CELLS, maze.NUM_CELLS])
            return spaces.Discrete(maze.NUM_CELLS)
        size = pac_boy_soc.GHOST_STATES if is_ghost else maze.NUM_CELLS
        return spaces.Box(0, 1, shape=(size,), dtype=np.uint8)

    def _make_action_space(self, agent: str) -> spaces.Space:
        """Discrete(4) votes or Box(4) float32 Q-values, as the aggregator takes."""
        if isinstance(self.aggregator, Projection):
            return spaces.Discrete(maze.NUM_ACTIONS)
        return self.aggregator.agent_action_space(maze.NUM_ACTIONS)

    def dependency_graph(self) -> DependencyGraph:
        """Independent given the aggregator: every agent learns over the flat actions (ensemble RL)."""
        return decomposition_spec().graph()

    def state(self) -> np.ndarray:
        """uint8[4, 11, 11]: the global state as the 4-channel binary image."""
        if self._state is None:
            raise ValueError("state() called before reset()")
        return pac_boy.image(self._state)[0]

    @property
    def state_arrays(self) -> pac_boy.PacBoyState:
        """The core state (B = 1); a copy."""
        if self._state is None:
            raise ValueError("no state before reset()")
        return self._state.copy()

    def _observations(self, agents: list[str]) -> dict[str, np.ndarray]:
        pac = int(self._state.pacboy[0])
        ghost_index = pac_boy_soc.ghost_state_index(self._state)[0]
        out = {}
        for agent in agents:
            i = self._agent_index[agent]
            if i < pac_boy_soc.FIRST_GHOST:
                if self.obs_type == "index":
                    out[agent] = np.array(pac, dtype=np.int64)
                else:
                    out[agent] = np.zeros(maze.NUM_CELLS, dtype=np.uint8)
                    out[agent][pac] = 1
            else:
                g = i - pac_boy_soc.FIRST_GHOST
                if self.obs_type == "index":
                    out[agent] = np.array([pac, self._state.ghosts[0, g]], dtype=np.int64)
                else:
                    out[agent] = np.zeros(pac_boy_soc.GHOST_STATES, dtype=np.uint8)
                    out[agent][ghost_index[g]] = 1
        return out

    def _live_agents(self) -> list[str]:
        active = pac_boy_soc.active(self._state)[0]
        return [a for a, live in zip(self.possible_agents, active, strict=True) if live]

    def _core_reset(self) -> tuple[dict, dict]:
        self._state = pac_boy.reset(self.config, self._uniforms)
        self._live = self._live_agents()
        self.agents = list(self._live)
        return self._observations(self.agents), {a: {} for a in self.agents}

    # -- the step ----------------------------------------------------------------------
    # One joint action is checked as a whole (its keys against the live agents, its values
    # as one list or array); anything unusual goes through check_joint_action, which
    # raises the same errors as before, in the same order, before any state changes.
    def _check_actions(self, actions: object) -> list[int] | np.ndarray | dict:
        """The checked joint action, in the form :meth:`_core_step` takes.

        Live agents' votes as ints (a list in ``agents`` order), their Q-values as
        float32[n, 4], or (for anything less plain) :func:`check_joint_action`'s dict.
        """
        agents = self.agents
        if type(actions) is dict and len(actions) == len(agents) and self._plain_spaces():
            if list(actions) == agents:
                values = list(actions.values())
            elif actions.keys() == set(agents):
                values = [actions[a] for a in agents]
            else:
                values = None
            if values is not None:
                checked = self._check_votes(values) if self.action_type == "vote" else self._check_q_values(values)
                if checked is not None:
                    return checked
        return check_joint_action(actions, agents, self.possible_agents, self.action_space)

    def _plain_spaces(self) -> bool:
        """Whether every agent's action space is Discrete(4) from 0, or Box(-inf, inf, (4,), float32)."""
        if self._fast_spaces is None:
            space = self.action_space(self.possible_agents[0])
            if self.action_type == "vote":
                plain = isinstance(space, spaces.Discrete) and space.n == maze.NUM_ACTIONS and space.start == 0
            else:
                plain = (
                    isinstance(space, spaces.Box)
                    and space.shape == (maze.NUM_ACTIONS,)
                    and space.dtype == np.float32
                    and bool(np.all(space.low == -np.inf) and np.all(space.high == np.inf))
                )
            # all agents' spaces come from the same call, so one stands for all
            same = all(self.action_space(a) == space for a in self.possible_agents)
            self._fast_spaces = plain and same
        return self._fast_spaces

    @staticmethod
    def _check_votes(values: list) -> list[int] | None:
        """The votes as ints if each is an int in [0, 4), else None (the slow path decides)."""
        types = set(map(type, values))
        if types != {int}:
            if not types <= _VOTE_TYPES | {int}:
                return None
            values = np.array(values, dtype=np.int64).tolist()
        if min(values) < 0 or max(values) >= maze.NUM_ACTIONS:
            return None
        return values

    @staticmethod
    def _check_q_values(values: list) -> np.ndarray | None:
        """The Q-values as float32[n, 4] if each is a finite 4-vector, else None (the slow path decides)."""
        if set(map(type, values)) != {np.ndarray}:
            return None
        try:
            array = np.array(values)
        except ValueError:  # ragged shapes
            return None
        if array.shape != (len(values), maze.NUM_ACTIONS):
            return None
        if array.dtype != np.float32:
            # float32 is exact for whatever promotes to it; from float64 only if every value was float64
            if array.dtype != np.float64 or any(v.dtype != np.float64 for v in values):
                return None
            array = array.astype(np.float32)
        if not np.isfinite(array).all():
            return None
        return array

    def _flat_action(self, values: list[int] | np.ndarray | dict) -> int:
        """The aggregator's flat action for the live agents' actions (B = 1)."""
        agg, ties = self.aggregator, self._aggregator_uniforms
        kind = type(agg)
        if isinstance(values, dict):
            values = [values[a] for a in self.agents]
        elif self.agents == self._live and (kind is MajorityVote or kind is SumQ):
            if kind is MajorityVote:  # vote counts, as MajorityVote.scores
                scores = [float(values.count(a)) for a in range(maze.NUM_ACTIONS)]
            else:  # sequential over the agents, as SumQ's masked sum (inactive agents add zeros)
                scores = values.astype(np.float64).sum(axis=0).tolist()
            return explore_one(argmax_one(scores, ties), agg.epsilon, maze.NUM_ACTIONS, ties)
        active = pac_boy_soc.active(self._state)
        if self.action_type == "vote":
            outputs = np.zeros((1, pac_boy_soc.NUM_AGENTS), dtype=np.int64)
        else:
            outputs = np.zeros((1, pac_boy_soc.NUM_AGENTS, maze.NUM_ACTIONS), dtype=np.float32)
        for agent, value in zip(self.agents, values, strict=True):
            outputs[0, self._agent_index[agent]] = value
        flat = agg(outputs, active, maze.NUM_ACTIONS, ties)
        if not (isinstance(flat, np.ndarray) and flat.dtype.kind in "iu"):
            # a custom aggregator's non-integer actions: the core's indexing raises, as it always did
            pac_boy.step(self.config, self._state, flat, self._uniforms)
        return int(flat[0])

    def _core_step(self, values: list[int] | np.ndarray | dict) -> tuple[dict, dict, dict, dict, dict]:
        flat = self._flat_action(values)
        outcome = pac_boy.step_one(self.config, self._state, flat, self._uniforms)
        self._state = state = outcome.state
        acted = self.agents
        terminated, truncated, eaten = outcome.terminated, outcome.truncated, outcome.eaten
        # each agent's reward as pac_boy_soc.agent_rewards gives it: float32, then float
        config = self.config
        rewards = dict.fromkeys(acted, 0.0)
        for agent, contact in zip(GHOST_AGENTS, outcome.contact, strict=True):
            if agent in rewards:
                rewards[agent] = float(np.float32(config.ghost_reward * contact))
        terminations = dict.fromkeys(acted, terminated)
        if eaten >= 0:
            if FRUIT_AGENTS[eaten] in rewards:
                rewards[FRUIT_AGENTS[eaten]] = float(np.float32(config.fruit_reward))
            terminations[FRUIT_AGENTS[eaten]] = True
        truncations = dict.fromkeys(acted, truncated)
        info = {"flat_action": flat, "flat_reward": outcome.reward}
        infos = {a: info.copy() for a in acted}
        if self.obs_type == "index" and acted == self._live:
            pac = int(state.pacboy[0])
            fruit_obs = np.array(pac, dtype=np.int64)
            observations = {a: fruit_obs.copy() for a in acted[: -maze.NUM_GHOSTS]}
            for agent, ghost in zip(GHOST_AGENTS, state.ghosts[0].tolist(), strict=True):
                observations[agent] = np.array([pac, ghost], dtype=np.int64)
        else:
            observations = self._observations(acted)
        if terminated or truncated:
            self._live = []
        elif eaten >= 0:
            gone = FRUIT_AGENTS[eaten]
            self._live = [a for a in self._live if a != gone]
        self.agents = list(self._live)
        return observations, rewards, terminations, truncations, infos

    # -- state ---------------------------------------------------------------------------
    def _state_identity(self) -> dict:
        return _state.identity(self.metadata["name"], self.config, self.aggregator, obs_type=self.obs_type)

    def _core_state(self) -> dict:
        return {"state": _state.arrays_of(self._state), "live": list(self._live)}

    def _core_from_state(self, core: object) -> tuple[pac_boy.PacBoyState, list[str]]:
        if not isinstance(core, dict) or sorted(core) != ["live", "state"]:
            raise ValueError(f"Pac-Boy core state must be {{'state': ..., 'live': [...]}}, got {core!r:.80}")
        template = pac_boy.reset(self.config, _state.scratch_uniforms())
        live = _state.check_agent_list(core["live"], self._agent_index, "live agents")
        return _state.arrays_into(template, core["state"]), live

    def _set_core(self, core: tuple[pac_boy.PacBoyState, list[str]] | None) -> None:
        self._state, self._live = (None, []) if core is None else core

    def _rgb(self) -> np.ndarray:
        return render.pac_boy_rgb(self._state)

    def _ansi(self) -> str:
        return render.pac_boy_ansi(self._state)


def resolve_aggregator(action_type: str | None, aggregator: str | Aggregator | None) -> Aggregator:
    """The aggregator of a Pac-Boy env (single or vector) from its ``action_type`` and ``aggregator`` arguments.

    Args:
        action_type: ``"vote"`` (Discrete(4) flat actions), ``"q_values"`` (Box(4)
            preferences) or None (what ``aggregator`` takes).
        aggregator: a name, an instance, or None: :class:`MajorityVote` (:class:`SumQ`
            for ``action_type="q_values"``).

    Raises:
        ValueError: ``action_type`` is not one of :data:`ACTION_TYPES`, ``aggregator`` is
            an unknown name, it combines partial actions (Pac-Boy's agents each give a
            whole flat action), or it takes votes where ``action_type`` says Q-values (or
            the reverse).
        TypeError: ``action_type`` is not a str, or ``aggregator`` is neither None, a name
            nor an Aggregator.
    """
    if action_type is not None:
        check_choice("action_type", action_type, ACTION_TYPES)
    if aggregator is None:
        return SumQ() if action_type == "q_values" else MajorityVote()
    agg = make_aggregator(aggregator)
    if agg.input_kind not in (VOTE, PREFERENCES) and not isinstance(agg, Projection):
        raise ValueError(f"{agg!r} combines partial actions; Pac-Boy's agents each give a whole flat action")
    takes_votes = agg.input_kind != PREFERENCES
    if action_type is not None and takes_votes != (action_type == "vote"):
        raise ValueError(f"action_type={action_type!r} does not match aggregator {agg!r}, which takes {agg.input_kind}")
    return agg


def decomposition_spec() -> Decomposition:
    """Pac-Boy's SoC model declared as data (paper, "Pac-Boy").

    Every agent is an ensemble agent: its action part is the flat action, whose choice it
    learns off-policy from the aggregator, so the others do not change its dynamics.
    """
    fruits = tuple(AgentSpec(a, {"pacboy"}, {"pacboy", f"fruit_{i}"}, {FLAT}) for i, a in enumerate(FRUIT_AGENTS))
    ghosts = tuple(
        AgentSpec(a, {"pacboy", f"ghost_{j}"}, {"pacboy", f"ghost_{j}"}, {FLAT}) for j, a in enumerate(GHOST_AGENTS)
    )
    drives = {FLAT: {"pacboy", *(f"fruit_{i}" for i in range(len(FRUIT_AGENTS)))}}
    return Decomposition("pac_boy", fruits + ghosts, drives)

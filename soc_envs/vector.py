"""Vector envs: B Catch or Pac-Boy games stepped in one call, agents on an array axis.

These are thin adapters over the same batched cores as the PettingZoo envs, with
auto-reset: when game ``i`` ends, its final observation goes to
``infos["final_observation"]`` and row ``i`` of the returned observation is already the
first observation of its next episode. Seeds follow Gymnasium's vector convention
(``reset(seed=s)`` seeds game ``i`` with ``s + i``; a list gives one seed per game), and
every game gets exactly the random streams a single PettingZoo env seeded the same way
gets, so game ``i`` replays the trajectory of ``parallel_env().reset(seed=s + i)``
followed by unseeded resets (tested).

Shapes (B games, agents in ``possible_agents`` order):

- :class:`CatchVectorEnv`: observations ``{"high_0": uint8[B, 1, N, N],
  "low_0": uint8[B, bbox**2 + M]}``; actions ``{"high_0": int[B], "low_0": int[B]}``
  (or ``float[B, 3]`` Q-values for a preference aggregator); rewards ``float32[B, 2]``.
- :class:`PacBoyVectorEnv`: observations ``int64[B, 77]``, each agent's local state as
  one index (fruit agents: Pac-Boy's cell; ghost agents: ``pacboy * 76 + ghost``), and
  ``active: bool[B, 77]`` in the infos (fruit present; ghosts always); actions
  ``int[B, 77]`` votes or ``float[B, 77, 4]`` Q-values (inactive agents' entries are
  ignored); rewards ``float32[B, 77]``.

Both return ``terminated, truncated: bool[B]`` and infos with ``flat_action: int64[B]``
and ``flat_reward: float32[B]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from soc_envs.aggregators import PREFERENCES, Aggregator, Projection, make_aggregator
from soc_envs.core import catch_soc, pac_boy, pac_boy_soc
from soc_envs.core import pac_boy_maze as maze
from soc_envs.core._validate import check_int
from soc_envs.core.catch import NUM_ACTIONS, CatchConfig
from soc_envs.core.pac_boy import PacBoyConfig
from soc_envs.core.rng import BatchUniforms
from soc_envs.envs._checks import check_seed


def _seeds(seed: int | Sequence[int] | None, num_envs: int) -> list[int | None]:
    if seed is None:
        return [None] * num_envs
    if isinstance(seed, Sequence):
        if len(seed) != num_envs:
            raise ValueError(f"got {len(seed)} seeds for {num_envs} envs")
        return [check_seed(s) for s in seed]
    base = check_seed(seed)
    return [base + i for i in range(num_envs)]


class _VectorBase:
    """Streams, seeding and action checks shared by the vector envs."""

    possible_agents: list[str]

    def __init__(self, num_envs: int, aggregator: Aggregator) -> None:
        self.num_envs = check_int("num_envs", num_envs, minimum=1)
        self.aggregator = aggregator
        self._uniforms: BatchUniforms | None = None
        self._aggregator_uniforms: BatchUniforms | None = None

    def _seed(self, seed: int | Sequence[int] | None) -> None:
        # one generator per game, made exactly as a single env makes its own
        generators = [seeding.np_random(s)[0] for s in _seeds(seed, self.num_envs)]
        self._uniforms = BatchUniforms(generators)
        self._aggregator_uniforms = BatchUniforms([g.spawn(1)[0] for g in generators])

    def _require_reset(self) -> None:
        if self._uniforms is None:
            raise ValueError("step() called before reset(); call reset() first")

    def _array(self, name: str, value: Any, shape: tuple[int, ...], integer: bool, high: int | None) -> np.ndarray:
        array = np.asarray(value)
        if array.shape != shape:
            raise ValueError(f"actions for {name} must have shape {shape}, got {array.shape}")
        if integer:
            if not np.issubdtype(array.dtype, np.integer):
                raise TypeError(f"actions for {name} must be integers, got dtype {array.dtype}")
            if array.size and (array.min() < 0 or array.max() >= high):
                found = f"[{array.min()}, {array.max()}]"
                raise ValueError(f"actions for {name} must be in [0, {high}), got values in {found}")
            return array.astype(np.int64)
        if not np.issubdtype(array.dtype, np.number):
            raise TypeError(f"Q-values for {name} must be numeric, got dtype {array.dtype}")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"Q-values for {name} must be finite")
        return array.astype(np.float32)


class CatchVectorEnv(_VectorBase):
    """B Catch games with the SoC decomposition (see the module docs for shapes).

    Args:
        num_envs: B.
        aggregator: as for :mod:`soc_envs.catch_v0` (default: projection of ``low_0``).
        **config: ``size``, ``asi``, ``comm_reward``, ``comm_penalty``, ``bbox``,
            ``high_gamma``, ``low_gamma``, ``max_cycles`` as for :mod:`soc_envs.catch_v0`.
    """

    possible_agents = ["high_0", "low_0"]

    def __init__(self, num_envs: int, aggregator: str | Aggregator | None = None, **config: Any) -> None:
        agg = Projection() if aggregator is None else make_aggregator(aggregator)
        super().__init__(num_envs, agg)
        max_cycles = config.pop("max_cycles", None)
        self.config = CatchConfig(max_steps=max_cycles, **config)
        self._state: catch_soc.CatchSoCState | None = None

    def _observe(self, state: catch_soc.CatchSoCState) -> dict[str, np.ndarray]:
        return {
            "high_0": catch_soc.high_observation(self.config, state),
            "low_0": catch_soc.low_observation(self.config, state),
        }

    def reset(self, seed: int | Sequence[int] | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start B episodes; ``seed`` as in the module docs (None continues the streams)."""
        if seed is not None or self._uniforms is None:
            self._seed(seed)
        self._state = catch_soc.reset(self.config, self._uniforms)
        return self._observe(self._state), {"decision_step": np.ones(self.num_envs, dtype=bool)}

    def step(self, actions: dict[str, Any]) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step all B games; finished games reset in the same call."""
        self._require_reset()
        if not isinstance(actions, dict) or set(actions) != set(self.possible_agents):
            got = sorted(actions) if isinstance(actions, dict) else type(actions).__name__
            raise ValueError(f"actions must be a dict with keys {self.possible_agents}, got {got}")
        b = self.num_envs
        messages = self._array("high_0", actions["high_0"], (b,), True, self.config.num_messages)
        if self.aggregator.input_kind == PREFERENCES:
            low = self._array("low_0", actions["low_0"], (b, NUM_ACTIONS), False, None)[:, None]
        else:
            low = self._array("low_0", actions["low_0"], (b,), True, NUM_ACTIONS)[:, None]
        flat = self.aggregator(low, np.ones((b, 1), dtype=bool), NUM_ACTIONS, self._aggregator_uniforms)
        outcome = catch_soc.step(self.config, self._state, messages, flat)
        state = outcome.state
        observations = self._observe(state)
        done = outcome.terminated | outcome.truncated
        infos: dict[str, Any] = {
            "flat_action": flat,
            "flat_reward": outcome.flat_reward,
            "interval_end": outcome.interval_end,
            "interval_reward": state.interval_return.copy(),
            "interval_length": state.interval_length.copy(),
        }
        if done.any():
            infos["final_observation"] = {agent: obs.copy() for agent, obs in observations.items()}
            catch_soc.reset_rows(self.config, state, self._uniforms, np.nonzero(done)[0])
            observations = self._observe(state)
        infos["decision_step"] = catch_soc.is_decision_step(self.config, state)
        self._state = state
        return observations, outcome.rewards, outcome.terminated, outcome.truncated, infos


class PacBoyVectorEnv(_VectorBase):
    """B Pac-Boy games with the SoC decomposition (see the module docs for shapes).

    Args:
        num_envs: B.
        action_type: "vote" or "q_values" (None: what the aggregator takes; "vote").
        aggregator: as for :mod:`soc_envs.pac_boy_v0`.
        **config: ``fruit_probability``, ``fruit_reward``, ``ghost_reward``, ``max_cycles``.
    """

    possible_agents = [f"fruit_{i}" for i in range(maze.NUM_FRUITS)] + [f"ghost_{j}" for j in range(maze.NUM_GHOSTS)]

    def __init__(
        self,
        num_envs: int,
        action_type: str | None = None,
        aggregator: str | Aggregator | None = None,
        **config: Any,
    ) -> None:
        from soc_envs.envs.pac_boy import _resolve_aggregator

        super().__init__(num_envs, _resolve_aggregator(action_type, aggregator))
        max_cycles = config.pop("max_cycles", 300)
        self.config = PacBoyConfig(max_steps=max_cycles, **config)
        self._state: pac_boy.PacBoyState | None = None

    def _observe(self, state: pac_boy.PacBoyState) -> np.ndarray:
        pac = np.broadcast_to(state.pacboy[:, None], (self.num_envs, maze.NUM_FRUITS))
        return np.concatenate([pac, pac_boy_soc.ghost_state_index(state)], axis=1)

    def reset(self, seed: int | Sequence[int] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start B episodes: (local states int64[B, 77], {"active": bool[B, 77]})."""
        if seed is not None or self._uniforms is None:
            self._seed(seed)
        self._state = pac_boy.reset(self.config, self._uniforms)
        return self._observe(self._state), {"active": pac_boy_soc.active(self._state)}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step all B games; finished games reset in the same call."""
        self._require_reset()
        b, n = self.num_envs, pac_boy_soc.NUM_AGENTS
        active = pac_boy_soc.active(self._state)
        if self.aggregator.input_kind == PREFERENCES:
            outputs = self._array("the agents", actions, (b, n, maze.NUM_ACTIONS), False, None)
        else:
            outputs = np.asarray(actions)
            if outputs.shape == (b, n) and np.issubdtype(outputs.dtype, np.integer):
                # inactive agents' entries are ignored: only live votes must be legal
                outputs = np.where(active, outputs, 0)
            outputs = self._array("the agents", outputs, (b, n), True, maze.NUM_ACTIONS)
        flat = self.aggregator(outputs, active, maze.NUM_ACTIONS, self._aggregator_uniforms)
        outcome = pac_boy.step(self.config, self._state, flat, self._uniforms)
        state = outcome.state
        rewards = pac_boy_soc.agent_rewards(self.config, outcome)
        observations = self._observe(state)
        done = outcome.terminated | outcome.truncated
        infos: dict[str, Any] = {"flat_action": flat, "flat_reward": outcome.reward}
        if done.any():
            infos["final_observation"] = observations.copy()
            infos["final_active"] = pac_boy_soc.active(state)
            pac_boy.reset_rows(self.config, state, self._uniforms, np.nonzero(done)[0])
            observations = self._observe(state)
        infos["active"] = pac_boy_soc.active(state)
        self._state = state
        return observations, rewards, outcome.terminated, outcome.truncated, infos

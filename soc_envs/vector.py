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
  "low_0": uint8[B, bbox**2 + M]}``, fresh arrays each step (``copy=False``: the env's
  own buffers, updated in place); actions ``{"high_0": int[B], "low_0": int[B]}``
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

from soc_envs.aggregators import PREFERENCES, Aggregator, MajorityVote, Projection, make_aggregator, vote_counts
from soc_envs.core import catch, catch_soc, pac_boy, pac_boy_soc
from soc_envs.core import pac_boy_maze as maze
from soc_envs.core._validate import check_int
from soc_envs.core.catch import NUM_ACTIONS, Canvas, CatchConfig, paint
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

    **Observation buffers.** With ``copy=True`` (the default, as Gymnasium's
    ``SyncVectorEnv`` and SB3's ``DummyVecEnv``) every call returns fresh observation arrays
    (and fresh ``final_observation`` arrays): they may be kept, e.g. in a replay buffer.
    With ``copy=False`` the env keeps its observations in buffers that it updates in place
    by painting only the pixels that change (the ball, the paddle, the message): ``reset``
    and ``step`` return read-only views of those same buffers every time, so a returned
    observation is valid until the next call and must be copied to be kept (as with
    Gymnasium's ``copy=False``). ``infos["final_observation"]`` is then a second pair of
    buffers, likewise overwritten. The values are the same bytes either way (tested).

    Args:
        num_envs: B.
        aggregator: as for :mod:`soc_envs.catch_v0` (default: projection of ``low_0``).
        copy: fresh observation arrays each call (True) or the env's own buffers (False).
        **config: ``size``, ``asi``, ``comm_reward``, ``comm_penalty``, ``bbox``,
            ``high_gamma``, ``low_gamma``, ``max_cycles`` as for :mod:`soc_envs.catch_v0`.
    """

    possible_agents = ["high_0", "low_0"]

    def __init__(
        self, num_envs: int, aggregator: str | Aggregator | None = None, copy: bool = True, **config: Any
    ) -> None:
        agg = Projection() if aggregator is None else make_aggregator(aggregator)
        super().__init__(num_envs, agg)
        if not isinstance(copy, bool):
            raise TypeError(f"copy must be a bool, got {type(copy).__name__} {copy!r}")
        self.copy = copy
        max_cycles = config.pop("max_cycles", None)
        self.config = CatchConfig(max_steps=max_cycles, **config)
        self._tables, self._tables_config = catch_soc.step_tables(self.config), self.config
        self._state: catch_soc.CatchSoCState | None = None
        n, b = self.config.size, self.num_envs
        self._widths = (n * n, self.config.bbox**2 + self.config.num_messages)
        self._shapes = ((b, 1, n, n), (b, self._widths[1]))
        # copy=False: (observation, final observation) canvases per agent, made on first use
        self._canvases: dict[bool, tuple[Canvas, Canvas]] = {}

    def _int_actions(self, name: str, value: Any, high: int) -> np.ndarray:
        """``_array(name, value, (B,), True, high)``: a fresh int64[B] copy, or its errors."""
        array = np.asarray(value)
        # the usual int64[B] input in one reduction (viewed as unsigned, a negative is huge);
        # anything else, or anything out of range, takes the full check and its messages
        if array.dtype == np.int64 and array.shape == (self.num_envs,) and array.view(np.uint64).max() < high:
            return array.copy()
        return self._array(name, value, (self.num_envs,), True, high)

    def _observe(self, state: catch_soc.CatchSoCState, final: bool = False) -> dict[str, np.ndarray]:
        pixels = (catch.screen_pixels(self.config, state.game), catch_soc.low_pixels(self.config, state))
        if self.copy:
            high, low = paint(pixels[0], self._widths[0]), paint(pixels[1], self._widths[1])
        else:
            if final not in self._canvases:
                paddle = (catch.box_paddle_pixel(self.config),)  # the box comes first in low_0
                screen, box = Canvas(self.num_envs, self._widths[0]), Canvas(self.num_envs, self._widths[1], paddle)
                self._canvases[final] = screen, box
            screen, box = self._canvases[final]
            high, low = screen.show(pixels[0]), box.show(pixels[1][:2])
        return {"high_0": high.reshape(self._shapes[0]), "low_0": low}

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
        messages = self._int_actions("high_0", actions["high_0"], self.config.num_messages)
        aggregator = self.aggregator
        if aggregator.input_kind == PREFERENCES:
            low = self._array("low_0", actions["low_0"], (b, NUM_ACTIONS), False, None)
        else:
            low = self._int_actions("low_0", actions["low_0"], NUM_ACTIONS)
        if type(aggregator) is Projection and aggregator.index == 0 and aggregator.epsilon == 0.0:
            flat = low  # what the aggregator returns (_array made a fresh int64 copy), without the call
        else:
            flat = aggregator(low[:, None], np.ones((b, 1), dtype=bool), NUM_ACTIONS, self._aggregator_uniforms)
        if self._tables_config is not self.config:  # a replaced config: its own tables
            self._tables, self._tables_config = catch_soc.step_tables(self.config), self.config
        outcome = catch_soc.step(self.config, self._state, messages, flat, self._tables)
        state = outcome.state
        done = outcome.terminated | outcome.truncated
        infos: dict[str, Any] = {
            "flat_action": flat,
            "flat_reward": outcome.flat_reward,
            "interval_end": outcome.interval_end,
            "interval_reward": state.interval_return.copy(),
            "interval_length": state.interval_length.copy(),
        }
        if done.any():
            infos["final_observation"] = self._observe(state, final=True)
            catch_soc.reset_rows(self.config, state, self._uniforms, np.nonzero(done)[0])
        observations = self._observe(state)
        infos["decision_step"] = catch_soc.is_decision_step(self.config, state, self._tables)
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
        self._active: np.ndarray | None = None  # pac_boy_soc.active(self._state), a private copy

    @staticmethod
    def _observe(state: pac_boy.PacBoyState, rows: np.ndarray | None = None) -> np.ndarray:
        """int64[B, 77] local states (int64[R, 77] for the envs ``rows`` only)."""
        pacboy = state.pacboy[:, None] if rows is None else state.pacboy[rows, None]
        ghosts = state.ghosts if rows is None else state.ghosts[rows]
        out = np.empty((pacboy.shape[0], pac_boy_soc.NUM_AGENTS), dtype=np.int64)
        out[:, : maze.NUM_FRUITS] = pacboy
        out[:, maze.NUM_FRUITS :] = pacboy * maze.NUM_CELLS + ghosts  # pac_boy_soc.ghost_state_index
        return out

    def reset(self, seed: int | Sequence[int] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start B episodes: (local states int64[B, 77], {"active": bool[B, 77]})."""
        if seed is not None or self._uniforms is None:
            self._seed(seed)
        self._state = pac_boy.reset(self.config, self._uniforms)
        active = pac_boy_soc.active(self._state)
        self._active = active.copy()
        return self._observe(self._state), {"active": active}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step all B games; finished games reset in the same call."""
        self._require_reset()
        b, n = self.num_envs, pac_boy_soc.NUM_AGENTS
        active, aggregator, ties = self._active, self.aggregator, self._aggregator_uniforms
        if aggregator.input_kind == PREFERENCES:
            outputs = self._array("the agents", actions, (b, n, maze.NUM_ACTIONS), False, None)
            flat = aggregator(outputs, active, maze.NUM_ACTIONS, ties)
        else:
            outputs = np.asarray(actions)
            integer = outputs.shape == (b, n) and np.issubdtype(outputs.dtype, np.integer)
            if integer and type(aggregator) is MajorityVote and 0 <= outputs.min() and outputs.max() < maze.NUM_ACTIONS:
                # every vote legal (checked once, here): count them as MajorityVote.scores does
                flat = aggregator.decide(vote_counts(outputs, active, maze.NUM_ACTIONS), ties)
            else:
                if integer:
                    # inactive agents' entries are ignored: only live votes must be legal
                    outputs = outputs * active  # np.where(active, outputs, 0), cheaper
                outputs = self._array("the agents", outputs, (b, n), True, maze.NUM_ACTIONS)
                flat = aggregator(outputs, active, maze.NUM_ACTIONS, ties)
        outcome = pac_boy.step(self.config, self._state, flat, self._uniforms)
        state = outcome.state
        rewards = pac_boy_soc.agent_rewards(self.config, outcome)
        observations = self._observe(state)
        done = outcome.terminated | outcome.truncated
        infos: dict[str, Any] = {"flat_action": flat, "flat_reward": outcome.reward}
        active = pac_boy_soc.active(state)
        if done.any():
            # the arrays before the resets become the final ones; copies get the reset rows
            rows = np.flatnonzero(done)
            infos["final_observation"], infos["final_active"] = observations, active
            pac_boy.reset_rows(self.config, state, self._uniforms, rows)
            observations, active = observations.copy(), active.copy()
            observations[rows] = self._observe(state, rows)
            active[rows, : maze.NUM_FRUITS] = state.fruits[rows]  # ghost agents stay active
        infos["active"] = active
        self._state, self._active = state, active.copy()
        return observations, rewards, outcome.terminated, outcome.truncated, infos

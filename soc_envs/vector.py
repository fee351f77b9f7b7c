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

**For adapters** (the batched Gymnasium and TorchRL views are built on these):
``step_flat(flat_actions)`` steps with flat actions ``int[B]`` that are already
aggregated (the aggregator is skipped; the rest of ``step``'s result is the same),
``reset_games(rows)`` restarts some games now, as their auto-reset would (TorchRL's
partial reset), and ``state`` is the games' current core state, to read (e.g. to draw
other observations from it).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from soc_envs.aggregators import PREFERENCES, Aggregator, MajorityVote, Projection, SumQ, make_aggregator, vote_counts
from soc_envs.core import catch, catch_soc, pac_boy, pac_boy_soc
from soc_envs.core import pac_boy_maze as maze
from soc_envs.core._validate import check_int
from soc_envs.core.catch import NUM_ACTIONS, Canvas, CatchConfig, paint
from soc_envs.core.pac_boy import PacBoyConfig
from soc_envs.core.rng import BatchUniforms
from soc_envs.envs._checks import check_seed
from soc_envs.envs.pac_boy import resolve_aggregator
from soc_envs.kernels import resolve_backend


def _seeds(seed: int | Sequence[int] | None, num_envs: int) -> list[int | None]:
    if seed is None:
        return [None] * num_envs
    if isinstance(seed, Sequence):
        if len(seed) != num_envs:
            raise ValueError(f"got {len(seed)} seeds for {num_envs} envs")
        return [check_seed(s) for s in seed]
    base = check_seed(seed)
    return [base + i for i in range(num_envs)]


def _check_flat_actions(actions: Any, num_envs: int, num_actions: int) -> np.ndarray:
    """``actions`` as a fresh int64[B] array of flat actions in [0, num_actions), or ``ValueError`` / ``TypeError``."""
    array = np.asarray(actions)
    # the usual int64[B] input in one reduction (viewed as unsigned, a negative is huge)
    if array.dtype == np.int64 and array.shape == (num_envs,) and array.view(np.uint64).max() < num_actions:
        return array.copy()
    if array.shape != (num_envs,):
        raise ValueError(f"actions must have shape ({num_envs},), one flat action per game, got shape {array.shape}")
    if not np.issubdtype(array.dtype, np.integer):
        raise TypeError(f"actions must be integers, got dtype {array.dtype}")
    if array.min() < 0 or array.max() >= num_actions:
        raise ValueError(f"actions must be in [0, {num_actions}), got values in [{array.min()}, {array.max()}]")
    return array.astype(np.int64)


def _check_rows(rows: Any, num_envs: int) -> np.ndarray:
    """``rows`` as int64[R]: distinct game indices in [0, B), or ``ValueError`` / ``TypeError``."""
    array = np.asarray(rows)
    if array.ndim != 1:
        raise ValueError(f"rows must be a 1-D array of game indices, got shape {array.shape}")
    if array.size == 0:
        return np.zeros(0, dtype=np.int64)
    if not np.issubdtype(array.dtype, np.integer):
        raise TypeError(f"rows must be integer game indices (not a mask), got dtype {array.dtype}")
    if array.min() < 0 or array.max() >= num_envs:
        raise ValueError(f"rows must be in [0, {num_envs}), got values in [{array.min()}, {array.max()}]")
    if np.unique(array).size != array.size:
        raise ValueError(f"rows must be distinct, got {array.tolist()}")
    return array.astype(np.int64)


def _fits_int64(dtype: np.dtype) -> bool:
    """Whether every value of the integer ``dtype`` is exact as int64 (not uint64, not a non-integer)."""
    return dtype.kind == "i" or (dtype.kind == "u" and dtype.itemsize < 8)


class _VectorBase:
    """Streams, seeding, action checks and partial resets shared by the vector envs."""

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

    def reset_games(self, rows: Any) -> tuple[Any, dict[str, Any]]:
        """Restart the games ``rows`` now, as their auto-reset would; the other games go on unchanged.

        Each restarted game draws its next episode from its own stream, exactly as when it
        ends inside ``step`` (TorchRL's partial reset, for games that did not end).

        Args:
            rows: int[R], distinct game indices in [0, B) (empty: nothing restarts).

        Returns:
            ``(observations, infos)`` of every game, as ``reset`` returns them (Catch:
            ``{"decision_step": bool[B]}``, ``copy=False``: the env's buffers; Pac-Boy:
            ``{"active": bool[B, 77]}``); the restarted rows show their first observation.

        Raises:
            ValueError: before the first ``reset``, or ``rows`` not 1-D, out of range or repeated.
            TypeError: ``rows`` are not integers (a bool mask is refused: pass ``np.flatnonzero(mask)``).
        """
        self._require_reset()
        return self._restart(_check_rows(rows, self.num_envs))

    def _restart(self, rows: np.ndarray) -> tuple[Any, dict[str, Any]]:
        """:meth:`reset_games` of checked rows (int64[R])."""
        raise NotImplementedError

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
        backend: ``"auto"`` (numba when installed), ``"numpy"`` or ``"numba"``: who runs the
            step (:mod:`soc_envs.kernels`); the results are the same bits either way (tested).
        **config: ``size``, ``asi``, ``comm_reward``, ``comm_penalty``, ``bbox``,
            ``high_gamma``, ``low_gamma``, ``max_cycles`` as for :mod:`soc_envs.catch_v0`.
    """

    possible_agents = ["high_0", "low_0"]

    def __init__(
        self,
        num_envs: int,
        aggregator: str | Aggregator | None = None,
        copy: bool = True,
        backend: str = "auto",
        **config: Any,
    ) -> None:
        agg = Projection() if aggregator is None else make_aggregator(aggregator)
        super().__init__(num_envs, agg)
        if not isinstance(copy, bool):
            raise TypeError(f"copy must be a bool, got {type(copy).__name__} {copy!r}")
        self.copy = copy
        self.backend = resolve_backend(backend)
        max_cycles = config.pop("max_cycles", None)
        self.config = CatchConfig(max_steps=max_cycles, **config)
        self._tables, self._tables_config = catch_soc.step_tables(self.config), self.config
        self._state: catch_soc.CatchSoCState | None = None
        self._silent = np.zeros(self.num_envs, dtype=np.int64)  # step_flat's messages when none are given
        n, b = self.config.size, self.num_envs
        self._widths = (n * n, self.config.bbox**2 + self.config.num_messages)
        self._shapes = ((b, 1, n, n), (b, self._widths[1]))
        # copy=False: (observation, final observation) canvases per agent, made on first use
        self._canvases: dict[bool, tuple[Canvas, Canvas]] = {}
        self._kernels = None  # soc_envs.kernels.catch, imported for the numba backend only
        if self.backend == "numba":
            from soc_envs.kernels import catch as kernels

            self._kernels = kernels
            self._parameters = kernels.parameters(self.config, self._tables)
            self._ints: np.ndarray | None = None  # the state's integer fields as one matrix
            self._final_shown = np.zeros((b, 4), dtype=np.int64)  # what the final buffers show (copy=False)
            # copy=False: (observation, final observation) buffers and their read-only views
            self._buffers: dict[bool, tuple[np.ndarray, np.ndarray]] = {}
            self._views: dict[bool, tuple[np.ndarray, np.ndarray]] = {}

    def _int_actions(self, name: str, value: Any, high: int) -> np.ndarray:
        """``_array(name, value, (B,), True, high)``: a fresh int64[B] copy, or its errors."""
        array = np.asarray(value)
        # the usual int64[B] input in one reduction (viewed as unsigned, a negative is huge);
        # anything else, or anything out of range, takes the full check and its messages
        if array.dtype == np.int64 and array.shape == (self.num_envs,) and array.view(np.uint64).max() < high:
            return array.copy()
        return self._array(name, value, (self.num_envs,), True, high)

    def _observe(self, state: catch_soc.CatchSoCState, final: bool = False) -> dict[str, np.ndarray]:
        if self._kernels is not None:
            return self._paint(state, final)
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

    def _paint(self, state: catch_soc.CatchSoCState, final: bool) -> dict[str, np.ndarray]:
        """:meth:`_observe` with the numba kernel: every game's observations written from scratch."""
        screen, box = self._screens(final)
        g, config, box_table = state.game, self.config, self._parameters[-1]
        self._kernels.paint(
            g.ball_x, g.ball_y, g.paddle_x, state.message, config.size, config.bbox, box_table, screen, box
        )
        return self._wrap(screen, box, final)

    def _screens(self, final: bool) -> tuple[np.ndarray, np.ndarray]:
        """The (screen uint8[B, N*N], box uint8[B, W]) a numba step writes: fresh, or the env's buffers."""
        b = self.num_envs
        if self.copy:
            return np.empty((b, self._widths[0]), dtype=np.uint8), np.empty((b, self._widths[1]), dtype=np.uint8)
        if final not in self._buffers:
            self._buffers[final] = buffers = (
                np.zeros((b, self._widths[0]), np.uint8),
                np.zeros(self._shapes[1], np.uint8),
            )
            views = tuple(buffer.view() for buffer in buffers)
            for view in views:
                view.flags.writeable = False  # a user's write would break the next in-place update
            self._views[final] = views[0].reshape(self._shapes[0]), views[1]
        return self._buffers[final]

    def _wrap(self, screen: np.ndarray, box: np.ndarray, final: bool) -> dict[str, np.ndarray]:
        if not self.copy:
            high, low = self._views[final]  # the same read-only views every call
            return {"high_0": high, "low_0": low}
        return {"high_0": screen.reshape(self._shapes[0]), "low_0": box}

    @property
    def state(self) -> catch_soc.CatchSoCState | None:
        """The B games' current state (None before the first :meth:`reset`), to read only.

        The env's own object: a step, a reset or :meth:`reset_games` may update it in place
        or replace it, so read what you need before the next call.
        """
        return self._state

    def reset(self, seed: int | Sequence[int] | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start B episodes; ``seed`` as in the module docs (None continues the streams)."""
        if seed is not None or self._uniforms is None:
            self._seed(seed)
        self._state = catch_soc.reset(self.config, self._uniforms)
        if self._kernels is not None:
            self._ints, self._state = self._kernels.state_matrix(self._state)
        return self._observe(self._state), {"decision_step": np.ones(self.num_envs, dtype=bool)}

    def _restart(self, rows: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        self._refresh_tables()
        catch_soc.reset_rows(self.config, self._state, self._uniforms, rows)
        decision = catch_soc.is_decision_step(self.config, self._state, self._tables)
        return self._observe(self._state), {"decision_step": decision}

    def _refresh_tables(self) -> None:
        if self._tables_config is not self.config:  # a replaced config: its own tables
            self._tables, self._tables_config = catch_soc.step_tables(self.config), self.config
            if self._kernels is not None:
                self._parameters = self._kernels.parameters(self.config, self._tables)

    def step(self, actions: dict[str, Any]) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step all B games; finished games reset in the same call."""
        self._require_reset()
        if not isinstance(actions, dict) or set(actions) != set(self.possible_agents):
            got = sorted(actions) if isinstance(actions, dict) else type(actions).__name__
            raise ValueError(f"actions must be a dict with keys {self.possible_agents}, got {got}")
        b = self.num_envs
        self._refresh_tables()
        aggregator = self.aggregator
        plain = type(aggregator) is Projection and aggregator.index == 0 and aggregator.epsilon == 0.0
        if self._kernels is not None and plain:
            # the usual call, int64[B] arrays: the kernel checks their range (and does nothing
            # if one is out of it: the full checks below then raise their errors)
            high, low = actions["high_0"], actions["low_0"]
            if type(high) is np.ndarray and type(low) is np.ndarray and high.dtype == low.dtype == np.int64:
                if high.shape == low.shape == (b,) and high.flags.c_contiguous and low.flags.c_contiguous:
                    result = self._step_numba(high, low)
                    if result is not None:
                        return result
        messages = self._int_actions("high_0", actions["high_0"], self.config.num_messages)
        if aggregator.input_kind == PREFERENCES:
            low = self._array("low_0", actions["low_0"], (b, NUM_ACTIONS), False, None)
        else:
            low = self._int_actions("low_0", actions["low_0"], NUM_ACTIONS)
        if plain:
            flat = low  # what the aggregator returns (_array made a fresh int64 copy), without the call
        else:
            flat = aggregator(low[:, None], np.ones((b, 1), dtype=bool), NUM_ACTIONS, self._aggregator_uniforms)
        return self._advance(messages, flat)

    def step_flat(
        self, flat_actions: Any, messages: Any = None
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step all B games with flat (paddle) actions, the aggregator skipped; finished games reset in the same call.

        Args:
            flat_actions: int[B] in {0, 1, 2}, the actions the game takes (``infos["flat_action"]``
                is a copy of them).
            messages: int[B], the high agent's messages (None: message 0 in every game; the
                messages change only the SoC rewards, never the flat game).

        Returns:
            What :meth:`step` returns.

        Raises:
            ValueError: before the first :meth:`reset`, or actions of the wrong shape or out of range.
            TypeError: actions that are not integers.
        """
        self._require_reset()
        self._refresh_tables()
        if messages is None and self._kernels is not None and type(flat_actions) is np.ndarray:
            # the usual call, int64[B]: straight to the kernel, which checks the range and changes
            # nothing if one is out of it (the full check below then raises its error), as step does
            usual = flat_actions.dtype == np.int64 and flat_actions.shape == (self.num_envs,)
            if usual and flat_actions.flags.c_contiguous:
                result = self._step_numba(self._silent, flat_actions)
                if result is not None:
                    return result
        flat = _check_flat_actions(flat_actions, self.num_envs, NUM_ACTIONS)
        if messages is None:
            messages = self._silent
        else:
            messages = self._int_actions("high_0", messages, self.config.num_messages)
        return self._advance(messages, flat)

    def _advance(
        self, messages: np.ndarray, flat: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict]:
        """The game part of :meth:`step`, from checked int64[B] messages and flat actions."""
        if self._kernels is not None:  # checked actions: the kernel finds them in range
            return self._step_numba(messages, flat)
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

    def _end_episodes(
        self, done: np.ndarray, screen: np.ndarray, box: np.ndarray, decision: np.ndarray, infos: dict[str, Any]
    ) -> dict[str, np.ndarray]:
        """Reset the games ``done`` (bool[B]) after a numba step; the final and the next observations."""
        from soc_envs.kernels.streams import stream

        state = self._state
        buffer, position, generators = stream(self._uniforms, 1)  # the env's own plain BatchUniforms
        if self.copy:
            final_screen, final_box = screen, box  # the fresh arrays of the step
        else:
            final_screen, final_box = self._screens(True)
        ints, _, _, _, box_table = self._parameters
        self._kernels.end_episodes(
            self._ints, state.interval_return, done, buffer, position, generators, ints, box_table,
            self.config.initial_message, decision, screen, box, final_screen, final_box, self._final_shown,
            not self.copy,
        )  # fmt: skip
        infos["final_observation"] = self._wrap(final_screen, final_box, True)
        return self._paint(state, final=False) if self.copy else self._wrap(screen, box, False)

    def _step_numba(
        self, messages: np.ndarray, flat_actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict] | None:
        """:meth:`step` by the numba kernel, from int64[B] messages and flat actions (the state changes in place).

        Returns None, having changed nothing, when an action is out of range.
        """
        b, state = self.num_envs, self._state
        rewards, flat_reward = np.empty((b, 2), dtype=np.float32), np.empty(b, dtype=np.float32)
        flags = np.empty((4, b), dtype=bool)  # terminated, truncated, interval end, next decision
        flat, interval_return, interval_length = np.empty(b, np.int64), np.empty(b), np.empty(b, np.int64)
        screen, box = self._screens(False)
        ended = self._kernels.step(
            self._ints, state.interval_return, messages, flat_actions, *self._parameters,
            rewards, flat_reward, flags, flat, interval_return, interval_length, screen, box, not self.copy,
        )  # fmt: skip
        if ended == self._kernels.INVALID:
            return None
        terminated, truncated, interval_end, decision = flags[0], flags[1], flags[2], flags[3]  # 2x unpacking's speed
        infos: dict[str, Any] = {
            "flat_action": flat,
            "flat_reward": flat_reward,
            "interval_end": interval_end,
            "interval_reward": interval_return,
            "interval_length": interval_length,
        }
        if ended:
            observations = self._end_episodes(terminated | truncated, screen, box, decision, infos)
        else:
            observations = self._wrap(screen, box, False)
        infos["decision_step"] = decision
        return observations, rewards, terminated, truncated, infos


class PacBoyVectorEnv(_VectorBase):
    """B Pac-Boy games with the SoC decomposition (see the module docs for shapes).

    Args:
        num_envs: B.
        action_type: "vote" or "q_values" (None: what the aggregator takes; "vote").
        aggregator: as for :mod:`soc_envs.pac_boy_v0`.
        backend: ``"auto"`` (default: numba when installed, see
            :func:`soc_envs.kernels.resolve_backend`), ``"numpy"`` or ``"numba"``. The numba
            kernels (:mod:`soc_envs.kernels.pac_boy`) do a whole step in a few compiled loops
            for the usual input (int votes with ``MajorityVote``, Q-values with ``SumQ``;
            the game step for any aggregator) and give the same results bit for bit, random
            streams included; anything else takes the numpy path. The resolved name is
            ``self.backend``.
        **config: ``fruit_probability``, ``fruit_reward``, ``ghost_reward``, ``max_cycles``.
    """

    possible_agents = [f"fruit_{i}" for i in range(maze.NUM_FRUITS)] + [f"ghost_{j}" for j in range(maze.NUM_GHOSTS)]

    def __init__(
        self,
        num_envs: int,
        action_type: str | None = None,
        aggregator: str | Aggregator | None = None,
        backend: str = "auto",
        **config: Any,
    ) -> None:
        super().__init__(num_envs, resolve_aggregator(action_type, aggregator))
        max_cycles = config.pop("max_cycles", 300)
        self.config = PacBoyConfig(max_steps=max_cycles, **config)
        self.backend = resolve_backend(backend)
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

    @property
    def state(self) -> pac_boy.PacBoyState | None:
        """The B games' current state (None before the first :meth:`reset`), to read only.

        ``pacboy: int64[B]``, ``ghosts: int64[B, 2]`` (open-cell indices), ``fruits:
        bool[B, 75]``, ``t: int64[B]``. The env's own object: a step replaces it and
        :meth:`reset_games` updates it in place, so read what you need before the next call.
        """
        return self._state

    def reset(self, seed: int | Sequence[int] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start B episodes: (local states int64[B, 77], {"active": bool[B, 77]})."""
        if seed is not None or self._uniforms is None:
            self._seed(seed)
        self._state = pac_boy.reset(self.config, self._uniforms)
        return self._first_observations()

    def _restart(self, rows: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        pac_boy.reset_rows(self.config, self._state, self._uniforms, rows)
        return self._first_observations()

    def _first_observations(self) -> tuple[np.ndarray, dict[str, Any]]:
        """What a reset returns for the current state; the active agents (whose votes count) kept."""
        active = pac_boy_soc.active(self._state)
        self._active = active.copy()
        return self._observe(self._state), {"active": active}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step all B games; finished games reset in the same call."""
        self._require_reset()
        flat = self._kernel_flat(actions) if self.backend == "numba" else None
        if flat is None:
            flat = self._flat_actions(actions)
        return self._advance(flat)

    def step_flat(self, flat_actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step all B games with flat actions, the aggregator skipped; finished games reset in the same call.

        Args:
            flat_actions: int[B] in {0, 1, 2, 3}, Pac-Boy's moves (``infos["flat_action"]`` is
                a copy of them).

        Returns:
            What :meth:`step` returns (the agents' rewards are those of the moves made).

        Raises:
            ValueError: before the first :meth:`reset`, or actions of the wrong shape or out of range.
            TypeError: actions that are not integers.
        """
        self._require_reset()
        if self.backend == "numba" and type(flat_actions) is np.ndarray and flat_actions.dtype == np.int64:
            # the usual call, int64[B]: straight to the kernel, which checks the range and changes
            # nothing if one is out of it (the full check below then raises its error), as step
            # does; a copy, since infos["flat_action"] is the kernel's input
            if flat_actions.shape == (self.num_envs,):
                result = self._kernel_step(flat_actions.copy())
                if result is not None:
                    return result
        return self._advance(_check_flat_actions(flat_actions, self.num_envs, maze.NUM_ACTIONS))

    def _advance(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """The game part of :meth:`step`, from checked int64[B] flat actions: the kernel, else numpy."""
        if self.backend == "numba":
            result = self._kernel_step(flat)
            if result is not None:
                return result
        return self._numpy_step(flat)

    def _flat_actions(self, actions: Any) -> np.ndarray:
        """int64[B]: the aggregator's flat actions for ``actions``, after checking them (numpy)."""
        b, n = self.num_envs, pac_boy_soc.NUM_AGENTS
        active, aggregator, ties = self._active, self.aggregator, self._aggregator_uniforms
        if aggregator.input_kind == PREFERENCES:
            outputs = self._array("the agents", actions, (b, n, maze.NUM_ACTIONS), False, None)
            return aggregator(outputs, active, maze.NUM_ACTIONS, ties)
        outputs = np.asarray(actions)
        integer = outputs.shape == (b, n) and np.issubdtype(outputs.dtype, np.integer)
        if integer and type(aggregator) is MajorityVote and 0 <= outputs.min() and outputs.max() < maze.NUM_ACTIONS:
            # every vote legal (checked once, here): count them as MajorityVote.scores does
            return aggregator.decide(vote_counts(outputs, active, maze.NUM_ACTIONS), ties)
        if integer:
            # inactive agents' entries are ignored: only live votes must be legal
            outputs = outputs * active  # np.where(active, outputs, 0), cheaper
        outputs = self._array("the agents", outputs, (b, n), True, maze.NUM_ACTIONS)
        return aggregator(outputs, active, maze.NUM_ACTIONS, ties)

    def _numpy_step(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """The game part of :meth:`step` on the numpy core."""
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

    # -- the numba backend (soc_envs.kernels.pac_boy): None where the input is unusual -------------
    def _kernel_flat(self, actions: Any) -> np.ndarray | None:
        """int64[B] flat actions from the compiled ``MajorityVote`` / ``SumQ``, or None (nothing drawn).

        Covers int votes with an exact ``MajorityVote`` and float32 / float64 Q-values with an
        exact ``SumQ``; an illegal live vote or a non-finite Q-value returns None, so the
        numpy path raises its usual error.
        """
        from soc_envs.kernels import pac_boy as kernels
        from soc_envs.kernels.streams import stream

        aggregator, b, n = self.aggregator, self.num_envs, pac_boy_soc.NUM_AGENTS
        kind = type(aggregator)
        if (kind is not MajorityVote and kind is not SumQ) or type(actions) is not np.ndarray:
            return None
        ties = stream(self._aggregator_uniforms, 2)
        if ties is None or self._active.shape != (b, n) or self._active.dtype != bool:
            return None
        flat = np.empty(b, dtype=np.int64)
        if kind is MajorityVote:
            if actions.shape != (b, n) or not _fits_int64(actions.dtype):
                return None
            votes = np.ascontiguousarray(actions, dtype=np.int64)
            ok = kernels.majority_vote_kernel(votes, self._active, aggregator.epsilon, *ties, flat)
        else:
            if actions.shape != (b, n, maze.NUM_ACTIONS) or actions.dtype not in (np.float32, np.float64):
                return None
            q = np.ascontiguousarray(actions)
            ok = kernels.sum_q_kernel(q, self._active, aggregator.epsilon, *ties, flat)
        return flat if ok else None

    def _kernel_step(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict] | None:
        """:meth:`_numpy_step` in one compiled call, or None (nothing changed) for unusual input or state."""
        from soc_envs.kernels import pac_boy as kernels
        from soc_envs.kernels.streams import stream

        config, state, b = self.config, self._state, self.num_envs
        game = stream(self._uniforms, maze.NUM_FRUITS)
        usual = type(flat) is np.ndarray and flat.dtype == np.int64 and flat.shape == (b,)
        reward_settings = kernels.rewards(config)
        if not usual or game is None or reward_settings is None or not kernels.plain_state(state, b):
            return None
        nxt = state.copy()  # the kernel updates in place; numpy's step makes a new state too
        settings = (float(config.fruit_probability), int(config.max_steps), reward_settings)
        games = (nxt.pacboy, nxt.ghosts, nxt.fruits, nxt.t)
        *arrays, done = kernels.vector_step_kernel(flat, games, *settings, *game)
        if done < 0:
            return None
        observations, rewards, terminated, truncated, flat_reward, active, final_observation, final_active = arrays
        infos: dict[str, Any] = {"flat_action": flat, "flat_reward": flat_reward}
        if done:
            infos["final_observation"], infos["final_active"] = final_observation, final_active
        infos["active"] = active
        self._state, self._active = nxt, active.copy()
        return observations, rewards, terminated, truncated, infos

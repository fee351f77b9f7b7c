"""The flat views as ``gymnasium.vector.VectorEnv`` s: B games of ``soc_envs/Catch-v0`` or ``PacBoy-v0`` in one call.

``gymnasium.make_vec("soc_envs/Catch-v0", num_envs=B)`` (and ``PacBoy-v0``) returns these
classes (registered with ``vector_entry_point``); ``make_vec``'s keyword arguments are the
flat view's (``size=84``, ``max_cycles=``, ``obs_type="features"``, ...) plus ``backend``
(and, for Catch, ``copy``). They step the batched cores of :mod:`soc_envs.vector` with
the flat actions (``step_flat``; the numba kernels when installed), so a step costs about
what the in-house vector env's does.

**Equal to B single views.** ``reset(seed=s)`` seeds game ``i`` with ``s + i`` (a list:
one seed per game; None continues every game's stream), and game ``i`` then replays
exactly ``gymnasium.make(id).reset(seed=s + i)`` followed by unseeded resets, as
``SyncVectorEnv`` over the single view does: observations, rewards, flags and infos are
the same values of the same dtypes, key for key (tested against ``SyncVectorEnv``).

**Auto-reset: ``AutoresetMode.SAME_STEP``** (``metadata["autoreset_mode"]``), because the
cores reset a finished game inside the step that ends it. When game ``i`` ends, row ``i``
of the returned observation is already the first observation of its next episode; its
last observation is ``infos["final_obs"][i]`` (an object array of B entries, None for
games that did not end) and the info of its last step is row ``i`` of
``infos["final_info"]``; ``infos["_final_obs"]`` / ``infos["_final_info"]`` are bool[B]
masks. Gymnasium's vector wrappers that support SAME_STEP (e.g. ``RecordEpisodeStatistics``)
work; ``VectorObservationWrapper`` s refuse it (Gymnasium's rule: they could not transform
``final_obs``).

**Infos** are batched as Gymnasium batches them: each key of the single view's info
becomes an array with B rows and a mask ``"_" + key`` of the games that carry it this
step (a game that ended carries its reset info, its step info is in ``final_info``; a key
that no game carries is absent).

Shapes, B games:

- Catch: obs ``uint8[B, 1, N, N]`` (``copy=False``: the core's read-only buffers, updated in
  place, valid until the next call), actions ``int[B]`` in {0, 1, 2}, rewards ``float64[B]``;
  infos ``agent_rewards: float32[B, 2]`` (both entries the flat reward).
- Pac-Boy: obs ``uint8[B, 4, 11, 11]`` or, with ``obs_type="features"``, ``uint8[B, 17252]``;
  actions ``int[B]`` in {0, 1, 2, 3}; rewards ``float64[B]``; infos ``active_agents:
  bool[B, 77]``, ``agent_rewards: float32[B, 77]`` and, for features, ``active_features``
  (object[B] of int64[K] arrays).

Both: ``terminations, truncations: bool[B]``. Bad actions raise ``ValueError`` /
``TypeError`` before any game moves. These batched views do not render
(``render_mode=None`` only; use ``vectorization_mode="sync"`` for frames).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from soc_envs.core import catch, pac_boy, pac_boy_soc
from soc_envs.core import pac_boy_maze as maze
from soc_envs.core._validate import check_choice, check_int
from soc_envs.core.catch import CatchConfig
from soc_envs.envs.catch import UNSET, catch_config
from soc_envs.vector import CatchVectorEnv, PacBoyVectorEnv

Seed = int | Sequence[int | None] | None


def _objects(num_envs: int, rows: np.ndarray, values: Any) -> np.ndarray:
    """object[B]: ``values[k]`` at ``rows[k]``, None elsewhere (Gymnasium's ``final_obs`` layout)."""
    # np.fromiter makes the object array of row views in C: 3x a Python loop of item assignments
    # (about 250 vs 770 us for 1024 Catch screens, the end of every 23rd step at B = 1024)
    views = np.fromiter(values, dtype=object, count=len(rows))
    if len(rows) == num_envs:  # every game ended (all of Catch's, together): no None to fill in
        return views
    out = np.full(num_envs, None, dtype=object)
    out[rows] = views
    return out


class _FlatVectorEnv(VectorEnv):
    """What both batched flat views share: spaces, seeding and the SAME_STEP info layout.

    Subclasses build ``self._core`` (a :mod:`soc_envs.vector` env) and implement
    ``_reset(seed)`` and ``_step(actions)`` (the user's actions: the core's ``step_flat``
    checks them, before any game moves).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, core: Any, single_observation_space: spaces.Space, num_actions: int, render_mode: Any) -> None:
        if render_mode is not None:
            raise ValueError(
                f"the batched flat views do not render (render_mode must be None, got {render_mode!r}); "
                "for frames use gymnasium.make_vec(..., vectorization_mode='sync', render_mode=...)"
            )
        self._core = core
        self.num_envs = core.num_envs
        self.render_mode = None
        self.single_observation_space = single_observation_space
        self.single_action_space = spaces.Discrete(num_actions)
        self.observation_space = batch_space(single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._every_game = np.ones(self.num_envs, dtype=bool)  # copied for each all-True mask: 4x np.ones

    @property
    def backend(self) -> str:
        """Who runs the step: ``"numba"`` or ``"numpy"`` (see :mod:`soc_envs.kernels`)."""
        return self._core.backend

    def reset(self, *, seed: Seed = None, options: dict | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start B episodes, game ``i`` seeded ``seed + i`` (a list: one seed per game): (obs, infos)."""
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        return self._reset(seed)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step all B games with ``actions`` (int[B] flat actions); finished games reset in the same call.

        Returns:
            ``(obs, rewards float64[B], terminations bool[B], truncations bool[B], infos)``
            (see the module docs for the infos).

        Raises:
            ValueError: before the first ``reset``, or ``actions`` of the wrong shape or out of range.
            TypeError: ``actions`` are not integers.
        """
        return self._step(actions)

    def _infos(
        self,
        done: np.ndarray,
        every: dict[str, np.ndarray],
        going_only: dict[str, np.ndarray],
        final_obs: np.ndarray | None = None,
        final_info: dict[str, np.ndarray] | None = None,
    ) -> dict[str, Any]:
        """A step's (or a reset's) infos as ``SyncVectorEnv`` lays them out in SAME_STEP mode.

        Args:
            done: bool[B], the games that ended at this step.
            every: keys that every game carries, B rows each (a game that ended carries its
                reset info's value, one that goes on its step info's).
            going_only: keys of the step info only, B rows each: a game that ended carries
                its reset info instead, so its row is zeroed (in place: pass arrays of this
                step that nothing else holds) and masked out (and the key dropped if every
                game ended).
            final_obs: the last observations of the games that ended, R rows in the order
                of ``np.flatnonzero(done)``; None when no game ended.
            final_info: the step info of those games, R rows per key (object arrays keep
                their objects; fresh arrays, handed out as they are when every game ended).
        """
        b, every_game = self.num_envs, self._every_game
        infos: dict[str, Any] = {}
        for key, values in every.items():
            infos[key], infos[f"_{key}"] = values, every_game.copy()
        if final_obs is None:
            for key, values in going_only.items():
                infos[key], infos[f"_{key}"] = values, every_game.copy()
            return infos
        going, rows = ~done, np.flatnonzero(done)
        if going.any():
            for key, values in going_only.items():
                values[rows] = 0  # in place: the caller's fresh array (a copy cost 315 KB a step on Pac-Boy)
                infos[key], infos[f"_{key}"] = values, going
        last: dict[str, Any] = {}
        for key, values in (final_info or {}).items():
            if values.dtype == object:
                last[key] = _objects(b, rows, values)
            elif len(rows) == b:
                last[key] = values  # every game ended: the R rows are the B rows (values is the caller's fresh array)
            else:
                last[key] = np.zeros((b, *values.shape[1:]), dtype=values.dtype)
                last[key][rows] = values
            last[f"_{key}"] = done.copy()
        infos["final_obs"], infos["_final_obs"] = _objects(b, rows, final_obs), done.copy()
        infos["final_info"], infos["_final_info"] = last, done.copy()
        return infos


class CatchFlatVectorEnv(_FlatVectorEnv):
    """B games of ``soc_envs/Catch-v0`` in one call (see the module docs).

    Args:
        num_envs: B (>= 1).
        size, max_cycles, config: as for :class:`~soc_envs.envs.flat.CatchFlatEnv`.
        copy: fresh observation arrays each call (True, Gymnasium's default) or the core's
            own read-only buffers, updated in place (False: the fastest; copy what you keep).
        backend: ``"auto"``, ``"numpy"`` or ``"numba"`` (:mod:`soc_envs.kernels`); the same
            results bit for bit either way.
        render_mode: None only.
    """

    def __init__(
        self,
        num_envs: int,
        size: int = UNSET,
        max_cycles: int | None = UNSET,
        config: CatchConfig | None = None,
        copy: bool = True,
        backend: str = "auto",
        render_mode: str | None = None,
    ) -> None:
        if max_cycles is not UNSET and max_cycles is not None:
            check_int("max_cycles", max_cycles, minimum=1)  # the error names the view's parameter
        self.config = catch_config(config, size=size, max_steps=max_cycles)
        fields = dataclasses.asdict(self.config)
        fields["max_cycles"] = fields.pop("max_steps")
        core = CatchVectorEnv(num_envs, copy=copy, backend=backend, **fields)
        n = self.config.size
        super().__init__(core, spaces.Box(0, 1, shape=(1, n, n), dtype=np.uint8), catch.NUM_ACTIONS, render_mode)

    def _reset(self, seed: Seed) -> tuple[np.ndarray, dict[str, Any]]:
        observations, _ = self._core.reset(seed=seed)
        return observations["high_0"], {}

    def _step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        # the high agent's messages (0) change only the SoC rewards, never the flat game
        observations, _, terminated, truncated, core_infos = self._core.step_flat(actions)
        reward = core_infos["flat_reward"]
        # the flat view's split: both entries the flat reward (two column writes: 2x np.repeat)
        agent_rewards = np.empty((self.num_envs, 2), dtype=np.float32)
        agent_rewards[:, 0] = reward
        agent_rewards[:, 1] = reward
        if "final_observation" in core_infos:
            done = terminated | truncated
            rows = np.flatnonzero(done)
            final = core_infos["final_observation"]["high_0"]
            if len(rows) < self.num_envs or not self._core.copy:
                # the rows of the games that ended; with copy=False a copy, since the core reuses
                # its buffer (with copy=True and every game ended, the step's fresh array is handed out)
                final = final[rows]
            infos = self._infos(
                done, {}, {"agent_rewards": agent_rewards}, final, {"agent_rewards": agent_rewards[rows]}
            )
        else:
            infos = {"agent_rewards": agent_rewards, "_agent_rewards": self._every_game.copy()}  # _infos' layout
        return observations["high_0"], reward.astype(np.float64), terminated, truncated, infos


class PacBoyFlatVectorEnv(_FlatVectorEnv):
    """B games of ``soc_envs/PacBoy-v0`` in one call (see the module docs).

    Args:
        num_envs: B (>= 1).
        obs_type, fruit_probability, fruit_reward, ghost_reward, max_cycles: as for
            :class:`~soc_envs.envs.flat.PacBoyFlatEnv`.
        backend: ``"auto"``, ``"numpy"`` or ``"numba"`` (:mod:`soc_envs.kernels`); the same
            results bit for bit either way.
        render_mode: None only.
    """

    def __init__(
        self,
        num_envs: int,
        obs_type: str = "image",
        fruit_probability: float = 0.5,
        fruit_reward: float = 1.0,
        ghost_reward: float = -10.0,
        max_cycles: int = 300,
        backend: str = "auto",
        render_mode: str | None = None,
    ) -> None:
        self.obs_type = check_choice("obs_type", obs_type, ("image", "features"))
        core = PacBoyVectorEnv(
            num_envs,
            backend=backend,
            fruit_probability=fruit_probability,
            fruit_reward=fruit_reward,
            ghost_reward=ghost_reward,
            max_cycles=check_int("max_cycles", max_cycles, minimum=1),
        )
        self.config = core.config
        self._image = pac_boy.image
        if core.backend == "numba":
            from soc_envs.kernels import pac_boy_image

            self._image = pac_boy_image.image  # the same bytes, without numpy's fancy indexing
        if self.obs_type == "image":
            space = spaces.Box(0, 1, shape=(4, maze.HEIGHT, maze.WIDTH), dtype=np.uint8)
        else:
            space = spaces.Box(0, 1, shape=(pac_boy_soc.NUM_FEATURES,), dtype=np.uint8)
        super().__init__(core, space, maze.NUM_ACTIONS, render_mode)

    def _observe(self, state: pac_boy.PacBoyState) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(obs of every game of ``state``, the info keys the observation brings: features' ``active_features``)."""
        if self.obs_type == "image":
            return self._image(state), {}
        b = state.pacboy.shape[0]
        env, feature = pac_boy_soc.active_features(state)  # sorted by game
        obs = np.zeros((b, pac_boy_soc.NUM_FEATURES), dtype=np.uint8)
        obs[env, feature] = 1
        ends = np.cumsum(np.bincount(env, minlength=b))
        return obs, {"active_features": _objects(b, np.arange(b), np.split(feature, ends[:-1]))}

    def _reset(self, seed: Seed) -> tuple[np.ndarray, dict[str, Any]]:
        _, core_infos = self._core.reset(seed=seed)
        obs, extra = self._observe(self._core.state)
        return obs, self._infos(
            np.zeros(self.num_envs, dtype=bool), {"active_agents": core_infos["active"], **extra}, {}
        )

    def _step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        core = self._core
        _, rewards, terminated, truncated, core_infos = core.step_flat(actions)  # the aggregator skipped
        done = terminated | truncated
        obs, extra = self._observe(core.state)  # after the resets: ended games show their next episode
        every, going_only = {"active_agents": core_infos["active"], **extra}, {"agent_rewards": rewards}
        if "final_observation" in core_infos:
            # the ended games' last states, rebuilt from the core's final local states (the
            # cells: fruit agents see Pac-Boy's, ghost agents pacboy * 76 + ghost) and agents (the fruit)
            rows = np.flatnonzero(done)
            local, active = core_infos["final_observation"][rows], core_infos["final_active"][rows]
            pacboy = local[:, 0]
            ghosts = local[:, pac_boy_soc.FIRST_GHOST :] - pacboy[:, None] * maze.NUM_CELLS
            last_state = pac_boy.PacBoyState(pacboy, ghosts, active[:, : maze.NUM_FRUITS], np.zeros_like(pacboy))
            final, final_extra = self._observe(last_state)
            last = {"active_agents": active, "agent_rewards": rewards[rows], **final_extra}
            infos = self._infos(done, every, going_only, final, last)
        else:
            infos = self._infos(done, every, going_only)
        return obs, core_infos["flat_reward"].astype(np.float64), terminated, truncated, infos

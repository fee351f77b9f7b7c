"""The paper's SoC tabular Q-learning for Pac-Boy, on the batched numpy core.

Agents (paper, "Pac-Boy", SoC setup): one per fruit slot, local state Pac-Boy's cell, +1
when its fruit is eaten, active only while its fruit is present; one per ghost, local
state (Pac-Boy cell, ghost cell), -10 per contact with its ghost. Tables:

- ``fruit_q``: float64[75, 76, 4], ``[slot, pacboy cell, action]``;
- ``ghost_q``: float64[G, 76, 76, 4], ``[table, pacboy cell, ghost cell, action]``, with
  G = 1 when ``share_ghost_table`` (the default: both ghost agents read and update the
  one table, the paper's intra-task transfer) and G = 2 otherwise.

The aggregator is the paper's: Q_sum(a) = sum over active fruit agents of
``fruit_q[slot, pacboy, a]`` + sum over ghosts of ``ghost_q[table(g), pacboy, ghost_g, a]``,
epsilon-greedy (0.1) on Q_sum, ties broken uniformly at random. Every agent that was
active at the start of a step learns off-policy from the action the aggregator took,
with Q-learning: lr 1 (fruit) and 0.1 (ghost), gamma 0.4 for all (paper's table).

Episode ends, as Q-learning targets **(decided)**:

- a fruit agent whose fruit is eaten at this step gets target r (its own episode ends:
  no bootstrap), even though the flat episode goes on;
- when the flat episode terminates (the last fruit eaten), every agent's target is r;
- at truncation (``max_steps``, 300) every agent bootstraps as usual: the time limit
  is not part of the agents' states, so it is not a terminal state of their MDPs;
- agents inactive at the start of a step (fruit already eaten) are not updated.

Batched updates **(decided)**: the B envs step together and every update of one batch
step is computed from the tables as they were before it (targets included). Where
several updates hit the same table entry (the shared ghost table when both ghosts
stand on one cell; several envs in the same situation), they are applied one after the
other in (env, agent) order, which :func:`sequential_update` does in closed form, so
B = 1 is exactly the paper's online Q-learning and a larger B never loses an update.

The training loop, evaluation, seeding and checkpoints are the driver's
(:class:`baselines.tabular.driver.PacBoyTableLearner`): the streams are the named children
of ``SeedSequence(seed)`` (:data:`baselines.tabular.driver.STREAMS`: training games,
exploration, pre-training games and actions, ``act``); evaluation phase k plays a fresh core
game seeded ``eval_seed_base + k`` exactly as ``pac_boy_v0.parallel_env()`` seeds itself in
``reset(seed=eval_seed_base + k)`` (its aggregator's tie stream included), the same games
as :mod:`baselines.linear.pac_boy`'s of the same seed. With the numba backend (the default
when numba is installed) training and evaluation run as the compiled loops of
:mod:`baselines.tabular.soc_pac_boy_kernels` instead, with the same results bit for bit
(tables, games, random streams).

Transfer (paper, "Transfer Learning"): :meth:`SoCTabularPacBoy.pretrain` trains the ghost
agents, the fruit agents or both with a uniformly random behaviour policy before the
full game. What the pre-trained agents do afterwards is ``after_pretrain``'s: with
``"keep_learning"`` (the default) every agent goes on learning in :meth:`~SoCTabularPacBoy.train`;
with ``"frozen"`` (one reading of the paper's "the remaining agents are trained") the
groups pre-trained so far keep their Q-values fixed, still acting in the aggregated
policy, and only the other agents learn. Freezing goes through the driver's choice of
the learning agents (:meth:`SoCTabularPacBoy._learning`), which the numba kernel gets as
two flags, so both backends freeze alike.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from baselines.common.atomic import atomic_writer
from baselines.common.checks import check_epsilon, check_gamma, check_lr
from baselines.common.training_schedule import PARALLEL
from baselines.tabular.driver import AutoResetGames, Episode, PacBoyTableLearner
from baselines.tabular.updates import sequential_update
from soc_envs.core import pac_boy_maze as maze
from soc_envs.core._validate import check_choice, check_int
from soc_envs.core.pac_boy import PacBoyState, PacBoyStep
from soc_envs.core.rng import BatchUniforms
from soc_envs.envs.pac_boy import FRUIT_AGENTS, GHOST_AGENTS, decomposition_spec
from soc_envs.kernels import resolve_backend

PRETRAIN_CHOICES = ("ghosts", "fruits", "both")
AFTER_PRETRAIN_CHOICES = ("keep_learning", "frozen")
"""What the agents pre-trained by :meth:`SoCTabularPacBoy.pretrain` do in :meth:`~SoCTabularPacBoy.train`."""
KEEP_LEARNING, FROZEN = AFTER_PRETRAIN_CHOICES
_FRUITS, _GHOSTS = frozenset(FRUIT_AGENTS), frozenset(GHOST_AGENTS)
_AGENTS_OF = {"fruits": _FRUITS, "ghosts": _GHOSTS}
"""The agents of each group of ``pretrained_groups``."""
_GROUPS_OF = {"ghosts": frozenset({"ghosts"}), "fruits": frozenset({"fruits"}), "both": frozenset(_AGENTS_OF)}
"""The groups :meth:`SoCTabularPacBoy.pretrain` trains, by its ``which``."""


class SoCTabularPacBoy(PacBoyTableLearner):
    """SoC tabular Q-learning on Pac-Boy: 75 fruit tables and 1 (shared) or 2 ghost tables.

    Args:
        seed, num_envs, max_steps, fruit_probability, eval_seed_base: see
            :class:`~baselines.tabular.driver.PacBoyTableLearner`.
        fruit_lr: fruit agents' learning rate, in (0, 1] (paper: 1).
        ghost_lr: ghost agents' learning rate, in (0, 1] (paper: 0.1).
        gamma: every agent's discount, in [0, 1] (paper: 0.4).
        epsilon: exploration on Q_sum during training, in [0, 1] (paper: 0.1).
        share_ghost_table: both ghost agents use and update one table (paper: yes).
        backend: ``"auto"`` (default: numba when installed, see
            :func:`soc_envs.kernels.resolve_backend`), ``"numpy"`` or ``"numba"``: how
            :meth:`train` and :meth:`evaluate` run. The numba kernels (:mod:`baselines.tabular.soc_pac_boy_kernels`)
            give the same tables, games and random streams bit for bit, so the backend is a
            runtime choice: it is not saved, and :meth:`load` takes it as an argument. The
            resolved name is ``self.backend``.
        after_pretrain: what the groups pre-trained by :meth:`pretrain` do in :meth:`train`
            (:data:`AFTER_PRETRAIN_CHOICES`): ``"keep_learning"`` (default) they learn on
            with the others; ``"frozen"``: their Q-values stay as pre-training left them
            (they still act in Q_sum) and only the other agents learn. A group counts as
            pre-trained from a ``pretrain(which, steps)`` call with ``steps > 0`` on
            (``pretrained_groups``; ``"both"`` is both groups); with no such call
            ``"frozen"`` changes nothing, and freezing both groups leaves nobody learning.
            Tables copied in by :meth:`load_tables` are not frozen. Saved with a checkpoint,
            as is ``pretrained_groups``.

    Raises:
        ValueError: ``after_pretrain`` is not one of :data:`AFTER_PRETRAIN_CHOICES` (before anything is built).
    """

    name = "soc_tabular"

    def __init__(
        self,
        seed: int,
        num_envs: int = 1,
        fruit_lr: float = 1.0,
        ghost_lr: float = 0.1,
        gamma: float = 0.4,
        epsilon: float = 0.1,
        share_ghost_table: bool = True,
        max_steps: int = 300,
        fruit_probability: float = 0.5,
        eval_seed_base: int | None = None,
        backend: str = "auto",
        after_pretrain: str = KEEP_LEARNING,
    ) -> None:
        if not isinstance(after_pretrain, str) or after_pretrain not in AFTER_PRETRAIN_CHOICES:
            raise ValueError(f"after_pretrain must be one of {AFTER_PRETRAIN_CHOICES}, got {after_pretrain!r}")
        self.after_pretrain = str(after_pretrain)  # a numpy str_ too: keep the plain str
        super().__init__(seed, num_envs, max_steps, fruit_probability, eval_seed_base, decomposition_spec().graph())
        self.fruit_lr = check_lr("fruit_lr", fruit_lr)
        self.ghost_lr = check_lr("ghost_lr", ghost_lr)
        self.gamma = check_gamma(gamma)
        self.epsilon = check_epsilon("epsilon", epsilon)
        if not isinstance(share_ghost_table, (bool, np.bool_)):
            raise TypeError(f"share_ghost_table must be a bool, got {type(share_ghost_table).__name__}")
        self.share_ghost_table = bool(share_ghost_table)
        self.backend = resolve_backend(backend)
        self.ghost_table_of = np.zeros(maze.NUM_GHOSTS, dtype=np.int64)
        """int64[2]: the ghost table each ghost agent uses."""
        if not self.share_ghost_table:
            self.ghost_table_of = np.arange(maze.NUM_GHOSTS, dtype=np.int64)
        cells, actions = maze.NUM_CELLS, maze.NUM_ACTIONS
        self.fruit_q = np.zeros((maze.NUM_FRUITS, cells, actions), dtype=np.float64)
        self.ghost_q = np.zeros((1 if self.share_ghost_table else maze.NUM_GHOSTS, cells, cells, actions))
        self.pretrain_steps = 0
        self.pretrained_groups: frozenset[str] = frozenset()
        """The groups pre-trained so far, ``"fruits"`` and / or ``"ghosts"`` (by :meth:`pretrain` with steps > 0)."""
        self._trainable = self._everyone  # who learns in train(): everyone but the frozen agents
        self._memo: tuple[PacBoyState, np.ndarray, np.ndarray] | None = None
        self._pretrain: AutoResetGames | None = None
        self._pretrain_explore: BatchUniforms | None = None
        # for the numba kernel: (lr, length) -> (1 - lr) ** arange, and its all -1 scratch per table
        self._powers: dict[tuple[float, int], np.ndarray] = {}
        self._heads: tuple[np.ndarray, np.ndarray] | None = None

    # -- training (numba) --------------------------------------------------------------------
    def train(self, steps: int) -> None:
        """Run ``steps`` training env steps (a multiple of ``num_envs``), learning at every step.

        With the numba backend, one compiled call runs them all (the same results as the
        driver's numpy loop, which runs for anything unusual: a subclass that changes acting
        or learning, replaced tables or streams).
        """
        steps = self._check_steps(steps)
        if self.backend != "numba" or not self._train_kernel(steps // self.num_envs):
            super().train(steps)

    def _train_kernel(self, batch_steps: int) -> bool:
        """Run ``batch_steps`` batch steps in the compiled ``train_kernel``; False if it cannot."""
        from baselines.tabular import soc_pac_boy_kernels
        from soc_envs.kernels import pac_boy as kernels
        from soc_envs.kernels.streams import stream

        if not self._plain_for_kernel():
            return False
        game, explore = stream(self._train.uniforms, maze.NUM_FRUITS), stream(self._explore, 2)
        state = self._train.state.copy()  # in place on copies: the old state object stays as it was
        if game is None or explore is None or not kernels.plain_state(state, self.num_envs):
            return False
        config, b = self.config, self.num_envs
        settings = (float(config.fruit_probability), int(config.max_steps), config.fruit_reward, config.ghost_reward)
        settings += (self.epsilon, self.gamma, self.fruit_lr, self.ghost_lr)
        tables = (self.fruit_q, self.ghost_q, self.ghost_table_of)
        powers = self._keep_powers(self.fruit_lr, maze.NUM_FRUITS * b), self._keep_powers(self.ghost_lr, 2 * b)
        state_arrays = (state.pacboy, state.ghosts, state.fruits, state.t)
        heads = self._heads
        if heads is None or heads[0].size != self.fruit_q.size or heads[1].size != self.ghost_q.size:
            heads = self._heads = tuple(np.full(q.size, -1, dtype=np.int64) for q in (self.fruit_q, self.ghost_q))
        learning = self._learning()  # the schedule is parallel (checked): the same agents at every step
        learn = (not _FRUITS.isdisjoint(learning), not _GHOSTS.isdisjoint(learning))
        soc_pac_boy_kernels.train_kernel(
            batch_steps, state_arrays, *game, *explore, tables, settings, learn, *powers, heads
        )
        self._train.state, self._memo = state, None
        self.env_steps += batch_steps * b
        return True

    def _play_greedy(self, game: AutoResetGames, ties: BatchUniforms, steps: int) -> list[Episode]:
        """The evaluation loop; with the numba backend one compiled call (the same episodes, bit for bit)."""
        if self.backend != "numba":
            return super()._play_greedy(game, ties, steps)
        from baselines.tabular import soc_pac_boy_kernels
        from soc_envs.kernels import pac_boy as kernels
        from soc_envs.kernels.streams import stream

        game_stream, tie_stream = stream(game.uniforms, maze.NUM_FRUITS), stream(ties, 1)
        rewards = kernels.rewards(self.config)
        usual = game_stream is not None and tie_stream is not None and rewards is not None
        if not usual or not self._plain_for_kernel(acting_only=True) or not kernels.plain_state(game.state, 1):
            return super()._play_greedy(game, ties, steps)

        state = game.state  # a fresh game of evaluate()'s own, played in place
        arrays = (state.pacboy, state.ghosts, state.fruits, state.t)
        tables = (self.fruit_q, self.ghost_q, self.ghost_table_of)
        settings = (float(self.config.fruit_probability), int(self.config.max_steps), rewards)
        scores, stats = soc_pac_boy_kernels.evaluate_kernel(steps, arrays, *game_stream, *tie_stream, tables, settings)
        names = list(self._episode_start(state))  # the kernel's statistics, in its order
        return [
            Episode(score, length, dict(zip(names, row, strict=True)))
            for score, (length, *row) in zip(scores.tolist(), stats.tolist(), strict=True)
        ]

    def _plain_for_kernel(self, acting_only: bool = False) -> bool:
        """Whether the kernels do what the numpy loops would: our own methods, tables and streams as built.

        ``acting_only``: for evaluation (the greedy policy), not training.
        """
        cls = type(self)
        # the game, the greedy policy and the statistics the kernels reproduce
        own = ("_reset", "_reset_rows", "_step", "_behave", "_acting_q_values", "q_values", "_q_sum", "_q_one")
        own += ("_ghost_rows", "_active_fruits", "_episode_start", "_episode_step")
        if not acting_only:
            own += ("_epsilon", "_learning", "_learn", "_update", "_update_one")
        if any(getattr(cls, name) is not getattr(SoCTabularPacBoy, name) for name in own):
            return False
        if not acting_only and (type(self._train) is not AutoResetGames or self.schedule.kind != PARALLEL):
            return False
        cells, actions = maze.NUM_CELLS, maze.NUM_ACTIONS
        expected = (
            (self.fruit_q, (maze.NUM_FRUITS, cells, actions), np.float64),
            (self.ghost_q, (1 if self.share_ghost_table else maze.NUM_GHOSTS, cells, cells, actions), np.float64),
            (self.ghost_table_of, (maze.NUM_GHOSTS,), np.int64),
        )
        for array, shape, dtype in expected:
            if type(array) is not np.ndarray or array.shape != shape or array.dtype != dtype:
                return False
            if not array.flags.c_contiguous or not array.flags.writeable:
                return False
        if self.ghost_table_of.min() < 0 or self.ghost_table_of.max() >= self.ghost_q.shape[0]:
            return False
        # float rewards only: the numpy learner's Python arithmetic on an int reward (B = 1) keeps ints
        config = self.config
        floats = all(isinstance(v, float) for v in (config.fruit_reward, config.ghost_reward, self.epsilon))
        return floats and isinstance(config.max_steps, (int, np.integer))

    def _keep_powers(self, lr: float, count: int) -> np.ndarray:
        """``(1 - lr) ** np.arange(count + 1)``, as ``sequential_update`` computes its powers (cached)."""
        key = (lr, count)
        if key not in self._powers:
            self._powers[key] = (1.0 - lr) ** np.arange(count + 1)
        return self._powers[key]

    @classmethod
    def load(cls, path: str | Path, backend: str = "auto") -> SoCTabularPacBoy:
        """Rebuild a learner written by :meth:`save` (it continues bit for bit), training with ``backend``."""
        backend = resolve_backend(backend)  # bad values raise before the file is read
        learner = super().load(path)
        learner.backend = backend
        return learner

    # -- acting ----------------------------------------------------------------------------
    def q_values(self, state: PacBoyState) -> np.ndarray:
        """float64[B, 4]: Q_sum over the active fruit agents and both ghost agents."""
        return self._q_sum(state, *_nonzero(state.fruits))

    def _q_sum(self, state: PacBoyState, env: np.ndarray, slot: np.ndarray) -> np.ndarray:
        """:meth:`q_values` from the active fruit agents ``(env, slot)`` (``np.nonzero(state.fruits)``).

        ``einsum("bs,sba->ba", fruits, fruit_q[:, pacboy])`` sums each env's fruit agents
        one after the other in slot order, from 0.0; so does ``np.bincount`` with weights
        (it adds its inputs in order), here over the active agents only. (``add.reduceat``
        sums long runs pairwise: other bits.)
        """
        batch, pac = state.pacboy.shape[0], state.pacboy
        if batch == 1:
            return self._q_one(state, slot)
        rows = np.take(self.fruit_q.reshape(-1, maze.NUM_ACTIONS), slot * maze.NUM_CELLS + pac[env], axis=0)
        fruit = np.empty((batch, maze.NUM_ACTIONS))
        for a in range(maze.NUM_ACTIONS):
            fruit[:, a] = np.bincount(env, weights=rows[:, a], minlength=batch)
        ghost = self._ghost_rows(state.pacboy, state.ghosts)  # [B, 2, 4]
        return fruit + ghost.sum(axis=1)

    def _ghost_rows(self, pacboy: np.ndarray, ghosts: np.ndarray) -> np.ndarray:
        """float64[B, 2, 4]: ``ghost_q[ghost_table_of, pacboy[:, None], ghosts]``, by one flat take."""
        cells = maze.NUM_CELLS
        row = (self.ghost_table_of * cells + pacboy[:, None]) * cells + ghosts
        return np.take(self.ghost_q.reshape(-1, maze.NUM_ACTIONS), row, axis=0)

    def _q_one(self, state: PacBoyState, slot: np.ndarray) -> np.ndarray:
        """:meth:`_q_sum` for B = 1: numpy's sums (each from 0.0, in order), fewer calls."""
        pac = int(state.pacboy[0])
        cells, actions = maze.NUM_CELLS, maze.NUM_ACTIONS
        rows = self.fruit_q.reshape(maze.NUM_FRUITS, cells * actions)[slot, pac * actions : (pac + 1) * actions]
        ghost_q = self.ghost_q.reshape(-1)
        ghost = [0.0] * actions
        for table, cell in zip(self.ghost_table_of.tolist(), state.ghosts[0].tolist(), strict=True):
            start = ((table * cells + pac) * cells + cell) * actions
            ghost = [g + q for g, q in zip(ghost, ghost_q[start : start + actions].tolist(), strict=True)]
        return (np.add.reduce(rows, axis=0) + ghost)[None]  # rows.sum(axis=0), without the wrapper

    def _active_fruits(self, state: PacBoyState) -> tuple[np.ndarray, np.ndarray]:
        # Training asks for the active fruit agents of each state twice (acting, then
        # learning); the core never mutates a state it returned, so remembering the
        # last one by identity is safe there (as in baselines.linear.pac_boy).
        if self._memo is None or self._memo[0] is not state:
            self._memo = (state, *_nonzero(state.fruits))
        return self._memo[1], self._memo[2]

    def _acting_q_values(self, state: PacBoyState) -> np.ndarray:
        return self._q_sum(state, *self._active_fruits(state))

    def act(self, observations: dict[str, Any], explore: bool = False) -> dict[str, np.ndarray]:
        """Each live agent's Q-values, float32[4], for ``pac_boy_v0.parallel_env(action_type="q_values")``.

        ``observations`` is that env's dict (``obs_type="index"``). A fruit agent whose
        observation is its own fruit's cell has just had its fruit eaten (Pac-Boy eats
        on arrival), so it is finished and gets no entry; the env's default ``sum``
        aggregator then plays this learner's greedy policy.

        Raises:
            ValueError: ``explore=True``: in SoC the aggregator explores, not the agents;
                build the env with ``aggregator=SumQ(epsilon=0.1)`` for the training policy.
        """
        if explore:
            raise ValueError("SoC agents submit Q-values; exploration belongs to the env's aggregator (epsilon=)")
        out = {}
        for agent, obs in observations.items():
            kind, _, number = agent.partition("_")
            i = int(number)
            if kind == "fruit":
                pac = int(obs)
                if pac == maze.FRUIT_CELLS[i]:
                    continue
                out[agent] = self.fruit_q[i, pac].astype(np.float32)
            elif kind == "ghost":
                out[agent] = self.ghost_q[self.ghost_table_of[i], int(obs[0]), int(obs[1])].astype(np.float32)
            else:
                raise ValueError(f"unknown Pac-Boy agent {agent!r}")
        return out

    # -- learning --------------------------------------------------------------------------
    def _epsilon(self) -> float:
        return self.epsilon

    def _learning(self) -> frozenset[str]:
        """The agents that learn at the next training step: the schedule's, less the frozen ones.

        With ``after_pretrain="frozen"`` the groups of ``pretrained_groups`` are left out
        (possibly everyone: then nobody learns); otherwise this is the driver's set itself.
        """
        learning = super()._learning()
        if learning is self._everyone:  # parallel: one set, computed when the frozen groups change
            return self._trainable
        return learning & self._trainable

    def _learn(self, state: PacBoyState, actions: np.ndarray, outcome: PacBoyStep, learning: frozenset[str]) -> None:
        """Update the fruit agents if ``learning`` holds any, the ghost agents likewise.

        Pac-Boy's agents learn in parallel (``learning`` is :meth:`_learning`'s: all of them,
        less any frozen group); :meth:`pretrain` passes one kind or both.
        """
        fruits, ghosts = not _FRUITS.isdisjoint(learning), not _GHOSTS.isdisjoint(learning)
        self._update(state, actions, outcome, fruits, ghosts)

    def _update(self, state: PacBoyState, actions: np.ndarray, outcome: PacBoyStep, fruits: bool, ghosts: bool) -> None:
        """One batch step of Q-learning of the fruit agents (``fruits``) and the ghost agents (``ghosts``)."""
        if actions.shape[0] == 1:
            self._update_one(state, int(actions[0]), outcome, fruits, ghosts)
            return
        nxt = outcome.state
        if fruits:
            b, slot = self._active_fruits(state)  # agents active at the start of the step
            eaten = outcome.eaten[b] == slot
            after = np.take(self.fruit_q.reshape(-1, maze.NUM_ACTIONS), slot * maze.NUM_CELLS + nxt.pacboy[b], axis=0)
            bootstrap = np.where(eaten | outcome.terminated[b], 0.0, _max_over_actions(after))
            target = self.config.fruit_reward * eaten + self.gamma * bootstrap
            index = (slot * maze.NUM_CELLS + state.pacboy[b]) * maze.NUM_ACTIONS + actions[b]
            # one env's fruit agents own distinct slots, so only several envs can repeat an entry
            sequential_update(self.fruit_q.reshape(-1), index, target, self.fruit_lr, distinct=self.num_envs == 1)
        if ghosts:
            table, cells = self.ghost_table_of, maze.NUM_CELLS  # table broadcasts over [B, 2]
            after = _max_over_actions(self._ghost_rows(nxt.pacboy, nxt.ghosts))
            bootstrap = np.where(outcome.terminated[:, None], 0.0, after)
            target = self.config.ghost_reward * outcome.contact + self.gamma * bootstrap
            index = ((table * cells + state.pacboy[:, None]) * cells + state.ghosts) * maze.NUM_ACTIONS
            index = index + actions[:, None]
            sequential_update(self.ghost_q.reshape(-1), index.reshape(-1), target.reshape(-1), self.ghost_lr)

    def _update_one(self, state: PacBoyState, action: int, outcome: PacBoyStep, fruits: bool, ghosts: bool) -> None:
        """:meth:`_update` for B = 1: the same arithmetic, in fewer numpy calls (ghosts on Python floats)."""
        cells, actions = maze.NUM_CELLS, maze.NUM_ACTIONS
        pac, after_pac = int(state.pacboy[0]), int(outcome.state.pacboy[0])
        terminated = bool(outcome.terminated[0])
        if fruits:
            slot = self._active_fruits(state)[1]
            reward, by_slot = self.config.fruit_reward, self.fruit_q.reshape(maze.NUM_FRUITS, cells * actions)
            if terminated:
                target = np.full(slot.size, reward * False + self.gamma * 0.0)
            else:
                after = by_slot[slot, after_pac * actions : (after_pac + 1) * actions]
                target = reward * False + self.gamma * np.maximum.reduce(after, axis=1)  # after.max(axis=1)
            eaten = int(outcome.eaten[0])
            if eaten >= 0:  # an active agent's own fruit: its episode ends, no bootstrap
                target[np.searchsorted(slot, eaten)] = reward * True + self.gamma * 0.0
            column = by_slot[:, pac * actions + action]  # a view: fruit_q[:, pac, action]
            keep = 1.0 - self.fruit_lr
            column[slot] = keep * column[slot] + self.fruit_lr * target  # distinct entries: one per slot
        if ghosts:
            table, lr = self.ghost_q.reshape(-1), self.ghost_lr
            index, target = [], []
            after_ghosts, contact = outcome.state.ghosts[0].tolist(), outcome.contact[0].tolist()
            for g, (t, cell) in enumerate(zip(self.ghost_table_of.tolist(), state.ghosts[0].tolist(), strict=True)):
                bootstrap = 0.0
                if not terminated:
                    start = ((t * cells + after_pac) * cells + after_ghosts[g]) * actions
                    bootstrap = _max_py(table[start : start + actions].tolist())
                target.append(self.config.ghost_reward * contact[g] + self.gamma * bootstrap)
                index.append(((t * cells + pac) * cells + cell) * actions + action)
            if len(set(index)) < len(index):  # both ghosts on one entry: compose them in order
                sequential_update(table, np.array(index), np.array(target), lr)
            else:
                keep = 1.0 - lr
                for i, value in zip(index, target, strict=True):
                    table[i] = keep * table.item(i) + lr * value

    # -- transfer --------------------------------------------------------------------------
    def pretrain(self, which: str, steps: int) -> None:
        """Train only the ``which`` tables ("ghosts", "fruits" or "both") for ``steps`` env steps.

        The behaviour policy is uniformly random (paper, "Transfer Learning"); the games
        and the random actions come from streams of their own, so pre-training neither
        moves the training envs nor counts in ``env_steps`` (it counts in
        ``pretrain_steps``). With a random policy neither kind of agent affects the
        other's transitions, so "both" trains them as separately as the paper's
        "separately pre-trained fruit and ghost agents".

        With ``steps > 0`` the ``which`` groups join ``pretrained_groups``: under
        ``after_pretrain="frozen"`` they learn no more in :meth:`train` (pre-training
        them again still trains them).
        """
        which = check_choice("which", which, PRETRAIN_CHOICES)
        steps = self._check_steps(steps)
        self._start_pretraining()
        learning = {"ghosts": _GHOSTS, "fruits": _FRUITS, "both": self._everyone}[which]
        if steps:
            self._set_pretrained(self.pretrained_groups | _GROUPS_OF[which])
        uniform = np.full(self.num_envs, maze.NUM_ACTIONS)
        for _ in range(steps // self.num_envs):
            state = self._pretrain.state
            actions = self._pretrain_explore.choice(uniform)
            outcome = self._pretrain.step(actions)
            self._learn(state, actions, outcome, learning)
            self.pretrain_steps += self.num_envs

    def _set_pretrained(self, groups: frozenset[str]) -> None:
        """Record the pre-trained ``groups`` and, when frozen, take their agents out of :meth:`_learning`."""
        self.pretrained_groups = frozenset(groups)
        self._trainable = self._everyone
        if self.after_pretrain == FROZEN:
            for group in self.pretrained_groups:
                self._trainable = self._trainable - _AGENTS_OF[group]

    def _start_pretraining(self) -> None:
        """Build the pre-training games and their action stream, once."""
        if self._pretrain is None:
            self._pretrain = self._games(self._streams.generators("pretrain", self.num_envs))
            self._pretrain_explore = BatchUniforms(self._streams.generators("pretrain_explore", self.num_envs))

    def save_tables(self, path: str | Path) -> None:
        """Write ``fruit_q`` and ``ghost_q`` to ``path`` (``.npz`` content, written atomically)."""
        with atomic_writer(path, "wb") as handle:
            np.savez(handle, fruit_q=self.fruit_q, ghost_q=self.ghost_q)

    def load_tables(self, path: str | Path, which: str = "both") -> None:
        """Copy the ``which`` tables ("ghosts", "fruits" or "both") from a :meth:`save_tables` file.

        A shared ghost table loads into an unshared learner as both of its tables; two
        ghost tables cannot load into a shared learner (ValueError: which one?).
        """
        which = check_choice("which", which, PRETRAIN_CHOICES)
        with np.load(path, allow_pickle=False) as data:
            fruit_q, ghost_q = data["fruit_q"], data["ghost_q"]
        if fruit_q.shape != self.fruit_q.shape or ghost_q.shape[1:] != self.ghost_q.shape[1:]:
            raise ValueError(f"{path}: tables of shapes {fruit_q.shape}, {ghost_q.shape} are not Pac-Boy's")
        if which != "ghosts":
            self.fruit_q[...] = fruit_q
        if which != "fruits":
            if ghost_q.shape[0] > self.ghost_q.shape[0]:
                raise ValueError(f"{path} holds {ghost_q.shape[0]} ghost tables; this learner shares one")
            self.ghost_q[...] = ghost_q  # broadcasts a shared table to both

    # -- checkpoints ------------------------------------------------------------------------
    def _config(self) -> dict[str, Any]:
        return {
            **self._base_config(),
            "fruit_lr": self.fruit_lr,
            "ghost_lr": self.ghost_lr,
            "gamma": self.gamma,
            "epsilon": self.epsilon,
            "share_ghost_table": self.share_ghost_table,
            # only when not the default: the config (and checkpoint) of a default learner stays as it was
            **({"after_pretrain": self.after_pretrain} if self.after_pretrain != KEEP_LEARNING else {}),
        }

    def _arrays(self) -> dict[str, np.ndarray]:
        return {"fruit_q": self.fruit_q, "ghost_q": self.ghost_q}

    def _extra_state(self) -> dict[str, Any]:
        pretraining = None
        if self._pretrain is not None:
            pretraining = {"games": self._pretrain.state_dict(), "explore": self._pretrain_explore.state_dict()}
        groups = sorted(self.pretrained_groups)
        return {"pretrain_steps": self.pretrain_steps, "pretraining": pretraining, "pretrained_groups": groups}

    def _load_extra_state(self, extra: dict[str, Any]) -> None:
        self.pretrain_steps = check_int("pretrain_steps", extra["pretrain_steps"], minimum=0)
        groups = extra.get("pretrained_groups", [])  # absent from checkpoints older than after_pretrain
        if not isinstance(groups, list) or not all(isinstance(g, str) and g in _AGENTS_OF for g in groups):
            raise ValueError(f"pretrained_groups {groups!r} are not among {sorted(_AGENTS_OF)}")
        self._set_pretrained(frozenset(groups))
        if extra["pretraining"] is not None:
            self._start_pretraining()
            self._pretrain.load_state_dict(extra["pretraining"]["games"])
            self._pretrain_explore.load_state_dict(extra["pretraining"]["explore"])


def _nonzero(fruits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.nonzero(fruits)`` of a bool[B, 75] array, (env, slot), from the cheaper 1-D flatnonzero."""
    if fruits.shape[0] == 1:
        slot = fruits[0].nonzero()[0]
        return np.zeros(slot.size, dtype=np.int64), slot
    flat = np.flatnonzero(fruits)
    env = flat // fruits.shape[1]
    return env, flat - env * fruits.shape[1]


def _max_over_actions(q: np.ndarray) -> np.ndarray:
    """``q.max(axis=-1)`` for float[..., 4] as a left fold of ``np.maximum`` over the action columns.

    The same values (NaN and signed zeros included, tested), without the reduction's
    per-row overhead on such a short axis.
    """
    best = q[..., 0]
    for a in range(1, q.shape[-1]):
        best = np.maximum(best, q[..., a])
    return best


def _max_py(values: list[float]) -> float:
    """``np.max`` of a few Python floats with numpy's rules (NaN wins; of equal values, the later)."""
    best = values[0]
    for v in values[1:]:
        best = best if best > v else v  # np.maximum(a, b) returns b when a == b (signed zeros)
    total = sum(values)
    if total != total and any(v != v for v in values):  # the sum is NaN whenever a value is
        return float("nan")
    return best

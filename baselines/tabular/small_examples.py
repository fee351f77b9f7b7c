"""Tabular (and linear) Q-learning for the paper's small examples, flat and SoC, on the batched cores.

Two learners on the one driver of every table learner
(:class:`baselines.tabular.driver.BatchedTableLearner`: B training games with auto-reset,
a :class:`~baselines.common.training_schedule.TrainingSchedule`, greedy evaluation on
fresh seeded games, exact checkpoints); each supplies its game's hooks:

- :class:`FruitCollectionQ` on fruit collection (:mod:`soc_envs.core.fruit_collection`):
  ``flat``: linear Q on the one-hot (robot cell, fruit j cell) blocks of every fruit
  slot still present, ``w``: float64[n, N*N, N*N, 9], which for one fruit *is* the
  flat tabular learner (10^4 states); the flat reward (+1 when all fruits are eaten).
  ``per_fruit``: one agent per fruit, Q[table, robot cell, fruit cell, 9], its own
  reward and its own episode end (its fruit eaten), the aggregator ``sum`` (the paper's
  Q_sum) or ``max`` (the most confident agent decides: "go for the closest fruit"),
  epsilon-greedy on the aggregate; agents learn off-policy from the aggregate's action.
  With ``share_tables`` (default) every fruit agent reads and updates one table
  (they are the same problem: intra-task transfer, as for Pac-Boy's ghosts).
  ``axes`` (one fruit): a horizontal agent Q[robot x, fruit x, 3] and a vertical agent
  Q[robot y, fruit y, 3], each epsilon-greedy on its own table; the flat action is the
  product. Their local MDPs have no terminal state, so they bootstrap through the end
  of the flat episode **(decided)**.
- :class:`FallingFruitQ` on falling fruit (:mod:`soc_envs.core.falling_fruit`):
  ``flat``: Q[fruit x, fruit y, body x, offset, 9]; ``acyclic`` / ``cyclic``: a body agent
  and an arm agent with the env's local states and rewards, each epsilon-greedy on its
  own table, the flat action their product. ``schedule`` chooses parallel learning or
  grouped coordinate descent (:mod:`baselines.common.training_schedule`); parallel on the cyclic
  graph warns.

Updates are the usual one-step Q-learning, ``Q += lr (target - Q)``, target ``r`` at a
terminal transition of the agent's own MDP, ``r + gamma max Q(s')`` otherwise
(truncation bootstraps: the time limit is not part of any local state). With B > 1 the
B transitions of a batch step are applied one after the other in env order, from
targets fixed beforehand (:func:`baselines.tabular.updates.sequential_update`); the flat
linear learner sums the B semi-gradient steps. B = 1 is the online learner.

Seeding and evaluation are the driver's: the named streams of ``seed``
(:data:`baselines.tabular.driver.STREAMS`: training games, exploration, ``act``);
evaluation phase k plays one fresh game seeded ``eval_seed_base + k`` (default
``1_000_000 * (seed + 1)``), with ties broken from a child stream of that game's
generator, as the envs' aggregators do.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from baselines.common.checks import check_epsilon, check_gamma, check_lr
from baselines.common.exploration import LinearSchedule
from baselines.common.training_schedule import PARALLEL
from baselines.tabular.driver import FLAT_AGENT, BatchedTableLearner, flat_graph
from baselines.tabular.updates import epsilon_greedy, sequential_update
from soc_envs.core import falling_fruit as ff
from soc_envs.core import fruit_collection as fc
from soc_envs.core._validate import check_choice, check_float, check_int
from soc_envs.core.rng import BatchUniforms
from soc_envs.envs.falling_fruit import decomposition_spec as falling_fruit_spec
from soc_envs.envs.fruit_collection import decomposition_spec as fruit_collection_spec


def _epsilon_schedule(initial: float, final: float, anneal_steps: int) -> LinearSchedule:
    return LinearSchedule(
        check_epsilon("epsilon_initial", initial),
        check_epsilon("epsilon_final", final),
        check_int("epsilon_anneal_steps", anneal_steps, minimum=0),
    )


# -- fruit collection ------------------------------------------------------------------------


FRUIT_DECOMPOSITIONS = ("flat", "per_fruit", "axes")
FRUIT_AGGREGATORS = ("sum", "max")


def shortest_tour(state: fc.FruitCollectionState) -> np.ndarray:
    """int64[B]: the fewest steps that eat every fruit present (king moves: Chebyshev distances).

    Exact, by trying every order of the fruits (n! orders; meant for n <= 7).
    """
    out = np.zeros(state.robot_x.shape[0], dtype=np.int64)
    for b in range(out.size):
        left = np.flatnonzero(state.present[b])
        cells = [(int(state.fruit_x[b, j]), int(state.fruit_y[b, j])) for j in left]
        best = math.inf
        for order in itertools.permutations(cells):
            here, total = (int(state.robot_x[b]), int(state.robot_y[b])), 0
            for cell in order:
                total += max(abs(cell[0] - here[0]), abs(cell[1] - here[1]))
                here = cell
            best = min(best, total)
        out[b] = best
    return out


class FruitCollectionQ(BatchedTableLearner):
    """Flat (tabular / linear) or SoC (per fruit, axes) Q-learning on fruit collection.

    Args:
        seed, num_envs, schedule, phase_steps, rounds, groups, eval_seed_base: see
            :class:`~baselines.tabular.driver.BatchedTableLearner` (the fruit collection graphs are independent:
            parallel is the natural schedule).
        num_fruits, size, max_steps: the game (:class:`FruitCollectionConfig`).
        decomposition: ``"flat"``, ``"per_fruit"`` or ``"axes"`` (one fruit).
        aggregator: ``per_fruit`` only: ``"sum"`` or ``"max"``.
        lr: learning rate in (0, 1] (deterministic local MDPs: 1 is exact for tables).
        gamma: every agent's discount in [0, 1].
        epsilon_initial, epsilon_final, epsilon_anneal_steps: linear exploration schedule
            (default: constant 0.1); per agent for ``axes``, on the aggregate otherwise.
        share_tables: ``per_fruit``: one table for every fruit agent.
    """

    name = "fruit_q"

    def __init__(
        self,
        seed: int,
        num_fruits: int = 1,
        decomposition: str = "flat",
        aggregator: str = "sum",
        size: int = 10,
        max_steps: int | None = 100,
        lr: float = 1.0,
        gamma: float = 0.9,
        epsilon_initial: float = 0.1,
        epsilon_final: float = 0.1,
        epsilon_anneal_steps: int = 0,
        share_tables: bool = True,
        num_envs: int = 1,
        schedule: str = PARALLEL,
        phase_steps: int = 10_000,
        rounds: int | None = None,
        groups: list[list[str]] | None = None,
        eval_seed_base: int | None = None,
    ) -> None:
        self.decomposition = str(check_choice("decomposition", decomposition, FRUIT_DECOMPOSITIONS))
        self.config = fc.FruitCollectionConfig(size=size, num_fruits=num_fruits, max_steps=max_steps)
        if decomposition == "flat":
            graph = flat_graph("fruit_collection/flat")
        else:
            graph = fruit_collection_spec(decomposition, self.config.num_fruits).graph()
        if decomposition == "axes" and self.config.num_fruits != 1:
            raise ValueError(f"the axes decomposition needs num_fruits=1, got {self.config.num_fruits}")
        super().__init__(seed, num_envs, graph, schedule, phase_steps, rounds, groups, eval_seed_base)
        self.aggregator = str(check_choice("aggregator", aggregator, FRUIT_AGGREGATORS))
        self.lr = check_lr("lr", lr)
        self.gamma = check_gamma(gamma)
        self.epsilon_schedule = _epsilon_schedule(epsilon_initial, epsilon_final, epsilon_anneal_steps)
        if not isinstance(share_tables, (bool, np.bool_)):
            raise TypeError(f"share_tables must be a bool, got {type(share_tables).__name__}")
        self.share_tables = bool(share_tables)
        n, cells, size = self.config.num_fruits, self.config.num_cells, self.config.size
        if decomposition == "flat":
            self._tables = {"w": np.zeros((n, cells, cells, fc.NUM_ACTIONS))}
        elif decomposition == "per_fruit":
            self._tables = {"q": np.zeros((1 if self.share_tables else n, cells, cells, fc.NUM_ACTIONS))}
        else:
            shape = (size, size, fc.AXIS_ACTIONS)
            self._tables = {"horizontal_0": np.zeros(shape), "vertical_0": np.zeros(shape)}
        self._table_of = np.zeros(n, dtype=np.int64) if self.share_tables else np.arange(n, dtype=np.int64)

    # -- the game --------------------------------------------------------------------------
    def _reset(self, uniforms: BatchUniforms) -> fc.FruitCollectionState:
        return fc.reset(self.config, uniforms)

    def _reset_rows(self, state: fc.FruitCollectionState, uniforms: BatchUniforms, rows: np.ndarray) -> None:
        fc.reset_rows(self.config, state, uniforms, rows)

    def _step(
        self, state: fc.FruitCollectionState, actions: np.ndarray, uniforms: BatchUniforms
    ) -> fc.FruitCollectionStep:
        return fc.step(self.config, state, actions[:, 0])  # deterministic: random only at reset

    def _episode_start(self, state: fc.FruitCollectionState) -> dict[str, float]:
        if self.config.num_fruits > 7:
            return {}
        return {"optimal_steps": float(shortest_tour(state)[0])}

    # -- values ----------------------------------------------------------------------------
    def _cells(self, state: fc.FruitCollectionState) -> tuple[np.ndarray, np.ndarray]:
        n = self.config.size
        return state.robot_y * n + state.robot_x, state.fruit_y * n + state.fruit_x

    def q_values(self, state: fc.FruitCollectionState) -> np.ndarray:
        """float64[B, 9]: flat Q (flat) or the aggregate (per_fruit) of each game of ``state``."""
        robot, fruit = self._cells(state)
        if self.decomposition == "flat":
            w = self._tables["w"]
            slots = np.arange(self.config.num_fruits)
            values = w[slots[None, :], robot[:, None], fruit]  # [B, n, 9]
            return np.where(state.present[:, :, None], values, 0.0).sum(axis=1)
        if self.decomposition == "per_fruit":
            values = self._tables["q"][self._table_of[None, :], robot[:, None], fruit]  # [B, n, 9]
            if self.aggregator == "sum":
                return np.where(state.present[:, :, None], values, 0.0).sum(axis=1)
            return np.where(state.present[:, :, None], values, -np.inf).max(axis=1)
        raise ValueError("the axes agents have partial actions: see q_tables()")

    def q_tables(self) -> dict[str, np.ndarray]:
        """``w`` (flat), ``q`` (per_fruit) or ``horizontal_0`` / ``vertical_0`` (axes): the live arrays."""
        return self._tables

    def _arrays(self) -> dict[str, np.ndarray]:
        return self._tables

    def _behave(self, state: fc.FruitCollectionState, epsilon: float, uniforms: BatchUniforms) -> np.ndarray:
        if self.decomposition != "axes":
            return epsilon_greedy(self.q_values(state), epsilon, uniforms)[:, None]
        h = self._tables["horizontal_0"][state.robot_x, state.fruit_x[:, 0]]
        v = self._tables["vertical_0"][state.robot_y, state.fruit_y[:, 0]]
        parts = np.stack([epsilon_greedy(h, epsilon, uniforms), epsilon_greedy(v, epsilon, uniforms)], axis=1)
        return fc.AXES_TABLE[parts[:, 0], parts[:, 1]][:, None]

    # -- learning --------------------------------------------------------------------------
    def _learn(
        self,
        state: fc.FruitCollectionState,
        actions: np.ndarray,
        outcome: fc.FruitCollectionStep,
        learning: frozenset[str],
    ) -> None:
        a = actions[:, 0]
        nxt = outcome.state
        if self.decomposition == "flat":
            rows = np.arange(a.size)
            q = self.q_values(state)[rows, a]
            bootstrap = np.where(outcome.terminated, 0.0, self.q_values(nxt).max(axis=1))
            delta = self.lr * (outcome.reward + self.gamma * bootstrap - q)
            robot, fruit = self._cells(state)
            b, j = np.nonzero(state.present)
            np.add.at(self._tables["w"], (j, robot[b], fruit[b, j], a[b]), delta[b])
            return
        if self.decomposition == "per_fruit":
            table = self._tables["q"]
            robot, fruit = self._cells(state)
            next_robot, _ = self._cells(nxt)
            b, j = np.nonzero(state.present)
            if len(learning) < self.config.num_fruits:  # coordinate descent over fruit agents
                keep = np.array([f"fruit_{k}" in learning for k in range(self.config.num_fruits)], dtype=bool)
                b, j = b[keep[j]], j[keep[j]]
            t = self._table_of[j]
            eaten = outcome.eaten[b, j]
            after = table[t, next_robot[b], fruit[b, j]].max(axis=1)
            target = eaten + self.gamma * np.where(eaten, 0.0, after)
            cells = self.config.num_cells
            index = ((t * cells + robot[b]) * cells + fruit[b, j]) * fc.NUM_ACTIONS + a[b]
            sequential_update(table.reshape(-1), index, target, self.lr)
            return
        h_part, v_part = a % 3, a // 3
        rewards = fc.axes_rewards(nxt)
        for k, (agent, coord, next_coord, goal, part) in enumerate(
            (
                ("horizontal_0", state.robot_x, nxt.robot_x, state.fruit_x[:, 0], h_part),
                ("vertical_0", state.robot_y, nxt.robot_y, state.fruit_y[:, 0], v_part),
            )
        ):
            if agent not in learning:
                continue
            table = self._tables[agent]
            # no terminal state in an axis agent's MDP: it always bootstraps
            target = rewards[:, k] + self.gamma * table[next_coord, goal].max(axis=1)
            size = self.config.size
            index = (coord * size + goal) * fc.AXIS_ACTIONS + part
            sequential_update(table.reshape(-1), index, target, self.lr)

    def act(self, observations: dict[str, Any], explore: bool = False) -> Any:
        """Actions for one observation dict of ``fruit_collection_v0.parallel_env`` (same size and fruits).

        ``per_fruit`` (env with the ``sum`` aggregator): each live agent's Q-values,
        float32[9]; ``axes``: each agent's partial action; ``flat``: the flat action for
        the per-fruit observations of every fruit still present (an int).
        """
        epsilon = self._epsilon() if explore else 0.0
        if self.decomposition == "axes":
            out = {}
            for agent, obs in observations.items():
                q = self._tables[agent][int(obs[0]), int(obs[1])][None]
                out[agent] = int(epsilon_greedy(q, epsilon, self._act_uniforms)[0])
            return out
        n = self.config.size

        def cells(obs: np.ndarray) -> tuple[int, int]:
            return int(obs[1]) * n + int(obs[0]), int(obs[3]) * n + int(obs[2])

        if self.decomposition == "per_fruit":
            if explore:
                raise ValueError("per_fruit agents submit Q-values; exploration belongs to the env's aggregator")
            out = {}
            for agent, obs in observations.items():
                j = int(agent.partition("_")[2])
                robot, fruit = cells(np.asarray(obs))
                out[agent] = self._tables["q"][self._table_of[j], robot, fruit].astype(np.float32)
            return out
        q = np.zeros(fc.NUM_ACTIONS)
        for agent, obs in observations.items():
            j = int(agent.partition("_")[2])
            robot, fruit = cells(np.asarray(obs))
            q += self._tables["w"][j, robot, fruit]
        return int(epsilon_greedy(q[None], epsilon, self._act_uniforms)[0])

    def _config(self) -> dict[str, Any]:
        s = self.epsilon_schedule
        return {
            **self._base_config(),
            **self._schedule_config(),
            "num_fruits": self.config.num_fruits,
            "decomposition": self.decomposition,
            "aggregator": self.aggregator,
            "size": self.config.size,
            "max_steps": self.config.max_steps,
            "lr": self.lr,
            "gamma": self.gamma,
            "epsilon_initial": s.initial,
            "epsilon_final": s.final,
            "epsilon_anneal_steps": s.anneal_steps,
            "share_tables": self.share_tables,
        }


# -- falling fruit ---------------------------------------------------------------------------


FALLING_DECOMPOSITIONS = ("flat", "acyclic", "cyclic")


class FallingFruitQ(BatchedTableLearner):
    """Flat or SoC (body + arm) tabular Q-learning on falling fruit, parallel or by coordinate descent.

    Tables (``q_tables()``): ``flat``: float64[W*H*W*(2R+1), 9] over (fruit x, fruit y,
    body x, offset); ``body_0`` (float64[W*H*W, 3] over (fruit x, fruit y, body x) in
    ``acyclic``, the full state in ``cyclic``) and ``arm_0`` (full state, 3 actions).

    Args:
        seed, num_envs, schedule, phase_steps, rounds, groups, eval_seed_base: see
            :class:`~baselines.tabular.driver.BatchedTableLearner` (default groups: ``body_0`` then ``arm_0``, the
            graph's learning order).
        decomposition: ``"flat"``, ``"acyclic"`` or ``"cyclic"``.
        width, height, reach: the game (:class:`FallingFruitConfig`).
        lr: learning rate in (0, 1].
        lr_decay: None (default) for the constant ``lr``; an exponent w in (0.5, 1] for
            the step size ``lr * n(s, a) ** -w`` of the n-th update of an entry (visit
            counts, saved with the tables), which makes the tables converge (Robbins-Monro)
            instead of fluctuating at the constant step size's noise floor.
        gamma: every agent's discount.
        epsilon: every agent's exploration (each agent explores on its own), in [0, 1].
    """

    name = "falling_fruit_q"

    def __init__(
        self,
        seed: int,
        decomposition: str = "acyclic",
        width: int = 10,
        height: int = 10,
        reach: int = 2,
        lr: float = 0.2,
        gamma: float = 0.9,
        epsilon: float = 0.1,
        lr_decay: float | None = None,
        num_envs: int = 1,
        schedule: str = PARALLEL,
        phase_steps: int = 10_000,
        rounds: int | None = None,
        groups: list[list[str]] | None = None,
        eval_seed_base: int | None = None,
    ) -> None:
        self.decomposition = str(check_choice("decomposition", decomposition, FALLING_DECOMPOSITIONS))
        self.config = ff.FallingFruitConfig(width=width, height=height, reach=reach)
        if decomposition == "flat":
            graph = flat_graph("falling_fruit/flat")
        else:
            graph = falling_fruit_spec(decomposition).graph()
        super().__init__(seed, num_envs, graph, schedule, phase_steps, rounds, groups, eval_seed_base)
        self.lr = check_lr("lr", lr)
        self.gamma = check_gamma(gamma)
        self.epsilon = check_epsilon("epsilon", epsilon)
        self.epsilon_schedule = LinearSchedule(self.epsilon, self.epsilon, 0)
        if lr_decay is not None:
            lr_decay = check_float("lr_decay", lr_decay, minimum=0.5, maximum=1.0, open_minimum=True)
        self.lr_decay = lr_decay
        w, h, r = self.config.width, self.config.height, self.config.reach
        full, body_only = w * h * w * (2 * r + 1), w * h * w
        if decomposition == "flat":
            self._tables = {FLAT_AGENT: np.zeros((full, ff.NUM_ACTIONS))}
        else:
            body_states = body_only if decomposition == "acyclic" else full
            self._tables = {"body_0": np.zeros((body_states, 3)), "arm_0": np.zeros((full, 3))}
        self._visits = {k: np.zeros(v.shape, dtype=np.int64) for k, v in self._tables.items()} if lr_decay else {}

    # -- the game --------------------------------------------------------------------------
    def _reset(self, uniforms: BatchUniforms) -> ff.FallingFruitState:
        return ff.reset(self.config, uniforms)

    def _reset_rows(self, state: ff.FallingFruitState, uniforms: BatchUniforms, rows: np.ndarray) -> None:
        ff.reset_rows(self.config, state, uniforms, rows)

    def _step(self, state: ff.FallingFruitState, actions: np.ndarray, uniforms: BatchUniforms) -> ff.FallingFruitStep:
        return ff.step(self.config, state, actions[:, 0], actions[:, 1])  # deterministic: random only at reset

    # -- values ----------------------------------------------------------------------------
    def state_index(self, state: ff.FallingFruitState, agent: str) -> np.ndarray:
        """int64[B]: the row of ``agent``'s table ("flat", "body_0", "arm_0") for each game of ``state``."""
        w, h, r = self.config.width, self.config.height, self.config.reach
        body = (state.fruit_x * h + state.fruit_y) * w + state.body_x
        if agent == "body_0" and self.decomposition == "acyclic":
            return body
        return body * (2 * r + 1) + state.offset + r

    def q_tables(self) -> dict[str, np.ndarray]:
        """The live tables by agent name."""
        return self._tables

    def _behave(self, state: ff.FallingFruitState, epsilon: float, uniforms: BatchUniforms) -> np.ndarray:
        if self.decomposition == "flat":
            flat = epsilon_greedy(self._tables[FLAT_AGENT][self.state_index(state, FLAT_AGENT)], epsilon, uniforms)
            return np.stack(ff.split(flat), axis=1)
        body = epsilon_greedy(self._tables["body_0"][self.state_index(state, "body_0")], epsilon, uniforms)
        arm = epsilon_greedy(self._tables["arm_0"][self.state_index(state, "arm_0")], epsilon, uniforms)
        return np.stack([body, arm], axis=1)

    def _learn(
        self, state: ff.FallingFruitState, actions: np.ndarray, outcome: ff.FallingFruitStep, learning: frozenset[str]
    ) -> None:
        if self.decomposition == "flat":
            agents = [(FLAT_AGENT, outcome.reward, ff.FLAT_TABLE[actions[:, 0], actions[:, 1]])]
        else:
            rewards = ff.agent_rewards(self.decomposition, outcome)
            agents = [("body_0", rewards[:, 0], actions[:, 0]), ("arm_0", rewards[:, 1], actions[:, 1])]
        for agent, reward, action in agents:
            if agent not in learning:
                continue
            table = self._tables[agent]
            after = table[self.state_index(outcome.state, agent)].max(axis=1)
            target = reward + self.gamma * np.where(outcome.terminated, 0.0, after)
            index = self.state_index(state, agent) * table.shape[1] + action
            if self.lr_decay is None:
                sequential_update(table.reshape(-1), index, target, self.lr)
            else:
                self._decaying_update(table.reshape(-1), self._visits[agent].reshape(-1), index, target)

    def _decaying_update(self, table: np.ndarray, visits: np.ndarray, index: np.ndarray, target: np.ndarray) -> None:
        # in env order: each round applies the first remaining update of every entry
        while index.size:
            entries, first = np.unique(index, return_index=True)
            visits[entries] += 1
            step = self.lr * visits[entries].astype(np.float64) ** -self.lr_decay
            table[entries] += step * (target[first] - table[entries])
            rest = np.ones(index.size, dtype=bool)
            rest[first] = False
            index, target = index[rest], target[rest]

    def _arrays(self) -> dict[str, np.ndarray]:
        return {**self._tables, **{f"{k}/visits": v for k, v in self._visits.items()}}

    def greedy_actions(self, agent: str) -> np.ndarray:
        """int64[S]: the first best action of every state of ``agent``'s table."""
        return np.argmax(self._tables[agent], axis=1)

    def act(self, observations: dict[str, Any] | np.ndarray, explore: bool = False) -> Any:
        """Actions for ``falling_fruit_v0.parallel_env(decomposition=...)`` observations (SoC: a dict).

        ``flat``: takes the full observation int[4] (fruit x, fruit y, body x, basket x)
        and returns the flat action.
        """
        epsilon = self.epsilon if explore else 0.0

        def index(obs: np.ndarray, agent: str) -> int:
            fx, fy, bx = (int(v) for v in obs[:3])
            basket = int(obs[3]) if obs.shape[0] > 3 else bx
            state = ff.FallingFruitState(
                *(np.array([v]) for v in (fx, fy, bx, basket - bx, 0)),
            )
            return int(self.state_index(state, agent)[0])

        if self.decomposition == "flat":
            obs = np.asarray(observations)
            q = self._tables[FLAT_AGENT][index(obs, FLAT_AGENT)][None]
            return int(epsilon_greedy(q, epsilon, self._act_uniforms)[0])
        out = {}
        for agent, obs in observations.items():
            q = self._tables[agent][index(np.asarray(obs), agent)][None]
            out[agent] = int(epsilon_greedy(q, epsilon, self._act_uniforms)[0])
        return out

    def _config(self) -> dict[str, Any]:
        return {
            **self._base_config(),
            **self._schedule_config(),
            "decomposition": self.decomposition,
            "width": self.config.width,
            "height": self.config.height,
            "reach": self.config.reach,
            "lr": self.lr,
            "lr_decay": self.lr_decay,
            "gamma": self.gamma,
            "epsilon": self.epsilon,
        }

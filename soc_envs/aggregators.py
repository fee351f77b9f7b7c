"""Aggregators: how the agents' outputs become the one flat action.

An aggregator is the controller of a SoC system (paper, "Core idea"). Every env of the
suite takes one (``aggregator=`` a name or an instance) and gives each acting agent the
action space the aggregator asks for:

==================  ===========  ==========================  ===============================
name                class        agent action                flat action
==================  ===========  ==========================  ===============================
``majority_vote``   MajorityVote Discrete(A): a vote         most votes
``rank_vote``       RankVote     Box(A): preferences         Borda count of each agent's ranking
``sum``             SumQ         Box(A): Q-values            argmax of the sum over agents
``max``             MaxQ         Box(A): Q-values            the most confident agent's argmax
``generalized_mean`` GeneralizedMean Box(A): Q-values        argmax of a power mean over agents
``projection``      Projection   the agent's own space       one agent's action, passed through
``product``         ActionProduct Discrete per agent         a table over the agents' product
==================  ===========  ==========================  ===============================

Only *active* agents count (Pac-Boy's fruit agents leave when their fruit is eaten).
Ties between best actions are broken uniformly at random, and ``epsilon`` (default 0)
replaces the aggregate by a uniformly random flat action with that probability. Both
use the random stream the env gives the aggregator (seeded from the env's seed, one
stream per env of a batch), so the same seed gives the same choices.

Everything works on batches: ``outputs`` has a leading batch axis B, then an agent axis.
Write your own by subclassing :class:`Aggregator` (preference or vote rules only need
:meth:`Aggregator.scores`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np
from gymnasium import spaces

from soc_envs.core._validate import check_float, check_int
from soc_envs.core.rng import BatchUniforms

VOTE, PREFERENCES, PARTIAL = "vote", "preferences", "partial"
"""What an aggregator takes from each agent."""


class Aggregator(ABC):
    """Turns a batch of agents' outputs into flat actions.

    Args:
        epsilon: probability in [0, 1] of a uniformly random flat action instead of the
            aggregate (epsilon-greedy on the aggregate).
    """

    input_kind: str = PREFERENCES
    name: str = "aggregator"

    def __init__(self, epsilon: float = 0.0) -> None:
        self.epsilon = check_float("epsilon", epsilon, minimum=0.0, maximum=1.0)

    def agent_action_space(self, num_actions: int) -> spaces.Space:
        """The action space of each agent that feeds this aggregator."""
        if self.input_kind == VOTE:
            return spaces.Discrete(num_actions)
        return spaces.Box(-np.inf, np.inf, shape=(num_actions,), dtype=np.float32)

    @abstractmethod
    def scores(self, outputs: np.ndarray, active: np.ndarray, num_actions: int) -> np.ndarray:
        """float64[B, A]: how much the system as a whole prefers each flat action.

        Args:
            outputs: int[B, n] votes or float[B, n, A] preferences.
            active: bool[B, n], which agents take part.
            num_actions: A, the number of flat actions.
        """

    def __call__(
        self, outputs: np.ndarray, active: np.ndarray, num_actions: int, uniforms: BatchUniforms
    ) -> np.ndarray:
        """int64[B] flat actions; reads 1 uniform per env for ties (3 with epsilon > 0)."""
        return self.decide(self.scores(outputs, active, num_actions), uniforms)

    def decide(self, scores: np.ndarray, uniforms: BatchUniforms) -> np.ndarray:
        """int64[B] flat actions from ``scores`` (float[B, A]): the argmax, ties random, then epsilon."""
        best = argmax_random_ties(scores, uniforms)
        return self._explore(best, scores.shape[1], uniforms)

    def _explore(self, actions: np.ndarray, num_actions: int, uniforms: BatchUniforms) -> np.ndarray:
        if self.epsilon == 0.0:
            return actions
        if actions.shape[0] == 1 and uniforms.batch_size == 1:
            return np.array([explore_one(int(actions[0]), self.epsilon, num_actions, uniforms)], dtype=np.int64)
        u = uniforms.draw(2)
        random_actions = np.minimum((u[:, 1] * num_actions).astype(np.int64), num_actions - 1)
        return np.where(u[:, 0] < self.epsilon, random_actions, actions)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(epsilon={self.epsilon})"


def argmax_random_ties(scores: np.ndarray, uniforms: BatchUniforms) -> np.ndarray:
    """int64[B]: per row, an index of a maximum of ``scores`` (float[B, A]), ties uniform.

    Always reads one uniform per row, tie or not, so the stream stays aligned.
    """
    if scores.shape[0] == 1 and uniforms.batch_size == 1:
        return np.array([argmax_one(scores[0].tolist(), uniforms)], dtype=np.int64)
    if 1 < scores.shape[1] <= 8 and scores.shape[0] >= 16:
        return _argmax_random_ties_columns(scores, uniforms)
    best = scores == scores.max(axis=1, keepdims=True)
    counts = best.sum(axis=1)
    k = uniforms.choice(counts)
    # the (k+1)-th maximal entry of each row
    return np.argmax(best & (np.cumsum(best, axis=1) == (k + 1)[:, None]), axis=1).astype(np.int64)


def _kth_best_table(num_actions: int) -> tuple[np.ndarray, np.ndarray]:
    """For every mask of best actions (bit j: action j is best): how many, and the k-th of them.

    Returns ``(count, kth)``: int64[2**A] and int64[2**A, A + 1] with ``kth[mask, k + 1]``
    the (k+1)-th best action (``kth[mask, 0] = 0``: what a row without a best action gets).
    """
    masks = np.arange(1 << num_actions)
    bits = (masks[:, None] >> np.arange(num_actions)) & 1
    kth = np.zeros((len(masks), num_actions + 1), dtype=np.int64)
    for mask, row in zip(masks, bits, strict=True):
        best = np.flatnonzero(row)
        kth[mask, 1 : len(best) + 1] = best
    return bits.sum(axis=1), kth


_KTH_BEST = {a: _kth_best_table(a) for a in range(2, 9)}


def _argmax_random_ties_columns(scores: np.ndarray, uniforms: BatchUniforms) -> np.ndarray:
    """:func:`argmax_random_ties` for few actions and many envs: the same result and draws.

    Each row's best actions become a bit mask, and two table lookups give their number
    (for the draw) and the drawn one. A NaN makes the row's maximum NaN (``np.maximum``
    propagates it, as ``ndarray.max``), so nothing is best and the row gets 0 as before.
    """
    num_actions = scores.shape[1]
    columns = [scores[:, j] for j in range(num_actions)]
    top = columns[0]
    for column in columns[1:]:
        top = np.maximum(top, column)
    mask = (columns[0] == top).astype(np.int64)
    for j in range(1, num_actions):
        mask |= (columns[j] == top).astype(np.int64) << j
    count, kth = _KTH_BEST[num_actions]
    k = uniforms.choice(np.take(count, mask))  # -1 where nothing is best
    return np.take(kth, mask * (num_actions + 1) + (k + 1))


def argmax_one(scores: list[float], uniforms: BatchUniforms) -> int:
    """:func:`argmax_random_ties` for one env (B = 1), on Python floats: same result, same draw."""
    k = uniforms.draw_one(1)[0]
    top = max(scores)
    best = [i for i, v in enumerate(scores) if v == top]
    total = sum(scores)
    if total != total:  # a NaN (or inf - inf): let numpy's rules decide, on the uniform already read
        row = np.array([scores], dtype=np.float64)
        mask = row == row.max(axis=1, keepdims=True)
        count = int(mask.sum())
        pick = min(int(k * count), count - 1)
        return int(np.argmax(mask & (np.cumsum(mask, axis=1) == pick + 1), axis=1)[0])
    # min() as in BatchUniforms.choice: k * count can round up to count
    return best[min(int(k * len(best)), len(best) - 1)]


def explore_one(action: int, epsilon: float, num_actions: int, uniforms: BatchUniforms) -> int:
    """``Aggregator._explore`` for one env (B = 1): same result, same two uniforms (when epsilon > 0)."""
    if epsilon == 0.0:
        return action
    u0, u1 = uniforms.draw_one(2)
    return min(int(u1 * num_actions), num_actions - 1) if u0 < epsilon else action


def _masked(outputs: np.ndarray, active: np.ndarray, fill: float) -> np.ndarray:
    return np.where(active[:, :, None], outputs.astype(np.float64), fill)


_VOTE_POWERS = np.array([1, 1 << 8, 1 << 16, 1 << 24], dtype=np.uint32)
_VOTE_SHIFTS = np.array([0, 8, 16, 24], dtype=np.uint32)


def _packable(outputs: np.ndarray, active: np.ndarray, num_actions: int) -> bool:
    """Whether :func:`vote_counts` applies (votes' range aside): int votes, <= 4 actions, < 256 agents."""
    if outputs.ndim != 2 or outputs.dtype.kind not in "iu" or active.shape != outputs.shape or active.dtype != bool:
        return False
    return num_actions <= len(_VOTE_POWERS) and outputs.shape[1] <= 255 and outputs.size >= 256  # else: one-hot


def vote_counts(votes: np.ndarray, active: np.ndarray, num_actions: int) -> np.ndarray:
    """:meth:`MajorityVote.scores` for legal votes, float64[B, A], in a few passes over the votes.

    Args:
        votes: int[B, n], every entry in [0, A) (not checked), n <= 255.
        active: bool[B, n].
        num_actions: A <= 4.
    """
    # each vote adds 256**vote: one integer sum per env holds every count in its own byte
    powers = np.take(_VOTE_POWERS[:num_actions], votes, mode="wrap")  # "wrap": no bounds check, votes are legal
    powers *= active
    packed = np.add.reduce(powers, axis=1, dtype=np.uint32)
    return ((packed[:, None] >> _VOTE_SHIFTS[:num_actions]) & 255).astype(np.float64)


class MajorityVote(Aggregator):
    """Each active agent votes for one flat action; the most votes wins."""

    input_kind = VOTE
    name = "majority_vote"

    def scores(self, outputs: np.ndarray, active: np.ndarray, num_actions: int) -> np.ndarray:
        """Vote counts, float64[B, A]."""
        if _packable(outputs, active, num_actions) and 0 <= outputs.min() and outputs.max() < num_actions:
            return vote_counts(outputs, active, num_actions)
        one_hot = outputs[:, :, None] == np.arange(num_actions)
        return (one_hot & active[:, :, None]).sum(axis=1).astype(np.float64)


class SumQ(Aggregator):
    """Q_sum(a) = sum over active agents of Q_i(a); the paper's Pac-Boy aggregator."""

    name = "sum"

    def scores(self, outputs: np.ndarray, active: np.ndarray, num_actions: int) -> np.ndarray:
        """Summed preferences, float64[B, A]."""
        return _masked(outputs, active, 0.0).sum(axis=1)


class MaxQ(Aggregator):
    """The most confident agent decides: argmax over a of max over agents of Q_i(a)."""

    name = "max"

    def scores(self, outputs: np.ndarray, active: np.ndarray, num_actions: int) -> np.ndarray:
        """Per action, the largest preference of any active agent, float64[B, A]."""
        return _masked(outputs, active, -np.inf).max(axis=1)


class RankVote(Aggregator):
    """Borda count: each agent gives an action as many points as actions it prefers it to.

    Equal preferences share their points (an action tied with one other gets half a
    point for the tie), so an agent indifferent between all actions adds nothing.
    """

    name = "rank_vote"

    def scores(self, outputs: np.ndarray, active: np.ndarray, num_actions: int) -> np.ndarray:
        """Borda points, float64[B, A]."""
        q = outputs.astype(np.float64)
        below = (q[:, :, :, None] > q[:, :, None, :]).sum(axis=3)
        ties = (q[:, :, :, None] == q[:, :, None, :]).sum(axis=3) - 1
        points = below + 0.5 * ties
        return np.where(active[:, :, None], points, 0.0).sum(axis=1)


class GeneralizedMean(Aggregator):
    """Argmax of the power mean of the agents' preferences, M_p(a).

    M_p(a) = (mean_i (Q_i(a) - m + 1) ** p) ** (1 / p), where m is the smallest
    preference of any active agent in that env, so every term is >= 1. p = 1 ranks
    like :class:`SumQ`; large p approaches :class:`MaxQ`; p -> 0 is the geometric mean;
    negative p favours the action that no agent dislikes (p -> -inf: the max-min rule).

    Args:
        p: the power, a finite number (0 means the geometric mean).
        epsilon: as in :class:`Aggregator`.
    """

    name = "generalized_mean"

    def __init__(self, p: float = 2.0, epsilon: float = 0.0) -> None:
        super().__init__(epsilon)
        self.p = check_float("p", p)
        if not np.isfinite(self.p):
            raise ValueError(f"p must be finite, got {p}")

    def scores(self, outputs: np.ndarray, active: np.ndarray, num_actions: int) -> np.ndarray:
        """Power means, float64[B, A] (log scale, which keeps the argmax)."""
        q = outputs.astype(np.float64)
        floor = np.where(active[:, :, None], q, np.inf).min(axis=(1, 2), keepdims=True)
        shifted = np.log(np.where(active[:, :, None], q - floor + 1.0, 1.0))  # log x >= 0
        n = np.maximum(active.sum(axis=1), 1)[:, None]
        if self.p == 0.0:
            return np.where(active[:, :, None], shifted, 0.0).sum(axis=1) / n
        # log M_p = log(mean exp(p log x)) / p, computed stably with a log-sum-exp
        z = np.where(active[:, :, None], self.p * shifted, -np.inf)
        top = z.max(axis=1, keepdims=True)
        lse = top[:, 0] + np.log(np.exp(z - top).sum(axis=1))
        return (lse - np.log(n)) / self.p

    def __repr__(self) -> str:
        return f"GeneralizedMean(p={self.p}, epsilon={self.epsilon})"


class Projection(Aggregator):
    """The flat action is one agent's action, passed through (Catch's low agent).

    Args:
        index: position of that agent among the acting agents (0 for Catch).
        epsilon: as in :class:`Aggregator`.
    """

    input_kind = PARTIAL
    name = "projection"

    def __init__(self, index: int = 0, epsilon: float = 0.0) -> None:
        super().__init__(epsilon)
        self.index = check_int("index", index, minimum=0)

    def scores(self, outputs: np.ndarray, active: np.ndarray, num_actions: int) -> np.ndarray:
        """One-hot of the projected agent's action, float64[B, A]."""
        return (outputs[:, self.index, None] == np.arange(num_actions)).astype(np.float64)

    def __call__(
        self, outputs: np.ndarray, active: np.ndarray, num_actions: int, uniforms: BatchUniforms
    ) -> np.ndarray:
        """int64[B]: the agent's actions (random with probability epsilon)."""
        return self._explore(outputs[:, self.index].astype(np.int64), num_actions, uniforms)

    def __repr__(self) -> str:
        return f"Projection(index={self.index}, epsilon={self.epsilon})"


class ActionProduct(Aggregator):
    """The flat action is a function of the tuple of the agents' partial actions.

    Agent ``i`` picks from Discrete(``shape[i]``); the tuple indexes ``table`` (an int
    array of that shape holding flat actions; default: the row-major index of the tuple).
    For fruit collection's axes decomposition, shape (3, 3) and a table mapping
    (horizontal, vertical) to the 9 flat moves.

    Args:
        shape: the number of partial actions of each agent.
        table: int array of shape ``shape`` with values in [0, A).
        epsilon: as in :class:`Aggregator`.
    """

    input_kind = PARTIAL
    name = "product"

    def __init__(self, shape: Sequence[int], table: np.ndarray | None = None, epsilon: float = 0.0) -> None:
        super().__init__(epsilon)
        self.shape = tuple(check_int("shape entry", s, minimum=1) for s in shape)
        if not self.shape:
            raise ValueError("shape must name at least one agent")
        if table is None:
            table = np.arange(int(np.prod(self.shape))).reshape(self.shape)
        table = np.asarray(table)
        if table.shape != self.shape or not np.issubdtype(table.dtype, np.integer):
            raise ValueError(f"table must be an int array of shape {self.shape}, got {table.dtype} {table.shape}")
        self.table = table.astype(np.int64)

    def partial_action_space(self, agent_index: int) -> spaces.Discrete:
        """Discrete(shape[agent_index]), the space of that agent."""
        return spaces.Discrete(self.shape[agent_index])

    def scores(self, outputs: np.ndarray, active: np.ndarray, num_actions: int) -> np.ndarray:
        """One-hot of the product's flat action, float64[B, A]."""
        flat = self.table[tuple(outputs.T)]
        return (flat[:, None] == np.arange(num_actions)).astype(np.float64)

    def __call__(
        self, outputs: np.ndarray, active: np.ndarray, num_actions: int, uniforms: BatchUniforms
    ) -> np.ndarray:
        """int64[B]: ``table[outputs[b, 0], outputs[b, 1], ...]`` (random with probability epsilon)."""
        return self._explore(self.table[tuple(outputs.T.astype(np.int64))], num_actions, uniforms)

    def __repr__(self) -> str:
        return f"ActionProduct(shape={self.shape}, epsilon={self.epsilon})"


AGGREGATORS: dict[str, type[Aggregator]] = {
    cls.name: cls for cls in (MajorityVote, SumQ, MaxQ, RankVote, GeneralizedMean, Projection, ActionProduct)
}
"""Every built-in aggregator by name."""


def make_aggregator(spec: str | Aggregator, **kwargs: object) -> Aggregator:
    """An aggregator from a name of :data:`AGGREGATORS` (with its keyword arguments) or an instance."""
    if isinstance(spec, Aggregator):
        if kwargs:
            raise ValueError("keyword arguments are only accepted with an aggregator name")
        return spec
    if not isinstance(spec, str):
        raise TypeError(f"aggregator must be a name or an Aggregator, got {type(spec).__name__}")
    if spec not in AGGREGATORS:
        raise ValueError(f"unknown aggregator {spec!r}; known: {sorted(AGGREGATORS)}")
    return AGGREGATORS[spec](**kwargs)

"""Training schedules of SoC agents: all at once, or grouped coordinate descent (paper, "Stability").

- ``parallel``: every agent learns at every step. Stable for independent and acyclic
  dependency graphs; a cyclic graph has no guarantee, so choosing it there warns
  (:class:`CyclicParallelWarning`).
- ``coordinate_descent``: one group learns while the others are frozen, for
  ``phase_steps`` training steps, then the next group, rotating; after ``rounds`` rounds
  (None: never) every group is frozen and the policy stays at the fixed point reached.
  Frozen agents keep acting with their exploration, so the learning group faces the
  behaviour it would face in parallel learning. The default groups are single agents
  in the graph's :meth:`~soc_envs.dependency.DependencyGraph.learning_order` (a
  topological order for an acyclic graph).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

from soc_envs.core._validate import check_choice, check_int
from soc_envs.dependency import CYCLIC, DependencyGraph

PARALLEL, COORDINATE_DESCENT = "parallel", "coordinate_descent"
SCHEDULES = (PARALLEL, COORDINATE_DESCENT)


class CyclicParallelWarning(UserWarning):
    """Parallel learning was chosen on a cyclic dependency graph: no convergence guarantee."""


@dataclass(frozen=True)
class TrainingSchedule:
    """Which agents learn at each training step.

    Attributes:
        kind: ``"parallel"`` or ``"coordinate_descent"``.
        agents: every agent.
        groups: the learning groups in rotation order (coordinate descent).
        phase_steps: training env steps per group phase (coordinate descent).
        rounds: rounds of the rotation before everything freezes (None: rotate forever).
    """

    kind: str
    agents: tuple[str, ...]
    groups: tuple[tuple[str, ...], ...]
    phase_steps: int
    rounds: int | None

    def phase(self, step: int) -> int:
        """The phase (0, 1, ...) that training step ``step`` (env steps done) falls in."""
        return step // self.phase_steps

    def learners(self, step: int) -> frozenset[str]:
        """The agents that learn at training step ``step`` (env steps done so far)."""
        if self.kind == PARALLEL:
            return frozenset(self.agents)
        phase = self.phase(step)
        if self.rounds is not None and phase >= self.rounds * len(self.groups):
            return frozenset()
        return frozenset(self.groups[phase % len(self.groups)])


def make_schedule(
    kind: str,
    graph: DependencyGraph,
    groups: Sequence[Sequence[str]] | None = None,
    phase_steps: int = 10_000,
    rounds: int | None = None,
) -> TrainingSchedule:
    """A :class:`TrainingSchedule` over ``graph``'s agents; warns for parallel on a cyclic graph.

    Args:
        kind: ``"parallel"`` or ``"coordinate_descent"``.
        graph: the decomposition's dependency graph.
        groups: learning groups for coordinate descent, each agent in exactly one (default:
            one group per agent in ``graph.learning_order()``).
        phase_steps: env steps per phase, >= 1.
        rounds: >= 1, or None.
    """
    kind = check_choice("schedule", kind, SCHEDULES)
    phase_steps = check_int("phase_steps", phase_steps, minimum=1)
    if rounds is not None:
        rounds = check_int("rounds", rounds, minimum=1)
    if groups is None:
        groups = [(a,) for a in graph.learning_order()]
    groups = tuple(tuple(g) for g in groups)
    flat = [a for g in groups for a in g]
    if sorted(flat) != sorted(graph.nodes) or not all(groups):
        raise ValueError(f"groups {groups} must hold every agent of {graph.nodes} exactly once, none empty")
    if kind == PARALLEL and graph.kind == CYCLIC:
        warnings.warn(
            f"parallel learning on the cyclic dependency graph of {graph.name or 'this decomposition'} "
            f"({graph.describe()}) has no convergence guarantee; coordinate_descent gives a fixed point",
            CyclicParallelWarning,
            stacklevel=3,
        )
    return TrainingSchedule(kind, tuple(graph.nodes), groups, phase_steps, rounds)

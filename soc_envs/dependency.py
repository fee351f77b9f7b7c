"""Dependency graphs of SoC decompositions (paper, section "Stability").

Agent i *depends on* agent j when j's policy changes i's transition dynamics, i.e. the
law of i's next local state (or its reward) given i's local state and i's own action.
Each decomposition of the suite declares, per agent, the state variables it observes,
those its reward depends on and the action parts it chooses, plus which state variables
each action part changes (:class:`Decomposition`). From that:

- i depends on j (i != j) when an action part chosen by j, and **not** by i, changes a
  variable that i observes or that i's reward depends on. An ensemble agent (Pac-Boy's,
  fruit collection's ``per_fruit``) chooses the flat action in its own model: it learns
  Q over the flat actions off-policy from the aggregator's choice, so the other agents,
  which only shape that choice, do not change its dynamics ("independent given the
  aggregator").
- The graph is ``independent`` (no edge), ``acyclic`` or ``cyclic``. Independent and
  acyclic graphs learn stably in parallel; a cyclic graph has no such guarantee, and a
  few rounds of grouped coordinate descent give a fixed point instead.
- :meth:`DependencyGraph.convergence_order` gives the order in which agents can converge:
  generations of a topological order (an agent converges once every agent it depends
  on has); agents on a common cycle form one group.

Edges are stored as ``(j, i)`` pairs, "j -> i: i depends on j", the direction of the
paper's arrows. :func:`draw_graphs` pictures graphs with matplotlib (no Graphviz).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

INDEPENDENT, ACYCLIC, CYCLIC = "independent", "acyclic", "cyclic"
KINDS = (INDEPENDENT, ACYCLIC, CYCLIC)
FLAT = "flat"
"""The action part of ensemble agents: the flat action itself."""


@dataclass(frozen=True)
class AgentSpec:
    """What one agent of a decomposition sees, is rewarded for, and chooses.

    Attributes:
        name: the agent's name (as in the env's ``possible_agents``).
        observes: state variables of its local state.
        reward: state variables its reward depends on (beyond what it observes, or including it).
        acts_on: the action parts it chooses (``"flat"`` for an ensemble agent).
    """

    name: str
    observes: frozenset[str]
    reward: frozenset[str] = frozenset()
    acts_on: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        for attribute in ("observes", "reward", "acts_on"):
            value = getattr(self, attribute)
            if isinstance(value, str) or not isinstance(value, Iterable):
                raise TypeError(f"{attribute} of agent {self.name!r} must be a collection of names, got {value!r}")
            object.__setattr__(self, attribute, frozenset(value))

    @property
    def dynamics(self) -> frozenset[str]:
        """Every variable whose law matters to this agent: observed or in its reward."""
        return self.observes | self.reward


@dataclass(frozen=True)
class Decomposition:
    """A decomposition declared as data.

    Attributes:
        name: e.g. ``"catch"`` or ``"falling_fruit/acyclic"``.
        agents: the agents, in the env's order.
        drives: action part -> the state variables it changes.
    """

    name: str
    agents: tuple[AgentSpec, ...]
    drives: Mapping[str, frozenset[str]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "agents", tuple(self.agents))
        names = [a.name for a in self.agents]
        if len(set(names)) != len(names):
            raise ValueError(f"agent names repeat in {self.name}: {names}")
        object.__setattr__(self, "drives", {k: frozenset(v) for k, v in dict(self.drives).items()})
        for agent in self.agents:
            unknown = agent.acts_on - set(self.drives)
            if unknown:
                raise ValueError(f"agent {agent.name!r} acts on {sorted(unknown)}, which drive nothing declared")

    def graph(self) -> DependencyGraph:
        """The dependency graph between the agents."""
        edges = set()
        for i in self.agents:
            for j in self.agents:
                if i is j:
                    continue
                foreign = j.acts_on - i.acts_on
                if any(self.drives[part] & i.dynamics for part in foreign):
                    edges.add((j.name, i.name))
        return DependencyGraph(tuple(a.name for a in self.agents), frozenset(edges), self.name)


@dataclass(frozen=True)
class DependencyGraph:
    """A directed graph over agents; edge ``(j, i)`` means i depends on j.

    Attributes:
        nodes: the agents, in declaration order.
        edges: the ``(j, i)`` pairs.
        name: a label for pictures and messages.
    """

    nodes: tuple[str, ...]
    edges: frozenset[tuple[str, str]] = frozenset()
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "nodes", tuple(self.nodes))
        object.__setattr__(self, "edges", frozenset((str(j), str(i)) for j, i in self.edges))
        known = set(self.nodes)
        if len(known) != len(self.nodes):
            raise ValueError(f"nodes repeat: {self.nodes}")
        for j, i in self.edges:
            if j not in known or i not in known:
                raise ValueError(f"edge {j} -> {i} names an unknown agent")
            if i == j:
                raise ValueError(f"self-dependency {i} -> {i}: an agent cannot depend on itself")

    @classmethod
    def from_dependencies(cls, dependencies: Mapping[str, Iterable[str]], name: str = "") -> DependencyGraph:
        """A graph from ``{agent: agents it depends on}`` (every agent a key, in order)."""
        nodes = tuple(dependencies)
        return cls(nodes, frozenset((j, i) for i, js in dependencies.items() for j in js), name)

    def depends_on(self, agent: str) -> frozenset[str]:
        """The agents ``agent`` depends on."""
        return frozenset(j for j, i in self.edges if i == agent)

    def components(self) -> list[tuple[str, ...]]:
        """Strongly connected components, each in declaration order, ordered by their first agent."""
        reach = {a: self._reachable(a) for a in self.nodes}
        seen: set[str] = set()
        out = []
        for a in self.nodes:
            if a in seen:
                continue
            group = tuple(b for b in self.nodes if b == a or (b in reach[a] and a in reach[b]))
            seen.update(group)
            out.append(group)
        return out

    def _reachable(self, start: str) -> set[str]:
        """Agents reachable from ``start`` along the arrows (j -> i), ``start`` excluded unless on a cycle."""
        successors: dict[str, list[str]] = {a: [] for a in self.nodes}
        for j, i in self.edges:
            successors[j].append(i)
        found: set[str] = set()
        stack = list(successors[start])
        while stack:
            node = stack.pop()
            if node not in found:
                found.add(node)
                stack.extend(successors[node])
        return found

    @property
    def kind(self) -> str:
        """``"independent"`` (no edge), ``"acyclic"`` or ``"cyclic"``."""
        if not self.edges:
            return INDEPENDENT
        if all(len(c) == 1 for c in self.components()):
            return ACYCLIC
        return CYCLIC

    def convergence_order(self) -> list[tuple[str, ...]]:
        """Generations in which the agents can converge.

        Generation 0 holds the agents that depend on nobody; generation k the agents all
        of whose dependencies lie in earlier generations. For an acyclic graph,
        flattening the generations gives a topological order. Agents on a common cycle
        are put in one generation (they can only converge together, with no guarantee).
        """
        groups = self.components()
        group_of = {a: k for k, g in enumerate(groups) for a in g}
        needs = {k: {group_of[j] for a in g for j in self.depends_on(a)} - {k} for k, g in enumerate(groups)}
        done: set[int] = set()
        generations = []
        while len(done) < len(groups):
            ready = [k for k in range(len(groups)) if k not in done and needs[k] <= done]
            done.update(ready)
            generations.append(tuple(a for a in self.nodes if group_of[a] in ready))
        return generations

    def learning_order(self) -> list[str]:
        """Every agent once, generation by generation (declaration order within one)."""
        return [a for generation in self.convergence_order() for a in generation]

    def describe(self) -> str:
        """One line: the kind, then the edges."""
        arrows = ", ".join(f"{j} -> {i}" for j, i in sorted(self.edges)) or "no edges"
        return f"{self.name or 'graph'}: {self.kind} ({arrows})"


def classify(graph_or_dependencies: DependencyGraph | Mapping[str, Iterable[str]]) -> str:
    """The kind of a graph, or of ``{agent: agents it depends on}``."""
    graph = graph_or_dependencies
    if not isinstance(graph, DependencyGraph):
        graph = DependencyGraph.from_dependencies(graph)
    return graph.kind


def draw_graphs(graphs: Sequence[DependencyGraph], path: str | Path, max_nodes: int = 8, columns: int = 3) -> Path:
    """Write a PNG with one panel per graph: agents on a circle, arrows j -> i (i depends on j).

    Graphs with more than ``max_nodes`` agents show the first ``max_nodes`` and a note
    with the number left out (Pac-Boy has 77). Needs matplotlib.
    """
    import math

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - matplotlib is a dev extra
        raise ImportError("drawing graphs needs matplotlib: pip install 'soc-envs[plots]'") from exc
    rows = math.ceil(len(graphs) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.6 * columns, 3.4 * rows), squeeze=False)
    colours = {INDEPENDENT: "#2a9d8f", ACYCLIC: "#e9c46a", CYCLIC: "#e76f51"}
    for ax in axes.flat:
        ax.set_axis_off()
    for ax, graph in zip(axes.flat, graphs, strict=False):
        shown = graph.nodes[:max_nodes]
        count = len(shown)
        angle0 = math.pi / 2 if count > 2 else math.pi
        place = {
            a: (math.cos(angle0 - 2 * math.pi * k / count), math.sin(angle0 - 2 * math.pi * k / count))
            for k, a in enumerate(shown)
        }
        for j, i in sorted(graph.edges):
            if j in place and i in place:
                bend = 0.25 if (i, j) in graph.edges else 0.0
                ax.annotate(
                    "",
                    xy=place[i],
                    xytext=place[j],
                    arrowprops={
                        "arrowstyle": "-|>",
                        "color": "#333333",
                        "shrinkA": 22,
                        "shrinkB": 22,
                        "connectionstyle": f"arc3,rad={bend}",
                        "lw": 1.4,
                    },
                )
        for a, (x, y) in place.items():
            ax.scatter([x], [y], s=1500, color=colours[graph.kind], edgecolors="#222222", zorder=3)
            ax.text(x, y, a, ha="center", va="center", fontsize=7.5 if len(a) <= 8 else 6, zorder=4)
        if len(graph.nodes) > count:
            ax.text(0, -1.55, f"+ {len(graph.nodes) - count} more agents", ha="center", fontsize=8)
        ax.set_title(f"{graph.name}\n{graph.kind}", fontsize=10)
        ax.set_xlim(-1.6, 1.6)
        ax.set_ylim(-1.75, 1.6)
        ax.set_aspect("equal")
    fig.suptitle("Dependency graphs (arrow j -> i: i depends on j)", fontsize=11)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

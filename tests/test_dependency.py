"""Dependency graphs: classification on hand-built graphs, the declared graph of every env, the picture."""

from __future__ import annotations

import pytest

from soc_envs import catch_v0, falling_fruit_v0, fruit_collection_v0, pac_boy_v0
from soc_envs.dependency import (
    ACYCLIC,
    CYCLIC,
    FLAT,
    INDEPENDENT,
    AgentSpec,
    Decomposition,
    DependencyGraph,
    classify,
    draw_graphs,
)

# {agent: agents it depends on}
HAND_BUILT = [
    ({"a": []}, INDEPENDENT, [("a",)]),
    ({"a": [], "b": [], "c": []}, INDEPENDENT, [("a", "b", "c")]),
    ({"a": [], "b": ["a"]}, ACYCLIC, [("a",), ("b",)]),
    ({"b": ["a"], "a": []}, ACYCLIC, [("a",), ("b",)]),
    ({"a": [], "b": ["a"], "c": ["a"], "d": ["b", "c"]}, ACYCLIC, [("a",), ("b", "c"), ("d",)]),  # diamond
    ({"a": [], "b": ["a"], "c": ["b"], "d": []}, ACYCLIC, [("a", "d"), ("b",), ("c",)]),  # chain + loner
    ({"a": ["b"], "b": ["a"]}, CYCLIC, [("a", "b")]),
    ({"a": ["c"], "b": ["a"], "c": ["b"]}, CYCLIC, [("a", "b", "c")]),  # 3-cycle
    ({"a": [], "b": ["a", "c"], "c": ["b"], "d": ["c"]}, CYCLIC, [("a",), ("b", "c"), ("d",)]),  # a cycle in a DAG
    ({"x": ["y"], "y": ["x"], "z": []}, CYCLIC, [("x", "y", "z")]),
]


@pytest.mark.parametrize(("dependencies", "kind", "order"), HAND_BUILT)
def test_hand_built_graphs(dependencies, kind, order):
    graph = DependencyGraph.from_dependencies(dependencies)
    assert graph.kind == kind == classify(dependencies)
    assert graph.convergence_order() == order
    assert sorted(graph.learning_order()) == sorted(dependencies)
    for agent, needs in dependencies.items():
        assert graph.depends_on(agent) == frozenset(needs)
    if kind != CYCLIC:  # a topological order: every agent after everything it depends on
        position = {a: k for k, a in enumerate(graph.learning_order())}
        assert all(position[j] < position[i] for j, i in graph.edges)


def test_bad_graphs_are_refused():
    with pytest.raises(ValueError, match="unknown agent"):
        DependencyGraph(("a",), frozenset({("a", "b")}))
    with pytest.raises(ValueError, match="self-dependency"):
        DependencyGraph(("a",), frozenset({("a", "a")}))
    with pytest.raises(ValueError, match="nodes repeat"):
        DependencyGraph(("a", "a"))
    with pytest.raises(ValueError, match="drive nothing declared"):
        Decomposition("d", (AgentSpec("a", {"x"}, set(), {"lever"}),), {})
    with pytest.raises(TypeError, match="must be a collection of names"):
        AgentSpec("a", "x")


def test_declarations_give_the_edges():
    # i depends on j when j's action part (not shared with i) moves what i sees or is rewarded for
    spec = Decomposition(
        "toy",
        (
            AgentSpec("lead_0", {"x"}, {"x"}, {"push"}),
            AgentSpec("follow_0", {"x", "y"}, {"y"}, {"pull"}),
            AgentSpec("vote_0", {"x"}, {"x"}, {FLAT}),
            AgentSpec("vote_1", {"y"}, {"y"}, {FLAT}),
        ),
        {"push": {"x"}, "pull": {"y"}, FLAT: {"z"}},
    )
    graph = spec.graph()
    assert graph.edges == {("lead_0", "follow_0"), ("lead_0", "vote_0"), ("follow_0", "vote_1")}
    assert graph.kind == ACYCLIC
    assert graph.convergence_order() == [("lead_0",), ("follow_0", "vote_0"), ("vote_1",)]


ENVS = [
    ("catch", lambda: catch_v0.parallel_env(), CYCLIC, [("high_0", "low_0")]),
    ("catch-penalty", lambda: catch_v0.parallel_env(comm_penalty=0.01, asi=1), CYCLIC, [("high_0", "low_0")]),
    ("pac_boy", lambda: pac_boy_v0.parallel_env(), INDEPENDENT, None),
    ("fruits-1", lambda: fruit_collection_v0.parallel_env(), INDEPENDENT, [("fruit_0",)]),
    ("fruits-5", lambda: fruit_collection_v0.parallel_env(num_fruits=5), INDEPENDENT, None),
    ("fruit-axes", lambda: fruit_collection_v0.parallel_env(decomposition="axes"), INDEPENDENT, None),
    ("falling-acyclic", lambda: falling_fruit_v0.parallel_env(), ACYCLIC, [("body_0",), ("arm_0",)]),
    ("falling-cyclic", lambda: falling_fruit_v0.parallel_env(decomposition="cyclic"), CYCLIC, None),
]


@pytest.mark.parametrize(("make", "kind", "order"), [e[1:] for e in ENVS], ids=[e[0] for e in ENVS])
def test_every_env_declares_its_graph(make, kind, order):
    env = make()
    graph = env.dependency_graph()
    assert graph.nodes == tuple(env.possible_agents)
    assert graph.kind == kind
    if order is not None:
        assert graph.convergence_order() == order
    if kind == INDEPENDENT:
        assert graph.convergence_order() == [tuple(env.possible_agents)]


def test_falling_fruit_arrows_follow_the_paper():
    acyclic = falling_fruit_v0.parallel_env().dependency_graph()
    assert acyclic.edges == {("body_0", "arm_0")}  # the arm depends on the body, not the reverse
    assert acyclic.depends_on("body_0") == frozenset()
    cyclic = falling_fruit_v0.parallel_env(decomposition="cyclic").dependency_graph()
    assert cyclic.edges == {("body_0", "arm_0"), ("arm_0", "body_0")}


def test_the_picture(tmp_path):
    pytest.importorskip("matplotlib")
    graphs = [make().dependency_graph() for _, make, _, _ in ENVS]
    path = draw_graphs(graphs, tmp_path / "graphs.png")
    assert path.stat().st_size > 10_000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

"""Tabular learners of the small examples: schedules, the acyclic convergence claim, determinism, checkpoints."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from baselines.common.training_schedule import CyclicParallelWarning, make_schedule
from baselines.tabular.small_examples import FallingFruitQ, FruitCollectionQ, shortest_tour
from soc_envs import falling_fruit_v0, fruit_collection_v0
from soc_envs.aggregators import ActionProduct
from soc_envs.core import falling_fruit as ff
from soc_envs.core import fruit_collection as fc
from soc_envs.core.rng import BatchUniforms
from soc_envs.dependency import DependencyGraph

# -- schedules -------------------------------------------------------------------------------


def test_parallel_on_a_cyclic_graph_warns():
    cyclic = DependencyGraph.from_dependencies({"a": ["b"], "b": ["a"]}, name="toy")
    with pytest.warns(CyclicParallelWarning, match="no convergence guarantee"):
        make_schedule("parallel", cyclic)
    with pytest.warns(CyclicParallelWarning):
        FallingFruitQ(seed=0, decomposition="cyclic")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        make_schedule("coordinate_descent", cyclic)
        FallingFruitQ(seed=0, decomposition="acyclic")
        FallingFruitQ(seed=0, decomposition="cyclic", schedule="coordinate_descent")
        FruitCollectionQ(seed=0, decomposition="axes")


def test_coordinate_descent_rotates_then_freezes():
    graph = DependencyGraph.from_dependencies({"arm": ["body"], "body": []})
    s = make_schedule("coordinate_descent", graph, phase_steps=10, rounds=2)
    assert s.groups == (("body",), ("arm",))  # the topological order, not the declaration order
    seen = [s.learners(step) for step in range(0, 50, 5)]
    body, arm = frozenset({"body"}), frozenset({"arm"})
    assert seen == [body, body, arm, arm, body, body, arm, arm, frozenset(), frozenset()]
    forever = make_schedule("coordinate_descent", graph, groups=[["arm", "body"]], phase_steps=10)
    assert forever.learners(10**6) == frozenset({"arm", "body"})
    assert make_schedule("parallel", graph).learners(123) == frozenset({"arm", "body"})
    with pytest.raises(ValueError, match="exactly once"):
        make_schedule("coordinate_descent", graph, groups=[["arm"]])
    with pytest.raises(ValueError, match="schedule must be one of"):
        make_schedule("sometimes", graph)
    with pytest.raises(ValueError, match="phase_steps .* multiple of num_envs"):
        FallingFruitQ(seed=0, schedule="coordinate_descent", phase_steps=15, num_envs=10)


def test_frozen_agents_do_not_learn():
    learner = FallingFruitQ(seed=0, schedule="coordinate_descent", phase_steps=500, rounds=1, num_envs=10)
    learner.train(500)
    tables = learner.q_tables()
    assert np.abs(tables["body_0"]).sum() > 0 and not tables["arm_0"].any()
    body = tables["body_0"].copy()
    learner.train(500)
    np.testing.assert_array_equal(tables["body_0"], body)
    assert tables["arm_0"].any()
    frozen = {k: v.copy() for k, v in tables.items()}
    learner.train(1000)  # one round done: everything frozen
    for k, v in tables.items():
        np.testing.assert_array_equal(v, frozen[k])


# -- the acyclic claim: parallel learning reaches the topological-order fixed point ------------


def _all_states(config: ff.FallingFruitConfig) -> ff.FallingFruitState:
    w, h, r = config.width, config.height, config.reach
    rows = [
        (fx, fy, bx, off)
        for fx in range(w)
        for fy in range(h - 1)
        for bx in range(w)
        for off in range(-r, r + 1)
        if 0 <= bx + off < w
    ]
    a = np.array(rows, dtype=np.int64).T
    return ff.FallingFruitState(a[0], a[1], a[2], a[3], np.zeros(a.shape[1], dtype=np.int64))


def _epsilon_greedy_policy(q: np.ndarray, epsilon: float) -> np.ndarray:
    best = np.isclose(q, q.max(axis=1, keepdims=True), atol=1e-9)
    return (1 - epsilon) * best / best.sum(axis=1, keepdims=True) + epsilon / 3


def _reference(learner: FallingFruitQ) -> tuple[dict, dict, np.ndarray]:
    """By dynamic programming: the body's Q*, the arm's best response to the body's epsilon-greedy
    behaviour, and the expected visits per episode of every state under both agents' epsilon-greedy
    behaviour. Returns (Q by agent, table row of every state by agent, visits)."""
    config, eps, gamma = learner.config, learner.epsilon, learner.gamma
    s = _all_states(config)
    n = s.fruit_x.size
    rows = {a: learner.state_index(s, a) for a in ("body_0", "arm_0")}
    outcome = {(b, a): ff.step(config, s, np.full(n, b), np.full(n, a)) for b in range(3) for a in range(3)}
    q = {a: np.zeros_like(t) for a, t in learner.q_tables().items()}
    for _ in range(config.height):  # episodes are H - 1 steps: H sweeps are exact
        for b in range(3):
            o = outcome[(b, 1)]
            after = np.where(o.terminated, 0.0, q["body_0"][learner.state_index(o.state, "body_0")].max(axis=1))
            q["body_0"][rows["body_0"], b] = ff.agent_rewards("acyclic", o)[:, 0] + gamma * after
    body = _epsilon_greedy_policy(q["body_0"], eps)[rows["body_0"]]
    for _ in range(config.height):
        value = np.zeros((n, 3))
        for (b, a), o in outcome.items():
            after = np.where(o.terminated, 0.0, q["arm_0"][learner.state_index(o.state, "arm_0")].max(axis=1))
            value[:, a] += body[:, b] * (ff.agent_rewards("acyclic", o)[:, 1] + gamma * after)
        q["arm_0"][rows["arm_0"]] = value
    arm = _epsilon_greedy_policy(q["arm_0"], eps)[rows["arm_0"]]
    position = np.full(rows["arm_0"].max() + 1, -1)
    position[rows["arm_0"]] = np.arange(n)
    d = np.where((s.fruit_y == 0) & (s.offset == 0), 1.0 / config.width**2, 0.0)
    visits = np.zeros(n)
    for _ in range(config.height - 1):
        visits += d
        nxt = np.zeros(n)
        for (b, a), o in outcome.items():
            live = ~o.terminated
            np.add.at(nxt, position[learner.state_index(o.state, "arm_0")[live]], (d * body[:, b] * arm[:, a])[live])
        d = nxt
    return q, rows, visits


@pytest.mark.slow
def test_acyclic_parallel_learning_reaches_the_topological_order_policy():
    """Paper, "Acyclic Dependency": learning body and arm at once gives the policy of learning the body
    first, then the arm with the body frozen (the topological order), which is the DP fixed point.

    Compared where the policy is well defined: states the behaviour visits in >= 2% of episodes and
    whose best action is ahead of the others by >= 0.1 in the DP reference.
    """
    phase = 30_000
    settings = dict(decomposition="acyclic", width=4, height=4, reach=1, lr=1.0, lr_decay=0.8, epsilon=0.5, num_envs=10)
    parallel = FallingFruitQ(seed=0, **settings)
    parallel.train(2 * phase)
    ordered = FallingFruitQ(seed=1, schedule="coordinate_descent", phase_steps=phase, rounds=1, **settings)
    assert ordered.schedule.groups == (("body_0",), ("arm_0",))
    ordered.train(2 * phase)
    reference, rows, visits = _reference(parallel)
    for agent in ("body_0", "arm_0"):
        seen = np.zeros(reference[agent].shape[0])
        np.add.at(seen, rows[agent], visits)
        top = np.sort(reference[agent], axis=1)
        clear = (top[:, -1] - top[:, -2] >= 0.1) & (seen >= 0.02)
        assert clear.sum() >= 15, agent
        expected = np.argmax(reference[agent], axis=1)[clear]
        np.testing.assert_array_equal(parallel.greedy_actions(agent)[clear], expected, err_msg=f"parallel {agent}")
        np.testing.assert_array_equal(ordered.greedy_actions(agent)[clear], expected, err_msg=f"ordered {agent}")


# -- learning, determinism, save / load ---------------------------------------------------------


def test_axes_agents_find_the_shortest_path_fast():
    learner = FruitCollectionQ(seed=0, decomposition="axes", size=6, num_envs=10)
    learner.train(5_000)
    result = learner.evaluate(600)
    assert result.score == 1.0
    assert result.steps_per_episode == pytest.approx(result.extra["optimal_steps"])


def test_shortest_tour_is_exact_on_small_cases():
    config = fc.FruitCollectionConfig(size=5, num_fruits=2)
    s = fc.reset(config, BatchUniforms([np.random.default_rng(0)]))
    s.robot_x[:], s.robot_y[:] = 0, 0
    s.fruit_x[:], s.fruit_y[:] = np.array([[4, 1]]), np.array([[4, 3]])
    assert shortest_tour(s)[0] == 3 + 3  # (1, 3) first, then (4, 4); the other order costs 4 + 3
    s.present[0, 0] = False
    assert shortest_tour(s)[0] == 3


LEARNERS = {
    "fruit-flat-5": lambda: FruitCollectionQ(seed=3, num_fruits=5, lr=0.2, num_envs=4),
    "fruit-per-fruit-max": lambda: FruitCollectionQ(seed=3, num_fruits=3, decomposition="per_fruit", aggregator="max"),
    "fruit-axes": lambda: FruitCollectionQ(seed=3, decomposition="axes", num_envs=2),
    "falling-flat": lambda: FallingFruitQ(seed=3, decomposition="flat", num_envs=5),
    "falling-descent-decay": lambda: FallingFruitQ(
        seed=3, decomposition="cyclic", schedule="coordinate_descent", phase_steps=300, lr_decay=0.7, num_envs=5
    ),
}


@pytest.mark.parametrize("name", list(LEARNERS))
def test_same_seed_same_learning_and_exact_resume(name, tmp_path):
    straight = LEARNERS[name]()
    straight.train(1_000)
    first = straight.evaluate(300)
    straight.train(1_000)
    second = straight.evaluate(300)
    resumed = LEARNERS[name]()
    resumed.train(1_000)
    assert resumed.evaluate(300) == first
    resumed.save(tmp_path / "checkpoint.ckpt")
    loaded = type(resumed).load(tmp_path / "checkpoint.ckpt")
    loaded.train(1_000)
    assert loaded.evaluate(300) == second
    for key, table in straight.q_tables().items():
        np.testing.assert_array_equal(loaded.q_tables()[key], table)
    assert loaded.env_steps == straight.env_steps == 2_000


def test_numpy_scalar_settings_are_stored_as_python_values(tmp_path):
    falling = FallingFruitQ(
        seed=np.int64(2),
        decomposition=np.str_("cyclic"),
        width=np.int64(5),
        height=np.int32(4),
        reach=np.int64(1),
        lr=np.float64(0.5),
        gamma=np.float32(0.5),
        epsilon=np.float64(0.2),
        lr_decay=np.float64(0.75),
        num_envs=np.int64(2),
        schedule=np.str_("coordinate_descent"),
        phase_steps=np.int64(40),
        rounds=np.int64(3),
        eval_seed_base=np.int64(5),
    )
    fruit = FruitCollectionQ(
        seed=np.int64(1),
        num_fruits=np.int64(2),
        decomposition="per_fruit",
        size=np.int64(4),
        max_steps=np.int64(30),
        lr=np.float64(1.0),
        epsilon_initial=np.float64(0.3),
        epsilon_anneal_steps=np.int64(100),
        share_tables=np.bool_(False),
    )
    plain = (int, float, bool, str, type(None))
    for learner in (falling, fruit):
        config = learner._config()
        for key, value in config.items():
            values = [a for group in value for a in group] if key == "groups" else [value]
            assert all(type(v) in plain for v in values), (key, value, type(value))
        learner.train(80)
        learner.save(tmp_path / "numpy.ckpt")
        loaded = type(learner).load(tmp_path / "numpy.ckpt")
        assert loaded._config() == config
        loaded.train(80)
        learner.train(80)
        assert loaded.evaluate(50) == learner.evaluate(50)
    assert type(falling.lr_decay) is float and type(falling.schedule.phase_steps) is int
    assert fruit.share_tables is False and type(fruit.config.num_fruits) is int


def test_bad_learner_settings():
    with pytest.raises(ValueError, match="decomposition must be one of"):
        FruitCollectionQ(seed=0, decomposition="cyclic")
    with pytest.raises(ValueError, match="axes decomposition needs num_fruits=1"):
        FruitCollectionQ(seed=0, decomposition="axes", num_fruits=2)
    with pytest.raises(ValueError, match="aggregator must be one of"):
        FruitCollectionQ(seed=0, decomposition="per_fruit", aggregator="vote")
    with pytest.raises(ValueError, match="lr_decay must be > 0.5"):
        FallingFruitQ(seed=0, lr_decay=0.5)
    with pytest.raises(ValueError, match=r"steps \(7\) must be a multiple of num_envs \(2\)"):
        FallingFruitQ(seed=0, num_envs=2).train(7)


def test_act_plays_the_envs():
    learner = FallingFruitQ(seed=0, num_envs=10)
    learner.train(20_000)
    env = falling_fruit_v0.parallel_env()
    caught = 0
    for episode in range(20):
        observations, _ = env.reset(seed=episode)
        while env.agents:
            observations, _, _, _, infos = env.step(learner.act(observations))
        caught += infos["arm_0"]["flat_reward"]
    assert caught >= 16
    fruits = FruitCollectionQ(seed=0, num_fruits=3, decomposition="per_fruit", aggregator="sum", num_envs=10)
    fruits.train(2_000)
    env = fruit_collection_v0.parallel_env(num_fruits=3)
    observations, _ = env.reset(seed=0)
    actions = fruits.act(observations)
    assert set(actions) == set(env.agents) and all(a.shape == (9,) and a.dtype == np.float32 for a in actions.values())
    env.step(actions)
    axes = FruitCollectionQ(seed=0, decomposition="axes")
    env = fruit_collection_v0.parallel_env(
        decomposition="axes", aggregator=ActionProduct((3, 3), fruit_collection_v0.AXES_TABLE)
    )
    observations, _ = env.reset(seed=0)
    env.step(axes.act(observations, explore=True))

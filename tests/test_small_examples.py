"""Fruit collection and falling fruit: invariants over random seeds and play, the cores, batch equivalence."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import given, settings
from hypothesis import strategies as st

from soc_envs import falling_fruit_v0, fruit_collection_v0
from soc_envs.core import falling_fruit as ff
from soc_envs.core import fruit_collection as fc
from soc_envs.core.rng import BatchUniforms, generators_from_seeds

SETTINGS = settings(max_examples=30, deadline=None, database=None)
SEEDS = st.integers(min_value=0, max_value=2**32 - 1)
ACTION_SEEDS = st.integers(min_value=0, max_value=2**16)


def random_action(space: spaces.Space, rng: np.random.Generator):
    if isinstance(space, spaces.Discrete):
        return int(rng.integers(space.n))
    return rng.normal(size=space.shape).astype(np.float32)


def assert_in_space(obs, space: spaces.Space, who: str) -> None:
    assert isinstance(obs, np.ndarray) and obs.dtype == space.dtype and obs.shape == space.shape, who
    assert space.contains(obs), (who, obs)


# -- fruit collection through the parallel env -----------------------------------------------


@st.composite
def fruit_settings(draw):
    decomposition = draw(st.sampled_from(["per_fruit", "axes"]))
    size = draw(st.integers(2, 8))
    fruits = 1 if decomposition == "axes" else draw(st.integers(1, min(6, size * size - 1)))
    aggregator = None if decomposition == "axes" else draw(st.sampled_from([None, "max", "majority_vote"]))
    max_cycles = draw(st.sampled_from([None, 5, 40]))
    return {"decomposition": decomposition, "size": size, "num_fruits": fruits, "aggregator": aggregator,
            "max_cycles": max_cycles}  # fmt: skip


@SETTINGS
@given(kwargs=fruit_settings(), seed=SEEDS, action_seed=ACTION_SEEDS)
def test_fruit_collection_env_invariants(kwargs, seed, action_seed):
    env = fruit_collection_v0.parallel_env(**kwargs)
    rng = np.random.default_rng(action_seed)
    observations, infos = env.reset(seed=seed)
    core = env.state_arrays
    n, size = kwargs["num_fruits"], kwargs["size"]
    cells = core.fruit_y[0] * size + core.fruit_x[0]
    assert np.unique(cells).size == n and core.robot_y[0] * size + core.robot_x[0] not in cells
    assert set(observations) == set(infos) == set(env.agents) == set(env.possible_agents)
    left: set[str] = set()
    limit = kwargs["max_cycles"] or 10_000
    for t in range(1, limit + 1):
        agents = list(env.agents)
        for agent, obs in observations.items():
            assert_in_space(obs, env.observation_space(agent), agent)
        assert_in_space(env.state(), env.state_space, "state")
        assert env.state()[0].sum() == 1 and env.state()[1].sum() == env.state_arrays.present.sum()
        before = env.state_arrays
        actions = {a: random_action(env.action_space(a), rng) for a in agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)
        after = env.state_arrays
        assert set(observations) == set(rewards) == set(terminations) == set(truncations) == set(infos) == set(agents)
        flat_action = infos[agents[0]]["flat_action"]
        assert 0 <= flat_action < 9 and all(i["flat_action"] == flat_action for i in infos.values())
        # the robot moved as the flat action says, clipped to the grid
        assert after.robot_x[0] == np.clip(before.robot_x[0] + fc.DX[flat_action], 0, size - 1)
        assert after.robot_y[0] == np.clip(before.robot_y[0] + fc.DY[flat_action], 0, size - 1)
        if kwargs["decomposition"] == "axes":
            h, v = actions["horizontal_0"], actions["vertical_0"]
            assert flat_action == fruit_collection_v0.AXES_TABLE[h, v]
            assert rewards["horizontal_0"] == float(after.robot_x[0] == after.fruit_x[0, 0])
            assert rewards["vertical_0"] == float(after.robot_y[0] == after.fruit_y[0, 0])
        eaten = before.present[0] & ~after.present[0]
        assert eaten.sum() <= 1
        for j in np.flatnonzero(eaten):
            assert (after.fruit_x[0, j], after.fruit_y[0, j]) == (after.robot_x[0], after.robot_y[0])
        if kwargs["decomposition"] == "per_fruit":
            for agent in agents:
                j = int(agent.split("_")[1])
                assert rewards[agent] == float(eaten[j]) and terminations[agent] == (
                    eaten[j] or not after.present.any()
                )
        finished = not after.present.any()
        assert infos[agents[0]]["flat_reward"] == float(finished)
        assert all(truncations.values()) == (not finished and t == limit)
        now = set(env.agents)
        assert now <= set(agents) and not (left & now), "an agent came back"
        left |= set(agents) - now
        if finished or t == limit:
            assert now == set()
            break
        if kwargs["decomposition"] == "per_fruit":
            assert now == {f"fruit_{j}" for j in np.flatnonzero(after.present[0])}
    assert env.agents == []


# -- falling fruit through the parallel env --------------------------------------------------


@st.composite
def falling_settings(draw):
    width = draw(st.integers(2, 9))
    return {
        "decomposition": draw(st.sampled_from(["acyclic", "cyclic"])),
        "width": width,
        "height": draw(st.integers(2, 9)),
        "reach": draw(st.integers(0, width - 1)),
        "max_cycles": draw(st.sampled_from([None, None, 1, 3])),
    }


@SETTINGS
@given(kwargs=falling_settings(), seed=SEEDS, action_seed=ACTION_SEEDS)
def test_falling_fruit_env_invariants(kwargs, seed, action_seed):
    env = falling_fruit_v0.parallel_env(**kwargs)
    rng = np.random.default_rng(action_seed)
    observations, _ = env.reset(seed=seed)
    w, h, reach = kwargs["width"], kwargs["height"], kwargs["reach"]
    length = h - 1 if kwargs["max_cycles"] is None else min(h - 1, kwargs["max_cycles"])
    acyclic = kwargs["decomposition"] == "acyclic"
    for t in range(1, length + 1):
        assert env.agents == ["body_0", "arm_0"]
        for agent, obs in observations.items():
            assert_in_space(obs, env.observation_space(agent), agent)
        s = env.state_arrays
        assert observations["arm_0"].tolist() == [s.fruit_x[0], s.fruit_y[0], s.body_x[0], s.basket_x[0]]
        assert observations["body_0"].tolist() == observations["arm_0"].tolist()[: 3 if acyclic else 4]
        assert_in_space(env.state(), env.state_space, "state")
        actions = {a: random_action(env.action_space(a), rng) for a in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)
        n = env.state_arrays
        assert infos["body_0"]["flat_action"] == 3 * actions["body_0"] + actions["arm_0"]
        assert abs(int(n.body_x[0]) - int(s.body_x[0])) <= 1 and 0 <= n.body_x[0] < w
        assert abs(int(n.offset[0])) <= reach and 0 <= n.basket_x[0] < w
        assert n.fruit_x[0] == s.fruit_x[0] and n.fruit_y[0] == t
        landed = t == h - 1
        caught = landed and n.basket_x[0] == n.fruit_x[0]
        assert infos["arm_0"]["flat_reward"] == float(caught)
        body_aligned, basket_aligned = float(n.body_x[0] == n.fruit_x[0]), float(n.basket_x[0] == n.fruit_x[0])
        if acyclic:
            assert rewards == {"body_0": body_aligned, "arm_0": float(caught)}
        else:
            assert rewards == {"body_0": float(caught), "arm_0": basket_aligned}
        assert terminations == {"body_0": landed, "arm_0": landed}
        assert truncations == dict.fromkeys(("body_0", "arm_0"), t == length and not landed)
    assert env.agents == []


def test_the_arm_folds_in_at_the_walls():
    config = ff.FallingFruitConfig(width=5, height=9, reach=2)
    s = ff.reset(config, BatchUniforms(generators_from_seeds([0])))
    s.body_x[:], s.offset[:] = 1, 0
    for arm, body, expect_body, expect_basket in [(0, 1, 1, 0), (0, 1, 1, 0), (1, 0, 0, 0), (2, 2, 1, 2)]:
        s = ff.step(config, s, np.array([body]), np.array([arm])).state
        assert (s.body_x[0], s.basket_x[0]) == (expect_body, expect_basket)


# -- the cores: batches are single games side by side -----------------------------------------


def test_fruit_collection_batch_equals_single_runs():
    config = fc.FruitCollectionConfig(size=5, num_fruits=3, max_steps=15)
    seeds = [3, 1, 4, 1, 5, 9]
    rng = np.random.default_rng(0)
    batch_u = BatchUniforms(generators_from_seeds(seeds))
    single_u = [BatchUniforms(generators_from_seeds([s])) for s in seeds]
    state = fc.reset(config, batch_u)
    singles = [fc.reset(config, u) for u in single_u]
    ends = 0
    for _ in range(300):
        for b, single in enumerate(singles):
            for name in ("robot_x", "robot_y", "fruit_x", "fruit_y", "present", "t"):
                np.testing.assert_array_equal(getattr(state, name)[b], getattr(single, name)[0])
        acts = rng.integers(0, 9, size=len(seeds))
        out = fc.step(config, state, acts)
        outs = [fc.step(config, s, acts[b : b + 1]) for b, s in enumerate(singles)]
        for b, o in enumerate(outs):
            assert out.reward[b] == o.reward[0] and out.terminated[b] == o.terminated[0]
            assert out.truncated[b] == o.truncated[0]
        state, singles = out.state, [o.state for o in outs]
        rows = np.flatnonzero(out.terminated | out.truncated)
        fc.reset_rows(config, state, batch_u, rows)
        for b in rows:
            singles[b] = fc.reset(config, single_u[b])
        ends += rows.size
    assert ends > 50


def test_falling_fruit_batch_equals_single_runs():
    config = ff.FallingFruitConfig(width=6, height=5, reach=1)
    seeds = [10, 11, 12, 10]
    rng = np.random.default_rng(1)
    batch_u = BatchUniforms(generators_from_seeds(seeds))
    single_u = [BatchUniforms(generators_from_seeds([s])) for s in seeds]
    state = ff.reset(config, batch_u)
    singles = [ff.reset(config, u) for u in single_u]
    for _ in range(100):
        for b, single in enumerate(singles):
            for name in ("fruit_x", "fruit_y", "body_x", "offset", "t"):
                np.testing.assert_array_equal(getattr(state, name)[b], getattr(single, name)[0])
        body, arm = rng.integers(0, 3, size=len(seeds)), rng.integers(0, 3, size=len(seeds))
        out = ff.step(config, state, body, arm)
        outs = [ff.step(config, s, body[b : b + 1], arm[b : b + 1]) for b, s in enumerate(singles)]
        assert [o.reward[0] for o in outs] == out.reward.tolist()
        state, singles = out.state, [o.state for o in outs]
        rows = np.flatnonzero(out.terminated)
        ff.reset_rows(config, state, batch_u, rows)
        for b in rows:
            singles[b] = ff.reset(config, single_u[b])


@pytest.mark.parametrize("seed", [0, 5])
def test_envs_are_their_cores_at_batch_size_one(seed):
    env = fruit_collection_v0.parallel_env(num_fruits=4, size=6)
    env.reset(seed=seed)
    core = fc.reset(env.config, BatchUniforms(generators_from_seeds([seed])))
    for name in ("robot_x", "robot_y", "fruit_x", "fruit_y"):
        np.testing.assert_array_equal(getattr(env.state_arrays, name), getattr(core, name))
    env = falling_fruit_v0.parallel_env()
    env.reset(seed=seed)
    core = ff.reset(env.config, BatchUniforms(generators_from_seeds([seed])))
    for name in ("fruit_x", "body_x", "offset"):
        np.testing.assert_array_equal(getattr(env.state_arrays, name), getattr(core, name))


def test_fruit_layouts_cover_the_grid():
    """Robot and fruits are uniform: over many resets every cell hosts each of them."""
    config = fc.FruitCollectionConfig(size=4, num_fruits=3)
    s = fc.reset(config, BatchUniforms(generators_from_seeds(range(400))))
    assert np.unique(s.robot_y * 4 + s.robot_x).size == 16
    assert np.unique(s.fruit_y * 4 + s.fruit_x).size == 16
    robot = (s.robot_y * 4 + s.robot_x)[:, None]
    fruit = s.fruit_y * 4 + s.fruit_x
    assert not (fruit == robot).any() and all(np.unique(row).size == 3 for row in fruit)

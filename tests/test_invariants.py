"""Property-based invariants over random seeds and random play, through the envs and the cores."""

from __future__ import annotations

import catalogue
import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import given, settings
from hypothesis import strategies as st

from soc_envs import catch_v0, pac_boy_v0
from soc_envs.core import catch, pac_boy, pac_boy_soc
from soc_envs.core import pac_boy_maze as maze
from soc_envs.core.catch import SILENT
from soc_envs.core.rng import BatchUniforms, generators_from_seeds

SETTINGS = settings(max_examples=40, deadline=None, database=None)
SEEDS = st.integers(min_value=0, max_value=2**32 - 1)
ACTION_SEEDS = st.integers(min_value=0, max_value=2**16)


def random_action(space: spaces.Space, rng: np.random.Generator):
    if isinstance(space, spaces.Discrete):
        return int(rng.integers(space.n))
    return rng.normal(size=space.shape).astype(np.float32)


def assert_in_space(obs, space: spaces.Space, who: str) -> None:
    assert isinstance(obs, np.ndarray), (who, type(obs))
    assert obs.dtype == space.dtype, (who, obs.dtype, space.dtype)
    assert obs.shape == space.shape, (who, obs.shape, space.shape)
    assert space.contains(obs), (who, obs)


def open_cell(c: int) -> bool:
    return 0 <= c < maze.NUM_CELLS and maze.MAZE[maze.CELL_Y[c]][maze.CELL_X[c]] != "#"


def adjacent(a: int, b: int) -> bool:
    return abs(int(maze.CELL_X[a]) - int(maze.CELL_X[b])) + abs(int(maze.CELL_Y[a]) - int(maze.CELL_Y[b])) == 1


# -- Pac-Boy, through the parallel env -----------------------------------------------------


@SETTINGS
@given(
    seed=SEEDS,
    action_seed=ACTION_SEEDS,
    obs_type=st.sampled_from(["index", "one_hot"]),
    action_type=st.sampled_from(["vote", "q_values"]),
    fruit_probability=st.sampled_from([0.5, 0.1, 0.02]),
)
def test_pac_boy_env_invariants(seed, action_seed, obs_type, action_type, fruit_probability):
    env = pac_boy_v0.parallel_env(obs_type=obs_type, action_type=action_type, fruit_probability=fruit_probability)
    check_pac_boy_episode(env, seed, action_seed)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("config", catalogue.params("invariants", "pac_boy"))
def test_pac_boy_env_invariants_on_the_catalogue(config, seed):
    check_pac_boy_episode(config.parallel_env(), seed, action_seed=seed + 10)


def check_pac_boy_episode(env, seed: int, action_seed: int) -> None:
    """One episode of random play from ``reset(seed=seed)``, every invariant checked at every step."""
    max_cycles = env.max_cycles
    rng = np.random.default_rng(action_seed)
    observations, infos = env.reset(seed=seed)
    assert set(observations) == set(infos) == set(env.agents)
    state_space = env.state_space
    left: set[str] = set()
    steps = 0
    while True:
        agents = list(env.agents)
        for agent, obs in observations.items():
            assert_in_space(obs, env.observation_space(agent), agent)
        global_state = env.state()
        assert_in_space(global_state, state_space, "state")
        core = env.state_arrays
        assert open_cell(int(core.pacboy[0])) and all(open_cell(int(g)) for g in core.ghosts[0])
        # the image agrees: Pac-Boy and the ghosts stand on open cells, one Pac-Boy
        assert global_state[3].sum() == 1 and not (global_state[3] & global_state[0]).any()
        assert 1 <= global_state[1].sum() <= 2 and not (global_state[1] & global_state[0]).any()
        if not agents:
            break
        live_fruit = {f"fruit_{i}" for i in np.flatnonzero(core.fruits[0])}
        assert set(agents) == live_fruit | {"ghost_0", "ghost_1"}
        assert not (left & set(agents)), "a fruit agent came back"
        actions = {a: random_action(env.action_space(a), rng) for a in agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)
        steps += 1
        after = env.state_arrays
        assert set(observations) == set(rewards) == set(terminations) == set(truncations) == set(infos) == set(agents)
        for agent, obs in observations.items():
            assert_in_space(obs, env.observation_space(agent), agent)
        flat = infos[agents[0]]["flat_reward"]
        assert all(info["flat_reward"] == flat for info in infos.values())
        assert all(info["flat_action"] == infos[agents[0]]["flat_action"] for info in infos.values())
        assert sum(rewards.values()) == pytest.approx(flat, abs=1e-6)
        # ghosts moved to a neighbouring cell; Pac-Boy moved at most one cell
        assert all(adjacent(int(a), int(b)) for a, b in zip(core.ghosts[0], after.ghosts[0], strict=True))
        assert after.pacboy[0] == core.pacboy[0] or adjacent(int(core.pacboy[0]), int(after.pacboy[0]))
        # fruit agents leave exactly when their fruit is eaten, and only then
        eaten = {f"fruit_{i}" for i in np.flatnonzero(core.fruits[0] & ~after.fruits[0])}
        assert len(eaten) <= 1
        for agent in eaten:
            assert rewards[agent] == 1.0 and terminations[agent]
        for agent in set(agents) - eaten - {"ghost_0", "ghost_1"}:
            assert rewards[agent] == 0.0
        ended = not after.fruits.any() or after.t[0] >= max_cycles
        assert all(terminations.values()) == (not after.fruits.any())
        assert all(truncations.values()) == (after.fruits.any() and after.t[0] >= max_cycles)
        now = set(env.agents)
        assert now <= set(agents)
        if ended:
            assert now == set()
        else:
            assert set(agents) - now == eaten
            assert not any(terminations[a] or truncations[a] for a in now)
        left |= set(agents) - now
        assert steps <= max_cycles
    assert steps == max_cycles or not env.state_arrays.fruits.any()


# -- Pac-Boy, the core at B = 1 ------------------------------------------------------------


@SETTINGS
@given(seed=SEEDS, prefix=st.lists(st.integers(0, 3), max_size=40), action_seed=ACTION_SEEDS)
def test_pac_boy_core_invariants(seed, prefix, action_seed):
    config = pac_boy.PacBoyConfig()
    u = BatchUniforms(generators_from_seeds([seed]))
    s = pac_boy.reset(config, u)
    assert 1 <= s.fruits.sum() <= 75
    # a drawn opening, then random play to the end of the episode
    actions = [*prefix, *np.random.default_rng(action_seed).integers(0, 4, size=300).tolist()][:300]
    for t, action in enumerate(actions, start=1):
        out = pac_boy.step(config, s, np.array([action]), u)
        n = out.state
        assert open_cell(int(n.pacboy[0])) and all(open_cell(int(g)) for g in n.ghosts[0])
        assert n.pacboy[0] == maze.MOVE[s.pacboy[0], action]
        assert all(adjacent(int(a), int(b)) for a, b in zip(s.ghosts[0], n.ghosts[0], strict=True))
        assert not (n.fruits & ~s.fruits).any(), "a fruit appeared"
        gone = np.flatnonzero(s.fruits[0] & ~n.fruits[0])
        assert gone.tolist() == ([out.eaten[0]] if out.eaten[0] >= 0 else [])
        if out.eaten[0] >= 0:
            assert maze.FRUIT_CELLS[out.eaten[0]] == n.pacboy[0]
        assert out.reward[0] == (out.eaten[0] >= 0) * 1.0 - 10.0 * out.contact[0].sum()
        assert pac_boy_soc.agent_rewards(config, out)[0].sum() == out.reward[0]
        env_ids, feats = pac_boy_soc.active_features(n)
        assert feats.size == n.fruits.sum() + 2 and (feats < pac_boy_soc.NUM_FEATURES).all()
        assert n.t[0] == t
        assert out.terminated[0] == (not n.fruits.any())
        assert out.truncated[0] == (n.fruits.any() and t >= 300)
        if out.terminated[0] or out.truncated[0]:
            break
        s = n
    assert out.terminated[0] or out.truncated[0]


# -- Catch, through the parallel env -------------------------------------------------------


@st.composite
def catch_settings(draw):
    size = draw(st.integers(5, 30))
    bbox = draw(st.integers(1, size))
    asi = draw(st.integers(1, 5))
    comm_reward = draw(st.sampled_from([0.0, 0.1, 0.5, 2.0]))
    comm_penalty = draw(st.sampled_from([None, None, 0.0, 0.01, 0.2]))
    max_cycles = draw(st.one_of(st.none(), st.integers(1, 40)))
    aggregator = draw(st.sampled_from([None, "sum", "majority_vote"]))
    return {
        "size": size,
        "bbox": bbox,
        "asi": asi,
        "comm_reward": comm_reward,
        "comm_penalty": comm_penalty,
        "max_cycles": max_cycles,
        "aggregator": aggregator,
    }


@SETTINGS
@given(kwargs=catch_settings(), seed=SEEDS, action_seed=ACTION_SEEDS)
def test_catch_env_invariants(kwargs, seed, action_seed):
    check_catch_episode(catch_v0.parallel_env(**kwargs), seed, action_seed)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("config", catalogue.params("invariants", "catch"))
def test_catch_env_invariants_on_the_catalogue(config, seed):
    check_catch_episode(config.parallel_env(), seed, action_seed=seed + 10)


def check_catch_episode(env, seed: int, action_seed: int) -> None:
    """One episode of random play from ``reset(seed=seed)``, every invariant checked at every step."""
    config = env.config
    rng = np.random.default_rng(action_seed)
    size, bbox = config.size, config.bbox
    penalty = config.comm_penalty
    messages = 3 if penalty is None else 4
    assert env.observation_space("high_0").shape == (1, size, size)
    assert env.observation_space("low_0").shape == (bbox * bbox + messages,)
    observations, infos = env.reset(seed=seed)
    assert infos["high_0"]["decision_step"] is True
    decision = True
    length = size - 1 if config.max_steps is None else min(size - 1, config.max_steps)
    for t in range(1, length + 1):
        assert env.agents == ["high_0", "low_0"]
        for agent, obs in observations.items():
            assert_in_space(obs, env.observation_space(agent), agent)
        low_box = observations["low_0"][: bbox * bbox].reshape(bbox, bbox)
        assert low_box[bbox - 1, bbox // 2] == 1  # the paddle
        assert 1 <= observations["high_0"].sum() <= 2
        seen = int(np.argmax(observations["low_0"][bbox * bbox :]))
        assert observations["low_0"][bbox * bbox :].sum() == 1
        actions = {a: random_action(env.action_space(a), rng) for a in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)
        flat = infos["low_0"]["flat_reward"]
        assert infos["high_0"]["flat_reward"] == flat
        assert flat in (-1.0, 0.0, 1.0)
        # the low agent: flat reward, plus the bonus exactly when it followed the message it saw
        followed = infos["low_0"]["flat_action"] == seen and seen != SILENT
        expected_low = flat + config.comm_reward * followed
        assert rewards["low_0"] == pytest.approx(expected_low, abs=1e-6)
        assert rewards["low_0"] == pytest.approx(flat, abs=1e-6) or rewards["low_0"] == pytest.approx(
            flat + config.comm_reward, abs=1e-6
        )
        # the high agent: the flat reward, minus the penalty at non-silent decisions
        sent = infos["low_0"]["message"]
        if decision:
            assert sent == actions["high_0"]
        else:
            assert sent == seen
        charged = penalty is not None and decision and sent != SILENT
        assert rewards["high_0"] == pytest.approx(flat - (penalty or 0.0) * charged, abs=1e-6)
        assert 1 <= infos["high_0"]["interval_length"] <= config.asi
        done = t == length
        landed = t == size - 1
        assert terminations == {"high_0": landed, "low_0": landed}
        assert truncations == {"high_0": done and not landed, "low_0": done and not landed}
        assert flat == 0.0 or landed
        assert infos["high_0"]["interval_end"] == (done or t % config.asi == 0)
        decision = infos["high_0"]["decision_step"]
        assert decision == (not done and t % config.asi == 0)
    for agent, obs in observations.items():
        assert_in_space(obs, env.observation_space(agent), agent)
    assert env.agents == []


@SETTINGS
@given(seed=SEEDS, size=st.integers(5, 30), data=st.data())
def test_catch_core_screen_and_box_agree(seed, size, data):
    """The box is a crop of the screen around the paddle, at every step of a random episode."""
    bbox = data.draw(st.integers(1, size))
    config = catch.CatchConfig(size=size, bbox=bbox)
    u = BatchUniforms(generators_from_seeds([seed]))
    s = catch.reset(config, u)
    acts = data.draw(st.lists(st.integers(0, 2), min_size=size - 1, max_size=size - 1))
    for t, a in enumerate(acts, start=1):
        scr = catch.screen(config, s)[0]
        padded = np.pad(scr, ((0, 0), (bbox, bbox)))
        left = int(s.paddle_x[0]) - bbox // 2 + bbox
        np.testing.assert_array_equal(catch.bounding_box(config, s)[0], padded[size - bbox :, left : left + bbox])
        out = catch.step(config, s, np.array([a]))
        assert 0 <= out.state.paddle_x[0] < size and abs(int(out.state.paddle_x[0]) - int(s.paddle_x[0])) <= 1
        assert out.terminated[0] == (t == size - 1)
        s = out.state

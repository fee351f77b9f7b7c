"""SoC tabular Q-learning on Pac-Boy: learning, exact batched updates, determinism, checkpoints, transfer, act."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.common.evaluation import evaluate_parallel
from baselines.linear.pac_boy import LinearQPacBoy
from baselines.tabular.soc_pac_boy import SoCTabularPacBoy
from baselines.tabular.updates import epsilon_greedy, sequential_update
from soc_envs import pac_boy_v0


def _contacts_per_step(result) -> float:
    return result.extra["contacts_per_episode"] / result.steps_per_episode


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_reaches_90_percent_of_the_upper_bound_within_100k_steps(seed):
    # the paper's settings and its online learner (num_envs=1); about 13 s per seed
    learner = SoCTabularPacBoy(seed=seed)
    learner.train(100_000)
    result = learner.evaluate(10_000)
    assert result.episodes >= 20
    assert result.score >= 0.9 * result.upper_bound, result


def test_sequential_update_composes_repeated_entries_in_order():
    rng = np.random.default_rng(0)
    for lr in (1.0, 0.3):
        table = rng.normal(size=7)
        index = rng.integers(0, 4, size=15)
        target = rng.normal(size=15)
        expected = table.copy()
        for i, t in zip(index, target, strict=True):
            expected[i] += lr * (t - expected[i])
        sequential_update(table, index, target, lr)
        np.testing.assert_allclose(table, expected, rtol=0, atol=1e-12)


def _reference_learn(learner, state, actions, outcome):
    """The updates one agent at a time, every target from the tables before the step."""
    fruit_before, ghost_before = learner.fruit_q.copy(), learner.ghost_q.copy()
    nxt = outcome.state
    for e in range(len(actions)):
        pac, a = state.pacboy[e], actions[e]
        for slot in np.flatnonzero(state.fruits[e]):
            eaten = outcome.eaten[e] == slot
            bootstrap = 0.0 if eaten or outcome.terminated[e] else fruit_before[slot, nxt.pacboy[e]].max()
            target = float(eaten) + learner.gamma * bootstrap
            learner.fruit_q[slot, pac, a] += learner.fruit_lr * (target - learner.fruit_q[slot, pac, a])
        for g in range(2):
            t, ghost = learner.ghost_table_of[g], state.ghosts[e, g]
            bootstrap = 0.0 if outcome.terminated[e] else ghost_before[t, nxt.pacboy[e], nxt.ghosts[e, g]].max()
            target = -10.0 * outcome.contact[e, g] + learner.gamma * bootstrap
            learner.ghost_q[t, pac, ghost, a] += learner.ghost_lr * (target - learner.ghost_q[t, pac, ghost, a])


@pytest.mark.parametrize("num_envs, share", [(1, True), (1, False), (4, True)])
def test_vectorised_updates_equal_a_per_agent_loop(num_envs, share):
    # fruit_lr < 1 so that repeated entries (several envs in one situation) matter
    learner = SoCTabularPacBoy(seed=3, num_envs=num_envs, share_ghost_table=share, fruit_lr=0.7)
    learner.train(2000 * num_envs)
    reference = SoCTabularPacBoy(seed=3, num_envs=num_envs, share_ghost_table=share, fruit_lr=0.7)
    reference.fruit_q[...], reference.ghost_q[...] = learner.fruit_q, learner.ghost_q
    envs = learner._train
    for _ in range(400):
        state = envs.state
        actions = epsilon_greedy(learner.q_values(state), 0.1, learner._explore)
        outcome = envs.step(actions)
        learner._learn(state, actions, outcome, frozenset(learner.schedule.agents))
        _reference_learn(reference, state, actions, outcome)
    np.testing.assert_allclose(learner.fruit_q, reference.fruit_q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(learner.ghost_q, reference.ghost_q, rtol=0, atol=1e-12)
    assert np.abs(learner.ghost_q).max() > 0 and learner.fruit_q.max() > 0


def test_q_values_sum_the_active_agents_only():
    learner = SoCTabularPacBoy(seed=0, share_ghost_table=False)
    rng = np.random.default_rng(1)
    learner.fruit_q[...] = rng.normal(size=learner.fruit_q.shape)
    learner.ghost_q[...] = rng.normal(size=learner.ghost_q.shape)
    state = learner._train.state
    pac, (g0, g1) = state.pacboy[0], state.ghosts[0]
    expected = learner.fruit_q[np.flatnonzero(state.fruits[0]), pac].sum(axis=0)
    expected = expected + learner.ghost_q[0, pac, g0] + learner.ghost_q[1, pac, g1]
    np.testing.assert_allclose(learner.q_values(state)[0], expected)


def test_same_seed_same_learner_different_seed_different():
    def run(seed):
        learner = SoCTabularPacBoy(seed=seed, num_envs=4)
        learner.train(6000)
        return learner, learner.evaluate(3000)

    (a, ra), (b, rb), (c, rc) = run(5), run(5), run(6)
    assert np.array_equal(a.fruit_q, b.fruit_q) and np.array_equal(a.ghost_q, b.ghost_q)
    assert ra.episodes > 0 and ra == rb  # dataclass equality, field by field
    assert not np.array_equal(a.ghost_q, c.ghost_q) and ra != rc


def test_evaluation_phases_are_reseeded_and_leave_training_alone():
    a, b = SoCTabularPacBoy(seed=1), SoCTabularPacBoy(seed=1)
    a.train(1000)
    first, second = a.evaluate(1500), a.evaluate(1500)
    assert a.eval_phase == 2 and first != second  # phase k plays games seeded eval_seed_base + k
    b.train(500)
    b.train(500)  # no evaluation between: training must not notice a's evaluations
    assert np.array_equal(a.fruit_q, b.fruit_q) and np.array_equal(a.ghost_q, b.ghost_q)
    c = SoCTabularPacBoy(seed=1)
    c.fruit_q[...], c.ghost_q[...] = a.fruit_q, a.ghost_q
    assert c.evaluate(1500) == first


def test_numpy_scalar_settings_are_stored_as_python_values(tmp_path):
    kwargs = {
        "seed": np.int64(3),
        "num_envs": np.int64(2),
        "fruit_lr": np.float64(0.5),
        "ghost_lr": np.float32(0.25),
        "gamma": np.float64(0.4),
        "epsilon": np.float64(0.1),
        "share_ghost_table": np.bool_(False),
        "max_steps": np.int32(50),
        "fruit_probability": np.float64(0.5),
        "eval_seed_base": np.int64(77),
    }
    learner = SoCTabularPacBoy(**kwargs, backend="numpy")
    config = learner._config()
    assert {k: type(v) for k, v in config.items()} == {k: type(v.item()) for k, v in kwargs.items()}
    assert config == {k: v.item() for k, v in kwargs.items()}
    assert type(learner.config.max_steps) is int and type(learner.config.fruit_probability) is float
    plain = SoCTabularPacBoy(**{k: v.item() for k, v in kwargs.items()}, backend="numpy")
    for each in (learner, plain):
        each.train(100)
    assert learner.evaluate(200) == plain.evaluate(200)
    assert np.array_equal(learner.ghost_q, plain.ghost_q)
    learner.save(tmp_path / "numpy_scalars.ckpt")
    assert SoCTabularPacBoy.load(tmp_path / "numpy_scalars.ckpt")._config() == config
    linear = LinearQPacBoy(seed=np.int64(1), lr=np.float64(0.01), epsilon_anneal_steps=np.int64(100))
    assert all(type(v) in (int, float) for v in linear._config().values()), linear._config()


@pytest.mark.parametrize("share", [True, False])
def test_shared_and_separate_ghost_tables_both_learn(share):
    learner = SoCTabularPacBoy(seed=0, num_envs=8, share_ghost_table=share)
    assert learner.ghost_q.shape == ((1,) if share else (2,)) + (76, 76, 4)
    untrained = SoCTabularPacBoy(seed=0).evaluate(5000)
    learner.train(40_000)
    result = learner.evaluate(5000)
    assert result.score > 0.5 * result.upper_bound > untrained.score
    if not share:  # each ghost agent learned its own table
        assert (learner.ghost_q[0] != 0).sum() > 100 and (learner.ghost_q[1] != 0).sum() > 100
        assert not np.array_equal(learner.ghost_q[0], learner.ghost_q[1])


def test_pretrained_ghost_agents_transfer(tmp_path):
    gains = []
    for seed in (0, 1):
        teacher = SoCTabularPacBoy(seed=seed, num_envs=8)
        teacher.pretrain("ghosts", 40_000)
        assert not teacher.fruit_q.any() and teacher.env_steps == 0 and teacher.pretrain_steps == 40_000
        # zero fruit tables: the greedy policy is a random walk that steers clear of ghosts
        random_walk = SoCTabularPacBoy(seed=seed).evaluate(5000)
        assert _contacts_per_step(teacher.evaluate(5000)) < 0.5 * _contacts_per_step(random_walk)
        teacher.save_tables(tmp_path / f"ghosts{seed}.npz")
        scores = []
        for transfer in (True, False):
            learner = SoCTabularPacBoy(seed=seed)
            if transfer:
                learner.load_tables(tmp_path / f"ghosts{seed}.npz", "ghosts")
                assert not learner.fruit_q.any() and np.array_equal(learner.ghost_q, teacher.ghost_q)
            learner.train(10_000)
            scores.append(learner.evaluate(10_000).score)
        gains.append(scores[0] - scores[1])
    # measured: +20 and +27 points after 10k steps (pre-trained vs from scratch, same games)
    assert np.mean(gains) > 5.0, gains


def test_pretrain_trains_only_what_it_is_asked(tmp_path):
    fruits = SoCTabularPacBoy(seed=2, num_envs=4)
    fruits.pretrain("fruits", 4000)
    assert fruits.fruit_q.any() and not fruits.ghost_q.any()
    both = SoCTabularPacBoy(seed=2, num_envs=4)
    both.pretrain("both", 4000)
    assert np.array_equal(both.fruit_q, fruits.fruit_q) and both.ghost_q.any()
    fresh = SoCTabularPacBoy(seed=2, num_envs=4)
    for name in ("pacboy", "ghosts", "fruits"):  # the training envs were not touched
        assert np.array_equal(getattr(both._train.state, name), getattr(fresh._train.state, name))

    both.save_tables(tmp_path / "both.npz")
    separate = SoCTabularPacBoy(seed=9, share_ghost_table=False)
    separate.load_tables(tmp_path / "both.npz", "ghosts")  # a shared table serves both ghost agents
    assert np.array_equal(separate.ghost_q[0], both.ghost_q[0]) and np.array_equal(separate.ghost_q[1], both.ghost_q[0])
    assert not separate.fruit_q.any()
    separate.save_tables(tmp_path / "separate.npz")
    with pytest.raises(ValueError, match="ghost tables"):
        SoCTabularPacBoy(seed=0).load_tables(tmp_path / "separate.npz", "ghosts")
    shared = SoCTabularPacBoy(seed=0)
    shared.load_tables(tmp_path / "both.npz", "fruits")
    assert np.array_equal(shared.fruit_q, both.fruit_q) and not shared.ghost_q.any()


def test_act_drives_the_pettingzoo_env_with_the_greedy_policy():
    learner = SoCTabularPacBoy(seed=0, num_envs=8)
    learner.train(24_000)
    env = pac_boy_v0.parallel_env(action_type="q_values")  # default aggregator: the sum
    observations, _ = env.reset(seed=11)
    compared = 0
    for _ in range(1000):
        if not env.agents:
            observations, _ = env.reset()
        actions = learner.act(observations)
        assert sorted(actions) == sorted(env.agents)  # finished fruit agents submit nothing
        assert all(q.dtype == np.float32 and q.shape == (4,) for q in actions.values())
        q_sum = learner.q_values(env.state_arrays)[0]
        np.testing.assert_allclose(sum(actions.values()), q_sum, rtol=1e-5, atol=1e-5)
        observations, _, _, _, infos = env.step(actions)
        top, second = np.sort(q_sum)[::-1][:2]
        if top - second > 1e-4:  # no tie, even after the float32 round trip
            compared += 1
            assert next(iter(infos.values()))["flat_action"] == int(np.argmax(q_sum))
    assert compared > 500
    # The learner's evaluation phase k is the env seeded eval_seed_base + k (ties drawn
    # from the same stream), so here, where no float32 rounding flips a near-tie, the
    # whole phase agrees exactly.
    seed = learner.eval_seed_base + learner.eval_phase
    through_env = evaluate_parallel(env, learner.act, steps=2000, seed=seed, count_fruits=True)
    assert through_env.episodes > 0 and through_env.score > 0.3 * through_env.upper_bound
    own = learner.evaluate(2000)
    for field in ("score", "episodes", "upper_bound"):
        assert getattr(own, field) == getattr(through_env, field)


def test_act_refuses_to_explore():
    with pytest.raises(ValueError, match="aggregator"):
        SoCTabularPacBoy(seed=0).act({"ghost_0": np.array([0, 1])}, explore=True)


@pytest.mark.parametrize(
    "kwargs, error",
    [
        ({"fruit_lr": -0.1}, ValueError),
        ({"ghost_lr": 0.0}, ValueError),
        ({"ghost_lr": 1.5}, ValueError),
        ({"gamma": 1.01}, ValueError),
        ({"gamma": -0.5}, ValueError),
        ({"epsilon": -0.1}, ValueError),
        ({"epsilon": 1.1}, ValueError),
        ({"num_envs": 0}, ValueError),
        ({"seed": -1}, ValueError),
        ({"max_steps": 0}, ValueError),
        ({"fruit_lr": "1"}, TypeError),
        ({"num_envs": 2.0}, TypeError),
        ({"seed": None}, TypeError),
        ({"share_ghost_table": "yes"}, TypeError),
    ],
)
def test_bad_constructor_values_raise(kwargs, error):
    with pytest.raises(error):
        SoCTabularPacBoy(**{"seed": 0, **kwargs})


def test_bad_calls_raise(tmp_path):
    learner = SoCTabularPacBoy(seed=0, num_envs=2)
    with pytest.raises(ValueError, match="which"):
        learner.pretrain("walls", 10)
    with pytest.raises(TypeError):
        learner.pretrain(1, 10)
    with pytest.raises(ValueError, match="multiple"):
        learner.train(3)
    with pytest.raises(ValueError):
        learner.train(-2)
    learner.save_tables(tmp_path / "t.npz")
    with pytest.raises(ValueError, match="which"):
        learner.load_tables(tmp_path / "t.npz", "all")
    with pytest.raises(ValueError, match="agent"):
        learner.act({"pacman_0": np.array(3)})

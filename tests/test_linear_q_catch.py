"""The linear Q-learning baseline on Catch (screen pixels + the low agent's box)."""

from __future__ import annotations

import copy
import json
import subprocess
import sys

import numpy as np
import pytest

from baselines.bench.registry import build_learner
from baselines.common.checkpoint import CheckpointError
from baselines.common.evaluation import evaluate_flat
from baselines.common.learner import run_epochs
from baselines.linear.catch import LinearQCatch
from soc_envs.core import catch
from soc_envs.envs.flat import CatchFlatEnv


@pytest.mark.parametrize("size", [7, 24, 48])
def test_features_are_the_screen_and_the_core_bounding_box(size):
    learner = LinearQCatch(size=size, seed=0)
    env = CatchFlatEnv(size=size)
    rng = np.random.default_rng(size)
    obs, _ = env.reset(seed=3)
    n, checked = size, 0
    for _ in range(400):
        if obs[0, n - 1].sum() == 1 and obs[0, : n - 1].any():  # the ball is above the bottom row
            state = env.unwrapped._state
            box = catch.bounding_box(env.config, state)[0]
            expected = np.concatenate([np.flatnonzero(obs), n * n + np.flatnonzero(box)])
            assert sorted(learner.features(obs)) == sorted(expected)
            np.testing.assert_allclose(learner.q_values(obs), learner.weights[expected].sum(axis=0))
            checked += 1
        obs, _, terminated, truncated, _ = env.step(int(rng.integers(3)))
        if terminated or truncated:
            obs, _ = env.reset()
    assert checked > 300


def test_runs_end_to_end_and_is_deterministic():
    def run(seed, act_first=False):
        learner = LinearQCatch(seed=seed, epsilon_anneal_steps=1000)
        if act_first:  # acting draws from a stream of its own: training must not notice
            obs, _ = CatchFlatEnv().reset(seed=0)
            assert {learner.act(obs, explore=True) for _ in range(50)} == {0, 1, 2}
        learner.train(3000)
        return learner, learner.evaluate(1000)

    (a, ra), (b, rb), (c, _) = run(3), run(3, act_first=True), run(4)
    assert a.env_steps == 3000 and a.weights.any() and ra.episodes == 1000 // 23
    assert np.array_equal(a.weights, b.weights) and ra == rb
    assert not np.array_equal(a.weights, c.weights)


def test_one_update_is_the_semi_gradient_of_the_active_features():
    learner = LinearQCatch(seed=1, epsilon_anneal_steps=100)
    learner.train(500)
    before, features = learner.weights.copy(), learner._features.copy()
    explore = np.random.Generator(np.random.PCG64())
    explore.bit_generator.state = learner.explore_rng.bit_generator.state
    env_copy = copy.deepcopy(learner.env)
    q = before[features].sum(axis=0)
    action = learner._epsilon_greedy(q, learner.schedule(learner.env_steps), explore)
    obs, reward, terminated, _, _ = env_copy.step(action)
    next_q = before[learner.features(obs)].sum(axis=0).max()
    target = reward if terminated else reward + learner.gamma * next_q
    expected = before.copy()
    expected[features, action] += learner.lr * (target - q[action])
    learner.train(1)
    np.testing.assert_allclose(learner.weights, expected, rtol=0, atol=1e-15)


def test_improves_over_a_random_policy_on_catch_24():
    # Measured (seeds 0-2): -0.54, -0.57, -0.55 after 20k steps, -0.22 to -0.33 after 100k; random -0.91.
    learner = LinearQCatch(size=24, seed=0)
    (record,) = run_epochs(learner, epochs=1, train_steps=20_000, eval_steps=3_000)
    rng = np.random.default_rng(0)
    random_play = evaluate_flat(CatchFlatEnv(size=24), lambda obs: int(rng.integers(3)), 3_000, seed=5)
    assert random_play.score < -0.8
    assert record.score > -0.75


def test_registered_for_the_benchmark_and_runs_as_a_script(tmp_path):
    learner = build_learner("linear_catch", {"size": 24}, seed=0)
    assert isinstance(learner, LinearQCatch)
    # CleanRL-style smoke test: the real code path, a few hundred steps, in a subprocess
    code = (
        "import json, sys\n"
        "from baselines.common.learner import run_epochs\n"
        "from baselines.linear.catch import LinearQCatch\n"
        "learner = LinearQCatch(size=24, seed=0)\n"
        "for r in run_epochs(learner, epochs=2, train_steps=200, eval_steps=100):\n"
        "    print(json.dumps({'env_steps': r.env_steps, 'score': r.score, 'episodes': r.episodes}))\n"
        f"learner.save({str(tmp_path / 'ck')!r})\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    rows = [json.loads(line) for line in out.stdout.splitlines()]
    assert [row["env_steps"] for row in rows] == [200, 400]
    assert all(np.isfinite(row["score"]) and row["episodes"] == 100 // 23 for row in rows)
    assert LinearQCatch.load(tmp_path / "ck").env_steps == 400


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"size": 4}, ValueError),
        ({"size": 24.0}, TypeError),
        ({"lr": 0.0}, ValueError),
        ({"gamma": 1.5}, ValueError),
        ({"epsilon_final": -0.1}, ValueError),
        ({"epsilon_anneal_steps": -1}, ValueError),
    ],
)
def test_bad_constructor_values_raise(kwargs, error):
    with pytest.raises(error):
        LinearQCatch(**kwargs)


def test_bad_calls_raise(tmp_path):
    learner = LinearQCatch(size=24, seed=0)
    with pytest.raises(ValueError, match="shape"):
        learner.act(np.zeros((1, 48, 48), dtype=np.uint8))
    with pytest.raises(ValueError):
        learner.train(-1)
    with pytest.raises(ValueError):
        learner.evaluate(0)
    (tmp_path / "other.ckpt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="truncated or corrupted"):
        LinearQCatch.load(tmp_path / "other.ckpt")
    learner.save(tmp_path / "linear.ckpt")
    data = (tmp_path / "linear.ckpt").read_bytes()
    (tmp_path / "linear.ckpt").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="truncated or corrupted"):
        LinearQCatch.load(tmp_path / "linear.ckpt")
    build_learner("soc_dqn", {"size": 13}, seed=0).save(tmp_path / "soc.ckpt")
    with pytest.raises(CheckpointError, match="'soc_dqn' checkpoint, not 'linear_catch'"):
        LinearQCatch.load(tmp_path / "soc.ckpt")


def test_catch_keywords_and_streams():
    learner = LinearQCatch(seed=3, size=13, bbox=5)
    assert learner.catch.size == 13 and learner.env.config is learner.catch and learner.bbox == 5
    assert learner.weights.shape == (13 * 13 + 5 * 5, 3)
    assert LinearQCatch.STREAMS == ("env", "explore", "act") and learner.eval_seed_base == 4_000_000
    with pytest.raises(TypeError, match="unknown Catch parameter"):
        LinearQCatch(seed=0, lr_=0.1)

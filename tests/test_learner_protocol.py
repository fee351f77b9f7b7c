"""The shared learner plumbing: schedules, evaluation phases, the epoch runner."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import soc_envs  # noqa: F401
from baselines.common.evaluation import evaluate_flat, evaluate_parallel
from baselines.common.exploration import LinearSchedule
from baselines.common.learner import EvalResult, Learner, run_epochs
from soc_envs import catch_v0, pac_boy_v0
from soc_envs.policies import catch_scripted


def test_linear_schedule():
    schedule = LinearSchedule(1.0, 0.1, 100)
    assert schedule(0) == 1.0
    assert schedule(50) == pytest.approx(0.55)
    assert schedule(100) == schedule(10_000) == pytest.approx(0.1)
    assert LinearSchedule(0.1, 0.1, 0)(0) == 0.1
    with pytest.raises(ValueError, match="epsilon"):
        LinearSchedule(1.5, 0.1, 10)
    with pytest.raises(ValueError, match="anneal_steps"):
        LinearSchedule(1.0, 0.1, -1)


def test_evaluate_parallel_counts_only_completed_episodes():
    env = catch_v0.parallel_env(size=24)
    rng = np.random.default_rng(0)
    result = evaluate_parallel(env, lambda obs: catch_scripted(env, obs, rng), steps=100, seed=3)
    # 23 steps per episode: 4 complete episodes in 100 steps, each a catch
    assert result.episodes == 4 and result.score == 1.0 and result.steps_per_episode == 23
    assert result.upper_bound is None


def test_evaluate_parallel_upper_bound_is_the_mean_fruit_count():
    env = pac_boy_v0.parallel_env(max_cycles=50)
    starts = []
    for k in range(3):
        env.reset(seed=7) if k == 0 else env.reset()
        starts.append(sum(a.startswith("fruit_") for a in env.agents))
        while env.agents:
            env.step(dict.fromkeys(env.agents, 0))
    result = evaluate_parallel(env, lambda obs: dict.fromkeys(obs, 0), steps=160, seed=7, count_fruits=True)
    assert result.episodes == 3  # going up eats only a few fruits: every episode lasts its 50 steps
    assert result.upper_bound == pytest.approx(np.mean(starts))


def test_evaluate_flat_with_no_completed_episode_is_nan():
    env = gym.make("soc_envs/Catch-v0", size=24)
    result = evaluate_flat(env, lambda obs: 1, steps=10, seed=0)
    assert result.episodes == 0 and math.isnan(result.score)
    result = evaluate_flat(env, lambda obs: 1, steps=46, seed=0)
    assert result.episodes == 2 and result.steps_per_episode == 23


class _CountingLearner(Learner):
    name = "counting"

    def train(self, steps):
        self.env_steps += steps

    def act(self, observation, explore=False):
        return 0

    def evaluate(self, steps):
        return EvalResult(score=float(self.env_steps), steps_per_episode=1.0, episodes=steps, extra={"x": 2.0})

    def save(self, path):
        raise NotImplementedError

    @classmethod
    def load(cls, path):
        raise NotImplementedError


def test_run_epochs_follows_the_protocol():
    seen = []
    records = list(run_epochs(_CountingLearner(seed=0), epochs=3, train_steps=10, eval_steps=5, on_epoch=seen.append))
    assert [r.epoch for r in records] == [0, 1, 2]
    assert [r.env_steps for r in records] == [10, 20, 30]
    assert [r.score for r in records] == [10.0, 20.0, 30.0]
    assert seen == records
    row = records[0].as_row()
    assert row["x"] == 2.0 and "extra" not in row and row["episodes"] == 5

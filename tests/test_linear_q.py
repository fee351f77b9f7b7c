"""The linear Q-learning baseline on Pac-Boy's 17,252 features."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import soc_envs  # noqa: F401  (registers soc_envs/PacBoy-v0)
from baselines.common.evaluation import evaluate_flat
from baselines.linear.pac_boy import LinearQPacBoy
from baselines.tabular.updates import epsilon_greedy
from soc_envs.core import pac_boy, pac_boy_soc
from soc_envs.core.rng import BatchUniforms, generators_from_seeds


def test_runs_end_to_end_and_is_deterministic():
    def run(seed, act_first=False):
        learner = LinearQPacBoy(seed=seed, epsilon_anneal_steps=2000)
        if act_first:  # acting draws from a stream of its own: training must not notice
            obs = np.zeros(pac_boy_soc.NUM_FEATURES, dtype=np.uint8)
            obs[[0, 6000, 12000]] = 1
            assert {learner.act(obs, explore=True) for _ in range(50)} == {0, 1, 2, 3}
        learner.train(3000)
        return learner, learner.evaluate(2000)

    (a, ra), (b, rb), (c, rc) = run(3), run(3, act_first=True), run(4)
    assert rc != ra
    assert a.env_steps == 3000 and a.weights.any() and ra.episodes > 0
    assert np.array_equal(a.weights, b.weights) and ra == rb
    assert not np.array_equal(a.weights, c.weights)


@pytest.mark.parametrize("num_envs", [1, 3])
def test_updates_equal_the_dense_semi_gradient(num_envs):
    learner = LinearQPacBoy(seed=2, num_envs=num_envs, epsilon_anneal_steps=1000)
    learner.train(600 * num_envs)
    weights = learner.weights.copy()
    envs = learner._train
    for _ in range(200):
        state = envs.state
        x = pac_boy_soc.features(state).astype(np.float64)  # dense [B, 17252], reference only
        q = x @ weights
        np.testing.assert_allclose(learner.q_values(state), q, rtol=0, atol=1e-12)
        actions = epsilon_greedy(learner._acting_q_values(state), learner._epsilon(), learner._explore)
        outcome = envs.step(actions)
        learner._learn(state, actions, outcome, frozenset(learner.schedule.agents))
        next_q = (pac_boy_soc.features(outcome.state) @ weights).max(axis=1)
        target = outcome.reward + learner.gamma * np.where(outcome.terminated, 0.0, next_q)
        delta = target - q[np.arange(num_envs), actions]
        for e, a in enumerate(actions):  # a minibatch: the B updates add up
            weights[:, a] += learner.lr * delta[e] * x[e]
    np.testing.assert_allclose(learner.weights, weights, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_improves_over_a_random_policy(seed):
    # A CI-sized budget with a shorter anneal (the paper's 1 -> 0 over 150k is far slower).
    # Measured: at this budget the greedy policy has mostly learned to keep out of the
    # ghosts' way (about a third of a random walk's contacts) and eats little fruit.
    random_walk = LinearQPacBoy(seed=seed).evaluate(10_000)  # zero weights: every action ties
    learner = LinearQPacBoy(seed=seed, num_envs=4, epsilon_anneal_steps=20_000)
    learner.train(40_000)
    result = learner.evaluate(10_000)
    assert result.score > random_walk.score + 5.0, (result, random_walk)


def test_act_plays_the_flat_features_view():
    learner = LinearQPacBoy(seed=0)
    learner.weights[...] = np.random.default_rng(0).normal(size=learner.weights.shape)  # no ties
    uniforms = BatchUniforms(generators_from_seeds([5]))
    state = pac_boy.reset(learner.config, uniforms)
    for _ in range(20):
        action = learner.act(pac_boy_soc.features(state)[0])
        assert isinstance(action, int) and action == int(np.argmax(learner.q_values(state)[0]))
        state = pac_boy.step(learner.config, state, np.array([action]), uniforms).state
    # the flat view seeded like evaluation phase k plays the same games as learner.evaluate
    env = gym.make("soc_envs/PacBoy-v0", obs_type="features")
    through_env = evaluate_flat(env, learner.act, steps=1500, seed=learner.eval_seed_base + learner.eval_phase)
    own = learner.evaluate(1500)
    assert own.episodes > 0 and (own.score, own.episodes) == (through_env.score, through_env.episodes)


@pytest.mark.parametrize(
    "kwargs, error",
    [
        ({"lr": -0.005}, ValueError),
        ({"lr": 0.0}, ValueError),
        ({"gamma": 1.5}, ValueError),
        ({"epsilon_initial": 1.5}, ValueError),
        ({"epsilon_final": -0.1}, ValueError),
        ({"epsilon_anneal_steps": -1}, ValueError),
        ({"num_envs": 0}, ValueError),
        ({"lr": "0.1"}, TypeError),
        ({"epsilon_anneal_steps": 1.5}, TypeError),
        ({"num_envs": None}, TypeError),
    ],
)
def test_bad_constructor_values_raise(kwargs, error):
    with pytest.raises(error):
        LinearQPacBoy(**{"seed": 0, **kwargs})


def test_bad_calls_raise():
    learner = LinearQPacBoy(seed=0, num_envs=2)
    with pytest.raises(ValueError, match="shape"):
        learner.act(np.zeros(10, dtype=np.uint8))
    with pytest.raises(ValueError, match="multiple"):
        learner.train(5)

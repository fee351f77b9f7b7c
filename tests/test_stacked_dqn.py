"""The fast DQN paths: the hand-written stacked network, the flat RMSprop, seeds trained together."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from baselines.dqn.agent import DQNConfig
from baselines.dqn.catch import FlatDQNCatch
from baselines.dqn.networks import PaperQNetwork
from baselines.dqn.stacked.learner import FlatDQNCatchSeeds, seed_weights
from baselines.dqn.stacked.network import FlatRMSprop, StackedQNetwork

torch.set_num_threads(1)

QUICK = DQNConfig(learning_starts=50, buffer_size=500, target_update=20, epsilon_anneal_steps=200)
# Catch 24 / 48 (conv1 padded), 26 (both convs padded), 84 (DQN-2013 filters), Pac-Boy (4 channels, 3x3 / 1)
SHAPES = [(1, 24, 24), (1, 26, 26), (1, 48, 48), (1, 84, 84), (4, 11, 11)]


def _networks(shape, count, seed=0):
    torch.manual_seed(seed)
    return [PaperQNetwork(shape, 3) for _ in range(count)]


@pytest.mark.parametrize("shape", SHAPES)
def test_stacked_forward_and_gradient_match_autograd(shape):
    reference = _networks(shape, 2)
    stacked = StackedQNetwork(copy.deepcopy(reference), shape)
    g = torch.Generator().manual_seed(1)
    obs = torch.randint(0, 2, (2, 8, *shape), dtype=torch.uint8, generator=g)
    actions = torch.randint(0, 3, (2, 8), generator=g)
    target = 2 * torch.randn(2, 8, generator=g)  # some errors beyond the Huber threshold
    grad = torch.full_like(stacked.params, float("nan"))  # every entry must be overwritten or padding
    with torch.no_grad():
        q = stacked.forward(stacked.views(stacked.params), obs)
        loss = stacked.loss_and_grad(stacked.views(stacked.params), obs, actions, target, 1.0, grad)
    for s, net in enumerate(reference):
        expected_q = net(obs[s])
        torch.testing.assert_close(q[s], expected_q, rtol=1e-5, atol=1e-6)
        chosen = expected_q.gather(1, actions[s][:, None]).squeeze(1)
        expected_loss = F.huber_loss(chosen, target[s])
        expected_loss.backward()
        flat = torch.cat([p.grad.reshape(-1) for p in net.parameters()])
        torch.testing.assert_close(loss[s], expected_loss.detach(), rtol=1e-5, atol=1e-7)
        torch.testing.assert_close(grad[s, : flat.numel()], flat, rtol=1e-4, atol=1e-7)


def test_modules_are_views_of_the_stacked_buffer():
    nets = _networks((1, 24, 24), 3)
    before = [copy.deepcopy(n.state_dict()) for n in nets]
    stacked = StackedQNetwork(nets, (1, 24, 24))
    for net, state in zip(nets, before, strict=True):
        for key, value in net.state_dict().items():
            assert torch.equal(value, state[key])  # the weights were copied in
    stacked.params[1].zero_()
    assert all(float(p.abs().sum()) == 0 for p in nets[1].parameters())
    assert all(float(p.abs().sum()) > 0 for p in nets[0].parameters())
    with pytest.raises(TypeError):
        StackedQNetwork([torch.nn.Linear(2, 3)], (1, 24, 24))


def test_flat_rmsprop_is_torch_rmsprop_bit_for_bit():
    torch.manual_seed(0)
    params = [torch.randn(300, 7), torch.randn(13)]
    flat = torch.cat([p.reshape(-1) for p in params])[None].clone()
    torch_params = [torch.nn.Parameter(p.clone()) for p in params]
    ours = FlatRMSprop(flat, lr=1e-3, alpha=0.95, eps=0.01, momentum=0.95)
    theirs = torch.optim.RMSprop(torch_params, lr=1e-3, alpha=0.95, eps=0.01, momentum=0.95, foreach=True)
    reached_denormals = False
    for step in range(300):
        # tiny gradients first: square averages in the denormal range, where the clamp acts
        scale = 1e-20 if step < 100 else 1.0
        grads = [scale * torch.randn_like(p) for p in params]
        for p, g in zip(torch_params, grads, strict=True):
            p.grad = g.clone()
        theirs.step()
        ours.step(torch.cat([g.reshape(-1) for g in grads])[None])
        reached_denormals |= 0 < float(ours.square_avg.min()) < 1.17e-38
    assert reached_denormals
    assert torch.equal(flat[0], torch.cat([p.detach().reshape(-1) for p in torch_params]))


def _learners(seed: int, num_seeds: int, seed_chunk: int | None = None) -> FlatDQNCatchSeeds:
    return FlatDQNCatchSeeds(size=24, seed=seed, num_seeds=num_seeds, config=QUICK, seed_chunk=seed_chunk)


@pytest.mark.parametrize("seed_chunk", [None, 3])  # one pass per seed (the CPU default), or all in one
def test_seeds_trained_together_equal_each_seed_trained_alone(seed_chunk):
    together = _learners(3, 3, seed_chunk)
    together.train(400)  # 350 transitions learned from, 87 updates, 20 target syncs
    together_eval = together.evaluate_seeds(100)
    for i, seed in enumerate(together.seeds):
        alone = _learners(seed, 1)
        alone.train(400)
        assert all(torch.equal(a, b) for a, b in zip(seed_weights(together, i), seed_weights(alone, 0), strict=True))
        np.testing.assert_array_equal(together.agent.buffer.actions[i], alone.agent.buffer.actions[0])
        np.testing.assert_array_equal(together.agent.buffer.obs[i], alone.agent.buffer.obs[0])
        assert together.agent.optimizer.square_avg[i].equal(alone.agent.optimizer.square_avg[0])
        assert together_eval[i] == alone.evaluate_seeds(100)[0]
    assert not torch.equal(seed_weights(together, 0)[0], seed_weights(together, 1)[0])


def test_one_seed_follows_flat_dqn_to_float32_rounding():
    # same streams and schedule as FlatDQNCatch; only the conv kernels differ (summation order)
    ours, flat = _learners(4, 1), FlatDQNCatch(size=24, seed=4, config=QUICK)
    ours.train(400)
    flat.train(400)
    np.testing.assert_array_equal(ours.agent.buffer.actions[0], flat.agent.buffer.actions)
    np.testing.assert_array_equal(ours.agent.buffer.rewards[0], flat.agent.buffer.rewards)
    # atol 1e-5: under the default optimizer (eps 1e-7) a weight whose gradient is near 0 steps by up
    # to lr * g / (|g| + eps), so a rounding difference in g moves it by more than under eps 0.01
    # (measured: 4 of 131072 weights differ, by at most 3.4e-6); a real divergence is steps of lr = 1e-3
    for a, b in zip(seed_weights(ours, 0), flat.agent.online.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)
    assert ours.agent.updates == flat.agent.updates and ours.agent.steps == flat.agent.steps


def test_seed_s_of_a_stack_has_flat_dqns_streams_and_evaluation_seeds():
    learner, flat = _learners(5, 2), FlatDQNCatch(size=24, seed=6, config=QUICK)
    np.testing.assert_array_equal(learner._obs[1], flat._obs)
    assert learner.eval_seed_bases == [6_000_000, 7_000_000] and flat.eval_seed_base == 7_000_000
    assert learner.explore_rngs[1].bit_generator.state == flat.explore_rngs["flat"].bit_generator.state
    assert learner.envs[0].config == learner.catch and learner.catch.size == 24


def test_multiseed_bad_input():
    with pytest.raises(ValueError, match="num_seeds"):
        FlatDQNCatchSeeds(num_seeds=0)
    with pytest.raises(TypeError):
        FlatDQNCatchSeeds(num_seeds=1.5)
    learner = _learners(0, 2)
    with pytest.raises(ValueError, match="observation"):
        learner.act(np.zeros((3, 1, 24, 24), np.uint8))
    with pytest.raises(ValueError, match="steps"):
        learner.train(-1)
    with pytest.raises(ValueError, match="seed_chunk"):
        FlatDQNCatchSeeds(num_seeds=2, seed_chunk=0)

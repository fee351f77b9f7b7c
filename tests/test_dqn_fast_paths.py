"""The DQN's CPU fast paths: acting in numpy, denormals flushed in the update, one thread per process.

Each changes float bits at most (the learning agreement is a results file,
``docs/results/dqn_fast_act_agreement.md``); these tests pin what must hold exactly.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch
from torch import nn

from baselines.dqn.agent import DQNAgent, DQNConfig, Transition
from baselines.dqn.denormals import flushed_denormals, flushing
from baselines.dqn.networks import LowAgentNetwork, PaperQNetwork
from baselines.dqn.numpy_forward import numpy_q_function

# Catch 24 / 48 (padded conv1), Catch 84, Pac-Boy's 11x11 with several channels
SHAPES = [(1, 24, 24), (1, 48, 48), (1, 84, 84), (3, 11, 11)]


def _torch_q(network: nn.Module, obs: np.ndarray) -> np.ndarray:
    with torch.inference_mode():
        return network(torch.from_numpy(obs)).numpy()


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("batch", [1, 5])
@pytest.mark.parametrize("layout", [torch.contiguous_format, torch.channels_last])  # the agents' layout on the CPU
def test_the_numpy_conv_net_equals_torch_and_follows_the_live_weights(
    shape: tuple[int, int, int], batch: int, layout: torch.memory_format
) -> None:
    torch.manual_seed(shape[-1])
    network = PaperQNetwork(shape, 4).to(memory_format=layout)
    forward = numpy_q_function(network)
    assert forward is not None
    rng = np.random.default_rng(batch)
    for _ in range(3):
        obs = (rng.random((batch, *shape)) < 0.1).astype(np.uint8)
        expected = _torch_q(network, obs)
        got = forward(obs)
        assert got.shape == (batch, 4) and got.dtype == np.float32
        np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-6)
        with torch.no_grad():  # in place, as RMSprop steps: the numpy views must see it
            for p in network.parameters():
                p.mul_(1.5).add_(0.01)
    network.load_state_dict(PaperQNetwork(shape, 4).state_dict())  # copies into the same storage
    np.testing.assert_allclose(forward(obs), _torch_q(network, obs), rtol=1e-5, atol=1e-6)


def test_the_numpy_forward_takes_float_observations_and_reuses_nothing_stale() -> None:
    network = PaperQNetwork((1, 24, 24), 3)
    forward = numpy_q_function(network)
    rng = np.random.default_rng(0)
    first = rng.random((1, 1, 24, 24)).astype(np.float32)
    second = np.zeros((1, 1, 24, 24), np.float32)
    forward(first)
    # the padded input buffer is reused: a second call must not see the first one's pixels
    np.testing.assert_allclose(forward(second), _torch_q(network, second), rtol=1e-5, atol=1e-6)


def test_the_numpy_low_agent_net_equals_torch() -> None:
    torch.manual_seed(1)
    network = LowAgentNetwork(bbox=5, num_messages=4)
    forward = numpy_q_function(network)
    rng = np.random.default_rng(1)
    box = (rng.random((6, 25)) < 0.2).astype(np.uint8)
    obs = np.concatenate([box, np.eye(4, dtype=np.uint8)[rng.integers(0, 4, 6)]], axis=1)
    np.testing.assert_allclose(forward(obs), _torch_q(network, obs), rtol=1e-5, atol=1e-6)


def test_other_networks_act_through_torch() -> None:
    assert numpy_q_function(nn.Sequential(nn.Flatten(), nn.Linear(4, 2))) is None
    assert numpy_q_function(PaperQNetwork((1, 24, 24), 3).double()) is None
    odd = PaperQNetwork((3, 11, 11), 3)  # a conv weight neither contiguous nor channels-last
    odd.trunk.convs[2].weight.data = odd.trunk.convs[2].weight.data.transpose(2, 3).contiguous().transpose(2, 3)
    assert numpy_q_function(odd) is None


def test_the_agent_keeps_conv_weights_channels_last_on_the_cpu_and_acts_through_numpy() -> None:
    agent = DQNAgent(PaperQNetwork((1, 84, 84), 3), 3, (1, 84, 84), DQNConfig(), np.random.default_rng(0))
    for network in (agent.online, agent.target):
        conv = network.trunk.convs[2]
        assert conv.weight.is_contiguous(memory_format=torch.channels_last) and not conv.weight.is_contiguous()
    assert agent._numpy_q is not None
    obs = (np.random.default_rng(1).random((2, 1, 84, 84)) < 0.1).astype(np.uint8)
    np.testing.assert_array_equal(agent.greedy(obs), _torch_q(agent.online, obs).argmax(axis=1))
    agent = DQNAgent(
        nn.Sequential(nn.Flatten(), nn.Linear(4, 2)), 2, (4,), DQNConfig(), np.random.default_rng(0), np.float32
    )
    assert agent._numpy_q is None
    assert agent.greedy(np.eye(4, dtype=np.float32)).shape == (4,)


def test_greedy_actions_through_numpy_are_torchs_argmax() -> None:
    torch.manual_seed(2)
    agent = DQNAgent(PaperQNetwork((1, 24, 24), 3), 3, (1, 24, 24), DQNConfig(), np.random.default_rng(0))
    assert agent._numpy_q is not None
    obs = (np.random.default_rng(2).random((64, 1, 24, 24)) < 0.05).astype(np.uint8)
    q = _torch_q(agent.online, obs)
    gap = np.sort(q, axis=1)[:, -1] - np.sort(q, axis=1)[:, -2]
    clear = gap > 1e-5  # a near-tie may go either way under another summation order
    assert clear.sum() > 48
    actions = agent.greedy(obs)
    assert actions.dtype == np.int64
    assert (actions[clear] == q.argmax(axis=1)[clear]).all()


def test_flushed_denormals_flushes_inside_and_restores_the_callers_setting() -> None:
    assert not flushing()
    with flushed_denormals():
        assert flushing()
        with flushed_denormals():
            assert flushing()
        assert flushing()  # the inner block found it on and left it on
    assert not flushing()
    torch.set_flush_denormal(True)
    try:
        with flushed_denormals():
            assert flushing()
        assert flushing()  # a caller who flushes keeps flushing
    finally:
        torch.set_flush_denormal(False)
    with pytest.raises(RuntimeError), flushed_denormals():
        raise RuntimeError("inside")
    assert not flushing()


def test_an_update_flushes_denormals_and_leaves_the_caller_alone() -> None:
    config = DQNConfig(learning_starts=4, batch_size=4, train_freq=1, buffer_size=64)
    agent = DQNAgent(PaperQNetwork((1, 24, 24), 3), 3, (1, 24, 24), config, np.random.default_rng(0))
    seen = []
    update = agent._update
    agent._update = lambda: seen.append(flushing()) or update()  # what the update's body runs under
    obs = np.zeros((1, 24, 24), np.uint8)
    for _ in range(6):
        agent.observe(Transition(obs, 1, 0.5, 0.9, obs))
    assert seen == [True, True]
    assert not flushing()


def test_use_one_thread_limits_torch_and_blas() -> None:
    code = (
        "import json, numpy, torch\n"
        "from threadpoolctl import threadpool_info\n"
        "from baselines.common.threads import use_one_thread\n"
        "use_one_thread()\n"
        "blas = [i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas']\n"
        "print(json.dumps({'torch': torch.get_num_threads(), 'blas': blas}))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    threads = json.loads(result.stdout)
    assert threads["torch"] == 1
    assert threads["blas"] and set(threads["blas"]) == {1}

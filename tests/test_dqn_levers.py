"""benchmarks/dqn_levers.py: the numpy forward equals torch's, and every lever puts the learner back."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import dqn_levers  # noqa: E402

from baselines.dqn.agent import DQNConfig  # noqa: E402
from baselines.dqn.catch import FlatDQNCatch  # noqa: E402
from baselines.dqn.networks import PaperQNetwork  # noqa: E402


@pytest.mark.parametrize("size", [24, 48, 84])
def test_the_numpy_forward_equals_torch_and_follows_the_live_weights(size: int) -> None:
    torch.manual_seed(size)
    network = PaperQNetwork((1, size, size), 3)
    forward = dqn_levers.NumpyGreedy(network, size)
    rng = np.random.default_rng(size)
    obs = (rng.random((8, 1, size, size)) < 0.05).astype(np.uint8)
    for _ in range(2):
        with torch.inference_mode():
            expected = network(torch.from_numpy(obs)).numpy()
        got = np.stack([forward.q_values(obs[i : i + 1]) for i in range(len(obs))])
        np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-6)
        assert (forward(obs) == expected.argmax(axis=1)).all()
        with torch.no_grad():  # an in-place step, as RMSprop's: the numpy views must see it
            for p in network.parameters():
                p.mul_(1.5).add_(0.01)


def test_every_lever_puts_the_learner_back() -> None:
    learner = FlatDQNCatch(seed=0, size=24, config=DQNConfig(learning_starts=8, batch_size=4, **{
        k: v for k, v in dqn_levers.STEADY.items() if k != "learning_starts"
    }))  # fmt: skip
    learner.train(20)
    greedy = learner.agent.greedy
    for name, lever in dqn_levers.LEVERS.items():
        with lever(learner):
            learner.train(4)
            learner.agent.greedy(learner._obs[None])
        assert learner.agent.greedy == greedy, name
        assert torch.backends.mkldnn.enabled, name
        assert all(p.is_contiguous() for p in learner.agent.online.parameters()), name
    assert dqn_levers.check_numpy_forward(learner) <= 1e-5
    parts = dqn_levers.profile_step(learner, 8)
    assert set(parts) == {"act", "env_step", "observe_store", "updates"} and all(v >= 0 for v in parts.values())


def test_the_sb3_levers_put_torch_back() -> None:
    threads = torch.get_num_threads()
    for name, lever in dqn_levers.SB3_LEVERS.items():
        with lever(None):
            pass
        assert torch.get_num_threads() == threads, name
        assert torch.backends.mkldnn.enabled, name

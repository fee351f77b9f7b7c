"""benchmarks/dqn_levers.py: every lever puts the learner back, and the profile covers a training step."""

from __future__ import annotations

import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import dqn_levers  # noqa: E402

from baselines.dqn.agent import DQNConfig  # noqa: E402
from baselines.dqn.catch import FlatDQNCatch  # noqa: E402


def test_every_lever_puts_the_learner_back() -> None:
    learner = FlatDQNCatch(seed=0, size=24, config=DQNConfig(learning_starts=8, batch_size=4, **{
        k: v for k, v in dqn_levers.STEADY.items() if k != "learning_starts"
    }))  # fmt: skip
    learner.train(20)
    agent = learner.agent
    numpy_q = agent._numpy_q
    assert numpy_q is not None  # the adopted path: acting in numpy
    for name, lever in dqn_levers.LEVERS.items():
        with lever(learner):
            learner.train(4)
            agent.greedy(learner._obs[None])
        assert agent._numpy_q is numpy_q, name
        assert "update" not in vars(agent), name  # the method again, which flushes denormals
        assert torch.backends.mkldnn.enabled, name
        assert all(p.is_contiguous() for p in agent.online.parameters()), name
    parts = dqn_levers.profile_step(learner, 8)
    assert set(parts) == {"act", "env_step", "observe_store", "updates"} and all(v >= 0 for v in parts.values())


def test_the_sb3_levers_put_torch_back() -> None:
    threads = torch.get_num_threads()
    for name, lever in dqn_levers.SB3_LEVERS.items():
        with lever(None):
            pass
        assert torch.get_num_threads() == threads, name
        assert torch.backends.mkldnn.enabled, name

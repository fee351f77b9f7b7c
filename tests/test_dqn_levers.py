"""benchmarks/dqn_levers.py: every lever puts the learner back, and the profile covers a training step."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import dqn_levers  # noqa: E402

from baselines.common.rmsprop import RMSprop  # noqa: E402
from baselines.dqn.agent import DQNConfig  # noqa: E402
from baselines.dqn.catch import FlatDQNCatch  # noqa: E402
from baselines.dqn.networks import PaperQNetwork  # noqa: E402


def test_every_lever_puts_the_learner_back() -> None:
    learner = FlatDQNCatch(seed=0, size=24, config=DQNConfig(learning_starts=8, batch_size=4, **{
        k: v for k, v in dqn_levers.STEADY.items() if k != "learning_starts"
    }))  # fmt: skip
    learner.train(20)
    agent = learner.agent
    assert agent._numpy_q is not None  # the adopted path: acting in numpy
    for name, lever in dqn_levers.LEVERS.items():
        with lever(learner):
            learner.train(4)
            agent.greedy(learner._obs[None])
        assert agent._numpy_q is not None, name
        obs = learner._obs[None]
        with torch.inference_mode():  # acting follows the live weights (a lever may have replaced them)
            expected = agent.online(torch.from_numpy(obs)).numpy()
        np.testing.assert_allclose(agent._numpy_q(obs), expected, rtol=1e-5, atol=1e-6)
        assert "update" not in vars(agent), name  # the method again, which flushes denormals
        assert type(agent.optimizer) is RMSprop, name
        assert torch.backends.mkldnn.enabled, name
        for network in (agent.online, agent.target):
            for conv in (network.trunk.convs[0], network.trunk.convs[2]):
                assert conv.weight.is_contiguous(memory_format=torch.channels_last), name
    steps = agent.steps
    parts = dqn_levers.profile_step(learner, 8)  # learning started: two of the 8 steps update (train_freq 4)
    assert set(parts) == {"act", "env_step", "observe_store", "updates"} and all(v > 0 for v in parts.values())
    assert agent.steps == steps + 8  # the learner's own loop ran
    for target, name in ((learner.env, "step"), (learner.env, "reset"), (agent, "act"), (agent, "observe")):
        assert name not in vars(target), name  # the wrappers are gone
    assert "update" not in vars(agent)


def test_the_sb3_levers_put_torch_back() -> None:
    threads = torch.get_num_threads()
    optimizer = RMSprop([torch.nn.Parameter(torch.zeros(3))])
    learner = SimpleNamespace(model=SimpleNamespace(policy=SimpleNamespace(optimizer=optimizer)))
    for name, lever in dqn_levers.SB3_LEVERS.items():
        with lever(learner):
            if name == "torch_rmsprop":
                assert type(optimizer) is torch.optim.RMSprop  # torch's own step while on
        assert torch.get_num_threads() == threads, name
        assert torch.backends.mkldnn.enabled, name
        assert type(optimizer) is RMSprop, name


def test_the_update_floor_counts_the_updates_multiply_adds() -> None:
    # docs/speed.md derives 47.7M multiply-adds for a batch-32 Catch 24 update: forward 12.3M
    # for each of online and target, backward 23.1M (weight gradients of all four layers,
    # input gradients of all but conv1)
    network = PaperQNetwork((1, 24, 24), 3)
    gemms = dqn_levers.update_gemms(network, 32)
    assert len(gemms) == 4 * 2 + 4 + 3
    forward = sum(m * k * n for m, k, n in gemms[:4])
    assert forward == 32 * (121 * 25 * 16 + 16 * 400 * 32 + 512 * 256 + 256 * 3)
    total = sum(m * k * n for m, k, n in gemms)
    assert total == 3 * forward + 32 * (16 * 400 * 32 + 512 * 256 + 256 * 3)
    assert round(forward / 1e6, 1) == 12.3 and round(total / 1e6, 1) == 47.7
    floor = dqn_levers.gemm_floor_ms(network, 32, repeats=1)
    assert floor["multiply_adds"] == sum(m * k * n for m, k, n in gemms) and floor["floor_ms"] > 0


def test_the_soc_lever_puts_the_numpy_low_update_back() -> None:
    from baselines.dqn.catch import SoCDQNCatch

    learner = SoCDQNCatch(seed=0, size=24, config=DQNConfig(learning_starts=8, batch_size=4, **{
        k: v for k, v in dqn_levers.STEADY.items() if k != "learning_starts"
    }))  # fmt: skip
    learner.train(20)
    numpy_update = learner.low._numpy_update
    assert numpy_update is not None and learner.high._numpy_update is None  # the conv net updates in torch
    before = learner.low.online.body[0].weight.detach().clone()
    with dqn_levers.SOC_LEVERS["torch_low_update"](learner):
        assert learner.low._numpy_update is None
        learner.low.update()  # torch's update of the same state
    assert learner.low._numpy_update is numpy_update
    assert not torch.equal(learner.low.online.body[0].weight, before)
    rows = dqn_levers.measure_soc(repeats=1, train_steps=4, calls=1)
    assert [row["lever"] for row in rows] == ["torch_low_update"]
    assert rows[0]["train"]["off_steps_per_s"] > 0 and rows[0]["low_update"]["on_ms"] > 0

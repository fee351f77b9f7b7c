"""The Catch low agent's update in numpy (baselines/dqn/numpy_update.py) against torch's, and where it applies."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from baselines.common.rmsprop import RMSprop
from baselines.dqn.agent import DQNAgent, DQNConfig, Transition
from baselines.dqn.networks import LowAgentNetwork, PaperQNetwork
from baselines.dqn.numpy_update import numpy_update_function

BBOX, MESSAGES = 15, 4
OBS = BBOX * BBOX + MESSAGES


def _pair(seed: int = 0, **optimizer) -> tuple[LowAgentNetwork, LowAgentNetwork, RMSprop]:
    torch.manual_seed(seed)
    online = LowAgentNetwork(BBOX, MESSAGES)
    target = copy.deepcopy(online).requires_grad_(False)
    settings = {"lr": 1e-3, "alpha": 0.95, "eps": 1e-7, "momentum": 0.0, "foreach": True, **optimizer}
    return online, target, RMSprop(online.parameters(), **settings)


def _batches(count: int, seed: int = 1, size: int = 32):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield {
            "obs": (rng.random((size, OBS)) < 0.1).astype(np.uint8),
            "next_obs": (rng.random((size, OBS)) < 0.1).astype(np.uint8),
            "actions": rng.integers(0, 3, size),
            # large rewards put some errors past the Huber delta: both branches of the loss run
            "rewards": rng.choice([-3.0, 0.0, 0.5, 3.0], size).astype(np.float32),
            "discounts": np.where(rng.random(size) < 0.2, 0.0, 0.65).astype(np.float32),
        }


def _torch_update(online, target, optimizer, batch, delta=1.0) -> float:
    """DQNAgent's torch update, written out (the reference)."""
    with torch.no_grad():
        next_q = target(torch.from_numpy(batch["next_obs"])).max(dim=1).values
        goal = torch.from_numpy(batch["rewards"]) + torch.from_numpy(batch["discounts"]) * next_q
    q = online(torch.from_numpy(batch["obs"])).gather(1, torch.from_numpy(batch["actions"])[:, None]).squeeze(1)
    loss = F.huber_loss(q, goal, delta=delta)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    return float(loss.detach())


def test_the_numpy_update_follows_torchs_update_step_for_step() -> None:
    reference, ours = _pair(), _pair()
    update = numpy_update_function(*ours, huber_delta=1.0)
    assert update is not None
    for step, batch in enumerate(_batches(60)):
        if step == 30:  # a target sync halfway, as the agent does
            for online, target, _ in (reference, ours):
                target.load_state_dict(online.state_dict())
        expected = _torch_update(*reference, batch)
        assert update(batch) == pytest.approx(expected, rel=1e-5)
    for mine, theirs in zip(ours[0].parameters(), reference[0].parameters(), strict=True):
        # 60 RMSprop steps of lr 1e-3: up to 0.06 moved; summation order differs by ~1e-6
        np.testing.assert_allclose(mine.detach().numpy(), theirs.detach().numpy(), rtol=0, atol=2e-5)
    mine_state, their_state = ours[2].state_dict(), reference[2].state_dict()
    assert mine_state["param_groups"] == their_state["param_groups"]
    for index, state in their_state["state"].items():
        assert set(mine_state["state"][index]) == set(state) == {"step", "square_avg"}
        assert float(mine_state["state"][index]["step"]) == float(state["step"]) == 60.0
        assert mine_state["state"][index]["step"].dtype == state["step"].dtype
        np.testing.assert_allclose(mine_state["state"][index]["square_avg"], state["square_avg"], rtol=1e-3, atol=1e-12)


def test_a_wrong_gradient_is_caught() -> None:
    """The comparison above is sensitive: the update with a doubled learning rate fails it."""
    reference, ours = _pair(), _pair(lr=2e-3)
    update = numpy_update_function(*ours, huber_delta=1.0)
    for batch in _batches(5):
        _torch_update(*reference, batch)
        update(batch)
    differences = [
        float(np.abs(m.detach().numpy() - t.detach().numpy()).max())
        for m, t in zip(ours[0].parameters(), reference[0].parameters(), strict=True)
    ]
    assert max(differences) > 1e-3


def test_the_optimizer_goes_on_in_torch_after_numpy_steps_and_a_reload() -> None:
    """The state the numpy update keeps is torch's: load_state_dict and torch's own step carry on."""
    reference, ours = _pair(), _pair()
    update = numpy_update_function(*ours, huber_delta=1.0)
    batches = list(_batches(20))
    for batch in batches[:10]:
        _torch_update(*reference, batch)
        update(batch)
    saved = copy.deepcopy(ours[2].state_dict())
    ours[2].load_state_dict(saved)  # new state tensors: the update must read them, not stale views
    for batch in batches[10:13]:
        _torch_update(*reference, batch)
        update(batch)
    weight = ours[0].body[0].weight
    weight.data = weight.data.clone()  # the parameter's storage moves: the update must write the new one
    for batch in batches[13:15]:
        _torch_update(*reference, batch)
        update(batch)
    for batch in batches[15:]:
        _torch_update(*reference, batch)
        _torch_update(*ours, batch)
    for mine, theirs in zip(ours[0].parameters(), reference[0].parameters(), strict=True):
        np.testing.assert_allclose(mine.detach().numpy(), theirs.detach().numpy(), rtol=0, atol=2e-5)
    assert float(ours[2].state_dict()["state"][0]["step"]) == 20.0


@pytest.mark.parametrize(
    "settings",
    [{"momentum": 0.9}, {"centered": True}, {"weight_decay": 1e-4}, {"maximize": True}],
)
def test_optimizer_settings_it_does_not_cover_keep_torchs_update(settings) -> None:
    assert numpy_update_function(*_pair(**settings), huber_delta=1.0) is None


def test_other_networks_keep_torchs_update() -> None:
    torch.manual_seed(0)
    conv = PaperQNetwork((1, 24, 24), 3)
    assert numpy_update_function(conv, copy.deepcopy(conv), RMSprop(conv.parameters()), 1.0) is None
    online, target, _ = _pair()
    other = torch.optim.SGD(online.parameters(), lr=0.1)
    assert numpy_update_function(online, target, other, 1.0) is None
    subset = RMSprop(list(online.parameters())[:2])
    assert numpy_update_function(online, target, subset, 1.0) is None
    double = copy.deepcopy(online).double()
    assert numpy_update_function(double, copy.deepcopy(double), RMSprop(double.parameters()), 1.0) is None


def _agent(seed: int) -> DQNAgent:
    torch.manual_seed(seed)
    config = DQNConfig(learning_starts=20, train_freq=2, target_update=16, buffer_size=200)
    network = LowAgentNetwork(BBOX, MESSAGES)
    return DQNAgent(network, 3, (OBS,), config, np.random.default_rng(seed))


def test_the_agent_updates_its_low_agent_network_in_numpy_and_resumes_exactly() -> None:
    rng = np.random.default_rng(5)
    transitions = [
        Transition(
            obs=(rng.random(OBS) < 0.1).astype(np.uint8),
            action=int(rng.integers(3)),
            reward=float(rng.choice([-1.0, 0.0, 1.0])),
            discount=0.65,
            next_obs=(rng.random(OBS) < 0.1).astype(np.uint8),
        )
        for _ in range(120)
    ]
    straight, resumed = _agent(0), _agent(0)
    assert straight._numpy_update is not None
    for transition in transitions[:60]:
        straight.observe(transition)
        resumed.observe(transition)
    resumed.load_state_dict(copy.deepcopy(resumed.state_dict()))
    for transition in transitions[60:]:
        straight.observe(transition)
        resumed.observe(transition)
    assert straight.updates == resumed.updates == (120 - 20) // 2
    for a, b in zip(straight.online.state_dict().values(), resumed.online.state_dict().values(), strict=True):
        assert torch.equal(a, b)  # bit for bit: the numpy update is deterministic
    assert not torch.equal(straight.online.body[0].weight, _agent(0).online.body[0].weight)  # it learned

"""OneSpace: every agent in one observation space and one action space, checked against the raw env."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.test import parallel_api_test

from soc_envs import catch_v0, falling_fruit_v0, fruit_collection_v0, pac_boy_v0
from soc_envs.core import pac_boy_maze as maze
from soc_envs.integrations.one_space import OneSpace, default_group

ENVS = {
    "catch": lambda: catch_v0.parallel_env(size=12),
    "catch-penalty": lambda: catch_v0.parallel_env(size=12, comm_penalty=0.01),
    "pac-boy": lambda: pac_boy_v0.parallel_env(max_cycles=60),
    "pac-boy-one-hot": lambda: pac_boy_v0.parallel_env(max_cycles=60, obs_type="one_hot"),
    "fruit-collection": lambda: fruit_collection_v0.parallel_env(),
    "falling-fruit": lambda: falling_fruit_v0.parallel_env(),
}


def random_actions(env, rng):
    actions = {}
    for agent in env.agents:
        space = env.action_space(agent)
        if isinstance(space, spaces.Discrete):
            n = int(env.env.action_space(agent).n)  # the agent's own actions (within its mask)
            actions[agent] = int(space.start + rng.integers(n))
        else:
            actions[agent] = rng.standard_normal(space.shape).astype(space.dtype)
    return actions


@pytest.mark.parametrize("name", sorted(ENVS))
@pytest.mark.parametrize("dtype", [np.uint8, np.float32])
def test_rows_are_the_flattened_observations_of_a_twin_env(name, dtype):
    """Row = [group one-hot | gymnasium.spaces.flatten(raw obs) | zeros]; rewards, dones, infos unchanged."""
    raw, view = ENVS[name](), OneSpace(ENVS[name](), dtype=dtype)
    tag = len(view.groups)
    shared = view.observation_space(view.possible_agents[0])
    assert shared.dtype == dtype and shared.shape == (view.width,)
    rng = np.random.default_rng(0)
    raw_obs, raw_infos = raw.reset(seed=3)
    rows, infos = view.reset(seed=3)
    steps = 0
    while True:
        assert list(rows) == list(raw_obs) and raw.agents == view.agents
        for agent, row in rows.items():
            flat = spaces.flatten(raw.observation_space(agent), raw_obs[agent])
            assert row.dtype == dtype and shared.contains(row)
            assert row[:tag].tolist() == [float(g == view.group_of(agent)) for g in view.groups]
            np.testing.assert_array_equal(row[tag : tag + flat.size], flat)
            assert not row[tag + flat.size :].any()  # zero padding
            assert view.observation_space(agent) is shared
            assert view.action_space(agent) is view.action_space(view.possible_agents[0])
        for agent, info in infos.items():
            mask = info.pop("action_mask", None)
            assert (mask is not None) == view.masked
            if view.masked:
                assert mask is view.action_mask(agent)
        assert infos == raw_infos
        if not raw.agents:
            break
        actions = random_actions(view, rng)
        raw_obs, raw_rewards, raw_terms, raw_truncs, raw_infos = raw.step(actions)
        rows, rewards, terms, truncs, infos = view.step(actions)
        assert (rewards, terms, truncs) == (raw_rewards, raw_terms, raw_truncs)
        steps += 1
    assert steps > 5


def test_group_order_and_widths():
    catch = OneSpace(catch_v0.parallel_env(size=24))
    assert catch.groups == ("high", "low") and catch.width == 2 + 24 * 24
    pac = OneSpace(pac_boy_v0.parallel_env())
    assert pac.groups == ("fruit", "ghost") and pac.width == 2 + 2 * maze.NUM_CELLS
    assert OneSpace(pac_boy_v0.parallel_env(obs_type="one_hot")).width == 2 + maze.NUM_CELLS**2
    assert OneSpace(catch_v0.parallel_env(size=24), group_tag=False).width == 24 * 24
    assert [default_group(a) for a in ("fruit_12", "ghost_0", "pacman", "a_b", "_3")] == [
        "fruit",
        "ghost",
        "pacman",
        "a_b",
        "_3",
    ]
    # custom groups: the one-hot follows their first appearance in possible_agents
    custom = OneSpace(catch_v0.parallel_env(size=12), groups={"high_0": "b", "low_0": "a"})
    assert custom.groups == ("b", "a")
    rows, _ = custom.reset(seed=0)
    assert rows["high_0"][:2].tolist() == [1, 0] and rows["low_0"][:2].tolist() == [0, 1]


def test_pac_boy_rows_and_finished_agents():
    par = pac_boy_v0.parallel_env(max_cycles=300)
    view = OneSpace(par)
    rows, _ = view.reset(seed=5)
    assert len(rows) < 77  # about half of the fruit agents are absent from the start
    rng = np.random.default_rng(1)
    eaten = 0
    while view.agents:
        before = list(view.agents)
        rows, rewards, terms, _, _ = view.step({a: int(rng.integers(4)) for a in before})
        assert list(rows) == before  # the agents that acted, finishing ones included
        pac = int(par.state_arrays.pacboy[0])
        for agent, row in rows.items():
            assert row.sum() == (2 if agent.startswith("fruit") else 3)  # group bit + one-hot(s)
            assert row[2 + pac] == 1  # every agent sees Pac-Boy's cell
            if agent.startswith("ghost"):
                ghost = int(par.state_arrays.ghosts[0, int(agent[-1])])
                assert row[1] == 1 and row[2 + maze.NUM_CELLS + ghost] == 1
        for agent in before:
            if agent.startswith("fruit") and terms[agent] and view.agents:
                assert rewards[agent] == 1.0 and agent not in view.agents
                eaten += 1
    assert eaten > 0


def test_masks_for_unequal_discrete_spaces():
    raw = catch_v0.parallel_env(size=12, comm_penalty=0.01)  # high_0 Discrete(4) (silent), low_0 Discrete(3)
    view = OneSpace(catch_v0.parallel_env(size=12, comm_penalty=0.01))
    assert view.masked and view.action_space("low_0") == spaces.Discrete(4)
    assert view.action_masks().tolist() == [[1, 1, 1, 1], [1, 1, 1, 0]]
    _, infos = view.reset(seed=0)
    raw.reset(seed=0)
    assert infos["low_0"]["action_mask"].tolist() == [1, 1, 1, 0]
    with pytest.raises(ValueError, match=r"action 3 for low_0 is outside its action space Discrete\(3\)"):
        view.step({"high_0": 3, "low_0": 3})
    # nothing changed: the view goes on exactly as the twin that never saw the bad action
    rows, rewards, _, _, infos = view.step({"high_0": 3, "low_0": 2})
    raw_obs, raw_rewards, _, _, _ = raw.step({"high_0": 3, "low_0": 2})
    assert rewards == raw_rewards
    np.testing.assert_array_equal(rows["low_0"][2:], raw_obs["low_0"])  # box 144 + message 4: the widest
    assert infos["high_0"]["action_mask"].tolist() == [1, 1, 1, 1]
    assert not OneSpace(catch_v0.parallel_env()).masked
    with pytest.raises(ValueError, match="Discrete"):
        OneSpace(fruit_collection_v0.parallel_env()).action_mask("fruit_0")  # Box actions have no mask


def test_same_seed_same_rollout():
    def rollout():
        view = OneSpace(pac_boy_v0.parallel_env(max_cycles=40), dtype="float32")
        rows, _ = view.reset(seed=11)
        out = [np.stack(list(rows.values()))]
        rng = np.random.default_rng(2)
        while view.agents:
            rows, rewards, *_ = view.step({a: int(rng.integers(4)) for a in view.agents})
            out += [np.stack(list(rows.values())), np.array(list(rewards.values()))]
        return out

    first, second = rollout(), rollout()
    assert len(first) == len(second) and all(np.array_equal(a, b) for a, b in zip(first, second, strict=True))


def test_rows_of_a_step_are_fresh_arrays():
    view = OneSpace(catch_v0.parallel_env(size=12))
    rows, _ = view.reset(seed=0)
    kept = rows["high_0"].copy()
    view.step({"high_0": 1, "low_0": 1})
    np.testing.assert_array_equal(rows["high_0"], kept)  # an old row never changes


@pytest.mark.parametrize("name", ["catch", "pac-boy", "catch-penalty"])
def test_parallel_api_test(name):
    parallel_api_test(OneSpace(ENVS[name]()), num_cycles=60)


class _BoxEnv(ParallelEnv):
    """Two agents with the given observation and action spaces (spaces only: enough for the constructor)."""

    metadata = {"name": "box_env"}
    possible_agents = ["a_0", "b_0"]

    def __init__(self, observations: tuple, actions: tuple = (spaces.Discrete(2), spaces.Discrete(2))) -> None:
        self.agents = []
        self._obs = dict(zip(self.possible_agents, observations, strict=True))
        self._actions = dict(zip(self.possible_agents, actions, strict=True))

    def observation_space(self, agent):
        return self._obs[agent]

    def action_space(self, agent):
        return self._actions[agent]


FLOAT_BOX = spaces.Box(-1.0, 1.0, (3,), np.float32)
WIDE_INT = spaces.Box(0, 300, (2,), np.int16)
SMALL_INT = spaces.Box(0, 5, (2,), np.int16)


def test_dtype_rules_and_bounds():
    with pytest.raises(ValueError, match="float Box.*float32"):
        OneSpace(_BoxEnv((FLOAT_BOX, SMALL_INT)))  # uint8 would truncate the float observation
    with pytest.raises(ValueError, match="do not fit dtype uint8"):
        OneSpace(_BoxEnv((SMALL_INT, WIDE_INT)))
    with pytest.raises(ValueError, match="Dict"):
        OneSpace(_BoxEnv((spaces.Dict({"x": SMALL_INT}), SMALL_INT)))
    space = OneSpace(_BoxEnv((FLOAT_BOX, SMALL_INT)), dtype="float32").observation_space("a_0")
    # element-wise over both agents: a_0's [-1, 1] and b_0's [0, 5] overlap in positions 2 and 3
    assert space.low.tolist() == [0, 0, -1, -1, -1] and space.high.tolist() == [1, 1, 5, 5, 1]
    space = OneSpace(_BoxEnv((SMALL_INT, WIDE_INT)), dtype="int16").observation_space("b_0")
    assert space.dtype == np.int16 and space.high.tolist() == [1, 1, 300, 300]


def test_bad_input():
    with pytest.raises(TypeError, match="ParallelEnv"):
        OneSpace(catch_v0.env())
    with pytest.raises(TypeError, match="dtype"):
        OneSpace(catch_v0.parallel_env(), dtype="not a dtype")
    with pytest.raises(ValueError, match="integer or float"):
        OneSpace(catch_v0.parallel_env(), dtype="U4")
    with pytest.raises(TypeError, match="group_tag"):
        OneSpace(catch_v0.parallel_env(), group_tag=1)
    with pytest.raises(ValueError, match="cannot share one space"):
        OneSpace(catch_v0.parallel_env(aggregator="sum"))  # Discrete(3) messages, Box(3) Q-values
    with pytest.raises(ValueError, match="cannot share one space"):
        OneSpace(_BoxEnv((SMALL_INT, SMALL_INT), (spaces.Discrete(2), spaces.Discrete(3, start=1))))
    with pytest.raises(ValueError, match="missing"):
        OneSpace(catch_v0.parallel_env(), groups={"high_0": "h"})
    with pytest.raises(TypeError, match="groups"):
        OneSpace(catch_v0.parallel_env(), groups=["high", "low"])
    view = OneSpace(catch_v0.parallel_env())
    with pytest.raises(ValueError, match="unknown agent"):
        view.observation_space("fruit_0")
    with pytest.raises(ValueError, match="unknown agent"):
        view.action_space("fruit_0")
    with pytest.raises(ValueError, match="unknown agent"):
        view.group_of("fruit_0")
    with pytest.raises(ValueError, match="before reset"):
        view.step({"high_0": 1, "low_0": 1})
    view.reset(seed=0)
    with pytest.raises(ValueError, match="missing actions"):
        view.step({"high_0": 1})


def test_shared_policy_vec_env_builds_on_the_view():
    pytest.importorskip("stable_baselines3")
    from soc_envs.integrations.sb3_shared import SharedPolicyVecEnv

    # Catch's two agents through the view: one SB3 policy for both, rows of 2 + 24 * 24
    venv = SharedPolicyVecEnv(OneSpace(catch_v0.parallel_env(size=24), dtype="float32"))
    assert venv.num_envs == 2 and venv.observation_space.shape == (2 + 576,)
    venv.seed(0)
    obs = venv.reset()
    raw_obs, _ = catch_v0.parallel_env(size=24).reset(seed=0)
    np.testing.assert_array_equal(obs[1], np.concatenate([[0, 1], raw_obs["low_0"], np.zeros(576 - 228)]))
    for t in range(23):
        obs, rewards, dones, infos = venv.step(np.array([1, 1]))
        assert dones.all() == (t == 22)
    assert infos[1]["terminal_observation"].shape == (578,) and abs(rewards[0]) == 1
    # SB3 has no action masks: a view that masks actions is refused
    with pytest.raises(ValueError, match="action space"):
        SharedPolicyVecEnv(OneSpace(catch_v0.parallel_env(comm_penalty=0.01)))
    # agents that share a space go through the view too (here: falling fruit's are unequal, so refused)
    with pytest.raises(ValueError, match="OneSpace"):
        SharedPolicyVecEnv(falling_fruit_v0.parallel_env())
    assert SharedPolicyVecEnv(OneSpace(falling_fruit_v0.parallel_env(), dtype="float32")).num_envs == 2


def test_docs_examples_print_what_they_say(capsys):
    import re
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "integrations" / "one_space.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", doc, flags=re.S)
    assert blocks
    for block in blocks:
        exec(compile(block, "docs/integrations/one_space.md", "exec"), {})
        expected = [line[2:] for line in block.splitlines() if line.startswith("# ")]
        assert capsys.readouterr().out.splitlines() == expected


def test_the_view_needs_numpy_and_pettingzoo_only():
    import subprocess
    import sys

    code = (
        "import sys\n"
        "import soc_envs.integrations.one_space\n"
        "heavy = {'torch', 'stable_baselines3', 'pufferlib', 'supersuit', 'torchrl', 'ray'} & set(sys.modules)\n"
        "print(sorted(heavy))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert result.stdout.strip() == "[]"

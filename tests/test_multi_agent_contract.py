"""Our RLlib adapter against RLlib's MultiAgentEnv contract, re-stated without RLlib.

The clauses are those of ``soc_envs/integrations/multi_agent.py``'s docstring (RLlib 2.60's
``MultiAgentEnv`` and ``MultiAgentEpisode.add_env_step`` rules). ``tests/test_rllib.py``
runs the same adapter through RLlib itself where ``ray[rllib]`` is installed.
"""

from __future__ import annotations

import subprocess
import sys

import catalogue
import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo import ParallelEnv

from soc_envs.integrations.multi_agent import ALL, MultiAgentAdapter, agent_group


def play(env: MultiAgentAdapter, seed: int, rng: np.random.Generator):
    """One episode of random actions; yields (action_dict, step result) and checks the contract on the way."""
    obs, infos = env.reset(seed=seed)
    assert isinstance(obs, dict) and isinstance(infos, dict)
    assert set(infos) == set(obs)
    finished: set[str] = set()
    while True:
        actions = {a: env.action_spaces[a].sample() for a in obs if a not in finished}
        result = env.step(actions)
        assert len(result) == 5 and all(isinstance(d, dict) for d in result)
        obs, rewards, terms, truncs, infos = result
        assert ALL in terms and ALL in truncs
        # entries only for agents with an observation; no data after an agent finished
        assert set(rewards) == set(obs) == set(infos) == set(terms) - {ALL} == set(truncs) - {ALL}
        assert not set(obs) & finished
        for agent, observation in obs.items():
            assert env.observation_spaces[agent].contains(observation), agent
        finished |= {a for a in obs if terms[a] or truncs[a]}
        yield actions, result
        if terms[ALL] or truncs[ALL]:
            assert terms[ALL] != truncs[ALL]  # exactly one says how the episode ended
            assert env.agents == []
            return


@pytest.mark.parametrize("config", catalogue.params("rllib"))
def test_contract_over_random_episodes(config):
    env = MultiAgentAdapter(config.parallel_env())
    rng = np.random.default_rng(0)
    for space in env.action_spaces.values():
        space.seed(0)
    for seed in range(3):
        steps = list(play(env, seed, rng))
        assert steps
    with pytest.raises(ValueError, match="reset"):
        env.step({})


def test_spaces_cover_possible_agents_not_first_reset():
    par = catalogue.get("pac-boy-one-hot").parallel_env()
    env = MultiAgentAdapter(par)
    obs, _ = env.reset(seed=0)
    assert len(obs) < 77  # an episode starts with only some fruit agents...
    assert set(env.observation_spaces) == set(env.action_spaces) == set(par.possible_agents)  # ...spaces for all 77
    assert env.possible_agents == par.possible_agents
    assert env.get_observation_space("fruit_74") == spaces.Box(0, 1, (76,), np.float32)
    assert env.get_action_space("ghost_1") == spaces.Discrete(4)


def test_float_observations_and_passthrough():
    env = MultiAgentAdapter(catalogue.get("catch-10").parallel_env())
    obs, _ = env.reset(seed=0)
    assert obs["high_0"].dtype == np.float32 and obs["high_0"].shape == (1, 10, 10)
    raw = MultiAgentAdapter(catalogue.get("pac-boy").parallel_env(), float_observations=False)
    obs, _ = raw.reset(seed=0)
    assert raw.observation_spaces["fruit_0"] == spaces.Discrete(76)
    assert all(raw.observation_spaces[a].contains(o) for a, o in obs.items())


def test_catch_high_agent_acts_only_on_decision_steps_and_keeps_its_rewards():
    config = catalogue.get("catch-10-asi3")
    asi, size = config.kwargs()["asi"], config.kwargs()["size"]
    env = MultiAgentAdapter(config.parallel_env())
    twin = config.parallel_env()
    twin.reset(seed=5)
    rng = np.random.default_rng(1)
    obs, _ = env.reset(seed=5)
    assert set(obs) == {"high_0", "low_0"}
    totals = {"high_0": 0.0, "low_0": 0.0}
    twin_totals = dict(totals)
    held = None
    t = 0
    while True:
        actions = {a: int(rng.integers(3)) for a in obs}
        held = actions.get("high_0", held)
        obs, rewards, terms, truncs, _ = env.step(actions)
        _, twin_rewards, *_ = twin.step({"high_0": held, "low_0": actions["low_0"]})
        t += 1
        for agent, reward in rewards.items():
            totals[agent] += reward
        for agent, reward in twin_rewards.items():
            twin_totals[agent] += reward
        done = terms[ALL] or truncs[ALL]
        assert ("high_0" in obs) == (t % asi == 0 or done)
        assert "low_0" in obs
        if done:
            break
    assert t == size - 1 and terms[ALL] and terms["high_0"] and terms["low_0"]
    assert totals == pytest.approx(twin_totals)  # the high agent's rewards between decisions are summed, not lost


def test_pac_boy_eaten_fruit_agent_leaves_after_its_terminal_step():
    env = MultiAgentAdapter(catalogue.get("pac-boy-one-hot").parallel_env())
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=3)
    gone: set[str] = set()
    for _ in range(300):
        acting = [a for a in obs if a not in gone]
        obs, rewards, terms, truncs, _ = env.step({a: int(rng.integers(4)) for a in acting})
        eaten = {a for a in obs if a.startswith("fruit") and terms[a]}
        for agent in eaten:
            assert rewards[agent] == 1.0
            assert agent not in env.agents
            with pytest.raises(ValueError, match="extra"):
                env.step({a: 0 for a in obs})  # an action for a finished agent is refused
        gone |= eaten
        if terms[ALL] or truncs[ALL]:
            break
    assert gone, "random play should eat some fruit in 300 steps"


class Scripted(ParallelEnv):
    """Two agents; at step 1 ``a_0`` ends with ``a_end`` and ``b_0`` with ``b_end`` (terminated / truncated)."""

    metadata = {"name": "scripted"}

    def __init__(self, a_end: str, b_end: str, join: bool = False) -> None:
        self.possible_agents = ["a_0", "b_0", "c_0"]
        self.ends = {"a_0": a_end, "b_0": b_end, "c_0": "terminated"}
        self.join = join
        self.agents: list[str] = []

    def observation_space(self, agent):
        return spaces.Box(0, 1, (2,), np.uint8)

    def action_space(self, agent):
        return spaces.Discrete(2)

    def reset(self, seed=None, options=None):
        self.agents = ["a_0", "b_0"]
        self.t = 0
        return {a: np.zeros(2, np.uint8) for a in self.agents}, {a: {} for a in self.agents}

    def step(self, actions):
        assert set(actions) == set(self.agents), (actions, self.agents)
        self.t += 1
        acted = list(self.agents)
        if self.join and self.t == 1:
            self.agents = [*self.agents, "c_0"]
            obs = {a: np.ones(2, np.uint8) for a in self.agents}
            return obs, dict.fromkeys(acted, 0.0), dict.fromkeys(acted, False), dict.fromkeys(acted, False), {}
        terms = {a: self.ends[a] == "terminated" for a in acted}
        truncs = {a: self.ends[a] == "truncated" for a in acted}
        self.agents = []
        obs = {a: np.ones(2, np.uint8) for a in acted}
        return obs, dict.fromkeys(acted, 1.0), terms, truncs, {a: {} for a in acted}


@pytest.mark.parametrize(
    ("a_end", "b_end", "all_terminated", "all_truncated"),
    [
        ("terminated", "terminated", True, False),
        ("truncated", "truncated", False, True),
        ("terminated", "truncated", False, True),  # RLlib 2.60's ParallelPettingZooEnv says neither here
    ],
)
def test_all_flag_when_terminated_and_truncated_agents_mix(a_end, b_end, all_terminated, all_truncated):
    env = MultiAgentAdapter(Scripted(a_end, b_end))
    env.reset()
    obs, rewards, terms, truncs, _ = env.step({"a_0": 0, "b_0": 1})
    assert (terms[ALL], truncs[ALL]) == (all_terminated, all_truncated)
    assert terms["a_0"] == (a_end == "terminated") and terms["b_0"] == (b_end == "terminated")
    assert set(obs) == {"a_0", "b_0"}  # last observations, for bootstrapping truncated agents
    assert rewards == {"a_0": 1.0, "b_0": 1.0}


def test_agent_joining_mid_episode_gets_an_observation():
    env = MultiAgentAdapter(Scripted("terminated", "terminated", join=True))
    env.reset()
    obs, _, terms, _, _ = env.step({"a_0": 0, "b_0": 0})
    assert set(obs) == {"a_0", "b_0", "c_0"} and not terms[ALL]
    obs, _, terms, _, _ = env.step({"a_0": 0, "b_0": 0, "c_0": 1})
    assert terms[ALL]


def test_same_seed_same_episode():
    outs = []
    for _ in range(2):
        env = MultiAgentAdapter(catalogue.get("pac-boy-one-hot-30-cycles").parallel_env())
        rng = np.random.default_rng(7)
        record = []
        obs, _ = env.reset(seed=11)
        done = False
        while not done:
            acting = sorted(a for a in obs if a in env.agents)
            obs, rewards, terms, truncs, _ = env.step({a: int(rng.integers(4)) for a in acting})
            record.append((sorted(obs), rewards, terms, truncs))
            done = terms[ALL] or truncs[ALL]
        outs.append(record)
    assert outs[0] == outs[1]


def test_bad_input():
    with pytest.raises(TypeError, match="ParallelEnv"):
        MultiAgentAdapter(object())
    with pytest.raises(TypeError, match="callable"):
        MultiAgentAdapter(catalogue.get("catch-24").parallel_env(), acts_next=3)
    env = MultiAgentAdapter(catalogue.get("catch-6").parallel_env())
    with pytest.raises(ValueError, match="reset"):
        env.step({"high_0": 0, "low_0": 0})
    env.reset(seed=0)
    with pytest.raises(TypeError, match="dict"):
        env.step([0, 0])
    with pytest.raises(ValueError, match="missing"):
        env.step({"low_0": 0})
    with pytest.raises(ValueError, match="extra"):
        env.step({"high_0": 0, "low_0": 0, "ghost_0": 1})
    env.step({"high_0": 0, "low_0": 0})  # the rejected calls changed nothing


def test_agent_group():
    assert [agent_group(a) for a in ("fruit_12", "ghost_0", "high_0", "solo", "two_words_3")] == [
        "fruit",
        "ghost",
        "high",
        "solo",
        "two_words",
    ]


def test_integrations_import_without_torch_or_ray():
    code = (
        "import sys; sys.modules['torch'] = None; sys.modules['ray'] = None\n"
        "import soc_envs.integrations, soc_envs.integrations.multi_agent, soc_envs.integrations.wrappers\n"
        "print('ok')\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ok"

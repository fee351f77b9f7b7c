"""Your own SoC decomposition: agents, observations, rewards and an aggregator for a new env.

    python examples/custom_decomposition.py           # trains in a few seconds, prints score vs random
    python examples/custom_decomposition.py --smoke   # CI

The flat task ("coin corridor"): a robot on a corridor of ``LENGTH`` cells starts in the
middle; two coins lie on random other cells; actions 0 left, 1 stay, 2 right; +1 per coin
picked up; the episode ends when both are taken or after ``MAX_STEPS`` steps.

The decomposition, in four decisions (the same four every env of this suite makes):

1. **Agents**: one per coin, ``coin_0`` and ``coin_1`` (``[a-z]+_[0-9]+`` names, as
   PettingZoo's api_test wants). An agent leaves ``agents`` when its coin is taken.
2. **Observations**: each agent sees only what its concern needs: ``(robot cell, its
   coin cell)``, ``MultiDiscrete([LENGTH, LENGTH])``, not the other coin.
3. **Rewards**: +1 to an agent when *its* coin is taken; the agents' rewards sum to the
   flat reward.
4. **Aggregator**: agents submit Q-values (``Box(3)``), :class:`soc_envs.aggregators.SumQ`
   picks the flat action; its ``epsilon`` explores on the aggregate, with the random stream
   the env gives it (seeded with the env).

Then every agent learns off-policy, tabular Q-learning on its own reward and observation,
from the flat action the aggregator took (``infos[agent]["flat_action"]``). PettingZoo's
``parallel_api_test`` checks the env first.
"""

from __future__ import annotations

import argparse

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.test import parallel_api_test

from soc_envs.aggregators import Aggregator, SumQ
from soc_envs.core.rng import BatchUniforms

LENGTH, MAX_STEPS, NUM_ACTIONS = 9, 12, 3  # 12 steps: just enough to take both coins from the middle
MOVES = np.array([-1, 0, 1])


class CoinCorridor(ParallelEnv):
    """The coin corridor, decomposed into one agent per coin (see the module docs)."""

    metadata = {"name": "coin_corridor_v0", "is_parallelizable": True, "render_modes": []}

    def __init__(self, aggregator: Aggregator | None = None) -> None:
        self.aggregator = aggregator or SumQ()
        self.possible_agents = ["coin_0", "coin_1"]
        self.agents: list[str] = []
        self._obs_space = spaces.MultiDiscrete([LENGTH, LENGTH])
        self._act_space = self.aggregator.agent_action_space(NUM_ACTIONS)
        self.np_random, self._uniforms = None, None

    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_space  # the same object every call, as PettingZoo's tests require

    def action_space(self, agent: str) -> spaces.Space:
        return self._act_space

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        if seed is not None or self.np_random is None:
            self.np_random, _ = seeding.np_random(seed)
            self._uniforms = BatchUniforms(self.np_random.spawn(1))  # the aggregator's own stream
        self.robot = LENGTH // 2
        others = [c for c in range(LENGTH) if c != self.robot]
        self.coins = dict(zip(self.possible_agents, self.np_random.choice(others, 2, replace=False), strict=True))
        self.t = 0
        self.agents = list(self.possible_agents)
        return {a: self._observe(a) for a in self.agents}, {a: {} for a in self.agents}

    def _observe(self, agent: str) -> np.ndarray:
        return np.array([self.robot, self.coins[agent]], dtype=np.int64)

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        if set(actions) != set(self.agents):
            raise ValueError(f"need actions for exactly {self.agents}, got {sorted(actions)}")
        outputs = np.stack([np.asarray(actions[a], dtype=np.float32) for a in self.agents])[None]  # [B=1, n, A]
        flat = int(self.aggregator(outputs, np.ones((1, len(self.agents)), bool), NUM_ACTIONS, self._uniforms)[0])
        self.robot = int(np.clip(self.robot + MOVES[flat], 0, LENGTH - 1))
        self.t += 1
        acted = list(self.agents)
        rewards = {a: float(self.coins[a] == self.robot) for a in acted}
        flat_reward = sum(rewards.values())
        terminations = {a: rewards[a] > 0 for a in acted}
        self.agents = [a for a in acted if not terminations[a]]
        truncated = self.t >= MAX_STEPS and bool(self.agents)
        truncations = dict.fromkeys(acted, truncated)
        if truncated:
            self.agents = []
        observations = {a: self._observe(a) for a in acted}
        infos = {a: {"flat_action": flat, "flat_reward": flat_reward} for a in acted}
        return observations, rewards, terminations, truncations, infos


def train(episodes: int, seed: int, lr: float = 0.5, gamma: float = 0.9) -> dict[str, np.ndarray]:
    """Tabular Q per agent, float64[LENGTH, LENGTH, 3] each, learned from the aggregator's actions."""
    env = CoinCorridor(SumQ(epsilon=0.2))
    q = {a: np.zeros((LENGTH, LENGTH, NUM_ACTIONS)) for a in env.possible_agents}
    observations, _ = env.reset(seed=seed)
    for _ in range(episodes):
        while env.agents:
            acted = list(env.agents)
            actions = {a: q[a][tuple(observations[a])].astype(np.float32) for a in acted}
            next_obs, rewards, terminations, truncations, infos = env.step(actions)
            for a in acted:  # off-policy: every agent learns from the action the aggregator took
                state, action = tuple(observations[a]), infos[a]["flat_action"]
                bootstrap = 0.0 if terminations[a] else gamma * q[a][tuple(next_obs[a])].max()
                q[a][state + (action,)] += lr * (rewards[a] + bootstrap - q[a][state + (action,)])
            observations = next_obs
        observations, _ = env.reset()
    return q


def evaluate(q: dict[str, np.ndarray] | None, episodes: int, seed: int) -> float:
    """Mean flat score per episode, greedy on the summed Q-values (None: random Q-values)."""
    env, rng, total = CoinCorridor(SumQ()), np.random.default_rng(seed), 0.0
    observations, _ = env.reset(seed=seed)
    for _ in range(episodes):
        while env.agents:
            if q is None:
                actions = {a: rng.random(NUM_ACTIONS).astype(np.float32) for a in env.agents}
            else:
                actions = {a: q[a][tuple(observations[a])].astype(np.float32) for a in env.agents}
            observations, _, _, _, infos = env.step(actions)
            total += next(iter(infos.values()))["flat_reward"]
        observations, _ = env.reset()
    return total / episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--smoke", action="store_true", help="a tiny budget, for CI")
    args = parser.parse_args()
    if args.smoke:
        args.episodes = 50
    parallel_api_test(CoinCorridor(), num_cycles=200)
    q = train(args.episodes, args.seed)
    eval_seed = 1_000_000 + args.seed
    print(
        f"coin corridor, {args.episodes} training episodes: mean coins per episode (of 2) "
        f"trained {evaluate(q, 200, eval_seed):.2f}, random {evaluate(None, 200, eval_seed):.2f}"
    )


if __name__ == "__main__":
    main()

"""Evaluation phases: play M env steps with a fixed policy and summarise the completed episodes.

The paper evaluates for a fixed number of *steps* (1000 for Catch, 10,000 for Pac-Boy),
not episodes: the episode still running when the steps run out is not counted. Each
phase starts a fresh episode with ``reset(seed=eval_seed)``; learners pass a seed that
changes with every phase (``base + phase index``), so evaluation is reproducible and
never touches the training env's random streams.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv

from baselines.common.learner import EvalResult

EVAL_EPSILON = 0.0
"""Exploration of every learner's evaluation policy: greedy. The paper gives no evaluation
epsilon; the only public code of the authors' group from that time (Maluuba/hra) evaluates with
``test_epsilon: 0.0``, and the tabular and linear learners were already greedy, so one value
holds for every method of every figure (``docs/protocol.md``). DQN's Atari protocol used 0.05;
the DQN learners take ``eval_epsilon=0.05`` for that reading."""


def _summary(scores: list[float], lengths: list[int], fruits: list[int] | None) -> EvalResult:
    upper = float(np.mean(fruits)) if fruits else (math.nan if fruits is not None else None)
    return EvalResult(
        score=float(np.mean(scores)) if scores else math.nan,
        steps_per_episode=float(np.mean(lengths)) if lengths else math.nan,
        episodes=len(scores),
        upper_bound=upper,
    )


def _ignore(infos: dict) -> None:
    """The default ``on_infos``: nothing to watch."""


def evaluate_flat(env: gym.Env, policy: Callable[[Any], int], steps: int, seed: int) -> EvalResult:
    """Run ``steps`` steps of ``policy`` (obs -> action) on a flat Gymnasium env."""
    obs, _ = env.reset(seed=seed)
    scores: list[float] = []
    lengths: list[int] = []
    score, length = 0.0, 0
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        score += float(reward)
        length += 1
        if terminated or truncated:
            scores.append(score)
            lengths.append(length)
            score, length = 0.0, 0
            obs, _ = env.reset()
    return _summary(scores, lengths, None)


def evaluate_parallel(
    env: ParallelEnv,
    policy: Callable[[dict], dict],
    steps: int,
    seed: int,
    count_fruits: bool = False,
    on_infos: Callable[[dict], None] | None = None,
) -> EvalResult:
    """Run ``steps`` steps of ``policy`` (live agents' observations -> actions dict) on a parallel env.

    The flat score is summed from the agents' ``flat_reward`` info. With ``count_fruits``
    (Pac-Boy) the result's ``upper_bound`` is the mean number of fruit agents at the start
    of the completed episodes. ``on_infos``, if given, is called with the infos dict of
    every reset and every step, before the policy sees the observations that came with
    them (Catch's SoC learner follows the high agent's decision steps and counts messages
    there).
    """
    watch = on_infos if on_infos is not None else _ignore
    observations, infos = env.reset(seed=seed)
    watch(infos)
    scores: list[float] = []
    lengths: list[int] = []
    fruits: list[int] = []
    start_fruits = sum(a.startswith("fruit_") for a in env.agents)
    score, length = 0.0, 0
    for _ in range(steps):
        # the policy sees only the live agents (finished agents' last observations are dropped)
        live = {agent: observations[agent] for agent in env.agents}
        observations, _, _, _, infos = env.step(policy(live))
        watch(infos)
        score += next(iter(infos.values()))["flat_reward"]
        length += 1
        if not env.agents:
            scores.append(score)
            lengths.append(length)
            fruits.append(start_fruits)
            score, length = 0.0, 0
            observations, infos = env.reset()
            watch(infos)
            start_fruits = sum(a.startswith("fruit_") for a in env.agents)
    return _summary(scores, lengths, fruits if count_fruits else None)

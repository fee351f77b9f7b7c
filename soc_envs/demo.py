"""Play a few episodes of each env with random and scripted policies, print the scores.

Run ``python -m soc_envs.demo`` (or ``soc-envs-demo``): a check, in seconds and without
any learner installed, that the envs work and what untrained play scores. The learners
and the paper's experiments are ``soc-bench`` (:mod:`baselines.bench`). Every policy is
seeded, so the printed table is the same on every run with the same arguments.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from soc_envs import catch_v0, pac_boy_v0


def play(make_env: Callable, policy: Callable, episodes: int, seed: int) -> dict[str, float]:
    """Play ``episodes`` episodes; return the mean and std of the flat score and the mean length."""
    env = make_env()
    rng = np.random.default_rng(seed)
    scores, lengths, fruits = [], [], []
    for episode in range(episodes):
        observations, _ = env.reset(seed=seed + episode)
        fruits.append(len([a for a in env.agents if a.startswith("fruit_")]))
        score, steps = 0.0, 0
        while env.agents:
            observations, _, _, _, infos = env.step(policy(env, observations, rng))
            score += next(iter(infos.values()))["flat_reward"]
            steps += 1
        scores.append(score)
        lengths.append(steps)
    return {
        "score": float(np.mean(scores)),
        "std": float(np.std(scores)),
        "steps": float(np.mean(lengths)),
        "fruits": float(np.mean(fruits)),
    }


def main(argv: list[str] | None = None) -> None:
    """Print a table: env, policy, episodes, mean score +- std, mean steps per episode."""
    from soc_envs.policies import catch_scripted, random_actions

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20, help="episodes per (env, policy)")
    parser.add_argument("--seed", type=int, default=0, help="first seed; episode i uses seed + i")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    runs = [
        (f"catch_v0 size={n}", lambda n=n: catch_v0.parallel_env(size=n), name, policy)
        for n in (24, 48, 84)
        for name, policy in (("random", random_actions), ("scripted (local obs)", catch_scripted))
    ] + [("pac_boy_v0", pac_boy_v0.parallel_env, "random votes", random_actions)]
    print(f"{'env':<22} {'policy':<26} {'episodes':>8} {'score':>16} {'steps':>7}  notes")
    for env_name, make_env, policy_name, policy in runs:
        start = time.perf_counter()
        result = play(make_env, policy, args.episodes, args.seed)
        note = f"upper bound {result['fruits']:.1f} fruits/episode" if "pac_boy" in env_name else ""
        score = f"{result['score']:+.2f} +- {result['std']:.2f}"
        print(
            f"{env_name:<22} {policy_name:<26} {args.episodes:>8} {score:>16} {result['steps']:>7.1f}  "
            f"{note}{' ' if note else ''}({time.perf_counter() - start:.2f} s)"
        )


if __name__ == "__main__":
    main()

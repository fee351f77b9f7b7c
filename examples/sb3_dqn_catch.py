"""Flat SB3 DQN on Catch: the single-agent baseline, through the registered Gymnasium id.

    python examples/sb3_dqn_catch.py                 # 20k steps on Catch 24x24, 2-3 minutes on one core
    python examples/sb3_dqn_catch.py --steps 60000   # long enough to leave random play
    python examples/sb3_dqn_catch.py --smoke         # seconds (CI)

Measured (seed 0, the 2-core VM): after 20k steps the flat agent is still near random
(-0.92 over 50 episodes, untrained -1.00): flat DQN takes off after about 35k steps on
Catch 24 (``docs/learners_dqn.md``), where the SoC agents take about 10k. That gap is
the paper's point.

The flat view ``soc_envs/Catch-v0`` is the whole screen, ``uint8[1, N, N]`` with values 0..1,
3 actions, +1 / -1 when the ball lands. The network is the paper's (conv 16, conv 32,
dense 256: ``baselines.sb3.extractors.PaperConvExtractor``); ``normalize_images=False``
because the pixels are 0/1, not 0..255. The learners issue's full protocol and curves
are in ``docs/learners_sb3.md``; this is the shortest working recipe.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import torch
from stable_baselines3 import DQN
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

import soc_envs  # noqa: F401 - registers soc_envs/Catch-v0
from baselines.sb3.extractors import PaperConvExtractor


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=24)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=50, help="evaluation episodes")
    parser.add_argument("--smoke", action="store_true", help="a tiny budget, for CI")
    args = parser.parse_args()
    if args.smoke:
        args.steps, args.episodes = 300, 3
    torch.set_num_threads(1)  # small nets: one thread is fastest
    env = gym.make("soc_envs/Catch-v0", size=args.size)
    model = DQN(
        "CnnPolicy",
        env,
        learning_starts=min(1000, args.steps // 2),
        buffer_size=50_000,
        train_freq=4,
        target_update_interval=1000,
        exploration_fraction=0.5,
        exploration_final_eps=0.05,
        policy_kwargs={"features_extractor_class": PaperConvExtractor, "normalize_images": False, "net_arch": []},
        seed=args.seed,
        verbose=0,
    )
    eval_env = Monitor(gym.make("soc_envs/Catch-v0", size=args.size))
    eval_env.reset(seed=1_000_000 + args.seed)
    before, _ = evaluate_policy(model, eval_env, n_eval_episodes=args.episodes, deterministic=True)
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    train_s = time.perf_counter() - start
    after, _ = evaluate_policy(model, eval_env, n_eval_episodes=args.episodes, deterministic=True)
    print(
        f"SB3 DQN, flat Catch {args.size}x{args.size}, {args.steps} steps in {train_s:.0f} s: "
        f"mean score over {args.episodes} episodes {before:+.2f} untrained -> {after:+.2f} trained"
    )


if __name__ == "__main__":
    main()

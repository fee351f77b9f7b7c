"""One SB3 PPO policy shared by all 77 Pac-Boy agents (parameter sharing), majority vote on top.

    python examples/sb3_shared_pac_boy.py                 # 40k env steps (3.1M agent transitions)
    python examples/sb3_shared_pac_boy.py --smoke         # a few seconds (CI)

Every fruit agent and ghost agent is one slot of
:class:`soc_envs.integrations.sb3_shared.SharedPolicyVecEnv`; a slot sees
``[Pac-Boy cell | its own target cell | is_ghost]`` (``pac_boy_shared_observation``), so
one network learns "go to my fruit" for every fruit at once and "avoid my ghost" for
both ghosts, each agent from its own reward (+1 for its fruit, -10 per contact). The
env's majority vote turns the 38-ish live agents' votes into Pac-Boy's move. Limits of
the recipe: see the module docs of ``sb3_shared`` and ``docs/integrations/sb3.md``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from stable_baselines3 import PPO

from soc_envs import pac_boy_v0
from soc_envs.integrations.sb3_shared import SharedPolicyVecEnv, pac_boy_shared_observation


def evaluate(model: PPO | None, episodes: int, seed: int) -> tuple[float, float]:
    """Mean flat score and mean fruit count (the upper bound) over ``episodes`` games.

    ``model=None`` plays uniformly random votes (from a generator seeded ``seed``).
    """
    env = pac_boy_v0.parallel_env()
    rng = np.random.default_rng(seed)
    scores, bounds = [], []
    for episode in range(episodes):
        observations, _ = env.reset(seed=seed + episode)
        bounds.append(sum(a.startswith("fruit") for a in env.agents))
        score = 0.0
        while env.agents:
            agents = list(env.agents)
            if model is None:
                votes = rng.integers(4, size=len(agents))
            else:
                batch = np.stack([pac_boy_shared_observation(a, observations[a]) for a in agents])
                votes, _ = model.predict(batch, deterministic=True)
            observations, _, _, _, infos = env.step(dict(zip(agents, votes.tolist(), strict=True)))
            score += next(iter(infos.values()))["flat_reward"]
        scores.append(score)
    return float(np.mean(scores)), float(np.mean(bounds))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=40_000, help="env steps (each gives 77 agent transitions)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=20, help="evaluation games")
    parser.add_argument("--smoke", action="store_true", help="a tiny budget, for CI")
    args = parser.parse_args()
    if args.smoke:
        args.steps, args.episodes = 128, 1
    torch.set_num_threads(1)
    venv = SharedPolicyVecEnv(pac_boy_v0.parallel_env(obs_type="index"))
    venv.seed(args.seed)
    n_steps = 64  # env steps per PPO rollout: 64 x 77 = 4928 agent transitions
    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=616, n_epochs=4, gamma=0.9, seed=args.seed, verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps * venv.num_envs)  # SB3 counts agent transitions
    train_s = time.perf_counter() - start
    eval_seed = 1_000_000 + args.seed
    trained, bound = evaluate(model, args.episodes, eval_seed)
    random_score, _ = evaluate(None, args.episodes, eval_seed)
    print(
        f"shared PPO on Pac-Boy, {args.steps} env steps in {train_s:.0f} s: mean score over {args.episodes} games "
        f"{trained:.1f} (random votes {random_score:.1f}, upper bound {bound:.1f})"
    )


if __name__ == "__main__":
    main()

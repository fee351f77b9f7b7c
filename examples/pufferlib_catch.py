"""One policy for both Catch agents over PufferLib's vector env: PufferLib's Default network, policy gradient.

    python examples/pufferlib_catch.py            # 200 updates, 51k env steps
    python examples/pufferlib_catch.py --smoke    # a few updates, seconds (CI)

Needs ``pufferlib-core`` installed without its dependencies (it pins torch 2.9.0):
``pip install --no-deps "pufferlib-core==3.0.23" "psutil>=5.9"`` (docs/integrations/pufferlib.md).

What it shows, top to bottom:

1. :func:`soc_envs.integrations.pufferlib.make_puffer_vecenv` runs ``--num-envs`` copies
   of Catch in one ``pufferlib.vector`` env (``Serial`` backend). Each copy has two slots,
   ``high_0`` and ``low_0``, in one space: the one-space view flattens the screen and
   the low agent's box + message into rows ``uint8[2 + 103]`` (Catch 10) whose first
   two entries say which agent a row belongs to.
2. One ``pufferlib.models.Default`` network (a linear encoder, a policy head and a value
   head) acts for every slot; ``pufferlib.pytorch.sample_logits`` samples its actions.
3. Learning is the plainest policy gradient with a baseline (A2C without bootstrapping
   inside the horizon): each slot's own reward, Monte Carlo returns over a horizon of
   ``--horizon`` vector steps, bootstrapped from the value at its end. A step is learned
   from only when its slot was live and its observation was not an episode's last
   (PufferLib then resets the copy on the next step, ignoring that step's actions).
4. ``comm_reward=0``: the high agent's messages earn the low agent nothing, so the low
   agent learns to catch from the flat reward alone (on a 10 x 10 screen its box is the
   whole screen); the high agent's actions change nothing and its gradient is noise.
5. The greedy policy and uniformly random actions are scored on the same evaluation
   games (mean flat score per episode, +1 catch / -1 miss, from PufferLib's episode infos).

Everything is seeded (``--seed``): torch, the envs and the random baseline.
"""

from __future__ import annotations

import argparse
import functools

import numpy as np
import pufferlib.models
import pufferlib.pytorch
import torch

from soc_envs import catch_v0
from soc_envs.integrations.pufferlib import make_puffer_vecenv


def evaluate(policy: torch.nn.Module | None, make, episodes: int, num_envs: int, seed: int) -> float:
    """Mean score of the first ``episodes`` finished games (``policy=None``: uniformly random actions)."""
    vecenv = make_puffer_vecenv(make, num_envs)
    obs, _ = vecenv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    scores: list[float] = []
    while len(scores) < episodes:
        if policy is None:
            actions = rng.integers(0, vecenv.single_action_space.n, size=vecenv.num_agents)
        else:
            with torch.no_grad():
                logits, _ = policy(torch.from_numpy(obs))
            actions = logits.argmax(-1).numpy()
        obs, _, _, _, infos = vecenv.step(actions)
        scores += [info["score"] for info in infos]
    vecenv.close()
    return float(np.mean(scores[:episodes]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=200, help="policy updates")
    parser.add_argument("--horizon", type=int, default=16, help="vector steps per update")
    parser.add_argument("--num-envs", type=int, default=16, help="Catch copies in the vector env")
    parser.add_argument("--size", type=int, default=10, help="Catch screen side N")
    parser.add_argument("--gamma", type=float, default=0.9)
    parser.add_argument("--lr", type=float, default=3e-3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=200, help="evaluation games")
    parser.add_argument("--smoke", action="store_true", help="a tiny budget, for CI")
    args = parser.parse_args()
    if args.smoke:
        args.updates, args.episodes = 3, 16
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    make = functools.partial(catch_v0.parallel_env, size=args.size, comm_reward=0.0)
    vecenv = make_puffer_vecenv(make, args.num_envs)
    policy = pufferlib.models.Default(vecenv, hidden_size=64)
    optimizer = torch.optim.Adam(policy.parameters(), lr=args.lr)

    vecenv.async_reset(seed=args.seed)
    obs, rewards, terminals, truncations, _, infos, _, masks = vecenv.recv()
    for _ in range(args.updates):
        batch_obs, batch_actions, batch_valid, batch_rewards, batch_ends = [], [], [], [], []
        for _ in range(args.horizon):
            # learn from a slot's step only if it was live and not at an episode's last observation
            batch_valid.append(masks & ~(terminals | truncations))
            batch_obs.append(torch.from_numpy(obs.copy()))
            with torch.no_grad():
                logits, _ = policy(batch_obs[-1])
            actions, _, _ = pufferlib.pytorch.sample_logits(logits)
            batch_actions.append(actions)
            vecenv.send(actions.numpy())
            obs, rewards, terminals, truncations, _, infos, _, masks = vecenv.recv()
            batch_rewards.append(rewards.copy())
            batch_ends.append(terminals | truncations)
        with torch.no_grad():
            _, last_value = policy(torch.from_numpy(obs.copy()))
        returns = last_value.squeeze(-1).numpy() * ~(terminals | truncations)
        batch_returns = []
        for reward, end in zip(reversed(batch_rewards), reversed(batch_ends), strict=True):
            returns = reward + args.gamma * returns * ~end
            batch_returns.append(returns)
        valid = torch.from_numpy(np.stack(batch_valid).reshape(-1)).float()
        target = torch.from_numpy(np.stack(batch_returns[::-1]).reshape(-1)).float()
        logits, values = policy(torch.cat(batch_obs))
        _, logprob, entropy = pufferlib.pytorch.sample_logits(logits, torch.cat(batch_actions))
        advantage = target - values.squeeze(-1)
        loss_per_step = -logprob * advantage.detach() + 0.5 * advantage**2 - 0.01 * entropy
        loss = (loss_per_step * valid).sum() / valid.sum().clamp(min=1)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    vecenv.close()

    env_steps = args.updates * args.horizon * args.num_envs
    eval_seed = 1_000_000 + args.seed
    trained = evaluate(policy, make, args.episodes, args.num_envs, eval_seed)
    random_score = evaluate(None, make, args.episodes, args.num_envs, eval_seed)
    print(
        f"PufferLib, Catch {args.size}x{args.size}, {env_steps} env steps ({args.num_envs} copies): mean score over "
        f"{args.episodes} games {trained:+.2f} (random actions {random_score:+.2f})"
    )


if __name__ == "__main__":
    main()

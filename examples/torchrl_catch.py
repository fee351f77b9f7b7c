"""Independent Q-learning with TorchRL on Catch 24x24: the SoC low agent learns to catch.

    python examples/torchrl_catch.py            # 6k frames: under a minute on one core
    python examples/torchrl_catch.py --smoke    # a few hundred frames, seconds (CI)

What it shows, top to bottom:

1. :func:`soc_envs.integrations.torchrl.make_torchrl_env` turns ``catch_v0.parallel_env()``
   into a TorchRL env with one group per agent kind: ``("high", ...)`` and ``("low", ...)``.
2. Each group gets its own policy module; here only the low group learns (a DQN over an
   MLP on its 15x15 box), while the high group always sends the no-op message. With no
   high agent to follow, the paper's communication bonus would only pay the paddle for
   standing still, so ``comm_reward=0``: the low agent is paid for catches alone, and
   learns to track the ball once it enters its box (catching every ball needs the high
   agent too: ``baselines.dqn.catch.SoCDQNCatch``).
3. TorchRL's ``Collector``, replay buffer, ``DQNLoss`` (with the low group's keys) and
   ``SoftUpdate`` do the rest. The discount is 0.9, not the paper's 0.65 for the low
   agent: alone it must plan the whole approach to a ball it saw 14 rows up.
4. The greedy policy and a uniformly random paddle are scored on the same evaluation
   games (mean flat score per episode, +1 catch / -1 miss).

Everything is seeded (``--seed``): torch, the env and the exploration module.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, EGreedyModule, QValueModule
from torchrl.objectives import DQNLoss, SoftUpdate

from soc_envs import catch_v0
from soc_envs.integrations.torchrl import make_torchrl_env

LOW, HIGH = "low", "high"
NO_OP_MESSAGE = 1


@dataclass
class Args:
    """Hyper-parameters (the defaults learn in under a minute on one core)."""

    seed: int = 0
    """Seeds torch, the training env and (seed + 1000) the evaluation env."""
    size: int = 24
    """Catch screen side N."""
    total_frames: int = 6_000
    """Training env steps."""
    frames_per_batch: int = 32
    """Env steps collected between learning phases."""
    updates_per_batch: int = 8
    """Gradient steps per collected batch."""
    batch_size: int = 64
    buffer_size: int = 10_000
    learning_starts: int = 500
    lr: float = 1e-3
    gamma: float = 0.9
    eps_end: float = 0.05
    eps_anneal_frames: int = 3_000
    hidden: int = 128
    eval_episodes: int = 50


def make_env(args: Args, seed: int) -> EnvBase:
    """Catch as a TorchRL env: groups "high" and "low", one agent each, batch size []."""
    return make_torchrl_env(catch_v0.parallel_env(size=args.size, comm_reward=0.0), seed=seed)


class Float(nn.Module):
    """uint8 -> float32 (the observations are binary images and one-hot messages)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.float()


def make_policies(env: EnvBase, args: Args) -> tuple[TensorDictSequential, TensorDictSequential, EGreedyModule]:
    """The greedy policy of both groups, its epsilon-greedy version, and the exploration module.

    The low group's Q-network maps ``("low", "observation")`` uint8[..., 1, 228] to
    ``("low", "action_value")`` float32[..., 1, 3]; the high group's module writes the
    no-op message to ``("high", "action")`` int64[..., 1].
    """
    obs_size = env.observation_spec[LOW, "observation"].shape[-1]
    q_net = TensorDictModule(
        nn.Sequential(Float(), MLP(in_features=obs_size, out_features=3, num_cells=[args.hidden, args.hidden])),
        in_keys=[(LOW, "observation")],
        out_keys=[(LOW, "action_value")],
    )
    q_value = QValueModule(
        action_space="categorical",
        action_value_key=(LOW, "action_value"),
        out_keys=[(LOW, "action"), (LOW, "action_value"), (LOW, "chosen_action_value")],
    )
    low_policy = TensorDictSequential(q_net, q_value)

    def no_op(observation: torch.Tensor) -> torch.Tensor:
        return torch.full(observation.shape[:-3], NO_OP_MESSAGE, dtype=torch.int64)

    high_policy = TensorDictModule(no_op, in_keys=[(HIGH, "observation")], out_keys=[(HIGH, "action")])
    explore = EGreedyModule(
        env.full_action_spec[LOW, "action"],
        eps_init=1.0,
        eps_end=args.eps_end,
        annealing_num_steps=args.eps_anneal_frames,
        action_key=(LOW, "action"),
    )
    greedy = TensorDictSequential(low_policy, high_policy)
    return greedy, TensorDictSequential(low_policy, explore, high_policy), explore


def evaluate(env: EnvBase, policy: TensorDictSequential | None, episodes: int, seed: int) -> float:
    """Mean flat score per episode over ``episodes`` games (None: a uniformly random paddle).

    With ``comm_reward=0`` the low agent's reward is the flat reward. A Catch episode is
    ``N - 1`` steps, so the rollout runs exactly ``episodes`` of them.
    """
    env.set_seed(seed)
    steps = episodes * (env.observation_spec[HIGH, "observation"].shape[-1] - 1)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        rollout = env.rollout(steps, policy=policy, break_when_any_done=False)
    return float(rollout["next", LOW, "reward"].sum()) / episodes


def train(args: Args) -> dict[str, float]:
    """Train the low group's DQN; returns random and trained scores, frames and wall time."""
    torch.manual_seed(args.seed)
    env, eval_env = make_env(args, args.seed), make_env(args, args.seed + 1000)
    greedy, behaviour, explore = make_policies(env, args)
    low_policy = greedy[0]
    loss = DQNLoss(low_policy, action_space=env.full_action_spec[LOW, "action"], delay_value=True)
    loss.set_keys(
        action_value=(LOW, "action_value"),
        action=(LOW, "action"),
        value=(LOW, "chosen_action_value"),
        reward=(LOW, "reward"),
        done=(LOW, "done"),
        terminated=(LOW, "terminated"),
    )
    loss.make_value_estimator(gamma=args.gamma)
    target = SoftUpdate(loss, eps=0.99)
    optim = torch.optim.Adam(loss.parameters(), lr=args.lr)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(args.buffer_size), batch_size=args.batch_size)
    collector = Collector(
        env,
        behaviour,
        frames_per_batch=args.frames_per_batch,
        total_frames=args.total_frames,
        auto_register_policy_transforms=False,
    )

    start = time.perf_counter()
    frames = 0
    for batch in collector:
        buffer.extend(batch.reshape(-1))
        frames += batch.numel()
        explore.step(batch.numel())
        if frames < args.learning_starts:
            continue
        for _ in range(args.updates_per_batch):
            loss_value = loss(buffer.sample())["loss"]
            optim.zero_grad()
            loss_value.backward()
            optim.step()
            target.step()
        collector.update_policy_weights_()
    collector.shutdown()
    train_s = time.perf_counter() - start
    return {
        "random_score": evaluate(eval_env, None, args.eval_episodes, args.seed + 1000),
        "trained_score": evaluate(eval_env, greedy, args.eval_episodes, args.seed + 1000),
        "frames": frames,
        "train_s": train_s,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--frames", type=int, default=Args.total_frames)
    parser.add_argument("--smoke", action="store_true", help="a tiny budget, for CI")
    cli = parser.parse_args()
    torch.set_num_threads(1)  # one thread is faster for small nets on a small machine
    args = Args(seed=cli.seed, total_frames=cli.frames)
    if cli.smoke:
        args = Args(seed=cli.seed, total_frames=256, learning_starts=64, eval_episodes=5)
    result = train(args)
    print(
        f"TorchRL DQN, Catch {args.size}x{args.size} low agent, seed {args.seed}: "
        f"{result['frames']} frames in {result['train_s']:.1f} s; mean score per episode over "
        f"{args.eval_episodes} evaluation games: trained {result['trained_score']:+.2f}, "
        f"random {result['random_score']:+.2f}"
    )


if __name__ == "__main__":
    main()

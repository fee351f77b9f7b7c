"""TorchRL's VDN (QMixerLoss + VDNMixer) on the decomposed Catch 24 / Pac-Boy, under the suite's harness.

    python examples/third_party_torchrl_vdn.py --experiment catch24 --budget quick --seed 0 \
        --out docs/results/third_party/catch24-quick

A learner we did not write: the loss, mixer, Q-value and exploration modules, replay buffer,
collector and target updates are TorchRL's. This file wires them to ``make_torchrl_env``
and to :class:`baselines.bench.harness.Harness`, which schedules the epochs, evaluates the
greedy policy on the suite's evaluation games and writes the files of ``soc-bench run``.

VDN over TorchRL's groups (Catch: ``high`` 1 + ``low`` 1, with different observations;
Pac-Boy: ``fruit`` 75, masked, + ``ghost`` 2). Each group has its own ``MultiAgentMLP``
Q-network. Pac-Boy's are linear, so on one-hot inputs they are tables: one per fruit agent,
one shared by both ghosts. The groups' Q-values are stacked on one ``("agents", ...)`` axis,
dead agents' rows zeroed, and ``VDNMixer`` sums the agents' chosen Q into the team Q. The
team reward is the flat reward (the suite's score), read from the ``flat_reward`` info; the
agents' own rewards (Catch's communication bonus included) are not used.

Resume: after every epoch's training, before its row, ``learner.pt`` in the run's folder
stores the loss (online and target nets), the optimiser, epsilon and the torch RNG. A rerun
loads them and goes on after the stored rows, on fresh training games, with an empty
replay buffer.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
import torchrl
from tensordict import TensorDict
from tensordict.nn import TensorDictModule as Module
from tensordict.nn import TensorDictSequential as Sequential
from torchrl.collectors import Collector
from torchrl.data import Categorical, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.modules import EGreedyModule, MultiAgentMLP, QValueModule, VDNMixer
from torchrl.objectives import SoftUpdate
from torchrl.objectives.multiagent import QMixerLoss

from baselines.bench.harness import Harness
from baselines.bench.runner import get_experiment
from soc_envs.integrations.torchrl import make_torchrl_env

GHOSTS = {f"ghost_{i}": {"flat_reward": 0.0} for i in range(2)}  # Catch's low_0 keeps flat_reward by default
SETTINGS = {  # cells: hidden layers ([]: linear); own: groups with one net per agent (others share one)
    "catch24": dict(env={}, info=None, cells=[128, 128], own=(), lr=1e-3, buffer=10_000),
    "pacboy": dict(env={"obs_type": "one_hot"}, info=GHOSTS, cells=[], own=("fruit",), lr=3e-3, buffer=5_000),
}
GAMMA, FRAMES_PER_BATCH, UPDATES_PER_BATCH, BATCH_SIZE, LEARNING_STARTS = 0.9, 50, 12, 64, 200  # 1 update / 4 steps
Q, ACTION, CHOSEN = ("agents", "action_value"), ("agents", "action"), ("agents", "chosen_action_value")


class GroupQ(torch.nn.Module):
    """A group's observations ``uint8[*B, n, *obs]`` -> Q-values ``float32[*B, n, actions]``."""

    def __init__(self, obs_dims: int, net: MultiAgentMLP) -> None:
        super().__init__()
        self.obs_dims, self.net = obs_dims, net

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs.flatten(obs.dim() - self.obs_dims).float())  # Catch's screen [1, 24, 24] -> [576]


def stack_groups(*tensors: torch.Tensor) -> torch.Tensor:
    """``(q_1, .., q_G, mask_1, .., mask_G)`` -> ``float32[*B, n_agents, actions]``, dead agents' rows 0.

    So a dead agent (an eaten fruit, or one absent from the episode) adds 0 to the team Q,
    in the prediction and in the target alike.
    """
    half = len(tensors) // 2
    return torch.cat(tensors[:half], -2) * torch.cat(tensors[half:], -1).unsqueeze(-1)


def build(env, cfg: dict, total_frames: int) -> tuple[Sequential, Sequential, EGreedyModule, QMixerLoss]:
    """The greedy joint Q-network, the behaviour policy, its epsilon-greedy module and the VDN loss."""
    groups, nets = list(env.group_map), []
    for g in groups:
        n, *obs = env.observation_spec[g, "observation"].shape
        mlp = MultiAgentMLP(  # Tanh, as examples/torchrl_catch.py measured it
            int(np.prod(obs)), env.full_action_spec[g, "action"].space.n, n, centralized=False,
            share_params=g not in cfg["own"], depth=len(cfg["cells"]), num_cells=cfg["cells"],
        )  # fmt: skip
        nets.append(Module(GroupQ(len(obs), mlp), [(g, "observation")], [(g, "action_value")]))
    masks = [(g, "mask") for g in groups]
    stack = Module(stack_groups, [(g, "action_value") for g in groups] + masks, [Q])
    q_value = QValueModule(action_space="categorical", action_value_key=Q, out_keys=[ACTION, Q, CHOSEN])
    joint_q = Sequential(*nets, stack, q_value)
    sizes = [env.full_action_spec[g, "action"].shape[-1] for g in groups]
    spec = Categorical(env.full_action_spec[groups[0], "action"].space.n, shape=(sum(sizes),))  # one action space
    # one draw for the whole joint action: on Pac-Boy, every agent voting at random moves Pac-Boy at random
    explore = EGreedyModule(spec, 1.0, 0.05, total_frames // 3, action_key=ACTION)  # anneals over a third
    split = Module(lambda a: a.split(sizes, -1), [ACTION], [(g, "action") for g in groups])
    mixer = Module(VDNMixer(sum(sizes), device="cpu"), [CHOSEN], ["chosen_action_value"])  # team Q: the sum
    loss = QMixerLoss(joint_q, mixer, action_space="categorical", delay_value=True)  # team reward, done at the root
    loss.make_value_estimator(gamma=GAMMA)
    return joint_q, Sequential(joint_q, explore, split), explore, loss


def greedy_policy(joint_q: Sequential, env):
    """The evaluation policy on the harness's PettingZoo env: ``{live agent: obs} -> {live agent: action}``."""
    agents = [a for names in env.group_map.values() for a in names]
    blank = {g: np.zeros(env.observation_spec[g, "observation"].shape[1:], np.uint8) for g in env.group_map}

    def policy(observations: dict) -> dict:
        td = TensorDict({}, [])
        for g, names in env.group_map.items():  # absent agents: a blank observation, masked out
            td[g, "observation"] = torch.as_tensor(np.stack([observations.get(a, blank[g]) for a in names]))
            td[g, "mask"] = torch.tensor([a in observations for a in names])
        with torch.no_grad():
            actions = joint_q(td)[ACTION].tolist()
        return {a: actions[i] for i, a in enumerate(agents) if a in observations}

    return policy


def train(harness: Harness, cfg: dict, parallel_env, seed: int) -> None:
    """Run the harness's remaining epochs: collect, learn, evaluate greedily, checkpoint."""
    env = make_torchrl_env(parallel_env, info_keys=cfg["info"], seed=seed + harness.epochs_done)  # fresh games
    budget = harness.budget
    joint_q, behaviour, explore, loss = build(env, cfg, budget.epochs * budget.train_steps)
    flat = next(k for k in env.observation_spec.keys(True) if k[-1:] == ("flat_reward",))  # (low|ghost, info, ..)
    optim = torch.optim.Adam(loss.parameters(), lr=cfg["lr"])
    target = SoftUpdate(loss, tau=0.01)
    checkpoint, tmp, trained = harness.folder / "learner.pt", harness.folder / "learner.tmp", 0  # trained: epochs
    if checkpoint.exists():
        state = torch.load(checkpoint, weights_only=True)
        trained = state["epochs"]
        if trained not in (harness.epochs_done, harness.epochs_done + 1):
            raise SystemExit(f"{checkpoint} holds {trained} epochs but rows.csv {harness.epochs_done}")
        loss.load_state_dict(state["loss"])
        optim.load_state_dict(state["optim"])
        explore.load_state_dict(state["explore"])
        torch.set_rng_state(state["rng"])
    assert budget.train_steps % FRAMES_PER_BATCH == 0, "an epoch must be whole collector batches"
    collector = Collector(env, behaviour, frames_per_batch=FRAMES_PER_BATCH, auto_register_policy_transforms=False)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(cfg["buffer"]), batch_size=BATCH_SIZE)
    batches, frames = iter(collector), 0
    for epoch in harness.epochs():
        # a kill between the checkpoint and the row leaves the epoch trained: only evaluate it
        for _ in range(epoch.train_steps // FRAMES_PER_BATCH if epoch.index >= trained else 0):
            batch = next(batches)
            batch["next", "reward"] = batch["next"][flat][..., :1]  # the team reward: the flat reward, [frames, 1]
            buffer.extend(batch)
            frames += batch.numel()
            explore.step(batch.numel())
            if frames < LEARNING_STARTS:
                continue
            for _ in range(UPDATES_PER_BATCH):
                loss_value = loss(buffer.sample())["loss"]
                optim.zero_grad()
                loss_value.backward()
                optim.step()
                target.step()
        state = {"epochs": epoch.index + 1, "loss": loss.state_dict(), "optim": optim.state_dict()}
        torch.save({**state, "explore": explore.state_dict(), "rng": torch.get_rng_state()}, tmp)
        tmp.replace(checkpoint)  # atomic: a kill leaves the old checkpoint or the new one
        result = epoch.evaluate(greedy_policy(joint_q, env))  # greedy: the suite's protocol
        print(f"epoch {epoch.index:3d}  score {result.score:+.2f}  epsilon {explore.eps.item():.2f}", flush=True)
    collector.shutdown()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", choices=sorted(SETTINGS), default="catch24")
    parser.add_argument("--budget", choices=("smoke", "quick"), default="quick")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", required=True, help="results folder (can be shared with other methods)")
    args = parser.parse_args()
    cfg, spec = SETTINGS[args.experiment], get_experiment(args.experiment).env
    torch.set_num_threads(1)  # small nets: one thread is fastest, and leaves the other cores to other runs
    torch.manual_seed(args.seed)
    described = f"TorchRL {torchrl.__version__} QMixerLoss + VDNMixer on the flat reward, gamma {GAMMA}, {cfg}"
    harness = Harness(args.experiment, args.out, "torchrl_vdn", args.seed, spec.parallel_env(**cfg["env"]),
                      args.budget, described)  # fmt: skip
    if harness.epochs_done < harness.budget.epochs:  # a finished run only rewrites its done marker
        train(harness, cfg, spec.parallel_env(**cfg["env"]), args.seed)
    harness.finish()
    print(f"torchrl_vdn {args.experiment} seed {args.seed}: results in {harness.out}/results.csv")


if __name__ == "__main__":
    main()

"""SB3's PPO with one policy shared by every agent, on the decomposed Catch 24 / Pac-Boy, under the suite's harness.

    python examples/third_party_sb3_ppo_shared.py --experiment catch24 --budget quick --seed 0 \
        --out docs/results/third_party/catch24-quick

A learner we did not write: Stable-Baselines3's PPO, unchanged. It sees the agents as the
slots of :class:`~soc_envs.integrations.sb3_shared.SharedPolicyVecEnv` (parameter
sharing), each slot with its agent's own reward. The env's aggregator turns the agents'
actions into the flat action. :class:`baselines.bench.harness.Harness` schedules the
epochs, evaluates the greedy policy (``predict(deterministic=True)``) on the suite's
evaluation games, and writes the files of ``soc-bench run``.

Putting the agents into one observation space:

- Catch: :class:`~soc_envs.integrations.one_space.OneSpace`, ``float32[2 + 576]``: a
  high / low one-hot, then the agent's observation flattened and zero-padded (the screen
  for ``high_0``; the box and the message for ``low_0``). Both agents have 3 actions.
- Pac-Boy: the env's preset, ``float32[153]``: Pac-Boy's cell, the agent's own target cell
  (its fruit, its ghost) and is-ghost, so one network serves all 77 agents.

SB3 counts one step per slot, so an epoch's ``train_steps`` env steps are ``train_steps *
n_agents`` SB3 timesteps. Rollouts are ``N_STEPS`` env steps, which divides every budget's
epoch, so each epoch trains exactly its env steps.

Resume: after every epoch's training, ``ppo.zip`` in the run's folder stores the model
(weights, optimiser, timestep count), before the epoch's row. A rerun loads it and goes on
after the stored rows, on fresh training games (seed + epochs done).
"""

from __future__ import annotations

import argparse

import numpy as np
import stable_baselines3
import torch
from stable_baselines3 import PPO

from baselines.bench.harness import Harness
from baselines.bench.runner import get_experiment
from soc_envs.integrations.one_space import OneSpace
from soc_envs.integrations.sb3_shared import SharedPolicyVecEnv, shared_view

VIEWS = {  # the parallel env -> the env SharedPolicyVecEnv takes (Pac-Boy: its preset applies)
    "catch24": lambda env: OneSpace(env, dtype="float32"),
    "pacboy": lambda env: env,
}
N_STEPS = 50  # env steps per PPO rollout: divides 200, 300, 1000 and 5000 (every catch24 / pacboy epoch)
PPO_KWARGS = {  # per rollout: Catch 2 x 50 = 100 transitions, Pac-Boy 77 x 50 = 3850
    "catch24": dict(n_steps=N_STEPS, batch_size=50, n_epochs=4, learning_rate=1e-3, gamma=0.99, ent_coef=0.01),
    "pacboy": dict(n_steps=N_STEPS, batch_size=550, n_epochs=4, learning_rate=3e-4, gamma=0.9),
}


def greedy_policy(model: PPO):
    """The evaluation policy on the harness's one-space view: ``{live agent: row} -> {live agent: action}``."""

    def policy(observations: dict) -> dict:
        actions, _ = model.predict(np.stack(list(observations.values())), deterministic=True)
        return dict(zip(observations, actions.tolist(), strict=True))

    return policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", choices=sorted(VIEWS), default="catch24")
    parser.add_argument("--budget", choices=("smoke", "quick"), default="quick")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", required=True, help="results folder (can be shared with other methods)")
    args = parser.parse_args()
    spec, view, kwargs = get_experiment(args.experiment).env, VIEWS[args.experiment], PPO_KWARGS[args.experiment]
    torch.set_num_threads(1)  # small nets: one thread is fastest, and leaves the other cores to other runs
    eval_env = shared_view(view(spec.parallel_env()))  # the same rows as training, on the suite's evaluation games
    described = f"SB3 {stable_baselines3.__version__} PPO MlpPolicy, one policy shared by the agents, {kwargs}"
    harness = Harness(args.experiment, args.out, "sb3_ppo_shared", args.seed, eval_env, args.budget, described)
    budget, done = harness.budget, harness.epochs_done
    assert budget.train_steps % N_STEPS == 0, "an epoch must be whole PPO rollouts"
    venv = SharedPolicyVecEnv(view(spec.parallel_env()))
    checkpoint, per_epoch = harness.folder / "ppo.zip", budget.train_steps * venv.num_envs  # SB3 timesteps
    if checkpoint.exists():
        model = PPO.load(checkpoint, env=venv, device="cpu")
        if model.num_timesteps not in (done * per_epoch, (done + 1) * per_epoch):
            raise SystemExit(f"{checkpoint} holds {model.num_timesteps} timesteps, rows.csv {done} epochs")
        model.set_random_seed(args.seed + done)  # fresh training games after a resume; seeds torch and numpy too
    else:
        model = PPO("MlpPolicy", venv, seed=args.seed, device="cpu", verbose=0, **kwargs)
    for epoch in harness.epochs():
        # a kill between the checkpoint and the row leaves the epoch trained: only evaluate it
        if model.num_timesteps < (epoch.index + 1) * per_epoch:
            # reset_num_timesteps=False: the rollout and the step count go on across epochs
            model.learn(total_timesteps=per_epoch, reset_num_timesteps=False)
            model.save(tmp := harness.folder / "ppo.tmp.zip")
            tmp.replace(checkpoint)  # atomic: a kill leaves the old checkpoint or the new one
        result = epoch.evaluate(greedy_policy(model))  # greedy: the suite's protocol
        print(f"epoch {epoch.index:3d}  score {result.score:+.2f}", flush=True)
    harness.finish()
    print(f"sb3_ppo_shared {args.experiment} seed {args.seed}: results in {harness.out}/results.csv")


if __name__ == "__main__":
    main()

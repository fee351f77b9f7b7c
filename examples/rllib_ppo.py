"""Multi-agent PPO with RLlib: one module (policy) per agent group, on Catch or Pac-Boy.

Needs ``ray[rllib]`` (it pins gymnasium 1.2.2, so give it an environment of its own):

    python3 -m venv /tmp/rllib-venv && . /tmp/rllib-venv/bin/activate
    pip install "torch==2.13.0" "ray[rllib]==2.60.1" && pip install -e .   # keeps its gymnasium 1.2.2
    python examples/rllib_ppo.py --env catch_v0 --iterations 20       # modules "high" and "low"
    python examples/rllib_ppo.py --env pac_boy_v0 --iterations 20     # modules "fruit" and "ghost"
    python examples/rllib_ppo.py --smoke                              # one tiny iteration (CI)

Scaling on a Ray cluster (``ray start --head`` on one node, ``ray start --address=HEAD:6379``
on the others, then run this on any node):

    python examples/rllib_ppo.py --address auto --num-env-runners 32 --envs-per-runner 4 \\
        --num-learners 4 --gpus-per-learner 1

``--num-env-runners`` sample in parallel actors (one CPU each by default), each stepping
``--envs-per-runner`` envs; ``--num-learners`` train in data-parallel Learner actors
(gradients averaged, DDP), each with ``--gpus-per-learner`` GPUs. The env is registered
with ``register_env``, which ships the creator to every worker, and every worker imports
``soc_envs`` itself, so soc-envs must be installed on every node.

Without ``ray[rllib]`` (the main test environment has ray core only) the script prints
how to install it and exits with status 0 in ``--smoke`` mode, so CI can run it anywhere.
"""

from __future__ import annotations

import argparse
import sys
import time


def build_config(args: argparse.Namespace):
    """The PPOConfig: our adapter, one module per group, and the scaling settings."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    from soc_envs.integrations.rllib import GROUPS, env_creator, flatten_observations, policy_mapping_fn

    env_config = {"size": args.size} if args.env == "catch_v0" else {}
    register_env(args.env, env_creator(args.env))  # our MultiAgentEnv, not ParallelPettingZooEnv
    return (
        PPOConfig()
        .environment(args.env, env_config=env_config)
        .multi_agent(policies=set(GROUPS[args.env]), policy_mapping_fn=policy_mapping_fn)
        .env_runners(
            num_env_runners=args.num_env_runners,
            num_envs_per_env_runner=args.envs_per_runner,
            rollout_fragment_length="auto",
            # RLlib discards a remote runner's samples after sample_timeout_s (default 60 s); a busy
            # small machine can need longer for one batch
            sample_timeout_s=args.sample_timeout,
            env_to_module_connector=flatten_observations,  # Catch's [1, N, N] screen -> a vector for the MLP
        )
        .learners(num_learners=args.num_learners, num_gpus_per_learner=args.gpus_per_learner)
        .training(train_batch_size_per_learner=args.batch, minibatch_size=min(128, args.batch), num_epochs=4, lr=3e-4)
        .debugging(seed=args.seed)
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", choices=["catch_v0", "pac_boy_v0"], default="catch_v0")
    parser.add_argument("--size", type=int, default=24, help="Catch screen side")
    parser.add_argument("--iterations", type=int, default=20)
    parser.add_argument("--batch", type=int, default=2000, help="env steps per training iteration and learner")
    parser.add_argument("--num-env-runners", type=int, default=1)
    parser.add_argument("--envs-per-runner", type=int, default=1)
    parser.add_argument("--num-learners", type=int, default=0, help="0: learn in the driver process")
    parser.add_argument("--gpus-per-learner", type=float, default=0)
    parser.add_argument("--sample-timeout", type=float, default=600.0, help="seconds RLlib waits for a runner's batch")
    parser.add_argument("--address", default=None, help="Ray cluster address ('auto' inside a cluster)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--smoke", action="store_true", help="one tiny iteration on Catch 8x8 (CI)")
    args = parser.parse_args()
    if args.smoke:
        args.size, args.iterations, args.batch, args.num_env_runners = 8, 1, 64, 0
    try:
        import ray
        import ray.rllib  # noqa: F401
    except ImportError as error:
        print(f"ray[rllib] is not installed ({error}); see this script's docstring for the install line")
        sys.exit(0 if args.smoke else 1)

    ray.init(address=args.address, include_dashboard=False)
    algo = build_config(args).build_algo()
    start = time.perf_counter()
    for iteration in range(args.iterations):
        result = algo.train()
        runners = result.get("env_runners", {})
        per_module = runners.get("module_episode_returns_mean", {})
        modules = "  ".join(f"{m} {v:+.2f}" for m, v in sorted(per_module.items()))
        print(
            f"iter {iteration + 1:3d}  env steps {runners.get('num_env_steps_sampled_lifetime', 0):>7}  "
            f"episode return (sum of agents) {runners.get('episode_return_mean', float('nan')):+.2f}  "
            f"per module: {modules}  {time.perf_counter() - start:.0f} s"
        )
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()

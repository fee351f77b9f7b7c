"""Same trained agents, different aggregators: sum vs max vs majority vote (vs rank vote) on Pac-Boy.

    python examples/aggregator_comparison.py             # 100k training steps, about 30 s
    python examples/aggregator_comparison.py --smoke     # seconds (CI)

The paper's SoC agents (:class:`baselines.tabular.soc_pac_boy.SoCTabularPacBoy`: a Q-table per fruit
agent and one shared by the ghost agents) are trained once, with the paper's aggregator
(sum of Q-values, epsilon 0.1). Then the *same* tables play greedily through
``pac_boy_v0.parallel_env(aggregator=...)`` with each aggregator on the same evaluation
games, so only the aggregator differs:

- ``sum``: argmax of the summed Q-values (what the agents were trained with);
- ``max``: the action of the single most confident agent;
- ``majority_vote``: each agent votes its own greedy action; most votes wins;
- ``rank_vote``: Borda count of each agent's ranking of the 4 actions.

A vote ignores how much an agent cares: 20 fruit agents with a slight preference
outvote a ghost agent facing a -10 contact, so expect vote aggregators to collide with
ghosts more often than ``sum``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from baselines.common.evaluation import evaluate_parallel
from baselines.tabular.soc_pac_boy import SoCTabularPacBoy
from soc_envs import pac_boy_v0

AGGREGATORS = ("sum", "max", "majority_vote", "rank_vote")


def policy_for(learner: SoCTabularPacBoy, votes: bool, rng: np.random.Generator):
    """live agents' observations -> actions: the learner's Q-values, or each agent's greedy vote."""

    def policy(observations: dict) -> dict:
        q_values = learner.act(observations)
        if not votes:
            return q_values
        # each agent's argmax, ties broken at random (an untrained table ties everywhere)
        return {a: int(rng.choice(np.flatnonzero(q == q.max()))) for a, q in q_values.items()}

    return policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train-steps", type=int, default=100_000)
    parser.add_argument("--eval-steps", type=int, default=10_000, help="greedy steps per aggregator (paper: 10k)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--smoke", action="store_true", help="a tiny budget, for CI")
    args = parser.parse_args()
    if args.smoke:
        args.train_steps, args.eval_steps = 2_000, 600
    start = time.perf_counter()
    learner = SoCTabularPacBoy(seed=args.seed)
    learner.train(args.train_steps)
    print(f"trained SoC tabular agents for {args.train_steps} steps in {time.perf_counter() - start:.0f} s")
    eval_seed = 1_000_000 + args.seed  # the same games for every aggregator
    header = ("aggregator", "score", "upper bound", "% of bound", "steps/episode", "episodes")
    print(f"{header[0]:<14} {header[1]:>7} {header[2]:>12} {header[3]:>11} {header[4]:>14} {header[5]:>9}")
    for name in AGGREGATORS:
        votes = name == "majority_vote"
        env = pac_boy_v0.parallel_env(aggregator=name, action_type="vote" if votes else "q_values")
        policy = policy_for(learner, votes, np.random.default_rng(args.seed))
        result = evaluate_parallel(env, policy, args.eval_steps, eval_seed, count_fruits=True)
        ratio = 100 * result.score / result.upper_bound if result.episodes else float("nan")
        print(
            f"{name:<14} {result.score:7.1f} {result.upper_bound:12.1f} {ratio:10.1f}% "
            f"{result.steps_per_episode:14.1f} {result.episodes:9d}"
        )


if __name__ == "__main__":
    main()

"""SoC tabular Q-learning on Pac-Boy, and the linear baseline: evaluation score vs the upper bound.

    python examples/tabular_pac_boy.py --quick   # SoC, seed 0, 100k steps: about 15 s
    python examples/tabular_pac_boy.py           # the learning table of docs/learners_tabular.md
    python examples/tabular_pac_boy.py --transfer  # SoC from scratch vs with pre-trained tables

The full run trains each (learner, seed) pair once and evaluates it at every checkpoint
(10,000 greedy steps on that phase's evaluation games, the paper's M). Checkpoint 0 is
the untrained learner: its values are all zero, every action ties, so it plays a random
policy. Hyper-parameters are the paper's, with one env per learner (``--num-envs``
trades fidelity for speed); jobs run in ``--jobs`` processes. The upper bound is the
mean number of fruits at the start of the evaluation episodes (the best achievable
mean score).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from baselines.linear.pac_boy import LinearQPacBoy
from baselines.tabular.soc_pac_boy import SoCTabularPacBoy

LEARNERS = {"soc_tabular": SoCTabularPacBoy, "linear": LinearQPacBoy}
TRANSFER = ["soc_tabular", "soc_tabular+ghosts", "soc_tabular+fruits", "soc_tabular+both"]
"""``soc_tabular+WHICH``: SoC with the WHICH tables pre-trained (random behaviour policy) and transferred."""


def build(name: str, seed: int, num_envs: int, pretrain_steps: int) -> SoCTabularPacBoy | LinearQPacBoy:
    """A fresh learner; for ``soc_tabular+WHICH``, with WHICH tables moved in from a pre-trained one."""
    base, _, which = name.partition("+")
    learner = LEARNERS[base](seed=seed, num_envs=num_envs)
    if which:
        teacher = SoCTabularPacBoy(seed=seed, num_envs=8)  # pre-training is cheap to batch
        teacher.pretrain(which, pretrain_steps)
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "tables.npz"
            teacher.save_tables(path)
            learner.load_tables(path, which)
    return learner


def run(
    name: str, seed: int, checkpoints: list[int], eval_steps: int, num_envs: int, pretrain_steps: int
) -> list[dict]:
    """Train ``name`` with ``seed`` up to each checkpoint in turn; one row per evaluation."""
    start, cpu = time.perf_counter(), time.process_time()
    learner = build(name, seed, num_envs, pretrain_steps)
    rows = []
    for steps in checkpoints:
        learner.train(steps - learner.env_steps)
        result = learner.evaluate(eval_steps)
        rows.append(
            {
                "learner": name,
                "seed": seed,
                "steps": steps,
                "score": result.score,
                "upper_bound": result.upper_bound,
                "steps_per_episode": result.steps_per_episode,
                "contacts": result.extra["contacts_per_episode"],
                "wall_s": time.perf_counter() - start,  # pre-training included
                "cpu_s": time.process_time() - cpu,
            }
        )
    return rows


def print_table(rows: list[dict], learners: list[str], seeds: list[int]) -> None:
    """Per checkpoint and learner: each seed's score / upper bound, then the mean ratio."""
    print(f"{'learner':<20} {'steps':>7}  " + "  ".join(f"seed {s:<12}" for s in seeds) + "  mean score / bound")
    keys = sorted({(r["learner"], r["steps"]) for r in rows}, key=lambda k: (learners.index(k[0]), k[1]))
    for name, steps in keys:
        cells = [r for r in rows if (r["learner"], r["steps"]) == (name, steps)]
        cells.sort(key=lambda r: r["seed"])
        text = "  ".join(f"{r['score']:6.1f} / {r['upper_bound']:4.1f}  " for r in cells)
        ratio = sum(r["score"] / r["upper_bound"] for r in cells) / len(cells)
        print(f"{name:<20} {steps:>7}  {text}  {100 * ratio:5.1f}%")


def main() -> None:
    """Parse the arguments, run the jobs, print the table and the wall time."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="SoC only, seed 0, one evaluation after 100k steps")
    parser.add_argument("--transfer", action="store_true", help="SoC from scratch vs with pre-trained tables")
    parser.add_argument("--learners", nargs="+", default=list(LEARNERS), choices=list(LEARNERS) + TRANSFER[1:])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--checkpoints", nargs="+", type=int, default=[0, 20_000, 50_000, 100_000, 200_000])
    parser.add_argument("--eval-steps", type=int, default=10_000)
    parser.add_argument("--num-envs", type=int, default=1)
    parser.add_argument("--pretrain-steps", type=int, default=100_000, help="for soc_tabular+WHICH")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (1: run inline)")
    args = parser.parse_args()
    if args.quick:
        args.learners, args.seeds, args.checkpoints, args.jobs = ["soc_tabular"], [0], [100_000], 1
    if args.transfer:
        args.learners, args.checkpoints = TRANSFER, [10_000, 20_000, 50_000]

    start = time.perf_counter()
    checkpoints = sorted(args.checkpoints)
    jobs = [
        (name, seed, checkpoints, args.eval_steps, args.num_envs, args.pretrain_steps)
        for name in args.learners
        for seed in args.seeds
    ]
    if args.jobs == 1:
        results = [run(*job) for job in jobs]
    else:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            results = list(pool.map(run, *zip(*jobs, strict=True)))
    rows = [row for result in results for row in result]
    print_table(rows, args.learners, args.seeds)
    for result in results:
        last = result[-1]
        print(
            f"{last['learner']} seed {last['seed']}: {last['steps']} steps + evaluations in "
            f"{last['wall_s']:.1f} s ({last['cpu_s']:.1f} s CPU)"
        )
    print(f"wall time {time.perf_counter() - start:.1f} s with {args.jobs} process(es)")


if __name__ == "__main__":
    main()

"""How long each experiment takes at each budget, estimated from rates measured on this machine.

For every method of every experiment the script builds the learner exactly as
``soc-bench run`` does, with exploration already at its final epsilon (so nearly every
step runs the network, the steady state of a long run, which is the costly part) and
learning already started, then times ``train(T)`` and ``evaluate(E)`` in CPU seconds of
this process (one torch thread). A run of a budget then costs about

    epochs * (train_steps / train_rate + eval_steps / eval_rate) * seeds

CPU seconds per method (plus pre-training for the transfer experiment), and the
experiment's wall time with ``--jobs J`` is the sum over methods divided by J (the
runner keeps J processes busy; on a 2-core machine J = 2). These are estimates: early
epochs explore more and cost less, so they are upper bounds for a quiet machine.

Usage::

    python benchmarks/budget_time.py                    # every experiment, Markdown table
    python benchmarks/budget_time.py --only 'catch24|pacboy$' --train 2000 --json out.json
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any

from baselines.bench.experiments import EXPERIMENTS, Experiment
from baselines.bench.machine import machine
from baselines.bench.results import write_atomic
from baselines.bench.steady import measure_rates


def estimate(experiment: Experiment, rates: dict[str, dict[str, float]], jobs: int) -> dict[str, float]:
    """Estimated CPU seconds and wall seconds (``jobs`` processes) of every budget."""
    out = {}
    for name, budget in experiment.budgets.items():
        cpu = 0.0
        for method in experiment.methods:
            rate = rates[method.name]
            per_seed = budget.epochs * (
                budget.train_steps / rate["train_steps_per_s"] + budget.eval_steps / rate["eval_steps_per_s"]
            )
            if "pretrain" in method.kwargs:
                per_seed += budget.pretrain_steps / rate["train_steps_per_s"]
            cpu += per_seed * budget.seeds
        runs = len(experiment.methods) * budget.seeds
        out[f"{name}_cpu_s"] = cpu
        out[f"{name}_wall_s"] = cpu / min(jobs, runs)
    return out


def _duration(seconds: float) -> str:
    if seconds < 10:
        return f"{seconds:.1f} s"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def main(argv: list[str] | None = None) -> int:
    """Measure, print the Markdown table, optionally write JSON; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", help="regex over experiment names")
    parser.add_argument("--train", type=int, default=2_000, help="timed training steps per method")
    parser.add_argument("--eval", type=int, default=1_000, help="timed evaluation steps per method")
    parser.add_argument("--jobs", type=int, default=2, help="parallel runs assumed for the wall time")
    parser.add_argument("--json", help="also write the rates and estimates to this file")
    parser.add_argument(
        "--merge", action="store_true",
        help="with --json: keep the file's rows of the experiments not measured now (each row names its machine)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if args.train < 1 or args.eval < 1 or args.jobs < 1:
        parser.error("--train, --eval and --jobs must be >= 1")
    if args.merge and not args.json:
        parser.error("--merge needs --json FILE")
    kept = _rows_to_keep(args.json) if args.merge else []  # read first: a bad file fails before measuring
    from baselines.common.threads import use_one_thread

    use_one_thread()
    selected = [e for e in EXPERIMENTS.values() if args.only is None or re.search(args.only, e.name)]
    if not selected:
        parser.error(f"no experiment matches {args.only!r}")
    rows = []
    for experiment in selected:
        rates = {}
        for method in experiment.methods:
            rates[method.name] = measure_rates(method, args.train, args.eval)  # CPU seconds, on the CPU
            print(f"{experiment.name}/{method.name}: {rates[method.name]}", file=sys.stderr, flush=True)
        measured = {"experiment": experiment.name, "rates": rates, **estimate(experiment, rates, args.jobs)}
        rows.append({**measured, "machine": machine()})
    print(f"| experiment | smoke | quick | paper (CPU) | paper, wall with --jobs {args.jobs} |")
    print("|---|---:|---:|---:|---:|")
    for row in rows:
        print(
            f"| {row['experiment']} | {_duration(row['smoke_wall_s'])} | {_duration(row['quick_wall_s'])} "
            f"| {_duration(row['paper_cpu_s'])} | {_duration(row['paper_wall_s'])} |"
        )
    if args.json:
        now = {row["experiment"] for row in rows}
        order = {name: i for i, name in enumerate(EXPERIMENTS)}
        results = sorted([r for r in kept if r["experiment"] not in now] + rows, key=lambda r: order[r["experiment"]])
        report = {"machine": machine(), "jobs": args.jobs, "results": results}
        write_atomic(Path(args.json), json.dumps(report, indent=1))
    return 0


def _rows_to_keep(path: str) -> list[dict[str, Any]]:
    """The rows of an earlier ``--json`` file at ``path`` (none if there is no file), else ``SystemExit`` naming it.

    Rows written before rows named their machine get the file's ``machine``.
    """
    file = Path(path)
    if not file.exists():
        return []
    try:
        report = json.loads(file.read_text())
        rows, machine_then = report["results"], report["machine"]
        kept = [{"machine": machine_then, **row} for row in rows if row["experiment"] in EXPERIMENTS]
    except (ValueError, KeyError, TypeError) as error:
        problem = f"budget_time: {path} is not a budget_time --json file ({error!r}); remove it or drop --merge"
        raise SystemExit(problem) from None
    return kept


if __name__ == "__main__":
    sys.exit(main())

"""Every torch learner's steady-state speed on each device, in one run: the CPU against CUDA.

The prepared script for the session that is lent a GPU (the "DQN at the CPU floor" issue
asks for `--device cuda` measured against the CPU in one short script). For every torch
method of the chosen experiments it builds the learner as ``soc-bench run`` does, at its
steady state (:mod:`baselines.bench.steady`: final epsilon, learning started), and times
training and evaluation on each device by the wall clock, the device synchronised before
each reading. Without CUDA the CUDA rows say why they were skipped, so the script runs
(and is tested) anywhere.

Usage::

    python benchmarks/device_speed.py --json out.json             # catch24, catch84, pacboy
    python benchmarks/device_speed.py --only '^catch24$' --train 500 --eval 500

On a device machine, a whole run of the defaults takes about 3 minutes of CPU time plus the
GPU rows (Catch 84's CPU update is the slowest part).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any

from baselines.bench.experiments import EXPERIMENTS, Method
from baselines.bench.machine import machine, versions
from baselines.bench.registry import takes_device
from baselines.bench.results import write_atomic
from baselines.bench.steady import measure_rates

DEFAULT_EXPERIMENTS = "^(catch24|catch84|pacboy)$"
"""Catch at both network sizes and Pac-Boy's SB3 DQNs: every torch learner of the paper."""


def torch_methods(pattern: str) -> list[tuple[str, Method]]:
    """``(experiment, method)`` for every method that takes a device, of the experiments matching ``pattern``."""
    chosen = [e for e in EXPERIMENTS.values() if re.search(pattern, e.name)]
    return [(e.name, m) for e in chosen for m in e.methods if takes_device(m.learner)]


def cuda_state() -> tuple[bool, str]:
    """``(available, what)``: whether torch sees a CUDA device, and its name or why not."""
    import torch

    if not torch.cuda.is_available():
        return False, f"CUDA not available to torch {torch.__version__}"
    return True, torch.cuda.get_device_name(0)


def run(pattern: str, devices: list[str], train: int, evaluate: int) -> dict[str, Any]:
    """Measure every (method, device): ``{"machine", "versions", "cuda", "results"}``."""
    from baselines.common.threads import use_one_thread

    use_one_thread()  # the CPU rows as soc-bench run has them; a GPU run's host side is one thread too
    has_cuda, cuda_name = cuda_state()
    results = []
    for experiment, method in torch_methods(pattern):
        cpu_rate = None
        for device in devices:
            row: dict[str, Any] = {"experiment": experiment, "method": method.name, "device": device}
            if device == "cuda" and not has_cuda:
                results.append({**row, "skipped": cuda_name})
                continue
            rates = measure_rates(method, train, evaluate, device=device, clock="wall")
            if device == "cpu":
                cpu_rate = rates["train_steps_per_s"]
            ratio = None if cpu_rate is None or device == "cpu" else rates["train_steps_per_s"] / cpu_rate
            results.append({**row, **rates, "train_ratio_to_cpu": ratio})
            print(f"{experiment}/{method.name} on {device}: {rates}", file=sys.stderr, flush=True)
    return {"machine": machine(), "versions": versions(), "cuda": cuda_name, "results": results}


def table(report: dict[str, Any]) -> str:
    """A Markdown table of the rows of :func:`run`."""
    lines = [
        f"CUDA: {report['cuda']}",
        "",
        "| experiment | method | device | train env steps/s | eval env steps/s | train: x CPU |",
        "|---|---|---|---:|---:|---:|",
    ]
    for r in report["results"]:
        if "skipped" in r:
            lines.append(f"| {r['experiment']} | {r['method']} | {r['device']} | skipped: {r['skipped']} | | |")
            continue
        ratio = "-" if r["train_ratio_to_cpu"] is None else f"{r['train_ratio_to_cpu']:.2f}"
        lines.append(
            f"| {r['experiment']} | {r['method']} | {r['device']} | {r['train_steps_per_s']:,.0f} "
            f"| {r['eval_steps_per_s']:,.0f} | {ratio} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Measure, print the table, optionally write JSON; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default=DEFAULT_EXPERIMENTS, help="regex over experiment names")
    parser.add_argument("--devices", default="cpu,cuda", help="comma-separated, from cpu and cuda (cpu first)")
    parser.add_argument("--train", type=int, default=2_000, help="timed training steps per method and device")
    parser.add_argument("--eval", type=int, default=1_000, help="timed evaluation steps per method and device")
    parser.add_argument("--json", help="also write the results to this file")
    args = parser.parse_args(argv)
    devices = [d.strip() for d in args.devices.split(",") if d.strip()]
    if not devices or any(d not in ("cpu", "cuda") for d in devices) or len(set(devices)) != len(devices):
        parser.error(f"--devices must name cpu and/or cuda once each, got {args.devices!r}")
    if args.train < 1 or args.eval < 1:
        parser.error("--train and --eval must be >= 1")
    if not torch_methods(args.only):
        parser.error(f"no torch learner in the experiments matching {args.only!r}")
    report = run(args.only, devices, args.train, args.eval)
    print(table(report))
    if args.json:
        write_atomic(Path(args.json), json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

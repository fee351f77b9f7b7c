"""``soc-bench export``: a results folder in the JSON layout of marl-eval (BenchMARL, Mava).

marl-eval (github.com/instadeepai/marl-eval) reads one JSON tree::

    {environment: {task: {algorithm: {run: {"step_k": {"step_count": int, metric: [values]},
                                            "absolute_metrics": {metric: [values]}}}}}}

We write ``environment = "soc_envs"``, ``task`` = the experiment (``catch24``, ``pacboy``, ...),
``algorithm`` = the method (commas, which marl-eval refuses, become ``+``), ``run`` =
``seed_<k>``, and one ``step_<epoch>`` per epoch with ``step_count`` = the training env steps
so far.
- **Metrics**: ``episode_return`` (our per-episode score) and ``steps_per_episode``, plus
  ``upper_bound`` and ``comm_prob`` where every method of the folder has them (marl-eval
  needs the same metrics for every algorithm). Each is a one-element list,
  the epoch's mean over its completed evaluation episodes. marl-eval allows that form for
  metrics computed over several episodes; results.csv keeps no per-episode values.
- **absolute_metrics**: marl-eval's protocol re-evaluates the best policy over 10 times as
  many episodes. We have no such evaluation. We write each seed's final score instead, the
  mean of its last epochs (:func:`baselines.bench.statistics.per_seed_final`), and say so in
  ``docs/plugins.md``. The file holds nothing else: marl-eval reads every top-level key as an
  environment.
- **Missing values**: an epoch without a completed episode (NaN) is written as ``null``, so
  the file stays strict JSON.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from baselines.bench import statistics as st
from baselines.bench.report import read_folder

ENVIRONMENT = "soc_envs"
METRICS = {
    "score": "episode_return",
    "steps_per_episode": "steps_per_episode",
    "upper_bound": "upper_bound",
    "comm_prob": "comm_prob",
}
"""results.csv column -> marl-eval metric name."""


def _value(value: Any) -> float | None:
    if value is None:
        return None
    value = float(value)
    return None if math.isnan(value) else value


def marl_eval_tree(folder: Path) -> dict[str, Any]:
    """The marl-eval JSON tree of results folder ``folder`` (ValueError if it is not one)."""
    experiment, _, rows = read_folder(folder)
    if not rows:
        raise ValueError(f"{folder}: no results to export")
    # marl-eval needs the same metrics for every algorithm: a column some methods lack is left out
    columns = {c: m for c, m in METRICS.items() if all(r.get(c) is not None for r in rows)}
    task: dict[str, Any] = {}
    for row in sorted(rows, key=lambda r: (r["method"], r["seed"], r["epoch"])):
        algorithm = row["method"].replace(",", "+")  # marl-eval refuses commas in algorithm names
        run = task.setdefault(algorithm, {}).setdefault(f"seed_{row['seed']}", {})
        step = {"step_count": int(row["env_steps"])}
        for column, metric in columns.items():
            step[metric] = [_value(row.get(column))]
        run[f"step_{row['epoch']}"] = step
    for runs in task.values():
        for run in runs.values():
            steps = [s for _, s in sorted(run.items(), key=lambda kv: int(kv[0].split("_")[1]))]
            absolute = {}
            for metric in columns.values():
                series = [np.nan if s.get(metric, [None])[0] is None else s[metric][0] for s in steps]
                absolute[metric] = [_value(st.per_seed_final(np.array([series], dtype=float))[0])]
            run["absolute_metrics"] = absolute
    return {ENVIRONMENT: {experiment.name: task}}


def export(folder: Path, out: Path, format: str = "marl-eval") -> Path:
    """Write ``folder``'s results in ``format`` to ``out`` (a file) and return its path."""
    if format != "marl-eval":
        raise ValueError(f"format must be 'marl-eval', got {format!r}")
    tree = marl_eval_tree(folder)
    from baselines.bench.results import write_atomic

    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, json.dumps(tree, indent=1, allow_nan=False))
    return out

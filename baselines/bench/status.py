"""Which (method, seed) pairs of a results folder are done, which remain, and how long the rest takes.

``soc-bench status DIR`` reads only the folder (``config.json`` and each run's
``rows.csv``, ``done``, ``error.txt`` and checkpoints); it starts nothing. A campaign
that outlives one process (the paper budget on a small machine) uses it to pick the pairs
that fit the time left: each pair's estimate is its remaining epochs times a per-epoch
time, taken, in this order, from

1. the finished runs of the same method in this folder (their mean wall time per epoch:
   early, cheap exploring epochs included, so the best estimate of a whole run);
2. the method's rows so far in this folder (the mean of its last
   :data:`RECENT_EPOCHS` epochs: closer to the steady state than the first ones);
3. a rates file written by ``benchmarks/budget_time.py`` (``--rates``; steady-state env
   steps per CPU second on the machine it names, so an upper bound for early epochs).

A run with rows but no checkpoint to resume from (committed folders keep no checkpoints)
starts again from epoch 0, and is estimated so. The wall time of the remaining pairs with
``--jobs J`` is a list schedule in the runner's order (seed-major): each pair goes to the
worker that frees first.
"""

from __future__ import annotations

import dataclasses
import heapq
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from baselines.bench import results
from baselines.bench.experiments import EXPERIMENTS, Budget, Experiment
from baselines.bench.report import read_folder

RECENT_EPOCHS = 5
"""Partial runs: the per-epoch time is the mean wall time of this many latest epochs."""

STATES = ("done", "partial", "restarts", "failed", "missing")
"""``partial``: resumes from a checkpoint; ``restarts``: has rows but no checkpoint, so reruns from
epoch 0; ``failed``: raised (``error.txt``), and ``soc-bench run`` retries it from its checkpoint."""


@dataclass(frozen=True)
class PairStatus:
    """Where one (method, seed) pair stands.

    Attributes:
        method: the method's name (results.csv's ``method``).
        seed: the seed.
        state: one of :data:`STATES`.
        epochs_done: epochs in its ``rows.csv``.
        resume_epoch: the epoch a ``soc-bench run`` would start it from (its newest checkpoint's;
            0 when it has none).
        epochs: the budget's epochs.
        seconds_per_epoch: estimated wall seconds per epoch of one run (None: no estimate).
        estimate_from: where ``seconds_per_epoch`` comes from ("finished runs here", ...).
    """

    method: str
    seed: int
    state: str
    epochs_done: int
    resume_epoch: int
    epochs: int
    seconds_per_epoch: float | None
    estimate_from: str

    @property
    def remaining_s(self) -> float | None:
        """Estimated wall seconds to finish this run (0 when done; None without an estimate)."""
        if self.state == "done":
            return 0.0
        if self.seconds_per_epoch is None:
            return None
        return (self.epochs - self.resume_epoch) * self.seconds_per_epoch


@dataclass(frozen=True)
class FolderStatus:
    """Every pair of a results folder, with what the estimates rest on."""

    folder: Path
    experiment: str
    budget_name: str
    budget: Budget
    pairs: tuple[PairStatus, ...]
    rates_machine: str | None
    """The CPU named by the rates file, when one was used."""

    def remaining(self) -> list[PairStatus]:
        """The pairs a ``soc-bench run`` would still run, in its order (seed-major)."""
        return [p for p in self.pairs if p.state != "done"]

    def wall_s(self, jobs: int) -> float | None:
        """Estimated wall seconds of the remaining pairs with ``jobs`` workers (None: a pair has no estimate)."""
        return list_schedule([p.remaining_s for p in self.remaining()], jobs)


def list_schedule(durations: list[float | None], jobs: int) -> float | None:
    """The makespan of ``durations`` run in order on ``jobs`` workers, each job to the first free worker.

    Raises:
        ValueError: ``jobs`` < 1.
    """
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    if any(d is None for d in durations):
        return None
    free_at = [0.0] * jobs
    for duration in durations:
        heapq.heappush(free_at, heapq.heappop(free_at) + float(duration))
    return max(free_at)


def read_rates(path: Path) -> tuple[dict[tuple[str, str], dict[str, float]], str]:
    """``benchmarks/budget_time.py``'s JSON: {(experiment, method): rates} and the machine's CPU.

    Raises:
        ValueError: the file is unreadable or not a budget_time.py output.
    """
    try:
        data = json.loads(Path(path).read_text())
        rates = {
            (entry["experiment"], method): {
                "train_steps_per_s": float(rate["train_steps_per_s"]),
                "eval_steps_per_s": float(rate["eval_steps_per_s"]),
            }
            for entry in data["results"]
            for method, rate in entry["rates"].items()
        }
        cpu = str(data.get("machine", {}).get("cpu", "unknown CPU"))
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError, AttributeError) as error:
        raise ValueError(
            f"{path} is not a rates file of benchmarks/budget_time.py ({type(error).__name__}: {error})"
        ) from None
    return rates, cpu


def _run_state(folder: Path) -> tuple[str, int, int, list[float]]:
    """(state, epochs done, epoch it resumes from, wall seconds per epoch) of one run folder."""
    rows = results.read_csv(folder / results.RUN_FILE) if (folder / results.RUN_FILE).exists() else []
    walls = [float(r["wall_s"]) for r in rows if r.get("wall_s") not in (None, "")]
    done = len(rows)
    if (folder / results.DONE_FILE).exists():
        return "done", done, done, walls
    # the runner resumes from its newest checkpoint of at most `done` epochs (runner._resume)
    resume = next((n for n in results.checkpoint_epochs(folder) if 1 <= n <= done), 0)
    if (folder / results.ERROR_FILE).exists():
        return "failed", done, resume, walls
    if done == 0:
        return "missing", 0, 0, walls
    return ("partial" if resume else "restarts"), done, resume, walls


def folder_status(
    folder: Path,
    experiment: Experiment | None = None,
    budget_name: str | None = None,
    seeds: int | None = None,
    rates_path: Path | None = None,
) -> FolderStatus:
    """The state of every (method, seed) pair of ``folder`` and the estimate of each.

    ``experiment`` and ``budget_name`` default to the folder's ``config.json``; a folder
    without one (nothing run yet) needs both. ``seeds`` (a count: seeds 0 .. seeds - 1)
    defaults to the seeds the config records, else the budget's.

    Raises:
        ValueError: no config.json and no experiment / budget given; the given ones differ from
            the folder's; an unknown budget; seeds < 1; an unreadable config or rates file.
    """
    folder = Path(folder)
    config: dict[str, Any] | None = None
    if (folder / "config.json").exists():
        recorded, config, _ = read_folder(folder)
        if experiment is not None and experiment.name != recorded.name:
            raise ValueError(f"{folder} holds experiment {recorded.name!r}, not {experiment.name!r}")
        if budget_name is not None and budget_name != config.get("budget_name"):
            raise ValueError(f"{folder} holds budget {config.get('budget_name')!r}, not {budget_name!r}")
        experiment, budget_name = recorded, config.get("budget_name")
    elif experiment is None or budget_name is None:
        raise ValueError(f"{folder} has no config.json: give the experiment and the budget (--experiment, --budget)")
    budget = experiment.budget(budget_name)
    if seeds is not None and seeds < 1:
        raise ValueError(f"seeds must be >= 1, got {seeds}")
    # the recorded seeds may skip some (a harness run records only its own seed)
    recorded_seeds = [int(s) for s in config["seeds"]] if config and config.get("seeds") else None
    seed_list = list(range(seeds)) if seeds is not None else recorded_seeds or list(range(budget.seeds))
    rates, cpu = read_rates(rates_path) if rates_path is not None else ({}, None)
    experiment = _with_declared_methods(experiment)

    runs = {(m.name, s): _run_state(results.run_dir(folder, m.name, s)) for s in seed_list for m in experiment.methods}
    per_epoch = {
        m.name: _per_epoch(m.name, runs, rates.get((experiment.name, m.name)), budget) for m in experiment.methods
    }
    pairs = tuple(
        PairStatus(m.name, s, *runs[m.name, s][:3], budget.epochs, *per_epoch[m.name])
        for s in seed_list
        for m in experiment.methods
    )
    return FolderStatus(folder, experiment.name, budget_name, budget, pairs, cpu)


def _with_declared_methods(experiment: Experiment) -> Experiment:
    """``experiment`` and the built-in methods it declares that its folder has not run yet.

    A campaign may run an experiment method by method (``--only``), and the folder's config
    then records only what ran; ``soc-bench run`` without ``--only`` would run the rest,
    so they are pairs still to do. A folder with added (plugin) methods is left as it is:
    the built-in methods are not its to run.
    """
    declared = EXPERIMENTS.get(experiment.name)
    recorded = {m.name: m for m in experiment.methods}
    if declared is None or not set(recorded) <= {m.name for m in declared.methods}:
        return experiment
    return dataclasses.replace(experiment, methods=tuple(recorded.get(m.name, m) for m in declared.methods))


def _per_epoch(
    method: str,
    runs: dict[tuple[str, int], tuple[str, int, int, list[float]]],
    rate: dict[str, float] | None,
    budget: Budget,
) -> tuple[float | None, str]:
    mine = [state for (name, _), state in runs.items() if name == method]
    finished = [walls for state, _, _, walls in mine if state == "done" and walls]
    if finished:
        return sum(sum(w) for w in finished) / sum(len(w) for w in finished), f"{len(finished)} finished run(s) here"
    recent = [w for _, _, _, walls in mine for w in walls[-RECENT_EPOCHS:]]
    if recent:
        return sum(recent) / len(recent), f"the last {len(recent)} epoch(s) here"
    if rate is not None:
        seconds = budget.train_steps / rate["train_steps_per_s"] + budget.eval_steps / rate["eval_steps_per_s"]
        # pre-training runs once per run: spread it over the epochs so remaining_s stays epochs x rate
        seconds += budget.pretrain_steps / rate["train_steps_per_s"] / budget.epochs
        return seconds, "rates file"
    return None, "no estimate"


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "?"
    minutes = seconds / 60
    return f"{minutes:.1f} min" if minutes < 90 else f"{minutes / 60:.1f} h"


def status_text(status: FolderStatus, jobs: int) -> str:
    """A Markdown table of every pair, then the totals."""
    lines = [
        f"{status.folder}: {status.experiment} at the {status.budget_name} budget ({status.budget.epochs} epochs)",
        "",
        "| method | seed | state | epochs | remaining | estimate from |",
        "|---|---|---|---|---|---|",
    ]
    for p in status.pairs:
        epochs = f"{p.epochs_done}/{p.epochs}" + (f" (resumes at {p.resume_epoch})" if p.state == "failed" else "")
        remaining = "-" if p.state == "done" else _duration(p.remaining_s)
        source = "-" if p.state == "done" else p.estimate_from
        lines.append(f"| {p.method} | {p.seed} | {p.state} | {epochs} | {remaining} | {source} |")
    left = status.remaining()
    done = len(status.pairs) - len(left)
    lines += ["", f"done: {done} of {len(status.pairs)} runs; remaining: {len(left)}"]
    if left:
        cpu = [p.remaining_s for p in left]
        total = None if any(c is None for c in cpu) else sum(cpu)
        wall = _duration(status.wall_s(jobs))
        lines.append(f"estimated: {_duration(total)} of run time, {wall} of wall time with --jobs {jobs}")
        if status.rates_machine is not None and any(p.estimate_from == "rates file" for p in left):
            lines.append(f"(rates-file estimates: measured on {status.rates_machine}, steady state, an upper bound)")
    return "\n".join(lines)


def status_json(status: FolderStatus, jobs: int) -> dict[str, Any]:
    """The same as :func:`status_text`, as plain data (``--json``)."""
    return {
        "folder": str(status.folder),
        "experiment": status.experiment,
        "budget_name": status.budget_name,
        "jobs": jobs,
        "pairs": [
            {
                "method": p.method,
                "seed": p.seed,
                "state": p.state,
                "epochs_done": p.epochs_done,
                "resume_epoch": p.resume_epoch,
                "epochs": p.epochs,
                "remaining_s": p.remaining_s,
                "estimate_from": p.estimate_from,
            }
            for p in status.pairs
        ],
        "remaining_wall_s": status.wall_s(jobs),
        "rates_machine": status.rates_machine,
    }

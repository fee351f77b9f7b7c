"""``soc-bench compare``: put results folders beside a reference folder, with the suite's statistics.

Every method of every folder is summarised (:func:`baselines.bench.analysis.summarise`) and
drawn on the same axes, and each method of the compared folders is set against each method
of the reference: the probability that one of its seeds beats one of the reference's, with
its 95% bootstrap CI (:mod:`baselines.bench.statistics`), for the final score and for the
mean score over epochs.

Folders are compared only when they share the protocol: the same experiment, budget
(epochs, training and evaluation steps) and evaluation policy. Anything else is refused with
a message that names the difference (:func:`check_same_protocol`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from baselines.bench import statistics as st
from baselines.bench.analysis import MethodSummary, compare, summarise
from baselines.bench.experiments import Experiment
from baselines.bench.report import evaluation_policy, read_folder, summary_table


@dataclass(frozen=True)
class Folder:
    """One results folder: where it is, what it holds, and the label its methods get."""

    path: Path
    experiment: Experiment
    config: dict[str, Any]
    rows: list[dict[str, Any]]
    label: str


def protocol(config: dict[str, Any]) -> dict[str, Any]:
    """What two folders must share to be compared: experiment, budget and evaluation policy.

    The seeds may differ (more seeds is more evidence). A folder written before the
    evaluation policy was recorded has ``evaluation: None``, so it is comparable only with
    another such folder.
    """
    budget = dict(config.get("budget") or {})
    budget.pop("seeds", None)
    return {
        "experiment": config.get("experiment"),
        "budget": budget,
        "evaluation": config.get("evaluation"),
    }


def check_same_protocol(reference: Folder, others: list[Folder]) -> None:
    """Raise ``ValueError`` naming each difference of protocol between ``reference`` and ``others``."""
    wanted = protocol(reference.config)
    problems = []
    for folder in others:
        got = protocol(folder.config)
        for key, value in wanted.items():
            if json.dumps(got[key], sort_keys=True) != json.dumps(value, sort_keys=True):
                problems.append(f"{folder.path}: {key} {got[key]!r}, the reference has {value!r}")
    if problems:
        raise ValueError(
            "the folders do not share the protocol, so their numbers are not comparable:\n  " + "\n  ".join(problems)
        )


def load(path: Path, label: str) -> Folder:
    """A results folder with its label (ValueError if it is not one, or holds no results)."""
    experiment, config, rows = read_folder(path)
    if not rows:
        raise ValueError(f"{path}: no results yet")
    return Folder(path, experiment, config, rows, label)


def _labelled(folders: list[Folder]) -> tuple[list[dict[str, Any]], list[str]]:
    """Every row with its method renamed ``label/method``, and the method order."""
    rows, order = [], []
    for folder in folders:
        for method in dict.fromkeys(r["method"] for r in folder.rows):
            order.append(f"{folder.label}/{method}")
        rows += [{**r, "method": f"{folder.label}/{r['method']}"} for r in folder.rows]
    return rows, order


def improvement_table(new: list[MethodSummary], reference: list[MethodSummary]) -> str:
    """Markdown: for each new method and each reference method, P(new seed beats reference seed) with CIs."""
    lines = [
        "| method | against | P(>) final score | P(>) mean score over epochs | verdict (final) |",
        "|---|---|---|---|---|",
    ]
    for a in new:
        for b in reference:
            final = compare(a.seed_final, b.seed_final)
            auc = compare(a.seed_auc, b.seed_auc)
            if not final.testable:
                verdict = f"not tested (a verdict needs >= {st.MIN_SEEDS} seeds each)"
            elif final.better:
                verdict = "better"
            elif final.worse:
                verdict = "worse"
            else:
                verdict = "no difference shown"
            lines.append(
                f"| {a.method} | {b.method} | {final.improvement.text()} | {auc.improvement.text()} | {verdict} |"
            )
    return "\n".join(lines)


def compare_folders(runs: list[Path], against: Path, out: Path) -> Path:
    """Write ``out/compare.md`` (and ``out/compare.png`` with matplotlib) and return the report's path.

    Raises:
        ValueError: a folder is not a results folder, holds no results, or does not share
            the reference's protocol.
    """
    reference = load(against, "reference")
    labels = [p.name or str(p) for p in runs]
    if len(set(labels)) != len(labels):
        labels = [f"run{i + 1}" for i in range(len(runs))]
    others = [load(path, label) for path, label in zip(runs, labels, strict=True)]
    check_same_protocol(reference, others)
    rows, order = _labelled([reference, *others])
    summaries = summarise(rows, order)
    ref_names = {m for m in order if m.startswith("reference/")}
    ref = [s for s in summaries if s.method in ref_names]
    new = [s for s in summaries if s.method not in ref_names]
    out.mkdir(parents=True, exist_ok=True)
    figure = _figure(reference.experiment, rows, order, out)
    budget = reference.config.get("budget", {})
    lines = [
        f"# Compared with {against}: {reference.experiment.name}",
        "",
        f"- protocol: {reference.experiment.name}, budget {reference.config.get('budget_name')} "
        f"({budget.get('epochs')} epochs of {budget.get('train_steps')} training + {budget.get('eval_steps')} "
        f"evaluation steps), evaluation {evaluation_policy(reference.config)}",
        "- folders: "
        + "; ".join(f"`{f.label}` = {f.path} (commit {f.config.get('git_commit')})" for f in [reference, *others]),
        "",
        "## Scores (95% bootstrap CIs over seeds)",
        "",
        summary_table(summaries),
        "",
        "## Each compared method against each reference method",
        "",
        improvement_table(new, ref),
        "",
        f"P(>) is the probability that a seed of the method beats a seed of the reference method, with its "
        f"two-sample bootstrap CI; 'better' / 'worse' follow the suite's rule (CIs do not overlap, or P(>)'s CI "
        f"excludes 0.5; docs/protocol.md). Final score: the mean of each seed's last {st.LAST_EPOCHS} epochs.",
        "",
    ]
    if figure is not None:
        lines += [f"![compare]({figure.name})", ""]
    path = out / "compare.md"
    from baselines.bench.results import write_atomic

    write_atomic(path, "\n".join(lines))
    return path


def _figure(experiment: Experiment, rows: list[dict[str, Any]], order: list[str], out: Path) -> Path | None:
    from baselines.bench.plots import plot_curves

    try:
        return plot_curves(rows, order, out / "compare.png", f"{experiment.name}: compared with the reference")
    except ImportError:  # matplotlib is optional
        return None

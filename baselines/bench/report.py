"""The Markdown report of a results folder: settings, machine, versions, scores, figures, claims."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from baselines.bench.analysis import MethodSummary, check_claims, experiment_summaries
from baselines.bench.experiments import Experiment


def _number(value: float | None, digits: int = 2) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def _provenance(config: dict[str, Any]) -> str:
    commit = config.get("git_commit")
    if commit is None:
        return "not a git checkout"
    if str(commit).endswith("+dirty"):
        return "uncommitted changes" + (", run with --allow-dirty" if config.get("allow_dirty") else "")
    return "clean commit"


def summary_table(summaries: list[MethodSummary]) -> str:
    """A Markdown table of final and area-under-curve scores with their spread over seeds."""
    lines = [
        "| method | seeds | epochs | final score | mean score over epochs | steps / episode | upper bound "
        "| comm prob |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in summaries:
        lines.append(
            f"| {s.method} | {s.seeds} | {s.epochs} | {_number(s.final)} +- {_number(s.final_std)} "
            f"| {_number(s.auc)} +- {_number(s.auc_std)} | {_number(s.steps, 1)} | {_number(s.upper_bound, 1)} "
            f"| {_number(s.comm_prob)} |"
        )
    return "\n".join(lines)


def write_report(experiment: Experiment, rows: list[dict[str, Any]], folder: Path, figure: Path | None) -> Path:
    """Write ``folder/report.md`` and return its path."""
    config = json.loads((folder / "config.json").read_text()) if (folder / "config.json").exists() else {}
    summaries = experiment_summaries(experiment, rows)
    wall = sum(float(r.get("wall_s") or 0.0) for r in rows)
    budget = config.get("budget", {})
    lines = [
        f"# {experiment.name}: {experiment.reproduces}",
        "",
        "## Settings",
        "",
        f"- budget: **{config.get('budget_name', '?')}**: {budget.get('epochs')} epochs of "
        f"{budget.get('train_steps')} training + {budget.get('eval_steps')} evaluation steps; "
        f"seeds {config.get('seeds')}",
        "- methods: " + "; ".join(f"`{m.name}` = {m.learner} {m.kwargs or ''}" for m in experiment.methods),
        f"- device: {config.get('device')}, backend: {config.get('backend')}",
        f"- decisions: {experiment.notes or 'none'}",
        f"- compute: {wall:.0f} s of training + evaluation summed over runs",
        "",
        "## Machine and versions",
        "",
        f"- machine: {json.dumps(config.get('machine', {}))}",
        f"- versions: {json.dumps(config.get('versions', {}))}",
        f"- git commit: {config.get('git_commit')} ({_provenance(config)})",
        "",
        "## Scores",
        "",
        summary_table(summaries),
        "",
    ]
    if figure is not None:
        lines += [f"![{experiment.name}]({figure.relative_to(folder)})", ""]
    lines += ["## The paper's claims", ""]
    for claim, verdict in check_claims(experiment, rows):
        lines.append(f"- *{claim}*: {verdict}")
    lines.append("")
    path = folder / "report.md"
    from baselines.bench.results import write_atomic

    write_atomic(path, "\n".join(lines))
    return path

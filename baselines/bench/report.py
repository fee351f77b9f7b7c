"""The Markdown report of a results folder: settings, machine, versions, scores, figures, claims."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from baselines.bench import statistics as st
from baselines.bench.analysis import MethodSummary, check_claims, experiment_summaries
from baselines.bench.experiments import Experiment
from baselines.bench.results import DONE_FILE, read_run_config
from baselines.bench.statistics import Interval


def _number(value: float | None, digits: int = 2) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def _provenance(config: dict[str, Any]) -> str:
    commit = config.get("git_commit")
    if commit is None:
        return "not a git checkout"
    if str(commit).endswith("+dirty"):
        return "uncommitted changes" + (", run with --allow-dirty" if config.get("allow_dirty") else "")
    return "clean commit"


def run_commits(folder: Path) -> str:
    """Which commits made the folder's runs, from each run's ``run.json`` (one segment per process).

    For example ``"5a7dec8 (4 runs); 2be2149 then 5a7dec8 (1 run)"`` (a run resumed at
    another commit). Runs made
    before ``run.json`` existed are counted as unrecorded: their commit is the one of the
    ``config.json`` written when they ran, which a later run may have replaced.

    Raises:
        ValueError: a ``run.json`` is unreadable.
    """
    return _runs_by(folder, lambda segment: str(segment.get("git_commit"))[:7], name_runs=False)


def run_machines(folder: Path) -> str:
    """Which machines (CPU model, cores) made the folder's runs, from each run's ``run.json``.

    torch's float kernels differ between CPU models, so runs from two machines are samples
    of one protocol, not copies: with more than one machine each group names its runs, e.g.
    ``"AMD EPYC, 2 cores (17 runs: ...); Intel Xeon, 2 cores (3 runs: flat/seed_4, ...)"``.

    Raises:
        ValueError: a ``run.json`` is unreadable.
    """
    return _runs_by(folder, _machine_of, name_runs=True)


def _machine_of(segment: dict[str, Any]) -> str:
    machine = segment.get("machine") or {}
    return f"{machine.get('cpu', 'unknown CPU')}, {machine.get('cores', '?')} cores"


def _runs_by(folder: Path, describe: Callable[[dict[str, Any]], str], name_runs: bool) -> str:
    """The finished runs of ``folder`` grouped by ``describe(segment)`` of their segments ("A then B")."""
    made: dict[str, list[str]] = {}
    unrecorded = 0
    for run in sorted((folder / "runs").glob("*/seed_*")):
        if not (run / DONE_FILE).exists():
            continue
        record = read_run_config(run)
        if record is None or not record["segments"]:
            unrecorded += 1
            continue
        key = " then ".join(dict.fromkeys(describe(segment) for segment in record["segments"]))
        made.setdefault(key, []).append(f"{run.parent.name}/{run.name}")
    named = name_runs and len(made) + bool(unrecorded) > 1
    parts = [
        f"{key} ({len(runs)} run{'s' if len(runs) != 1 else ''}" + (f": {', '.join(runs)})" if named else ")")
        for key, runs in made.items()
    ]
    if unrecorded:
        parts.append(f"{unrecorded} run{'s' if unrecorded != 1 else ''} from before per-run records (see config.json)")
    return "; ".join(parts) or "no finished run"


def _interval(value: Interval | None, digits: int = 2) -> str:
    return "-" if value is None else value.text(digits)


def summary_table(summaries: list[MethodSummary]) -> str:
    """A Markdown table: per method, final (mean and IQM), mean over epochs, steps, bound, comm, with 95% CIs."""
    lines = [
        "| method | seeds | epochs | final score (mean) | final score (IQM) | mean score over epochs "
        "| steps / episode | upper bound | comm prob |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summaries:
        lines.append(
            f"| {s.method} | {s.seeds} | {s.epochs} | {s.final.text()} | {s.final_iqm.text()} | {s.auc.text()} "
            f"| {s.steps.text(1)} | {_interval(s.upper_bound, 1)} | {_interval(s.comm_prob)} |"
        )
    return "\n".join(lines)


def evaluation_policy(config: dict[str, Any]) -> str:
    """How the folder's methods were evaluated, from its config.json."""
    evaluation = config.get("evaluation")
    if evaluation is None:
        return (
            "not recorded (results older than the one-protocol change: the tabular and linear learners greedy, "
            "the DQNs epsilon 0.05)"
        )
    epsilon = float(evaluation["epsilon"])
    overrides = {
        m["name"]: m["kwargs"]["eval_epsilon"]
        for m in config.get("methods", [])
        if "eval_epsilon" in m.get("kwargs", {})
    }
    text = "greedy (epsilon 0)" if epsilon == 0.0 else f"epsilon-greedy, epsilon {epsilon:g}"
    text += " for every method" if not overrides else f", except {overrides}"
    return text


STATISTICS_NOTE = (
    f"Final score: each seed's mean over its last {st.LAST_EPOCHS} epochs (the last half of runs shorter "
    f"than {2 * st.LAST_EPOCHS} epochs); mean score over epochs: each seed's "
    f"mean over all epochs (area under the curve per epoch). Mean and interquartile mean (IQM) over seeds with "
    f"{st.CONFIDENCE:.0%} percentile bootstrap CIs ({st.N_RESAMPLES} resamples of the seeds); no CI below "
    f"{st.MIN_SEEDS} seeds. P(>) is the probability that a seed of the first method beats a seed of the second, "
    "with a two-sample bootstrap CI (`baselines/bench/statistics.py`, `docs/protocol.md`)."
)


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
        f"- evaluation policy: {evaluation_policy(config)}",
        *(
            [
                "- plugins: "
                + "; ".join(
                    f"`{name}` = `{p.get('import')}` ({p.get('package') or 'no installed package'} "
                    f"{p.get('version') or ''})".replace(" )", ")")
                    for name, p in config["plugins"].items()
                )
            ]
            if config.get("plugins")
            else []
        ),
        f"- device: {config.get('device')}, backend: {config.get('backend')}",
        f"- decisions: {experiment.notes or 'none'}",
        f"- compute: {wall:.0f} s of training + evaluation summed over runs",
        "",
        "## Machine and versions",
        "",
        f"- machine: {json.dumps(config.get('machine', {}))}",
        f"- versions: {json.dumps(config.get('versions', {}))}",
        f"- git commit: {config.get('git_commit')} ({_provenance(config)}), the latest run command's",
        f"- runs made at: {run_commits(folder)}",
        f"- runs made on: {run_machines(folder)}",
        "",
        "## Scores",
        "",
        summary_table(summaries),
        "",
        STATISTICS_NOTE,
        "",
    ]
    if figure is not None:
        lines += [f"![{experiment.name}]({figure.relative_to(folder)})", ""]
    lines += ["## The paper's claims", ""]
    for verdict in check_claims(experiment, rows):
        lines.append(f"- *{verdict.claim}*: **{verdict.outcome}**: {verdict.evidence}. Rule: {verdict.rule}.")
    lines.append("")
    path = folder / "report.md"
    from baselines.bench.results import write_atomic

    write_atomic(path, "\n".join(lines))
    return path


def read_folder(folder: Path) -> tuple[Experiment, dict[str, Any], list[dict[str, Any]]]:
    """The experiment, config.json and rows of a results folder.

    Raises:
        ValueError: the folder has no readable config.json, or names an unknown experiment.
    """
    from baselines.bench.experiments import experiment_from_config
    from baselines.bench.results import read_csv

    path = folder / "config.json"
    try:
        config = json.loads(path.read_text())
        experiment = experiment_from_config(config)
    except (OSError, json.JSONDecodeError, KeyError, TypeError, AttributeError) as error:
        raise ValueError(f"{folder}: not a soc-bench results folder ({type(error).__name__}: {error})") from None
    return experiment, config, read_csv(folder / "results.csv")


def _seeds_present(config: dict[str, Any], rows: list[dict[str, Any]]) -> str:
    """The seeds a folder holds: "5 seeds", or "3-4 of 5 seeds" while some are still to run."""
    planned = len(config.get("seeds", []))
    per_method: dict[str, set[Any]] = {}
    for row in rows:
        per_method.setdefault(str(row["method"]), set()).add(row["seed"])
    counts = sorted({len(seeds) for seeds in per_method.values()}) or [0]
    if counts == [planned]:
        return f"{planned} seeds"
    have = str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    return f"{have} of {planned} seeds"


TABLE_BUDGETS = ("smoke", "quick", "long", "paper")
"""The budget columns of :func:`results_table`, in this order; ``paper`` is always shown."""


def _protocol_note(config: dict[str, Any]) -> str:
    """A note for a folder made before the evaluation policy was recorded (docs/protocol.md section 10)."""
    return "" if config.get("evaluation") is not None else "; old protocol"


def results_table(folders: list[Path], link_root: Path | None = None) -> str:
    """A Markdown table with one row per claim of each experiment and one column per budget.

    Each cell holds the verdict of the claim on that budget's folder, a link to its report
    (epochs and seeds in the link text, "old protocol" for folders made before the current
    protocol, ``docs/protocol.md`` section 10) and the evidence; a budget with no folder
    reads "not run yet". The verdicts are built by the same checks as the reports
    (:func:`baselines.bench.analysis.check_claims`), so a README table made with it
    carries no hand-copied number. Experiments appear in the order of their first folder.
    Links are relative to ``link_root`` (default: the current folder).

    Raises:
        ValueError: a folder is not a results folder, or two folders hold the same
            experiment at the same budget.
    """
    cells: dict[str, dict[str, dict[str, str]]] = {}  # experiment -> claim -> budget -> cell
    where: dict[tuple[str, str], Path] = {}
    budgets = {"paper"}
    for folder in folders:
        experiment, config, rows = read_folder(folder)
        budget_name = str(config.get("budget_name", "?"))
        if (experiment.name, budget_name) in where:
            raise ValueError(
                f"two folders hold {experiment.name} at the {budget_name} budget: "
                f"{where[experiment.name, budget_name]} and {folder}"
            )
        where[experiment.name, budget_name] = folder
        budgets.add(budget_name)
        link = folder / "report.md"
        if link_root is not None:
            link = link.relative_to(link_root) if link.is_relative_to(link_root) else link
        epochs = config.get("budget", {}).get("epochs")
        label = f"{epochs} epochs, {_seeds_present(config, rows)}{_protocol_note(config)}"
        claims = cells.setdefault(experiment.name, {})
        for verdict in check_claims(experiment, rows):
            evidence = verdict.evidence.replace("|", "/")
            cell = f"**{verdict.outcome}** ([{label}]({link.as_posix()})): {evidence}"
            claims.setdefault(verdict.claim, {})[budget_name] = cell
    columns = [b for b in TABLE_BUDGETS if b in budgets] + sorted(budgets - set(TABLE_BUDGETS))
    lines = [
        "| experiment | claim | " + " | ".join(f"{b} budget" for b in columns) + " |",
        "|---|---|" + "---|" * len(columns),
    ]
    for name, claims in cells.items():
        for claim, by_budget in claims.items():
            row = [by_budget.get(b, "not run yet") for b in columns]
            lines.append(f"| {name} | {claim} | " + " | ".join(row) + " |")
    return "\n".join(lines)


TABLE_BEGIN = "<!-- soc-bench table begin:"
TABLE_END = "<!-- soc-bench table end -->"


def table_region(text: str) -> tuple[int, int, list[str]]:
    """Where the generated table sits in ``text`` and the folders its begin marker names.

    The region is ``<!-- soc-bench table begin: FOLDER ... -->`` ... ``<!-- soc-bench table end -->``.

    Raises:
        ValueError: no such region.
    """
    start = text.find(TABLE_BEGIN)
    end = text.find(TABLE_END, start)
    if start < 0 or end < 0:
        raise ValueError(f"no '{TABLE_BEGIN} ... -->' ... '{TABLE_END}' region")
    marker_end = text.index("-->", start)
    folders = text[start + len(TABLE_BEGIN) : marker_end].split()
    return marker_end + len("-->"), end, folders


def update_table(path: Path) -> str:
    """Rebuild the table region of Markdown file ``path`` from the folders its marker names; return the table."""
    text = path.read_text()
    body_start, body_end, folders = table_region(text)
    root = path.parent
    table = results_table([root / f for f in folders], link_root=root)
    from baselines.bench.results import write_atomic

    write_atomic(path, text[:body_start] + "\n" + table + "\n" + text[body_end:])
    return table

"""Does a speed-up change learning? Our Catch 24 DQNs before and after it, over several seeds.

The "DQN at the CPU floor" issue lets a speed-up change float bits (acting through numpy,
denormals flushed to zero) only if the learning curves over >= 5 seeds agree with the old
code's within seed noise. This script runs the same protocol on two code versions and
compares them:

- ``run``: ``flat_dqn`` and ``soc_dqn`` on Catch 24 for ``--seeds`` seeds, ``--epochs``
  epochs of 1000 training steps then 1000 greedy evaluation steps (the paper budget's
  epoch), one torch and one BLAS thread per process, ``--jobs`` processes; writes
  ``<learner>_seed<k>.csv`` and ``code.json`` (the commit of the code that ran) into
  ``--out``. It uses only ``build_learner`` and ``run_epochs``, so the *old* code runs it
  too: put that code first on the path (``PYTHONPATH=/path/to/old/clone``).
- ``compare OLD NEW``: per learner and seed, ``auc`` (mean score over the epochs),
  ``final`` (mean over the last 10) and ``takeoff`` (the first epoch with a score above 0;
  the number of epochs where there is none); for each, the two-sided permutation test of
  the difference of the means over seeds (``scipy.stats.permutation_test``, exact: every
  relabelling of 5 + 5 seeds); writes a Markdown report and a figure.

Rule, stated before the runs: the new code agrees with the old if no statistic of either
learner has p < 0.05. (With 5 seeds a side the test detects only differences of the
order of the seed spread: agreement means "not distinguishable at this many seeds".)

    PYTHONPATH=/tmp/old python benchmarks/dqn_agreement.py run --out /tmp/agree/old --jobs 2
    python benchmarks/dqn_agreement.py run --out /tmp/agree/new --jobs 2
    python benchmarks/dqn_agreement.py compare /tmp/agree/old /tmp/agree/new --md docs/results/dqn_fast_act_agreement.md
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

LEARNERS = ("flat_dqn", "soc_dqn")
SIZE = 24
TRAIN_STEPS = 1000
EVAL_STEPS = 1000
FINAL_EPOCHS = 10
STATISTICS = ("auc", "final", "takeoff")


def _run_one(args: tuple[str, int, int, str]) -> str:
    """Train ``learner`` with ``seed`` for ``epochs`` epochs; write its rows to ``out``; return the path."""
    learner_name, seed, epochs, out = args
    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(1)
    threadpool_limits(limits=1, user_api="blas")
    from baselines.bench.registry import build_learner
    from baselines.common.learner import run_epochs

    learner = build_learner(learner_name, {"size": SIZE}, seed)
    rows = [
        {"learner": learner_name, "seed": seed, "epoch": r.epoch, "score": r.score, "wall_s": r.wall_s}
        for r in run_epochs(learner, epochs, TRAIN_STEPS, EVAL_STEPS)
    ]
    path = Path(out) / f"{learner_name}_seed{seed}.csv"
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return str(path)


def run(
    out: Path, seeds: int, epochs: int, jobs: int, learners: tuple[str, ...] = LEARNERS, first_seed: int = 0
) -> None:
    """Every (learner, seed) of the protocol, seeds ``first_seed .. first_seed + seeds - 1``, ``jobs`` at a time.

    ``first_seed``: fresh seeds for a confirmatory comparison (both sides must use the same).
    ``learners``: a subset of :data:`LEARNERS` where a change touches only some (``compare``
    compares the learners both folders hold).
    """
    unknown = sorted(set(learners) - set(LEARNERS))
    if unknown or not learners:
        raise ValueError(f"learners must be some of {LEARNERS}, got {list(learners)}")
    from baselines.bench.machine import git_commit, machine

    out.mkdir(parents=True, exist_ok=True)
    import baselines

    code = {"git_commit": git_commit(), "code": str(Path(baselines.__file__).parent.parent), "machine": machine()}
    record = {**code, "seeds": seeds, "first_seed": first_seed, "epochs": epochs}
    (out / "code.json").write_text(json.dumps(record, indent=2))
    seed_range = range(first_seed, first_seed + seeds)
    tasks = [(learner, seed, epochs, str(out)) for seed in seed_range for learner in learners]
    with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        for path in pool.map(_run_one, tasks):
            print("wrote", path, flush=True)


def run_seconds(folder: Path) -> dict[str, list[float]]:
    """``{learner: [wall seconds of each run]}`` (training + evaluation, from the rows' ``wall_s``)."""
    return {learner: [float(w.sum()) for w in runs.values()] for learner, runs in read_runs(folder, "wall_s").items()}


def read_runs(folder: Path, column: str = "score") -> dict[str, dict[int, np.ndarray]]:
    """``{learner: {seed: column per epoch}}`` from a ``run`` folder; ValueError if it holds none."""
    runs: dict[str, dict[int, np.ndarray]] = {}
    for path in sorted(folder.glob("*_seed*.csv")):
        with open(path, newline="") as handle:
            rows = list(csv.DictReader(handle))
        if not rows:
            raise ValueError(f"{path} holds no rows")
        rows.sort(key=lambda r: int(r["epoch"]))
        runs.setdefault(rows[0]["learner"], {})[int(rows[0]["seed"])] = np.array([float(r[column]) for r in rows])
    if not runs:
        raise ValueError(f"{folder} holds no <learner>_seed<k>.csv runs")
    return runs


def per_seed_statistics(scores: np.ndarray) -> dict[str, float]:
    """``auc``, ``final`` and ``takeoff`` of one learning curve ``scores[epochs]``."""
    above = np.flatnonzero(scores > 0)
    return {
        "auc": float(scores.mean()),
        "final": float(scores[-FINAL_EPOCHS:].mean()),
        "takeoff": float(above[0] if len(above) else len(scores)),
    }


def permutation_p(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided p of the difference of means, all relabellings of the seeds (exact for small samples)."""
    from scipy.stats import permutation_test

    result = permutation_test(
        (a, b),
        lambda x, y, axis: np.mean(x, axis=axis) - np.mean(y, axis=axis),
        permutation_type="independent",
        vectorized=True,
        n_resamples=100_000,
        alternative="two-sided",
        rng=np.random.default_rng(0),
    )
    return float(result.pvalue)


def compare(old: Path, new: Path) -> dict[str, Any]:
    """Per learner and statistic: both sides' per-seed values, means, s.d.s, difference and p."""
    old_runs, new_runs = read_runs(old), read_runs(new)
    out: dict[str, Any] = {}
    for learner in sorted(set(old_runs) & set(new_runs)):
        sides = {}
        for label, runs in (("old", old_runs[learner]), ("new", new_runs[learner])):
            if len(runs) < 2:
                raise ValueError(f"{learner} ({label}): {len(runs)} seed(s); the test needs at least 2 a side")
            lengths = {len(v) for v in runs.values()}
            if len(lengths) != 1:
                raise ValueError(f"{learner} ({label}): runs of different lengths {sorted(lengths)}")
            sides[label] = {seed: per_seed_statistics(scores) for seed, scores in sorted(runs.items())}
        rows = {}
        for stat in STATISTICS:
            a = np.array([s[stat] for s in sides["old"].values()])
            b = np.array([s[stat] for s in sides["new"].values()])
            rows[stat] = {
                "old_mean": float(a.mean()), "old_sd": float(a.std(ddof=1)),
                "new_mean": float(b.mean()), "new_sd": float(b.std(ddof=1)),
                "difference": float(b.mean() - a.mean()), "p": permutation_p(b, a),
            }  # fmt: skip
        curves = {"old": old_runs[learner], "new": new_runs[learner]}
        out[learner] = {"statistics": rows, "per_seed": sides, "curves": curves}
    if not out:
        raise ValueError(f"{old} and {new} share no learner")
    return out


DEFAULT_CHANGE = "the DQN fast paths (numpy acting, denormals flushed)"
"""What the first check compared (``compare --change`` names another)."""


def write_report(
    result: dict[str, Any], old: Path, new: Path, md: Path, note: str = "", change: str = DEFAULT_CHANGE
) -> None:
    """The Markdown report (titled by ``change``), ``note`` its last paragraph, and ``<md>.png`` (mean curves)."""
    old_code = json.loads((old / "code.json").read_text())
    new_code = json.loads((new / "code.json").read_text())
    agree = all(row["p"] >= 0.05 for learner in result.values() for row in learner["statistics"].values())
    first_seed = new_code.get("first_seed", 0)  # folders from before --first-seed: seeds from 0
    lines = [
        f"# Learning before and after {change}: Catch 24",
        "",
        f"Made by `benchmarks/dqn_agreement.py`. Old code: {old_code['git_commit']}; new code: "
        f"{new_code['git_commit']}; machine: {new_code['machine'].get('cpu')}, {new_code['machine'].get('cores')} "
        f"cores. {new_code['epochs']} epochs of {TRAIN_STEPS} training then {EVAL_STEPS} greedy evaluation steps; "
        f"seeds {first_seed}..{first_seed + new_code['seeds'] - 1} on each side (the same seeds: each pair "
        "starts from the same weights and draws, and the two part where an argmax or a flushed value first differs).",
        "",
        "Per seed: `auc` = mean score over the epochs, `final` = mean over the last "
        f"{FINAL_EPOCHS}, `takeoff` = first epoch with a score above 0. p: two-sided permutation test of the "
        "difference of the means over seeds (every relabelling). Rule, stated before the runs: the codes agree "
        "if no p is below 0.05.",
        "",
        f"**Verdict: {'agree' if agree else 'DO NOT agree'}** (smallest p "
        f"{min(r['p'] for x in result.values() for r in x['statistics'].values()):.2f}).",
        "",
        "| learner | statistic | old: mean +- s.d. | new: mean +- s.d. | difference | p |",
        "|---|---|---|---|---|---|",
    ]
    for learner, data in result.items():
        for stat, row in data["statistics"].items():
            lines.append(
                f"| {learner} | {stat} | {row['old_mean']:.3f} +- {row['old_sd']:.3f} | "
                f"{row['new_mean']:.3f} +- {row['new_sd']:.3f} | {row['difference']:+.3f} | {row['p']:.2f} |"
            )
    lines += [
        "",
        "Same seed, same scores: the epochs whose evaluation score is the same on both sides, and the first "
        "that differs (the two codes start from the same weights and random streams, so a run stays on the "
        "old trajectory until an argmax or a flushed value differs).",
        "",
        "| learner | seed | old auc / final / takeoff | new auc / final / takeoff | epochs with equal scores |",
        "|---|---|---|---|---|",
    ]
    for learner, data in result.items():
        for seed, old_stats in data["per_seed"]["old"].items():
            new_stats = data["per_seed"]["new"].get(seed)
            cells = [
                " / ".join(f"{s[k]:.2f}" if k != "takeoff" else f"{s[k]:.0f}" for k in STATISTICS) if s else "-"
                for s in (old_stats, new_stats)
            ]
            lines.append(f"| {learner} | {seed} | {cells[0]} | {cells[1]} | {_equal_epochs(data['curves'], seed)} |")
    old_s, new_s = run_seconds(old), run_seconds(new)
    lines += [
        "",
        "Wall seconds per run (training + evaluation, the rows' `wall_s`), each side run on its own with "
        "`--jobs 2` (not interleaved: a ratio of two runs at different times, read it with care):",
        "",
        "| learner | old: mean [min, max] | new: mean [min, max] | old / new |",
        "|---|---|---|---|",
    ]
    for learner in result:
        a, b = old_s.get(learner, []), new_s.get(learner, [])
        if a and b:
            lines.append(
                f"| {learner} | {np.mean(a):.0f} [{min(a):.0f}, {max(a):.0f}] | {np.mean(b):.0f} "
                f"[{min(b):.0f}, {max(b):.0f}] | {np.mean(a) / np.mean(b):.2f} |"
            )
    figure = md.with_suffix(".png")
    _plot(result, figure)
    lines += ["", f"![curves]({figure.name})", ""]
    if note:
        lines += [note, ""]
    md.write_text("\n".join(lines))


def _equal_epochs(curves: dict[str, dict[int, np.ndarray]], seed: int) -> str:
    """One seed's two curves compared: "all N", or "K of N (first differs at epoch E)"."""
    old, new = curves["old"].get(seed), curves["new"].get(seed)
    if old is None or new is None or len(old) != len(new):
        return "-"
    differ = np.flatnonzero(old != new)
    if not len(differ):
        return f"all {len(old)}"
    return f"{len(old) - len(differ)} of {len(old)} (first differs at epoch {differ[0]})"


def _plot(result: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(result), figsize=(5 * len(result), 3.5), squeeze=False)
    for ax, (learner, data) in zip(axes[0], result.items(), strict=True):
        for label, style in (("old", "--"), ("new", "-")):
            curves = np.stack(list(data["curves"][label].values()))
            epochs = np.arange(curves.shape[1])
            ax.plot(epochs, curves.mean(axis=0), style, label=f"{label} code (mean of {len(curves)})")
            ax.fill_between(epochs, curves.min(axis=0), curves.max(axis=0), alpha=0.15)
        ax.set_title(f"{learner}, Catch {SIZE}")
        ax.set_xlabel("epoch")
        ax.set_ylabel("greedy score")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """``run`` or ``compare``; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run_parser = sub.add_parser("run")
    run_parser.add_argument("--out", type=Path, required=True)
    run_parser.add_argument("--seeds", type=int, default=5)
    run_parser.add_argument("--first-seed", type=int, default=0, help="seeds first .. first + seeds - 1")
    run_parser.add_argument("--epochs", type=int, default=60)
    run_parser.add_argument("--jobs", type=int, default=2)
    run_parser.add_argument("--learners", default=",".join(LEARNERS), help="comma-separated (default: both)")
    compare_parser = sub.add_parser("compare")
    compare_parser.add_argument("old", type=Path)
    compare_parser.add_argument("new", type=Path)
    compare_parser.add_argument("--md", type=Path, required=True)
    compare_parser.add_argument("--note", default="", help="a last paragraph for the report (how the runs were made)")
    compare_parser.add_argument("--change", default=DEFAULT_CHANGE, help="what changed between the codes (the title)")
    args = parser.parse_args(argv)
    if args.command == "run":
        if min(args.seeds, args.epochs, args.jobs) < 1 or args.first_seed < 0:
            parser.error("--seeds, --epochs and --jobs must be >= 1, --first-seed >= 0")
        try:
            learners = tuple(n.strip() for n in args.learners.split(","))
            run(args.out, args.seeds, args.epochs, args.jobs, learners, args.first_seed)
        except ValueError as error:
            parser.error(str(error))
        return 0
    try:
        write_report(compare(args.old, args.new), args.old, args.new, args.md, args.note, args.change)
    except (OSError, ValueError, KeyError) as error:
        parser.exit(2, f"dqn_agreement: {error}\n")
    print(args.md.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

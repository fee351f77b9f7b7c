"""``soc-bench``: list, run, plot and report the paper's experiments.

soc-bench list [--learners]
soc-bench run EXPERIMENT [--budget smoke|quick|paper] [--seeds N] [--out DIR] [--jobs J]
[--device cpu|cuda] [--backend local|ray] [--ray-address ADDR] [--allow-dirty]
[--method NAME=module:Attribute ...] [--method-kwargs NAME=JSON|NAME=@file.json ...] [--only NAME,NAME]
soc-bench plot DIR
soc-bench report DIR
soc-bench table DIR [DIR ...] | soc-bench table --update README.md
soc-bench compare RUN [RUN ...] --against REFERENCE [--out DIR]
soc-bench export RUN --format marl-eval [--out FILE]
soc-bench status DIR [--experiment E --budget B] [--seeds N] [--jobs J] [--rates FILE] [--json]
soc-bench speed [--json] [--quick] [--seconds S] [--only REGEX] [--in-process]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from baselines.bench.analysis import experiment_summaries
from baselines.bench.experiments import (
    EXPERIMENTS,
    parse_method_specs,
    with_methods,
)
from baselines.bench.report import read_folder, results_table, summary_table, update_table, write_report
from baselines.bench.runner import (
    BACKENDS,
    BUDGETS,
    CHECKPOINT_EVERY_S,
    DEVICES,
    RunsFailed,
    get_experiment,
    run_experiment,
)


def _list(args: argparse.Namespace) -> int:
    if args.learners:
        from baselines.bench.registry import available_learners

        for info in available_learners():
            print(f"{info.name:18s} {info.target:55s} {info.origin}")
        print("(any 'module:Attribute' import path works too: soc-bench run EXPERIMENT --method NAME=module:Attribute)")
        return 0
    for experiment in EXPERIMENTS.values():
        print(f"{experiment.name}\n  reproduces: {experiment.reproduces}")
        print(f"  methods: {', '.join(m.name for m in experiment.methods)}")
        if experiment.env is not None:
            print(f"  env: {experiment.env.id} {experiment.env.kwargs or ''}")
        for name, budget in experiment.budgets.items():
            pairs = len(experiment.methods) * budget.seeds
            print(
                f"  {name:>5}: {budget.epochs} epochs x ({budget.train_steps} train + {budget.eval_steps} eval) steps, "
                f"{budget.seeds} seeds -> {pairs} runs, {pairs * budget.env_steps:,} training steps"
            )
    return 0


def _plot(folder: Path) -> Path | None:
    experiment, config, rows = read_folder(folder)
    if not rows:
        print(f"no results in {folder}", file=sys.stderr)
        return None
    from baselines.bench.plots import plot_experiment

    return plot_experiment(experiment, rows, folder / "figures", config.get("budget_name", ""))


def _report(folder: Path, figure: Path | None) -> Path:
    experiment, _, rows = read_folder(folder)
    return write_report(experiment, rows, folder, figure)


def _run(args: argparse.Namespace) -> int:
    experiment = get_experiment(args.experiment)
    added = parse_method_specs(args.method, args.method_kwargs)
    only = None if args.only is None else [name.strip() for name in args.only.split(",") if name.strip()]
    experiment = with_methods(experiment, added, only)
    out = Path(args.out or f"results/{experiment.name}-{args.budget}")
    rows = run_experiment(
        experiment,
        out,
        budget=args.budget,
        seeds=args.seeds,
        jobs=args.jobs,
        device=args.device,
        backend=args.backend,
        ray_address=args.ray_address,
        progress=not args.no_progress,
        allow_dirty=args.allow_dirty,
        checkpoint_every=args.checkpoint_every,
    )
    try:
        figure = _plot(out)
    except ImportError as exc:  # matplotlib is optional
        print(f"(no figure: {exc})", file=sys.stderr)
        figure = None
    report = _report(out, figure)
    print()
    print(summary_table(experiment_summaries(read_folder(out)[0], rows)))
    print(f"\nresults: {out / 'results.csv'}\nreport:  {report}")
    return 0


DEFAULT_RATES = Path("docs/results/budget_time.json")
"""The rates ``status`` uses when ``--rates`` is not given and this file exists (a checkout of the repository)."""


def _status(args: argparse.Namespace) -> int:
    from baselines.bench.status import folder_status, status_json, status_text

    experiment = None if args.experiment is None else get_experiment(args.experiment)
    rates = args.rates if args.rates is not None else (DEFAULT_RATES if DEFAULT_RATES.exists() else None)
    status = folder_status(args.folder, experiment, args.budget, args.seeds, rates)
    print(json.dumps(status_json(status, args.jobs), indent=2) if args.json else status_text(status, args.jobs))
    return 0


def _folders_output(args: argparse.Namespace, parser: argparse.ArgumentParser) -> object:
    """What ``compare``, ``export`` or ``table`` prints (each reads results folders)."""
    if args.command == "compare":
        from baselines.bench.compare import compare_folders

        return compare_folders(args.runs, args.against, args.out or args.runs[0] / "compare")
    if args.command == "export":
        from baselines.bench.export import export

        return export(args.folder, args.out or args.folder / "marl_eval.json", args.format)
    if args.update is not None:
        return update_table(args.update)
    if not args.folders:
        parser.error("table needs results folders or --update FILE")
    return results_table(args.folders)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``soc-bench`` console script; returns the exit status.

    A reader that stops early (``soc-bench list | head``) closes stdout under us: that
    ends the command quietly with status 1 instead of a ``BrokenPipeError`` traceback.
    """
    try:
        status = _main(argv)
        sys.stdout.flush()  # a closed pipe shows here, inside the handler, not at interpreter exit
        return status
    except BrokenPipeError:
        # the Python documentation's recipe (signal module, "Note on SIGPIPE"): point stdout at
        # devnull, so that the flush at interpreter exit has nowhere to fail, and exit non-zero
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1


def _main(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(prog="soc-bench", description="Reproduce the experiments of the SoC paper.")
    commands = parser.add_subparsers(dest="command", required=True)
    listing = commands.add_parser("list", help="the experiments and their cost per budget")
    listing.add_argument("--learners", action="store_true", help="every learner name soc-bench can see, and its origin")
    run = commands.add_parser("run", help="run an experiment (resumes an existing --out folder)")
    run.add_argument("experiment", choices=sorted(EXPERIMENTS))
    run.add_argument("--budget", choices=BUDGETS, default="quick")
    run.add_argument("--seeds", type=int, default=None, help="number of seeds (default: the budget's)")
    run.add_argument("--out", default=None, help="results folder (default: results/EXPERIMENT-BUDGET)")
    run.add_argument("--jobs", type=int, default=1, help="(method, seed) pairs run in parallel processes")
    run.add_argument("--device", choices=DEVICES, default="cpu")
    run.add_argument("--backend", choices=BACKENDS, default="local")
    run.add_argument("--ray-address", default=None, help="ray.init(address=...) for --backend ray")
    run.add_argument("--no-progress", action="store_true", help="no progress bars")
    run.add_argument(
        "--checkpoint-every",
        type=float,
        default=CHECKPOINT_EVERY_S,
        metavar="SECONDS",
        help=f"least seconds between a run's checkpoints (default {CHECKPOINT_EVERY_S:g}; 0: after every epoch); "
        "a killed run loses at most this much work",
    )
    run.add_argument(
        "--allow-dirty", action="store_true", help="run the long or paper budget from an uncommitted checkout"
    )
    run.add_argument(
        "--method",
        action="append",
        default=[],
        metavar="NAME=LEARNER",
        help="add a method: NAME=module:Attribute (a Learner class or factory) or NAME=registered_learner; repeatable",
    )
    run.add_argument(
        "--method-kwargs",
        action="append",
        default=[],
        metavar="NAME=JSON",
        help="keyword arguments of an added method, as a JSON object or @file.json; repeatable",
    )
    run.add_argument("--only", default=None, metavar="NAME,NAME", help="run only these methods (built-in or added)")
    for name in ("plot", "report"):
        sub = commands.add_parser(name, help=f"{name} a results folder")
        sub.add_argument("folder", type=Path)
    comparing = commands.add_parser("compare", help="results folders beside a reference folder, with CIs")
    comparing.add_argument("runs", type=Path, nargs="+", help="results folders to compare")
    comparing.add_argument("--against", type=Path, required=True, help="the reference results folder")
    comparing.add_argument("--out", type=Path, default=None, help="where compare.md goes (default: RUN/compare)")
    exporting = commands.add_parser("export", help="a results folder as marl-eval JSON (BenchMARL, Mava)")
    exporting.add_argument("folder", type=Path)
    exporting.add_argument("--format", choices=("marl-eval",), default="marl-eval")
    exporting.add_argument("--out", type=Path, default=None, help="the JSON file (default: FOLDER/marl_eval.json)")
    table = commands.add_parser("table", help="a Markdown table of every claim's verdict in results folders")
    table.add_argument("folders", type=Path, nargs="*", help="results folders")
    table.add_argument(
        "--update", type=Path, default=None, help="rewrite the table region of this Markdown file (e.g. README.md)"
    )
    status = commands.add_parser("status", help="which (method, seed) pairs of a results folder are done; time left")
    status.add_argument("folder", type=Path)
    status.add_argument("--experiment", choices=sorted(EXPERIMENTS), default=None, help="for a folder not started yet")
    status.add_argument("--budget", choices=BUDGETS, default=None, help="for a folder not started yet")
    status.add_argument("--seeds", type=int, default=None, help="seeds (default: the folder's, else the budget's)")
    status.add_argument("--jobs", type=int, default=2, help="parallel runs the wall-time estimate assumes (default 2)")
    status.add_argument(
        "--rates",
        type=Path,
        default=None,
        help=f"benchmarks/budget_time.py's JSON, for methods with no rows yet (default: {DEFAULT_RATES} if present)",
    )
    status.add_argument("--json", action="store_true", help="plain data instead of a table")
    from baselines.bench import speed

    speed.add_arguments(commands.add_parser("speed", help="steps/s of our envs and learners against references"))
    args = parser.parse_args(argv)
    if args.command == "speed":
        try:
            return speed.main_speed(args)
        except ValueError as exc:
            print(f"soc-bench: error: {exc}", file=sys.stderr)
            return 2
    if args.command == "list":
        return _list(args)
    if args.command == "run":
        if args.seeds is not None and args.seeds < 1:
            parser.error("--seeds must be >= 1")
        if args.jobs < 1:
            parser.error("--jobs must be >= 1")
        try:
            return _run(args)
        except (ValueError, TypeError) as exc:  # bad input found past argparse, before any run started
            print(f"soc-bench: error: {exc}", file=sys.stderr)
            return 2
        except RunsFailed as exc:  # some runs raised; the others finished and their results are written
            print(f"soc-bench: {exc}", file=sys.stderr)
            return 1
    if args.command == "status":
        if args.jobs < 1 or (args.seeds is not None and args.seeds < 1):
            parser.error("--jobs and --seeds must be >= 1")
        try:
            return _status(args)
        except ValueError as exc:
            print(f"soc-bench: error: {exc}", file=sys.stderr)
            return 2
    if args.command in ("compare", "export", "table"):
        try:
            print(_folders_output(args, parser))
            return 0
        except (ValueError, OSError) as exc:
            print(f"soc-bench: error: {exc}", file=sys.stderr)
            return 2
    try:
        if args.command == "plot":
            figure = _plot(args.folder)
            print(figure if figure else "no figure")
            return 0 if figure else 1
        figure = args.folder / "figures" / f"{read_folder(args.folder)[0].name}.png"
        print(_report(args.folder, figure if figure.exists() else None))
        return 0
    except ValueError as exc:  # not a results folder, or an unreadable config.json
        print(f"soc-bench: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

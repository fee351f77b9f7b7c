"""Run an experiment: every (method, seed) pair, resumable, in parallel or on Ray.

Layout of an output folder::

    DIR/config.json                   resolved configuration, versions, git commit, machine
    DIR/results.csv                   every row of every run (merged at each checkpoint and at the end)
    DIR/runs/<method>/seed_<k>/rows.csv           that run's rows
    DIR/runs/<method>/seed_<k>/checkpoint_<n>.ckpt the learner after n epochs (the last two saved)
    DIR/runs/<method>/seed_<k>/run.json            where it ran: one segment per process (commit, machine, epochs)
    DIR/runs/<method>/seed_<k>/done                the run finished
    DIR/runs/<method>/seed_<k>/error.txt           the traceback of a run that raised (removed on retry)

After each epoch a run rewrites its ``rows.csv`` (atomically). It saves a checkpoint
``checkpoint_<n>`` (atomically; then deletes all but the last two) after its last epoch and
after any epoch that ends ``checkpoint_every`` seconds or more after its previous checkpoint
(:data:`CHECKPOINT_EVERY_S`, 60 s, by default; 0: after every epoch). Why not after every
epoch: a Catch 84 learner's checkpoint holds its replay buffer, 147 MB, and took 0.3-0.5 s to
write on the 2-core AMD EPYC VM against epochs of about 4 s; the Catch 24 runs of the
paper-budget campaign spent 4-8 % of their time outside their epochs. A run killed at any
moment therefore has, for its ``rows.csv`` of n rows, a checkpoint ``checkpoint_<m>`` with
m <= n: resuming loads the newest such one, drops the rows after it and runs those epochs
again (the same rows: training is deterministic), losing at most ``checkpoint_every``
seconds and the epoch in progress. If that checkpoint is unreadable (truncated, corrupted:
a :class:`~baselines.common.checkpoint.CheckpointError`), the run says so in one line and
resumes from the one before it; with neither, it restarts from epoch 0. Checkpoints load
without running code from the file
(:mod:`baselines.common.checkpoint`), so resuming a folder someone shared is safe. Runs
with a ``done`` marker are skipped.

A run resumed on another machine or at another commit is still one run, so its own
``run.json`` lists a segment per process that ran it: the commit, machine, versions, and
the epochs it ran. ``config.json`` holds the latest invocation's; the report lists every
run's commits. Parallel workers exit when the ``soc-bench`` process that started them dies
(killed, say), instead of running on unseen and racing a resumed run.
"""

from __future__ import annotations

import concurrent.futures
import json
import multiprocessing
import os
import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from baselines.bench import results
from baselines.bench.envs import check_supported
from baselines.bench.experiments import EXPERIMENTS, Budget, Experiment, Method
from baselines.bench.machine import git_commit, machine, versions
from baselines.bench.registry import (
    HARNESS,
    LEARNERS,
    build_learner,
    check_kwargs,
    check_learner,
    distribution_of,
    learner_class,
    takes_device,
)
from baselines.common.checkpoint import CheckpointError
from baselines.common.evaluation import EVAL_EPSILON
from baselines.common.learner import Learner, run_epochs
from baselines.common.threads import use_one_thread

BUDGETS = ("smoke", "quick", "long", "paper")
"""Budget names, shortest first; an experiment declares ``long`` only where its paper budget is out of reach."""
DOCS_BUDGETS = ("long", "paper")
"""Budgets whose results are meant for ``docs/``: they refuse a checkout with uncommitted changes."""
CHECKPOINT_EVERY_S = 60.0
"""Default least seconds between a run's checkpoints (the last epoch's is always saved)."""
BACKENDS = ("local", "ray")
DEVICES = ("cpu", "cuda")


@dataclass(frozen=True)
class Pair:
    """One run: a method of an experiment with one seed at one budget."""

    experiment: str
    method: str
    seed: int
    budget: str
    device: str = "cpu"
    definition: Method | None = None
    """The method itself (for methods added on the command line); None: the experiment's ``method``."""
    checkpoint_every: float = CHECKPOINT_EVERY_S
    """Least seconds between the run's checkpoints (0: one after every epoch); see the module docs."""


def get_experiment(name: str) -> Experiment:
    """The experiment called ``name``; ValueError naming the known ones otherwise."""
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; known: {sorted(EXPERIMENTS)}")
    return EXPERIMENTS[name]


def _method(experiment: Experiment, name: str) -> Method:
    return next(m for m in experiment.methods if m.name == name)


class RunsFailed(RuntimeError):
    """Some (method, seed) runs raised; the others finished. ``failed`` names them ("method/seed_k")."""

    def __init__(self, failed: list[str], out: Path) -> None:
        self.failed = failed
        super().__init__(
            f"{len(failed)} run(s) failed: {', '.join(failed)} (the error of each is in {out}/runs/<method>/"
            f"seed_<k>/{results.ERROR_FILE}; `soc-bench run` again retries them)"
        )


def _resume(folder: Path, learner: str, done: int) -> tuple[Learner | None, int]:
    """The learner of the newest readable checkpoint of at most ``done`` epochs, and its epoch count.

    ``done`` is the number of rows the run has written; (None, 0) when no such checkpoint
    can be loaded.
    """
    label = folder.relative_to(folder.parent.parent)
    for epochs in results.checkpoint_epochs(folder):
        if epochs > done or epochs < 1:  # ahead of the rows (rows.csv replaced by hand): not this run's state
            continue
        try:
            loaded = learner_class(learner).load(results.checkpoint_path(folder, epochs))
        except CheckpointError as error:
            print(f"soc-bench: {error}", file=sys.stderr)
            continue
        if epochs < done:
            print(
                f"soc-bench: {label} resumes from its checkpoint after epoch {epochs} of {done} "
                f"(epochs {epochs + 1}-{done} run again)",
                file=sys.stderr,
            )
        return loaded, epochs
    if done:
        print(f"soc-bench: {label} has no readable checkpoint for its {done} epochs; restarting it", file=sys.stderr)
    return None, 0


def checked_interval(every_s: Any) -> float:
    """``every_s`` as float seconds between checkpoints; ValueError unless a number >= 0."""
    if isinstance(every_s, bool) or not isinstance(every_s, int | float) or not every_s >= 0:
        raise ValueError(f"checkpoint_every must be a number of seconds >= 0, got {every_s!r}")
    return float(every_s)


class CheckpointSchedule:
    """When a run saves a checkpoint.

    After its last epoch, and after any epoch that ends ``every_s`` seconds or more after the
    previous checkpoint (or the schedule's start).

    Args:
        every_s: least seconds between checkpoints (0: after every epoch).
        last_epoch: the run's epoch count at the end (its budget's epochs).
        clock: seconds, monotonic (``time.monotonic``; a test passes its own).

    Raises:
        ValueError: ``every_s`` is negative or not a number.
    """

    def __init__(self, every_s: float, last_epoch: int, clock: Callable[[], float] = time.monotonic) -> None:
        self.every_s, self.last_epoch, self.clock = checked_interval(every_s), int(last_epoch), clock
        self.last = clock()

    def due(self, epochs_done: int) -> bool:
        """Whether to save now, with ``epochs_done`` epochs finished."""
        return epochs_done >= self.last_epoch or self.clock() - self.last >= self.every_s

    def saved(self) -> None:
        """Start the interval to the next checkpoint (call right after saving)."""
        self.last = self.clock()


def _keep_last_checkpoints(folder: Path, keep: int = 2) -> None:
    """Delete all but the ``keep`` newest checkpoints of a run folder."""
    for epochs in results.checkpoint_epochs(folder)[keep:]:
        results.checkpoint_path(folder, epochs).unlink(missing_ok=True)


def run_pair(out: Path, pair: Pair, position: int = 0, progress: bool = True) -> list[dict[str, Any]]:
    """Run (or resume, or skip) one pair; return its rows."""
    experiment = get_experiment(pair.experiment)
    method = pair.definition or _method(experiment, pair.method)
    budget = experiment.budgets[pair.budget]
    folder = results.run_dir(out, pair.method, pair.seed)
    folder.mkdir(parents=True, exist_ok=True)
    rows_path = folder / results.RUN_FILE
    rows = results.read_csv(rows_path)
    if (folder / results.DONE_FILE).exists():
        return rows
    (folder / results.ERROR_FILE).unlink(missing_ok=True)  # a retry: the old error is stale
    if takes_device(method.learner):
        use_one_thread()  # faster than 2 for these small nets on a 2-core machine
    learner, done = _resume(folder, method.learner, len(rows))
    rows = rows[:done]
    segments = open_segment(folder, done)
    if learner is None:
        env = experiment.env_for(method)
        learner = build_learner(method.learner, method.kwargs, pair.seed, pair.device, budget.pretrain_steps, env)
    bar = _progress(f"{pair.experiment}/{pair.method}/seed {pair.seed}", budget, done, position, progress)
    schedule = CheckpointSchedule(pair.checkpoint_every, budget.epochs)
    for record in run_epochs(learner, budget.epochs - done, budget.train_steps, budget.eval_steps, first_epoch=done):
        row = {"experiment": pair.experiment, "method": pair.method, "seed": pair.seed, **record.as_row()}
        row.update(method.params)
        rows.append(row)
        results.write_csv_atomic(rows_path, rows)
        epochs = record.epoch + 1
        if schedule.due(epochs):
            learner.save(results.checkpoint_path(folder, epochs))
            _keep_last_checkpoints(folder)
            results.merge_results(out)
            schedule.saved()
        if bar is not None:
            bar.update(1)
            bar.set_postfix(score=f"{record.score:.3f}")
    if bar is not None:
        bar.close()
    close_segment(folder, segments)
    return rows


def open_segment(folder: Path, first_epoch: int) -> list[dict[str, Any]]:
    """Append this process's segment (commit, machine, versions, first epoch) to the run's record; return all."""
    previous = results.read_run_config(folder)
    # segments of epochs a resume dropped (a corrupted checkpoint) are kept: they still say where those ran
    segments = [] if previous is None else previous["segments"]
    segments.append(
        {
            "first_epoch": first_epoch,
            "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
            "git_commit": git_commit(),
            "machine": machine(),
            "versions": versions(),
        }
    )
    results.write_json_atomic(folder / results.RUN_CONFIG_FILE, {"segments": segments})
    return segments


def close_segment(folder: Path, segments: list[dict[str, Any]]) -> None:
    """Mark the run done: the last segment's finish time in ``run.json``, then the ``done`` marker."""
    now = time.strftime("%Y-%m-%dT%H:%M:%S")
    segments[-1]["finished"] = now
    results.write_json_atomic(folder / results.RUN_CONFIG_FILE, {"segments": segments})
    results.write_atomic(folder / results.DONE_FILE, now + "\n")


def write_folder_config(out: Path, config: dict[str, Any]) -> dict[str, Any]:
    """Merge ``config`` into ``out/config.json`` (see :func:`_merged_config`) under the folder's lock; return it.

    Under the lock because several processes may start runs into one folder at once (harness
    scripts, two ``soc-bench run`` commands): an unlocked read-merge-write could lose a method.
    """
    path = out / "config.json"
    with results.locked(out):
        if path.exists():
            config = _merged_config(path, config)
        results.write_json_atomic(path, config)
    return config


def _progress(label: str, budget: Budget, done: int, position: int, enabled: bool):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # progress bars are a nicety: run without them
        return None
    return tqdm(total=budget.epochs, initial=done, desc=label, position=position, unit="epoch", leave=True)


def _exit_with_parent(parent_pid: int, poll_s: float = 1.0) -> None:
    """Pool-worker initializer: end this worker when the process that started it is gone.

    A pool worker outlives a killed parent (SIGKILL, or SIGTERM, which skips the pool's
    shutdown) and would go on writing a run that a resumed ``soc-bench run`` also writes.
    A worker's parent pid changes when its parent dies (it is re-parented), so a daemon
    thread polls it. The run's files are written atomically, so exiting at any point
    leaves a resumable run.
    """

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        os._exit(1)  # no cleanup: the parent that would collect the result is gone

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _run_pair_job(args: tuple[str, Pair, int, bool]) -> str | None:
    """Run one pair; return None, or its label ("method/seed_k") if it raised (the traceback is in its folder)."""
    out, pair, position, progress = args
    try:
        run_pair(Path(out), pair, position, progress)
    except Exception:  # a learner's bug must not stop the other runs: record it, go on, report at the end
        folder = results.run_dir(Path(out), pair.method, pair.seed)
        folder.mkdir(parents=True, exist_ok=True)
        results.write_atomic(folder / results.ERROR_FILE, traceback.format_exc())
        label = f"{pair.method}/seed_{pair.seed}"
        print(f"soc-bench: run {label} failed: {traceback.format_exc(limit=0).strip()}", file=sys.stderr)
        return label
    return None


def resolved_config(experiment: Experiment, budget: str, seeds: int, device: str, backend: str) -> dict[str, Any]:
    """Everything needed to tell what a folder holds and to rerun it.

    ``plugins`` gives, for each method whose learner is not built in, its import path and
    the installed package (and version) that provides it.
    """
    plugins = {
        m.name: distribution_of(m.learner)
        for m in experiment.methods
        if m.learner not in LEARNERS and m.learner != HARNESS
    }
    return {
        "experiment": experiment.name,
        "reproduces": experiment.reproduces,
        "budget_name": budget,
        "budget": asdict(experiment.budgets[budget]),
        "seeds": list(range(seeds)),
        "device": device,
        "backend": backend,
        "methods": [asdict(m) for m in experiment.methods],
        "env": None if experiment.env is None else asdict(experiment.env),
        "plugins": plugins,
        "notes": experiment.notes,
        "claims": list(experiment.claims),
        "evaluation": {"epsilon": EVAL_EPSILON},
        "versions": versions(),
        "git_commit": git_commit(),
        "machine": machine(),
    }


def run_experiment(
    name: str | Experiment,
    out: Path,
    budget: str = "quick",
    seeds: int | None = None,
    jobs: int = 1,
    device: str = "cpu",
    backend: str = "local",
    ray_address: str | None = None,
    progress: bool = True,
    allow_dirty: bool = False,
    checkpoint_every: float = CHECKPOINT_EVERY_S,
) -> list[dict[str, Any]]:
    """Run every (method, seed) pair of experiment ``name``; return the merged rows.

    ``name`` may be an :class:`Experiment` with methods added or left out
    (:func:`~baselines.bench.experiments.with_methods`). Every method's learner is resolved
    and its keyword arguments checked before any run starts (``ValueError`` /
    ``TypeError``). A run that raises records its traceback in its folder
    (``runs/<method>/seed_<k>/error.txt``) while the other runs go on; at the end
    :class:`RunsFailed` names the failed runs, and running again retries them.

    Results at the ``long`` and ``paper`` budgets (:data:`DOCS_BUDGETS`) are meant for
    ``docs/``: they must come from a clean commit, so a checkout with uncommitted changes
    raises ``ValueError`` unless
    ``allow_dirty`` (recorded in config.json, and said in the report).

    ``checkpoint_every``: least seconds between a run's checkpoints (module docs); a run
    killed loses at most that much work and the epoch in progress.
    """
    experiment = get_experiment(name) if isinstance(name, str) else name
    name = experiment.name
    if not experiment.methods:
        raise ValueError(f"{name}: no method to run")
    for method in experiment.methods:
        check_kwargs(method.learner, method.kwargs)
        if experiment.env is not None and method.learner not in LEARNERS:
            check_supported(check_learner(method.learner), experiment.env, method.name)
    if budget not in BUDGETS:
        raise ValueError(f"budget must be one of {BUDGETS}, got {budget!r}")
    experiment.budget(budget)  # ValueError if this experiment does not declare it
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if device not in DEVICES:
        raise ValueError(f"device must be one of {DEVICES}, got {device!r}")
    seeds = experiment.budgets[budget].seeds if seeds is None else seeds
    if seeds < 1 or jobs < 1:
        raise ValueError(f"seeds and jobs must be >= 1, got seeds={seeds}, jobs={jobs}")
    every = checked_interval(checkpoint_every)  # before anything is written
    out = Path(out)
    config = resolved_config(experiment, budget, seeds, device, backend)
    config["allow_dirty"] = bool(allow_dirty)
    if budget in DOCS_BUDGETS and str(config["git_commit"]).endswith("+dirty") and not allow_dirty:
        raise ValueError(
            f"the checkout has uncommitted changes ({config['git_commit']}): {budget}-budget results must come "
            "from a clean commit; commit first, or pass --allow-dirty (the report will say so)"
        )
    write_folder_config(out, config)
    # seed-major: a campaign stopped part-way has the same seeds for every method
    pairs = [Pair(name, m.name, s, budget, device, m, every) for s in range(seeds) for m in experiment.methods]
    jobs_args = [(str(out), pair, i if jobs > 1 else 0, progress) for i, pair in enumerate(pairs)]
    if backend == "ray":
        failed = _run_on_ray(jobs_args, ray_address)
    elif jobs == 1:
        failed = [_run_pair_job(args) for args in jobs_args]
    else:
        context = multiprocessing.get_context("spawn")  # no forked torch/OpenMP state in the workers
        with concurrent.futures.ProcessPoolExecutor(
            max_workers=jobs, mp_context=context, initializer=_exit_with_parent, initargs=(os.getpid(),)
        ) as pool:
            failed = [future.result() for future in [pool.submit(_run_pair_job, args) for args in jobs_args]]
    rows = results.merge_results(out)
    failed = [label for label in failed if label is not None]
    if failed:
        raise RunsFailed(failed, out)
    return rows


def _plain(value: Any) -> Any:
    return json.loads(json.dumps(value, default=str))


def _merged_config(path: Path, config: dict[str, Any]) -> dict[str, Any]:
    """``config`` for a folder that already holds ``path``, with every method recorded before.

    The experiment and budget must be the same, and a method of the same name the same
    method. New methods are added to the record, so a results folder can grow by ``--method``, and
    ``--only`` keeps what it does not run. Keys of the old record that this code does not write
    (a note added about earlier runs) are kept.

    Raises:
        ValueError: the folder holds another experiment or budget, a method of the same name
            with other settings, or an unreadable config.json.
    """
    try:
        old = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise ValueError(f"{path} is unreadable ({type(error).__name__}: {error}); use another --out") from None
    for key in ("experiment", "budget_name", "budget"):
        if _plain(old.get(key)) != _plain(config[key]):
            raise ValueError(
                f"{path.parent} holds a different run ({key} differs: {old.get(key)!r}); use another --out"
            )
    recorded = {m["name"]: m for m in _plain(old.get("methods") or [])}
    methods = list(recorded.values())
    for method in _plain(config["methods"]):
        if method["name"] not in recorded:
            methods.append(method)
        elif recorded[method["name"]] != method:
            raise ValueError(
                f"{path.parent} holds method {method['name']!r} with other settings ({recorded[method['name']]!r}); "
                "use another --out or another method name"
            )
    seeds = sorted(set(old.get("seeds") or []) | set(config["seeds"]))
    plugins = {**(old.get("plugins") or {}), **config["plugins"]}
    # keys this code does not write (a note added by hand about how earlier runs were made) stay
    kept = {key: value for key, value in old.items() if key not in config}
    return {**kept, **config, "methods": methods, "plugins": plugins, "seeds": seeds}


def _run_on_ray(jobs_args: list[tuple[str, Pair, int, bool]], address: str | None) -> list[str | None]:
    try:
        import ray
    except ImportError as exc:
        raise ImportError("--backend ray needs Ray: pip install 'soc-envs[ray]'") from exc
    ray.init(address=address, ignore_reinit_error=True, include_dashboard=False, log_to_driver=True)
    remote = ray.remote(num_cpus=1)(_run_pair_job)
    return ray.get([remote.remote((out, pair, 0, False)) for out, pair, _, _ in jobs_args])

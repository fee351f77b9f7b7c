"""Results files: per-run CSVs and the merged ``results.csv``, always written atomically.

Every write goes to a temporary file in the same folder, is flushed to disk, then
replaces the target with ``os.replace``: a reader, or a run killed at any moment, sees
the old file or the new one, never a torn one.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from filelock import FileLock

from baselines.common.atomic import atomic_writer

BASE_COLUMNS = (
    "experiment",
    "method",
    "seed",
    "epoch",
    "env_steps",
    "score",
    "steps_per_episode",
    "episodes",
    "wall_s",
)
"""The columns every results.csv starts with; extras (``upper_bound``, ``comm_prob``, swept parameters) follow."""

RUN_FILE = "rows.csv"
DONE_FILE = "done"
ERROR_FILE = "error.txt"
"""A run that raised leaves its traceback here (removed when it is retried)."""
RUN_CONFIG_FILE = "run.json"
"""A run's own provenance: one segment per process that ran it (commit, machine, versions, epochs)."""
LOCK_FILE = ".lock"
"""The lock file of a results folder, ``folder/.lock``."""


def write_atomic(path: Path, text: str) -> None:
    """Replace ``path`` with ``text`` atomically (temp file in the same folder, fsync, rename)."""
    with atomic_writer(path, "w", make_parents=True, newline="") as handle:
        handle.write(text)


def write_json_atomic(path: Path, data: Any) -> None:
    """``data`` as indented JSON, atomically."""
    write_atomic(path, json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")


def columns_for(rows: Iterable[dict[str, Any]]) -> list[str]:
    """The base columns, then every extra key found in ``rows`` (sorted)."""
    extras = sorted({key for row in rows for key in row} - set(BASE_COLUMNS))
    return [*BASE_COLUMNS, *extras]


def write_csv_atomic(path: Path, rows: list[dict[str, Any]]) -> None:
    """Write ``rows`` with :func:`columns_for` columns atomically (empty cells for missing keys)."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns_for(rows), restval="", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({key: _cell(value) for key, value in row.items()})
    write_atomic(path, buffer.getvalue())


def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return value


def read_csv(path: Path) -> list[dict[str, Any]]:
    """Rows of a results CSV, numbers parsed (int where integral columns, else float)."""
    if not path.exists():
        return []
    with open(path, newline="") as handle:
        return [{key: _parse(key, value) for key, value in row.items()} for row in csv.DictReader(handle)]


def _parse(key: str, value: str) -> Any:
    if key in ("experiment", "method"):
        return value
    if value == "":
        return None
    if key in ("seed", "epoch", "env_steps", "episodes"):
        return int(value)
    try:
        return float(value)
    except ValueError:
        return value


@contextmanager
def locked(folder: Path) -> Iterator[None]:
    """An exclusive lock on ``folder`` (parallel runs merging into one results.csv), blocking until it is free.

    ``filelock`` takes an OS lock on ``folder/.lock`` (``flock`` on Unix, ``msvcrt`` on
    Windows, so the module needs no ``fcntl``): the OS drops it when the holder dies, so
    a killed run never leaves the folder locked.
    """
    folder.mkdir(parents=True, exist_ok=True)
    with FileLock(folder / LOCK_FILE):
        yield


def read_run_config(folder: Path) -> dict[str, Any] | None:
    """A run folder's ``run.json`` (None: none, from before it existed); ValueError if unreadable."""
    path = folder / RUN_CONFIG_FILE
    if not path.exists():
        return None
    try:
        config = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise ValueError(
            f"{path} is unreadable ({type(error).__name__}: {error}); delete it to start its record anew"
        ) from None
    if not isinstance(config, dict) or not isinstance(config.get("segments"), list):
        raise ValueError(f"{path} is not a run record (expected an object with a 'segments' list)")
    return config


def checkpoint_path(run: Path, epochs_done: int) -> Path:
    """Where a run folder keeps the learner saved after ``epochs_done`` epochs (the runner keeps the last two)."""
    return run / f"checkpoint_{epochs_done}.ckpt"


def checkpoint_epochs(run: Path) -> list[int]:
    """The epoch counts of the checkpoints in a run folder, newest first (other files are ignored)."""
    epochs = []
    for path in run.glob("checkpoint_*.ckpt"):
        number = path.name[len("checkpoint_") : -len(".ckpt")]
        if number.isdigit():  # not an atomic writer's temporary file, not a stray name
            epochs.append(int(number))
    return sorted(epochs, reverse=True)


def run_dir(out: Path, method: str, seed: int) -> Path:
    """Where the (method, seed) pair keeps its rows and checkpoints."""
    safe = "".join(ch if ch.isalnum() or ch in "._=-" else "_" for ch in method)
    return out / "runs" / safe / f"seed_{seed}"


def merge_results(out: Path) -> list[dict[str, Any]]:
    """Rebuild ``out/results.csv`` from every run's rows (sorted), atomically, under the lock."""
    with locked(out):
        rows = [row for path in sorted((out / "runs").glob(f"*/*/{RUN_FILE}")) for row in read_csv(path)]
        rows.sort(key=lambda r: (r["experiment"], r["method"], r["seed"], r["epoch"]))
        write_csv_atomic(out / "results.csv", rows)
    return rows

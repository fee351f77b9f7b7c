"""soc-bench through its real CLI: every experiment at the smoke budget, results, figures, resume."""

from __future__ import annotations

import csv
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from baselines.bench import results
from baselines.bench.experiments import EXPERIMENTS
from baselines.bench.registry import TORCH_LEARNERS, build_learner
from baselines.bench.results import BASE_COLUMNS

ROOT = Path(__file__).resolve().parents[1]


def bench(*args: str, check: bool = True, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "baselines.bench", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=check,
        timeout=600,
        **kwargs,
    )


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def without_wall_time(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in rows]


def test_list_names_every_experiment_with_its_cost():
    out = bench("list").stdout
    for name in EXPERIMENTS:
        assert name in out
    assert out.count("training steps") == sum(len(e.budgets) for e in EXPERIMENTS.values())  # a line per budget


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
def test_every_experiment_runs_at_smoke_budget(name, tmp_path):
    experiment = EXPERIMENTS[name]
    budget = experiment.budgets["smoke"]
    result = bench("run", name, "--budget", "smoke", "--out", str(tmp_path), "--no-progress")
    assert "report:" in result.stdout and "| method |" in result.stdout
    rows = read_rows(tmp_path / "results.csv")
    header = list(rows[0])
    assert tuple(header[: len(BASE_COLUMNS)]) == BASE_COLUMNS
    assert len(rows) == len(experiment.methods) * budget.seeds * budget.epochs
    assert {r["method"] for r in rows} == {m.name for m in experiment.methods}
    for row in rows:
        assert row["experiment"] == name
        assert int(row["env_steps"]) == (int(row["epoch"]) + 1) * budget.train_steps
        assert float(row["wall_s"]) > 0
    if experiment.kind == "pac_boy":
        assert all(float(r["upper_bound"]) > 0 for r in rows if r["episodes"] != "0")
    if experiment.sweep:
        assert experiment.sweep in header
    if name == "catch_comm_penalty":
        assert all(0.0 <= float(r["comm_prob"]) <= 1.0 for r in rows)
    if experiment.kind == "score_steps":  # fruit collection: the shortest tour of the evaluation games
        assert all(float(r["optimal_steps"]) >= 1 for r in rows if r["episodes"] != "0")
    assert (tmp_path / "figures" / f"{name}.png").stat().st_size > 1000
    report = (tmp_path / "report.md").read_text()
    assert "## The paper's claims" in report and "## Machine and versions" in report
    config = (tmp_path / "config.json").read_text()
    assert '"budget_name": "smoke"' in config and "git_commit" in config
    # a second run of a finished folder skips every pair and leaves the results as they were
    bench("run", name, "--budget", "smoke", "--out", str(tmp_path), "--no-progress")
    assert read_rows(tmp_path / "results.csv") == rows


def test_killed_run_resumes_to_the_uninterrupted_result(tmp_path):
    name = "pacboy"
    reference = tmp_path / "reference"
    bench("run", name, "--budget", "smoke", "--out", str(reference), "--no-progress")
    killed = tmp_path / "killed"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "baselines.bench",
            "run",
            name,
            "--budget",
            "smoke",
            "--out",
            str(killed),
            "--no-progress",
        ],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 300
    while time.time() < deadline and not (killed / "results.csv").exists():
        time.sleep(0.01)
    os.kill(process.pid, signal.SIGKILL)  # no chance to clean up
    process.wait()
    partial = read_rows(killed / "results.csv")
    assert 0 < len(partial) < len(read_rows(reference / "results.csv")), "the kill came too late to test resuming"
    bench("run", name, "--budget", "smoke", "--out", str(killed), "--no-progress")
    assert without_wall_time(read_rows(killed / "results.csv")) == without_wall_time(
        read_rows(reference / "results.csv")
    )


def test_parallel_jobs_give_the_sequential_results(tmp_path):
    bench("run", "catch24", "--budget", "smoke", "--out", str(tmp_path / "one"), "--no-progress")
    bench("run", "catch24", "--budget", "smoke", "--out", str(tmp_path / "two"), "--jobs", "2", "--no-progress")
    assert without_wall_time(read_rows(tmp_path / "one" / "results.csv")) == without_wall_time(
        read_rows(tmp_path / "two" / "results.csv")
    )


def test_ray_backend_gives_the_local_results(tmp_path):
    pytest.importorskip("ray")
    bench("run", "pacboy_transfer", "--budget", "smoke", "--out", str(tmp_path / "local"), "--no-progress")
    bench(
        "run",
        "pacboy_transfer",
        "--budget",
        "smoke",
        "--out",
        str(tmp_path / "ray"),
        "--backend",
        "ray",
        "--no-progress",
    )
    assert without_wall_time(read_rows(tmp_path / "local" / "results.csv")) == without_wall_time(
        read_rows(tmp_path / "ray" / "results.csv")
    )


def test_bad_arguments_are_refused(tmp_path):
    result = bench("run", "nope", check=False)
    assert result.returncode != 0 and "invalid choice" in result.stderr
    result = bench("run", "catch24", "--seeds", "0", check=False)
    assert result.returncode != 0 and "--seeds must be >= 1" in result.stderr
    bench("run", "catch24", "--budget", "smoke", "--out", str(tmp_path), "--no-progress")
    result = bench("run", "catch48", "--budget", "smoke", "--out", str(tmp_path), "--no-progress", check=False)
    assert result.returncode != 0 and "holds a different run" in result.stderr


@pytest.mark.parametrize("name", sorted(TORCH_LEARNERS))
def test_every_torch_learner_takes_the_device(name):
    # soc-bench --device passes `device` to exactly these learners: cpu works, a bad one fails loudly
    pytest.importorskip("torch")
    kwargs = {"env": "catch", "size": 24} if name.startswith("dqn_") else {"size": 24}
    assert build_learner(name, kwargs, seed=0, device="cpu").env_steps == 0
    with pytest.raises((RuntimeError, ValueError)):
        build_learner(name, kwargs, seed=0, device="no_such_device")


def test_list_into_a_closed_pipe_exits_quietly():
    # `soc-bench list | head -1`: the reader leaves early; no BrokenPipeError traceback
    command = f"{shlex.quote(sys.executable)} -m baselines.bench list | head -1"
    result = subprocess.run(command, shell=True, cwd=ROOT, capture_output=True, text=True, timeout=120, check=False)
    assert result.stderr == ""
    assert result.stdout.strip() in EXPERIMENTS
    # the same with the reader gone before the first byte is written (deterministic): exit status 1
    process = subprocess.Popen(
        [sys.executable, "-m", "baselines.bench", "list"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    process.stdout.close()
    stderr = process.stderr.read()
    assert process.wait(timeout=120) == 1
    assert stderr == b""


TRY_LOCK = (
    "import sys; from filelock import FileLock, Timeout\n"
    "lock = FileLock(sys.argv[1])\n"
    "try:\n"
    "    lock.acquire(timeout=0)\n"
    "    lock.release()\n"
    "    print('free')\n"
    "except Timeout:\n"
    "    print('busy')\n"
)


def test_results_lock_is_exclusive_across_processes(tmp_path):
    from filelock import FileLock, Timeout

    lock_path = tmp_path / results.LOCK_FILE

    def other_process() -> str:
        return subprocess.run(
            [sys.executable, "-c", TRY_LOCK, str(lock_path)], capture_output=True, text=True, check=True, timeout=60
        ).stdout.strip()

    with results.locked(tmp_path):
        assert lock_path.exists()
        with pytest.raises(Timeout):
            FileLock(lock_path).acquire(timeout=0)
        assert other_process() == "busy"
    assert other_process() == "free"


def test_bench_imports_and_locks_without_fcntl(tmp_path):
    # fcntl does not exist on Windows: the CLI and the results lock must not need it
    code = (
        "import sys; sys.modules['fcntl'] = None\n"
        "from pathlib import Path\n"
        "import baselines.bench.cli\n"
        "from baselines.bench import results\n"
        "with results.locked(Path(sys.argv[1])):\n"
        "    print('locked')\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path)], cwd=ROOT, capture_output=True, text=True, timeout=120, check=False
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "locked"

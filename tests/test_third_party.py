"""The third-party learners (examples/third_party_*.py) run under the harness at the smoke budget, and resume.

Each script is run as a user runs it (a subprocess). The checks: the harness's files come
out (``rows.csv``, ``done``, ``results.csv``, ``config.json``); a rerun of a finished run adds no
epoch; a run killed after its first epoch resumes with the second, every epoch once.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = {"third_party_torchrl_vdn.py": "torchrl_vdn", "third_party_sb3_ppo_shared.py": "sb3_ppo_shared"}
CASES = [(script, experiment) for script in SCRIPTS for experiment in ("catch24", "pacboy")]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def _needs(script: str) -> None:
    if "torchrl" in script and importlib.util.find_spec("torchrl") is None:
        pytest.skip("torchrl is not installed")


def _command(script: str, experiment: str, out: Path) -> list[str]:
    return [
        sys.executable,
        str(ROOT / "examples" / script),
        "--experiment",
        experiment,
        "--budget",
        "smoke",
        "--seed",
        "0",
        "--out",
        str(out),
    ]


def _run(script: str, experiment: str, out: Path) -> str:
    result = subprocess.run(
        _command(script, experiment, out),
        capture_output=True,
        text=True,
        cwd=out.parent,
        env=ENV,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-4000:]
    return result.stdout


def _rows(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize(("script", "experiment"), CASES)
def test_writes_harness_files_and_rerun_adds_nothing(script, experiment, tmp_path):
    _needs(script)
    out, method = tmp_path / "results", SCRIPTS[script]
    assert "results in" in _run(script, experiment, out)
    run = out / "runs" / method / "seed_0"
    assert (run / "done").exists()
    assert [r["epoch"] for r in _rows(run / "rows.csv")] == ["0", "1"]  # the smoke budget: 2 epochs
    assert [(r["method"], r["epoch"]) for r in _rows(out / "results.csv")] == [(method, "0"), (method, "1")]
    config = json.loads((out / "config.json").read_text())
    assert config["experiment"] == experiment and config["evaluation"] == {"epsilon": 0.0}
    assert [m["name"] for m in config["methods"]] == [method]
    first = (run / "rows.csv").read_text()
    assert "epoch   " not in _run(script, experiment, out)  # finished: no epoch runs again
    assert (run / "rows.csv").read_text() == first


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_killed_run_resumes_after_its_stored_epoch(script, tmp_path):
    _needs(script)
    out = tmp_path / "results"
    run = out / "runs" / SCRIPTS[script] / "seed_0"
    process = subprocess.Popen(
        _command(script, "catch24", out),
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        cwd=tmp_path,
        env=ENV,
    )
    try:
        for line in process.stdout:  # the epoch's row and checkpoint are written before its line
            if line.startswith("epoch   0"):
                process.kill()
                break
    finally:
        process.kill()
        process.wait(timeout=60)
    assert [r["epoch"] for r in _rows(run / "rows.csv")] == ["0"]
    assert not (run / "done").exists()
    stdout = _run(script, "catch24", out)
    assert "epoch   0" not in stdout and "epoch   1" in stdout
    assert [r["epoch"] for r in _rows(run / "rows.csv")] == ["0", "1"]
    assert [r["epoch"] for r in _rows(out / "results.csv")] == ["0", "1"]
    assert (run / "done").exists()

"""``soc-bench speed`` through its real CLI: the JSON schema and the table (no timing assertions)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from baselines.bench import speed, speed_refs

ROOT = Path(__file__).resolve().parents[1]
KEYS = {"name", "steps_per_s", "reference", "reference_steps_per_s", "ratio", "peak_mem_mb"}


def bench(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "baselines.bench", "speed", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_quick_json_has_one_object_with_every_case():
    done = bench("--json", "--quick")
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)  # exactly one JSON object on stdout
    assert set(report) == {"machine", "results"}
    machine = report["machine"]
    assert {"cpu", "cores", "python", "load_average", "versions", "skipped"} <= set(machine)
    names = [r["name"] for r in report["results"]] + machine["skipped"]
    assert sorted(names) == sorted(c.name for c in speed.cases())
    for result in report["results"]:
        assert KEYS <= set(result)
        assert isinstance(result["name"], str) and isinstance(result["reference"], str)
        for key in ("steps_per_s", "reference_steps_per_s", "peak_mem_mb"):
            assert isinstance(result[key], float) and result[key] > 0, (result["name"], key)
        assert abs(result["ratio"] - result["steps_per_s"] / result["reference_steps_per_s"]) < 1e-2 * result["ratio"]


def test_isolated_case_and_table():
    done = bench("--only", "^vector_catch24 B=64$", "--seconds", "0.1")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("| case |") and any(line.startswith("| vector_catch24 B=64 |") for line in lines)
    done = bench("--json", "--only", "^vector_catch24 B=64$", "--seconds", "0.1")
    report = json.loads(done.stdout)
    assert report["machine"]["isolated"] and [r["name"] for r in report["results"]] == ["vector_catch24 B=64"]


def test_bad_seconds_is_an_error():
    done = bench("--seconds", "0")
    assert done.returncode == 2 and "seconds" in done.stderr


def test_references_play_the_games():
    env = speed_refs.MiniCatchParallel(size=24)
    obs, _ = env.reset(seed=0)
    assert obs["high_0"].shape == (1, 24, 24) and obs["low_0"].shape == (15 * 15 + 3,)
    for _ in range(23):
        assert env.agents
        obs, rewards, *_ = env.step({"high_0": 1, "low_0": 1})
    assert not env.agents and rewards["high_0"] in (-1.0, 1.0)
    pac = speed_refs.MiniPacBoyParallel(max_steps=50)
    pac.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        if not pac.agents:
            break
        pac.step({a: int(rng.integers(4)) for a in pac.agents})
    assert not pac.agents
    assert speed_refs.numpy_catch_steps(8, 24, 30) == 240
    assert speed_refs.numpy_pac_boy_steps(8, 30) == 240
    assert speed_refs.write_bandwidth(4096, 0.001) > 0

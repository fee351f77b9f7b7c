"""soc-bench export --format marl-eval: the JSON tree marl-eval's loaders read."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from baselines.bench import results
from baselines.bench.cli import main

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


@pytest.mark.parametrize("folder", ["catch_comm_penalty-quick", "pacboy-quick", "catch24-paper"])
def test_the_tree_follows_marl_evals_schema(folder, tmp_path):
    out = tmp_path / "m.json"
    assert main(["export", str(RESULTS / folder), "--out", str(out)]) == 0
    tree = json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))
    (environment,) = tree
    (task,) = tree[environment].values()
    rows = results.read_csv(RESULTS / folder / "results.csv")
    assert set(task) == {r["method"].replace(",", "+") for r in rows}
    metrics = None
    for runs in task.values():
        for run_name, run in runs.items():
            assert run_name.startswith("seed_")
            steps = {k: v for k, v in run.items() if k.startswith("step_")}
            assert set(run) == set(steps) | {"absolute_metrics"}
            for step in steps.values():
                assert isinstance(step["step_count"], int)
                names = set(step) - {"step_count"}
                metrics = names if metrics is None else metrics
                assert names == metrics  # the same metrics everywhere, as marl-eval requires
                assert all(isinstance(step[m], list) and len(step[m]) == 1 for m in names)
            assert set(run["absolute_metrics"]) == metrics
    assert "episode_return" in metrics
    # values are results.csv's
    first = next(r for r in rows if r["epoch"] == 0)
    step = task[first["method"].replace(",", "+")][f"seed_{first['seed']}"]["step_0"]
    assert step["step_count"] == first["env_steps"]
    assert (
        step["episode_return"][0] is None if math.isnan(first["score"]) else step["episode_return"][0] == first["score"]
    )


def test_export_refuses_what_it_cannot_export(tmp_path, capsys):
    assert main(["export", str(tmp_path)]) == 2
    assert "not a soc-bench results folder" in capsys.readouterr().err


def test_marl_evals_own_checks_accept_the_export(tmp_path):
    """Runs where marl-eval is importable (its PyPI release pins pandas 1.4.4, so not in the main env)."""
    diagnose = pytest.importorskip("marl_eval.utils.diagnose_data_errors")
    out = tmp_path / "m.json"
    assert main(["export", str(RESULTS / "pacboy-quick"), "--out", str(out)]) == 0
    checks = diagnose.DiagnoseData(json.loads(out.read_text())).check_data()
    assert all(all(v.values()) for v in checks.values())

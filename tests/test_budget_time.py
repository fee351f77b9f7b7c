"""benchmarks/budget_time.py: rates measured, budgets multiplied out, table and JSON written."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from scripts import load_script

from baselines.bench.experiments import EXPERIMENTS

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "budget_time.py"


def _module():
    return load_script(SCRIPT, "budget_time")


def test_estimate_multiplies_the_budget_out():
    budget_time = _module()
    experiment = EXPERIMENTS["catch24"]
    rates = {m.name: {"train_steps_per_s": 1000.0, "eval_steps_per_s": 2000.0} for m in experiment.methods}
    out = budget_time.estimate(experiment, rates, jobs=2)
    paper = experiment.budgets["paper"]
    per_seed = paper.epochs * (paper.train_steps / 1000.0 + paper.eval_steps / 2000.0)
    assert out["paper_cpu_s"] == pytest.approx(per_seed * paper.seeds * len(experiment.methods))
    assert out["paper_wall_s"] == pytest.approx(out["paper_cpu_s"] / 2)
    smoke = experiment.budgets["smoke"]  # 1 seed x 2 methods: 2 runs, so 2 jobs still halve it
    assert out["smoke_wall_s"] == pytest.approx(out["smoke_cpu_s"] / min(2, smoke.seeds * len(experiment.methods)))


def test_pretraining_is_counted_for_the_transfer_experiment():
    budget_time = _module()
    experiment = EXPERIMENTS["pacboy_transfer"]
    rates = {m.name: {"train_steps_per_s": 1000.0, "eval_steps_per_s": 1000.0} for m in experiment.methods}
    quick = experiment.budgets["quick"]
    pretrained = sum("pretrain" in m.kwargs for m in experiment.methods)
    plain = quick.epochs * (quick.train_steps + quick.eval_steps) / 1000.0 * quick.seeds * len(experiment.methods)
    extra = quick.pretrain_steps / 1000.0 * quick.seeds * pretrained
    assert pretrained == 3
    assert budget_time.estimate(experiment, rates, jobs=1)["quick_cpu_s"] == pytest.approx(plain + extra)


def test_main_measures_and_writes_table_and_json(tmp_path, capsys):
    budget_time = _module()
    out = tmp_path / "times.json"
    assert budget_time.main(["--only", "^fruit1$", "--train", "50", "--eval", "50", "--json", str(out)]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].startswith("| experiment |") and table[2].startswith("| fruit1 |")
    report = json.loads(out.read_text())
    (row,) = report["results"]
    assert set(row["rates"]) == {m.name for m in EXPERIMENTS["fruit1"].methods}
    assert all(r["train_steps_per_s"] > 0 and r["eval_steps_per_s"] > 0 for r in row["rates"].values())
    assert 0 < row["smoke_wall_s"] < row["quick_wall_s"] < row["paper_wall_s"]


def test_bad_arguments_are_refused():
    budget_time = _module()
    with pytest.raises(SystemExit):
        budget_time.main(["--train", "0"])
    with pytest.raises(SystemExit):
        budget_time.main(["--only", "no_such_experiment"])


def test_merge_keeps_the_rows_not_measured_now_and_each_row_names_its_machine(tmp_path, capsys):
    budget_time = _module()
    out = tmp_path / "times.json"
    earlier = {"machine": {"cpu": "Old CPU"}, "jobs": 2, "results": [
        {"experiment": "fruit5", "rates": {}, "paper_cpu_s": 1.0},
        {"experiment": "fruit1", "rates": {}, "paper_cpu_s": 2.0},
        {"experiment": "no_longer_an_experiment", "rates": {}},
    ]}  # fmt: skip
    out.write_text(json.dumps(earlier))
    args = ["--only", "^fruit1$", "--train", "50", "--eval", "50", "--json", str(out), "--merge"]
    assert budget_time.main(args) == 0
    rows = {row["experiment"]: row for row in json.loads(out.read_text())["results"]}
    assert set(rows) == {"fruit1", "fruit5"}  # in EXPERIMENTS order; a dropped experiment's row goes
    assert rows["fruit5"] == {"machine": {"cpu": "Old CPU"}, **earlier["results"][0]}
    assert rows["fruit1"]["paper_cpu_s"] != 2.0 and rows["fruit1"]["machine"]["cores"] >= 1


def test_merge_refuses_a_file_that_is_not_its_own_before_measuring(tmp_path):
    budget_time = _module()
    out = tmp_path / "times.json"
    out.write_text("{not json")
    with pytest.raises(SystemExit, match="not a budget_time --json file"):
        budget_time.main(["--only", "^fruit1$", "--json", str(out), "--merge"])
    assert out.read_text() == "{not json"
    with pytest.raises(SystemExit):
        budget_time.main(["--only", "^fruit1$", "--merge"])  # no --json

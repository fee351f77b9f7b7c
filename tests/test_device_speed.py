"""benchmarks/device_speed.py: each torch learner timed on each device; without CUDA its rows say why."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from scripts import load_script

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "device_speed.py"


def _module():
    return load_script(SCRIPT, "device_speed")


def test_the_defaults_cover_every_torch_learner_of_the_paper():
    device_speed = _module()
    chosen = {(e, m.learner) for e, m in device_speed.torch_methods(device_speed.DEFAULT_EXPERIMENTS)}
    assert chosen == {
        ("catch24", "soc_dqn"), ("catch24", "flat_dqn"), ("catch84", "soc_dqn"), ("catch84", "flat_dqn"),
        ("pacboy", "dqn_clipped"), ("pacboy", "dqn_scaled"),
    }  # fmt: skip


def test_a_run_times_each_device_and_writes_the_table_and_json(tmp_path, capsys):
    device_speed = _module()
    out = tmp_path / "devices.json"
    assert device_speed.main(["--only", "^catch24$", "--train", "20", "--eval", "20", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    rows = {(r["method"], r["device"]): r for r in report["results"]}
    assert set(rows) == {(m, d) for m in ("soc", "flat") for d in ("cpu", "cuda")}
    for method in ("soc", "flat"):
        cpu = rows[method, "cpu"]
        assert cpu["train_steps_per_s"] > 0 and cpu["eval_steps_per_s"] > 0 and cpu["train_ratio_to_cpu"] is None
        cuda = rows[method, "cuda"]
        if torch.cuda.is_available():
            assert cuda["train_ratio_to_cpu"] == pytest.approx(cuda["train_steps_per_s"] / cpu["train_steps_per_s"])
        else:
            assert cuda["skipped"].startswith("CUDA not available")
    text = capsys.readouterr().out
    assert text.startswith("CUDA: ") and "| catch24 | soc | cpu |" in text


def test_bad_arguments_are_refused_before_anything_runs():
    device_speed = _module()
    for argv in (["--devices", "tpu"], ["--devices", "cpu,cpu"], ["--devices", ""], ["--train", "0"],
                 ["--only", "^fruit1$"]):  # fmt: skip
        with pytest.raises(SystemExit):
            device_speed.main(argv)

"""soc-bench compare: same-protocol folders side by side with CIs; a different protocol is refused."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from baselines.bench.cli import main

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def test_a_folder_against_itself_shows_no_difference_and_the_real_ones(tmp_path, capsys):
    run = tmp_path / "fruit1-mine"
    shutil.copytree(RESULTS / "fruit1-quick", run)
    assert main(["compare", str(run), "--against", str(RESULTS / "fruit1-quick"), "--out", str(tmp_path / "c")]) == 0
    report = (tmp_path / "c" / "compare.md").read_text()
    assert "| fruit1-mine/axes | reference/axes | 0.50 [0.50, 0.50]" in report  # identical seeds: a tie
    assert "| fruit1-mine/axes | reference/flat | 1.00 [1.00, 1.00] |" in report and "| better |" in report
    assert "| reference/flat | 3 | 20 |" in report
    assert (tmp_path / "c" / "compare.png").stat().st_size > 1000


def test_another_budget_or_evaluation_policy_is_refused(tmp_path, capsys):
    status = main(["compare", str(RESULTS / "catch24-quick"), "--against", str(RESULTS / "catch24-paper")])
    assert status == 2
    assert "do not share the protocol" in capsys.readouterr().err
    other = tmp_path / "greedy"
    shutil.copytree(RESULTS / "fruit1-quick", other)
    config = json.loads((other / "config.json").read_text())
    config["evaluation"] = {"epsilon": 0.05}  # the reference evaluates greedily
    (other / "config.json").write_text(json.dumps(config))
    assert main(["compare", str(other), "--against", str(RESULTS / "fruit1-quick"), "--out", str(tmp_path / "c")]) == 2
    assert "evaluation" in capsys.readouterr().err
    assert main(["compare", str(tmp_path), "--against", str(RESULTS / "fruit1-quick")]) == 2
    assert "not a soc-bench results folder" in capsys.readouterr().err

"""The README results table says how many seeds each folder holds, not only how many were planned."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from baselines.bench import runner
from baselines.bench.report import _seeds_present, results_table


def _rows(counts: dict[str, int]) -> list[dict[str, object]]:
    return [{"method": m, "seed": s, "epoch": 0} for m, n in counts.items() for s in range(n)]


def test_a_finished_folder_shows_its_seeds():
    assert _seeds_present({"seeds": [0, 1, 2]}, _rows({"soc": 3, "flat": 3})) == "3 seeds"


def test_a_campaign_part_way_shows_what_it_has():
    config = {"seeds": [0, 1, 2, 3, 4]}
    assert _seeds_present(config, _rows({"soc": 4, "flat": 3})) == "3-4 of 5 seeds"
    assert _seeds_present(config, _rows({"soc": 3, "flat": 3})) == "3 of 5 seeds"
    assert _seeds_present(config, []) == "0 of 5 seeds"


@pytest.fixture(scope="module")
def smoke_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("table") / "fruit1-smoke"
    runner.run_experiment("fruit1", out, budget="smoke", seeds=1, progress=False)
    return out


def _as_budget(source: Path, target: Path, budget: str, evaluation: bool = True) -> Path:
    """A copy of a results folder relabelled as another budget (the rows do not depend on the label)."""
    shutil.copytree(source, target)
    config = json.loads((target / "config.json").read_text())
    config["budget_name"] = budget
    if not evaluation:
        del config["evaluation"]  # what folders made before the current protocol look like
    (target / "config.json").write_text(json.dumps(config))
    return target


def test_one_row_per_claim_with_a_column_per_budget(smoke_folder: Path, tmp_path: Path) -> None:
    paper = _as_budget(smoke_folder, tmp_path / "fruit1-paper", "paper", evaluation=False)
    table = results_table([smoke_folder, paper], link_root=tmp_path)
    lines = table.splitlines()
    assert lines[0] == "| experiment | claim | smoke budget | paper budget |"
    (row,) = lines[2:]  # fruit1 makes one claim: one row for both folders
    smoke_cell, paper_cell = row.split(" | ")[2:4]
    assert smoke_cell.startswith("**not tested** ([2 epochs, 1 seeds](")  # one seed: no CI
    assert "fruit1-paper/report.md" in paper_cell and "; old protocol]" in paper_cell
    assert "old protocol" not in smoke_cell


def test_a_budget_with_no_folder_reads_not_run_yet(smoke_folder: Path) -> None:
    (row,) = results_table([smoke_folder]).splitlines()[2:]
    assert row.endswith("| not run yet |")


def test_two_folders_of_one_experiment_and_budget_are_refused(smoke_folder: Path, tmp_path: Path) -> None:
    twin = _as_budget(smoke_folder, tmp_path / "twin", "smoke")
    with pytest.raises(ValueError, match="two folders hold fruit1 at the smoke budget"):
        results_table([smoke_folder, twin])


def _record(folder: Path, method: str, seed: int, cpus: list[str]) -> None:
    run = folder / "runs" / method / f"seed_{seed}"
    run.mkdir(parents=True)
    segments = [{"git_commit": "abcdef0123", "machine": {"cpu": cpu, "cores": 2}} for cpu in cpus]
    (run / "run.json").write_text(json.dumps({"segments": segments}))
    (run / "done").write_text("")


def test_the_report_says_which_machine_made_which_run(tmp_path: Path) -> None:
    from baselines.bench.report import run_machines

    _record(tmp_path, "soc", 0, ["AMD EPYC"])
    _record(tmp_path, "flat", 0, ["AMD EPYC"])
    assert run_machines(tmp_path) == "AMD EPYC, 2 cores (2 runs)"  # one machine: no list needed
    _record(tmp_path, "soc", 1, ["AMD EPYC", "Intel Xeon"])  # resumed on another machine
    _record(tmp_path, "flat", 1, ["Intel Xeon"])
    assert run_machines(tmp_path) == (
        "AMD EPYC, 2 cores (2 runs: flat/seed_0, soc/seed_0); "
        "Intel Xeon, 2 cores (1 run: flat/seed_1); "
        "AMD EPYC, 2 cores then Intel Xeon, 2 cores (1 run: soc/seed_1)"
    )

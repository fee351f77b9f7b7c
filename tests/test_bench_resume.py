"""soc-bench resumes a run whose newest checkpoint is truncated or corrupted, from the one before it."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from baselines.bench import results
from baselines.bench.runner import Pair, run_pair

EXPERIMENT, METHOD = "fruit1", "axes"  # a tabular run of 2 smoke epochs: about a second


def _rows(folder: Path) -> list[dict[str, str]]:
    with (folder / results.RUN_FILE).open(newline="") as handle:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(handle)]


@pytest.fixture
def finished(tmp_path: Path) -> tuple[Path, Path, list[dict[str, str]]]:
    """A finished smoke run, made to look interrupted after its last epoch (done marker removed)."""
    out = tmp_path / "out"
    run_pair(out, Pair(EXPERIMENT, METHOD, 0, "smoke"), progress=False)
    folder = results.run_dir(out, METHOD, 0)
    reference = _rows(folder)
    assert len(reference) == 2 and sorted(p.name for p in folder.glob("checkpoint_*")) == [
        "checkpoint_1.ckpt",
        "checkpoint_2.ckpt",
    ], "the runner keeps the last two checkpoints"
    (folder / results.DONE_FILE).unlink()
    return out, folder, reference


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])


def test_a_truncated_checkpoint_resumes_from_the_previous_epoch(finished, capsys):
    out, folder, reference = finished
    _truncate(folder / "checkpoint_2.ckpt")
    run_pair(out, Pair(EXPERIMENT, METHOD, 0, "smoke"), progress=False)
    err = capsys.readouterr().err
    assert "checkpoint_2.ckpt: truncated or corrupted checkpoint" in err
    assert "resumes from its checkpoint after epoch 1" in err
    assert _rows(folder) == reference  # the last epoch was rerun, with the same result
    assert (folder / results.DONE_FILE).exists()


def test_a_corrupted_byte_is_caught_by_the_crc(finished, capsys):
    out, folder, reference = finished
    path = folder / "checkpoint_2.ckpt"
    data = bytearray(path.read_bytes())
    data[data.index(b"NUMPY") + 100] ^= 0xFF  # inside an array member: only its CRC tells
    path.write_bytes(bytes(data))
    run_pair(out, Pair(EXPERIMENT, METHOD, 0, "smoke"), progress=False)
    assert "Bad CRC-32" in capsys.readouterr().err
    assert _rows(folder) == reference


def test_no_readable_checkpoint_restarts_the_run(finished, capsys):
    out, folder, reference = finished
    for path in folder.glob("checkpoint_*.ckpt"):
        _truncate(path)
    run_pair(out, Pair(EXPERIMENT, METHOD, 0, "smoke"), progress=False)
    assert "has no readable checkpoint for its 2 epochs; restarting it" in capsys.readouterr().err
    assert _rows(folder) == reference


def test_paper_budget_refuses_a_dirty_checkout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Paper-budget results come from a clean commit unless --allow-dirty, which config.json records."""
    from baselines.bench import runner

    monkeypatch.setattr(runner, "git_commit", lambda: "abc123+dirty")
    with pytest.raises(ValueError, match="uncommitted changes"):
        runner.run_experiment("fruit1", tmp_path / "refused", budget="paper", seeds=1, progress=False)
    assert not (tmp_path / "refused").exists()  # refused before anything is written
    # the smoke budget is not meant for docs/: a dirty tree is fine there
    runner.run_experiment("fruit1", tmp_path / "smoke", budget="smoke", seeds=1, progress=False)
    config = json.loads((tmp_path / "smoke" / "config.json").read_text())
    assert config["git_commit"] == "abc123+dirty" and config["allow_dirty"] is False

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
    run_pair(out, Pair(EXPERIMENT, METHOD, 0, "smoke", checkpoint_every=0), progress=False)
    folder = results.run_dir(out, METHOD, 0)
    reference = _rows(folder)
    assert len(reference) == 2 and sorted(p.name for p in folder.glob("checkpoint_*")) == [
        "checkpoint_1.ckpt",
        "checkpoint_2.ckpt",
    ], "the runner keeps the last two checkpoints"
    (folder / results.DONE_FILE).unlink()
    return out, folder, reference


def _learner_class():
    from baselines.bench.experiments import EXPERIMENTS
    from baselines.bench.registry import learner_class

    return learner_class(next(m for m in EXPERIMENTS[EXPERIMENT].methods if m.name == METHOD).learner)


def _fail_save_number(monkeypatch: pytest.MonkeyPatch, number: int) -> None:
    """Make the ``number``-th checkpoint save of the learner class raise, as a kill would stop it."""
    cls, calls = _learner_class(), []
    real_save = cls.save

    def save(self, path):
        calls.append(path)
        if len(calls) == number:
            raise KeyboardInterrupt("killed while saving")
        return real_save(self, path)

    monkeypatch.setattr(cls, "save", save)


def test_by_default_a_short_run_checkpoints_after_its_last_epoch_only(tmp_path: Path) -> None:
    out = tmp_path / "out"
    run_pair(out, Pair(EXPERIMENT, METHOD, 0, "smoke"), progress=False)  # 2 epochs, well under 60 s
    folder = results.run_dir(out, METHOD, 0)
    assert results.checkpoint_epochs(folder) == [2] and (folder / results.DONE_FILE).exists()
    assert len(_rows(folder)) == 2 and len(results.read_csv(out / "results.csv")) == 2


def test_rows_after_the_last_checkpoint_are_run_again_on_resume(tmp_path, monkeypatch, capsys):
    """Killed after writing epoch 2's row but before its checkpoint: resumes after epoch 1, same rows."""
    reference_out = tmp_path / "reference"
    run_pair(reference_out, Pair(EXPERIMENT, METHOD, 0, "smoke", checkpoint_every=0), progress=False)
    reference = _rows(results.run_dir(reference_out, METHOD, 0))
    out = tmp_path / "out"
    with monkeypatch.context() as patch:
        _fail_save_number(patch, 2)
        with pytest.raises(KeyboardInterrupt):
            run_pair(out, Pair(EXPERIMENT, METHOD, 0, "smoke", checkpoint_every=0), progress=False)
    folder = results.run_dir(out, METHOD, 0)
    assert len(_rows(folder)) == 2 and results.checkpoint_epochs(folder) == [1]
    assert not (folder / results.DONE_FILE).exists()
    run_pair(out, Pair(EXPERIMENT, METHOD, 0, "smoke", checkpoint_every=0), progress=False)
    assert "resumes from its checkpoint after epoch 1 of 2 (epochs 2-2 run again)" in capsys.readouterr().err
    assert _rows(folder) == reference and (folder / results.DONE_FILE).exists()
    segments = results.read_run_config(folder)["segments"]
    assert [s["first_epoch"] for s in segments] == [0, 1]


def test_a_run_killed_before_its_first_checkpoint_starts_again(tmp_path, monkeypatch, capsys):
    reference_out = tmp_path / "reference"
    run_pair(reference_out, Pair(EXPERIMENT, METHOD, 0, "smoke"), progress=False)
    reference = _rows(results.run_dir(reference_out, METHOD, 0))
    out = tmp_path / "out"
    with monkeypatch.context() as patch:
        _fail_save_number(patch, 1)  # an hour-long interval: the first save is the last epoch's
        with pytest.raises(KeyboardInterrupt):
            run_pair(out, Pair(EXPERIMENT, METHOD, 0, "smoke", checkpoint_every=3600), progress=False)
    folder = results.run_dir(out, METHOD, 0)
    assert len(_rows(folder)) == 2 and results.checkpoint_epochs(folder) == []
    run_pair(out, Pair(EXPERIMENT, METHOD, 0, "smoke"), progress=False)
    assert "has no readable checkpoint for its 2 epochs; restarting it" in capsys.readouterr().err
    assert _rows(folder) == reference


def test_checkpoint_schedule_saves_after_the_interval_and_at_the_end() -> None:
    from baselines.bench.runner import CheckpointSchedule

    now = [100.0]
    schedule = CheckpointSchedule(60, last_epoch=10, clock=lambda: now[0])
    due = []
    for epoch in range(1, 11):
        now[0] += 25.0  # 25 s epochs
        if schedule.due(epoch):
            due.append(epoch)
            now[0] += 1.0  # the save itself
            schedule.saved()
    # 75 s after the start at epoch 3; then 26+25+25 = 76 s later at epoch 6, 9; the last epoch always
    assert due == [3, 6, 9, 10]
    every_epoch = CheckpointSchedule(0, last_epoch=3, clock=lambda: 0.0)
    assert all(every_epoch.due(n) for n in (1, 2, 3))
    for bad in (-1, float("nan"), "60", True):
        with pytest.raises(ValueError, match="checkpoint_every must be a number of seconds >= 0"):
            CheckpointSchedule(bad, last_epoch=3)


def test_a_bad_checkpoint_interval_is_refused_before_anything_is_written(tmp_path: Path) -> None:
    from baselines.bench import runner

    with pytest.raises(ValueError, match="checkpoint_every must be a number of seconds >= 0, got -5"):
        runner.run_experiment(
            "fruit1", tmp_path / "refused", budget="smoke", seeds=1, progress=False, checkpoint_every=-5
        )
    assert not (tmp_path / "refused").exists()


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
    with pytest.raises(ValueError, match="long-budget results must come from a clean commit"):
        runner.run_experiment("pacboy", tmp_path / "refused", budget="long", seeds=1, progress=False)
    assert not (tmp_path / "refused").exists()
    # the smoke budget is not meant for docs/: a dirty tree is fine there
    runner.run_experiment("fruit1", tmp_path / "smoke", budget="smoke", seeds=1, progress=False)
    config = json.loads((tmp_path / "smoke" / "config.json").read_text())
    assert config["git_commit"] == "abc123+dirty" and config["allow_dirty"] is False


def test_each_process_that_runs_a_run_adds_a_segment_to_its_record(finished, monkeypatch):
    """run.json says where every epoch ran: a run resumed at another commit lists both."""
    from baselines.bench import report, runner

    out, folder, _ = finished
    first = results.read_run_config(folder)["segments"]
    assert [s["first_epoch"] for s in first] == [0] and "finished" in first[0]
    assert first[0]["machine"]["cores"] >= 1 and "numpy" in first[0]["versions"]
    # a resume from epoch 1, at another commit
    (folder / "checkpoint_2.ckpt").unlink()
    monkeypatch.setattr(runner, "git_commit", lambda: "feedbee" + "0" * 33)
    run_pair(out, Pair(EXPERIMENT, METHOD, 0, "smoke"), progress=False)
    segments = results.read_run_config(folder)["segments"]
    assert [s["first_epoch"] for s in segments] == [0, 1]
    assert segments[0]["git_commit"] == first[0]["git_commit"] and segments[1]["git_commit"].startswith("feedbee")
    assert report.run_commits(out) == f"{str(first[0]['git_commit'])[:7]} then feedbee (1 run)"


def test_a_corrupted_run_record_meets_a_clear_message(finished):

    out, folder, _ = finished
    (folder / results.RUN_CONFIG_FILE).write_text("{not json")
    with pytest.raises(ValueError, match=r"run\.json is unreadable .*delete it"):
        run_pair(out, Pair(EXPERIMENT, METHOD, 0, "smoke"), progress=False)
    (folder / results.RUN_CONFIG_FILE).write_text("[]")
    with pytest.raises(ValueError, match="not a run record"):
        results.read_run_config(folder)


def test_runs_from_before_run_records_are_counted_as_unrecorded(finished):
    from baselines.bench import report

    out, folder, _ = finished
    (folder / results.DONE_FILE).write_text("2026-01-01T00:00:00\n")
    (folder / results.RUN_CONFIG_FILE).unlink()
    assert report.run_commits(out) == "1 run from before per-run records (see config.json)"


WORKER_SCRIPT = """
import concurrent.futures, multiprocessing, os, sys, time
from pathlib import Path
from baselines.bench.runner import _exit_with_parent

def busy(path):
    Path(path).write_text(str(os.getpid()))
    time.sleep(120)  # a long run: the worker reads nothing from its parent meanwhile

if __name__ == "__main__":
    context = multiprocessing.get_context("spawn")
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=1, mp_context=context, initializer=_exit_with_parent, initargs=(os.getpid(), 0.05)
    )
    pool.submit(busy, sys.argv[1])
    while not Path(sys.argv[1]).exists():
        time.sleep(0.05)
    os._exit(0)  # the parent dies without shutting the pool down, as a killed soc-bench does
"""


def test_pool_workers_exit_when_their_parent_dies(tmp_path: Path) -> None:
    """A killed soc-bench leaves no worker running on unseen (it would race a resumed run)."""
    import os
    import subprocess
    import sys
    import time

    script = tmp_path / "parent.py"
    script.write_text(WORKER_SCRIPT)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    pid_file = tmp_path / "worker.pid"
    subprocess.run([sys.executable, str(script), str(pid_file)], check=True, timeout=120, env=env)
    worker = int(pid_file.read_text())
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    os.kill(worker, 9)
    raise AssertionError(f"pool worker {worker} outlived its parent by 20 s")


def test_a_note_added_to_config_json_survives_the_next_run(tmp_path: Path) -> None:
    from baselines.bench import runner

    out = tmp_path / "out"
    runner.run_experiment("fruit1", out, budget="smoke", seeds=1, progress=False)
    config = json.loads((out / "config.json").read_text())
    config["recorded_after_the_run"] = "how the first runs were made"
    (out / "config.json").write_text(json.dumps(config))
    runner.run_experiment("fruit1", out, budget="smoke", seeds=2, progress=False)
    merged = json.loads((out / "config.json").read_text())
    assert merged["recorded_after_the_run"] == "how the first runs were made" and merged["seeds"] == [0, 1]


def test_the_long_budget_is_declared_where_the_paper_budget_is_out_of_reach(tmp_path: Path, capsys) -> None:
    """Pac-Boy declares `long` (>= 500k steps, 3 seeds, the paper's epochs shortened); others refuse it."""
    from baselines.bench import runner
    from baselines.bench.cli import main
    from baselines.bench.experiments import EXPERIMENTS

    pacboy = EXPERIMENTS["pacboy"]
    long, paper = pacboy.budget("long"), pacboy.budget("paper")
    assert long.env_steps >= 500_000 and long.seeds >= 3
    assert (long.train_steps, long.eval_steps, long.pretrain_steps) == (
        paper.train_steps,
        paper.eval_steps,
        paper.pretrain_steps,
    )
    assert long.epochs < paper.epochs
    with pytest.raises(ValueError, match="catch24 has no 'long' budget; its budgets: smoke, quick, paper"):
        runner.run_experiment("catch24", tmp_path / "none", budget="long", progress=False)
    assert not (tmp_path / "none").exists()
    assert main(["run", "catch24", "--budget", "long", "--out", str(tmp_path / "none")]) == 2
    assert "catch24 has no 'long' budget" in capsys.readouterr().err
    assert main(["list"]) == 0
    assert "   long: 25 epochs x (20000 train + 10000 eval) steps, 3 seeds" in capsys.readouterr().out


def test_the_cli_passes_the_checkpoint_interval_and_refuses_a_negative_one(tmp_path, capsys):
    from baselines.bench.cli import main

    assert main(["run", "fruit1", "--budget", "smoke", "--out", str(tmp_path / "bad"), "--checkpoint-every", "-1"]) == 2
    assert "checkpoint_every must be a number of seconds >= 0, got -1.0" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
    out = tmp_path / "every"
    args = ["run", "fruit1", "--budget", "smoke", "--out", str(out), "--only", METHOD, "--no-progress"]
    assert main([*args, "--checkpoint-every", "0"]) == 0
    assert results.checkpoint_epochs(results.run_dir(out, METHOD, 0)) == [2, 1]  # one after every epoch

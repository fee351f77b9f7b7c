"""``soc-bench status``: the state of every (method, seed) pair of a folder and the time left."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from baselines.bench import results, runner
from baselines.bench.cli import main
from baselines.bench.experiments import EXPERIMENTS
from baselines.bench.status import folder_status, list_schedule, status_json

EXPERIMENT = "catch84"  # two methods (soc, flat), 800 epochs at the paper budget


def _config(folder: Path, seeds: int = 2, budget: str = "paper") -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "config.json").write_text(
        json.dumps({"experiment": EXPERIMENT, "budget_name": budget, "seeds": list(range(seeds))})
    )


def _run(folder: Path, method: str, seed: int, walls: list[float], *, done=False, checkpoints=(), error=False) -> None:
    run = results.run_dir(folder, method, seed)
    run.mkdir(parents=True, exist_ok=True)
    rows = [
        {"experiment": EXPERIMENT, "method": method, "seed": seed, "epoch": i, "env_steps": 1000 * (i + 1),
         "score": 0.0, "steps_per_episode": 23.0, "episodes": 43, "wall_s": wall}
        for i, wall in enumerate(walls)
    ]  # fmt: skip
    if rows:
        results.write_csv_atomic(run / results.RUN_FILE, rows)
    for n in checkpoints:
        (run / f"checkpoint_{n}.ckpt").write_bytes(b"")  # status only looks for the file
    if done:
        (run / results.DONE_FILE).write_text("")
    if error:
        (run / results.ERROR_FILE).write_text("Traceback ...")


def _by_pair(status):
    return {(p.method, p.seed): p for p in status.pairs}


def test_every_state_of_a_run_is_told_apart(tmp_path: Path) -> None:
    folder = tmp_path / "campaign"
    _config(folder, seeds=3)
    _run(folder, "soc", 0, [2.0] * 800, done=True)
    _run(folder, "flat", 0, [3.0] * 10, checkpoints=(9, 10))  # resumes after epoch 10
    _run(folder, "soc", 1, [2.0] * 10, checkpoints=(4, 6))  # rows past its last checkpoint: resumes after 6
    _run(folder, "flat", 1, [3.0] * 10)  # committed rows, no checkpoint: starts again
    _run(folder, "soc", 2, [2.0] * 4, checkpoints=(4,), error=True)
    pairs = _by_pair(folder_status(folder))
    assert [pairs[k].state for k in [("soc", 0), ("flat", 0), ("soc", 1), ("flat", 1), ("soc", 2), ("flat", 2)]] == [
        "done", "partial", "partial", "restarts", "failed", "missing"
    ]  # fmt: skip
    assert [pairs[k].resume_epoch for k in [("flat", 0), ("soc", 1), ("flat", 1), ("soc", 2), ("flat", 2)]] == [
        10, 6, 0, 4, 0
    ]  # fmt: skip
    assert pairs["soc", 0].remaining_s == 0.0


def test_estimates_prefer_finished_runs_then_recent_epochs_then_the_rates_file(tmp_path: Path) -> None:
    folder = tmp_path / "campaign"
    _config(folder, seeds=2)
    _run(folder, "soc", 0, [1.0] * 400 + [3.0] * 400, done=True)  # mean 2 s per epoch over the whole run
    _run(folder, "flat", 0, [1.0] * 5 + [4.0] * 5, checkpoints=(10,))  # the last 5 epochs: 4 s
    status = folder_status(folder)
    pairs = _by_pair(status)
    assert pairs["soc", 1].remaining_s == pytest.approx(800 * 2.0)
    assert pairs["soc", 1].estimate_from == "1 finished run(s) here"
    assert pairs["flat", 0].remaining_s == pytest.approx(790 * 4.0)
    # flat seed 1 has no rows of its own: the method's recent epochs of other seeds stand in
    assert pairs["flat", 1].remaining_s == pytest.approx(800 * 4.0)
    assert pairs["flat", 1].estimate_from == "the last 5 epoch(s) here"
    # runner order is seed-major: flat/0 (3160 s), soc/1 (1600 s), flat/1 (3200 s) on 2 workers
    assert status.wall_s(jobs=2) == pytest.approx(1600 + 3200)
    assert status.wall_s(jobs=1) == pytest.approx(3160 + 1600 + 3200)


def test_a_folder_not_started_is_estimated_from_the_rates_file(tmp_path: Path) -> None:
    rates = tmp_path / "rates.json"
    rates.write_text(
        json.dumps(
            {
                "machine": {"cpu": "Test CPU"},
                "results": [
                    {
                        "experiment": EXPERIMENT,
                        "rates": {
                            "soc": {"train_steps_per_s": 500.0, "eval_steps_per_s": 1000.0},
                            "flat": {"train_steps_per_s": 250.0, "eval_steps_per_s": 1000.0},
                        },
                    }
                ],
            }
        )
    )
    status = folder_status(tmp_path / "new", EXPERIMENTS[EXPERIMENT], "paper", rates_path=rates)
    pairs = _by_pair(status)
    assert len(status.pairs) == 2 * EXPERIMENTS[EXPERIMENT].budgets["paper"].seeds
    assert pairs["soc", 0].remaining_s == pytest.approx(800 * (1000 / 500 + 1000 / 1000))
    assert pairs["flat", 4].remaining_s == pytest.approx(800 * (1000 / 250 + 1000 / 1000))
    assert status.rates_machine == "Test CPU"
    # without rates nothing can be estimated, and the total says so instead of guessing
    bare = folder_status(tmp_path / "new", EXPERIMENTS[EXPERIMENT], "paper")
    assert bare.wall_s(2) is None and all(p.remaining_s is None for p in bare.pairs)


def test_list_schedule_gives_each_job_to_the_first_free_worker() -> None:
    assert list_schedule([3, 3, 2, 2], 2) == 5
    assert list_schedule([4, 1, 1, 1, 1], 2) == 4
    assert list_schedule([1, 2, 3], 1) == 6
    assert list_schedule([], 2) == 0
    assert list_schedule([1, None], 2) is None
    with pytest.raises(ValueError, match="jobs must be >= 1"):
        list_schedule([1], 0)


def test_bad_input_meets_a_clear_message(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no config.json: give the experiment and the budget"):
        folder_status(tmp_path / "none")
    _config(tmp_path / "c")
    with pytest.raises(ValueError, match="holds experiment 'catch84', not 'catch24'"):
        folder_status(tmp_path / "c", EXPERIMENTS["catch24"])
    with pytest.raises(ValueError, match="holds budget 'paper', not 'quick'"):
        folder_status(tmp_path / "c", budget_name="quick")
    (tmp_path / "rates.json").write_text('{"results": [{"experiment": "catch84"}]}')
    with pytest.raises(ValueError, match="not a rates file of benchmarks/budget_time.py"):
        folder_status(tmp_path / "c", rates_path=tmp_path / "rates.json")
    (tmp_path / "c" / "config.json").write_text('{"experiment": ')
    with pytest.raises(ValueError, match="not a soc-bench results folder"):
        folder_status(tmp_path / "c")


def test_status_of_a_real_run_and_the_command_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # no docs/results/budget_time.json here: the default rates file is absent
    out = tmp_path / "smoke"
    runner.run_experiment("fruit1", out, budget="smoke", seeds=1, progress=False)
    status = folder_status(out)
    assert [p.state for p in status.pairs] == ["done"] * len(EXPERIMENTS["fruit1"].methods)
    assert status.wall_s(2) == 0

    assert main(["status", str(out), "--seeds", "2", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [p["state"] for p in data["pairs"]].count("missing") == len(EXPERIMENTS["fruit1"].methods)
    assert data["remaining_wall_s"] > 0  # estimated from seed 0's finished runs
    assert data == status_json(folder_status(out, seeds=2), 2)

    assert main(["status", str(out)]) == 0
    text = capsys.readouterr().out
    assert "done: 3 of 3 runs; remaining: 0" in text and "| axes | 0 | done | 2/2 |" in text

    assert main(["status", str(tmp_path / "nothing")]) == 2
    assert "no config.json" in capsys.readouterr().err


def test_the_recorded_seeds_are_the_pairs_even_when_they_skip_some(tmp_path: Path) -> None:
    folder = tmp_path / "harness-like"
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({"experiment": EXPERIMENT, "budget_name": "paper", "seeds": [3]}))
    assert {p.seed for p in folder_status(folder).pairs} == {3}
    assert {p.seed for p in folder_status(folder, seeds=2).pairs} == {0, 1}


def test_methods_a_campaign_has_not_run_yet_are_pairs_still_to_do(tmp_path: Path) -> None:
    # `soc-bench run catch84 --only soc` records only soc; flat is still the experiment's, still to run
    folder = tmp_path / "campaign"
    _config(folder, seeds=1)
    config = json.loads((folder / "config.json").read_text())
    soc = next(m for m in EXPERIMENTS[EXPERIMENT].methods if m.name == "soc")
    config["methods"] = [{"name": soc.name, "learner": soc.learner, "kwargs": soc.kwargs, "params": soc.params}]
    (folder / "config.json").write_text(json.dumps(config))
    _run(folder, "soc", 0, [2.0] * 800, done=True)
    pairs = _by_pair(folder_status(folder))
    assert set(pairs) == {("soc", 0), ("flat", 0)}
    assert (pairs["soc", 0].state, pairs["flat", 0].state) == ("done", "missing")
    # a folder with an added (plugin) method is not the built-in methods' to run
    config["methods"].append({"name": "mine", "learner": "my_pkg:Mine", "kwargs": {}, "params": {}})
    (folder / "config.json").write_text(json.dumps(config))
    assert set(_by_pair(folder_status(folder))) == {("soc", 0), ("mine", 0)}

"""benchmarks/dqn_agreement.py: per-seed statistics, the permutation test, and the report's verdict."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import dqn_agreement  # noqa: E402


def _write_folder(folder: Path, curves: dict[str, list[np.ndarray]], commit: str) -> None:
    folder.mkdir(parents=True)
    for learner, runs in curves.items():
        for seed, scores in enumerate(runs):
            with open(folder / f"{learner}_seed{seed}.csv", "w", newline="") as handle:
                writer = csv.DictWriter(handle, fieldnames=["learner", "seed", "epoch", "score", "wall_s"])
                writer.writeheader()
                for epoch in reversed(range(len(scores))):  # any row order: read_runs sorts by epoch
                    row = {"learner": learner, "seed": seed, "epoch": epoch, "score": scores[epoch], "wall_s": 1}
                    writer.writerow(row)
    machine = {"cpu": "test CPU", "cores": 2}
    (folder / "code.json").write_text(json.dumps({"git_commit": commit, "machine": machine, "seeds": 5, "epochs": 20}))


def _curves(rng: np.random.Generator, shift: float) -> list[np.ndarray]:
    return [np.clip(np.linspace(-1, 1, 20) + shift + rng.normal(0, 0.05, 20), -1, 1) for _ in range(5)]


def test_per_seed_statistics() -> None:
    scores = np.array([-1.0, -1.0, -0.5, 0.0, 0.5] + [1.0] * 10)
    stats = dqn_agreement.per_seed_statistics(scores)
    assert stats == {"auc": pytest.approx(scores.mean()), "final": 1.0, "takeoff": 4.0}
    assert dqn_agreement.per_seed_statistics(np.full(12, -1.0))["takeoff"] == 12  # never above 0


def test_the_permutation_test_is_exact_for_five_seeds_a_side() -> None:
    a = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    assert dqn_agreement.permutation_p(a, a) == pytest.approx(1.0)
    # every new seed above every old one: 2 of the 252 relabellings are as extreme (two-sided)
    assert dqn_agreement.permutation_p(a + 10, a) == pytest.approx(2 / 252)


def test_agreeing_and_disagreeing_codes(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    _write_folder(tmp_path / "old", {"flat_dqn": _curves(rng, 0.0), "soc_dqn": _curves(rng, 0.0)}, "aaa")
    _write_folder(tmp_path / "same", {"flat_dqn": _curves(rng, 0.0), "soc_dqn": _curves(rng, 0.0)}, "bbb")
    _write_folder(tmp_path / "worse", {"flat_dqn": _curves(rng, -0.5), "soc_dqn": _curves(rng, 0.0)}, "ccc")
    md = tmp_path / "same.md"
    change = ["--change", "channels-last conv weights"]
    assert dqn_agreement.main(["compare", str(tmp_path / "old"), str(tmp_path / "same"), "--md", str(md), *change]) == 0
    text = md.read_text()
    assert text.startswith("# Learning before and after channels-last conv weights: Catch 24\n")
    assert "**Verdict: agree**" in text and "aaa" in text and "bbb" in text
    assert (tmp_path / "same.png").exists()
    result = dqn_agreement.compare(tmp_path / "old", tmp_path / "worse")
    assert result["flat_dqn"]["statistics"]["auc"]["p"] < 0.05
    # less than the 0.5 shift: the scores clip at -1
    assert result["flat_dqn"]["statistics"]["auc"]["difference"] == pytest.approx(-0.45, abs=0.05)
    dqn_agreement.write_report(result, tmp_path / "old", tmp_path / "worse", tmp_path / "worse.md")
    assert "**Verdict: DO NOT agree**" in (tmp_path / "worse.md").read_text()


def test_too_few_seeds_or_no_runs_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rng = np.random.default_rng(1)
    _write_folder(tmp_path / "one", {"flat_dqn": _curves(rng, 0.0)[:1]}, "aaa")
    (tmp_path / "empty").mkdir()
    for old in ("one", "empty"):
        with pytest.raises(SystemExit) as stop:
            dqn_agreement.main(["compare", str(tmp_path / old), str(tmp_path / "one"), "--md", str(tmp_path / "x.md")])
        assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "1 seed(s)" in err and "holds no <learner>_seed<k>.csv runs" in err


def test_run_refuses_an_unknown_learner_before_writing(tmp_path) -> None:
    import pytest

    with pytest.raises(ValueError, match="learners must be some of"):
        dqn_agreement.run(tmp_path / "out", seeds=1, epochs=1, jobs=1, learners=("sb3_dqn",))
    assert not (tmp_path / "out").exists()

"""Results files and claim checks on hand-made rows (the numbers are inputs, not results)."""

from __future__ import annotations

import math

import pytest

from baselines.bench import results
from baselines.bench.analysis import check_claims, experiment_summaries, summarise
from baselines.bench.experiments import EXPERIMENTS


def rows_for(method: str, scores: list[list[float]], **extra: float) -> list[dict]:
    out = []
    for seed, curve in enumerate(scores):
        for epoch, score in enumerate(curve):
            out.append(
                {
                    "experiment": "x",
                    "method": method,
                    "seed": seed,
                    "epoch": epoch,
                    "env_steps": 100 * (epoch + 1),
                    "score": score,
                    "steps_per_episode": 10.0,
                    "episodes": 5,
                    "wall_s": 0.5,
                    **extra,
                }
            )
    return out


def test_csv_round_trip_and_columns(tmp_path):
    rows = rows_for("a", [[0.5, 1.0]], upper_bound=3.5) + rows_for("b", [[math.nan]])
    path = tmp_path / "r.csv"
    results.write_csv_atomic(path, rows)
    back = results.read_csv(path)
    assert list(back[0])[: len(results.BASE_COLUMNS)] == list(results.BASE_COLUMNS)
    assert back[0]["upper_bound"] == 3.5 and back[2]["upper_bound"] is None
    assert back[1]["score"] == 1.0 and math.isnan(back[2]["score"])
    assert [p.name for p in tmp_path.iterdir()] == ["r.csv"]  # no temporary file left behind


def test_merge_collects_every_run_in_order(tmp_path):
    for method, seed in (("b", 1), ("a", 0), ("b", 0)):
        rows = rows_for(method, [[1.0, 2.0]])
        for row in rows:
            row["seed"] = seed
        results.write_csv_atomic(results.run_dir(tmp_path, method, seed) / results.RUN_FILE, rows)
    merged = results.merge_results(tmp_path)
    assert [(r["method"], r["seed"], r["epoch"]) for r in merged] == [
        ("a", 0, 0),
        ("a", 0, 1),
        ("b", 0, 0),
        ("b", 0, 1),
        ("b", 1, 0),
        ("b", 1, 1),
    ]
    assert results.read_csv(tmp_path / "results.csv") == merged


def test_summary_final_and_area_under_curve():
    (s,) = summarise(rows_for("a", [[0.0, 1.0], [0.0, 0.0]]))
    assert s.seeds == 2 and s.epochs == 2
    assert s.final == pytest.approx(0.5) and s.final_std == pytest.approx(0.5)
    assert s.auc == pytest.approx(0.25)


def test_catch_claim_is_supported_only_when_soc_is_clearly_faster():
    experiment = EXPERIMENTS["catch24"]
    fast = rows_for("soc", [[0.5, 1.0], [0.6, 1.0]]) + rows_for("flat", [[-1.0, -0.8], [-0.9, -0.9]])
    (verdict,) = check_claims(experiment, fast)
    assert verdict[1].startswith("supported")
    same = rows_for("soc", [[0.0, 0.1]]) + rows_for("flat", [[0.0, 0.1]])
    assert check_claims(experiment, same)[0][1].startswith("not supported")
    random_play = rows_for("soc", [[-0.9, -0.8]]) + rows_for("flat", [[-0.95, -0.9]])
    assert check_claims(experiment, random_play)[0][1].startswith("inconclusive: neither has left random play")


def test_pac_boy_claims_use_the_upper_bound():
    experiment = EXPERIMENTS["pacboy"]
    rows = (
        rows_for("soc", [[30.0, 36.0]], upper_bound=37.5)
        + rows_for("linear", [[-50.0, -40.0]], upper_bound=37.5)
        + rows_for("dqn_clipped", [[0.0, 10.0]], upper_bound=37.5)
        + rows_for("dqn_scaled", [[0.0, 10.0]], upper_bound=37.5)
    )
    verdicts = dict(check_claims(experiment, rows))
    assert verdicts["SoC converges very close to the upper bound"].startswith("supported")
    assert verdicts["SoC beats every baseline by far"].startswith("supported")
    assert verdicts["the linear baseline is the slowest"].startswith("supported")
    # equal steps per episode: the "DQN-scaled takes far more steps" half fails
    assert next(v for c, v in verdicts.items() if c.startswith("DQN-clipped")).startswith("not supported")


def test_sweep_summaries_carry_the_swept_value():
    experiment = EXPERIMENTS["catch_comm_reward"]
    rows = []
    for method in experiment.methods:
        rows += rows_for(method.name, [[0.9 if method.params["comm_reward"] == 0.1 else 0.0]])
    summaries = experiment_summaries(experiment, rows)
    assert [s.params["comm_reward"] for s in summaries] == [m.params["comm_reward"] for m in experiment.methods]
    assert check_claims(experiment, rows)[0][1].startswith("supported")


@pytest.mark.parametrize(
    ("finals", "comm_probs", "verdict"),
    [
        ({0.0: 0.9, 0.01: 0.85, 0.05: 0.5}, {0.0: 0.9, 0.01: 0.2, 0.05: 0.05}, "supported"),
        ({0.0: 0.9, 0.01: 0.85, 0.05: 0.5}, {0.0: 0.9, 0.01: 0.6, 0.05: 0.05}, "not supported"),
        ({0.0: -0.7, 0.01: 0.1, 0.05: -0.2}, {0.0: 0.6, 0.01: 0.2, 0.05: 0.05}, "inconclusive"),
    ],
)
def test_penalty_claim_needs_near_optimal_play_with_much_less_communication(finals, comm_probs, verdict):
    experiment = EXPERIMENTS["catch_comm_penalty"]
    rows = []
    for method in experiment.methods:
        value = method.params["comm_penalty"]
        if value in finals:
            rows += rows_for(method.name, [[finals[value]]], comm_prob=comm_probs[value])
    (claim,) = check_claims(experiment, rows)
    assert claim[1].startswith(verdict + ":")

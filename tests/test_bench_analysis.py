"""Results files, summaries and every claim rule on synthetic rows that must pass and must fail."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.bench import results
from baselines.bench.analysis import (
    CONTRADICTED,
    NOT_SUPPORTED,
    NOT_TESTED,
    SUPPORTED,
    check_claims,
    compare,
    experiment_summaries,
    summarise,
)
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


def test_summary_final_iqm_and_area_under_curve():
    curves = [[0.0] * 10 + [1.0] * 10, [0.0] * 20, [0.0] * 10 + [0.5] * 10]
    (s,) = summarise(rows_for("a", curves))
    assert s.seeds == 3 and s.epochs == 20 and s.last_epochs == 10
    assert s.final.value == pytest.approx(0.5) and s.final.has_ci and s.final.low <= 0.5 <= s.final.high
    assert s.final_iqm.value == pytest.approx(0.5)
    assert s.auc.value == pytest.approx(0.25)
    (two,) = summarise(rows_for("a", curves[:2]))
    assert not two.final.has_ci  # 2 seeds: no interval


def noisy(mean_curve, seeds=5, sd=0.02, seed=0):
    """``seeds`` curves around ``mean_curve`` (a list of epoch means)."""
    rng = np.random.default_rng(seed)
    base = np.asarray(mean_curve, dtype=float)
    return (base + rng.normal(0.0, sd, size=(seeds, len(base)))).tolist()


def ramp(start, end, epochs, reach=None):
    """A curve from ``start`` to ``end``, reaching it at epoch ``reach`` (default the last)."""
    reach = epochs if reach is None else reach
    return [start + (end - start) * min(1.0, e / reach) for e in range(epochs)]


def outcomes(experiment, rows):
    return [v.outcome for v in check_claims(EXPERIMENTS[experiment], rows)]


def test_better_rule_false_positive_rate_with_five_seeds():
    """Under no difference, "A is better than B" passes by chance about 5% of the time at 5 seeds."""
    rng = np.random.default_rng(0)
    trials = 300
    passed = sum(compare(rng.normal(size=5), rng.normal(size=5)).better for _ in range(trials))
    assert passed / trials <= 0.09
    strong = sum(compare(rng.normal(2.0, 1.0, 5), rng.normal(size=5)).better for _ in range(100))
    assert strong >= 70  # and it finds a 2-sd difference most of the time


def test_catch_soc_faster_rule_passes_fails_and_refuses():
    fast = rows_for("soc", noisy(ramp(-0.9, 0.9, 30, 10))) + rows_for("flat", noisy(ramp(-0.9, 0.9, 30), seed=1))
    assert outcomes("catch24", fast) == [SUPPORTED]
    same = rows_for("soc", noisy(ramp(-0.9, 0.5, 30))) + rows_for("flat", noisy(ramp(-0.9, 0.5, 30)))
    assert outcomes("catch24", same) == [NOT_SUPPORTED]
    slow = rows_for("soc", noisy(ramp(-0.9, 0.9, 30))) + rows_for("flat", noisy(ramp(-0.9, 0.9, 30, 10), seed=1))
    assert outcomes("catch24", slow) == [CONTRADICTED]
    random_play = rows_for("soc", noisy([-0.9] * 30)) + rows_for("flat", noisy([-0.95] * 30, seed=1))
    (verdict,) = check_claims(EXPERIMENTS["catch24"], random_play)
    assert verdict.outcome == NOT_TESTED and "random play" in verdict.evidence
    two_seeds = rows_for("soc", noisy(ramp(-0.9, 0.9, 30, 10), seeds=2)) + rows_for("flat", noisy([-0.9] * 30, 2))
    (verdict,) = check_claims(EXPERIMENTS["catch24"], two_seeds)
    assert verdict.outcome == NOT_TESTED and "too few seeds" in verdict.evidence
    assert "rule:" in verdict.text()


def test_catch84_tests_both_halves_and_needs_800_epochs():
    soc = rows_for("soc", noisy(ramp(-0.95, 0.95, 800, 150)))
    flat_random = rows_for("flat", noisy([-0.95] * 800, seed=1))
    assert outcomes("catch84", soc + flat_random) == [SUPPORTED, SUPPORTED]
    flat_learns = rows_for("flat", noisy(ramp(-0.95, 0.3, 800), seed=1))
    assert outcomes("catch84", soc + flat_learns)[1] == CONTRADICTED
    soc_late = rows_for("soc", noisy(ramp(-0.95, 0.95, 800, 600)))
    assert outcomes("catch84", soc_late + flat_random)[1] == NOT_SUPPORTED  # SoC not converged by 200
    short = rows_for("soc", noisy(ramp(-0.95, 0.95, 300, 150))) + rows_for("flat", noisy([-0.95] * 300, seed=1))
    verdict = check_claims(EXPERIMENTS["catch84"], short)[1]
    assert verdict.outcome == NOT_TESTED and "800" in verdict.evidence


def comm_reward_rows(finals):
    rows = []
    for i, method in enumerate(EXPERIMENTS["catch_comm_reward"].methods):
        final = finals.get(method.params["comm_reward"], 0.0)
        rows += rows_for(method.name, noisy([final] * 20, seed=i if final != 0.9 else 99))  # equal values, equal noise
    return rows


def test_comm_reward_hill_is_tested_against_every_value():
    hill = comm_reward_rows({0.0: 0.2, 0.01: 0.4, 0.05: 0.6, 0.1: 0.9, 0.5: 0.6, 1.0: 0.3, 2.0: 0.1})
    zero_as_good = comm_reward_rows({0.0: 0.9, 0.1: 0.9, 2.0: 0.1})
    assert outcomes("catch_comm_reward", zero_as_good) == [NOT_SUPPORTED, NOT_SUPPORTED]
    assert outcomes("catch_comm_reward", hill) == [SUPPORTED, SUPPORTED]
    plateau = comm_reward_rows({0.0: 0.2, 0.01: 0.3, 0.05: 0.9, 0.1: 0.9, 0.5: 0.9, 1.0: 0.3, 2.0: 0.1})
    assert outcomes("catch_comm_reward", plateau) == [SUPPORTED, NOT_SUPPORTED]
    no_drop = comm_reward_rows({0.0: 0.95, 0.1: 0.9, 2.0: 0.1})
    assert outcomes("catch_comm_reward", no_drop)[0] == CONTRADICTED


def test_sweep_claims_about_every_value_wait_for_the_values_not_run_yet():
    # a campaign runs a sweep value by value: "0.1 is the best" and the asi ends need all of them
    hill = comm_reward_rows({0.0: 0.2, 0.01: 0.4, 0.05: 0.6, 0.1: 0.9, 0.5: 0.6, 1.0: 0.3, 2.0: 0.1})
    without_one = [r for r in hill if r["method"] != "comm_reward=1"]
    drop, best = check_claims(EXPERIMENTS["catch_comm_reward"], without_one)
    assert drop.outcome == SUPPORTED  # 0, 0.1 and 2 are there
    assert best.outcome == NOT_TESTED and "not in the results: comm_reward=1" in best.evidence
    assert "0.1 vs 2" in best.evidence  # what the runs so far show
    finals = {1: 0.9, 2: 0.9, 4: 0.9, 8: 0.8, 16: 0.5}
    aucs = {1: 0.0, 2: 0.4, 4: 0.6, 8: 0.6, 16: 0.4}
    no_largest = [r for r in asi_rows(finals, aucs) if r["method"] != "asi=16"]
    (verdict,) = check_claims(EXPERIMENTS["catch_asi"], no_largest)
    assert verdict.outcome == NOT_TESTED and "asi=16" in verdict.evidence


def asi_rows(finals, aucs):
    rows = []
    for i, method in enumerate(EXPERIMENTS["catch_asi"].methods):
        a = method.params["asi"]
        curve = [aucs[a]] * 10 + [finals[a]] * 10
        rows += rows_for(method.name, noisy(curve, seed=i))
    return rows


def test_asi_rule_needs_both_ends_worse_than_the_best():
    finals = {1: 0.9, 2: 0.9, 4: 0.9, 8: 0.8, 16: 0.5}
    aucs = {1: 0.0, 2: 0.4, 4: 0.6, 8: 0.6, 16: 0.4}
    assert outcomes("catch_asi", asi_rows(finals, aucs)) == [SUPPORTED]
    monotone = {1: 0.5, 2: 0.6, 4: 0.7, 8: 0.8, 16: 0.9}
    assert outcomes("catch_asi", asi_rows(monotone, monotone)) == [CONTRADICTED]
    random_play = {a: -0.9 for a in finals}
    assert outcomes("catch_asi", asi_rows(random_play, random_play)) == [NOT_TESTED]


@pytest.mark.parametrize(
    ("finals", "comm_probs", "outcome"),
    [
        ({0.0: 0.95, 0.01: 0.95, 0.05: 0.5}, {0.0: 1.0, 0.01: 0.2, 0.05: 0.05}, SUPPORTED),
        ({0.0: 0.95, 0.01: 0.95, 0.05: 0.5}, {0.0: 1.0, 0.01: 0.6, 0.05: 0.05}, NOT_SUPPORTED),
        ({0.0: 0.95, 0.01: 0.7, 0.05: 0.5}, {0.0: 1.0, 0.01: 0.2, 0.05: 0.05}, NOT_SUPPORTED),
        ({0.0: 0.5, 0.01: 0.1, 0.05: -0.2}, {0.0: 1.0, 0.01: 0.2, 0.05: 0.05}, NOT_TESTED),
    ],
)
def test_penalty_rule_needs_near_optimal_play_with_much_less_communication(finals, comm_probs, outcome):
    rows = []
    for i, method in enumerate(EXPERIMENTS["catch_comm_penalty"].methods):
        value = method.params["comm_penalty"]
        if value in finals:
            scores = noisy([finals[value]] * 20, seed=i)
            comm = noisy([comm_probs[value]] * 20, seed=i + 10)
            for seed, (s_curve, c_curve) in enumerate(zip(scores, comm, strict=True)):
                for epoch, (score, c) in enumerate(zip(s_curve, c_curve, strict=True)):
                    rows += [{**rows_for(method.name, [[score]])[0], "seed": seed, "epoch": epoch, "comm_prob": c}]
    assert outcomes("catch_comm_penalty", rows) == [outcome]


def pac_boy_rows(epochs, soc, linear, clipped, scaled, clipped_steps=150.0, scaled_steps=280.0):
    rows = []
    for i, (method, final, steps) in enumerate(
        (
            ("soc", soc, 100.0),
            ("linear", linear, 300.0),
            ("dqn_clipped", clipped, clipped_steps),
            ("dqn_scaled", scaled, scaled_steps),
        )
    ):
        for seed, curve in enumerate(noisy(ramp(-50.0, final, epochs, epochs // 2), seed=i, sd=0.3)):
            for epoch, score in enumerate(curve):
                rows.append(
                    {
                        **rows_for(method, [[score]], upper_bound=36.0)[0],
                        "seed": seed,
                        "epoch": epoch,
                        "steps_per_episode": steps,
                    }
                )
    return rows


def test_pac_boy_rules():
    rows = pac_boy_rows(100, soc=34.0, linear=-20.0, clipped=5.0, scaled=5.2)
    assert outcomes("pacboy", rows) == [SUPPORTED, SUPPORTED, SUPPORTED, SUPPORTED]
    far_below = pac_boy_rows(100, soc=20.0, linear=-20.0, clipped=5.0, scaled=5.2)
    assert outcomes("pacboy", far_below)[0] == CONTRADICTED
    different = pac_boy_rows(100, soc=34.0, linear=-20.0, clipped=5.0, scaled=-15.0)
    assert outcomes("pacboy", different)[3] == NOT_SUPPORTED
    at_cap = pac_boy_rows(100, soc=34.0, linear=-20.0, clipped=5.0, scaled=5.2, clipped_steps=300, scaled_steps=300)
    verdict = check_claims(EXPERIMENTS["pacboy"], at_cap)[3]
    assert verdict.outcome == NOT_TESTED and "cap" in verdict.evidence
    short = pac_boy_rows(8, soc=34.0, linear=-20.0, clipped=5.0, scaled=5.2)
    assert outcomes("pacboy", short) == [NOT_TESTED, SUPPORTED, SUPPORTED, NOT_TESTED]
    linear_fast = pac_boy_rows(100, soc=34.0, linear=20.0, clipped=5.0, scaled=5.2)
    assert outcomes("pacboy", linear_fast)[2] in (NOT_SUPPORTED, CONTRADICTED)


def test_pac_boy_claims_wait_for_the_methods_a_campaign_has_not_run_yet():
    # the paper-budget campaign runs SoC and linear first (--only soc,linear): a report of that
    # folder answers every claim, and the claims about all four methods name the missing ones
    rows = [r for r in pac_boy_rows(100, soc=34.0, linear=-20.0, clipped=5.0, scaled=5.2) if "dqn" not in r["method"]]
    verdicts = check_claims(EXPERIMENTS["pacboy"], rows)
    assert [v.outcome for v in verdicts] == [SUPPORTED, NOT_TESTED, NOT_TESTED, NOT_TESTED]
    assert all("dqn_clipped, dqn_scaled" in v.evidence for v in verdicts[1:3])
    assert "SoC vs linear" in verdicts[1].evidence  # what the runs so far show
    assert "DQN-clipped and DQN-scaled" in verdicts[3].evidence
    soc_only = [r for r in rows if r["method"] == "soc"]
    assert [v.outcome for v in check_claims(EXPERIMENTS["pacboy"], soc_only)] == [SUPPORTED] + [NOT_TESTED] * 3


def test_transfer_rule_compares_first_epochs():
    boost = {"none": -30.0, "ghosts": 20.0, "fruits": 5.0, "both": 25.0}
    rows = []
    for i, (method, first) in enumerate(boost.items()):
        rows += rows_for(method, noisy([first, 30.0, 31.0], seed=i, sd=1.0))
    assert outcomes("pacboy_transfer", rows) == [SUPPORTED]
    rows = []
    for i, (method, first) in enumerate({**boost, "fruits": -30.0}.items()):
        rows += rows_for(method, noisy([first, 30.0, 31.0], seed=i, sd=1.0))
    assert outcomes("pacboy_transfer", rows) == [NOT_SUPPORTED]


def steps_rows(method, steps, score=1.0, seed=0, optimal=None):
    rows = []
    for s, curve in enumerate(noisy(steps, seed=seed, sd=0.5)):
        for epoch, value in enumerate(curve):
            row = {**rows_for(method, [[score]])[0], "seed": s, "epoch": epoch, "steps_per_episode": value}
            if optimal is not None:
                row["optimal_steps"] = optimal
            rows.append(row)
    return rows


def test_fruit1_rule():
    rows = steps_rows("flat", [60.0] * 20) + steps_rows("per_fruit", [60.0] * 20, seed=1)
    assert outcomes("fruit1", rows + steps_rows("axes", [5.0] * 20, seed=2)) == [SUPPORTED]
    assert outcomes("fruit1", rows + steps_rows("axes", [60.0] * 20, seed=2)) == [NOT_SUPPORTED]


def test_fruit5_reports_sum_and_max_separately():
    flat = rows_for("flat_linear", noisy([0.05] * 20))
    summed = rows_for("soc_sum", noisy([0.05] * 20, seed=1))
    for row, steps in zip(summed, [98.0] * len(summed), strict=True):
        row["steps_per_episode"] = steps
    maxed = steps_rows("soc_max", [17.0] * 20, score=0.9, seed=2, optimal=15.0)
    maxed = [{**r, "score": 0.9 + 0.01 * r["seed"]} for r in maxed]
    assert outcomes("fruit5", flat + summed + maxed) == [NOT_SUPPORTED, SUPPORTED, SUPPORTED]


def test_falling_fruit_rules():
    def rows(parallel, descent, cyclic_descent):
        out = []
        for i, (m, v) in enumerate(
            (
                ("acyclic_parallel", parallel),
                ("acyclic_descent", descent),
                ("cyclic_parallel", 1.0),
                ("cyclic_descent", cyclic_descent),
            )
        ):
            out += rows_for(m, noisy([v] * 20, seed=i, sd=0.005))
        return out

    assert outcomes("falling_fruit", rows(0.98, 0.97, 0.98)) == [SUPPORTED, SUPPORTED]
    assert outcomes("falling_fruit", rows(0.7, 0.97, 0.5)) == [CONTRADICTED, NOT_SUPPORTED]


def test_optimizer_experiment_rules():
    rows = (
        rows_for("soc_heavy_ball", noisy(ramp(-0.9, 0.8, 30, 20)))
        + rows_for("flat_heavy_ball", noisy(ramp(-0.9, 0.8, 30), seed=1))
        + rows_for("soc_rmsprop", noisy(ramp(-0.9, 0.9, 30, 5), seed=2))
        + rows_for("flat_rmsprop", noisy(ramp(-0.9, 0.9, 30, 25), seed=3))
    )
    assert outcomes("catch24_optimizer", rows) == [SUPPORTED, SUPPORTED]
    same = [{**r, "method": r["method"].replace("rmsprop", "x")} for r in rows if "heavy_ball" in r["method"]]
    same += [{**r, "method": r["method"].replace("heavy_ball", "rmsprop")} for r in same]
    same = [r for r in same if not r["method"].endswith("_x")]
    assert outcomes("catch24_optimizer", same)[0] == NOT_SUPPORTED


def test_sweep_summaries_carry_the_swept_value():
    experiment = EXPERIMENTS["catch_comm_reward"]
    summaries = experiment_summaries(experiment, comm_reward_rows({0.1: 0.9}))
    assert [s.params["comm_reward"] for s in summaries] == [m.params["comm_reward"] for m in experiment.methods]


def test_every_experiment_has_a_check_answering_each_claim():
    from baselines.bench.analysis import CLAIM_CHECKS

    assert set(CLAIM_CHECKS) == set(EXPERIMENTS)
    assert all(v.outcome == NOT_TESTED for v in check_claims(EXPERIMENTS["catch24"], []))


def test_decision_experiments_report_whether_the_readings_differ():
    clock = []
    for i, method in enumerate(EXPERIMENTS["catch_asi_clock"].methods):
        faster = method.name == "asi=16,env_steps"
        clock += rows_for(method.name, noisy(ramp(-0.9, 0.9, 30, 5 if faster else 25), seed=i))
    assert outcomes("catch_asi_clock", clock) == [SUPPORTED]
    same = [r for r in clock if r["method"].endswith("decisions")]
    same += [{**r, "method": r["method"].replace("decisions", "env_steps")} for r in same]
    assert outcomes("catch_asi_clock", same) == [NOT_SUPPORTED]
    transfer = []
    for method in EXPERIMENTS["pacboy_transfer_readings"].methods:
        final = 20.0 if method.name == "both,frozen" else 30.0
        transfer += rows_for(method.name, noisy([0.0] * 10 + [final] * 10, sd=0.5, seed=len(transfer)))
    assert outcomes("pacboy_transfer_readings", transfer) == [SUPPORTED]
    assert outcomes("pacboy_transfer_readings", [r for r in transfer if "both" not in r["method"]]) == [NOT_TESTED]


def test_pac_boy_optimizer_rule():
    rows = []
    for i, method in enumerate(EXPERIMENTS["pacboy_optimizer"].methods):
        better = method.name == "dqn_clipped_rmsprop"
        rows += rows_for(method.name, noisy(ramp(-50.0, 10.0, 20, 5 if better else 18), sd=0.5, seed=i))
    assert outcomes("pacboy_optimizer", rows) == [SUPPORTED]

"""The harness: the paper's protocol around a loop of one's own, writing what soc-bench run writes."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest

from baselines.bench import results
from baselines.bench.cli import main
from baselines.bench.experiments import EXPERIMENTS
from baselines.bench.harness import Harness
from baselines.common.seeding import default_eval_seed_base, evaluation_seed
from soc_envs import catch_v0
from soc_envs.envs.flat import CatchFlatEnv

BUDGET = EXPERIMENTS["catch24"].budgets["smoke"]


class SeedLog(gym.Wrapper):
    def __init__(self, env):
        super().__init__(env)
        self.seeds = []

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self.seeds.append(seed)
        return self.env.reset(seed=seed, options=options)


def run(harness, policy=lambda obs: 1):
    for epoch in harness.epochs():
        assert epoch.train_steps == BUDGET.train_steps
        epoch.evaluate(policy)
    return harness.finish()


def test_a_harness_run_is_a_results_folder_like_any_other(tmp_path):
    env = SeedLog(CatchFlatEnv(size=24))
    rows = run(Harness("catch24", tmp_path, "mine", 3, env, "smoke", "test loop"))
    assert len(rows) == BUDGET.epochs and {r["method"] for r in rows} == {"mine"}
    assert [r["env_steps"] for r in rows] == [BUDGET.train_steps * (k + 1) for k in range(BUDGET.epochs)]
    # the evaluation games are the suite's: phase k resets with evaluation_seed(base of the seed, k)
    assert env.seeds == [evaluation_seed(default_eval_seed_base(3), k) for k in range(BUDGET.epochs)]
    assert (tmp_path / "runs" / "mine" / "seed_3" / results.DONE_FILE).exists()
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["methods"] == [
        {"name": "mine", "learner": "harness", "kwargs": {"description": "test loop", "eval_env": "SeedLog"},
         "params": {}}
    ]  # fmt: skip
    assert config["seeds"] == [3] and config["evaluation"] == {"epsilon": 0.0}
    assert main(["report", str(tmp_path)]) == 0
    assert "| mine | 1 |" in (tmp_path / "report.md").read_text()
    # a built-in method joins the same folder; both stay recorded
    assert main(["run", "catch24", "--budget", "smoke", "--out", str(tmp_path), "--only", "soc", "--no-progress"]) == 0
    config = json.loads((tmp_path / "config.json").read_text())
    assert {m["name"] for m in config["methods"]} == {"mine", "soc"} and config["seeds"] == [0, 3]
    assert {r["method"] for r in results.read_csv(tmp_path / "results.csv")} == {"mine", "soc"}


def test_a_killed_harness_run_resumes_after_its_stored_epochs(tmp_path):
    first = Harness("catch24", tmp_path, "mine", 0, CatchFlatEnv(size=24), "smoke")
    next(first.epochs()).evaluate(lambda obs: 0)  # then the process dies
    again = Harness("catch24", tmp_path, "mine", 0, CatchFlatEnv(size=24), "smoke")
    assert again.epochs_done == 1 and not again.finished
    assert [e.index for e in again.epochs() if e.evaluate(lambda obs: 0)] == list(range(1, BUDGET.epochs))
    again.finish()
    assert again.finished and len(again.rows) == BUDGET.epochs


def test_parallel_envs_are_evaluated_with_a_dict_policy(tmp_path):
    env = catch_v0.parallel_env(size=24)
    rows = run(Harness("catch24", tmp_path, "soc_mine", 0, env, "smoke"), lambda obs: {a: 1 for a in obs})
    assert all(r["episodes"] > 0 for r in rows)


def test_harness_misuse_is_refused(tmp_path):
    env = CatchFlatEnv(size=24)
    with pytest.raises(ValueError, match="method name"):
        Harness("catch24", tmp_path, "bad name", 0, env)
    with pytest.raises(ValueError, match="budget"):
        Harness("catch24", tmp_path, "m", 0, env, "huge")
    with pytest.raises(ValueError, match="unknown experiment"):
        Harness("catch99", tmp_path, "m", 0, env)
    with pytest.raises(ValueError, match="already belong"):
        Harness("catch24", tmp_path, "soc", 0, env)
    with pytest.raises(ValueError, match="seed"):
        Harness("catch24", tmp_path, "m", -1, env)
    with pytest.raises(TypeError, match="eval_env"):
        Harness("catch24", tmp_path, "m", 0, object())
    harness = Harness("catch24", tmp_path / "x", "m", 0, env, "smoke")
    with pytest.raises(ValueError, match="epochs are evaluated"):
        harness.finish()
    epochs = harness.epochs()
    epoch = next(epochs)
    epoch.evaluate(lambda obs: 0)
    with pytest.raises(ValueError, match="already evaluated"):
        epoch.evaluate(lambda obs: 0)
    next(epochs)  # epoch 1, not evaluated
    with pytest.raises(ValueError, match="without evaluate"):
        next(epochs)

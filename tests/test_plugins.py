"""soc-bench with learners it does not ship: --method, --method-kwargs, --only, entry points, failures."""

from __future__ import annotations

import json
import sys
import textwrap

import pytest

from baselines.bench.cli import main
from baselines.bench.registry import available_learners, check_kwargs, check_learner

PLUGIN = textwrap.dedent(
    '''
    """A third-party learner: uniformly random play on flat Catch, with exact checkpoints."""

    import os

    import numpy as np

    from baselines.common.checkpoint import load_checkpoint, save_checkpoint
    from baselines.common.evaluation import evaluate_flat
    from baselines.common.learner import Learner
    from baselines.common.seeding import evaluation_seed
    from soc_envs.envs.flat import CatchFlatEnv


    class RandomCatch(Learner):
        name = "random_catch"

        def __init__(self, seed=0, size=24, fail_at_steps=None):
            super().__init__(seed)
            self.size, self.fail_at_steps = size, fail_at_steps
            self.rng = np.random.default_rng(seed)
            self.env = CatchFlatEnv(size=size)
            self.env.reset(seed=seed)
            self.phase = 0

        def train(self, steps):
            if self.fail_at_steps is not None and self.env_steps >= self.fail_at_steps and not os.environ.get("FIXED"):
                raise RuntimeError("plugin bug")
            for _ in range(steps):
                _, _, terminated, truncated, _ = self.env.step(int(self.rng.integers(3)))
                if terminated or truncated:
                    self.env.reset()
            self.env_steps += steps

        def act(self, observation, explore=False):
            return int(self.rng.integers(3))

        def evaluate(self, steps):
            rng = np.random.default_rng(self.phase)
            seed = evaluation_seed(1_000_000 * (self.seed + 1), self.phase)
            self.phase += 1
            return evaluate_flat(CatchFlatEnv(size=self.size), lambda obs: int(rng.integers(3)), steps, seed)

        def save(self, path):
            state = {"seed": self.seed, "size": self.size, "fail": self.fail_at_steps, "steps": self.env_steps,
                     "phase": self.phase, "rng": self.rng.bit_generator.state, "env": self.env.state_dict()}
            save_checkpoint(path, self.name, state)

        @classmethod
        def load(cls, path):
            state = load_checkpoint(path, cls.name)
            learner = cls(state["seed"], state["size"], state["fail"])
            learner.env_steps, learner.phase = state["steps"], state["phase"]
            learner.rng.bit_generator.state = state["rng"]
            learner.env.load_state_dict(state["env"])
            return learner


    class SpecCatch(RandomCatch):
        """Builds its envs from the experiment's EnvSpec; declares the envs it supports."""

        name = "spec_catch"
        supported_envs = ("soc/catch-v0",)

        def __init__(self, seed=0, env=None):
            assert env is not None and env.id == "soc/catch-v0"
            super().__init__(seed, env.kwargs["size"])
            self.spec = env
            self.env = env.flat_env()
            self.env.reset(seed=seed)

        def save(self, path):
            save_checkpoint(path, self.name, {"seed": self.seed, "spec": dict(self.spec.kwargs)})

        @classmethod
        def load(cls, path):
            from baselines.bench.envs import EnvSpec

            state = load_checkpoint(path, cls.name)
            return cls(state["seed"], EnvSpec("soc/catch-v0", state["spec"]))


    class NotALearner:
        def train(self, steps):
            pass


    def make_random_catch(seed=0, **kwargs):
        return RandomCatch(seed, **kwargs)


    def make_nothing(seed=0):
        return object()
    '''
)


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """A module ``my_plugin`` on sys.path, as an installed third-party package would be."""
    root = tmp_path / "site"
    root.mkdir()
    (root / "my_plugin.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(root))
    yield root
    sys.modules.pop("my_plugin", None)


def run(*args: str) -> int:
    return main(["run", *args, "--no-progress"])


def test_a_plugin_runs_beside_built_in_methods_and_is_recorded(plugin, tmp_path, capsys):
    out = tmp_path / "out"
    status = run(
        "catch24", "--budget", "smoke", "--out", str(out), "--only", "soc,rnd",
        "--method", "rnd=my_plugin:RandomCatch", "--method-kwargs", 'rnd={"size": 24}',
    )  # fmt: skip
    assert status == 0
    rows = [json.loads(json.dumps(r)) for r in __import__("csv").DictReader((out / "results.csv").open())]
    assert {r["method"] for r in rows} == {"soc", "rnd"}
    config = json.loads((out / "config.json").read_text())
    assert {m["name"] for m in config["methods"]} == {"soc", "rnd"}
    assert next(m for m in config["methods"] if m["name"] == "rnd")["kwargs"] == {"size": 24}
    assert config["plugins"]["rnd"]["import"] == "my_plugin:RandomCatch"
    report = (out / "report.md").read_text()
    assert "| rnd |" in report and "my_plugin:RandomCatch" in report
    # the folder grows: the flat method later, the plugin kept in the record
    assert run("catch24", "--budget", "smoke", "--out", str(out), "--only", "flat") == 0
    config = json.loads((out / "config.json").read_text())
    assert {m["name"] for m in config["methods"]} == {"soc", "rnd", "flat"}
    # a different definition under the same name is refused
    assert run("catch24", "--budget", "smoke", "--out", str(out), "--method", "rnd=my_plugin:make_random_catch") == 2
    assert "other settings" in capsys.readouterr().err


def test_a_factory_is_a_learner_too(plugin, tmp_path):
    out = tmp_path / "out"
    assert (
        run(
            "catch24",
            "--budget",
            "smoke",
            "--out",
            str(out),
            "--only",
            "f",
            "--method",
            "f=my_plugin:make_random_catch",
        )
        == 0
    )
    assert (out / "runs" / "f" / "seed_0" / "done").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--method", "x=no_such_module:Foo"], "cannot import module 'no_such_module'"),
        (["--method", "x=my_plugin:Missing"], "has no attribute 'Missing'"),
        (["--method", "x=my_plugin:NotALearner"], "does not implement the learner contract"),
        (["--method", "soc=my_plugin:RandomCatch"], "already belong to catch24"),
        (["--method", "x=my_plugin:RandomCatch", "--method", "x=my_plugin:RandomCatch"], "given twice"),
        (["--method", "x=my_plugin:RandomCatch", "--method-kwargs", 'x={"bogus": 1}'], "bogus"),
        (["--method", "x=my_plugin:RandomCatch", "--method-kwargs", "x={not json"], "not valid JSON"),
        (["--method", "x=my_plugin:RandomCatch", "--method-kwargs", "x=[1]"], "JSON object"),
        (["--method-kwargs", 'soc={"lr": 1}'], "added with --method"),
        (["--method", "bad name=my_plugin:RandomCatch"], "must match"),
        (["--method", "x"], "NAME=module:Attribute"),
        (["--only", "nobody"], "unknown method"),
    ],
)
def test_bad_plugin_input_fails_before_any_run(plugin, tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert run("catch24", "--budget", "smoke", "--out", str(out), *args) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()  # nothing was written


def test_a_factory_returning_a_non_learner_fails_its_run_not_the_others(plugin, tmp_path, capsys):
    out = tmp_path / "out"
    status = run("catch24", "--budget", "smoke", "--out", str(out), "--only", "bad,good",
                 "--method", "bad=my_plugin:make_nothing", "--method", "good=my_plugin:RandomCatch")  # fmt: skip
    assert status == 1
    err = capsys.readouterr().err
    assert "bad/seed_0" in err and "without train" in (out / "runs" / "bad" / "seed_0" / "error.txt").read_text()
    assert (out / "runs" / "good" / "seed_0" / "done").exists()


def test_a_plugin_that_raises_mid_run_is_recorded_and_retried(plugin, tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    args = ("catch24", "--budget", "smoke", "--out", str(out), "--only", "soc,flaky",
            "--method", "flaky=my_plugin:RandomCatch", "--method-kwargs", 'flaky={"fail_at_steps": 200}')  # fmt: skip
    assert run(*args) == 1
    err = capsys.readouterr().err
    assert "1 run(s) failed: flaky/seed_0" in err
    error = out / "runs" / "flaky" / "seed_0" / "error.txt"
    assert "RuntimeError: plugin bug" in error.read_text()
    assert (out / "runs" / "soc" / "seed_0" / "done").exists()  # the other run finished
    assert len((out / "runs" / "flaky" / "seed_0" / "rows.csv").read_text().splitlines()) == 2  # epoch 0 kept
    monkeypatch.setenv("FIXED", "1")
    assert run(*args) == 0  # retried from its checkpoint after epoch 1
    assert not error.exists() and (out / "runs" / "flaky" / "seed_0" / "done").exists()


def test_entry_points_are_listed_and_usable(plugin, tmp_path, capsys):
    dist = plugin / "my_plugin-1.2.3.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-plugin\nVersion: 1.2.3\n")
    (dist / "entry_points.txt").write_text("[soc_envs.learners]\nrandom_catch = my_plugin:RandomCatch\n")
    (dist / "top_level.txt").write_text("my_plugin\n")
    infos = {info.name: info for info in available_learners()}
    assert infos["random_catch"].target == "my_plugin:RandomCatch"
    assert infos["random_catch"].origin == "entry point (my-plugin 1.2.3)"
    assert infos["soc_dqn"].origin == "built-in"
    assert main(["list", "--learners"]) == 0
    assert "random_catch" in capsys.readouterr().out
    out = tmp_path / "out"
    assert run("catch24", "--budget", "smoke", "--out", str(out), "--only", "r", "--method", "r=random_catch") == 0
    config = json.loads((out / "config.json").read_text())
    assert config["plugins"]["r"]["import"] == "my_plugin:RandomCatch"


def test_a_plugin_gets_the_experiments_env_and_may_refuse_other_envs(plugin, tmp_path, capsys):
    out = tmp_path / "out"
    assert (
        run("catch48", "--budget", "smoke", "--out", str(out), "--only", "s", "--method", "s=my_plugin:SpecCatch") == 0
    )
    assert json.loads((out / "config.json").read_text())["env"] == {"id": "soc/catch-v0", "kwargs": {"size": 48}}
    assert (
        main(["run", "pacboy", "--budget", "smoke", "--out", str(tmp_path / "pb"), "--method", "s=my_plugin:SpecCatch"])
        == 2
    )
    assert "supports ('soc/catch-v0',), not this experiment's env 'soc/pac-boy-v0'" in capsys.readouterr().err
    assert not (tmp_path / "pb").exists()
    bad = ["--method", "s=my_plugin:SpecCatch", "--method-kwargs", 's={"env": {"id": "x"}}']
    assert run("catch24", "--budget", "smoke", "--out", str(tmp_path / "e"), *bad) == 2
    assert "'env' is given by the experiment" in capsys.readouterr().err


def test_registry_checks_directly(plugin):
    check_learner("my_plugin:RandomCatch")
    check_kwargs("my_plugin:RandomCatch", {"size": 48})
    with pytest.raises(TypeError, match="nope"):
        check_kwargs("my_plugin:RandomCatch", {"nope": 1})
    with pytest.raises(ValueError, match="unknown learner 'nobody'"):
        check_learner("nobody")
    with pytest.raises(ValueError, match="must look like"):
        check_learner(":Foo")

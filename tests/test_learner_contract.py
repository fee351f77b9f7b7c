"""The learner contract (baselines.common.learner), checked on every learner the benchmark registers.

Each registered name has a tiny but real configuration in :data:`CASES`, built through
:func:`baselines.bench.registry.build_learner` (the benchmark's path). For each:

- save / load continues bit for bit: train until learning has started, evaluate, save,
  load (a re-save equals the file), train both the loaded and the original further:
  their checkpoints (the state trees of :func:`baselines.common.checkpoint.load_checkpoint`,
  arrays with their dtypes, NaN equal to NaN), their evaluation results and their actions
  on a fixed observation are equal;
- ``evaluate`` returns an :class:`EvalResult` with the declared fields and types, and
  evaluating leaves training alone;
- bad arguments (``train(-1)``, ``train(1.5)``, ``train("3")``, ``evaluate(-1)``) raise
  ValueError / TypeError before anything runs: the learner stays equal to a twin that
  never saw the call;
- ``load`` of a missing, truncated, corrupted or another learner's file raises
  :class:`baselines.common.checkpoint.CheckpointError` (one line naming the file).

A learner added to the registry without an entry in :data:`CASES` fails
``test_every_registered_learner_has_a_case``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import soc_envs  # noqa: F401  (registers the Gymnasium ids)
from baselines.bench.registry import LEARNERS, TORCH_LEARNERS, build_learner, learner_class
from baselines.common.checkpoint import CheckpointError, load_checkpoint
from baselines.common.learner import EvalResult, Learner
from soc_envs import catch_v0, falling_fruit_v0, fruit_collection_v0, pac_boy_v0

CHECKPOINT = "x.ckpt"


def _dqn_config(**overrides: Any) -> Any:
    from baselines.dqn.agent import DQNConfig

    # updates from step 50 on, target syncs every 20 transitions, epsilon still annealing
    return DQNConfig(**{"learning_starts": 50, "buffer_size": 500, "target_update": 20, **overrides})


def _catch_screen(size: int) -> Callable[[], Any]:
    return lambda: gym.make("soc_envs/Catch-v0", size=size).reset(seed=5)[0]


def _parallel_obs(module: Any, **kwargs: Any) -> Callable[[], Any]:
    return lambda: module.parallel_env(**kwargs).reset(seed=5)[0]


def _dqn_agents_updated(learner: Any) -> bool:
    return all(agent.updates > 0 for agent in learner.agents.values())


@dataclass(frozen=True)
class Case:
    """A registered learner's contract-test configuration.

    Attributes:
        kwargs: the ``build_learner`` keyword arguments (besides ``seed`` and ``device``).
        train_steps: training steps before the save (learning has started by then).
        more_steps: training steps of the loaded and of the original learner after it.
        eval_steps: evaluation steps (enough to complete an episode).
        observation: a fixed observation of the learner's public view, for ``act``.
        learned: whether at least one update happened (called after ``train_steps``).
        explore: whether ``act(explore=True)`` is allowed (SoC Q-value agents refuse it).
        pac_boy: a Pac-Boy learner (``upper_bound`` is a float, else None).
        pretrain_steps: ``build_learner``'s pre-training steps (with a ``pretrain`` kwarg).
        wall_clock: a regular expression of the checkpoint tree paths that hold wall-clock
            times (logging only, e.g. SB3's Monitor): not compared.
        slow: the case takes more than about 30 s.
        seed: the learner's seed.
    """

    kwargs: dict[str, Any]
    train_steps: int
    more_steps: int
    eval_steps: int
    observation: Callable[[], Any]
    learned: Callable[[Any], bool]
    explore: bool = True
    pac_boy: bool = False
    pretrain_steps: int = 0
    wall_clock: str | None = None
    slow: bool = False
    seed: int = 3


SB3_WALL_CLOCK = r"/t_start$|/episode_times\[\d+\]$|/ep_info_buffer\[\d+\]/t$"
"""SB3's Monitor and episode-info buffer: the wall-clock start and the episodes' elapsed seconds."""

CASES: dict[str, Case] = {
    "soc_tabular": Case(
        {"num_envs": 2, "max_steps": 40, "pretrain": "both"},  # the pre-training state is saved too
        train_steps=200,
        more_steps=100,
        eval_steps=100,
        observation=_parallel_obs(pac_boy_v0, action_type="q_values"),
        learned=lambda learner: bool(learner.fruit_q.any() and learner.ghost_q.any()),
        explore=False,
        pac_boy=True,
        pretrain_steps=100,
    ),
    "linear": Case(
        {"max_steps": 40, "epsilon_anneal_steps": 1_000},
        train_steps=200,
        more_steps=100,
        eval_steps=100,
        observation=lambda: gym.make("soc_envs/PacBoy-v0", obs_type="features").reset(seed=5)[0],
        learned=lambda learner: bool(learner.weights.any()),
        pac_boy=True,
    ),
    "linear_catch": Case(
        {"size": 10, "epsilon_anneal_steps": 500},
        train_steps=157,
        more_steps=100,
        eval_steps=50,
        observation=_catch_screen(10),
        learned=lambda learner: bool(learner.weights.any()),
    ),
    # SB3 steps must be multiples of train_freq (Catch: 4, Pac-Boy: 1)
    "dqn_clipped": Case(
        {"env": "catch", "size": 24, "learning_starts": 50, "buffer_size": 500, "target_update": 20},
        train_steps=100,
        more_steps=60,
        eval_steps=50,
        observation=_catch_screen(24),
        learned=lambda learner: learner.model._n_updates > 0,
        wall_clock=SB3_WALL_CLOCK,
    ),
    "dqn_scaled": Case(
        {"env": "pac_boy", "learning_starts": 50, "buffer_size": 500, "target_update": 20},
        train_steps=83,
        more_steps=40,
        eval_steps=310,  # Pac-Boy episodes last up to 300 steps
        observation=lambda: gym.make("soc_envs/PacBoy-v0").reset(seed=5)[0],
        learned=lambda learner: learner.model._n_updates > 0,
        wall_clock=SB3_WALL_CLOCK,
        pac_boy=True,
    ),
    "soc_dqn": Case(
        {"size": 24, "asi": 2, "comm_penalty": 0.01, "config": _dqn_config(epsilon_anneal_steps=200)},
        train_steps=157,  # mid-episode and mid-interval
        more_steps=100,
        eval_steps=50,
        observation=_parallel_obs(catch_v0, size=24, asi=2, comm_penalty=0.01),
        learned=_dqn_agents_updated,
    ),
    "flat_dqn": Case(
        {"size": 24, "config": _dqn_config(epsilon_anneal_steps=200)},
        train_steps=157,
        more_steps=100,
        eval_steps=50,
        observation=_catch_screen(24),
        learned=_dqn_agents_updated,
    ),
    "flat_dqn_seeds": Case(
        {"size": 24, "num_seeds": 2, "config": _dqn_config(epsilon_anneal_steps=200)},
        train_steps=157,
        more_steps=100,
        eval_steps=50,
        observation=_catch_screen(24),
        learned=lambda learner: learner.agent.updates > 0,
    ),
    "fruit_q": Case(
        {"num_fruits": 2, "decomposition": "per_fruit", "aggregator": "max", "share_tables": False, "num_envs": 2},
        train_steps=300,
        more_steps=200,
        eval_steps=250,
        observation=_parallel_obs(fruit_collection_v0, num_fruits=2),
        learned=lambda learner: any(table.any() for table in learner.q_tables().values()),
        explore=False,
    ),
    "falling_fruit_q": Case(
        {
            "decomposition": "cyclic",
            "schedule": "coordinate_descent",
            "phase_steps": 100,  # the save falls inside the second phase
            "lr_decay": 0.7,
            "num_envs": 2,
        },
        train_steps=160,
        more_steps=100,
        eval_steps=50,
        observation=_parallel_obs(falling_fruit_v0, decomposition="cyclic"),
        learned=lambda learner: any(table.any() for table in learner.q_tables().values()),
    ),
}
"""Registered learner name -> its contract-test configuration."""

FOREIGN = {
    "soc_tabular": "linear",
    "linear": "soc_tabular",
    "linear_catch": "flat_dqn",
    "dqn_clipped": "flat_dqn",
    "dqn_scaled": "flat_dqn",
    "soc_dqn": "flat_dqn",
    "flat_dqn": "flat_dqn_seeds",
    "flat_dqn_seeds": "flat_dqn",
    "fruit_q": "falling_fruit_q",
    "falling_fruit_q": "fruit_q",
}
"""Whose checkpoint each learner's ``load`` must refuse: a sibling's (same env or same base class).

Not dqn_clipped <-> dqn_scaled: one class, whose checkpoint records the variant.
"""


def _names() -> list[Any]:
    """Every registered name, ``slow``-marked where its case is slow (a name with no case still runs, and fails)."""
    return [
        pytest.param(name, marks=[pytest.mark.slow] if name in CASES and CASES[name].slow else [])
        for name in sorted(LEARNERS)
    ]


pytestmark = pytest.mark.filterwarnings(
    # the paper's parallel schedule on the cyclic SoC Catch model warns by design
    "ignore::baselines.common.training_schedule.CyclicParallelWarning"
)


def _build(name: str) -> Learner:
    case = CASES[name]
    if name in TORCH_LEARNERS:
        import torch

        torch.set_num_threads(1)  # a small net: one thread is the fastest, and the cores are shared
    return build_learner(name, case.kwargs, seed=case.seed, device="cpu", pretrain_steps=case.pretrain_steps)


def _trained(name: str) -> Learner:
    learner = _build(name)
    learner.train(CASES[name].train_steps)
    return learner


# -- comparing results, actions and checkpoint trees bit for bit ---------------------------------
def assert_same_tree(got: Any, expected: Any, where: str = "", skip: str | None = None) -> None:
    """Equal through dicts, lists and tuples; arrays with their dtype, NaN equal to NaN; generators by state.

    ``skip``: a regular expression of the paths (``where/key[i]...``) whose values are not compared.
    """
    if skip is not None and re.search(skip, where):
        return
    assert type(got) is type(expected), f"{where}: {type(got).__name__} vs {type(expected).__name__}"
    if isinstance(expected, dict):
        assert list(got) == list(expected), f"{where}: keys {list(got)} vs {list(expected)}"
        for key in expected:
            assert_same_tree(got[key], expected[key], f"{where}/{key}", skip)
    elif isinstance(expected, (list, tuple)):
        assert len(got) == len(expected), f"{where}: length {len(got)} vs {len(expected)}"
        for i, (g, e) in enumerate(zip(got, expected, strict=True)):
            assert_same_tree(g, e, f"{where}[{i}]", skip)
    elif isinstance(expected, np.random.Generator):
        assert_same_tree(got.bit_generator.state, expected.bit_generator.state, f"{where}.state")
    elif isinstance(expected, EvalResult):
        assert_same_tree(dataclasses.asdict(got), dataclasses.asdict(expected), where)
    elif isinstance(expected, (np.ndarray, np.generic)) or type(expected).__module__.startswith("torch"):
        got, expected = _as_array(got), _as_array(expected)
        assert got.dtype == expected.dtype, f"{where}: dtype {got.dtype} vs {expected.dtype}"
        assert got.shape == expected.shape, f"{where}: shape {got.shape} vs {expected.shape}"
        assert np.array_equal(got, expected, equal_nan=got.dtype.kind in "fc"), f"{where}: {got!r} vs {expected!r}"
    elif isinstance(expected, float):
        assert got == expected or (math.isnan(got) and math.isnan(expected)), f"{where}: {got!r} vs {expected!r}"
    else:
        assert got == expected, f"{where}: {got!r} vs {expected!r}"


def _as_array(value: Any) -> np.ndarray:
    if type(value).__module__.startswith("torch"):
        return value.detach().cpu().numpy()
    return np.asarray(value)


def _tree(path: Path) -> tuple[str, Any]:
    """(the learner its header names, the state tree) of the checkpoint at ``path``.

    The header's learner is the checkpoint's kind, the class's (SB3's two variants share one).
    """
    assert zipfile.is_zipfile(path), f"{path} is not a baselines.common.checkpoint file (not a zip)"
    with zipfile.ZipFile(path) as archive:
        assert "checkpoint.json" in archive.namelist(), f"{path} is not a baselines.common.checkpoint file"
        header = json.loads(archive.read("checkpoint.json"))
    return header["learner"], load_checkpoint(path, header["learner"])


def _assert_same_learner(got: Learner, expected: Learner, name: str, tmp_path: Path, label: str) -> None:
    """Equal checkpoints (re-saved), then equal evaluations and actions."""
    case = CASES[name]
    assert type(got) is type(expected) and got.env_steps == expected.env_steps
    got.save(tmp_path / f"{label}_got.ckpt")
    expected.save(tmp_path / f"{label}_expected.ckpt")
    got_tree, expected_tree = _tree(tmp_path / f"{label}_got.ckpt"), _tree(tmp_path / f"{label}_expected.ckpt")
    assert_same_tree(got_tree, expected_tree, "checkpoint", skip=case.wall_clock)
    assert_same_tree(got.evaluate(case.eval_steps), expected.evaluate(case.eval_steps), "evaluate")
    observation = case.observation()
    assert_same_tree(got.act(observation), expected.act(observation), "act")
    if case.explore:
        assert_same_tree(got.act(observation, explore=True), expected.act(observation, explore=True), "act(explore)")


# -- the tests -----------------------------------------------------------------------------------
def test_every_registered_learner_has_a_case():
    assert sorted(CASES) == sorted(LEARNERS), "add a Case for each new learner (and drop removed ones)"
    assert set(FOREIGN) == set(LEARNERS) and all(FOREIGN[n] != n and FOREIGN[n] in LEARNERS for n in FOREIGN)


@pytest.mark.parametrize("name", _names())
def test_built_through_the_registry(name):
    learner = _build(name)
    assert type(learner) is learner_class(name)
    assert isinstance(learner, Learner)
    assert learner.name == name and learner.seed == CASES[name].seed and learner.env_steps == 0


@pytest.mark.parametrize("name", _names())
def test_save_load_continues_bit_for_bit(name, tmp_path):
    case = CASES[name]
    original = _trained(name)
    assert original.env_steps == case.train_steps
    assert case.learned(original), "no update happened yet: raise train_steps"
    original.evaluate(case.eval_steps)  # the evaluation phase counter is part of the state
    original.save(tmp_path / CHECKPOINT)
    assert [p.name for p in tmp_path.iterdir()] == [CHECKPOINT]  # written atomically: no temp file left
    loaded = learner_class(name).load(tmp_path / CHECKPOINT)
    assert type(loaded) is type(original) and loaded.name == name
    assert loaded.env_steps == case.train_steps
    # a loaded learner saves what it loaded
    loaded.save(tmp_path / "resaved.ckpt")
    assert_same_tree(_tree(tmp_path / "resaved.ckpt"), _tree(tmp_path / CHECKPOINT), "resaved", skip=case.wall_clock)
    for learner in (original, loaded):
        learner.train(case.more_steps)
    _assert_same_learner(loaded, original, name, tmp_path, "continued")


@pytest.mark.parametrize("name", _names())
def test_evaluate_returns_the_declared_result(name):
    case = CASES[name]
    result = _trained(name).evaluate(case.eval_steps)
    assert type(result) is EvalResult
    assert [f.name for f in dataclasses.fields(result)] == [
        "score",
        "steps_per_episode",
        "episodes",
        "upper_bound",
        "extra",
    ]
    assert type(result.score) is float and type(result.steps_per_episode) is float
    assert type(result.episodes) is int and result.episodes >= 1  # eval_steps complete an episode
    assert not math.isnan(result.score) and result.steps_per_episode >= 1.0
    if case.pac_boy:
        assert type(result.upper_bound) is float and not math.isnan(result.upper_bound)
    else:
        assert result.upper_bound is None
    assert type(result.extra) is dict
    assert all(type(k) is str and type(v) is float for k, v in result.extra.items()), result.extra


@pytest.mark.parametrize("name", _names())
def test_evaluation_leaves_training_alone(name, tmp_path):
    """Evaluating between two training calls changes nothing but the evaluation phase counter."""
    case = CASES[name]
    evaluated, plain = _trained(name), _trained(name)
    evaluated.evaluate(case.eval_steps)
    evaluated.train(case.more_steps)
    plain.train(case.more_steps)
    plain.evaluate(case.eval_steps)  # both have had one evaluation phase now
    _assert_same_learner(evaluated, plain, name, tmp_path, "evaluated")


BAD_CALLS: dict[str, Callable[[Learner], Any]] = {
    "train(-1)": lambda learner: learner.train(-1),
    "train(1.5)": lambda learner: learner.train(1.5),
    "train('3')": lambda learner: learner.train("3"),
    "evaluate(-1)": lambda learner: learner.evaluate(-1),
}


@pytest.mark.parametrize("call", list(BAD_CALLS))
@pytest.mark.parametrize("name", _names())
def test_bad_arguments_raise_before_anything_runs(name, call, tmp_path):
    learner, twin = _trained(name), _trained(name)
    with pytest.raises((ValueError, TypeError)):
        BAD_CALLS[call](learner)
    assert learner.env_steps == twin.env_steps
    _assert_same_learner(learner, twin, name, tmp_path, "after")


@pytest.fixture(scope="module")
def foreign_checkpoints(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("foreign")
    paths = {}
    for other in sorted(set(FOREIGN.values())):
        learner = _build(other)
        learner.train(CASES[other].train_steps)
        paths[other] = folder / f"{other}.ckpt"
        learner.save(paths[other])
    return paths


@pytest.mark.parametrize("bad", ["missing", "truncated", "corrupted", "foreign"])
@pytest.mark.parametrize("name", _names())
def test_load_refuses_a_bad_file(name, bad, tmp_path, foreign_checkpoints):
    cls = learner_class(name)
    path = tmp_path / CHECKPOINT
    if bad == "truncated":
        _trained(name).save(path)
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif bad == "corrupted":  # one byte flipped in the middle (array data: its CRC no longer matches)
        _trained(name).save(path)
        data = bytearray(path.read_bytes())
        data[len(data) // 2] ^= 0xFF
        path.write_bytes(bytes(data))
    elif bad == "foreign":
        path = foreign_checkpoints[FOREIGN[name]]
    with pytest.raises(CheckpointError) as error:
        cls.load(path)
    assert str(path) in str(error.value) and "\n" not in str(error.value)

"""Env state as plain data: ``state_dict`` / ``load_state_dict`` continue bit for bit, reject foreign states.

Every env of the suite (the parallel envs through their shared base, and the flat views)
is played, its state taken (mid-episode, after the episode ended, before any reset), the
original played on, and a fresh env restored from the state (directly, or through a
checkpoint file) must replay exactly what the original did.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bitwise import assert_same as _assert_same
from gymnasium import spaces

from baselines.common.checkpoint import load_checkpoint, save_checkpoint
from soc_envs import catch_v0, falling_fruit_v0, fruit_collection_v0, pac_boy_v0
from soc_envs.aggregators import Projection, SumQ
from soc_envs.core.catch import CatchConfig
from soc_envs.envs.catch import CATCH_FIELDS, catch_config
from soc_envs.envs.flat import CatchFlatEnv, PacBoyFlatEnv

PARALLEL: dict[str, Callable[[], Any]] = {
    "catch-asi2-penalty": lambda: catch_v0.parallel_env(size=10, asi=2, comm_penalty=0.05),
    "catch-epsilon": lambda: catch_v0.parallel_env(size=8, bbox=5, aggregator=Projection(epsilon=0.3)),
    "pac_boy-index": lambda: pac_boy_v0.parallel_env(max_cycles=40),
    "pac_boy-one_hot": lambda: pac_boy_v0.parallel_env(obs_type="one_hot", max_cycles=40),
    "pac_boy-q-epsilon": lambda: pac_boy_v0.parallel_env(aggregator=SumQ(epsilon=0.2), max_cycles=40),
    "fruits": lambda: fruit_collection_v0.parallel_env(num_fruits=3, size=5, max_cycles=30),
    "fruit_axes": lambda: fruit_collection_v0.parallel_env(decomposition="axes", size=5, max_cycles=30),
    "falling_fruit": lambda: falling_fruit_v0.parallel_env(decomposition="cyclic", width=6, height=6),
}
FLAT: dict[str, Callable[[], Any]] = {
    "catch": lambda: CatchFlatEnv(size=10),
    "pac_boy-features": lambda: PacBoyFlatEnv(obs_type="features", max_cycles=40),
    "pac_boy-image": lambda: PacBoyFlatEnv(max_cycles=40),
}
WHEN = ("mid_episode", "episode_ended", "before_reset")


def assert_same(got: Any, expected: Any, where: str = "") -> None:
    """:func:`bitwise.assert_same` through lists too; Python ints (generator states: 128 bits) by value."""
    if isinstance(expected, list | tuple):
        assert type(got) is type(expected) and len(got) == len(expected), where
        for i, (g, e) in enumerate(zip(got, expected, strict=True)):
            assert_same(g, e, f"{where}[{i}]")
    elif isinstance(expected, dict):
        assert type(got) is dict and got.keys() == expected.keys(), where
        for key in expected:
            assert_same(got[key], expected[key], f"{where}/{key}")
    elif expected is None or type(expected) in (int, str, bool):
        assert type(got) is type(expected) and got == expected, f"{where}: {got!r} vs {expected!r}"
    else:
        _assert_same(got, expected, where)


def _random_action(space: spaces.Space, rng: np.random.Generator) -> Any:
    if isinstance(space, spaces.Discrete):
        return int(rng.integers(space.n))
    return rng.standard_normal(space.shape).astype(space.dtype)


def _sample(space: spaces.Space) -> Any:
    """``space.sample()`` once the test has seeded the space (an unseeded one would seed itself at random)."""
    return None if space._np_random is None else space.sample()  # noqa: SLF001


# -- playing an env: every output recorded, the actions from the test's own generator ------
def _play_parallel(env: Any, steps: int, rng: np.random.Generator) -> list:
    """``steps`` calls of step (or reset, when the episode has ended); their outputs."""
    out = []
    for _ in range(steps):
        if not env.agents:
            out.append(env.reset())
            continue
        actions = {a: _random_action(env.action_space(a), rng) for a in env.agents}
        out.append(env.step(actions))
        out.append({a: _sample(env.action_space(a)) for a in env.agents[:2]})  # the spaces' own streams
    return out


def _play_flat(env: Any, steps: int, rng: np.random.Generator) -> list:
    out, done = [], env._done  # noqa: SLF001 - the view's own flag
    for _ in range(steps):
        if done:
            out.append(env.reset())
            done = False
            continue
        result = env.step(int(rng.integers(env.action_space.n)))
        done = result[2] or result[3]
        out.append((*result, _sample(env.action_space)))
    return out


def _advance(env: Any, when: str, play: Callable, rng: np.random.Generator, flat: bool) -> None:
    """Bring a fresh env to the moment ``when``."""
    if when == "before_reset":
        return
    env.reset(seed=5)
    if flat:
        env.action_space.seed(11)
    else:
        for agent in env.possible_agents:
            env.action_space(agent).seed(11)
    play(env, 25, rng)  # crosses at least one episode end for every case
    if flat:
        while env._done:  # noqa: SLF001 - mid-episode: not at an episode's end
            env.reset()
        if when == "episode_ended":
            while not env._done:  # noqa: SLF001
                env.step(int(rng.integers(env.action_space.n)))
    else:
        while not env.agents:
            env.reset()
        if when == "episode_ended":
            while env.agents:
                env.step({a: _random_action(env.action_space(a), rng) for a in env.agents})


def _continues_exactly(make: Callable, play: Callable, when: str, tmp_path: Path | None, flat: bool) -> None:
    original = make()
    rng = np.random.default_rng(1)
    _advance(original, when, play, rng, flat)
    state = original.state_dict()
    if tmp_path is not None:
        save_checkpoint(tmp_path / "env.ckpt", "env", state)
        state = load_checkpoint(tmp_path / "env.ckpt", "env")
    policy_state = rng.bit_generator.state
    if when == "before_reset":
        original.reset(seed=7)
    expected = play(original, 60, rng)  # taking the state was a snapshot: playing on does not change it
    restored = make()
    restored.load_state_dict(state)
    rng.bit_generator.state = policy_state
    if when == "before_reset":
        restored.reset(seed=7)
    assert_same(play(restored, 60, rng), expected)


@pytest.mark.parametrize("when", WHEN)
@pytest.mark.parametrize("name", PARALLEL)
def test_parallel_env_continues_bit_for_bit(name, when):
    _continues_exactly(PARALLEL[name], _play_parallel, when, None, flat=False)


@pytest.mark.parametrize("when", WHEN)
@pytest.mark.parametrize("name", FLAT)
def test_flat_view_continues_bit_for_bit(name, when):
    _continues_exactly(FLAT[name], _play_flat, when, None, flat=True)


@pytest.mark.parametrize("when", ["mid_episode", "episode_ended"])
@pytest.mark.parametrize("name", ["catch-asi2-penalty", "pac_boy-one_hot", "falling_fruit"])
def test_parallel_state_survives_a_checkpoint_file(name, when, tmp_path):
    _continues_exactly(PARALLEL[name], _play_parallel, when, tmp_path, flat=False)


@pytest.mark.parametrize("name", FLAT)
def test_flat_state_survives_a_checkpoint_file(name, tmp_path):
    _continues_exactly(FLAT[name], _play_flat, "mid_episode", tmp_path, flat=True)


def test_state_is_plain_data():
    def walk(value: Any, where: str) -> None:
        if isinstance(value, dict):
            for key, item in value.items():
                assert isinstance(key, str), where
                walk(item, f"{where}.{key}")
        elif isinstance(value, list):
            for i, item in enumerate(value):
                walk(item, f"{where}[{i}]")
        else:
            assert value is None or type(value) in (bool, int, float, str, np.ndarray), (where, type(value))

    for make in (*PARALLEL.values(), *FLAT.values()):
        env = make()
        walk(env.state_dict(), "before reset")
        env.reset(seed=0)
        walk(env.state_dict(), type(env).__name__)


def test_loading_in_place_keeps_the_generator_objects():
    original, used = catch_v0.parallel_env(size=10), catch_v0.parallel_env(size=10)
    original.reset(seed=1)
    used.reset(seed=2)
    generator = used.np_random
    used.load_state_dict(original.state_dict())
    assert used.np_random is generator
    action = {"high_0": 0, "low_0": 2}
    assert_same(used.step(action), original.step(action))

    flat, used_flat = CatchFlatEnv(size=10), CatchFlatEnv(size=10)
    flat.reset(seed=1)
    used_flat.reset(seed=2)
    generator = used_flat.np_random
    used_flat.load_state_dict(flat.state_dict())
    assert used_flat.np_random is generator
    assert_same(used_flat.step(0), flat.step(0))


def test_a_state_from_before_the_first_reset_undoes_the_reset():
    env = pac_boy_v0.parallel_env()
    fresh = env.state_dict()
    env.reset(seed=3)
    env.load_state_dict(fresh)
    assert env.agents == [] and env.np_random is None
    with pytest.raises(ValueError, match="before reset"):
        env.step({})


# -- foreign or broken states: ValueError, nothing changed -----------------------------------
def _catch_state(**kwargs: Any) -> dict:
    env = catch_v0.parallel_env(**kwargs)
    env.reset(seed=0)
    return env.state_dict()


@pytest.mark.parametrize(
    ("make", "state", "match"),
    [
        (lambda: catch_v0.parallel_env(size=10), lambda: _catch_state(size=12), "size: 12 vs this env's 10"),
        (lambda: catch_v0.parallel_env(size=10), lambda: _catch_state(size=10, asi=3), "asi"),
        (lambda: catch_v0.parallel_env(size=10), lambda: _catch_state(size=10, aggregator="sum"), "aggregator"),
        (lambda: pac_boy_v0.parallel_env(), lambda: _catch_state(size=10), "env: 'catch_v0'"),
        (lambda: PacBoyFlatEnv(), lambda: PacBoyFlatEnv(obs_type="features").state_dict(), "obs_type"),
        (lambda: CatchFlatEnv(size=10), lambda: _catch_state(size=10), "CatchFlatEnv"),
        (lambda: CatchFlatEnv(size=10), lambda: [1, 2], "not an env state"),
    ],
)
def test_a_state_of_another_env_or_config_raises(make, state, match):
    env = make()
    env.reset(seed=4)
    before = env.state_dict()
    with pytest.raises(ValueError, match=match):
        env.load_state_dict(state())
    assert_same(env.state_dict(), before)


def _broken(part: str) -> Callable[[dict], None]:
    def pac_boy_ghosts(state: dict) -> None:
        state["core"]["state"]["ghosts"] = np.zeros((1, 3), dtype=np.int64)

    def catch_one(state: dict) -> None:
        state["core"]["one"] = state["core"]["one"][:5]

    def uniforms(state: dict) -> None:
        state["uniforms"]["position"] = np.array([10_000])

    def agents(state: dict) -> None:
        state["agents"] = ["nobody"]

    def missing(state: dict) -> None:
        del state["spaces"]

    return {"pac_boy_ghosts": pac_boy_ghosts, "catch_one": catch_one, "uniforms": uniforms, "agents": agents,
            "missing": missing}[part]  # fmt: skip


@pytest.mark.parametrize(
    ("name", "part"),
    [
        ("pac_boy-index", "pac_boy_ghosts"),
        ("catch-asi2-penalty", "catch_one"),
        ("catch-asi2-penalty", "uniforms"),
        ("fruits", "agents"),
        ("falling_fruit", "missing"),
    ],
)
def test_a_broken_state_raises_before_changing_anything(name, part):
    make = PARALLEL[name]
    source, env, twin = make(), make(), make()
    source.reset(seed=8)
    env.reset(seed=9)
    twin.reset(seed=9)
    state = source.state_dict()
    _broken(part)(state)
    with pytest.raises(ValueError):
        env.load_state_dict(state)
    rng = np.random.default_rng(0)
    expected = _play_parallel(twin, 30, np.random.default_rng(0))
    assert_same(_play_parallel(env, 30, rng), expected)


# -- one Catch config object -------------------------------------------------------------------
def test_catch_envs_take_a_whole_config():
    config = CatchConfig(size=12, asi=3, comm_reward=0.5, comm_penalty=0.01, bbox=7)
    by_config = catch_v0.parallel_env(config=config)
    by_keywords = catch_v0.parallel_env(size=12, asi=3, comm_reward=0.5, comm_penalty=0.01, bbox=7)
    assert by_config.config == by_keywords.config == config
    assert_same(by_config.reset(seed=2), by_keywords.reset(seed=2))
    flat = CatchFlatEnv(config=CatchConfig(size=12, max_steps=5))
    assert flat.observation_space.shape == (1, 12, 12) and flat.config.max_steps == 5
    assert catch_v0.parallel_env(config=CatchConfig(max_steps=4)).max_cycles == 4


@pytest.mark.parametrize(
    ("make", "error", "match"),
    [
        (lambda: catch_v0.parallel_env(config=CatchConfig(), size=12), ValueError, "not both"),
        (lambda: catch_v0.parallel_env(config=CatchConfig(), max_cycles=3), ValueError, "not both"),
        (lambda: CatchFlatEnv(config=CatchConfig(), size=12), ValueError, "not both"),
        (lambda: catch_v0.parallel_env(config={"size": 12}), TypeError, "CatchConfig"),
        (lambda: catch_config(sise=12), TypeError, "unknown Catch parameter"),
    ],
)
def test_catch_config_errors(make, error, match):
    with pytest.raises(error, match=match):
        make()


def test_catch_config_defaults_are_catch_configs():
    assert catch_config() == CatchConfig() == catch_v0.parallel_env().config == CatchFlatEnv().config
    assert set(CATCH_FIELDS) >= {"size", "asi", "comm_reward", "comm_penalty", "bbox", "high_gamma", "low_gamma"}

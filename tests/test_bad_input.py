"""Bad input: the documented error, a message that names the problem, and an env that is left untouched.

Every rejected call is made on one env of a pair of twins seeded alike; the other never sees
it. Both then go on with the same actions (to the end of the episode and through a seedless
reset into the next one) and must give the same observations, rewards, ends and infos.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces

import soc_envs  # noqa: F401 - registers the flat envs
from baselines.common import checks
from soc_envs import aggregators, catch_v0, falling_fruit_v0, fruit_collection_v0, pac_boy_v0
from soc_envs.core._validate import check_float
from soc_envs.core.catch import CatchConfig
from soc_envs.core.falling_fruit import FallingFruitConfig
from soc_envs.core.fruit_collection import FruitCollectionConfig
from soc_envs.core.pac_boy import PacBoyConfig
from soc_envs.envs.flat import CatchFlatEnv, PacBoyFlatEnv

SEED = 17
# the env's messages call the truncation max_steps (the core's name); see test_max_cycles_errors_name_max_cycles
MAX_CYCLES_LOW = r"max_(cycles|steps) must be >= 1"
MAX_CYCLES_TYPE = r"max_(cycles|steps) must be an int"

PARALLEL: dict[str, Callable[[], Any]] = {
    "catch": lambda: catch_v0.parallel_env(size=8, bbox=5),
    "catch_sum": lambda: catch_v0.parallel_env(size=8, bbox=5, aggregator="sum"),
    "pac_boy": lambda: pac_boy_v0.parallel_env(max_cycles=10),
    "pac_boy_q": lambda: pac_boy_v0.parallel_env(action_type="q_values", max_cycles=10),
    "fruits": lambda: fruit_collection_v0.parallel_env(num_fruits=3, max_cycles=10),
    "fruits_vote": lambda: fruit_collection_v0.parallel_env(num_fruits=3, aggregator="majority_vote", max_cycles=10),
    "fruit_axes": lambda: fruit_collection_v0.parallel_env(decomposition="axes", max_cycles=10),
    "falling": lambda: falling_fruit_v0.parallel_env(),
    "falling_cyclic": lambda: falling_fruit_v0.parallel_env(decomposition="cyclic", height=6),
}
AEC: dict[str, Callable[[], Any]] = {
    "catch": lambda: catch_v0.env(size=8, bbox=5),
    "catch_sum": lambda: catch_v0.env(size=8, bbox=5, aggregator="sum"),
    "pac_boy": lambda: pac_boy_v0.env(max_cycles=4),
    "pac_boy_q": lambda: pac_boy_v0.env(action_type="q_values", max_cycles=4),
    "fruits": lambda: fruit_collection_v0.env(num_fruits=3, max_cycles=6),
    "fruit_axes": lambda: fruit_collection_v0.env(decomposition="axes", max_cycles=6),
    "fruits_vote": lambda: fruit_collection_v0.env(num_fruits=3, aggregator="majority_vote", max_cycles=6),
    "falling": lambda: falling_fruit_v0.env(height=6),
    "falling_cyclic": lambda: falling_fruit_v0.env(decomposition="cyclic", height=6),
}


def _make_flat(env_id: str, unwrapped: bool, **kwargs: Any):
    env = gymnasium.make(env_id, **kwargs)
    return env.unwrapped if unwrapped else env


FLAT: dict[str, Callable[[], Any]] = {
    # size 15, not smaller: see test_flat_catch_accepts_every_documented_size
    "catch": lambda: _make_flat("soc_envs/Catch-v0", False, size=15),
    "catch_unwrapped": lambda: _make_flat("soc_envs/Catch-v0", True, size=15),
    "pac_boy": lambda: _make_flat("soc_envs/PacBoy-v0", False, max_cycles=10),
    "pac_boy_unwrapped": lambda: _make_flat("soc_envs/PacBoy-v0", True, max_cycles=10),
}


# -- deterministic actions and traces ------------------------------------------------------------


def good_action(space: spaces.Space, key: int) -> Any:
    """A valid action for ``space`` that depends only on ``key``."""
    if isinstance(space, spaces.Discrete):
        return int(space.start + (key * 7 + 3) % space.n)
    return np.sin(np.arange(space.shape[0]) * 1.3 + key * 0.7).astype(np.float32)


def joint_action(env, t: int) -> dict[str, Any]:
    return {a: good_action(env.action_space(a), env.possible_agents.index(a) + 5 * t) for a in env.agents}


def same(a: Any, b: Any) -> bool:
    """Deep equality of nested dicts / tuples / lists / arrays / scalars (arrays: same dtype and values)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return type(a) is type(b) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
    return type(a) is type(b) and a == b


def parallel_trace(env, t0: int, episodes: int = 2) -> list:
    """Play to the end of this episode, then ``episodes - 1`` more after seedless resets."""
    trace = []
    t = t0
    for episode in range(episodes):
        if episode:
            trace.append(env.reset())
        while env.agents:
            trace.append(env.step(joint_action(env, t)))
            t += 1
    return trace


def assert_parallel_twins(env, twin, t0: int) -> None:
    ours, theirs = parallel_trace(env, t0), parallel_trace(twin, t0)
    assert len(ours) > 3
    assert same(ours, theirs)


def aec_action(env, k: int) -> Any:
    agent = env.agent_selection
    if env.terminations[agent] or env.truncations[agent]:
        return None
    return good_action(env.action_space(agent), env.possible_agents.index(agent) + 3 * k)


def aec_snapshot(env) -> tuple:
    agent = env.agent_selection
    observation = env.observe(agent) if env.agents else None
    return (
        agent,
        list(env.agents),
        observation,
        dict(env.rewards),
        env.last(observe=False)[1] if env.agents else None,
        dict(env.terminations),
        dict(env.truncations),
        dict(env.infos),
    )


def aec_trace(env, k0: int, episodes: int = 2) -> list:
    trace = []
    k = k0
    for episode in range(episodes):
        if episode:
            env.reset()
            trace.append(aec_snapshot(env))
        while env.agents:
            env.step(aec_action(env, k))
            trace.append(aec_snapshot(env))
            k += 1
    return trace


def assert_aec_twins(env, twin, k0: int) -> None:
    assert same(aec_snapshot(env), aec_snapshot(twin))
    ours, theirs = aec_trace(env, k0), aec_trace(twin, k0)
    assert len(ours) > 3
    assert same(ours, theirs)


def flat_action(env, t: int) -> int:
    return good_action(env.action_space, t)


def flat_trace(env, t0: int, episodes: int = 2) -> list:
    trace = []
    t = t0
    for episode in range(episodes):
        if episode:
            trace.append(env.reset())
        done = False
        while not done:
            step = env.step(flat_action(env, t))
            trace.append(step)
            done = step[2] or step[3]
            t += 1
    return trace


def assert_flat_twins(env, twin, t0: int) -> None:
    ours, theirs = flat_trace(env, t0), flat_trace(twin, t0)
    assert len(ours) > 3
    assert same(ours, theirs)


def twins(factory: Callable[[], Any], steps: int = 0, kind: str = "parallel"):
    """Two envs reset with SEED and advanced ``steps`` steps alike (for AEC: agent turns)."""
    pair = [factory(), factory()]
    for env in pair:
        env.reset(seed=SEED)
        for k in range(steps):
            if kind == "parallel":
                env.step(joint_action(env, k))
            elif kind == "aec":
                env.step(aec_action(env, k))
            else:
                env.step(flat_action(env, k))
    return pair


# -- bad actions by space ----------------------------------------------------------------------


def bad_action(space: spaces.Space, kind: str) -> tuple[Any, type[Exception], str]:
    """(action, error, message pattern) for a bad action of ``kind`` against ``space``."""
    if isinstance(space, spaces.Discrete):
        cases = {
            "negative": (-1, ValueError, r"action -1 for .* is outside its action space Discrete"),
            "n": (int(space.n), ValueError, rf"action {int(space.n)} for .* is outside its action space"),
            "numpy_n": (np.int64(space.n), ValueError, "is outside its action space"),
            "float": (1.5, TypeError, r"must be an int in Discrete\(\d\), got float 1.5"),
            "integral_float": (1.0, TypeError, "must be an int.*got float"),
            "str": ("a", TypeError, "must be an int.*got str 'a'"),
            "bool": (True, TypeError, "must be an int.*got bool"),
            "array": (np.array([0, 1]), ValueError, r"must be a single int, got an array of shape \(2,\)"),
        }
    else:
        n = space.shape[0]
        cases = {
            "short": (np.zeros(n - 1, dtype=np.float32), ValueError, rf"must have shape \({n},\), got \({n - 1},\)"),
            "long": (np.zeros(n + 1, dtype=np.float32), ValueError, "must have shape"),
            "2d": (np.zeros((1, n), dtype=np.float32), ValueError, "must have shape"),
            "nan": (np.full(n, np.nan, dtype=np.float32), ValueError, "NaN or infinite"),
            "one_nan": (np.array([0.0] * (n - 1) + [np.nan]), ValueError, "NaN or infinite"),
            "inf": (np.array([np.inf] + [0.0] * (n - 1)), ValueError, "NaN or infinite"),
            "minus_inf": (np.full(n, -np.inf), ValueError, "NaN or infinite"),
            "str": (np.array(["a"] * n), TypeError, "must be numeric"),
            "none_entries": ([None] * n, TypeError, "must be numeric"),
        }
    return cases[kind]


DISCRETE_KINDS = ["negative", "n", "numpy_n", "float", "integral_float", "str", "bool", "array"]
BOX_KINDS = ["short", "long", "2d", "nan", "one_nan", "inf", "minus_inf", "str", "none_entries"]
# (env, which agent, its space kind); Pac-Boy agents: the first live fruit agent or a ghost
TARGETS = [
    ("catch", "high_0", DISCRETE_KINDS),
    ("catch", "low_0", DISCRETE_KINDS),
    ("catch_sum", "high_0", ["negative", "float", "str"]),
    ("catch_sum", "low_0", BOX_KINDS),
    ("pac_boy", "fruit", DISCRETE_KINDS),
    ("pac_boy", "ghost_1", ["negative", "n", "float", "str"]),
    ("pac_boy_q", "fruit", BOX_KINDS),
    ("pac_boy_q", "ghost_0", ["short", "nan", "inf", "str"]),
    ("fruits", "fruit", BOX_KINDS),
    ("fruits_vote", "fruit", DISCRETE_KINDS),
    ("fruit_axes", "horizontal_0", DISCRETE_KINDS),
    ("fruit_axes", "vertical_0", ["negative", "n", "float"]),
    ("falling", "body_0", DISCRETE_KINDS),
    ("falling_cyclic", "arm_0", DISCRETE_KINDS),
]
ACTION_CASES = [(env, target, kind) for env, target, kinds in TARGETS for kind in kinds]
ACTION_IDS = [f"{env}-{target}-{kind}" for env, target, kind in ACTION_CASES]


def pick(env, target: str) -> str:
    return env.agents[0] if target == "fruit" else target


# -- parallel envs ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(PARALLEL))
def test_parallel_step_before_reset(name):
    env, twin = PARALLEL[name](), PARALLEL[name]()
    with pytest.raises(ValueError, match=r"step\(\) called before reset\(\)"):
        env.step({a: good_action(env.action_space(a), 0) for a in env.possible_agents})
    assert same(env.reset(seed=SEED), twin.reset(seed=SEED))
    assert_parallel_twins(env, twin, 0)


@pytest.mark.parametrize(("name", "target", "kind"), ACTION_CASES, ids=ACTION_IDS)
def test_parallel_action_outside_its_space(name, target, kind):
    env, twin = twins(PARALLEL[name], steps=2)
    agent = pick(env, target)
    action, error, match = bad_action(env.action_space(agent), kind)
    actions = joint_action(env, 2)
    actions[agent] = action
    with pytest.raises(error, match=match):
        env.step(actions)
    assert_parallel_twins(env, twin, 2)


@pytest.mark.parametrize("name", sorted(PARALLEL))
@pytest.mark.parametrize("key", ["nobody", "fruit_75", "ghost_2", "low_1", 0, None])
def test_parallel_unknown_agent(name, key):
    env, twin = twins(PARALLEL[name], steps=1)
    actions = joint_action(env, 1)
    actions[key] = 0
    with pytest.raises(ValueError, match=rf"unknown agent {key!r}"):
        env.step(actions)
    assert_parallel_twins(env, twin, 1)


@pytest.mark.parametrize("name", sorted(PARALLEL))
@pytest.mark.parametrize("which", ["first", "last", "all"])
def test_parallel_missing_action(name, which):
    env, twin = twins(PARALLEL[name], steps=1)
    actions = joint_action(env, 1)
    missing = {"first": env.agents[:1], "last": env.agents[-1:], "all": list(env.agents)}[which]
    for agent in missing:
        del actions[agent]
    with pytest.raises(ValueError, match=rf"missing actions for live agents \[{missing[0]!r}"):
        env.step(actions)
    assert_parallel_twins(env, twin, 1)


@pytest.mark.parametrize("name", sorted(PARALLEL))
@pytest.mark.parametrize("actions", [None, [0, 1], 1, "high_0"])
def test_parallel_actions_not_a_dict(name, actions):
    env, twin = twins(PARALLEL[name], steps=1)
    with pytest.raises(TypeError, match=r"step\(\) takes a dict of actions keyed by agent"):
        env.step(actions)
    assert_parallel_twins(env, twin, 1)


def _play_until_a_fruit_is_eaten(env, votes: Callable[[int], Any]) -> tuple[str, int]:
    """Step until a fruit agent has left; return it and the number of steps taken."""
    t = 0
    while True:
        _, _, terminations, _, _ = env.step(dict.fromkeys(env.agents, votes(t)))
        t += 1
        eaten = [a for a, done in terminations.items() if done and a.startswith("fruit")]
        if eaten:
            assert env.agents and eaten[0] not in env.agents
            return eaten[0], t


def _wander(q_values: bool) -> Callable[[int], Any]:
    def votes(t: int) -> Any:
        action = t % 4 if t < 8 else 1
        return np.eye(4, dtype=np.float32)[action] if q_values else action

    return votes


@pytest.mark.parametrize("q_values", [False, True], ids=["vote", "q_values"])
@pytest.mark.parametrize("value", ["valid", "invalid"])
def test_parallel_action_for_an_eaten_fruit_agent(q_values, value):
    def make():
        kind = "q_values" if q_values else "vote"
        return pac_boy_v0.parallel_env(action_type=kind, fruit_probability=1.0, max_cycles=14)

    env, twin = twins(make)
    votes = _wander(q_values)
    eaten, t = _play_until_a_fruit_is_eaten(env, votes)
    assert _play_until_a_fruit_is_eaten(twin, votes) == (eaten, t)
    actions = joint_action(env, t)
    actions[eaten] = good_action(env.action_space(eaten), 0) if value == "valid" else "junk"
    with pytest.raises(ValueError, match=rf"agent {eaten!r} is not alive in this episode"):
        env.step(actions)
    assert_parallel_twins(env, twin, t)


@pytest.mark.parametrize("name", sorted(PARALLEL))
def test_parallel_step_after_the_episode_ended(name):
    env, twin = twins(PARALLEL[name])
    t = 0
    while env.agents:
        for e in (env, twin):
            e.step(joint_action(e, t))
        t += 1
    for actions in ({}, {a: good_action(env.action_space(a), 0) for a in env.possible_agents}):
        with pytest.raises(ValueError, match=r"step\(\) called after the episode ended; call reset\(\)"):
            env.step(actions)
    assert same(env.reset(), twin.reset())
    assert_parallel_twins(env, twin, t)


@pytest.mark.parametrize("name", sorted(PARALLEL))
def test_parallel_spaces_of_an_unknown_agent(name):
    env, twin = twins(PARALLEL[name], steps=1)
    for method in (env.action_space, env.observation_space):
        with pytest.raises(ValueError, match="unknown agent 'nobody'"):
            method("nobody")
    assert_parallel_twins(env, twin, 1)


@pytest.mark.parametrize("name", sorted(PARALLEL))
@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"seed": -1}, ValueError, "seed must be >= 0, got -1"),
        ({"seed": "1"}, TypeError, "seed must be an int or None, got str"),
        ({"seed": 1.5}, TypeError, "seed must be an int or None, got float"),
        ({"seed": 1, "options": [1]}, TypeError, "options must be a dict or None, got list"),
    ],
)
def test_parallel_bad_reset_arguments_mid_episode(name, kwargs, error, match):
    env, twin = twins(PARALLEL[name], steps=2)
    with pytest.raises(error, match=match):
        env.reset(**kwargs)
    assert_parallel_twins(env, twin, 2)


@pytest.mark.parametrize("name", sorted(PARALLEL))
@pytest.mark.parametrize(
    ("value", "error", "match"),
    [(0, ValueError, MAX_CYCLES_LOW), (-3, ValueError, MAX_CYCLES_LOW), ("9", TypeError, MAX_CYCLES_TYPE)],
)
def test_parallel_bad_max_cycles_assignment(name, value, error, match):
    env, twin = twins(PARALLEL[name], steps=1)
    with pytest.raises(error, match=match):
        env.max_cycles = value
    assert env.max_cycles == twin.max_cycles
    assert_parallel_twins(env, twin, 1)


# -- AEC views ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(AEC))
@pytest.mark.parametrize("action", [0, None])
def test_aec_step_before_reset(name, action):
    env, twin = AEC[name](), AEC[name]()
    with pytest.raises(ValueError, match=r"step\(\) called before reset\(\)"):
        env.step(action)
    env.reset(seed=SEED)
    twin.reset(seed=SEED)
    assert_aec_twins(env, twin, 0)


@pytest.mark.parametrize(("name", "target", "kind"), ACTION_CASES, ids=ACTION_IDS)
def test_aec_action_outside_its_space(name, target, kind):
    env, twin = twins(AEC[name], kind="aec")
    # walk both to the target agent's turn in the second cycle (mid-cycle for Pac-Boy's fruit agents)
    k = 0
    for e in (env, twin):
        for k in range(len(e.agents)):
            e.step(aec_action(e, k))
    k += 1
    wanted = env.agents[len(env.agents) // 3] if target == "fruit" else target
    while env.agent_selection != wanted:
        for e in (env, twin):
            e.step(aec_action(e, k))
        k += 1
    assert not (env.terminations[wanted] or env.truncations[wanted])
    action, error, match = bad_action(env.action_space(wanted), kind)
    with pytest.raises(error, match=match):
        env.step(action)
    assert_aec_twins(env, twin, k)


@pytest.mark.parametrize("name", sorted(AEC))
def test_aec_missing_action_for_a_live_agent(name):
    env, twin = twins(AEC[name], steps=1, kind="aec")
    with pytest.raises(ValueError, match=rf"missing action for live agent {env.agent_selection!r}"):
        env.step(None)
    assert_aec_twins(env, twin, 1)


@pytest.mark.parametrize("name", sorted(AEC))
def test_aec_spaces_of_an_unknown_agent(name):
    env, twin = twins(AEC[name], steps=1, kind="aec")
    for method in (env.action_space, env.observation_space):
        with pytest.raises(ValueError, match="unknown agent 'nobody'"):
            method("nobody")
    assert_aec_twins(env, twin, 1)


@pytest.mark.parametrize("name", ["catch", "pac_boy"])
def test_aec_observe_an_unknown_agent(name):
    env, twin = twins(AEC[name], steps=1, kind="aec")
    with pytest.raises(ValueError, match="unknown agent 'nobody'"):
        env.observe("nobody")
    assert_aec_twins(env, twin, 1)


def _aec_until_a_dead_agent_is_selected(env) -> int:
    k = 0
    while not (env.terminations[env.agent_selection] or env.truncations[env.agent_selection]):
        env.step(aec_action(env, k))
        k += 1
    return k


@pytest.mark.parametrize("action", [1, np.int64(2), "x", np.zeros(4, dtype=np.float32)])
@pytest.mark.parametrize("q_values", [False, True], ids=["vote", "q_values"])
def test_aec_action_for_an_eaten_fruit_agent(action, q_values):
    def make():
        return pac_boy_v0.env(action_type="q_values" if q_values else "vote", fruit_probability=1.0, max_cycles=4)

    env, twin = twins(make, kind="aec")
    k = _aec_until_a_dead_agent_is_selected(env)
    assert _aec_until_a_dead_agent_is_selected(twin) == k
    dead = env.agent_selection
    assert dead.startswith("fruit") and env.terminations[dead]
    with pytest.raises(ValueError, match=rf"agent {dead!r} is done; its only legal action is None"):
        env.step(action)
    assert env.agent_selection == dead
    assert_aec_twins(env, twin, k)


@pytest.mark.parametrize("name", sorted(AEC))
def test_aec_action_for_a_done_agent(name):
    env, twin = twins(AEC[name], kind="aec")
    k = _aec_until_a_dead_agent_is_selected(env)
    assert _aec_until_a_dead_agent_is_selected(twin) == k
    dead = env.agent_selection
    with pytest.raises(ValueError, match=rf"agent {dead!r} is done"):
        env.step(good_action(env.action_space(dead), 0))
    assert_aec_twins(env, twin, k)


@pytest.mark.parametrize("name", sorted(AEC))
@pytest.mark.parametrize("action", [None, 0])
def test_aec_step_after_the_episode_ended(name, action):
    env, twin = twins(AEC[name], kind="aec")
    k = 0
    while env.agents:
        for e in (env, twin):
            e.step(aec_action(e, k))
        k += 1
    with pytest.raises(ValueError, match=r"step\(\) called after the episode ended; call reset\(\)"):
        env.step(action)
    env.reset()
    twin.reset()
    assert_aec_twins(env, twin, k)


@pytest.mark.parametrize("name", sorted(AEC))
def test_aec_bad_reset_arguments_mid_episode(name):
    env, twin = twins(AEC[name], steps=3, kind="aec")
    with pytest.raises(ValueError, match="seed must be >= 0"):
        env.reset(seed=-5)
    with pytest.raises(TypeError, match="options must be a dict or None"):
        env.reset(seed=3, options="fast")
    assert_aec_twins(env, twin, 3)


# -- flat Gymnasium views ----------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(FLAT))
def test_flat_step_before_reset(name):
    env, twin = FLAT[name](), FLAT[name]()
    if name.endswith("unwrapped"):
        with pytest.raises(ValueError, match=r"step\(\) called before reset\(\)"):
            env.step(0)
    else:  # Gymnasium's OrderEnforcing wrapper answers first
        with pytest.raises(gymnasium.error.ResetNeeded, match=r"before calling env.reset\(\)"):
            env.step(0)
    assert same(env.reset(seed=SEED), twin.reset(seed=SEED))
    assert_flat_twins(env, twin, 0)


@pytest.mark.parametrize("name", sorted(FLAT))
@pytest.mark.parametrize("kind", [*DISCRETE_KINDS, "none"])
def test_flat_action_outside_its_space(name, kind):
    env, twin = twins(FLAT[name], steps=2, kind="flat")
    if kind == "none":
        action, error, match = None, TypeError, "action for the agent must be an int.*got NoneType"
    else:
        action, error, match = bad_action(env.action_space, kind)
    with pytest.raises(error, match=match):
        env.step(action)
    assert_flat_twins(env, twin, 2)


@pytest.mark.parametrize("name", sorted(FLAT))
def test_flat_step_after_the_episode_ended(name):
    env, twin = twins(FLAT[name], kind="flat")
    t = 0
    done = False
    while not done:
        outs = [e.step(flat_action(e, t)) for e in (env, twin)]
        assert same(outs[0], outs[1])
        done = outs[0][2] or outs[0][3]
        t += 1
    for action in (0, 1):
        with pytest.raises(ValueError, match=r"step\(\) called after the episode ended; call reset\(\)"):
            env.step(action)
    assert same(env.reset(), twin.reset())
    assert_flat_twins(env, twin, t)


@pytest.mark.parametrize("name", sorted(FLAT))
def test_flat_bad_options_mid_episode(name):
    env, twin = twins(FLAT[name], steps=2, kind="flat")
    with pytest.raises(TypeError, match="options must be a dict or None, got list"):
        env.reset(seed=1, options=[1])
    assert_flat_twins(env, twin, 2)


# -- invalid configurations --------------------------------------------------------------------

CATCH_CONFIGS = [
    ({"size": 4}, ValueError, "size must be >= 5, got 4"),
    ({"size": -24}, ValueError, "size must be >= 5"),
    ({"size": 10, "bbox": 11}, ValueError, r"bbox \(11\) must be <= size \(10\)"),
    ({"bbox": 0}, ValueError, "bbox must be >= 1"),
    ({"asi": 0}, ValueError, "asi must be >= 1, got 0"),
    ({"asi": -2}, ValueError, "asi must be >= 1"),
    ({"comm_reward": -0.1}, ValueError, "comm_reward must be >= 0"),
    ({"comm_reward": float("nan")}, ValueError, "comm_reward must not be NaN"),
    ({"comm_reward": float("inf")}, ValueError, "comm_reward must be finite, got inf"),
    ({"comm_penalty": float("inf")}, ValueError, "comm_penalty must be finite, got inf"),
    ({"comm_penalty": float("nan")}, ValueError, "comm_penalty must not be NaN"),
    ({"high_gamma": float("nan")}, ValueError, "high_gamma must not be NaN"),
    ({"low_gamma": float("-inf")}, ValueError, "low_gamma must be finite, got -inf"),
    ({"comm_penalty": -0.01}, ValueError, "comm_penalty must be >= 0"),
    ({"high_gamma": 1.5}, ValueError, "high_gamma must be <= 1"),
    ({"low_gamma": -0.5}, ValueError, "low_gamma must be >= 0"),
    ({"max_cycles": 0}, ValueError, MAX_CYCLES_LOW),
    ({"render_mode": "x"}, ValueError, r"render_mode must be None or one of \['human', 'rgb_array', 'ansi'\]"),
    ({"aggregator": "nope"}, ValueError, "unknown aggregator 'nope'"),
    ({"size": "24"}, TypeError, "size must be an int, got str '24'"),
    ({"size": 24.0}, TypeError, "size must be an int, got float"),
    ({"bbox": True}, TypeError, "bbox must be an int, got bool"),
    ({"asi": 2.5}, TypeError, "asi must be an int"),
    ({"comm_reward": "0.1"}, TypeError, "comm_reward must be a number, got str"),
    ({"comm_penalty": "x"}, TypeError, "comm_penalty must be a number"),
    ({"max_cycles": 5.0}, TypeError, MAX_CYCLES_TYPE),
    ({"aggregator": 3}, TypeError, "aggregator must be a name or an Aggregator"),
]
PAC_BOY_CONFIGS = [
    ({"obs_type": "x"}, ValueError, r"obs_type must be one of \('index', 'one_hot'\), got 'x'"),
    ({"action_type": "x"}, ValueError, r"action_type must be one of \('vote', 'q_values'\)"),
    ({"fruit_probability": 0}, ValueError, "fruit_probability must be > 0"),
    ({"fruit_probability": 1.5}, ValueError, "fruit_probability must be <= 1"),
    ({"fruit_probability": -0.2}, ValueError, "fruit_probability must be > 0"),
    ({"ghost_reward": float("nan")}, ValueError, "ghost_reward must not be NaN"),
    ({"ghost_reward": float("-inf")}, ValueError, "ghost_reward must be finite, got -inf"),
    ({"fruit_reward": float("inf")}, ValueError, "fruit_reward must be finite, got inf"),
    ({"fruit_reward": np.float32("nan")}, ValueError, "fruit_reward must not be NaN"),
    ({"fruit_probability": float("nan")}, ValueError, "fruit_probability must not be NaN"),
    ({"max_cycles": 0}, ValueError, MAX_CYCLES_LOW),
    ({"render_mode": "x"}, ValueError, "render_mode must be None or one of"),
    ({"aggregator": "nope"}, ValueError, "unknown aggregator 'nope'"),
    ({"obs_type": 1}, TypeError, "obs_type must be a str, got int"),
    ({"action_type": 0}, TypeError, "action_type must be a str"),
    ({"fruit_probability": "0.5"}, TypeError, "fruit_probability must be a number, got str"),
    ({"fruit_reward": None}, TypeError, "fruit_reward must be a number"),
    ({"max_cycles": 1.5}, TypeError, MAX_CYCLES_TYPE),
]
FRUIT_COLLECTION_CONFIGS = [
    ({"num_fruits": 0}, ValueError, "num_fruits must be >= 1, got 0"),
    ({"num_fruits": 100}, ValueError, r"num_fruits \(100\) must be < size \* size \(100\)"),
    ({"size": 1}, ValueError, "size must be >= 2"),
    ({"decomposition": "rows"}, ValueError, r"decomposition must be one of \('per_fruit', 'axes'\)"),
    ({"decomposition": "axes", "num_fruits": 2}, ValueError, "the axes decomposition needs num_fruits=1, got 2"),
    ({"decomposition": "axes", "aggregator": "sum"}, ValueError, "needs an ActionProduct of shape"),
    ({"aggregator": "product"}, TypeError, "missing 1 required positional argument"),
    ({"max_cycles": 0}, ValueError, MAX_CYCLES_LOW),
    ({"render_mode": "x"}, ValueError, "render_mode must be None or one of"),
    ({"num_fruits": 2.0}, TypeError, "num_fruits must be an int, got float"),
    ({"size": "10"}, TypeError, "size must be an int, got str"),
    ({"decomposition": 1}, TypeError, "decomposition must be a str"),
    ({"decomposition": "axes", "aggregator": 3}, TypeError, "aggregator must be a name or an Aggregator"),
]
FALLING_FRUIT_CONFIGS = [
    ({"decomposition": "flat"}, ValueError, r"decomposition must be one of \('acyclic', 'cyclic'\)"),
    ({"width": 1}, ValueError, "width must be >= 2, got 1"),
    ({"height": 1}, ValueError, "height must be >= 2"),
    ({"reach": -1}, ValueError, "reach must be >= 0"),
    ({"reach": 10}, ValueError, r"reach \(10\) must be < width \(10\)"),
    ({"max_cycles": 0}, ValueError, MAX_CYCLES_LOW),
    ({"aggregator": "sum"}, ValueError, "falling fruit needs an ActionProduct of shape"),
    ({"render_mode": "x"}, ValueError, "render_mode must be None or one of"),
    ({"width": 5.0}, TypeError, "width must be an int, got float"),
    ({"reach": "2"}, TypeError, "reach must be an int"),
    ({"aggregator": 3}, TypeError, "aggregator must be a name or an Aggregator"),
]
CATCH_FLAT_CONFIGS = [
    ({"size": 4}, ValueError, "size must be >= 5, got 4"),
    ({"max_cycles": 0}, ValueError, "max_cycles must be >= 1"),
    ({"render_mode": "x"}, ValueError, "render_mode must be None or one of"),
    ({"size": "24"}, TypeError, "size must be an int, got str '24'"),
    ({"max_cycles": 2.0}, TypeError, "max_cycles must be an int"),
]
PAC_BOY_FLAT_CONFIGS = [
    ({"obs_type": "x"}, ValueError, r"obs_type must be one of \('image', 'features'\), got 'x'"),
    ({"fruit_probability": 0}, ValueError, "fruit_probability must be > 0"),
    ({"fruit_probability": 1.5}, ValueError, "fruit_probability must be <= 1"),
    ({"ghost_reward": float("inf")}, ValueError, "ghost_reward must be finite, got inf"),
    ({"max_cycles": 0}, ValueError, "max_cycles must be >= 1"),
    ({"render_mode": "x"}, ValueError, "render_mode must be None or one of"),
    ({"obs_type": None}, TypeError, "obs_type must be a str"),
    ({"fruit_probability": "0.5"}, TypeError, "fruit_probability must be a number"),
]

CONFIG_CASES = (
    [(catch_v0.parallel_env, *c) for c in CATCH_CONFIGS]
    + [(catch_v0.env, *c) for c in CATCH_CONFIGS]
    + [(pac_boy_v0.parallel_env, *c) for c in PAC_BOY_CONFIGS]
    + [(pac_boy_v0.env, *c) for c in PAC_BOY_CONFIGS]
    + [(fruit_collection_v0.parallel_env, *c) for c in FRUIT_COLLECTION_CONFIGS]
    + [(fruit_collection_v0.env, *c) for c in FRUIT_COLLECTION_CONFIGS]
    + [(falling_fruit_v0.parallel_env, *c) for c in FALLING_FRUIT_CONFIGS]
    + [(falling_fruit_v0.env, *c) for c in FALLING_FRUIT_CONFIGS]
    + [(lambda **kw: gymnasium.make("soc_envs/Catch-v0", **kw), *c) for c in CATCH_FLAT_CONFIGS]
    + [(lambda **kw: gymnasium.make("soc_envs/PacBoy-v0", **kw), *c) for c in PAC_BOY_FLAT_CONFIGS]
)
CONFIG_KINDS = (
    ["catch-parallel"] * len(CATCH_CONFIGS)
    + ["catch-aec"] * len(CATCH_CONFIGS)
    + ["pac_boy-parallel"] * len(PAC_BOY_CONFIGS)
    + ["pac_boy-aec"] * len(PAC_BOY_CONFIGS)
    + ["fruit_collection-parallel"] * len(FRUIT_COLLECTION_CONFIGS)
    + ["fruit_collection-aec"] * len(FRUIT_COLLECTION_CONFIGS)
    + ["falling_fruit-parallel"] * len(FALLING_FRUIT_CONFIGS)
    + ["falling_fruit-aec"] * len(FALLING_FRUIT_CONFIGS)
    + ["catch-flat"] * len(CATCH_FLAT_CONFIGS)
    + ["pac_boy-flat"] * len(PAC_BOY_FLAT_CONFIGS)
)
CONFIG_IDS = [f"{kind}-{c[1]}" for kind, c in zip(CONFIG_KINDS, CONFIG_CASES, strict=True)]


@pytest.mark.parametrize(("factory", "kwargs", "error", "match"), CONFIG_CASES, ids=CONFIG_IDS)
def test_invalid_configuration(factory, kwargs, error, match):
    with warnings.catch_warnings():
        # gymnasium.make warns about an unknown render_mode before the env rejects it
        warnings.filterwarnings("ignore", message=".*render_mode.*", category=UserWarning)
        with pytest.raises(error, match=match):
            factory(**kwargs)


@pytest.mark.parametrize("module", [catch_v0, pac_boy_v0, fruit_collection_v0, falling_fruit_v0])
@pytest.mark.parametrize(("value", "error"), [(0, ValueError), (2.5, TypeError)])
def test_max_cycles_errors_name_max_cycles(module, value, error):
    """The user passed max_cycles: the message should say max_cycles, not the core's max_steps."""
    with pytest.raises(error, match="max_cycles"):
        module.parallel_env(max_cycles=value)


@pytest.mark.parametrize(
    "factory",
    # the flat class directly: gymnasium.make itself fails on a non-str render_mode before our env runs
    [catch_v0.parallel_env, CatchFlatEnv, PacBoyFlatEnv],
    ids=["parallel", "flat-catch", "flat-pac-boy"],
)
@pytest.mark.parametrize("render_mode", [1, ["human"]])
def test_render_mode_of_the_wrong_type(factory, render_mode):
    """TypeError for a value of the wrong type (as obs_type=1 gives), not ValueError."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*render_mode.*", category=UserWarning)
        with pytest.raises(TypeError, match="render_mode must be"):
            factory(render_mode=render_mode)


@pytest.mark.parametrize("size", [5, 8, 14])
def test_flat_catch_accepts_every_documented_size(size):
    """CatchFlatEnv documents size >= 5; the checks must not reject a valid size (the default bbox is 15)."""
    env = gymnasium.make("soc_envs/Catch-v0", size=size)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (1, size, size)


# -- floats must be finite ------------------------------------------------------------------
# Every float parameter goes through soc_envs.core._validate.check_float, which refuses NaN
# and infinity (no parameter of the suite means anything at infinity). The env parameters
# are in the *_CONFIGS tables above; these are the other users of check_float.

FLOAT_PARAMETERS: dict[str, Callable[[float], Any]] = {
    "epsilon": lambda x: aggregators.SumQ(epsilon=x),
    "p": lambda x: aggregators.GeneralizedMean(p=x),
    "lr": lambda x: checks.check_lr("lr", x),
    "gamma": checks.check_gamma,
    "epsilon_final": lambda x: checks.check_epsilon("epsilon_final", x),
}


@pytest.mark.parametrize("value", [float("inf"), float("-inf"), float("nan"), np.float64("inf")])
@pytest.mark.parametrize("name", sorted(FLOAT_PARAMETERS))
def test_float_parameters_refuse_inf_and_nan(name, value):
    with pytest.raises(ValueError, match=rf"^{name} must (not be NaN|be finite, got -?inf)"):
        FLOAT_PARAMETERS[name](value)


@pytest.mark.parametrize("value", [float("inf"), float("-inf"), float("nan")])
def test_check_float_without_bounds_refuses_inf_and_nan(value):
    with pytest.raises(ValueError, match="^reward must"):
        check_float("reward", value)


# -- configs store plain Python values --------------------------------------------------------

NUMPY_CONFIGS = [
    (
        CatchConfig,
        {
            "size": np.int64(24),
            "max_steps": np.int32(10),
            "asi": np.uint8(3),
            "comm_reward": np.float32(0.25),
            "comm_penalty": np.int64(1),
            "bbox": np.int16(15),
            "high_gamma": np.float64(0.99),
            "low_gamma": np.float16(0.5),
        },
    ),
    (
        PacBoyConfig,
        {
            "fruit_probability": np.float32(0.5),
            "max_steps": np.int64(300),
            "fruit_reward": np.int8(1),
            "ghost_reward": np.float64(-10.0),
        },
    ),
    (FruitCollectionConfig, {"size": np.int64(10), "num_fruits": np.int32(3), "max_steps": np.uint16(100)}),
    (FallingFruitConfig, {"width": np.int64(10), "height": np.int32(8), "reach": np.int8(2), "max_steps": np.int64(5)}),
]


@pytest.mark.parametrize(("config_class", "kwargs"), NUMPY_CONFIGS, ids=lambda c: getattr(c, "__name__", ""))
def test_configs_store_plain_python_numbers(config_class, kwargs):
    # every field is given as a numpy scalar; the config keeps the Python int / float of the annotation
    assert {f.name for f in dataclasses.fields(config_class)} == set(kwargs), "a field is missing from this test"
    config = config_class(**kwargs)
    for field in dataclasses.fields(config_class):
        value = getattr(config, field.name)
        expected = int if field.type.startswith("int") else float
        assert type(value) is expected, f"{config_class.__name__}.{field.name} is {type(value).__name__}"
        assert value == kwargs[field.name]


@pytest.mark.parametrize("config_class", [CatchConfig, PacBoyConfig, FruitCollectionConfig, FallingFruitConfig])
def test_configs_store_plain_python_defaults(config_class):
    # the defaults too: optional fields left None stay None
    config = config_class()
    for field in dataclasses.fields(config_class):
        value = getattr(config, field.name)
        if value is None:
            assert "None" in field.type
        else:
            assert type(value) is (int if field.type.startswith("int") else float), field.name


def test_config_float_fields_take_ints_and_optional_fields_none():
    config = CatchConfig(comm_reward=1, high_gamma=np.int64(1), comm_penalty=None, max_steps=None)
    assert (type(config.comm_reward), type(config.high_gamma)) == (float, float)
    assert config.comm_penalty is None and config.max_steps is None
    assert type(CatchConfig(comm_penalty=np.int8(0)).comm_penalty) is float


def test_env_configs_are_plain_python():
    env = catch_v0.parallel_env(size=np.int64(12), bbox=np.int32(5), comm_reward=np.float32(0.5))
    assert (type(env.config.size), type(env.config.bbox), type(env.config.comm_reward)) == (int, int, float)

"""Catch's fast paths equal the code they replaced, bit for bit.

The reference below is the Catch code as it was before the fast paths (commit 92032c7):
the batched numpy core, and the PettingZoo / vector adapters that ran it at B = 1 and
built fresh observations with ``np.zeros`` and ``np.eye`` every step. Everything the
new code returns (states, observations, rewards, ends, infos, their types, the random
draws) is compared with it over many random episodes.
"""

from __future__ import annotations

import numpy as np
import pytest

from soc_envs import catch_v0
from soc_envs.aggregators import PREFERENCES, MajorityVote, Projection
from soc_envs.core import catch, catch_soc
from soc_envs.core.catch import SILENT, Canvas, CatchConfig, CatchState
from soc_envs.core.catch_soc import CatchSoCState
from soc_envs.core.rng import BatchUniforms, generators_from_seeds
from soc_envs.envs.catch import HIGH_AGENT, LOW_AGENT, CatchEnv
from soc_envs.kernels import numba_available
from soc_envs.vector import CatchVectorEnv

BACKENDS = ["numpy", "numba"] if numba_available() else ["numpy"]

# -- the reference: the code before the fast paths ------------------------------------------------

_MOVES = np.array([-1, 0, 1], dtype=np.int64)


def ref_step(config, state, actions):
    bottom = config.size - 1
    paddle_x = np.clip(state.paddle_x + _MOVES[actions], 0, bottom)
    ball_y = state.ball_y + 1
    t = state.t + 1
    landed = ball_y == bottom
    caught = landed & (paddle_x == state.ball_x)
    reward = np.where(caught, 1.0, np.where(landed, -1.0, 0.0)).astype(np.float32)
    truncated = ~landed & (t >= config.max_steps) if config.max_steps is not None else np.zeros_like(landed)
    return catch.CatchStep(CatchState(state.ball_x.copy(), ball_y, paddle_x, t), reward, landed, truncated)


def ref_screen(config, state):
    batch, n = state.ball_x.shape[0], config.size
    out = np.zeros((batch, n, n), dtype=np.uint8)
    rows = np.arange(batch)
    out[rows, state.ball_y, state.ball_x] = 1
    out[rows, n - 1, state.paddle_x] = 1
    return out


def ref_bounding_box(config, state):
    batch, k = state.ball_x.shape[0], config.bbox
    out = np.zeros((batch, k, k), dtype=np.uint8)
    top, left = config.size - k, state.paddle_x - k // 2
    rows = np.arange(batch)
    out[:, k - 1, k // 2] = 1
    r, c = state.ball_y - top, state.ball_x - left
    inside = (r >= 0) & (r < k) & (c >= 0) & (c < k)
    out[rows[inside], r[inside], c[inside]] = 1
    return out


def ref_is_decision_step(config, state):
    return state.game.t % config.asi == 0


def ref_soc_step(config, state, messages, flat_actions):
    decision = ref_is_decision_step(config, state)
    seen_message = state.message
    message = np.where(decision, messages, state.message).astype(np.int64)
    outcome = ref_step(config, state.game, flat_actions)
    flat = outcome.reward
    low_reward = flat + np.float32(config.comm_reward) * (flat_actions == seen_message)
    high_reward = flat.copy()
    if config.comm_penalty is not None:
        high_reward -= np.float32(config.comm_penalty) * (decision & (message != SILENT))
    length = np.where(decision, 0, state.interval_length)
    ret = np.where(decision, 0.0, state.interval_return) + config.high_gamma**length * high_reward
    done = outcome.terminated | outcome.truncated
    next_state = CatchSoCState(outcome.state, message, ret, length + 1)
    interval_end = done | ref_is_decision_step(config, next_state)
    rewards = np.stack([high_reward, low_reward], axis=1).astype(np.float32)
    return catch_soc.CatchSoCStep(next_state, rewards, flat, outcome.terminated, outcome.truncated, interval_end)


def ref_low_observation(config, state):
    box = ref_bounding_box(config, state.game).reshape(state.message.shape[0], -1)
    one_hot = np.eye(config.num_messages, dtype=np.uint8)[state.message]
    return np.concatenate([box, one_hot], axis=1)


def ref_high_observation(config, state):
    return ref_screen(config, state.game)[:, None]


class ReferenceCatchEnv(CatchEnv):
    """The PettingZoo env as it was: the batched reference core at B = 1, every check in full."""

    def _check_actions(self, actions):
        return super(CatchEnv, self)._check_actions(actions)  # the base class's full check

    def _observations(self):
        return {
            HIGH_AGENT: ref_high_observation(self.config, self._ref)[0],
            LOW_AGENT: ref_low_observation(self.config, self._ref)[0],
        }

    def _core_reset(self):
        self._ref = catch_soc.reset(self.config, self._uniforms)
        self._one = catch_soc.states_of(self._ref)[0]
        self.agents = list(self.possible_agents)
        # the reset infos carry the step keys with neutral values since the TorchRL stock-wrapper
        # change (after 92032c7): the one deliberate difference from the code of that commit
        high = {"flat_action": -1, "flat_reward": 0.0, "decision_step": True, "interval_end": False}
        high.update(interval_reward=0.0, interval_length=0)
        low = {"flat_action": -1, "flat_reward": 0.0, "message": self.config.initial_message}
        return self._observations(), {HIGH_AGENT: high, LOW_AGENT: low}

    def _core_step(self, actions):
        low = np.asarray(actions[LOW_AGENT])[None, None]
        flat = self.aggregator(low, np.ones((1, 1), dtype=bool), 3, self._aggregator_uniforms)
        messages = np.array([actions[HIGH_AGENT]], dtype=np.int64)
        outcome = ref_soc_step(self.config, self._ref, messages, flat)
        self._ref = outcome.state
        self._one = catch_soc.states_of(self._ref)[0]
        flat_action, flat_reward = int(flat[0]), float(outcome.flat_reward[0])
        terminated, truncated = bool(outcome.terminated[0]), bool(outcome.truncated[0])
        rewards = {HIGH_AGENT: float(outcome.rewards[0, 0]), LOW_AGENT: float(outcome.rewards[0, 1])}
        decides_next = bool(ref_is_decision_step(self.config, self._ref)[0])
        common = {"flat_action": flat_action, "flat_reward": flat_reward}
        infos = {
            HIGH_AGENT: {
                **common,
                "decision_step": decides_next and not (terminated or truncated),
                "interval_end": bool(outcome.interval_end[0]),
                "interval_reward": float(self._ref.interval_return[0]),
                "interval_length": int(self._ref.interval_length[0]),
            },
            LOW_AGENT: {**common, "message": int(self._ref.message[0])},
        }
        observations = self._observations()
        terminations = dict.fromkeys(self.agents, terminated)
        truncations = dict.fromkeys(self.agents, truncated)
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos


def ref_vector_step(venv, state, actions):
    """The vector env's step as it was; returns (next state, the step's outputs)."""
    b = venv.num_envs
    messages = np.asarray(actions["high_0"]).astype(np.int64)
    low = np.asarray(actions["low_0"])
    low = low.astype(np.float32 if venv.aggregator.input_kind == PREFERENCES else np.int64)[:, None]
    flat = venv.aggregator(low, np.ones((b, 1), dtype=bool), 3, venv._aggregator_uniforms)
    outcome = ref_soc_step(venv.config, state, messages, flat)
    state = outcome.state

    def observe(s):
        return {"high_0": ref_high_observation(venv.config, s), "low_0": ref_low_observation(venv.config, s)}

    observations = observe(state)
    done = outcome.terminated | outcome.truncated
    infos = {
        "flat_action": flat,
        "flat_reward": outcome.flat_reward,
        "interval_end": outcome.interval_end,
        "interval_reward": state.interval_return.copy(),
        "interval_length": state.interval_length.copy(),
    }
    if done.any():
        infos["final_observation"] = {agent: obs.copy() for agent, obs in observations.items()}
        catch_soc.reset_rows(venv.config, state, venv._uniforms, np.nonzero(done)[0])
        observations = observe(state)
    infos["decision_step"] = ref_is_decision_step(venv.config, state)
    return state, (observations, outcome.rewards, outcome.terminated, outcome.truncated, infos)


# -- helpers ------------------------------------------------------------------------------------

CONFIGS = [
    {},
    {"size": 5, "bbox": 1},
    {"size": 5, "bbox": 5, "asi": 3},
    {"size": 8, "bbox": 4, "asi": 1, "max_steps": 4},
    {"size": 24, "asi": 1, "comm_penalty": 0.01},
    {"size": 24, "asi": 5, "comm_penalty": 0.0, "comm_reward": 2.0, "high_gamma": 0.9},
    {"size": 30, "bbox": 9, "max_steps": 17, "comm_reward": 0.3},
    {"size": 48, "bbox": 48, "asi": 4},
    {"size": 84, "comm_reward": 0.0, "comm_penalty": 1e-7, "asi": 2},
]
IDS = [",".join(f"{k}={v}" for k, v in c.items()) or "default" for c in CONFIGS]


def uniforms(seeds):
    return BatchUniforms(generators_from_seeds(list(seeds)))


def assert_same_array(a, b, what=""):
    assert isinstance(a, np.ndarray) and isinstance(b, np.ndarray), what
    assert a.dtype == b.dtype and a.shape == b.shape, f"{what}: {a.dtype}{a.shape} vs {b.dtype}{b.shape}"
    np.testing.assert_array_equal(a, b, err_msg=what)
    if a.dtype.kind == "f":  # bit for bit: +0.0 and -0.0 differ
        np.testing.assert_array_equal(np.signbit(a), np.signbit(b), err_msg=what)


def assert_same_soc_state(a: CatchSoCState, b: CatchSoCState) -> None:
    for name in ("ball_x", "ball_y", "paddle_x", "t"):
        assert_same_array(getattr(a.game, name), getattr(b.game, name), name)
    for name in ("message", "interval_return", "interval_length"):
        assert_same_array(getattr(a, name), getattr(b, name), name)


def assert_same_value(a, b, what=""):
    """Equal with the same type (a Python float is not a numpy float, True is not 1)."""
    assert type(a) is type(b), f"{what}: {type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, dict):
        assert list(a) == list(b), what
        for key in a:
            assert_same_value(a[key], b[key], f"{what}[{key!r}]")
    elif isinstance(a, tuple):
        assert len(a) == len(b), what
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same_value(x, y, f"{what}[{i}]")
    elif isinstance(a, np.ndarray):
        assert_same_array(a, b, what)
    elif isinstance(a, float):
        assert a == b and np.signbit(a) == np.signbit(b), f"{what}: {a!r} vs {b!r}"
    else:
        assert a == b, f"{what}: {a!r} vs {b!r}"


# -- the batched core -----------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs", CONFIGS, ids=IDS)
def test_batched_core_equals_the_reference(kwargs):
    config = CatchConfig(**kwargs)
    seeds = [3, 1, 4, 1, 5, 9, 2, 6, 5, 3, 5, 8]
    rng = np.random.default_rng(config.size)
    new_u, ref_u = uniforms(seeds), uniforms(seeds)
    state, ref = catch_soc.reset(config, new_u), catch_soc.reset(config, ref_u)
    resets = 0
    for _ in range(250):
        assert_same_soc_state(state, ref)
        assert_same_array(catch_soc.is_decision_step(config, state), ref_is_decision_step(config, ref))
        assert_same_array(catch_soc.high_observation(config, state), ref_high_observation(config, ref))
        assert_same_array(catch_soc.low_observation(config, state), ref_low_observation(config, ref))
        assert_same_array(catch.bounding_box(config, state.game), ref_bounding_box(config, ref.game))
        messages = rng.integers(0, config.num_messages, len(seeds))
        flat = rng.integers(0, 3, len(seeds))
        out, expected = catch_soc.step(config, state, messages, flat), ref_soc_step(config, ref, messages, flat)
        for name in ("rewards", "flat_reward", "terminated", "truncated", "interval_end"):
            assert_same_array(getattr(out, name), getattr(expected, name), name)
        game, ref_game = catch.step(config, state.game, flat), ref_step(config, ref.game, flat)
        for name in ("reward", "terminated", "truncated"):
            assert_same_array(getattr(game, name), getattr(ref_game, name), name)
        state, ref = out.state, expected.state
        # the finished rows and now and then a few others, as a vector env's forced resets
        rows = np.flatnonzero(out.terminated | out.truncated | (rng.random(len(seeds)) < 0.03))
        catch_soc.reset_rows(config, state, new_u, rows)
        catch_soc.reset_rows(config, ref, ref_u, rows)
        resets += rows.size
    assert resets > 50


def test_hand_built_states_beyond_the_tables_use_the_formulas():
    # interval lengths and times the dynamics never produce: the step falls back to pow and %
    config = CatchConfig(size=6, bbox=3, asi=3)
    g = CatchState(np.array([1, 2, 3]), np.array([0, 2, 4]), np.array([1, 2, 5]), np.array([40, 7, 9]))
    state = CatchSoCState(g, np.array([0, 1, 2]), np.array([0.5, -0.25, 1.0]), np.array([2, 9, 40]))
    messages, flat = np.array([2, 0, 1]), np.array([0, 2, 1])
    out, expected = catch_soc.step(config, state, messages, flat), ref_soc_step(config, state, messages, flat)
    assert_same_soc_state(out.state, expected.state)
    assert_same_array(out.rewards, expected.rewards)
    assert_same_array(out.interval_end, expected.interval_end)
    tables = catch_soc.step_tables(config)
    expected_ones = catch_soc.states_of(expected.state)
    for i, one in enumerate(catch_soc.states_of(state)):
        assert catch_soc.step_one(config, tables, one, int(messages[i]), int(flat[i]))[0] == expected_ones[i]


def test_the_box_table_is_the_box_geometry():
    for size, bbox in [(5, 1), (5, 4), (7, 7), (12, 5), (24, 15)]:
        config = CatchConfig(size=size, bbox=bbox)
        grid = np.array([(x, y, p) for x in range(size) for y in range(size) for p in range(size)])
        g = CatchState(grid[:, 0], grid[:, 1], grid[:, 2], grid[:, 1].copy())
        pixels = catch.box_pixels(config, g)
        expected = [catch.box_pixels_one(config, int(x), int(y), int(p)) for x, y, p in grid]
        np.testing.assert_array_equal(pixels.T, expected)
        assert_same_array(catch.bounding_box(config, g), ref_bounding_box(config, g))
        assert_same_array(catch.screen(config, g), ref_screen(config, g))


def test_a_canvas_equals_fresh_paint():
    rng = np.random.default_rng(0)
    batch, width = 7, 13
    canvas, constant = Canvas(batch, width, constant=(4,)), Canvas(batch, width)
    for _ in range(200):
        # few distinct pixels, so that old and new ones often coincide
        pixels = rng.integers(0, 5, (3, batch))
        expected = catch.paint(pixels, width)
        assert_same_array(constant.show(pixels), expected)
        expected[:, 4] = 1
        assert_same_array(canvas.show(pixels), expected)


# -- the one-env path -----------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs", CONFIGS, ids=IDS)
def test_step_one_equals_the_batched_step(kwargs):
    config = CatchConfig(**kwargs)
    tables = catch_soc.step_tables(config)
    rng = np.random.default_rng(7)
    for seed in range(3):
        one_u, batch_u = uniforms([seed]), uniforms([seed])
        one, batch = catch_soc.reset_one(config, one_u), catch_soc.reset(config, batch_u)
        for _ in range(150):
            assert catch_soc.states_of(batch) == [one]
            assert all(type(v) is int for k, v in enumerate(one) if k != 5) and type(one[5]) is float
            assert_same_soc_state(catch_soc.state_of([one]), batch)
            high = catch_soc.high_observation(config, batch).reshape(-1)
            low = catch_soc.low_observation(config, batch)[0]
            pixels = catch_soc.pixels_one(config, one)
            assert set(np.flatnonzero(high)) == set(pixels[:2])
            assert set(np.flatnonzero(low)) == set(pixels[2:])
            message, flat = int(rng.integers(config.num_messages)), int(rng.integers(3))
            out = catch_soc.step(config, batch, np.array([message]), np.array([flat]))
            one, high_r, low_r, flat_r, terminated, truncated, interval_end = catch_soc.step_one(
                config, tables, one, message, flat
            )
            assert_same_value(high_r, float(out.rewards[0, 0]))
            assert_same_value(low_r, float(out.rewards[0, 1]))
            assert_same_value(flat_r, float(out.flat_reward[0]))
            assert_same_value(terminated, bool(out.terminated[0]))
            assert_same_value(truncated, bool(out.truncated[0]))
            assert_same_value(interval_end, bool(out.interval_end[0]))
            batch = out.state
            if terminated or truncated:
                one, batch = catch_soc.reset_one(config, one_u), catch_soc.reset(config, batch_u)


# -- the PettingZoo env ---------------------------------------------------------------------------

ENV_CONFIGS = [
    {},
    {"size": 84},
    {"size": 5, "bbox": 1, "asi": 3},
    {"size": 8, "bbox": 4, "asi": 1, "max_cycles": 4},
    {"size": 24, "asi": 1, "comm_penalty": 0.01},
    {"size": 10, "comm_reward": 2.0, "high_gamma": 0.5, "low_gamma": 0.3},
    {"size": 12, "aggregator": Projection(epsilon=0.3)},
    {"size": 12, "aggregator": MajorityVote(epsilon=0.1)},
    {"size": 12, "aggregator": "sum"},
]
ENV_IDS = [",".join(f"{k}={v}" for k, v in c.items()) or "default" for c in ENV_CONFIGS]


def random_actions(env, rng, kind):
    actions = {}
    for agent in env.agents:
        space = env.action_space(agent)
        if hasattr(space, "n"):
            value = int(rng.integers(space.n))
            actions[agent] = {"int": value, "numpy": np.int64(value), "array": np.array(value)}[kind]
        else:
            actions[agent] = rng.standard_normal(space.shape).astype(np.float32).round(1)  # ties happen
    return actions


@pytest.mark.parametrize("kind", ["int", "numpy", "array"])
@pytest.mark.parametrize("kwargs", ENV_CONFIGS, ids=ENV_IDS)
def test_parallel_env_equals_the_reference_env(kwargs, kind):
    env, ref = catch_v0.parallel_env(**kwargs), ReferenceCatchEnv(**kwargs)
    rng = np.random.default_rng(11)
    episodes = 0
    for seed in (5, None, None, 8):
        assert_same_value(env.reset(seed=seed), ref.reset(seed=seed), "reset")
        assert_same_array(env.state(), ref.state())
        while env.agents:
            actions = random_actions(env, rng, kind)
            assert_same_value(env.step(actions), ref.step(actions), "step")
            assert env.agents == ref.agents
            assert_same_soc_state(env.state_arrays, ref.state_arrays)
            assert_same_array(env.state(), ref.state())
        episodes += 1
    assert episodes == 4


def test_parallel_env_follows_a_max_cycles_change():
    env, ref = catch_v0.parallel_env(size=12), ReferenceCatchEnv(size=12)
    rng = np.random.default_rng(2)
    for cycles in (None, 3, 7, None):
        env.max_cycles = ref.max_cycles = cycles
        env.reset(seed=1)
        ref.reset(seed=1)
        steps = 0
        while env.agents:
            actions = random_actions(env, rng, "int")
            assert_same_value(env.step(actions), ref.step(actions))
            steps += 1
        assert steps == (11 if cycles is None else cycles)


def test_kept_observations_do_not_change():
    env = catch_v0.parallel_env(size=10, bbox=5)
    rng = np.random.default_rng(0)
    kept = []
    obs, _ = env.reset(seed=0)
    kept.append((obs, {a: o.copy() for a, o in obs.items()}))
    for _ in range(60):
        if not env.agents:
            obs, _ = env.reset()
        else:
            obs = env.step(random_actions(env, rng, "int"))[0]
        kept.append((obs, {a: o.copy() for a, o in obs.items()}))
    state = env.state()
    state[:] = 7  # the user owns what it got: changing it changes nothing in the env
    assert env.state().max() == 1
    for obs, copies in kept:
        for agent in obs:
            np.testing.assert_array_equal(obs[agent], copies[agent])
    high = [o["high_0"] for o, _ in kept]
    assert len({id(h) for h in high}) == len(high)  # fresh arrays


@pytest.mark.parametrize(
    "actions",
    [
        {HIGH_AGENT: True, LOW_AGENT: 1},
        {HIGH_AGENT: 1, LOW_AGENT: 3},
        {HIGH_AGENT: -1, LOW_AGENT: 1},
        {HIGH_AGENT: 3, LOW_AGENT: 1},  # 3 is silent, which needs comm_penalty
        {HIGH_AGENT: 1, "low_1": 1},
        {HIGH_AGENT: 1},
        {HIGH_AGENT: 1.0, LOW_AGENT: 1},
    ],
)
def test_parallel_env_bad_actions_raise_as_the_reference_and_change_nothing(actions):
    env, ref = catch_v0.parallel_env(size=8, bbox=5), ReferenceCatchEnv(size=8, bbox=5)
    env.reset(seed=3)
    ref.reset(seed=3)
    with pytest.raises((ValueError, TypeError)) as raised:
        env.step(actions)
    with pytest.raises(type(raised.value)) as expected:
        ref.step(actions)
    assert str(raised.value) == str(expected.value)
    assert_same_soc_state(env.state_arrays, ref.state_arrays)
    good = {HIGH_AGENT: 2, LOW_AGENT: 0}
    assert_same_value(env.step(good), ref.step(good))


# -- the vector env -------------------------------------------------------------------------------

VECTOR_CONFIGS = [
    {"size": 8, "asi": 2},
    {"size": 24, "comm_penalty": 0.01, "asi": 1},
    {"size": 7, "bbox": 3, "max_cycles": 4, "asi": 3},
    {"size": 10, "aggregator": Projection(epsilon=0.2)},
    {"size": 10, "aggregator": "sum"},
]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("copy", [True, False])
@pytest.mark.parametrize("kwargs", VECTOR_CONFIGS, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_vector_env_equals_the_reference(kwargs, copy, backend):
    b, steps = 6, 80
    venv = CatchVectorEnv(b, copy=copy, backend=backend, **kwargs)
    shadow = CatchVectorEnv(b, backend="numpy", **kwargs)
    rng = np.random.default_rng(4)
    obs, infos = venv.reset(seed=[4, 8, 15, 16, 23, 42])
    shadow._seed([4, 8, 15, 16, 23, 42])  # the reference runs on the shadow's streams and aggregator
    ref_state = catch_soc.reset(shadow.config, shadow._uniforms)
    np.testing.assert_array_equal(obs["high_0"], ref_high_observation(shadow.config, ref_state))
    np.testing.assert_array_equal(obs["low_0"], ref_low_observation(shadow.config, ref_state))
    ends = 0
    for t in range(steps):
        messages = rng.integers(0, venv.config.num_messages, b)
        if venv.aggregator.input_kind == PREFERENCES:
            low = rng.standard_normal((b, 3)).astype(np.float32).round(1)
        else:
            low = rng.integers(0, 3, b)
        actions = {"high_0": messages, "low_0": low}
        got = venv.step(actions)
        ref_state, expected = ref_vector_step(shadow, ref_state, actions)
        assert_same_value(got, expected, f"step {t}")
        ends += "final_observation" in got[4]
        if t == 0 or t > steps - 3:
            assert_same_soc_state(venv._state, ref_state)
    assert ends >= 3


@pytest.mark.parametrize("backend", BACKENDS)
def test_vector_copy_true_returns_fresh_arrays_and_copy_false_its_buffers(backend):
    fresh = CatchVectorEnv(3, size=6, bbox=3, backend=backend)
    shared = CatchVectorEnv(3, size=6, bbox=3, copy=False, backend=backend)
    actions = {"high_0": np.array([0, 1, 2]), "low_0": np.array([2, 1, 0])}
    kept_fresh, kept_shared = [fresh.reset(seed=0)[0]], [shared.reset(seed=0)[0]]
    values = [{a: o.copy() for a, o in kept_fresh[0].items()}]
    for _ in range(12):  # two episodes of 5 steps and a bit
        obs_f, *_, info_f = fresh.step(actions)
        obs_s, *_, info_s = shared.step(actions)
        for agent in obs_f:
            np.testing.assert_array_equal(obs_f[agent], obs_s[agent])
            if "final_observation" in info_f:
                np.testing.assert_array_equal(info_f["final_observation"][agent], info_s["final_observation"][agent])
        kept_fresh.append(obs_f)
        kept_shared.append(obs_s)
        values.append({a: o.copy() for a, o in obs_f.items()})
    for obs, value in zip(kept_fresh, values, strict=True):  # copy=True: what was returned stays as it was
        for agent in obs:
            np.testing.assert_array_equal(obs[agent], value[agent])
    for agent in ("high_0", "low_0"):  # copy=False: the same buffers every time, holding the latest step
        assert all(np.shares_memory(obs[agent], kept_shared[0][agent]) for obs in kept_shared)
        assert not kept_shared[-1][agent].flags.writeable  # a write would corrupt the next steps
        np.testing.assert_array_equal(kept_shared[0][agent], values[-1][agent])


def test_vector_copy_must_be_a_bool():
    with pytest.raises(TypeError, match="copy must be a bool"):
        CatchVectorEnv(2, copy=1)

"""``gymnasium.make_vec`` on our ids: the batched flat views, game by game the single views."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

import soc_envs  # noqa: F401  (registers the ids)
from soc_envs.envs.flat_vector import CatchFlatVectorEnv, PacBoyFlatVectorEnv
from soc_envs.kernels import numba_available

BACKENDS = ["numpy", "numba"] if numba_available() else ["numpy"]

# each configuration ends episodes within the run: Catch by the ball landing (N - 1 steps)
# or by max_cycles; Pac-Boy by truncation and, with about one fruit, by the last fruit eaten
CASES = {
    "catch-7": ("soc_envs/Catch-v0", {"size": 7}),
    "catch-10-truncated": ("soc_envs/Catch-v0", {"size": 10, "max_cycles": 4}),
    "pac-boy-image": ("soc_envs/PacBoy-v0", {"max_cycles": 30}),
    "pac-boy-few-fruit": ("soc_envs/PacBoy-v0", {"max_cycles": 60, "fruit_probability": 0.01}),
    "pac-boy-features": ("soc_envs/PacBoy-v0", {"obs_type": "features", "max_cycles": 12, "fruit_probability": 0.03}),
}
ENDS = {"catch-7": {"terminated"}, "pac-boy-few-fruit": {"terminated", "truncated"}}
"""How episodes end in each case's run (measured with these seeds and actions); the others: by truncation."""


def make_pair(env_id, kwargs, num_envs, backend, **vector_only):
    """(ours via make_vec, Gymnasium's SyncVectorEnv of B single views in SAME_STEP mode)."""
    ours = gym.make_vec(env_id, num_envs=num_envs, backend=backend, **vector_only, **kwargs)
    sync = gym.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
        **kwargs,
    )
    return ours, sync


def assert_same(a, b, what):
    assert data_equivalence(a, b, exact=True), f"{what} differ:\nours {a}\nsync {b}"


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", [n for n in CASES if n != "pac-boy-features"])
def test_make_vec_equals_sync_vector_env_of_single_views(name, backend):
    """Observations, rewards, flags and infos (final_obs / final_info included) equal, key and dtype.

    Not for ``obs_type="features"``: SyncVectorEnv cannot batch its info's ``active_features``
    (int64[K], K varies by game) and raises; ours gives an object array (next test).
    """
    env_id, kwargs = CASES[name]
    b, steps = 5, 70 if env_id.startswith("soc_envs/Catch") else 90
    ours, sync = make_pair(env_id, kwargs, b, backend)
    assert ours.single_observation_space == sync.single_observation_space
    assert ours.single_action_space == sync.single_action_space
    assert ours.observation_space == sync.observation_space and ours.action_space == sync.action_space
    rng = np.random.default_rng(3)
    for seed in (11, [4, 0, 9, 2, 7]):
        for a, s in zip(ours.reset(seed=seed), sync.reset(seed=seed), strict=True):
            assert_same(a, s, "reset")
        ends = {"terminated": 0, "truncated": 0}
        for t in range(steps):
            actions = rng.integers(0, ours.single_action_space.n, size=b)
            out, ref = ours.step(actions), sync.step(actions)
            for part, a, s in zip(("obs", "rewards", "terminations", "truncations", "infos"), out, ref, strict=True):
                assert_same(a, s, f"step {t} {part}")
            ends["terminated"] += int(out[2].sum())
            ends["truncated"] += int(out[3].sum())
        assert {k for k, v in ends.items() if v} == ENDS.get(name, {"truncated"}), ends  # the run crossed episode ends


def assert_info_row(infos, i, info, carried=True):
    """Row ``i`` of the batched infos holds the single view's ``info`` (masks included)."""
    for key, value in info.items():
        assert infos[f"_{key}"][i] == carried
        np.testing.assert_array_equal(infos[key][i], value)
        assert np.asarray(infos[key][i]).dtype == np.asarray(value).dtype


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", ["catch-10-truncated", "pac-boy-few-fruit", "pac-boy-features"])
def test_game_i_replays_the_single_view_seeded_seed_plus_i(name, backend):
    """Against ``gymnasium.make(id)`` directly: reset(seed=s + i), then unseeded resets at each episode end."""
    env_id, kwargs = CASES[name]
    b, steps, seed = 4, 80, 20
    vec = gym.make_vec(env_id, num_envs=b, backend=backend, **kwargs)
    singles = [gym.make(env_id, **kwargs) for _ in range(b)]
    obs, infos = vec.reset(seed=seed)
    for i, env in enumerate(singles):
        o, info = env.reset(seed=seed + i)
        np.testing.assert_array_equal(obs[i], o)
        assert_info_row(infos, i, info)
    rng = np.random.default_rng(0)
    episodes = 0
    for _ in range(steps):
        actions = rng.integers(0, vec.single_action_space.n, size=b)
        obs, rewards, terms, truncs, infos = vec.step(actions)
        for i, env in enumerate(singles):
            o, r, term, trunc, info = env.step(int(actions[i]))
            assert (rewards[i], terms[i], truncs[i]) == (r, term, trunc)
            if term or trunc:  # SAME_STEP: the last step in final_obs / final_info, the row already reset
                episodes += 1
                assert infos["_final_obs"][i] and infos["_final_info"][i]
                np.testing.assert_array_equal(infos["final_obs"][i], o)
                assert_info_row(infos["final_info"], i, info)
                o, reset_info = env.reset()
                assert_info_row(infos, i, reset_info)
                for key in info.keys() - reset_info.keys():  # a step key the reset info lacks: masked out
                    assert key not in infos or not infos[f"_{key}"][i]
            else:
                assert "final_obs" not in infos or (infos["final_obs"][i] is None and not infos["_final_obs"][i])
                assert_info_row(infos, i, info)
            np.testing.assert_array_equal(obs[i], o)
    assert episodes >= b


def test_make_vec_returns_the_batched_view_with_its_metadata_and_kwargs():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # make_vec warns on a missing or wrong autoreset_mode
        catch = gym.make_vec("soc_envs/Catch-v0", num_envs=3, size=84, max_cycles=50)
        pac = gym.make_vec("soc_envs/PacBoy-v0", num_envs=2, obs_type="features")
    assert type(catch) is CatchFlatVectorEnv and type(pac) is PacBoyFlatVectorEnv
    for env in (catch, pac):
        assert isinstance(env, VectorEnv)
        assert env.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
        assert env.observation_space == batch_space(env.single_observation_space, env.num_envs)
        assert env.action_space == batch_space(env.single_action_space, env.num_envs)
    assert catch.num_envs == 3 and catch.single_observation_space.shape == (1, 84, 84)
    assert catch.config.size == 84 and catch.config.max_steps == 50
    assert catch.spec.id == "soc_envs/Catch-v0" and catch.spec.kwargs["size"] == 84
    assert pac.single_observation_space.shape == (17252,)
    obs, _ = catch.reset(seed=0)
    assert catch.observation_space.contains(obs)
    obs, *_ = catch.step(catch.action_space.sample())
    assert catch.observation_space.contains(obs)
    # the sync path is still there, over the single views
    assert type(gym.make_vec("soc_envs/Catch-v0", num_envs=2, vectorization_mode="sync")) is gym.vector.SyncVectorEnv


def test_copy_false_gives_the_same_values_in_read_only_buffers():
    fresh = gym.make_vec("soc_envs/Catch-v0", num_envs=3, size=6)
    shared = gym.make_vec("soc_envs/Catch-v0", num_envs=3, size=6, copy=False)
    for a, s in zip(fresh.reset(seed=1), shared.reset(seed=1), strict=True):
        assert_same(a, s, "reset")
    rng = np.random.default_rng(1)
    for _ in range(12):
        actions = rng.integers(0, 3, size=3)
        out, ref = shared.step(actions), fresh.step(actions)
        assert not out[0].flags.writeable
        for a, s in zip(out, ref, strict=True):
            assert_same(a, s, "step")


def test_gymnasiums_episode_statistics_wrapper_reads_same_step_resets():
    """RecordEpisodeStatistics (which reads metadata["autoreset_mode"]) gives the SyncVectorEnv's episodes."""
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    ours, sync = make_pair("soc_envs/PacBoy-v0", CASES["pac-boy-few-fruit"][1], 3, "auto")
    ours, sync = RecordEpisodeStatistics(ours), RecordEpisodeStatistics(sync)
    ours.reset(seed=5)
    sync.reset(seed=5)
    rng = np.random.default_rng(2)
    for _ in range(130):
        actions = rng.integers(0, 4, size=3)
        info, ref = ours.step(actions)[-1], sync.step(actions)[-1]
        assert ("episode" in info) == ("episode" in ref)
        if "episode" in info:
            np.testing.assert_array_equal(info["episode"]["r"], ref["episode"]["r"])
            np.testing.assert_array_equal(info["episode"]["l"], ref["episode"]["l"])
    assert len(ours.return_queue) >= 3 and list(ours.length_queue) == list(sync.length_queue)


def twin_states_equal(env, twin, actions):
    """Both envs step the same way from here (bad input changed nothing)."""
    for a, s in zip(env.step(actions), twin.step(actions), strict=True):
        assert_same(a, s, "after a refused call")


@pytest.mark.parametrize("env_id", ["soc_envs/Catch-v0", "soc_envs/PacBoy-v0"])
def test_bad_input_is_refused_before_any_game_moves(env_id):
    env, twin = gym.make_vec(env_id, num_envs=3), gym.make_vec(env_id, num_envs=3)
    n = env.single_action_space.n
    with pytest.raises(ValueError, match="before reset"):
        env.step(np.zeros(3, dtype=np.int64))
    env.reset(seed=0)
    twin.reset(seed=0)
    for bad, error, match in [
        (np.zeros(4, dtype=np.int64), ValueError, r"shape \(3,\)"),
        (np.zeros((3, 1), dtype=np.int64), ValueError, r"shape \(3,\)"),
        (np.full(3, n), ValueError, rf"in \[0, {n}\)"),
        (np.array([0, -1, 0]), ValueError, rf"in \[0, {n}\)"),
        (np.array([0, 1, n], dtype=np.int64), ValueError, rf"in \[0, {n}\)"),
        (np.zeros(3), TypeError, "integers"),
        (np.zeros(3, dtype=bool), TypeError, "integers"),
    ]:
        with pytest.raises(error, match=match):
            env.step(bad)
    with pytest.raises(ValueError, match="got 2 seeds"):
        env.reset(seed=[1, 2])
    with pytest.raises(ValueError, match=">= 0"):
        env.reset(seed=-1)
    with pytest.raises(TypeError, match="seed"):
        env.reset(seed=1.5)
    with pytest.raises(TypeError, match="options"):
        env.reset(seed=0, options="fast")
    twin_states_equal(env, twin, np.array([0, 1, 2]) % n)
    # list and int32 actions are fine
    twin_states_equal(env, twin, [1, 0, 1])
    twin_states_equal(env, twin, np.array([2, 2, 0], dtype=np.int32) % n)


def test_bad_construction_is_refused():
    with pytest.raises(ValueError, match="render"):
        gym.make_vec("soc_envs/Catch-v0", num_envs=2, render_mode="rgb_array")
    with pytest.raises(ValueError, match="num_envs"):
        gym.make_vec("soc_envs/PacBoy-v0", num_envs=0)
    with pytest.raises(ValueError, match="obs_type"):
        gym.make_vec("soc_envs/PacBoy-v0", num_envs=2, obs_type="pixels")
    with pytest.raises(ValueError, match="max_cycles"):
        gym.make_vec("soc_envs/Catch-v0", num_envs=2, max_cycles=0)
    with pytest.raises(ValueError, match="backend"):
        gym.make_vec("soc_envs/Catch-v0", num_envs=2, backend="cuda")
    with pytest.raises(TypeError, match="copy"):
        gym.make_vec("soc_envs/Catch-v0", num_envs=2, copy="yes")
    with pytest.raises(TypeError):
        gym.make_vec("soc_envs/Catch-v0", num_envs=2, bbox_size=3)  # not a parameter of the view


@pytest.mark.skipif(not numba_available(), reason="numba not installed")
def test_the_compiled_image_paints_the_same_bytes_as_the_core():
    from soc_envs.core import pac_boy, pac_boy_maze
    from soc_envs.core.rng import BatchUniforms
    from soc_envs.kernels import pac_boy_image

    rng = np.random.default_rng(0)
    config = pac_boy.PacBoyConfig(fruit_probability=0.4)
    state = pac_boy.reset(config, BatchUniforms([np.random.default_rng(i) for i in range(64)]))
    state.pacboy = rng.integers(0, pac_boy_maze.NUM_CELLS, 64)
    state.ghosts = rng.integers(0, pac_boy_maze.NUM_CELLS, (64, 2))
    state.ghosts[:8, 1] = state.ghosts[:8, 0]  # both ghosts on one cell
    state.fruits[:, :10] = rng.random((64, 10)) < 0.5
    state.fruits[-1] = False  # a game with no fruit left
    np.testing.assert_array_equal(pac_boy_image.image(state), pac_boy.image(state))
    # strided inputs (the batched view passes slices of the core's arrays)
    wide = np.zeros((64, 80), dtype=bool)
    wide[:, 3:78] = state.fruits
    strided = pac_boy.PacBoyState(state.pacboy, state.ghosts, wide[:, 3:78], state.t)
    np.testing.assert_array_equal(pac_boy_image.image(strided), pac_boy.image(state))

"""PufferLib's emulation and vector envs over our envs through the one-space view (needs pufferlib-core).

pufferlib-core pins torch 2.9.0, so it is installed without its dependencies
(``pip install --no-deps "pufferlib-core==3.0.23" "psutil>=5.9"``); without it these tests skip.
"""

from __future__ import annotations

import functools
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pufferlib")

import pufferlib  # noqa: E402
import pufferlib.emulation  # noqa: E402

from soc_envs import catch_v0, pac_boy_v0  # noqa: E402
from soc_envs.core import pac_boy_maze as maze  # noqa: E402
from soc_envs.integrations.pufferlib import make_puffer_env, make_puffer_vecenv  # noqa: E402

CATCH = functools.partial(catch_v0.parallel_env, size=10)
PAC_BOY = functools.partial(pac_boy_v0.parallel_env, max_cycles=40)


def test_pufferlib_alone_fails_on_our_heterogeneous_agents():
    """Why the view: PufferLib takes the first agent's spaces for every agent."""
    env = pufferlib.emulation.PettingZooPufferEnv(env=catch_v0.parallel_env(size=24))
    with pytest.raises(ValueError, match="could not broadcast"):
        env.reset(seed=0)


def test_catch_reset_step_and_episode_end():
    env = make_puffer_env(catch_v0.parallel_env(size=24))
    assert env.num_agents == 2 and env.single_observation_space.shape == (2 + 24 * 24,)
    assert env.single_observation_space.dtype == np.uint8 and env.single_action_space.n == 3
    raw = catch_v0.parallel_env(size=24)
    raw_obs, _ = raw.reset(seed=0)
    env.reset(seed=0)
    assert env.observations.shape == (2, 578) and env.masks.all() and not env.terminals.any()
    np.testing.assert_array_equal(env.observations[1, 2:230], raw_obs["low_0"])
    rng = np.random.default_rng(0)
    for t in range(23):
        actions = rng.integers(3, size=2).astype(np.int32)
        _, _, _, _, infos = env.step(actions)
        raw_obs, raw_rewards, raw_terms, _, _ = raw.step({"high_0": int(actions[0]), "low_0": int(actions[1])})
        np.testing.assert_array_equal(env.observations[0, 2:], raw_obs["high_0"].reshape(-1))
        assert env.rewards.tolist() == [np.float32(raw_rewards["high_0"]), np.float32(raw_rewards["low_0"])]
        assert env.terminals.tolist() == [raw_terms["high_0"], raw_terms["low_0"]]
        if t < 22:
            assert infos == {} and not env.done
    # the ball landed at step 23 (N - 1): both terminate, the summary gives the flat score
    assert env.done and env.terminals.all() and env.masks.all()
    assert set(infos) == {"score", "episode_return", "episode_length"}
    assert infos["score"] in (-1.0, 1.0) and infos["episode_length"] == 23
    with pytest.raises(pufferlib.APIUsageError, match="done"):
        env.step(np.zeros(2, dtype=np.int32))


def test_pac_boy_finished_and_absent_agents():
    env = make_puffer_env(PAC_BOY(), dtype="float32")
    assert env.num_agents == 77 and env.single_observation_space.shape == (2 + 2 * maze.NUM_CELLS,)
    env.reset(seed=4)
    live = np.array([a in env.agents for a in env.possible_agents])
    assert 2 < live.sum() < 77
    # PufferLib marks every slot live at reset; the rows of absent agents are zero, which no live row is
    assert env.masks.all()
    assert (env.observations[~live] == 0).all() and (env.observations[live, :2].sum(axis=1) == 1).all()
    rng = np.random.default_rng(0)
    finished_seen = 0
    while not env.done:
        before = np.array([a in env.agents for a in env.possible_agents])
        env.step(rng.integers(4, size=77).astype(np.int32))
        now = np.array([a in env.agents for a in env.possible_agents])
        assert (env.masks == before).all()  # the slots that acted, finishing ones included
        assert (env.observations[~before] == 0).all() and (env.rewards[~before] == 0).all()
        assert env.terminals[~before].all()
        finished = before & ~now
        if not env.done and finished.any():
            assert (env.rewards[finished] == 1.0).all() and env.terminals[finished].all()
            assert (env.observations[finished, 0] == 1).all()  # its last observation, a fruit row
            finished_seen += 1
            nxt = rng.integers(4, size=77).astype(np.int32)
            env.step(nxt)
            assert not env.masks[finished].any() and (env.observations[finished] == 0).all()
    assert finished_seen > 0
    assert env.truncations[env.masks].all()  # max_cycles ended it


def test_same_seed_same_rollout():
    def rollout(seed):
        env = make_puffer_env(PAC_BOY, seed=seed)  # a callable: built inside, seeded at the first reset
        env.reset()
        rng = np.random.default_rng(1)
        out = [env.observations.copy()]
        for _ in range(30):
            env.step(rng.integers(4, size=77).astype(np.int32))
            out += [env.observations.copy(), env.rewards.copy(), env.terminals.copy(), env.masks.copy()]
        return out

    first, again, other = rollout(7), rollout(7), rollout(8)
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert not all(np.array_equal(a, b) for a, b in zip(first, other, strict=True))


def _single_copies(creator, num_envs, seed, actions):
    """What each copy must see: a single env seeded seed + k, stepped like a vector copy (reset when done)."""
    envs = [make_puffer_env(creator) for _ in range(num_envs)]
    n = envs[0].num_agents
    for k, env in enumerate(envs):
        env.reset(seed=seed + k)
    out = [np.concatenate([e.observations for e in envs])]
    for step_actions in actions:
        for k, env in enumerate(envs):
            if env.done:
                env.reset()
            else:
                env.step(step_actions[k * n : (k + 1) * n])
        out.append(np.concatenate([np.concatenate([e.observations, e.rewards[:, None]], axis=1) for e in envs]))
    return out


@pytest.mark.parametrize("creator", [CATCH, PAC_BOY], ids=["catch", "pac-boy"])
@pytest.mark.parametrize("backend", ["Serial", "Multiprocessing"])
def test_vector_backends_step_copies_like_single_envs(creator, backend):
    num_envs, seed = 2, 3
    vector_kwargs = {"num_workers": num_envs, "overwork": True} if backend == "Multiprocessing" else {}
    vecenv = make_puffer_vecenv(creator, num_envs, backend, vector_kwargs=vector_kwargs)
    try:
        n = len(creator().possible_agents)
        assert vecenv.num_agents == num_envs * n
        rng = np.random.default_rng(0)
        actions = rng.integers(3, size=(60, num_envs * n)).astype(np.int32)  # 60 steps: Catch 10 ends 6 times
        obs, _ = vecenv.reset(seed=seed)
        got = [obs.copy()]
        scores = []
        for step_actions in actions:
            obs, rewards, _, _, infos = vecenv.step(step_actions)
            got.append(np.concatenate([obs, rewards[:, None]], axis=1))
            scores += [info["score"] for info in infos]
    finally:
        vecenv.close()
    expected = _single_copies(creator, num_envs, seed, actions)
    assert all(np.array_equal(a, b) for a, b in zip(got, expected, strict=True))
    if creator is CATCH:
        assert len(scores) == 6 * num_envs and set(scores) <= {-1.0, 1.0}


def test_agent_infos_mode_passes_the_env_infos():
    env = make_puffer_env(catch_v0.parallel_env(size=10, comm_penalty=0.01), infos="agents")
    assert env.single_action_space.n == 4  # the view's largest Discrete
    _, infos = env.reset(seed=0)
    assert infos["low_0"]["action_mask"].tolist() == [1, 1, 1, 0]
    _, _, _, _, infos = env.step(np.array([3, 0], dtype=np.int32))
    assert infos["low_0"]["flat_action"] == 0
    with pytest.raises(ValueError, match="action 3 for low_0"):
        env.step(np.array([0, 3], dtype=np.int32))  # outside low_0's mask: the env's own error


def test_bad_input():
    with pytest.raises(TypeError, match="ParallelEnv or a callable"):
        make_puffer_env(3)
    with pytest.raises(TypeError, match="must return a PettingZoo ParallelEnv"):
        make_puffer_env(lambda: catch_v0.env())
    with pytest.raises(ValueError, match="infos must be one of"):
        make_puffer_env(catch_v0.parallel_env(), infos="all")
    with pytest.raises(TypeError, match="seed"):
        make_puffer_env(catch_v0.parallel_env(), seed=1.5)
    with pytest.raises(ValueError, match="cannot share one space"):
        make_puffer_env(catch_v0.parallel_env(aggregator="sum"))
    with pytest.raises(TypeError, match="new parallel env for each copy"):
        make_puffer_vecenv(catch_v0.parallel_env(), 2)


@pytest.mark.slow
def test_example_learns_to_beat_random_play():
    """examples/pufferlib_catch.py at a small budget: the shared policy catches far more balls than random."""
    root = Path(__file__).resolve().parents[1]
    result = subprocess.run(
        [sys.executable, str(root / "examples" / "pufferlib_catch.py"), "--updates", "200", "--episodes", "32"],
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
        env={**os.environ, "PYTHONPATH": str(root)},
    )
    found = re.search(r"games ([-+.\d]+) \(random actions ([-+.\d]+)\)", result.stdout)
    trained, random_score = map(float, found.groups())
    assert trained > 0.5 and random_score < -0.5, result.stdout


def test_multiprocessing_with_two_copies_per_worker_repeats_seeds():
    """Recorded PufferLib 3.0.23 behaviour: copy j of worker w resets with seed + w + j, so workers overlap."""
    vecenv = make_puffer_vecenv(CATCH, 4, "Multiprocessing", vector_kwargs={"num_workers": 2, "overwork": True})
    try:
        obs, _ = vecenv.reset(seed=0)
        games = obs.reshape(4, 2, -1).copy()
    finally:
        vecenv.close()
    assert np.array_equal(games[1], games[2])  # worker 0's second copy and worker 1's first: both seed 1
    assert not np.array_equal(games[0], games[1])


def test_docs_recipe_prints_what_it_says(capsys):
    doc = (Path(__file__).resolve().parents[1] / "docs" / "integrations" / "pufferlib.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", doc, flags=re.S)
    assert len(blocks) == 1
    exec(compile(blocks[0], "docs/integrations/pufferlib.md", "exec"), {})
    expected = [line.split("# ")[-1] for line in blocks[0].splitlines() if line.startswith("print(")]
    assert capsys.readouterr().out.splitlines() == expected
    env = make_puffer_env(catch_v0.parallel_env(comm_penalty=0.01))
    assert env.env.action_masks().tolist() == [[1, 1, 1, 1], [1, 1, 1, 0]]  # as the docs say

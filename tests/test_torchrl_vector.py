"""The batched TorchRL envs: specs and, game by game, the transitions of make_torchrl_env on single envs.

Needs the ``torchrl`` extra; skipped without it.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torchrl")

import torch  # noqa: E402
from tensordict import TensorDict  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from soc_envs import catch_v0, pac_boy_v0  # noqa: E402
from soc_envs.integrations.torchrl import make_torchrl_env  # noqa: E402
from soc_envs.integrations.torchrl_vector import CatchTorchRLVectorEnv, PacBoyTorchRLVectorEnv  # noqa: E402
from soc_envs.kernels import numba_available  # noqa: E402

BACKENDS = ["numpy", "numba"] if numba_available() else ["numpy"]

# name: (batched class, single parallel env, kwargs, steps); each run crosses episode ends
CASES = {
    "catch-6": (CatchTorchRLVectorEnv, catch_v0.parallel_env, {"size": 6, "asi": 2}, 14),
    "catch-8-truncated-penalty": (
        CatchTorchRLVectorEnv,
        catch_v0.parallel_env,
        {"size": 8, "max_cycles": 3, "comm_penalty": 0.05},
        10,
    ),
    "pac-boy-few-fruit": (
        PacBoyTorchRLVectorEnv,
        pac_boy_v0.parallel_env,
        {"max_cycles": 40, "fruit_probability": 0.01},
        70,
    ),
    "pac-boy-q-values": (PacBoyTorchRLVectorEnv, pac_boy_v0.parallel_env, {"aggregator": "sum", "max_cycles": 12}, 30),
}


def single_env(make, kwargs):
    kwargs = {**kwargs, "obs_type": "one_hot"} if make is pac_boy_v0.parallel_env else kwargs
    return make_torchrl_env(make(**kwargs))


def random_actions(env, rng):
    """A root tensordict of actions for every agent of every group, drawn from ``rng``."""
    fields = {}
    for group in env.group_map:
        spec = env.full_action_spec[group, "action"]
        if spec.dtype == torch.int64:
            fields[group] = {"action": torch.as_tensor(rng.integers(0, spec.space.n, size=spec.shape))}
        else:
            fields[group] = {"action": torch.as_tensor(rng.standard_normal(spec.shape).astype(np.float32))}
    return fields


def assert_td_equal(ours, ref, what, actions=True):
    """Same keys, dtypes, shapes and values (``actions=False``: without the groups' actions).

    After a partial reset TorchRL zero-pads the reset rows' stale actions in the root
    tensordict (a whole reset keeps them), so the roots that follow a reset are compared
    without them: the next step overwrites them anyway.
    """
    if not actions:
        ours, ref = (
            ours.exclude(*[k for k in ours.keys(True, True) if k[-1] == "action"]),
            ref.exclude(*[k for k in ref.keys(True, True) if k[-1] == "action"]),
        )
    keys = set(ours.keys(include_nested=True, leaves_only=True))
    assert keys == set(ref.keys(include_nested=True, leaves_only=True)), what
    for key in keys:
        a, b = ours.get(key), ref.get(key)
        assert a.dtype == b.dtype and a.shape == b.shape, (what, key, a.dtype, b.dtype, a.shape, b.shape)
        assert torch.equal(a, b), (what, key, a, b)


def step_beside_single_envs(env, td_, refs, refs_, rng, t):
    """One random step of the batched env and of each single env (refs_ updated in place); check them equal.

    Returns the batched env's step and its next root (reset where done).
    """
    td_.update(random_actions(env, rng))
    td, td_ = env.step_and_maybe_reset(td_)
    for i, ref in enumerate(refs):
        for group in env.group_map:
            refs_[i].set((group, "action"), td.get((group, "action"))[i].clone())
        step, refs_[i] = ref.step_and_maybe_reset(refs_[i])
        assert_td_equal(td[i], step, f"step {t} game {i}")
        assert_td_equal(td_[i], refs_[i], f"after step {t} game {i} (reset where done)", actions=False)
    return td, td_


@pytest.mark.parametrize("name", list(CASES))
def test_check_env_specs_and_the_wrappers_specs(name):
    cls, make, kwargs, _ = CASES[name]
    env = cls(3, seed=0, **kwargs)
    check_env_specs(env)
    ref = single_env(make, kwargs)
    assert env.group_map == ref.group_map
    assert env.batch_size == torch.Size([3])
    for spec in ("full_observation_spec", "full_action_spec", "full_reward_spec", "full_done_spec"):
        assert getattr(env, spec) == getattr(ref, spec).expand(3), spec


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", list(CASES))
def test_transitions_equal_make_torchrl_env_on_single_envs_seeded_seed_plus_i(name, backend):
    """step_and_maybe_reset on B games = on B wrapped single envs: every key, dtype and value, resets included."""
    cls, make, kwargs, steps = CASES[name]
    b, seed = 3, 7
    env = cls(b, backend=backend, **kwargs)
    refs = [single_env(make, kwargs) for _ in range(b)]
    td_ = env.reset(seed=seed)
    refs_ = [ref.reset(seed=seed + i) for i, ref in enumerate(refs)]
    for i in range(b):
        assert_td_equal(td_[i], refs_[i], "reset")
    rng = np.random.default_rng(0)
    done_steps = 0
    for t in range(steps):
        td, td_ = step_beside_single_envs(env, td_, refs, refs_, rng, t)
        done_steps += int(td["next", "done"].sum())
    assert done_steps >= b  # the run crossed episode ends


def test_pac_boy_masks_and_flags_follow_the_fruit_agents():
    env = PacBoyTorchRLVectorEnv(2, seed=3, max_cycles=30)
    rollout = env.rollout(30, break_when_any_done=False)
    mask = rollout["next", "fruit", "mask"]
    counts = mask.sum(-1)
    assert (counts[:, 1:-1] <= counts[:, :-2]).all() and (counts[:, -1] == 0).all()  # agents leave; none at the end
    # an agent gone before the step is all zeros and done; an eaten one terminates at its step
    gone = ~rollout["fruit", "mask"]
    assert rollout["next", "fruit", "done"].squeeze(-1)[gone].all()
    assert (rollout["next", "fruit", "observation"][gone] == 0).all()
    eaten = rollout["fruit", "mask"] & ~mask & ~rollout["next", "done"]  # left during the episode
    assert eaten.any()
    assert rollout["next", "fruit", "terminated"].squeeze(-1)[eaten].all()
    assert (rollout["next", "fruit", "reward"].squeeze(-1)[eaten] == 1.0).all()
    assert rollout["next", "truncated"][:, -1].all() and not rollout["next", "done"][:, :-1].any()


def test_a_partial_reset_restarts_only_those_games_as_a_single_reset_would():
    """A "_reset" row for a game still running (a StepCounter truncation, say) restarts that game alone."""
    b, kwargs = 3, {"size": 10}
    env = CatchTorchRLVectorEnv(b, seed=1, **kwargs)
    refs = [single_env(catch_v0.parallel_env, kwargs) for _ in range(b)]
    refs_ = [ref.reset(seed=1 + i) for i, ref in enumerate(refs)]
    td_ = env.reset()
    rng = np.random.default_rng(4)
    ends = [[] for _ in range(b)]
    for t in range(12):
        if t == 3:  # restart game 1 mid-episode
            td_.set("_reset", torch.tensor([[False], [True], [False]]))
            td_ = env.reset(td_)
            refs_[1] = refs[1].reset()
        td, td_ = step_beside_single_envs(env, td_, refs, refs_, rng, t)
        for i in range(b):
            if td["next", "done"][i]:
                ends[i].append(t)
    assert ends == [[8], [11], [8]]  # episodes of 9 steps; game 1's second one started at step 3


def test_a_step_counter_truncation_restarts_running_games_like_single_envs():
    """StepCounter truncates games that did not end (partial resets) while another runs on; stored data stays right."""
    from torchrl.envs import StepCounter, TransformedEnv

    b, kwargs, steps = 4, {"max_cycles": 200, "fruit_probability": 0.01}, 92
    env = TransformedEnv(PacBoyTorchRLVectorEnv(b, **kwargs), StepCounter(max_steps=30))
    refs = [TransformedEnv(single_env(pac_boy_v0.parallel_env, kwargs), StepCounter(max_steps=30)) for _ in range(b)]
    td_ = env.reset(seed=7)
    refs_ = [ref.reset(seed=7 + i) for i, ref in enumerate(refs)]
    rng = np.random.default_rng(0)
    ours, theirs = [], [[] for _ in range(b)]
    for _ in range(steps):
        td_.update(random_actions(env, rng))
        td, td_ = env.step_and_maybe_reset(td_)
        ours.append(td)
        for i, ref in enumerate(refs):
            for group in env.group_map:
                refs_[i].set((group, "action"), td.get((group, "action"))[i].clone())
            step, refs_[i] = ref.step_and_maybe_reset(refs_[i])
            theirs[i].append(step)
    # compared once the run is over: a later (partial) reset must not have changed what was returned
    for t, td in enumerate(ours):
        for i in range(b):
            assert_td_equal(td[i], theirs[i][t], f"step {t} game {i}")
    ends = [torch.nonzero(torch.stack([td["next", "done"][i, 0] for td in ours])).flatten().tolist() for i in range(b)]
    assert ends == [[29, 59, 89], [29, 59, 89], [29, 59, 89], [29, 59, 77]]  # game 3's last fruit at step 77


def seeded_policy(env, seed):
    """A policy of random actions from its own generator: the same actions in every rollout."""
    rng = np.random.default_rng(seed)
    return lambda td: td.update(random_actions(env, rng))


def test_seeding_by_constructor_set_seed_and_reset_agree():
    def run(env):
        return env.rollout(25, policy=seeded_policy(env, 0), break_when_any_done=False)

    by_constructor = run(PacBoyTorchRLVectorEnv(2, seed=5, max_cycles=20))
    env = PacBoyTorchRLVectorEnv(2, max_cycles=20)
    env.set_seed(5)
    by_set_seed = run(env)
    assert_td_equal(by_constructor, by_set_seed, "set_seed")
    env = PacBoyTorchRLVectorEnv(2, max_cycles=20)
    first = env.reset(seed=5)
    assert torch.equal(first["fruit", "mask"], by_constructor["fruit", "mask"][:, 0])
    other = run(PacBoyTorchRLVectorEnv(2, seed=6, max_cycles=20))
    assert not torch.equal(by_constructor["fruit", "mask"], other["fruit", "mask"])
    # game i is the single env seeded seed + i: game 1 of seed 5 is game 0 of seed 6
    assert torch.equal(by_constructor["fruit", "mask"][1, 0], other["fruit", "mask"][0, 0])


def test_a_collector_runs_it_with_resets():
    from torchrl.collectors import Collector

    env = CatchTorchRLVectorEnv(4, seed=0, size=6)
    collector = Collector(env, policy=None, frames_per_batch=40, total_frames=80)
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 2 and batches[0].batch_size == torch.Size([4, 10])
    assert batches[0]["next", "done"].sum() == 8  # every game ends every 5 steps
    # after each end the game restarts: the root's observation is a fresh episode's
    assert (batches[0]["high", "observation"][:, 5, 0, 0, 0].sum(-1) == 1).all()


def test_bad_input_is_refused_before_any_game_moves():
    env, twin = CatchTorchRLVectorEnv(2, size=6), CatchTorchRLVectorEnv(2, size=6)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="before reset"):
        env.step(TensorDict(random_actions(env, rng), batch_size=[2]))
    td, twin_td = env.reset(seed=0), twin.reset(seed=0)
    bad = td.clone().update(random_actions(env, rng))
    bad.set(("low", "action"), torch.full((2, 1), 3))
    with pytest.raises(ValueError, match=r"in \[0, 3\)"):
        env.step(bad)
    wrong_shape = {"high": {"action": torch.zeros((2, 1), dtype=torch.int64)}, "low": {"action": torch.zeros((2, 2))}}
    with pytest.raises(ValueError, match="shape"):
        env.step(TensorDict(wrong_shape, batch_size=[2]))
    with pytest.raises(ValueError, match="no .* entry"):
        env.step(TensorDict({"high": {"action": torch.zeros((2, 1), dtype=torch.int64)}}, batch_size=[2]))
    with pytest.raises(ValueError, match="partial"):
        env.reset(td.clone().set("_reset", torch.tensor([[True], [False]])), seed=3)
    with pytest.raises(TypeError, match="unexpected"):
        env.reset(colour="red")
    for _ in range(5):  # one whole episode; then stepping without a reset is refused
        actions = random_actions(env, rng)
        td, twin_td = env.step(td.update(actions)), twin.step(twin_td.update(actions))
        assert_td_equal(td["next"], twin_td["next"], "after refused calls")
        td, twin_td = env.step_mdp(td), twin.step_mdp(twin_td)
    assert td["done"].all()
    with pytest.raises(ValueError, match="not reset"):
        env.step(td.update(random_actions(env, rng)))
    td, twin_td = env.reset(td), twin.reset(twin_td)
    assert_td_equal(td, twin_td, "reset after the refusal", actions=False)
    with pytest.raises(ValueError, match="one_hot"):
        PacBoyTorchRLVectorEnv(2, obs_type="index")
    with pytest.raises(TypeError, match="render"):
        CatchTorchRLVectorEnv(2, render_mode="rgb_array")
    with pytest.raises(ValueError, match="num_envs"):
        CatchTorchRLVectorEnv(0)
    with pytest.raises(ValueError, match="seed"):
        CatchTorchRLVectorEnv(2, seed=-1)

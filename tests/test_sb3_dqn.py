"""The SB3 baselines: the paper's network as an extractor, Pop-Art DQN, and the DQN-clipped / DQN-scaled learners."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
import zipfile

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
from stable_baselines3 import DQN  # noqa: E402

import baselines.sb3.dqn as sb3_dqn  # noqa: E402
import soc_envs  # noqa: E402, F401
from baselines.common.checkpoint import CheckpointError, load_checkpoint, save_checkpoint  # noqa: E402
from baselines.common.evaluation import evaluate_flat  # noqa: E402
from baselines.common.learner import run_epochs  # noqa: E402
from baselines.common.seeding import SeedStreams, default_eval_seed_base  # noqa: E402
from baselines.dqn import paper_table  # noqa: E402
from baselines.dqn.networks import PaperQNetwork  # noqa: E402
from baselines.sb3.dqn import CHECKPOINT_NAME, STREAMS, VARIANTS, ClippedReward, SB3DQNLearner, paper_config  # noqa: E402
from baselines.sb3.extractors import paper_policy_kwargs  # noqa: E402
from baselines.sb3.popart import PopArtDQN  # noqa: E402

torch.set_num_threads(1)

FLAT_ENVS = [
    ("soc_envs/Catch-v0", {"size": 24}),
    ("soc_envs/Catch-v0", {"size": 48}),
    ("soc_envs/Catch-v0", {"size": 84}),
    ("soc_envs/PacBoy-v0", {}),
]
SMALL = {"learning_starts": 100}  # so that a few hundred steps include gradient steps


def _tensors(learner: SB3DQNLearner) -> dict[str, torch.Tensor]:
    """Weights, Pop-Art buffers and optimiser state of a learner, by name."""
    out = {f"policy.{k}": v for k, v in learner.model.policy.state_dict().items()}
    for i, state in learner.model.policy.optimizer.state_dict()["state"].items():
        out.update({f"optim.{i}.{k}": torch.as_tensor(v) for k, v in state.items()})
    return out


def _assert_same_learner(a: SB3DQNLearner, b: SB3DQNLearner) -> None:
    ta, tb = _tensors(a), _tensors(b)
    assert ta.keys() == tb.keys()
    for key in ta:
        assert torch.equal(ta[key], tb[key]), key
    ra, rb = a.model.replay_buffer, b.model.replay_buffer
    assert (ra.pos, ra.full) == (rb.pos, rb.full)
    for field in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts"):
        np.testing.assert_array_equal(getattr(ra, field), getattr(rb, field), err_msg=field)
    np.testing.assert_array_equal(a.model._last_obs, b.model._last_obs)
    assert a.env_steps == b.env_steps and a.training_epsilon == b.training_epsilon


# --- the paper's network as an SB3 features extractor --------------------------------------


@pytest.mark.parametrize(("env_id", "kwargs"), FLAT_ENVS)
def test_extractor_is_the_paper_network(env_id, kwargs):
    env = gym.make(env_id, **kwargs)
    model = DQN("CnnPolicy", env, buffer_size=1, policy_kwargs=paper_policy_kwargs(), seed=0)
    paper = PaperQNetwork(env.observation_space.shape, env.action_space.n)
    ours = list(model.q_net.parameters())
    theirs = list(paper.parameters())
    assert sum(p.numel() for p in ours) == sum(p.numel() for p in theirs)
    assert [p.shape for p in ours] == [p.shape for p in theirs]  # conv 16, conv 32, dense 256, linear |A|
    with torch.no_grad():
        for mine, paper_param in zip(ours, theirs, strict=True):
            mine.copy_(paper_param)
        obs = torch.as_tensor(np.stack([env.observation_space.sample() for _ in range(8)]))
        np.testing.assert_allclose(model.q_net(obs).numpy(), paper(obs).numpy(), rtol=0, atol=1e-6)


# --- Pop-Art --------------------------------------------------------------------------------


def _popart_model(**kwargs) -> PopArtDQN:
    env = gym.make("soc_envs/PacBoy-v0")
    return PopArtDQN("CnnPolicy", env, buffer_size=100, policy_kwargs=paper_policy_kwargs(), seed=0, **kwargs)


def test_popart_update_preserves_the_unnormalised_outputs_of_both_networks():
    model = _popart_model(popart_beta=0.3)
    rng = np.random.default_rng(0)
    obs = torch.as_tensor(rng.integers(0, 2, size=(64, 4, 11, 11), dtype=np.uint8))
    with torch.no_grad():
        for p in model.q_net_target.parameters():  # make the two networks differ
            p.add_(0.05 * torch.randn_like(p))
    assert not torch.allclose(model.q_values(obs), model.q_values(obs, target=True))
    for k in range(5):
        with torch.no_grad():
            before = model.q_values(obs), model.q_values(obs, target=True)
        targets = torch.as_tensor(rng.normal(3.0 + k, 2.0, size=(32, 1)), dtype=torch.float32)
        mu, nu, _ = model.popart_stats
        model.update_statistics(targets)
        new_mu, new_nu, new_sigma = model.popart_stats
        assert new_mu == pytest.approx(0.7 * mu + 0.3 * float(targets.mean()), rel=1e-5)
        assert new_nu == pytest.approx(0.7 * nu + 0.3 * float((targets**2).mean()), rel=1e-5)
        assert new_sigma == pytest.approx(np.sqrt(new_nu - new_mu**2), rel=1e-5)
        with torch.no_grad():
            after = model.q_values(obs), model.q_values(obs, target=True)
        for old, new in zip(before, after, strict=True):
            assert (old - new).abs().max().item() < 2e-6  # float32 rounding (measured <= 7.2e-7 at mu <= 4.9)
    assert model.popart_stats[0] > 1.0 and model.popart_stats[2] != 1.0  # the statistics did move


def test_popart_sigma_has_a_lower_bound():
    model = _popart_model(popart_beta=1.0, popart_sigma_min=1e-3)
    model.update_statistics(torch.full((32, 1), 7.0))  # constant targets: variance 0
    mu, _, sigma = model.popart_stats
    assert mu == pytest.approx(7.0) and sigma == pytest.approx(1e-3)
    assert all(torch.isfinite(p).all() for p in model.q_net.parameters())
    with pytest.raises(ValueError, match="popart_sigma_min"):
        _popart_model(popart_sigma_min=0.0)


def test_popart_statistics_are_saved_and_restored(tmp_path):
    model = _popart_model(popart_beta=0.5)
    model.update_statistics(torch.linspace(-20.0, 40.0, 32))
    obs = torch.as_tensor(np.random.default_rng(1).integers(0, 2, size=(16, 4, 11, 11), dtype=np.uint8))
    model.save(tmp_path / "popart.zip")
    loaded = PopArtDQN.load(tmp_path / "popart.zip")
    assert loaded.popart_stats == model.popart_stats and loaded.popart_stats != (0.0, 1.0, 1.0)
    assert loaded.popart_beta == 0.5
    with torch.no_grad():
        assert torch.equal(loaded.q_values(obs), model.q_values(obs))
        assert torch.equal(loaded.q_values(obs, target=True), model.q_values(obs, target=True))


# --- the learners ---------------------------------------------------------------------------


def test_reward_clipping_on_the_training_env_only(monkeypatch):
    clipped = SB3DQNLearner("dqn_clipped", "pac_boy", seed=0, learning_starts=10_000, eval_epsilon=1.0)
    scaled = SB3DQNLearner("dqn_scaled", "pac_boy", seed=0, learning_starts=10_000)
    clipped.train(300)
    scaled.train(300)  # same seed, random warm-up actions: the same transitions
    seen = clipped.model.replay_buffer.rewards[:300, 0]
    raw = scaled.model.replay_buffer.rewards[:300, 0]
    assert (raw == -10.0).any() and (raw == 1.0).any()  # ghosts were met and fruits eaten
    np.testing.assert_array_equal(seen, np.clip(raw, -1.0, 1.0))

    # the evaluation env is not clipped: the reported score is the sum of the true rewards
    rewards: list[float] = []

    class Record(gym.Wrapper):
        def step(self, action):
            out = self.env.step(action)
            rewards.append(out[1])
            return out

    monkeypatch.setattr(sb3_dqn, "evaluate_flat", lambda env, *a, **k: evaluate_flat(Record(env), *a, **k))
    result = clipped.evaluate(600)  # 2 episodes of 300 steps, uniformly random (eval_epsilon=1)
    assert result.episodes == 2 and min(rewards) <= -10.0
    assert result.score == pytest.approx(sum(rewards) / 2)
    assert 0 < result.upper_bound <= 75
    assert ClippedReward(gym.make("soc_envs/PacBoy-v0")).reward(-10.0) == -1.0


@pytest.mark.parametrize("variant", ["dqn_clipped", "dqn_scaled"])
def test_same_seed_same_learning_curve(variant):
    """Two learners with one seed, trained interleaved in one process: identical curves and weights."""
    a, b = (SB3DQNLearner(variant, "catch", seed=3, **SMALL) for _ in range(2))
    other = SB3DQNLearner(variant, "catch", seed=4, **SMALL)
    curves = {id(x): [] for x in (a, b, other)}
    for _ in range(3):
        for learner in (a, b, other):
            learner.train(100)
            result = learner.evaluate(100)
            curves[id(learner)].append((learner.env_steps, result.score, result.episodes))
    assert curves[id(a)] == curves[id(b)]
    _assert_same_learner(a, b)
    assert not torch.equal(_tensors(a)["policy.q_net.q_net.0.weight"], _tensors(other)["policy.q_net.q_net.0.weight"])
    if variant == "dqn_scaled":
        assert a.model.popart_stats != (0.0, 1.0, 1.0)


@pytest.mark.parametrize(("variant", "env"), [(v, e) for v in VARIANTS for e in ("catch", "pac_boy")])
def test_training_after_load_equals_training_without_interruption(tmp_path, variant, env):
    steps = 200 if env == "catch" else 150
    kwargs = {**SMALL, "buffer_size": 250}  # the replay memory wraps around before the end
    straight = SB3DQNLearner(variant, env, seed=5, **kwargs)
    straight.train(steps)
    straight.train(steps)
    first = SB3DQNLearner(variant, env, seed=5, **kwargs)
    first.train(steps)  # stops mid-episode (Catch: 23 steps, Pac-Boy: 300)
    first.evaluate(50)
    straight.evaluate(50)
    path = tmp_path / "checkpoint.zip"
    path.write_bytes(b"an older checkpoint")
    first.save(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.zip"]  # replaced, no temporary left
    np.random.seed(123)  # the caller's global streams must not matter
    resumed = SB3DQNLearner.load(path)
    assert resumed.name == variant and resumed.env_steps == steps
    resumed.train(steps)
    first.train(steps)  # saving did not disturb the original either
    assert straight.model.replay_buffer.full
    _assert_same_learner(straight, resumed)
    _assert_same_learner(straight, first)
    assert straight.evaluate(100) == resumed.evaluate(100) == first.evaluate(100)


def _no_unpickling(monkeypatch) -> None:
    """Make every way of loading a pickle fail: a checkpoint load must not need one."""
    import cloudpickle

    def refuse(*args, **kwargs):
        raise AssertionError("a checkpoint load unpickled something")

    for module, name in ((pickle, "loads"), (pickle, "load"), (cloudpickle, "loads"), (cloudpickle, "load")):
        monkeypatch.setattr(module, name, refuse)
    monkeypatch.setattr(torch, "load", refuse)


def test_checkpoint_holds_no_pickle_and_loading_unpickles_nothing(tmp_path, monkeypatch):
    fresh = SB3DQNLearner("dqn_scaled", "catch", seed=2, **SMALL)  # before any training: no _last_obs yet
    trained = SB3DQNLearner("dqn_scaled", "catch", seed=2, **SMALL)
    trained.train(200)  # mid-episode, after some Pop-Art updates
    fresh.save(tmp_path / "fresh.ck")
    trained.save(tmp_path / "trained.ck")
    with zipfile.ZipFile(tmp_path / "trained.ck") as archive:
        names = archive.namelist()
    assert "checkpoint.json" in names and all(n == "checkpoint.json" or n.endswith(".npy") for n in names), names
    state = load_checkpoint(tmp_path / "trained.ck", CHECKPOINT_NAME)  # the common format reads it as plain data
    assert state["model"]["counters"]["num_timesteps"] == 200 and state["init"]["variant"] == "dqn_scaled"
    assert {"q_net.q_net.0.weight", "q_net_target.q_net.0.weight", "popart_sigma"} <= set(state["model"]["policy"])

    _no_unpickling(monkeypatch)
    resumed_fresh = SB3DQNLearner.load(tmp_path / "fresh.ck")
    resumed = SB3DQNLearner.load(tmp_path / "trained.ck")
    monkeypatch.undo()
    _assert_same_learner(trained, resumed)
    assert resumed.model.popart_stats == trained.model.popart_stats != (0.0, 1.0, 1.0)
    for a, b in ((fresh, resumed_fresh), (trained, resumed)):
        a.train(100)
        b.train(100)
        _assert_same_learner(a, b)


def test_bad_checkpoints_raise_checkpoint_error(tmp_path):
    learner = SB3DQNLearner("dqn_clipped", "catch", seed=0, **SMALL)
    learner.train(20)
    good = tmp_path / "good.ck"
    learner.save(good)
    data = good.read_bytes()
    truncated = tmp_path / "truncated.ck"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="truncated or corrupted"):
        SB3DQNLearner.load(truncated)
    other = tmp_path / "other.ck"
    save_checkpoint(other, "dqn_catch", {"weights": np.zeros(3)})  # another learner's checkpoint
    with pytest.raises(CheckpointError, match="not 'sb3_dqn'"):
        SB3DQNLearner.load(other)
    incomplete = tmp_path / "incomplete.ck"
    state = load_checkpoint(good, CHECKPOINT_NAME)
    del state["model"]["replay_buffer"]
    save_checkpoint(incomplete, CHECKPOINT_NAME, state)
    with pytest.raises(CheckpointError, match="not a complete"):
        SB3DQNLearner.load(incomplete)
    with pytest.raises(CheckpointError, match="no such"):
        SB3DQNLearner.load(tmp_path / "missing.ck")


def test_seeding():
    learner = SB3DQNLearner("dqn_clipped", "catch", seed=7)
    assert learner.model.seed == 7  # SB3 seeds its own streams from the learner's seed itself
    assert learner.eval_seed_base == default_eval_seed_base(7)
    expected = SeedStreams(7, STREAMS).generator("act")
    assert learner._act_rng.bit_generator.state == expected.bit_generator.state


def test_bad_arguments():
    with pytest.raises(ValueError, match="variant"):
        SB3DQNLearner("dqn", "catch")
    with pytest.raises(ValueError, match="env"):
        SB3DQNLearner("dqn_clipped", "pong")
    learner = SB3DQNLearner("dqn_clipped", "catch", seed=0)
    with pytest.raises(ValueError, match="train_freq=4"):
        learner.train(10)


def test_paper_hyper_parameters():
    catch = SB3DQNLearner("dqn_clipped", "catch", size=48, seed=0)
    pac_boy = SB3DQNLearner("dqn_scaled", "pac_boy", seed=0)
    for learner, expected in (
        (
            catch,
            dict(
                buffer_size=10_000,
                batch_size=32,
                train_freq=4,
                target_update=100,
                gamma=0.99,
                learning_rate=0.001,
                epsilon_final=0.01,
                epsilon_anneal_steps=10_000,
            ),
        ),
        (
            pac_boy,
            dict(
                buffer_size=100_000,
                batch_size=32,
                train_freq=1,
                target_update=1_000,
                gamma=0.9,
                learning_rate=0.00025,
                epsilon_final=0.1,
                epsilon_anneal_steps=100_000,
            ),
        ),
    ):
        for key, value in expected.items():
            assert getattr(learner.config, key) == value, key
        model = learner.model
        assert (model.buffer_size, model.batch_size, model.gamma) == (expected["buffer_size"], 32, expected["gamma"])
        assert model.train_freq.frequency == expected["train_freq"]
        assert model.target_update_interval == expected["target_update"]
        optimizer = model.policy.optimizer
        assert isinstance(optimizer, torch.optim.RMSprop)
        assert optimizer.defaults["lr"] == expected["learning_rate"] and optimizer.defaults["momentum"] == 0.0
        assert (optimizer.defaults["alpha"], optimizer.defaults["eps"]) == (0.95, 1e-7)
    for env, column in (("catch", paper_table.CATCH), ("pac_boy", paper_table.PAC_BOY)):
        for key in sb3_dqn._TABLE_FIELDS:  # the one table, not a copy
            assert getattr(paper_config(env), key) == getattr(column, key), (env, key)
        assert paper_config(env).popart_beta == 0.00025
    assert catch.model.observation_space.shape == (1, 48, 48)
    assert pac_boy.model.popart_beta == 0.00025
    assert pac_boy.training_epsilon == 1.0


@pytest.mark.parametrize("env", ["catch", "pac_boy"])
@pytest.mark.parametrize("variant", ["dqn_clipped", "dqn_scaled"])
def test_smoke_run(tmp_path, variant, env):
    """CleanRL style: run the module's command line for a few hundred steps in a subprocess."""
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "baselines.sb3.dqn",
            "--variant",
            variant,
            "--env",
            env,
            "--epochs",
            "2",
            "--train-steps",
            "200",
            "--eval-steps",
            "300",
            "--learning-starts",
            "100",
            "--save",
            str(tmp_path / "ck"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    rows = [json.loads(line) for line in out.stdout.splitlines()]
    assert [row["env_steps"] for row in rows] == [200, 400]
    assert all(np.isfinite(row["score"]) and row["episodes"] >= 1 for row in rows)
    assert SB3DQNLearner.load(tmp_path / "ck").env_steps == 400


@pytest.mark.slow
@pytest.mark.parametrize("variant", VARIANTS)
def test_beats_random_on_catch_24(variant):
    """Both SB3 baselines (paper settings) leave random play on Catch 24 within a CI budget.

    Random play scores -0.91 there. Where they take off moves with the CPU model (its float
    kernels), so the test takes the best of the scores at 60k and 70k steps (2000
    evaluation steps after every 10k). Measured with seed 0 on an Intel Xeon VM: DQN-clipped
    0.93 / 0.65, DQN-scaled -0.30 / 0.35; on an AMD EPYC VM (every 5k, docs/learners_sb3.md)
    DQN-clipped 0.86 at 50k, DQN-scaled 0.51 at 55k.
    """
    learner = SB3DQNLearner(variant, "catch", seed=0, size=24)
    records = list(run_epochs(learner, epochs=7, train_steps=10_000, eval_steps=2_000))
    assert all(record.episodes == 2_000 // 23 for record in records)
    assert max(record.score for record in records[-2:]) > -0.6, [record.score for record in records]

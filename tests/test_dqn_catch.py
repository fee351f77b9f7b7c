"""Our DQN (baselines.dqn.agent) and the Catch DQN learners (baselines.dqn.catch)."""

from __future__ import annotations

import copy
import dataclasses
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from baselines.common.checkpoint import CheckpointError
from baselines.common.learner import EvalResult, Learner, run_epochs
from baselines.common.seeding import SeedStreams, evaluation_generator
from baselines.dqn import paper_table
from baselines.dqn.agent import DQNAgent, DQNConfig, ReplayBuffer, Transition
from baselines.dqn.catch import EVAL_EPSILON, FlatDQNCatch, SoCDQNCatch
from soc_envs import catch_v0
from soc_envs.core.catch import SILENT, CatchConfig

torch.set_num_threads(1)

# small enough to update within a few hundred steps
QUICK = DQNConfig(learning_starts=50, buffer_size=500, target_update=20, epsilon_anneal_steps=200)


def _weights(learner: Learner) -> list[torch.Tensor]:
    return [t.detach().clone() for agent in learner.agents.values() for t in agent.online.state_dict().values()]


def _same_weights(a: Learner, b: Learner) -> bool:
    return all(torch.equal(x, y) for x, y in zip(_weights(a), _weights(b), strict=True))


def _assert_same_state(a: Learner, b: Learner) -> None:
    assert a.env_steps == b.env_steps and a.eval_phase == b.eval_phase
    for name in a.agents:
        sa, sb = a.agents[name].state_dict(), b.agents[name].state_dict()
        for part in ("online", "target"):
            for key in sa[part]:
                assert torch.equal(sa[part][key], sb[part][key]), (name, part, key)
        for key, state in sa["optimizer"]["state"].items():
            for field, value in state.items():
                assert torch.equal(torch.as_tensor(value), torch.as_tensor(sb["optimizer"]["state"][key][field]))
        for key, array in sa["buffer"]["arrays"].items():
            np.testing.assert_array_equal(array, sb["buffer"]["arrays"][key])
        assert sa["replay_rng"] == sb["replay_rng"] and sa["steps"] == sb["steps"]
        assert a.explore_rngs[name].bit_generator.state == b.explore_rngs[name].bit_generator.state


# -- the DQN building blocks ---------------------------------------------------------------
def test_config_defaults_are_the_papers_catch_column():
    c = DQNConfig()
    assert (c.buffer_size, c.batch_size, c.train_freq, c.target_update) == (10_000, 32, 4, 100)
    assert (c.gamma, c.learning_rate, c.momentum, c.rms_alpha, c.rms_eps) == (0.99, 1e-3, 0.0, 0.95, 1e-7)
    assert (c.epsilon_initial, c.epsilon_final, c.epsilon_anneal_steps) == (1.0, 0.01, 10_000)
    assert c.epsilon_schedule()(5_000) == pytest.approx(0.505)
    with pytest.raises(ValueError, match="batch_size"):
        DQNConfig(batch_size=0)


def test_the_paper_table_is_written_once():
    catch, pac_boy = paper_table.CATCH, paper_table.PAC_BOY
    config = DQNConfig()
    for field in dataclasses.fields(paper_table.PaperDQNSettings):
        if hasattr(config, field.name):
            assert getattr(config, field.name) == getattr(catch, field.name), field.name
    assert DQNConfig.from_paper(catch) == config
    pac = DQNConfig.from_paper(pac_boy, device="cuda")
    assert (pac.buffer_size, pac.train_freq, pac.target_update, pac.gamma) == (100_000, 1, 1_000, 0.9)
    assert (pac.learning_rate, pac.epsilon_final, pac.epsilon_anneal_steps) == (0.00025, 0.1, 100_000)
    assert (pac.learning_starts, pac.momentum, pac.rms_eps, pac.device) == (10_000, 0.0, 1e-7, "cuda")
    assert (catch.popart_beta, pac_boy.popart_beta) == (None, 0.00025)
    assert paper_table.BY_ENV == {"catch": catch, "pac_boy": pac_boy}
    with pytest.raises(dataclasses.FrozenInstanceError):
        catch.gamma = 0.5


def test_replay_buffer_is_a_ring_and_samples_from_its_generator():
    buffer = ReplayBuffer(3, (2,))
    for i in range(5):
        buffer.add(Transition(np.full(2, i, np.uint8), i % 3, float(i), 0.5, np.full(2, i + 1, np.uint8)))
    assert buffer.size == 3 and buffer.position == 2
    assert sorted(buffer.rewards.tolist()) == [2.0, 3.0, 4.0]  # the two oldest were overwritten
    a = buffer.sample(8, np.random.default_rng(1))
    b = buffer.sample(8, np.random.default_rng(1))
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    np.testing.assert_array_equal(a["next_obs"], a["obs"] + 1)  # rows stay aligned
    assert a["obs"].shape == (8, 2) and a["actions"].dtype == np.int64
    restored = ReplayBuffer(3, (2,))
    restored.load_state_dict(buffer.state_dict())
    assert restored.size == 3 and restored.position == 2
    np.testing.assert_array_equal(restored.obs, buffer.obs)


def _linear_agent(config: DQNConfig = QUICK) -> DQNAgent:
    torch.manual_seed(0)
    return DQNAgent(nn.Linear(2, 3), 3, (2,), config, np.random.default_rng(0), obs_dtype=np.float32)


def test_act_is_greedy_at_epsilon_0_and_uses_only_the_rng_at_1():
    agent = _linear_agent()
    obs = np.random.default_rng(0).random((64, 2)).astype(np.float32)
    greedy = agent.online(torch.from_numpy(obs)).argmax(dim=1).numpy()
    np.testing.assert_array_equal(agent.act(obs, 0.0, np.random.default_rng(5)), greedy)
    random_actions = np.random.default_rng(5)
    random_actions.random(64)
    np.testing.assert_array_equal(agent.act(obs, 1.0, np.random.default_rng(5)), random_actions.integers(0, 3, 64))


def test_update_bootstraps_with_the_transitions_own_discount():
    agent = _linear_agent(DQNConfig(batch_size=4, learning_starts=0, train_freq=1000))
    obs, next_obs = np.array([1.0, 0.0], np.float32), np.array([0.0, 1.0], np.float32)
    agent.observe(Transition(obs, 2, 0.5, 0.25, next_obs))  # a 2-step SMDP transition, say
    with torch.no_grad():
        q = agent.online(torch.from_numpy(obs))[2]
        target = 0.5 + 0.25 * agent.target(torch.from_numpy(next_obs)).max()
    expected = float(torch.nn.functional.huber_loss(q, target))
    assert agent.update() == pytest.approx(expected, rel=1e-6)


def test_observe_schedules_updates_and_target_syncs():
    agent = _linear_agent(DQNConfig(batch_size=2, learning_starts=10, train_freq=4, target_update=6))
    losses = []
    for i in range(24):
        obs = np.array([i, 1.0], np.float32)
        losses.append(agent.observe(Transition(obs, i % 3, 1.0, 0.9, obs)))
    assert [i + 1 for i, loss in enumerate(losses) if loss is not None] == [12, 16, 20, 24]
    assert agent.steps == 24 and agent.updates == 4
    # synced at step 24, before that step's update: the target is one update behind
    assert not torch.equal(agent.online.weight, agent.target.weight)


def _counting_syncs(agent: DQNAgent) -> list[int]:
    """Record the clock at every target sync of ``agent``."""
    syncs, sync = [], agent.sync_target

    def counted() -> None:
        syncs.append(agent.steps)
        sync()

    agent.sync_target = counted
    return syncs


def test_observe_with_ticks_does_every_update_and_sync_due_within_them():
    agent = _linear_agent(DQNConfig(batch_size=2, learning_starts=0, train_freq=4, target_update=6))
    syncs = _counting_syncs(agent)
    obs = np.array([1.0, 1.0], np.float32)
    assert agent.observe(Transition(obs, 0, 1.0, 0.9, obs), ticks=16) is not None
    assert (agent.steps, agent.updates, len(syncs), agent.buffer.size) == (16, 4, 2, 1)  # updates at 4, 8, 12, 16
    assert agent.training_epsilon() == agent.epsilon(16)
    assert agent.observe(Transition(obs, 1, 1.0, 0.9, obs), ticks=3) is None  # ticks 17..19: a sync at 18 only
    assert (agent.steps, agent.updates, len(syncs), agent.buffer.size) == (19, 4, 3, 2)
    assert agent.observe(Transition(obs, 2, 1.0, 0.9, obs)) is not None  # tick 20
    assert (agent.steps, agent.updates, len(syncs)) == (20, 5, 3)
    # learning starts on the clock: of the ticks 1..16 only 12 and 16 are past 10
    late = _linear_agent(DQNConfig(batch_size=2, learning_starts=10, train_freq=4, target_update=100))
    late.observe(Transition(obs, 0, 1.0, 0.9, obs), ticks=16)
    assert (late.steps, late.updates) == (16, 2)
    for bad in (0, -1, 1.5, True, "2", None):
        with pytest.raises(ValueError, match="ticks"):
            late.observe(Transition(obs, 0, 1.0, 0.9, obs), ticks=bad)
    assert (late.steps, late.buffer.size) == (16, 1)  # a refused call changes nothing


def _observe_as_before(agent: DQNAgent, transition: Transition) -> None:
    """``DQNAgent.observe`` as it was before ``ticks``: the reference of the default."""
    agent.steps += 1
    if agent.steps % agent.config.target_update == 0:
        agent.sync_target()
    agent.buffer.add(transition)
    if agent.steps > agent.config.learning_starts and agent.steps % agent.config.train_freq == 0:
        agent.update()


def test_observe_with_one_tick_is_the_plain_step_bit_for_bit():
    config = DQNConfig(batch_size=4, learning_starts=5, train_freq=2, target_update=3)
    default, explicit, before = _linear_agent(config), _linear_agent(config), _linear_agent(config)
    data = np.random.default_rng(7).random((40, 2)).astype(np.float32)
    for i in range(len(data) - 1):
        transition = Transition(data[i], i % 3, float(data[i, 0]), 0.9, data[i + 1])
        default.observe(transition)
        explicit.observe(transition, ticks=1)
        _observe_as_before(before, transition)
    assert default.updates == 17
    for other in (explicit, before):
        assert (other.steps, other.updates) == (default.steps, default.updates)
        assert other.replay_rng.bit_generator.state == default.replay_rng.bit_generator.state
        for net in ("online", "target"):
            for x, y in zip(getattr(default, net).parameters(), getattr(other, net).parameters(), strict=True):
                assert torch.equal(x, y)


# -- determinism and checkpoints -------------------------------------------------------------
LEARNERS = {
    "soc": lambda seed=0, **kw: SoCDQNCatch(size=24, seed=seed, config=QUICK, **kw),
    "flat": lambda seed=0, **kw: FlatDQNCatch(size=24, seed=seed, config=QUICK, **kw),
}


@pytest.mark.parametrize("kind", sorted(LEARNERS))
def test_same_seed_same_curve_and_weights(kind):
    global_state = torch.get_rng_state()
    curves, learners = [], []
    for _ in range(2):
        learner = LEARNERS[kind](seed=3)
        curve = []
        for _ in range(3):
            learner.train(150)
            curve.append(learner.evaluate(100))
        curves.append(curve)
        learners.append(learner)
    assert torch.equal(torch.get_rng_state(), global_state)  # building a learner leaves torch's RNG alone
    assert curves[0] == curves[1]
    assert _same_weights(*learners)
    other = LEARNERS[kind](seed=4)
    other.train(150)
    assert not _same_weights(learners[0], other)


@pytest.mark.parametrize("kind", sorted(LEARNERS))
def test_a_checkpoint_is_json_and_arrays_and_a_bad_one_raises(kind, tmp_path: Path):
    learner = LEARNERS[kind]()
    learner.train(60)
    path = tmp_path / "learner.ckpt"
    learner.save(path)
    with zipfile.ZipFile(path) as zf:  # no pickle: a JSON header and .npy arrays
        names = zf.namelist()
    assert names[0] == "checkpoint.json" and all(n.endswith(".npy") for n in names[1:])
    cls = type(learner)
    data = path.read_bytes()
    for broken in (data[: len(data) // 2], data[:100], b"not a checkpoint"):
        path.write_bytes(broken)
        with pytest.raises(CheckpointError, match="truncated or corrupted"):
            cls.load(path)
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        cls.load(tmp_path / "missing.ckpt")


# -- the Catch config, the streams and the evaluation ------------------------------------------
def test_catch_keywords_make_one_config():
    learner = SoCDQNCatch(seed=0, size=13, comm_reward=0.3, asi=3, config=QUICK)
    assert learner.catch == CatchConfig(size=13, comm_reward=0.3, asi=3)
    assert learner.env.config is learner.catch and learner.eval_env.config is learner.catch
    flat = FlatDQNCatch(seed=0, size=13, max_steps=5, config=QUICK)
    assert flat.env.config == flat.eval_env.config == CatchConfig(size=13, max_steps=5)
    with pytest.raises(TypeError, match="unknown Catch parameter.*sise"):
        SoCDQNCatch(seed=0, sise=13)
    with pytest.raises(TypeError, match="unknown Catch parameter"):
        FlatDQNCatch(seed=0, comm_rewrd=0.1)


def test_streams_are_named_children_of_the_seed():
    assert SoCDQNCatch.STREAMS == (
        "env", "act", "high_0/init", "high_0/explore", "high_0/replay", "low_0/init", "low_0/explore", "low_0/replay"
    )  # fmt: skip
    assert FlatDQNCatch.STREAMS == ("env", "act", "flat/init", "flat/explore", "flat/replay")
    learner = SoCDQNCatch(seed=4, size=13, config=QUICK)
    streams = SeedStreams(4, SoCDQNCatch.STREAMS)
    env = catch_v0.parallel_env(size=13)
    obs, _ = env.reset(seed=streams.int_seed("env"))
    np.testing.assert_array_equal(obs["high_0"], learner._obs["high_0"])
    expected = streams.generator("low_0/explore").random(3)
    np.testing.assert_array_equal(learner.explore_rngs["low_0"].random(3), expected)
    assert learner.eval_seed_base == FlatDQNCatch(seed=4, size=13).eval_seed_base == 5_000_000


def _evaluate_by_hand(learner: SoCDQNCatch, steps: int) -> EvalResult:
    """The SoC evaluation loop as it was written out before it used evaluate_parallel."""
    seed = learner.eval_seed_base + learner.eval_phase
    rng = evaluation_generator(seed)
    env = catch_v0.parallel_env(config=learner.catch)
    obs, infos = env.reset(seed=seed)
    decision, message = infos["high_0"]["decision_step"], env.config.initial_message
    scores, lengths, score, length, speaking = [], [], 0.0, 0, 0
    for _ in range(steps):
        if decision:
            message = int(learner.high.act(obs["high_0"][None], EVAL_EPSILON, rng)[0])
        action = int(learner.low.act(obs["low_0"][None], EVAL_EPSILON, rng)[0])
        obs, _, _, _, infos = env.step({"high_0": message, "low_0": action})
        speaking += infos["low_0"]["message"] != SILENT
        score += infos["low_0"]["flat_reward"]
        length += 1
        decision = infos["high_0"]["decision_step"]
        if not env.agents:
            scores.append(score)
            lengths.append(length)
            score, length = 0.0, 0
            obs, infos = env.reset()
            decision = infos["high_0"]["decision_step"]
    return EvalResult(
        score=float(np.mean(scores)),
        steps_per_episode=float(np.mean(lengths)),
        episodes=len(scores),
        extra={"comm_prob": speaking / steps},
    )


@pytest.mark.parametrize(("asi", "comm_penalty"), [(2, None), (1, 0.05), (3, 0.01)])
def test_soc_evaluation_is_the_common_loop_with_the_same_results(asi, comm_penalty):
    learner = SoCDQNCatch(seed=1, size=13, asi=asi, comm_penalty=comm_penalty, config=QUICK)
    learner.train(200)
    for _ in range(2):
        expected = _evaluate_by_hand(learner, 150)
        assert learner.evaluate(150) == expected


# -- what the SoC agents learn from ------------------------------------------------------------
@pytest.mark.parametrize(("asi", "comm_penalty"), [(2, None), (3, 0.05), (1, 0.2)])
def test_smdp_high_agent_stores_one_transition_per_interval(asi, comm_penalty):
    learner = SoCDQNCatch(size=24, asi=asi, comm_penalty=comm_penalty, seed=1, config=DQNConfig(learning_starts=10_000))
    env = copy.deepcopy(learner.env)  # the training env just after its first reset
    obs = copy.deepcopy(learner._obs)
    steps = 2 * 23  # two whole episodes
    learner.train(steps)
    low, high = learner.low.buffer, learner.high.buffer
    gamma_high, gamma_low = env.metadata["discounts"]["high_0"], env.metadata["discounts"]["low_0"]
    assert (gamma_high, gamma_low) == (0.99, 0.65)
    assert low.size == steps

    # replay the stored actions by hand: messages change only at the decision steps
    decisions = [t for t in range(23) if t % asi == 0]
    intervals = [(t, min(t + asi, 23)) for t in decisions]
    assert high.size == 2 * len(intervals)
    penalty = 0.0 if comm_penalty is None else comm_penalty
    box = env.config.bbox**2
    k = 0
    for episode in range(2):
        if episode:
            obs, _ = env.reset()
        high_rewards, screens = [], [obs["high_0"]]
        for t in range(23):
            decision = t % asi == 0
            if decision:
                message = int(high.actions[k + t // asi])
            action = int(low.actions[episode * 23 + t])
            seen = int(obs["low_0"][box:].argmax())  # the one-hot message the low agent sees
            next_obs, rewards, terminations, _, infos = env.step({"high_0": message, "low_0": action})
            flat = infos["low_0"]["flat_reward"]
            # the low agent: every step, the env's local observation and reward, gamma 0.65
            i = episode * 23 + t
            np.testing.assert_array_equal(low.obs[i], obs["low_0"])
            np.testing.assert_array_equal(low.next_obs[i], next_obs["low_0"])
            assert low.rewards[i] == np.float32(rewards["low_0"])
            assert low.rewards[i] == pytest.approx(flat + 0.1 * (action == seen), abs=1e-6)
            assert low.discounts[i] == np.float32(0.0 if terminations["low_0"] else gamma_low)
            # the high agent's per-step reward, by hand: the penalty only at non-silent decisions
            high_rewards.append(flat - penalty * (decision and message != SILENT))
            assert rewards["high_0"] == pytest.approx(high_rewards[-1], abs=1e-6)
            screens.append(next_obs["high_0"])
            obs = next_obs
        for j, (start, end) in enumerate(intervals):
            expected = sum(gamma_high**n * high_rewards[start + n] for n in range(end - start))
            discount = 0.0 if end == 23 else gamma_high ** (end - start)
            assert high.rewards[k + j] == pytest.approx(expected, abs=1e-6)
            assert high.discounts[k + j] == np.float32(discount)
            np.testing.assert_array_equal(high.obs[k + j], screens[start])
            np.testing.assert_array_equal(high.next_obs[k + j], screens[end])
        k += len(intervals)
    assert learner.env.action_space("high_0").n == (3 if comm_penalty is None else 4)


def test_low_agent_rewards_include_the_comm_reward():
    learner = SoCDQNCatch(size=24, comm_reward=0.5, seed=2, config=DQNConfig(learning_starts=10_000))
    learner.train(200)
    low = learner.low.buffer
    box = learner.env.config.bbox**2
    seen = low.obs[: low.size, box:].argmax(axis=1)  # the one-hot message in the low observation
    followed = low.actions[: low.size] == seen
    flat_zero = low.discounts[: low.size] != 0  # not the last step: the flat reward is 0
    assert followed.any() and (~followed).any()
    np.testing.assert_allclose(low.rewards[: low.size][followed & flat_zero], 0.5)
    np.testing.assert_allclose(low.rewards[: low.size][~followed & flat_zero], 0.0)


def test_comm_penalty_reports_comm_prob():
    learner = SoCDQNCatch(size=24, asi=1, comm_penalty=0.05, seed=0, config=QUICK)
    learner.train(300)
    result = learner.evaluate(300)
    assert 0.0 <= result.extra["comm_prob"] <= 1.0
    assert result.episodes == 300 // 23
    plain = SoCDQNCatch(size=24, seed=0, config=QUICK)
    plain.train(100)
    assert plain.evaluate(100).extra["comm_prob"] == 1.0


def test_evaluation_is_greedy_by_default_and_eval_epsilon_is_checked() -> None:
    """One evaluation policy for the suite (greedy); another epsilon is a checked keyword."""
    assert EVAL_EPSILON == 0.0
    for cls in (SoCDQNCatch, FlatDQNCatch):
        assert cls(size=24, seed=0, config=QUICK).eval_epsilon == 0.0
        with pytest.raises(ValueError, match="eval_epsilon"):
            cls(size=24, seed=0, config=QUICK, eval_epsilon=1.5)
    greedy = FlatDQNCatch(size=24, seed=0, config=QUICK)
    random_play = FlatDQNCatch(size=24, seed=0, config=QUICK, eval_epsilon=1.0)
    # same weights, so the two evaluations differ only by the exploration
    assert greedy.evaluate(5000).score != random_play.evaluate(5000).score


def test_config_as_a_dict_of_fields() -> None:
    """Experiments pass DQN configs as JSON dicts: the same learner as with the DQNConfig."""
    from_dict = FlatDQNCatch(size=24, seed=3, config=dataclasses.asdict(QUICK))
    from_config = FlatDQNCatch(size=24, seed=3, config=QUICK)
    assert from_dict.config == from_config.config
    from_dict.train(300)
    from_config.train(300)
    assert from_dict.evaluate(200) == from_config.evaluate(200)
    with pytest.raises(TypeError, match="momentun"):
        FlatDQNCatch(size=24, seed=0, config={"momentun": 0.0})
    with pytest.raises(TypeError, match="DQNConfig"):
        SoCDQNCatch(size=24, seed=0, config=[("momentum", 0.0)])


# -- smoke runs and learning --------------------------------------------------------------------
@pytest.mark.parametrize("size", [24, 84])
@pytest.mark.parametrize("kind", sorted(LEARNERS))
def test_smoke(kind, size):
    make = SoCDQNCatch if kind == "soc" else FlatDQNCatch
    learner = make(size=size, seed=0, config=QUICK)
    learner.train(300)
    assert learner.env_steps == 300
    assert all(agent.updates > 0 for agent in learner.agents.values())
    result = learner.evaluate(2 * size)
    assert result.episodes == 2 * size // (size - 1) and -1.0 <= result.score <= 1.0
    obs = learner.env.reset(seed=0)[0]
    action = learner.act(obs, explore=True)
    assert set(action) == {"high_0", "low_0"} if kind == "soc" else action in (0, 1, 2)
    assert not math.isnan(result.steps_per_episode)


@pytest.mark.parametrize("size", [24, 48, 84])
def test_every_pixel_reaches_the_q_values(size):
    # the unpadded Catch 24 net never saw the bottom rows, i.e. the paddle (see baselines/dqn/networks.py)
    from baselines.dqn.networks import PaperQNetwork

    torch.manual_seed(0)
    net = PaperQNetwork((1, size, size), 3)
    screens = torch.rand(4, 1, size, size, requires_grad=True)
    net(screens).sum().backward()
    assert (screens.grad.abs().sum(dim=(0, 1)) > 0).all()


# Random play scores about -0.91 on Catch 24 (4.5% catches). Budgets measured on the 2-core
# development machine with the paper's hyper-parameters (docs/learners_dqn.md).
@pytest.mark.slow
def test_soc_beats_random_on_catch_24_within_12_epochs():
    learner = SoCDQNCatch(size=24, seed=1)
    learner.train(12_000)
    assert learner.evaluate(2_000).score > -0.75


@pytest.mark.slow
def test_flat_beats_random_on_catch_24_within_70_epochs():
    # Flat DQN needs the whole screen and takes off late, at a point that moves with the CPU:
    # float kernels differ between CPU models, so trajectories diverge after a few thousand
    # steps (seed 0: at 4k steps between an AMD EPYC and an Intel Xeon VM). Measured, 2000
    # evaluation steps after each 10k: seed 0 scores -0.47 at 60k and -0.23 at 70k on the
    # Xeon, 0.35 at 60k on the EPYC, where 8 of 9 seeds exceed -0.6 at 60k
    # (docs/results/flat_dqn_vs_sb3_catch24_all.csv). So: the best of the 60k and 70k scores.
    learner = FlatDQNCatch(size=24, seed=0)
    scores = [record.score for record in run_epochs(learner, epochs=7, train_steps=10_000, eval_steps=2_000)]
    assert max(scores[-2:]) > -0.6, scores


# -- training schedules (baselines.common.training_schedule) -------------------------------------------


def test_parallel_learning_on_the_cyclic_soc_model_warns():
    from baselines.common.training_schedule import CyclicParallelWarning

    with pytest.warns(CyclicParallelWarning, match="cyclic"):
        SoCDQNCatch(size=13, seed=0)


def test_coordinate_descent_freezes_the_agent_whose_turn_it_is_not(tmp_path: Path):
    small = DQNConfig(learning_starts=10, buffer_size=500, target_update=20)
    kwargs = {"size": 13, "seed": 3, "config": small, "schedule": "coordinate_descent", "phase_steps": 60, "rounds": 1}
    learner = SoCDQNCatch(**kwargs)
    assert learner.schedule.groups == (("high_0",), ("low_0",))  # the graph's learning order

    def clocks():
        return learner.high.steps, learner.low.steps, [w.clone() for w in _weights(learner)]

    learner.train(60)  # phase 0: only the high agent learns
    high_steps, low_steps, _ = clocks()
    assert high_steps > 0 and low_steps == 0 and learner.low.buffer.size == 0
    learner.train(60)  # phase 1: only the low agent
    assert learner.high.steps == high_steps and learner.low.steps == 60
    before = clocks()
    learner.train(50)  # after one round everything is frozen: the agents only act
    after = clocks()
    assert before[:2] == after[:2] and all(torch.equal(a, b) for a, b in zip(before[2], after[2], strict=True))

    # the schedule is part of the checkpoint: a reload continues exactly
    twin = SoCDQNCatch(**kwargs)
    twin.train(90)
    twin.save(tmp_path / "soc.ckpt")
    resumed = SoCDQNCatch.load(tmp_path / "soc.ckpt")
    resumed.train(80)
    assert resumed.schedule == learner.schedule
    _assert_same_state(resumed, learner)


# -- the high agent's clock (high_clock) ---------------------------------------------------------------------
def test_high_clock_env_steps_counts_the_high_agents_schedules_in_env_steps():
    # Catch 24's episodes are 23 steps: at asi 4, intervals of 4, 4, 4, 4, 4 and a last one of 3
    by_decisions = SoCDQNCatch(size=24, asi=4, seed=0, config=QUICK, high_clock="decisions")
    by_env_steps = SoCDQNCatch(size=24, asi=4, seed=0, config=QUICK)
    assert (by_decisions.high_clock, by_env_steps.high_clock) == ("decisions", "env_steps")
    for learner in (by_decisions, by_env_steps):
        learner.train(46)  # two whole episodes
    assert by_decisions.high.steps == by_decisions.high.buffer.size == 12
    assert by_env_steps.high.steps == 46 and by_env_steps.high.buffer.size == 12  # the real lengths, not 12 * 4
    assert by_env_steps.low.steps == by_decisions.low.steps == 46  # the low agent's clock is unchanged
    for learner in (by_decisions, by_env_steps):
        learner.train(154)
    assert by_decisions.high.steps == 52 and 196 < by_env_steps.high.steps <= 200
    assert by_env_steps.high.buffer.size == by_decisions.high.buffer.size == 52  # one transition per interval
    assert by_env_steps.high.training_epsilon() < 0.1 < 0.7 < by_decisions.high.training_epsilon()
    # learning starts after 50 env steps, then a gradient step per 4 of them; after 52 decisions, one
    assert by_decisions.high.updates == 1 and by_env_steps.high.updates >= 36


def test_high_clock_env_steps_is_the_default_bit_for_bit():
    default = SoCDQNCatch(size=24, asi=2, seed=5, config=QUICK)
    explicit = SoCDQNCatch(size=24, asi=2, seed=5, config=QUICK, high_clock="env_steps")
    for learner in (default, explicit):
        learner.train(150)
    assert default.high.updates > 0 and default.high.steps == explicit.high.steps == 150
    _assert_same_state(default, explicit)


def test_a_checkpoint_from_before_the_clock_option_loads_with_the_decisions_clock(tmp_path: Path):
    import json as json_module

    learner = SoCDQNCatch(size=24, asi=2, seed=1, config=QUICK, high_clock="decisions")
    learner.train(60)
    learner.save(tmp_path / "old.ckpt")
    # rewrite it as the code before the option wrote it: no high_clock among the kwargs
    with zipfile.ZipFile(tmp_path / "old.ckpt") as source, zipfile.ZipFile(tmp_path / "older.ckpt", "w") as target:
        for item in source.infolist():
            data = source.read(item.filename)
            if item.filename == "checkpoint.json":
                tree = json_module.loads(data)
                state = tree["state"] if "state" in tree else tree
                found = [state]
                while found:  # drop every "high_clock" key wherever the kwargs sit in the tree
                    node = found.pop()
                    if isinstance(node, dict):
                        node.pop("high_clock", None)
                        found.extend(node.values())
                    elif isinstance(node, list):
                        found.extend(node)
                data = json_module.dumps(tree).encode()
            target.writestr(item, data)
    resumed = SoCDQNCatch.load(tmp_path / "older.ckpt")
    assert resumed.high_clock == "decisions"
    resumed.train(40)
    learner.train(40)
    _assert_same_state(resumed, learner)


def test_a_bad_high_clock_raises_before_anything_is_built():
    import warnings

    for bad in ("env-steps", "steps", "", None, 4):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # the schedule's CyclicParallelWarning would come first otherwise
            with pytest.raises(ValueError, match=r"high_clock must be one of \('decisions', 'env_steps'\)"):
                SoCDQNCatch(size=13, seed=0, high_clock=bad)


def test_high_clock_survives_a_checkpoint_and_training_continues_exactly(tmp_path: Path):
    kwargs = {"size": 24, "asi": 3, "seed": 2, "config": QUICK, "high_clock": "env_steps"}
    learner = SoCDQNCatch(**kwargs)
    learner.train(200)
    twin = SoCDQNCatch(**kwargs)
    twin.train(121)  # mid-episode and mid-interval
    twin.save(tmp_path / "soc.ckpt")
    resumed = SoCDQNCatch.load(tmp_path / "soc.ckpt")
    assert resumed.high_clock == "env_steps" and resumed._kwargs["high_clock"] == "env_steps"
    assert resumed.high.steps == twin.high.steps > 100
    resumed.train(79)
    _assert_same_state(resumed, learner)
    assert resumed.high.updates == learner.high.updates > 0


def test_the_default_optimizer_is_the_rmsprop_reading():
    """The protocol's decision (docs/protocol.md, section 3): the table's 0.95 is RMSprop's decay, no momentum."""
    reading = paper_table.OPTIMIZER_READINGS["rmsprop"]
    for column in (paper_table.CATCH, paper_table.PAC_BOY):
        assert {field: getattr(column, field) for field in reading} == reading
    assert {field: getattr(DQNConfig(), field) for field in reading} == reading

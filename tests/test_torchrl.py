"""TorchRL: our envs through PettingZooWrapper (specs, varying agents) and a short DQN that learns Catch.

Needs the ``torchrl`` extra; skipped without it.
"""

from __future__ import annotations

from pathlib import Path

import catalogue
import pytest
from scripts import load_script

pytest.importorskip("torchrl")

import torch  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from soc_envs.integrations.torchrl import make_torchrl_env  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "torchrl_catch.py"


def load_example():
    return load_script(EXAMPLE, "torchrl_catch_example")


@pytest.mark.parametrize("config", catalogue.params("torchrl"))
def test_check_env_specs(config):
    check_env_specs(make_torchrl_env(config.parallel_env(), seed=0))


def test_groups_and_catch_info():
    env = make_torchrl_env(catalogue.get("catch-10").parallel_env(), seed=0)
    assert env.group_map == {"high": ["high_0"], "low": ["low_0"]}
    rollout = env.rollout(9, break_when_any_done=False)  # one episode: N - 1 steps
    decisions = rollout["next", "high", "info", "decision_step"][:, 0]
    assert decisions.tolist() == [0.0, 1.0] * 4 + [0.0]  # asi = 2; the last step ends the episode
    assert rollout["next", "done"][:, 0].tolist() == [False] * 8 + [True]


def test_pac_boy_mask_tracks_live_fruit_agents():
    par = catalogue.get("pac-boy-one-hot-60-cycles").parallel_env()
    env = make_torchrl_env(par, seed=3)
    assert {g: len(a) for g, a in env.group_map.items()} == {"fruit": 75, "ghost": 2}
    td = env.reset(seed=3)
    live = set(par.agents)
    assert td["fruit", "mask"].tolist() == [f"fruit_{i}" in live for i in range(75)]
    assert len(live) < 77  # the episode starts with only some fruit agents: the wrapper must cope
    rollout = env.rollout(60, break_when_any_done=False)
    counts = rollout["next", "fruit", "mask"].sum(-1)
    assert (counts[1:] <= counts[:-1]).all()  # agents only leave within an episode
    assert rollout["next", "ghost", "mask"][:-1].all()  # ghosts stay to the end; at the end nobody is live
    assert not rollout["next", "fruit", "mask"][-1].any()
    # the episode is done when every agent is (done_on_any=False), here at the 60-step truncation
    done = rollout["next", "done"][:, 0]
    assert done.nonzero().flatten().tolist() == [59]
    assert rollout["next", "truncated"][59].item()


def test_make_torchrl_env_rejects_bad_input():
    with pytest.raises(ValueError, match="one_hot"):
        make_torchrl_env(catalogue.get("pac-boy").parallel_env())  # Discrete observations
    with pytest.raises(ValueError, match="use_mask"):
        make_torchrl_env(catalogue.get("catch-24").parallel_env(), use_mask=False)
    with pytest.raises(TypeError, match="ParallelEnv"):
        make_torchrl_env(catalogue.get("catch-24").env_fn())  # the AEC view


@pytest.mark.slow
def test_independent_q_learns_catch_24():
    """The example's DQN on the low agent, 6000 frames (about 45 s): far above a random paddle."""
    example = load_example()
    torch.set_num_threads(1)
    result = example.train(example.Args(seed=0))
    # measured with these seeds: random -0.92, trained +0.24 (seeds 1, 2: +0.32, +0.24)
    assert result["random_score"] < -0.8
    assert result["trained_score"] > result["random_score"] + 0.6


def test_docs_recipe_runs():
    import re

    doc = (EXAMPLE.parents[1] / "docs" / "integrations" / "torchrl.md").read_text()
    for block in re.findall(r"```python\n(.*?)```", doc, flags=re.S):
        exec(compile(block, "docs/integrations/torchrl.md", "exec"), {})


def test_the_stock_wrapper_runs_catch_as_the_tutorials_use_it():
    """Catch's reset infos carry every step key, so TorchRL's PettingZooWrapper needs nothing of ours."""
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    from soc_envs import catch_v0

    env = PettingZooWrapper(env=catch_v0.parallel_env(), use_mask=False)
    check_env_specs(env)
    rollout = env.rollout(100)
    assert rollout.batch_size[0] == 23  # one episode of Catch 24, then done
    assert ("next", "high", "info", "interval_length") in rollout.keys(include_nested=True)

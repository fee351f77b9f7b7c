"""The speed cases of the vector APIs build and run (one tiny call each; nothing is timed here)."""

from __future__ import annotations

import pytest

from baselines.bench import speed, speed_vector_apis, speed_views


def test_the_cases_are_in_the_speed_table_once_each():
    names = [case.name for case in speed.cases()]
    assert len(set(names)) == len(names)
    assert {case.name for case in speed_vector_apis.cases()} <= set(names)


@pytest.mark.parametrize("case", speed_vector_apis.cases(), ids=lambda case: case.name)
def test_each_timed_callable_runs_one_step(case):
    if case.name.startswith("torchrl_vector"):
        pytest.importorskip("torchrl")
    ours, reference = case.build(True)
    games = int(case.name.split("B=")[1])
    assert ours(1) == games
    # make_vec's reference is the in-house vector env at the same B; TorchRL's, one wrapped game
    assert reference(1) == (1 if case.name.startswith("torchrl_vector") else games)
    assert ours(2) == 2 * games  # runs on from where it was (episode ends included over time)


@pytest.mark.parametrize("case", speed_views.cases(), ids=lambda case: case.name)
def test_each_view_case_runs_a_few_steps(case):
    if case.name.startswith("puffer_"):
        pytest.importorskip("pufferlib")
    ours, reference = case.build(True)
    assert ours(3) > 0 and reference(3) > 0
    assert {case.name for case in speed_views.cases()} <= {c.name for c in speed.cases()}

"""The two readings of the Pac-Boy transfer experiment: pre-trained agents keep learning, or are frozen.

``SoCTabularPacBoy(after_pretrain=...)``: ``"keep_learning"`` (the default, the behaviour
from before the option, bit for bit) or ``"frozen"`` (the groups ``pretrain`` trained learn
no more in ``train``; the other agents learn as usual).
"""

from __future__ import annotations

import numpy as np
import pytest
from bitwise import assert_same

from baselines.tabular.soc_pac_boy import SoCTabularPacBoy

STEPS = 600  # env steps of each phase: small, and enough for every table to move


def _tables(learner: SoCTabularPacBoy) -> tuple[np.ndarray, np.ndarray]:
    return learner.fruit_q.copy(), learner.ghost_q.copy()


def _pretrained(which: str, after_pretrain: str, backend: str = "numpy", **kwargs) -> SoCTabularPacBoy:
    learner = SoCTabularPacBoy(seed=3, num_envs=2, after_pretrain=after_pretrain, backend=backend, **kwargs)
    learner.pretrain(which, STEPS)
    return learner


@pytest.mark.parametrize(
    ("which", "frozen", "learning"), [("ghosts", "ghost_q", "fruit_q"), ("fruits", "fruit_q", "ghost_q")]
)
def test_frozen_groups_keep_their_tables_and_the_others_learn(which, frozen, learning):
    learner = _pretrained(which, "frozen")
    assert learner.pretrained_groups == {which}
    before = {name: getattr(learner, name).copy() for name in ("fruit_q", "ghost_q")}
    assert before[frozen].any()  # pre-training did train the group that is now frozen
    learner.train(STEPS)
    assert learner.env_steps == STEPS
    assert_same(getattr(learner, frozen), before[frozen], frozen)
    assert not np.array_equal(getattr(learner, learning), before[learning])


def test_frozen_both_groups_learn_nothing_but_still_play():
    learner = _pretrained("both", "frozen")
    before = _tables(learner)
    state = learner._train.state
    learner.train(STEPS)
    assert_same(_tables(learner), before)
    assert learner.env_steps == STEPS and learner._train.state is not state
    # the frozen tables still act: the greedy policy of the pre-trained tables, as a fresh copy plays it
    copy = SoCTabularPacBoy(seed=3, num_envs=2, backend="numpy")
    copy.fruit_q[...], copy.ghost_q[...] = before
    assert learner.evaluate(500) == copy.evaluate(500)


@pytest.mark.parametrize("which", ["ghosts", "fruits", "both"])
def test_keep_learning_trains_every_group(which):
    learner = _pretrained(which, "keep_learning")
    fruit_q, ghost_q = _tables(learner)
    learner.train(STEPS)
    assert not np.array_equal(learner.fruit_q, fruit_q)
    assert not np.array_equal(learner.ghost_q, ghost_q)


@pytest.mark.parametrize("backend", ["numpy", "auto"])
def test_default_is_keep_learning_bit_for_bit(backend):
    runs = []
    for kwargs in ({}, {"after_pretrain": "keep_learning"}):
        learner = SoCTabularPacBoy(seed=5, num_envs=2, backend=backend, **kwargs)
        learner.pretrain("ghosts", STEPS)
        learner.train(STEPS)
        runs.append((learner, learner.evaluate(500)))
    (a, ra), (b, rb) = runs
    assert a.after_pretrain == b.after_pretrain == "keep_learning"
    assert_same(_tables(a), _tables(b))
    assert repr(ra) == repr(rb)  # repr: NaN (no episode ended) equals NaN
    assert a._config() == b._config() and "after_pretrain" not in a._config()  # the config of before


def test_frozen_without_pretraining_changes_nothing():
    runs = []
    for after_pretrain, pretrain_steps in (("keep_learning", None), ("frozen", None), ("frozen", 0)):
        learner = SoCTabularPacBoy(seed=7, num_envs=2, after_pretrain=after_pretrain, backend="numpy")
        if pretrain_steps is not None:
            learner.pretrain("both", pretrain_steps)  # no steps: nothing pre-trained, nothing frozen
        learner.train(STEPS)
        assert learner.pretrained_groups == frozenset()
        runs.append((_tables(learner), learner.evaluate(500)))
    for tables, result in runs[1:]:
        assert_same(tables, runs[0][0])
        assert repr(result) == repr(runs[0][1])


@pytest.mark.parametrize("value", ["freeze", "Frozen", "", "keep learning", None, 1, True])
def test_bad_after_pretrain_raises_value_error(value):
    with pytest.raises(ValueError, match=r"after_pretrain must be one of \('keep_learning', 'frozen'\)"):
        SoCTabularPacBoy(seed=0, after_pretrain=value)


@pytest.mark.parametrize("after_pretrain", ["frozen", "keep_learning"])
def test_save_load_keeps_the_reading_and_continues_identically(tmp_path, after_pretrain):
    learner = _pretrained("ghosts", after_pretrain)
    learner.train(STEPS)
    learner.save(tmp_path / "run.ckpt")
    loaded = SoCTabularPacBoy.load(tmp_path / "run.ckpt", backend="numpy")
    assert loaded.after_pretrain == after_pretrain and loaded.pretrained_groups == {"ghosts"}
    assert loaded._config() == learner._config()
    ghost_q = learner.ghost_q.copy()
    for each in (learner, loaded):
        each.train(STEPS)
    assert_same(_tables(loaded), _tables(learner))
    assert repr(loaded.evaluate(500)) == repr(learner.evaluate(500))
    assert np.array_equal(loaded.ghost_q, ghost_q) == (after_pretrain == "frozen")
    # pre-training goes on after the load too, and still freezes what it trained
    for each in (learner, loaded):
        each.pretrain("fruits", 200)
        each.train(STEPS)
    assert_same(_tables(loaded), _tables(learner))
    assert loaded.pretrained_groups == {"ghosts", "fruits"}


@pytest.mark.parametrize("which", ["ghosts", "fruits", "both"])
@pytest.mark.parametrize("num_envs", [1, 4])
def test_frozen_numba_equals_numpy(which, num_envs):
    pytest.importorskip("numba")
    pair = []
    for backend in ("numpy", "numba"):
        learner = SoCTabularPacBoy(seed=2, num_envs=num_envs, after_pretrain="frozen", backend=backend, max_steps=50)
        learner.pretrain(which, 100 * num_envs)
        learner.train(150 * num_envs)
        pair.append(learner)
    numpy_learner, numba_learner = pair
    assert numba_learner.backend == "numba"
    assert_same(_tables(numba_learner), _tables(numpy_learner))
    for name in ("pacboy", "ghosts", "fruits", "t"):
        assert_same(getattr(numba_learner._train.state, name), getattr(numpy_learner._train.state, name), name)
    assert repr(numba_learner.evaluate(300)) == repr(numpy_learner.evaluate(300))

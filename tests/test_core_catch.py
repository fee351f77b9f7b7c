"""The batched Catch core and its SoC decomposition, on hand-built states."""

from __future__ import annotations

import numpy as np
import pytest

from soc_envs.core import catch, catch_soc
from soc_envs.core.catch import LEFT, RIGHT, SILENT, STAY, CatchConfig, CatchState
from soc_envs.core.catch_soc import CatchSoCState
from soc_envs.core.rng import BatchUniforms, generators_from_seeds


def uniforms(*seeds: int) -> BatchUniforms:
    return BatchUniforms(generators_from_seeds(list(seeds)))


def game(ball_x, ball_y, paddle_x, t=None) -> CatchState:
    """A batch of games from per-row lists (or scalars for B = 1)."""
    ball_x = np.atleast_1d(np.asarray(ball_x, dtype=np.int64))
    ball_y = np.broadcast_to(np.asarray(ball_y, dtype=np.int64), ball_x.shape).copy()
    paddle_x = np.broadcast_to(np.asarray(paddle_x, dtype=np.int64), ball_x.shape).copy()
    t = ball_y.copy() if t is None else np.broadcast_to(np.asarray(t, dtype=np.int64), ball_x.shape).copy()
    return CatchState(ball_x, ball_y, paddle_x, t)


def soc(config: CatchConfig, g: CatchState, message=None, ret=0.0, length=0) -> CatchSoCState:
    batch = g.ball_x.shape[0]
    msg = config.initial_message if message is None else message
    return CatchSoCState(
        game=g,
        message=np.full(batch, msg, dtype=np.int64),
        interval_return=np.full(batch, ret, dtype=np.float64),
        interval_length=np.full(batch, length, dtype=np.int64),
    )


def actions(*values: int) -> np.ndarray:
    return np.array(values, dtype=np.int64)


def assert_game(state: CatchState, ball_x, ball_y, paddle_x, t) -> None:
    np.testing.assert_array_equal(state.ball_x, np.atleast_1d(ball_x))
    np.testing.assert_array_equal(state.ball_y, np.atleast_1d(ball_y))
    np.testing.assert_array_equal(state.paddle_x, np.atleast_1d(paddle_x))
    np.testing.assert_array_equal(state.t, np.atleast_1d(t))


# -- the flat game -------------------------------------------------------------------------


@pytest.mark.parametrize("size", [5, 6, 24, 84])
def test_reset_puts_the_ball_on_the_top_row_and_the_paddle_in_the_middle(size):
    config = CatchConfig(size=size, bbox=5)
    batch = 100 * size
    state = catch.reset(config, uniforms(*range(batch)))
    assert state.ball_x.dtype == np.int64
    np.testing.assert_array_equal(state.ball_y, 0)
    np.testing.assert_array_equal(state.paddle_x, size // 2)  # bsuite: columns // 2
    np.testing.assert_array_equal(state.t, 0)
    # uniform over the columns: 100 expected per column (more than 5 standard deviations of slack)
    counts = np.bincount(state.ball_x, minlength=size)
    assert counts.size == size
    assert np.all(counts > 50) and np.all(counts < 150)


def test_catch_gives_plus_one_and_terminates():
    config = CatchConfig(size=5, bbox=5)
    before = game(ball_x=2, ball_y=3, paddle_x=2, t=3)
    out = catch.step(config, before, actions(STAY))
    assert_game(out.state, ball_x=2, ball_y=4, paddle_x=2, t=4)
    assert out.reward.dtype == np.float32
    np.testing.assert_array_equal(out.reward, [1.0])
    np.testing.assert_array_equal(out.terminated, [True])
    np.testing.assert_array_equal(out.truncated, [False])
    # the input state is not modified
    assert_game(before, ball_x=2, ball_y=3, paddle_x=2, t=3)


def test_the_paddle_moves_before_the_ball_lands():
    config = CatchConfig(size=5, bbox=5)
    # paddle one pixel left / right of the ball moves under it on the last step
    out = catch.step(config, game(ball_x=[3, 1], ball_y=3, paddle_x=2), actions(RIGHT, LEFT))
    np.testing.assert_array_equal(out.state.paddle_x, [3, 1])
    np.testing.assert_array_equal(out.reward, [1.0, 1.0])
    # ... and moves away from it
    out = catch.step(config, game(ball_x=[2, 2], ball_y=3, paddle_x=2), actions(LEFT, RIGHT))
    np.testing.assert_array_equal(out.reward, [-1.0, -1.0])
    np.testing.assert_array_equal(out.terminated, [True, True])


def test_miss_gives_minus_one_and_terminates():
    config = CatchConfig(size=5, bbox=5)
    out = catch.step(config, game(ball_x=4, ball_y=3, paddle_x=0, t=3), actions(RIGHT))
    assert_game(out.state, ball_x=4, ball_y=4, paddle_x=1, t=4)
    np.testing.assert_array_equal(out.reward, [-1.0])
    np.testing.assert_array_equal(out.terminated, [True])
    np.testing.assert_array_equal(out.truncated, [False])


def test_steps_before_the_bottom_give_zero():
    config = CatchConfig(size=24)
    out = catch.step(config, game(ball_x=[0, 12, 23], ball_y=[0, 10, 21], paddle_x=[0, 12, 23]), actions(1, 1, 1))
    np.testing.assert_array_equal(out.state.ball_y, [1, 11, 22])
    np.testing.assert_array_equal(out.state.t, [1, 11, 22])
    np.testing.assert_array_equal(out.reward, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(out.terminated, [False, False, False])


@pytest.mark.parametrize("size", [5, 24, 84])
def test_paddle_is_clipped_at_both_edges(size):
    config = CatchConfig(size=size, bbox=min(15, size))
    last = size - 1
    g = game(ball_x=[0, 0, 0, 0, 0, 0], ball_y=0, paddle_x=[0, 0, 1, last, last, last - 1])
    out = catch.step(config, g, actions(LEFT, RIGHT, LEFT, RIGHT, LEFT, RIGHT))
    np.testing.assert_array_equal(out.state.paddle_x, [0, 1, 0, last, last - 1, last])
    np.testing.assert_array_equal(out.state.ball_x, g.ball_x)  # the ball falls straight


@pytest.mark.parametrize("size", [5, 24, 84])
def test_episode_is_exactly_size_minus_one_steps(size):
    config = CatchConfig(size=size, bbox=min(15, size))
    assert config.episode_steps == size - 1
    rng = np.random.default_rng(size)
    state = catch.reset(config, uniforms(*range(16)))
    for t in range(1, size):
        out = catch.step(config, state, rng.integers(0, 3, size=16))
        state = out.state
        np.testing.assert_array_equal(state.t, t)
        np.testing.assert_array_equal(state.ball_y, t)
        assert not out.truncated.any()
        if t < size - 1:
            assert not out.terminated.any()
            np.testing.assert_array_equal(out.reward, 0.0)
    assert out.terminated.all()
    np.testing.assert_array_equal(out.reward, np.where(state.paddle_x == state.ball_x, 1.0, -1.0))


def test_max_steps_truncates_with_zero_reward():
    config = CatchConfig(size=24, max_steps=5)
    assert config.episode_steps == 5
    state = game(ball_x=[3, 20], ball_y=0, paddle_x=12)
    for t in range(1, 6):
        out = catch.step(config, state, actions(STAY, STAY))
        state = out.state
        np.testing.assert_array_equal(out.truncated, t == 5)
        np.testing.assert_array_equal(out.terminated, False)
        np.testing.assert_array_equal(out.reward, 0.0)


@pytest.mark.parametrize("max_steps", [23, 24, 100])
def test_max_steps_at_or_beyond_the_landing_terminates_without_truncation(max_steps):
    config = CatchConfig(size=24, max_steps=max_steps)
    assert config.episode_steps == 23
    out = catch.step(config, game(ball_x=12, ball_y=22, paddle_x=12), actions(STAY))
    np.testing.assert_array_equal(out.terminated, [True])
    np.testing.assert_array_equal(out.truncated, [False])
    np.testing.assert_array_equal(out.reward, [1.0])


def test_screen_marks_ball_and_paddle():
    config = CatchConfig(size=5, bbox=5)
    scr = catch.screen(config, game(ball_x=[1, 3], ball_y=[0, 4], paddle_x=[2, 3]))
    assert scr.dtype == np.uint8 and scr.shape == (2, 5, 5)
    expected = np.zeros((2, 5, 5), dtype=np.uint8)
    expected[0, 0, 1] = 1
    expected[0, 4, 2] = 1
    expected[1, 4, 3] = 1  # ball on the paddle: one pixel
    np.testing.assert_array_equal(scr, expected)


# -- the low agent's bounding box ----------------------------------------------------------


def box(size, bbox, ball_x, ball_y, paddle_x) -> np.ndarray:
    config = CatchConfig(size=size, bbox=bbox)
    out = catch.bounding_box(config, game(ball_x, ball_y, paddle_x))
    assert out.dtype == np.uint8 and out.shape == (1, bbox, bbox)
    return out[0]


def only(bbox, *pixels) -> np.ndarray:
    out = np.zeros((bbox, bbox), dtype=np.uint8)
    for r, c in pixels:
        out[r, c] = 1
    return out


def test_box_shows_the_ball_inside():
    # N = 24, bbox = 15: rows 9..23, paddle at column 12 -> columns 5..19
    np.testing.assert_array_equal(box(24, 15, ball_x=5, ball_y=9, paddle_x=12), only(15, (14, 7), (0, 0)))
    np.testing.assert_array_equal(box(24, 15, ball_x=19, ball_y=9, paddle_x=12), only(15, (14, 7), (0, 14)))
    np.testing.assert_array_equal(box(24, 15, ball_x=14, ball_y=20, paddle_x=12), only(15, (14, 7), (11, 9)))


@pytest.mark.parametrize(("ball_x", "ball_y"), [(4, 9), (20, 9), (12, 8), (12, 0), (0, 23), (23, 23)])
def test_box_hides_the_ball_outside(ball_x, ball_y):
    np.testing.assert_array_equal(box(24, 15, ball_x, ball_y, paddle_x=12), only(15, (14, 7)))


def test_box_is_zero_padded_at_the_left_edge():
    # paddle at column 0: box columns 0..6 are off screen
    b = box(24, 15, ball_x=0, ball_y=20, paddle_x=0)
    np.testing.assert_array_equal(b, only(15, (14, 7), (11, 7)))
    assert not b[:, :7].any()
    b = box(24, 15, ball_x=7, ball_y=12, paddle_x=0)
    np.testing.assert_array_equal(b, only(15, (14, 7), (3, 14)))
    np.testing.assert_array_equal(box(24, 15, ball_x=8, ball_y=12, paddle_x=0), only(15, (14, 7)))


def test_box_is_zero_padded_at_the_right_edge():
    # paddle at column 23: box columns 8..14 are off screen
    b = box(24, 15, ball_x=23, ball_y=9, paddle_x=23)
    np.testing.assert_array_equal(b, only(15, (14, 7), (0, 7)))
    assert not b[:, 8:].any()
    np.testing.assert_array_equal(box(24, 15, ball_x=16, ball_y=22, paddle_x=23), only(15, (14, 7), (13, 0)))
    np.testing.assert_array_equal(box(24, 15, ball_x=15, ball_y=22, paddle_x=23), only(15, (14, 7)))


def test_box_of_side_one_and_even_side():
    np.testing.assert_array_equal(box(5, 1, ball_x=2, ball_y=0, paddle_x=2), only(1, (0, 0)))
    # bbox = 4: rows 1..4, paddle at column 2 of the box
    np.testing.assert_array_equal(box(5, 4, ball_x=0, ball_y=1, paddle_x=2), only(4, (3, 2), (0, 0)))
    np.testing.assert_array_equal(box(5, 4, ball_x=4, ball_y=1, paddle_x=2), only(4, (3, 2)))
    np.testing.assert_array_equal(box(5, 4, ball_x=3, ball_y=2, paddle_x=2), only(4, (3, 2), (1, 3)))


@pytest.mark.parametrize(("size", "bbox"), [(5, 1), (5, 5), (7, 4), (24, 15), (24, 24), (30, 9), (84, 15)])
def test_box_matches_a_padded_crop_of_the_screen(size, bbox):
    config = CatchConfig(size=size, bbox=bbox)
    rng = np.random.default_rng(size * 100 + bbox)
    batch = 200
    g = game(rng.integers(0, size, batch), rng.integers(0, size - 1, batch), rng.integers(0, size, batch))
    boxes = catch.bounding_box(config, g)
    padded = np.pad(catch.screen(config, g), ((0, 0), (0, 0), (bbox, bbox)))
    for i in range(batch):
        left = g.paddle_x[i] - bbox // 2 + bbox
        expected = padded[i, size - bbox :, left : left + bbox]
        np.testing.assert_array_equal(boxes[i], expected)
        assert boxes[i, bbox - 1, bbox // 2] == 1  # the paddle is always there


# -- the SoC decomposition -----------------------------------------------------------------


def run_messages(config: CatchConfig, sent: list[int]) -> tuple[list[int], list[bool]]:
    """Step a fresh env with the high agent sending ``sent``; the held messages and decision flags."""
    state = catch_soc.reset(config, uniforms(0))
    held, decisions = [], []
    for m in sent:
        decisions.append(bool(catch_soc.is_decision_step(config, state)[0]))
        state = catch_soc.step(config, state, actions(m), actions(STAY)).state
        held.append(int(state.message[0]))
    return held, decisions


def test_message_is_held_between_decisions_asi_2():
    config = CatchConfig(size=24, asi=2)
    held, decisions = run_messages(config, [RIGHT, LEFT, LEFT, STAY, RIGHT, LEFT, STAY])
    assert decisions == [True, False, True, False, True, False, True]
    assert held == [RIGHT, RIGHT, LEFT, LEFT, RIGHT, RIGHT, STAY]


def test_message_is_held_between_decisions_asi_3():
    config = CatchConfig(size=24, asi=3)
    held, decisions = run_messages(config, [RIGHT, LEFT, LEFT, LEFT, STAY, RIGHT, STAY])
    assert decisions == [True, False, False, True, False, False, True]
    assert held == [RIGHT, RIGHT, RIGHT, LEFT, LEFT, LEFT, STAY]


def test_asi_1_takes_every_message():
    config = CatchConfig(size=24, asi=1)
    sent = [RIGHT, LEFT, STAY, LEFT, RIGHT]
    held, decisions = run_messages(config, sent)
    assert all(decisions) and held == sent


def test_initial_message():
    assert CatchConfig().initial_message == STAY and CatchConfig().num_messages == 3
    penalty = CatchConfig(comm_penalty=0.1)
    assert penalty.initial_message == SILENT and penalty.num_messages == 4
    state = catch_soc.reset(penalty, uniforms(1, 2))
    np.testing.assert_array_equal(state.message, [SILENT, SILENT])
    np.testing.assert_array_equal(state.interval_length, 0)
    np.testing.assert_array_equal(state.interval_return, 0.0)


def test_low_bonus_uses_the_message_it_saw_at_the_previous_step():
    config = CatchConfig(size=24, asi=1, comm_reward=0.1)
    # three rows: the low agent plays left, stay, right in every step
    state = soc(config, game(ball_x=[12, 12, 12], ball_y=0, paddle_x=12))
    flat = actions(LEFT, STAY, RIGHT)
    sent = [RIGHT, LEFT, LEFT, STAY]
    seen = [STAY, RIGHT, LEFT, LEFT]  # the initial no-op, then each message one step late
    for m, s in zip(sent, seen, strict=True):
        obs = catch_soc.low_observation(config, state)
        np.testing.assert_array_equal(obs[:, -3:], np.eye(3, dtype=np.uint8)[[s, s, s]])
        out = catch_soc.step(config, state, actions(m, m, m), flat)
        expected_low = np.where(flat == s, np.float32(0.1), np.float32(0.0))
        np.testing.assert_array_equal(out.rewards[:, 1], expected_low)
        np.testing.assert_array_equal(out.rewards[:, 0], 0.0)
        np.testing.assert_array_equal(out.flat_reward, 0.0)
        state = out.state


def test_low_bonus_adds_to_the_flat_reward():
    config = CatchConfig(size=5, bbox=5, asi=1, comm_reward=0.5)
    state = soc(config, game(ball_x=[2, 2], ball_y=3, paddle_x=2), message=STAY)
    out = catch_soc.step(config, state, actions(LEFT, LEFT), actions(STAY, LEFT))
    np.testing.assert_array_equal(out.flat_reward, [1.0, -1.0])
    np.testing.assert_allclose(out.rewards, [[1.0, 1.5], [-1.0, -1.0]])
    assert out.rewards.dtype == np.float32


def test_zero_comm_reward_gives_no_bonus():
    config = CatchConfig(size=24, comm_reward=0.0)
    state = soc(config, game(ball_x=[12, 12, 12], ball_y=0, paddle_x=12), message=LEFT)
    out = catch_soc.step(config, state, actions(0, 0, 0), actions(LEFT, STAY, RIGHT))
    np.testing.assert_array_equal(out.rewards, 0.0)


def test_silent_message_and_comm_penalty():
    config = CatchConfig(size=24, asi=2, comm_reward=0.1, comm_penalty=0.05)
    state = catch_soc.reset(config, uniforms(3, 4, 5))
    flat = actions(LEFT, STAY, RIGHT)
    sent = [SILENT, RIGHT, RIGHT, LEFT, SILENT, LEFT, STAY, STAY]
    held = [SILENT, SILENT, RIGHT, RIGHT, SILENT, SILENT, STAY, STAY]
    penalised = [False, False, True, False, False, False, True, False]
    seen = [SILENT] + held[:-1]
    for i, m in enumerate(sent):
        out = catch_soc.step(config, state, actions(m, m, m), flat)
        np.testing.assert_array_equal(out.state.message, held[i])
        expected_high = -np.float32(0.05) if penalised[i] else np.float32(0.0)
        np.testing.assert_array_equal(out.rewards[:, 0], expected_high)
        # silent never earns the bonus, whatever the low agent does
        bonus = (flat == seen[i]) & (seen[i] != SILENT)
        np.testing.assert_array_equal(out.rewards[:, 1], np.where(bonus, np.float32(0.1), np.float32(0.0)))
        state = out.state


def test_penalty_is_charged_at_every_non_silent_decision_with_asi_1():
    config = CatchConfig(size=5, bbox=5, asi=1, comm_penalty=0.25)
    state = soc(config, game(ball_x=[2, 2, 2, 2], ball_y=3, paddle_x=2))
    out = catch_soc.step(config, state, actions(LEFT, STAY, RIGHT, SILENT), actions(1, 1, 1, 1))
    # the last step: flat +1, minus the penalty for the three spoken messages
    np.testing.assert_allclose(out.rewards[:, 0], [0.75, 0.75, 0.75, 1.0])
    np.testing.assert_array_equal(out.flat_reward, 1.0)


def test_interval_return_over_one_long_interval():
    # asi = 4 on a 5 x 5 screen: one interval covers the whole episode (4 steps)
    config = CatchConfig(size=5, bbox=5, asi=4, high_gamma=0.9, comm_penalty=0.05)
    state = catch_soc.reset(config, uniforms(0))
    state.game.ball_x[:] = 0  # the paddle stays at column 2: a miss
    sent = [RIGHT, LEFT, LEFT, LEFT]
    high = [-0.05, 0.0, 0.0, -1.0]
    for k, m in enumerate(sent):
        out = catch_soc.step(config, state, actions(m), actions(STAY))
        np.testing.assert_allclose(out.rewards[:, 0], [high[k]], rtol=1e-6)
        expected = sum(0.9**j * high[j] for j in range(k + 1))
        np.testing.assert_allclose(out.state.interval_return, [expected], rtol=1e-6)
        np.testing.assert_array_equal(out.state.interval_length, [k + 1])
        np.testing.assert_array_equal(out.interval_end, [k == 3])
        np.testing.assert_array_equal(out.state.message, [RIGHT])
        state = out.state
    assert out.state.interval_return[0] == pytest.approx(-0.05 - 0.9**3, rel=1e-6)
    np.testing.assert_array_equal(out.terminated, [True])


def test_interval_return_resets_at_each_decision_step():
    # asi = 2 on 7 x 7: decisions at t = 0, 2, 4; the ball lands (caught) at the step from t = 5
    config = CatchConfig(size=7, bbox=7, asi=2, high_gamma=0.5, comm_penalty=0.25)
    state = soc(config, game(ball_x=3, ball_y=0, paddle_x=3))
    sent = [RIGHT, STAY, SILENT, LEFT, LEFT, RIGHT]
    high = [-0.25, 0.0, 0.0, 0.0, -0.25, 1.0]
    returns = [-0.25, -0.25, 0.0, 0.0, -0.25, -0.25 + 0.5 * 1.0]
    lengths = [1, 2, 1, 2, 1, 2]
    ends = [False, True, False, True, False, True]
    for k, m in enumerate(sent):
        out = catch_soc.step(config, state, actions(m), actions(STAY))
        np.testing.assert_allclose(out.rewards[:, 0], [high[k]], rtol=1e-6)
        np.testing.assert_allclose(out.state.interval_return, [returns[k]], rtol=1e-6, atol=1e-12)
        np.testing.assert_array_equal(out.state.interval_length, [lengths[k]])
        np.testing.assert_array_equal(out.interval_end, [ends[k]])
        state = out.state
    np.testing.assert_array_equal(out.terminated, [True])
    np.testing.assert_array_equal(out.flat_reward, [1.0])


def test_interval_return_without_penalty_is_the_discounted_flat_reward():
    config = CatchConfig(size=5, bbox=5, asi=3, high_gamma=0.8)
    # start mid-interval at t = 1 (decisions at t = 0 and 3), ball at column 0, paddle at 2
    state = soc(config, game(ball_x=0, ball_y=1, paddle_x=2, t=1), message=LEFT, ret=0.0, length=1)
    out = catch_soc.step(config, state, actions(RIGHT), actions(LEFT))  # t = 1
    np.testing.assert_array_equal(out.state.message, [LEFT])  # RIGHT was ignored
    np.testing.assert_array_equal(out.state.interval_length, [2])
    np.testing.assert_array_equal(out.state.interval_return, [0.0])
    np.testing.assert_array_equal(out.interval_end, [False])
    np.testing.assert_allclose(out.rewards, [[0.0, 0.1]], rtol=1e-6)
    out = catch_soc.step(config, out.state, actions(STAY), actions(LEFT))  # t = 2
    np.testing.assert_array_equal(out.state.message, [LEFT])
    np.testing.assert_array_equal(out.state.interval_length, [3])
    np.testing.assert_array_equal(out.interval_end, [True])  # t = 3 decides
    out = catch_soc.step(config, out.state, actions(STAY), actions(LEFT))  # t = 3: decision, the ball lands
    np.testing.assert_array_equal(out.state.message, [STAY])
    np.testing.assert_array_equal(out.state.game.paddle_x, [0])
    np.testing.assert_array_equal(out.flat_reward, [1.0])
    np.testing.assert_allclose(out.rewards, [[1.0, 1.1]], rtol=1e-6)  # the low agent saw LEFT
    np.testing.assert_array_equal(out.state.interval_length, [1])
    np.testing.assert_allclose(out.state.interval_return, [1.0])
    np.testing.assert_array_equal(out.interval_end, [True])
    np.testing.assert_array_equal(out.terminated, [True])


@pytest.mark.parametrize("asi", [1, 2, 3, 5])
def test_interval_end_flags_over_an_episode(asi):
    size = 24
    config = CatchConfig(size=size, asi=asi)
    state = catch_soc.reset(config, uniforms(7))
    for i in range(size - 1):
        assert bool(catch_soc.is_decision_step(config, state)[0]) == (i % asi == 0)
        out = catch_soc.step(config, state, actions(STAY), actions(STAY))
        assert bool(out.interval_end[0]) == ((i + 1) % asi == 0 or i + 1 == size - 1)
        assert out.state.interval_length[0] == i % asi + 1
        state = out.state
    assert out.terminated[0]


def test_interval_end_at_truncation():
    config = CatchConfig(size=24, asi=4, max_steps=3)
    state = catch_soc.reset(config, uniforms(7))
    ends = []
    for _ in range(3):
        out = catch_soc.step(config, state, actions(STAY), actions(STAY))
        ends.append(bool(out.interval_end[0]))
        state = out.state
    assert ends == [False, False, True]
    assert out.truncated[0] and not out.terminated[0]


def test_soc_step_does_not_modify_its_input():
    config = CatchConfig(size=24, asi=2, comm_penalty=0.1)
    state = soc(config, game(ball_x=3, ball_y=4, paddle_x=12, t=4), message=LEFT, ret=0.5, length=2)
    before = state.copy()
    catch_soc.step(config, state, actions(RIGHT), actions(RIGHT))
    for name in ("ball_x", "ball_y", "paddle_x", "t"):
        np.testing.assert_array_equal(getattr(state.game, name), getattr(before.game, name))
    np.testing.assert_array_equal(state.message, before.message)
    np.testing.assert_array_equal(state.interval_return, before.interval_return)
    np.testing.assert_array_equal(state.interval_length, before.interval_length)


def test_soc_observations():
    config = CatchConfig(size=24, bbox=15, comm_penalty=0.1)
    state = soc(config, game(ball_x=[12, 0], ball_y=[20, 0], paddle_x=[12, 3]), message=RIGHT)
    low = catch_soc.low_observation(config, state)
    assert low.dtype == np.uint8 and low.shape == (2, 15 * 15 + 4)
    np.testing.assert_array_equal(low[:, :225], catch.bounding_box(config, state.game).reshape(2, -1))
    np.testing.assert_array_equal(low[:, 225:], [[0, 0, 1, 0], [0, 0, 1, 0]])
    high = catch_soc.high_observation(config, state)
    assert high.dtype == np.uint8 and high.shape == (2, 1, 24, 24)
    np.testing.assert_array_equal(high[:, 0], catch.screen(config, state.game))


# -- config validation ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        {"size": 4},
        {"size": 0},
        {"size": -24},
        {"size": 24, "bbox": 25},
        {"size": 5, "bbox": 15},
        {"bbox": 0},
        {"asi": 0},
        {"asi": -1},
        {"comm_reward": -0.1},
        {"comm_penalty": -0.01},
        {"max_steps": 0},
        {"high_gamma": 1.5},
        {"low_gamma": -0.1},
        {"comm_reward": float("nan")},
        {"comm_reward": float("inf")},
        {"comm_penalty": float("inf")},
        {"high_gamma": float("nan")},
        {"low_gamma": float("-inf")},
    ],
)
def test_config_rejects_bad_values(kwargs):
    with pytest.raises(ValueError):
        CatchConfig(**kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"size": "24"},
        {"size": 24.5},
        {"size": 24.0},
        {"size": None},
        {"asi": True},
        {"asi": 2.0},
        {"bbox": "15"},
        {"max_steps": 10.0},
        {"comm_reward": "0.1"},
        {"comm_reward": True},
        {"comm_penalty": "0.1"},
        {"high_gamma": None},
    ],
)
def test_config_rejects_bad_types(kwargs):
    with pytest.raises(TypeError):
        CatchConfig(**kwargs)


def test_config_accepts_edge_values():
    CatchConfig(size=5, bbox=5, asi=1, comm_reward=0.0, comm_penalty=0.0, high_gamma=1.0, low_gamma=0.0)
    CatchConfig(size=np.int64(24), asi=np.int32(3), comm_reward=np.float32(0.1))
    CatchConfig(size=84, bbox=1, max_steps=1)

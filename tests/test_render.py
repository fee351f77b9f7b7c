"""Rendering: the pictures show what the state holds."""

from __future__ import annotations

import catalogue
import gymnasium as gym
import numpy as np
import pytest

import soc_envs  # noqa: F401
from soc_envs import render
from soc_envs.core import pac_boy_maze as maze


def test_catch_rgb_shows_ball_paddle_box_and_message():
    env = catalogue.get("catch-24").parallel_env(render_mode="rgb_array")
    env.reset(seed=5)
    env.step({"high_0": 2, "low_0": 1})
    frame = env.render()
    state = env.state_arrays.game
    scale = max(2, 240 // 24)
    assert frame.dtype == np.uint8 and frame.shape == (24 * scale + 3 * scale, 24 * scale, 3)
    by, bx = int(state.ball_y[0]), int(state.ball_x[0])
    assert tuple(frame[by * scale + scale // 2, bx * scale + scale // 2]) == render.BALL
    px = int(state.paddle_x[0])
    assert tuple(frame[23 * scale + scale // 2, px * scale + scale // 2]) == render.PADDLE
    assert (frame == render.BOX).all(axis=2).sum() > 0
    # the message strip lights square 2 (right), which the high agent just sent
    lit = (frame[24 * scale :] == render.MESSAGE_ON).all(axis=2)
    columns = np.nonzero(lit.any(axis=0))[0]
    assert columns.min() == 2 * 3 * scale + scale


def test_catch_ansi():
    env = catalogue.get("catch-6-bbox5").parallel_env(render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    rows = text.splitlines()
    assert len(rows) == 6 and all(len(r) == 6 for r in rows)
    assert rows[0].count("o") == 1 and rows[5] == "...=.."


def test_pac_boy_rgb_and_ansi_match_the_state():
    env = catalogue.get("pac-boy").parallel_env(render_mode="rgb_array")
    env.reset(seed=2)
    frame = env.render()
    assert frame.shape == (11 * render.CELL, 11 * render.CELL, 3) and frame.dtype == np.uint8
    c = render.CELL
    for y, x in np.argwhere(maze.WALLS):
        assert tuple(frame[y * c + c // 2, x * c + c // 2]) == render.WALL
    state = env.state_arrays
    fruit_pixels = (frame == render.FRUIT).all(axis=2)
    lit_cells = {(y // c, x // c) for y, x in np.argwhere(fruit_pixels)}
    fruit_cells = maze.FRUIT_CELLS[np.nonzero(state.fruits[0])[0]]
    expected = {(int(maze.CELL_Y[cell]), int(maze.CELL_X[cell])) for cell in fruit_cells}
    ghost_cells = {(int(maze.CELL_Y[g]), int(maze.CELL_X[g])) for g in state.ghosts[0]}
    assert lit_cells == expected - ghost_cells
    text = catalogue.get("pac-boy").parallel_env(render_mode="ansi")
    text.reset(seed=2)
    grid = text.render()
    assert grid.count("#") == 45 and grid.count("P") == 1
    assert grid.count("*") == len(expected - ghost_cells)


@pytest.mark.parametrize("config", catalogue.params("render"))
def test_human_mode_runs_headless(config):
    pytest.importorskip("pygame")
    env = config.parallel_env(render_mode="human")
    env.reset(seed=0)
    assert env.render() is None
    env.close()
    env.close()


@pytest.mark.parametrize("config", catalogue.flat_params("render"))
def test_flat_views_render(config):
    env = gym.make(config.gym_id, **config.kwargs(render_mode="rgb_array"))
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8


def test_render_before_reset_is_an_error():
    with pytest.raises(ValueError, match="before reset"):
        catalogue.get("catch-24").parallel_env(render_mode="rgb_array").render()

"""Pictures of the games: ``rgb_array`` frames, ``ansi`` text and a ``human`` window.

Frames are drawn with numpy alone. The ``human`` mode opens a pygame window, imported
only when the first frame is shown, so the envs import without pygame or a display
(set ``SDL_VIDEODRIVER=dummy`` to run it headless).
"""

from __future__ import annotations

import numpy as np

from soc_envs.core import catch
from soc_envs.core import pac_boy_maze as maze
from soc_envs.core.catch import CatchConfig, CatchState
from soc_envs.core.falling_fruit import FallingFruitConfig, FallingFruitState
from soc_envs.core.fruit_collection import FruitCollectionConfig, FruitCollectionState
from soc_envs.core.pac_boy import PacBoyState

BACKGROUND = (12, 12, 20)
WALL = (40, 60, 200)
FRUIT = (80, 220, 90)
PACBOY = (250, 220, 40)
GHOSTS = ((230, 40, 40), (250, 140, 200))
BALL = (250, 150, 30)
PADDLE = (240, 240, 240)
BOX = (60, 200, 120)
MESSAGE_ON = (250, 220, 40)
MESSAGE_OFF = (70, 70, 80)

CELL = 24
"""Pixels per Pac-Boy cell."""


def _disc(size: int, radius: float) -> np.ndarray:
    yy, xx = np.mgrid[:size, :size] + 0.5 - size / 2
    return xx**2 + yy**2 <= radius**2


def catch_rgb(config: CatchConfig, state: CatchState, message: int | None = None) -> np.ndarray:
    """uint8[H, W, 3] picture of env 0 of ``state``: ball, paddle, the low agent's box.

    Below the screen a strip of 3 (or 4) squares lights the message the low agent sees
    (left, no-op, right, silent), when ``message`` is given.
    """
    n = config.size
    scale = max(2, 240 // n)
    strip = 3 * scale if message is not None else 0
    frame = np.zeros((n * scale + strip, n * scale, 3), dtype=np.uint8)
    frame[:] = BACKGROUND
    top, left = catch.box_origin(config, state)
    x0, x1 = max(int(left[0]), 0) * scale, min(int(left[0]) + config.bbox, n) * scale
    y0, y1 = top * scale, n * scale
    for edge in (frame[y0, x0:x1], frame[y1 - 1, x0:x1], frame[y0:y1, x0], frame[y0:y1, x1 - 1]):
        edge[:] = BOX
    by, bx = int(state.ball_y[0]), int(state.ball_x[0])
    frame[by * scale : (by + 1) * scale, bx * scale : (bx + 1) * scale] = BALL
    px = int(state.paddle_x[0])
    frame[(n - 1) * scale : n * scale, px * scale : (px + 1) * scale] = PADDLE
    if message is not None:
        for m in range(config.num_messages):
            x = m * 3 * scale + scale
            colour = MESSAGE_ON if m == message else MESSAGE_OFF
            frame[n * scale + scale // 2 : n * scale + 5 * scale // 2, x : x + 2 * scale] = colour
    return frame


def catch_ansi(config: CatchConfig, state: CatchState) -> str:
    """Text picture of env 0: ``o`` ball, ``=`` paddle, ``@`` both, ``.`` empty."""
    grid = [["."] * config.size for _ in range(config.size)]
    grid[int(state.ball_y[0])][int(state.ball_x[0])] = "o"
    bottom = grid[config.size - 1]
    px = int(state.paddle_x[0])
    bottom[px] = "@" if bottom[px] == "o" else "="
    return "\n".join("".join(row) for row in grid) + "\n"


def pac_boy_rgb(state: PacBoyState) -> np.ndarray:
    """uint8[264, 264, 3] picture of env 0: walls, fruits, ghosts, Pac-Boy."""
    frame = np.zeros((maze.HEIGHT * CELL, maze.WIDTH * CELL, 3), dtype=np.uint8)
    frame[:] = BACKGROUND
    for y, x in np.argwhere(maze.WALLS):
        frame[y * CELL : (y + 1) * CELL, x * CELL : (x + 1) * CELL] = WALL

    def paint(cell: int, mask: np.ndarray, colour: tuple[int, int, int]) -> None:
        y, x = int(maze.CELL_Y[cell]) * CELL, int(maze.CELL_X[cell]) * CELL
        frame[y : y + CELL, x : x + CELL][mask] = colour

    fruit_mask = _disc(CELL, CELL * 0.18)
    for slot in np.nonzero(state.fruits[0])[0]:
        paint(int(maze.FRUIT_CELLS[slot]), fruit_mask, FRUIT)
    ghost_mask = _disc(CELL, CELL * 0.42)
    ghost_mask[CELL // 2 :] = np.abs(np.arange(CELL) - CELL / 2 + 0.5) < CELL * 0.42
    for g in range(maze.NUM_GHOSTS):
        paint(int(state.ghosts[0, g]), ghost_mask, GHOSTS[g])
    pac_mask = _disc(CELL, CELL * 0.4)
    yy, xx = np.mgrid[:CELL, :CELL] + 0.5 - CELL / 2
    pac_mask &= ~((xx > 0) & (np.abs(yy) < xx * 0.6))  # the mouth, facing right
    paint(int(state.pacboy[0]), pac_mask, PACBOY)
    return frame


def pac_boy_ansi(state: PacBoyState) -> str:
    """Text picture of env 0: ``#`` wall, ``*`` fruit, ``G`` ghost, ``P`` Pac-Boy, ``X`` contact."""
    grid = [["#" if wall else "." for wall in row] for row in maze.WALLS]
    for slot in np.nonzero(state.fruits[0])[0]:
        cell = maze.FRUIT_CELLS[slot]
        grid[maze.CELL_Y[cell]][maze.CELL_X[cell]] = "*"
    for g in range(maze.NUM_GHOSTS):
        cell = state.ghosts[0, g]
        grid[maze.CELL_Y[cell]][maze.CELL_X[cell]] = "G"
    cell = state.pacboy[0]
    y, x = maze.CELL_Y[cell], maze.CELL_X[cell]
    grid[y][x] = "X" if grid[y][x] == "G" else "P"
    return "\n".join("".join(row) for row in grid) + "\n"


def fruit_collection_rgb(config: FruitCollectionConfig, state: FruitCollectionState) -> np.ndarray:
    """uint8[N * CELL, N * CELL, 3] picture of env 0: grid lines, fruits left, the robot."""
    n = config.size
    frame = np.zeros((n * CELL, n * CELL, 3), dtype=np.uint8)
    frame[:] = BACKGROUND
    frame[::CELL] = MESSAGE_OFF
    frame[:, ::CELL] = MESSAGE_OFF
    fruit_mask = _disc(CELL, CELL * 0.3)
    for j in np.flatnonzero(state.present[0]):
        y, x = int(state.fruit_y[0, j]) * CELL, int(state.fruit_x[0, j]) * CELL
        frame[y : y + CELL, x : x + CELL][fruit_mask] = FRUIT
    y, x = int(state.robot_y[0]) * CELL, int(state.robot_x[0]) * CELL
    frame[y : y + CELL, x : x + CELL][_disc(CELL, CELL * 0.42)] = PACBOY
    return frame


def fruit_collection_ansi(config: FruitCollectionConfig, state: FruitCollectionState) -> str:
    """Text picture of env 0: ``R`` robot, ``*`` fruit, ``.`` empty."""
    grid = [["."] * config.size for _ in range(config.size)]
    for j in np.flatnonzero(state.present[0]):
        grid[int(state.fruit_y[0, j])][int(state.fruit_x[0, j])] = "*"
    grid[int(state.robot_y[0])][int(state.robot_x[0])] = "R"
    return "\n".join("".join(row) for row in grid) + "\n"


def falling_fruit_rgb(config: FallingFruitConfig, state: FallingFruitState) -> np.ndarray:
    """uint8[H * CELL, W * CELL, 3] picture of env 0: fruit, body (white), basket (green)."""
    h, w = config.height, config.width
    frame = np.zeros((h * CELL, w * CELL, 3), dtype=np.uint8)
    frame[:] = BACKGROUND
    y, x = int(state.fruit_y[0]) * CELL, int(state.fruit_x[0]) * CELL
    frame[y : y + CELL, x : x + CELL][_disc(CELL, CELL * 0.35)] = BALL
    bottom = (h - 1) * CELL
    body, basket = int(state.body_x[0]), int(state.basket_x[0])
    arm_row = bottom + CELL // 2
    lo, hi = sorted((body, basket))
    frame[arm_row - 1 : arm_row + 2, lo * CELL + CELL // 2 : hi * CELL + CELL // 2 + 1] = PADDLE
    frame[bottom + CELL // 3 : bottom + CELL, body * CELL + 3 : (body + 1) * CELL - 3] = PADDLE
    frame[bottom : bottom + CELL // 3, basket * CELL + 1 : (basket + 1) * CELL - 1] = BOX
    return frame


def falling_fruit_ansi(config: FallingFruitConfig, state: FallingFruitState) -> str:
    """Text picture of env 0: ``o`` fruit, ``B`` body, ``u`` basket, ``U`` basket on the body, ``@`` caught."""
    grid = [["."] * config.width for _ in range(config.height)]
    bottom = grid[config.height - 1]
    body, basket = int(state.body_x[0]), int(state.basket_x[0])
    bottom[body] = "B"
    bottom[basket] = "U" if basket == body else "u"
    fy, fx = int(state.fruit_y[0]), int(state.fruit_x[0])
    grid[fy][fx] = "@" if fy == config.height - 1 and fx == basket else "o"
    return "\n".join("".join(row) for row in grid) + "\n"


class HumanWindow:
    """A pygame window showing rgb frames at ``fps`` (pygame imported on first use)."""

    def __init__(self, title: str, fps: int) -> None:
        self.title = title
        self.fps = fps
        self._screen = None
        self._clock = None

    def show(self, frame: np.ndarray) -> None:
        """Draw ``frame`` (uint8[H, W, 3]) and wait for the next tick."""
        try:
            import pygame
        except ImportError as exc:
            raise ImportError(
                "render_mode='human' needs pygame: pip install 'soc-envs[render]' (or use render_mode='rgb_array')"
            ) from exc
        if self._screen is None:
            pygame.display.init()
            pygame.display.set_caption(self.title)
            self._screen = pygame.display.set_mode((frame.shape[1], frame.shape[0]))
            self._clock = pygame.time.Clock()
        pygame.event.pump()
        surface = pygame.surfarray.make_surface(np.ascontiguousarray(frame.transpose(1, 0, 2)))
        self._screen.blit(surface, (0, 0))
        pygame.display.flip()
        self._clock.tick(self.fps)

    def close(self) -> None:
        """Close this window only (never ``pygame.quit()``, which would close other envs' windows)."""
        if self._screen is not None:
            import pygame

            pygame.display.quit()
            self._screen = None


class FrameRendering:
    """``render()`` and ``close()`` of every view of the suite (PettingZoo and Gymnasium alike).

    The env sets ``render_mode``, ``_has_reset`` and ``metadata["render_fps"]`` and
    implements ``_rgb()`` (uint8[H, W, 3]) and ``_ansi()`` (str); the human window is
    opened on the first human frame and titled by :meth:`_window_title`.
    """

    render_mode: str | None
    _has_reset: bool
    _window: HumanWindow | None = None

    def _window_title(self) -> str:
        return type(self).__name__

    def render(self) -> np.ndarray | str | None:
        """The frame for ``render_mode``: uint8[H, W, 3], a str, or None (human)."""
        if self.render_mode is None:
            return None
        if not self._has_reset:
            raise ValueError("render() called before reset()")
        if self.render_mode == "rgb_array":
            return self._rgb()
        if self.render_mode == "ansi":
            return self._ansi()
        if self._window is None:
            self._window = HumanWindow(self._window_title(), self.metadata["render_fps"])
        self._window.show(self._rgb())
        return None

    def close(self) -> None:
        """Close the human window, if any. Safe to call twice."""
        if self._window is not None:
            self._window.close()
            self._window = None

    def _rgb(self) -> np.ndarray:
        raise NotImplementedError

    def _ansi(self) -> str:
        raise NotImplementedError

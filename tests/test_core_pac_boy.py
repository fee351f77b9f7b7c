"""The batched Pac-Boy core and its SoC decomposition, on hand-built states."""

from __future__ import annotations

import copy
from collections import deque

import numpy as np
import pytest

from soc_envs.core import pac_boy, pac_boy_soc
from soc_envs.core import pac_boy_maze as maze
from soc_envs.core.pac_boy import PacBoyConfig, PacBoyState
from soc_envs.core.pac_boy_maze import DOWN, LEFT, RIGHT, UP
from soc_envs.core.rng import BatchUniforms, generators_from_seeds

# The maze exactly as printed in the paper; the tables below are rebuilt from it, independently.
PAPER_MAZE = (
    "....#.#....",
    ".##.#.#.##.",
    "...........",
    ".#.##.##.#.",
    ".#.##.##.#.",
    "G#..G....#.",
    ".###.#.###.",
    "...........",
    "###.###.###",
    "....###....",
    ".##.....##P",
)
STEPS = {UP: (0, -1), DOWN: (0, 1), LEFT: (-1, 0), RIGHT: (1, 0)}
CONFIG = PacBoyConfig()


def is_open(x: int, y: int) -> bool:
    return 0 <= x < 11 and 0 <= y < 11 and PAPER_MAZE[y][x] != "#"


def cell(x: int, y: int) -> int:
    assert is_open(x, y)
    return int(maze.CELL_INDEX[y, x])


def xy(c: int) -> tuple[int, int]:
    return int(maze.CELL_X[c]), int(maze.CELL_Y[c])


def target(c: int, action: int) -> int:
    """Pac-Boy's cell after ``action`` from ``c``, by the paper's rule."""
    x, y = xy(c)
    dx, dy = STEPS[action]
    return cell(x + dx, y + dy) if is_open(x + dx, y + dy) else c


def legal_neighbours(c: int) -> list[int]:
    """The open cells next to ``c``, in action order (up, down, left, right)."""
    x, y = xy(c)
    return [cell(x + dx, y + dy) for dx, dy in STEPS.values() if is_open(x + dx, y + dy)]


def ghost_rule(u: float, c: int) -> int:
    """Where a ghost on ``c`` goes given its uniform ``u``: a uniform pick among the neighbours."""
    options = legal_neighbours(c)
    return options[min(int(u * len(options)), len(options) - 1)]


def uniforms(*seeds: int) -> BatchUniforms:
    return BatchUniforms(generators_from_seeds(list(seeds)))


def state(pacboy: int, ghosts: tuple[int, int], fruit_cells=(), t: int = 0) -> PacBoyState:
    fruits = np.zeros((1, maze.NUM_FRUITS), dtype=bool)
    for c in fruit_cells:
        fruits[0, maze.FRUIT_OF_CELL[c]] = True
    return PacBoyState(
        pacboy=np.array([pacboy], dtype=np.int64),
        ghosts=np.array([ghosts], dtype=np.int64),
        fruits=fruits,
        t=np.array([t], dtype=np.int64),
    )


def step(s: PacBoyState, action: int, u: BatchUniforms | None = None, config: PacBoyConfig = CONFIG):
    return pac_boy.step(config, s, np.array([action], dtype=np.int64), uniforms(0) if u is None else u)


def fruit_cells(s: PacBoyState, row: int = 0) -> set[int]:
    return {int(maze.FRUIT_CELLS[i]) for i in np.flatnonzero(s.fruits[row])}


# Dead ends: a ghost there has one legal move.
DEAD_END_TOP = cell(5, 0)  # -> (5, 1)
DEAD_END_LEFT = cell(0, 10)  # -> (0, 9)
START = cell(10, 10)  # Pac-Boy's start, also a dead end -> (10, 9)
FAR_FRUIT = cell(0, 0)


# -- the maze ------------------------------------------------------------------------------


def test_maze_is_the_papers():
    assert maze.MAZE == PAPER_MAZE
    assert maze.WALLS.shape == (11, 11)
    assert int(maze.WALLS.sum()) == 45
    assert maze.NUM_CELLS == 76 == int((~maze.WALLS).sum())
    assert maze.NUM_FRUITS == 75 and maze.FRUIT_CELLS.shape == (75,)
    assert maze.PACBOY_START == START and START not in maze.FRUIT_CELLS
    assert set(maze.FRUIT_CELLS.tolist()) == set(range(76)) - {START}
    np.testing.assert_array_equal(maze.GHOST_STARTS, [cell(0, 5), cell(4, 5)])
    assert all(g in maze.FRUIT_CELLS for g in maze.GHOST_STARTS)  # ghost starts hold fruit too
    assert maze.FRUIT_OF_CELL[START] == -1
    np.testing.assert_array_equal(maze.FRUIT_OF_CELL[maze.FRUIT_CELLS], np.arange(75))
    assert pac_boy_soc.NUM_FEATURES == 17252 == 75 * 76 + 2 * 76**2
    assert pac_boy_soc.NUM_AGENTS == 77 and pac_boy_soc.FIRST_GHOST == 75


def test_cells_are_numbered_row_major():
    for c in range(76):
        x, y = xy(c)
        assert is_open(x, y) and maze.CELL_INDEX[y, x] == c
    order = [(int(y), int(x)) for x, y in zip(maze.CELL_X, maze.CELL_Y, strict=True)]
    assert order == sorted(order)
    assert (maze.CELL_INDEX == -1).sum() == 45


def test_move_and_neighbour_tables_follow_the_maze():
    for c in range(76):
        for a in range(4):
            assert maze.MOVE[c, a] == target(c, a)
        n = int(maze.NEIGHBOUR_COUNT[c])
        assert maze.NEIGHBOURS[c, :n].tolist() == legal_neighbours(c)
        assert n >= 1
    assert {c for c in range(76) if maze.NEIGHBOUR_COUNT[c] == 1} == {DEAD_END_TOP, DEAD_END_LEFT, START}


def test_maze_is_connected():
    seen, queue = {START}, deque([START])
    while queue:
        for n in legal_neighbours(queue.popleft()):
            if n not in seen:
                seen.add(n)
                queue.append(n)
    assert len(seen) == 76


# -- reset ---------------------------------------------------------------------------------


def test_reset_fruit_count_averages_37_5():
    batch = 4000
    s = pac_boy.reset(CONFIG, uniforms(*range(batch)))
    counts = s.fruits.sum(axis=1)
    assert abs(counts.mean() - 37.5) < 0.5
    assert counts.min() >= 1
    # each of the 75 cells holds a fruit with probability 0.5 (6 standard deviations)
    per_cell = s.fruits.mean(axis=0)
    assert np.all(np.abs(per_cell - 0.5) < 0.05)
    np.testing.assert_array_equal(s.pacboy, START)
    np.testing.assert_array_equal(s.ghosts, np.tile([cell(0, 5), cell(4, 5)], (batch, 1)))
    np.testing.assert_array_equal(s.t, 0)
    assert s.fruits.dtype == bool and s.fruits.shape == (batch, 75)


def test_reset_with_probability_one_fills_every_fruit_cell():
    s = pac_boy.reset(PacBoyConfig(fruit_probability=1.0), uniforms(1, 2, 3))
    assert s.fruits.all()


def test_reset_never_draws_an_empty_maze():
    # with p = 0.001 most first draws are empty and must be drawn again
    s = pac_boy.reset(PacBoyConfig(fruit_probability=0.001), uniforms(*range(100)))
    assert s.fruits.any(axis=1).all()
    assert s.fruits.sum() < 300


def test_reset_rows_resets_only_those_rows():
    u = uniforms(1, 2, 3)
    s = pac_boy.reset(CONFIG, u)
    s = pac_boy.step(CONFIG, s, np.array([UP, UP, UP]), u).state
    s.fruits[:] = False
    s.fruits[:, 0] = True
    pac_boy.reset_rows(CONFIG, s, u, np.array([1]))
    assert s.pacboy[1] == START and s.t[1] == 0
    np.testing.assert_array_equal(s.ghosts[1], maze.GHOST_STARTS)
    assert s.fruits[1].sum() > 5
    for row in (0, 2):
        assert s.t[row] == 1 and s.pacboy[row] == cell(10, 9) and fruit_cells(s, row) == {0}


# -- Pac-Boy's moves ---------------------------------------------------------------------------

GHOSTS_AWAY = (DEAD_END_TOP, DEAD_END_LEFT)  # they move to (5, 1) and (0, 9)


@pytest.mark.parametrize(
    ("start", "action"),
    [
        (START, LEFT),  # (9, 10) is a wall
        (cell(1, 2), UP),  # (1, 1) wall
        (cell(1, 2), DOWN),  # (1, 3) wall
        (cell(8, 0), DOWN),  # (8, 1) wall
        (cell(6, 5), UP),  # (6, 4) wall
    ],
)
def test_move_into_a_wall_stays(start, action):
    assert not is_open(*np.add(xy(start), STEPS[action]))
    out = step(state(start, GHOSTS_AWAY, [cell(5, 10)]), action)
    np.testing.assert_array_equal(out.state.pacboy, [start])
    np.testing.assert_array_equal(out.state.t, [1])


@pytest.mark.parametrize(
    ("start", "action"),
    [(START, DOWN), (START, RIGHT), (cell(0, 0), UP), (cell(0, 0), LEFT), (cell(10, 0), UP), (cell(10, 0), RIGHT)],
)
def test_move_off_the_grid_stays(start, action):
    x, y = np.add(xy(start), STEPS[action])
    assert not (0 <= x < 11 and 0 <= y < 11)
    out = step(state(start, GHOSTS_AWAY, [cell(5, 10)]), action)
    np.testing.assert_array_equal(out.state.pacboy, [start])


def test_legal_moves_go_one_cell():
    centre = cell(5, 2)  # four open neighbours
    expected = {UP: cell(5, 1), DOWN: cell(5, 3), LEFT: cell(4, 2), RIGHT: cell(6, 2)}
    for action, goal in expected.items():
        out = step(state(centre, (DEAD_END_LEFT, DEAD_END_LEFT), [cell(5, 10)]), action)
        np.testing.assert_array_equal(out.state.pacboy, [goal])
        np.testing.assert_array_equal(out.reward, [0.0])


# -- ghosts and contacts -------------------------------------------------------------------


def test_ghosts_in_dead_ends_have_one_move():
    out = step(state(cell(5, 10), (DEAD_END_TOP, DEAD_END_LEFT), [FAR_FRUIT]), LEFT)
    np.testing.assert_array_equal(out.state.ghosts, [[cell(5, 1), cell(0, 9)]])
    np.testing.assert_array_equal(out.contact, [[False, False]])
    np.testing.assert_array_equal(out.reward, [0.0])


def test_ghost_moving_onto_pac_boy_costs_ten():
    pac = cell(5, 1)  # LEFT bumps into (4, 1)
    out = step(state(pac, (DEAD_END_TOP, DEAD_END_LEFT), [FAR_FRUIT]), LEFT)
    np.testing.assert_array_equal(out.state.pacboy, [pac])
    np.testing.assert_array_equal(out.state.ghosts, [[pac, cell(0, 9)]])
    np.testing.assert_array_equal(out.contact, [[True, False]])
    np.testing.assert_array_equal(out.reward, [-10.0])
    assert out.reward.dtype == np.float32
    np.testing.assert_array_equal(out.terminated, [False])
    np.testing.assert_array_equal(out.truncated, [False])


def test_swap_into_a_dead_end_costs_ten():
    # Pac-Boy walks down into the dead end (0, 10) while the ghost there walks out to (0, 9)
    pac = cell(0, 9)
    out = step(state(pac, (DEAD_END_TOP, DEAD_END_LEFT), [FAR_FRUIT]), DOWN)
    np.testing.assert_array_equal(out.state.pacboy, [DEAD_END_LEFT])
    np.testing.assert_array_equal(out.state.ghosts, [[cell(5, 1), pac]])
    np.testing.assert_array_equal(out.contact, [[False, True]])
    np.testing.assert_array_equal(out.reward, [-10.0])


def test_swap_costs_ten():
    pac = cell(5, 1)
    out = step(state(pac, (DEAD_END_TOP, DEAD_END_LEFT), [FAR_FRUIT]), UP)
    # Pac-Boy goes up to (5, 0), the ghost comes down to (5, 1): they passed through each other
    np.testing.assert_array_equal(out.state.pacboy, [DEAD_END_TOP])
    np.testing.assert_array_equal(out.state.ghosts, [[pac, cell(0, 9)]])
    np.testing.assert_array_equal(out.contact, [[True, False]])
    np.testing.assert_array_equal(out.reward, [-10.0])


def test_both_ghosts_in_contact_cost_twenty():
    pac = cell(5, 1)
    out = step(state(pac, (DEAD_END_TOP, DEAD_END_TOP), [FAR_FRUIT]), RIGHT)  # (6, 1) is a wall
    np.testing.assert_array_equal(out.state.ghosts, [[pac, pac]])
    np.testing.assert_array_equal(out.contact, [[True, True]])
    np.testing.assert_array_equal(out.reward, [-20.0])
    np.testing.assert_array_equal(out.terminated, [False])


def test_swap_and_landing_together_cost_twenty():
    # Pac-Boy (0, 9) -> (0, 10); ghost 1 swaps out of (0, 10); ghost 0, on Pac-Boy's old cell, goes
    # to (0, 10) (contact) or (1, 9) (none), as its uniform says.
    pac = cell(0, 9)
    seen = set()
    for seed in range(40):
        u = uniforms(seed)
        draws = copy.deepcopy(u).draw(2)[0]
        out = step(state(pac, (pac, DEAD_END_LEFT), [FAR_FRUIT]), DOWN, u)
        ghost0 = ghost_rule(draws[0], pac)
        np.testing.assert_array_equal(out.state.ghosts, [[ghost0, pac]])
        lands = ghost0 == DEAD_END_LEFT
        np.testing.assert_array_equal(out.contact, [[lands, True]])
        np.testing.assert_array_equal(out.reward, [-20.0 if lands else -10.0])
        seen.add(lands)
    assert seen == {True, False}


def test_following_a_ghost_without_swapping_is_no_contact():
    # Pac-Boy (5, 2) -> (5, 1); the ghost on (5, 1) goes up to (5, 0) (no contact) or down to (5, 2) (swap)
    pac, ghost = cell(5, 2), cell(5, 1)
    seen = set()
    for seed in range(40):
        u = uniforms(seed)
        draws = copy.deepcopy(u).draw(2)[0]
        out = step(state(pac, (ghost, DEAD_END_LEFT), [FAR_FRUIT]), UP, u)
        expected = ghost_rule(draws[0], ghost)
        assert expected in (DEAD_END_TOP, pac)
        np.testing.assert_array_equal(out.state.pacboy, [ghost])
        np.testing.assert_array_equal(out.state.ghosts, [[expected, cell(0, 9)]])
        swapped = expected == pac
        np.testing.assert_array_equal(out.contact, [[swapped, False]])
        np.testing.assert_array_equal(out.reward, [-10.0 if swapped else 0.0])
        seen.add(swapped)
    assert seen == {True, False}


def test_ghost_leaving_pac_boys_cell_is_no_contact():
    pac = DEAD_END_TOP
    out = step(state(pac, (pac, DEAD_END_LEFT), [FAR_FRUIT]), UP)  # Pac-Boy bumps the edge, stays
    np.testing.assert_array_equal(out.state.pacboy, [pac])
    np.testing.assert_array_equal(out.state.ghosts, [[cell(5, 1), cell(0, 9)]])
    np.testing.assert_array_equal(out.contact, [[False, False]])
    np.testing.assert_array_equal(out.reward, [0.0])


def test_contact_does_not_end_the_episode():
    pac = cell(5, 1)
    out = step(state(pac, (DEAD_END_TOP, DEAD_END_TOP), [FAR_FRUIT]), LEFT)
    assert out.contact.all()
    assert not out.terminated[0] and not out.truncated[0]
    out = step(out.state, LEFT)  # the game goes on
    assert not out.terminated[0] and not out.truncated[0] and out.state.t[0] == 2
    assert fruit_cells(out.state) == {FAR_FRUIT}


def test_eat_and_contact_in_one_step():
    pac = cell(5, 1)
    out = step(state(pac, (DEAD_END_TOP, DEAD_END_LEFT), [DEAD_END_TOP, FAR_FRUIT]), UP)
    np.testing.assert_array_equal(out.contact, [[True, False]])
    np.testing.assert_array_equal(out.eaten, [maze.FRUIT_OF_CELL[DEAD_END_TOP]])
    np.testing.assert_array_equal(out.reward, [-9.0])


def test_ghost_moves_follow_the_uniforms():
    rng = np.random.default_rng(0)
    u = uniforms(11)
    s = pac_boy.reset(CONFIG, u)
    for _ in range(300):
        draws = copy.deepcopy(u).draw(2)[0]
        out = pac_boy.step(CONFIG, s, rng.integers(0, 4, size=1), u)
        expected = [ghost_rule(draws[g], int(s.ghosts[0, g])) for g in range(2)]
        np.testing.assert_array_equal(out.state.ghosts, [expected])
        s = out.state
        if out.terminated[0] or out.truncated[0]:
            pac_boy.reset_rows(CONFIG, s, u, np.array([0]))


def test_ghosts_never_stand_still():
    batch = 32
    rng = np.random.default_rng(1)
    u = uniforms(*range(batch))
    s = pac_boy.reset(CONFIG, u)
    for _ in range(300):
        out = pac_boy.step(CONFIG, s, rng.integers(0, 4, size=batch), u)
        for b in range(batch):
            for g in range(2):
                assert int(out.state.ghosts[b, g]) in legal_neighbours(int(s.ghosts[b, g]))
        s = out.state
        done = np.flatnonzero(out.terminated | out.truncated)
        pac_boy.reset_rows(CONFIG, s, u, done)


def test_ghost_moves_are_uniform_over_neighbours():
    batch = 3000
    u = uniforms(*range(batch))
    four, three = cell(5, 2), cell(4, 5)
    s = PacBoyState(
        pacboy=np.full(batch, START, dtype=np.int64),
        ghosts=np.tile([four, three], (batch, 1)),
        fruits=np.ones((batch, 75), dtype=bool),
        t=np.zeros(batch, dtype=np.int64),
    )
    out = pac_boy.step(CONFIG, s, np.full(batch, UP), u)
    for g, origin in enumerate((four, three)):
        options = legal_neighbours(origin)
        counts = np.array([(out.state.ghosts[:, g] == o).sum() for o in options])
        assert counts.sum() == batch
        p = 1 / len(options)
        sigma = np.sqrt(batch * p * (1 - p))
        assert np.all(np.abs(counts - batch * p) < 5 * sigma), counts


# -- fruit, termination, truncation --------------------------------------------------------


def test_eating_a_fruit_gives_one_and_removes_it():
    goal = cell(10, 9)
    out = step(state(START, GHOSTS_AWAY, [goal, FAR_FRUIT]), UP)
    np.testing.assert_array_equal(out.state.pacboy, [goal])
    np.testing.assert_array_equal(out.eaten, [maze.FRUIT_OF_CELL[goal]])
    np.testing.assert_array_equal(out.reward, [1.0])
    assert fruit_cells(out.state) == {FAR_FRUIT}
    np.testing.assert_array_equal(out.terminated, [False])
    # staying on the cell eats nothing more
    again = step(out.state, RIGHT)  # (11, 9) is off the grid
    np.testing.assert_array_equal(again.state.pacboy, [goal])
    np.testing.assert_array_equal(again.eaten, [-1])
    np.testing.assert_array_equal(again.reward, [0.0])


def test_walking_onto_an_empty_cell_eats_nothing():
    out = step(state(START, GHOSTS_AWAY, [FAR_FRUIT]), UP)
    np.testing.assert_array_equal(out.eaten, [-1])
    np.testing.assert_array_equal(out.reward, [0.0])
    assert fruit_cells(out.state) == {FAR_FRUIT}


def test_eating_the_last_fruit_terminates():
    goal = cell(10, 9)
    out = step(state(START, GHOSTS_AWAY, [goal], t=17), UP)
    np.testing.assert_array_equal(out.reward, [1.0])
    assert not out.state.fruits.any()
    np.testing.assert_array_equal(out.terminated, [True])
    np.testing.assert_array_equal(out.truncated, [False])
    np.testing.assert_array_equal(out.state.t, [18])


def test_truncation_at_step_300_and_not_before():
    s = state(START, GHOSTS_AWAY, [DEAD_END_TOP])
    u = uniforms(5)
    for t in range(1, 301):
        out = step(s, RIGHT, u)  # RIGHT from (10, 10) is off the grid: Pac-Boy never moves
        s = out.state
        assert s.t[0] == t and s.pacboy[0] == START
        assert out.truncated[0] == (t == 300), t
        assert not out.terminated[0]
    assert fruit_cells(s) == {DEAD_END_TOP}


def test_eating_the_last_fruit_at_step_300_terminates_and_does_not_truncate():
    out = step(state(START, GHOSTS_AWAY, [cell(10, 9)], t=299), UP)
    np.testing.assert_array_equal(out.terminated, [True])
    np.testing.assert_array_equal(out.truncated, [False])


def test_max_steps_is_configurable():
    config = PacBoyConfig(max_steps=3)
    s = state(START, GHOSTS_AWAY, [FAR_FRUIT])
    flags = []
    for _ in range(3):
        out = step(s, RIGHT, config=config)
        flags.append(bool(out.truncated[0]))
        s = out.state
    assert flags == [False, False, True]


def test_reward_parameters_are_used():
    config = PacBoyConfig(fruit_reward=2.5, ghost_reward=-3.0)
    pac = cell(5, 1)
    out = step(state(pac, (DEAD_END_TOP, DEAD_END_TOP), [DEAD_END_TOP, FAR_FRUIT]), UP, config=config)
    np.testing.assert_array_equal(out.contact, [[True, True]])
    np.testing.assert_array_equal(out.reward, [2.5 - 6.0])
    rewards = pac_boy_soc.agent_rewards(config, out)
    assert rewards[0, maze.FRUIT_OF_CELL[DEAD_END_TOP]] == 2.5
    np.testing.assert_array_equal(rewards[0, 75:], [-3.0, -3.0])


def test_step_does_not_modify_its_input():
    s = state(START, GHOSTS_AWAY, [cell(10, 9), FAR_FRUIT], t=4)
    before = s.copy()
    step(s, UP)
    np.testing.assert_array_equal(s.pacboy, before.pacboy)
    np.testing.assert_array_equal(s.ghosts, before.ghosts)
    np.testing.assert_array_equal(s.fruits, before.fruits)
    np.testing.assert_array_equal(s.t, before.t)


def test_image_channels():
    s = state(cell(3, 7), (cell(0, 5), cell(4, 5)), [FAR_FRUIT, cell(5, 0)])
    img = pac_boy.image(s)
    assert img.dtype == np.uint8 and img.shape == (1, 4, 11, 11)
    np.testing.assert_array_equal(img[0, 0], maze.WALLS)
    assert {tuple(p) for p in np.argwhere(img[0, 1])} == {(5, 0), (5, 4)}  # (row, column)
    assert {tuple(p) for p in np.argwhere(img[0, 2])} == {(0, 0), (0, 5)}
    assert {tuple(p) for p in np.argwhere(img[0, 3])} == {(7, 3)}


# -- the SoC decomposition -----------------------------------------------------------------


def random_states(batch: int = 16, steps: int = 40, seed: int = 0) -> list[PacBoyState]:
    rng = np.random.default_rng(seed)
    u = uniforms(*range(seed, seed + batch))
    s = pac_boy.reset(CONFIG, u)
    out = [s]
    for _ in range(steps):
        s = pac_boy.step(CONFIG, s, rng.integers(0, 4, size=batch), u).state
        out.append(s)
    return out


def test_active_agents():
    s = state(START, GHOSTS_AWAY, [FAR_FRUIT, cell(5, 0)])
    active = pac_boy_soc.active(s)
    assert active.shape == (1, 77) and active.dtype == bool
    assert set(np.flatnonzero(active[0]).tolist()) == {0, int(maze.FRUIT_OF_CELL[cell(5, 0)]), 75, 76}


def test_active_features_has_one_entry_per_live_agent_and_decodes():
    ghost_base = 75 * 76
    for s in random_states():
        env, feature = pac_boy_soc.active_features(s)
        assert env.dtype == np.int64 and feature.dtype == np.int64
        assert env.shape == feature.shape
        order = np.lexsort((feature, env))
        np.testing.assert_array_equal(order, np.arange(env.size))  # sorted by env, then feature
        for b in range(s.pacboy.shape[0]):
            mine = feature[env == b]
            assert mine.size == s.fruits[b].sum() + 2
            fruit_part, ghost_part = mine[mine < ghost_base], mine[mine >= ghost_base]
            slots, local = np.divmod(fruit_part, 76)
            np.testing.assert_array_equal(slots, np.flatnonzero(s.fruits[b]))
            np.testing.assert_array_equal(local, s.pacboy[b])
            assert ghost_part.size == 2
            g, local = np.divmod(ghost_part - ghost_base, 76 * 76)
            np.testing.assert_array_equal(g, [0, 1])
            pac, ghost = np.divmod(local, 76)
            np.testing.assert_array_equal(pac, s.pacboy[b])
            np.testing.assert_array_equal(ghost, s.ghosts[b])
            assert mine.max() < 17252


def test_features_dense_matches_sparse():
    for s in random_states(batch=8, steps=10, seed=3):
        dense = pac_boy_soc.features(s)
        assert dense.dtype == np.uint8 and dense.shape == (8, 17252)
        env, feature = pac_boy_soc.active_features(s)
        expected = np.zeros_like(dense)
        expected[env, feature] = 1
        np.testing.assert_array_equal(dense, expected)
        np.testing.assert_array_equal(dense.sum(axis=1), s.fruits.sum(axis=1) + 2)


def test_hand_built_features():
    pac, g0, g1 = cell(3, 7), cell(0, 5), cell(4, 5)
    s = state(pac, (g0, g1), [FAR_FRUIT, cell(5, 0)])
    env, feature = pac_boy_soc.active_features(s)
    slot = int(maze.FRUIT_OF_CELL[cell(5, 0)])
    expected = sorted([0 * 76 + pac, slot * 76 + pac, 5700 + pac * 76 + g0, 5700 + 5776 + pac * 76 + g1])
    assert feature.tolist() == expected and env.tolist() == [0, 0, 0, 0]
    np.testing.assert_array_equal(pac_boy_soc.fruit_state(s), [pac])
    np.testing.assert_array_equal(pac_boy_soc.ghost_states(s), [[[pac, g0], [pac, g1]]])
    np.testing.assert_array_equal(pac_boy_soc.ghost_state_index(s), [[pac * 76 + g0, pac * 76 + g1]])


def test_agent_rewards_sum_to_the_flat_reward():
    batch = 32
    rng = np.random.default_rng(4)
    u = uniforms(*range(100, 100 + batch))
    s = pac_boy.reset(CONFIG, u)
    seen_contact = seen_fruit = False
    for _ in range(300):
        out = pac_boy.step(CONFIG, s, rng.integers(0, 4, size=batch), u)
        rewards = pac_boy_soc.agent_rewards(CONFIG, out)
        assert rewards.dtype == np.float32 and rewards.shape == (batch, 77)
        np.testing.assert_array_equal(rewards.sum(axis=1), out.reward)
        # each agent gets exactly its own part
        for b in range(batch):
            fruit = np.zeros(75, dtype=np.float32)
            if out.eaten[b] >= 0:
                fruit[out.eaten[b]] = 1.0
                assert s.fruits[b, out.eaten[b]] and not out.state.fruits[b, out.eaten[b]]
            np.testing.assert_array_equal(rewards[b, :75], fruit)
            np.testing.assert_array_equal(rewards[b, 75:], -10.0 * out.contact[b])
        seen_contact |= bool(out.contact.any())
        seen_fruit |= bool((out.eaten >= 0).any())
        s = out.state
        pac_boy.reset_rows(CONFIG, s, u, np.flatnonzero(out.terminated | out.truncated))
    assert seen_contact and seen_fruit


def test_hand_built_agent_rewards():
    pac = cell(5, 1)
    out = step(state(pac, (DEAD_END_TOP, DEAD_END_LEFT), [DEAD_END_TOP, FAR_FRUIT]), UP)
    rewards = pac_boy_soc.agent_rewards(CONFIG, out)
    expected = np.zeros((1, 77), dtype=np.float32)
    expected[0, maze.FRUIT_OF_CELL[DEAD_END_TOP]] = 1.0
    expected[0, 75] = -10.0
    np.testing.assert_array_equal(rewards, expected)


# -- config validation ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        {"fruit_probability": 0.0},
        {"fruit_probability": -0.5},
        {"fruit_probability": 1.5},
        {"fruit_probability": float("nan")},
        {"fruit_reward": float("inf")},
        {"fruit_reward": float("nan")},
        {"ghost_reward": float("-inf")},
        {"max_steps": 0},
        {"max_steps": -300},
    ],
)
def test_config_rejects_bad_values(kwargs):
    with pytest.raises(ValueError):
        PacBoyConfig(**kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"fruit_probability": "0.5"},
        {"fruit_probability": None},
        {"max_steps": 300.0},
        {"max_steps": True},
        {"max_steps": "300"},
        {"fruit_reward": "1"},
        {"ghost_reward": None},
    ],
)
def test_config_rejects_bad_types(kwargs):
    with pytest.raises(TypeError):
        PacBoyConfig(**kwargs)

"""Random and hand-written policies for the PettingZoo envs (no learning).

Part of ``soc_envs`` (they were ``baselines/scripted.py``): the demo
(:mod:`soc_envs.demo`), the examples and the learners' tests use them, and they need
nothing beyond the envs' own dependencies. Each policy maps ``(env, observations, rng)``
to the actions dict of ``env.step``; its randomness comes from the
``np.random.Generator`` it is given.
"""

from __future__ import annotations

import numpy as np
from pettingzoo import ParallelEnv

from soc_envs.core.catch import LEFT, RIGHT, STAY


def random_actions(env: ParallelEnv, observations: dict, rng: np.random.Generator) -> dict:
    """A uniformly random action for every live agent (Discrete or Box spaces)."""
    actions = {}
    for agent in env.agents:
        space = env.action_space(agent)
        if hasattr(space, "n"):
            actions[agent] = int(rng.integers(space.n))
        else:
            actions[agent] = rng.standard_normal(space.shape).astype(space.dtype)
    return actions


def catch_scripted(env: ParallelEnv, observations: dict, rng: np.random.Generator) -> dict:
    """Catch's SoC model solved by hand, using only each agent's local observation.

    The high agent reads the ball's and the paddle's columns from its screen and points
    the way. The low agent chases the ball once it is inside its box, and otherwise
    plays the message it sees (the last entries of its observation). Messages arrive a
    step late and are held for ``asi`` steps, so obeying them blindly overshoots: the
    low agent needs its own view near the ground, as in the paper.
    """
    screen = observations["high_0"][0]
    above = screen[:-1]
    ball_x = int(np.argmax(above.max(axis=0))) if above.any() else int(np.argmax(screen[-1]))
    paddle_x = int(np.argmax(screen[-1])) if screen[-1].sum() == 1 else ball_x
    message = LEFT if ball_x < paddle_x else RIGHT if ball_x > paddle_x else STAY
    num_messages = env.action_space("high_0").n
    low = observations["low_0"]
    side = int(round((low.size - num_messages) ** 0.5))
    box = low[: side * side].reshape(side, side).copy()
    box[side - 1, side // 2] = 0  # the paddle itself
    if box.any():
        column = int(np.nonzero(box)[1][0])
        action = LEFT if column < side // 2 else RIGHT if column > side // 2 else STAY
    else:
        seen = int(np.argmax(low[-num_messages:]))
        action = seen if seen in (LEFT, STAY, RIGHT) else STAY
    return {"high_0": message, "low_0": action}

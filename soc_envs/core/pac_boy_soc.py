"""Pac-Boy's SoC decomposition (paper, section "Pac-Boy"), batched.

77 agents on an agent axis: fruit agents 0 .. 74 (agent ``i`` owns fruit slot ``i``),
then ghost agents 75 and 76.

- Fruit agent ``i`` is active while its fruit is present; its local state is Pac-Boy's
  cell (76 states); its reward is +1 (``fruit_reward``) at the step its fruit is eaten.
- Ghost agent ``j`` is always active; its local state is the pair (Pac-Boy cell, ghost
  ``j`` cell) (76 x 76 states); its reward is -10 (``ghost_reward``) at each step in
  contact with ghost ``j``.

The agents' rewards sum to the flat reward at every step. The linear baseline's 17,252
binary features are the one-hot local states of all agents, concatenated (zeros for an
inactive fruit agent): 75 x 76 fruit features, then 2 x 76**2 ghost features.
"""

from __future__ import annotations

import numpy as np

from soc_envs.core import pac_boy_maze as maze
from soc_envs.core.pac_boy import PacBoyConfig, PacBoyState, PacBoyStep

NUM_AGENTS = maze.NUM_FRUITS + maze.NUM_GHOSTS
FIRST_GHOST = maze.NUM_FRUITS
GHOST_STATES = maze.NUM_CELLS * maze.NUM_CELLS
NUM_FEATURES = maze.NUM_FRUITS * maze.NUM_CELLS + maze.NUM_GHOSTS * GHOST_STATES
"""17,252."""


def active(state: PacBoyState) -> np.ndarray:
    """bool[B, 77]: which agents take part (fruit present; ghosts always)."""
    ghosts = np.ones((state.pacboy.shape[0], maze.NUM_GHOSTS), dtype=bool)
    return np.concatenate([state.fruits, ghosts], axis=1)


def agent_rewards(config: PacBoyConfig, outcome: PacBoyStep) -> np.ndarray:
    """float32[B, 77]: each agent's local reward for the step that gave ``outcome``."""
    batch = outcome.eaten.shape[0]
    rewards = np.zeros((batch, NUM_AGENTS), dtype=np.float32)
    ate = outcome.eaten >= 0
    rewards[np.nonzero(ate)[0], outcome.eaten[ate]] = config.fruit_reward
    rewards[:, FIRST_GHOST:] = config.ghost_reward * outcome.contact
    return rewards


def fruit_state(state: PacBoyState) -> np.ndarray:
    """int64[B]: every fruit agent's local state, Pac-Boy's cell."""
    return state.pacboy


def ghost_states(state: PacBoyState) -> np.ndarray:
    """int64[B, 2, 2]: per ghost agent, its local state (Pac-Boy cell, ghost cell)."""
    pac = np.broadcast_to(state.pacboy[:, None], state.ghosts.shape)
    return np.stack([pac, state.ghosts], axis=2)


def ghost_state_index(state: PacBoyState) -> np.ndarray:
    """int64[B, 2]: per ghost agent, its state as one index ``pacboy * 76 + ghost``."""
    return state.pacboy[:, None] * maze.NUM_CELLS + state.ghosts


def active_features(state: PacBoyState) -> tuple[np.ndarray, np.ndarray]:
    """The non-zero entries of the 17,252 binary features, sparse.

    Returns:
        (env, feature): int64[K] each; feature ``feature[k]`` of env ``env[k]`` is 1,
        every other feature 0. Sorted by env, then feature.
    """
    batch = state.pacboy.shape[0]
    b, slot = np.nonzero(state.fruits)
    fruit_feature = slot * maze.NUM_CELLS + state.pacboy[b]
    ghost_base = maze.NUM_FRUITS * maze.NUM_CELLS + np.arange(maze.NUM_GHOSTS) * GHOST_STATES
    ghost_feature = ghost_base + ghost_state_index(state)  # [B, 2]
    env = np.concatenate([b, np.repeat(np.arange(batch), maze.NUM_GHOSTS)])
    feature = np.concatenate([fruit_feature, ghost_feature.reshape(-1)])
    order = np.lexsort((feature, env))
    return env[order], feature[order]


def features(state: PacBoyState) -> np.ndarray:
    """uint8[B, 17252] dense binary features (for the flat view; learners use the sparse form)."""
    out = np.zeros((state.pacboy.shape[0], NUM_FEATURES), dtype=np.uint8)
    env, feature = active_features(state)
    out[env, feature] = 1
    return out

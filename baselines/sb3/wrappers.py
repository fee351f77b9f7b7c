"""The wrappers of the SB3 learners' envs: reward clipping (DQN-clipped's training env) and a fruit counter.

Neither changes the game: :class:`ClippedReward` clips what the learner is trained on,
:class:`FruitCounter` records Pac-Boy's fruit count at each reset of the evaluation env
(for ``EvalResult.upper_bound``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym


class ClippedReward(gym.RewardWrapper):
    """Clip every reward to ``[low, high]`` (the training env of DQN-clipped; no state of its own).

    Args:
        env: the env to wrap.
        low, high: the bounds.
    """

    def __init__(self, env: gym.Env, low: float = -1.0, high: float = 1.0) -> None:
        super().__init__(env)
        self.low, self.high = float(low), float(high)

    def reward(self, reward: float) -> float:
        """The clipped reward."""
        return min(max(float(reward), self.low), self.high)


class FruitCounter(gym.Wrapper):
    """Records the number of fruits at every reset of a flat Pac-Boy env (for ``upper_bound``)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.starts: list[int] = []

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        """Reset the env and record its number of fruits."""
        obs, info = self.env.reset(**kwargs)
        self.starts.append(int(info["active_agents"][:-2].sum()))  # 75 fruit flags, then the 2 ghosts
        return obs, info

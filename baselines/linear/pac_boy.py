"""The paper's linear baseline for Pac-Boy: Q-learning on the 17,252 binary features.

The features are the one-hot local states of all SoC agents, concatenated (paper,
"Baselines"; :mod:`soc_envs.core.pac_boy_soc`): 75 x 76 fruit features (zero for a fruit
already eaten), then 2 x 76**2 ghost features; about 40 are active. Weights
``w``: float64[17252, 4]; Q(s, a) = sum of ``w[f, a]`` over the active features f of s,
always computed from the active indices (``pac_boy_soc.active_features``), never as a
dense 17,252-long product.

Paper's settings (hyper-parameter table): lr 0.005, gamma 0.9, epsilon 1 -> 0 linearly
over 150k training steps (:class:`baselines.common.exploration.LinearSchedule`), one update per
step; evaluation is greedy (ties random).

Update (semi-gradient Q-learning): delta = target - Q(s, a), then ``w[f, a] += lr *
delta`` for each active f of s. Targets **(decided)**, as for the SoC learner: r at
termination (the last fruit eaten); r + gamma max_a' Q(s', a') otherwise, truncation
(300 steps) included, since the time limit is not a terminal state. With ``num_envs``
B > 1 the B transitions of a batch step are one minibatch: every delta is computed
from the weights before the step and the B updates are summed; B = 1 (the default) is
the paper's online learner.

The training loop, seeding, evaluation and checkpoints are the driver's
(:class:`baselines.tabular.driver.PacBoyTableLearner`): same seed, same training and
evaluation games as the SoC learner.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.common.checks import check_epsilon, check_gamma, check_lr
from baselines.common.exploration import LinearSchedule
from baselines.tabular.driver import PacBoyTableLearner, flat_graph
from baselines.tabular.updates import epsilon_greedy
from soc_envs.core import pac_boy_soc
from soc_envs.core._validate import check_int
from soc_envs.core.pac_boy import PacBoyState, PacBoyStep
from soc_envs.core.pac_boy_maze import NUM_ACTIONS


class LinearQPacBoy(PacBoyTableLearner):
    """Linear Q-learning on Pac-Boy's 17,252 binary features.

    Args:
        seed, num_envs, max_steps, fruit_probability, eval_seed_base: see
            :class:`baselines.tabular.driver.PacBoyTableLearner`.
        lr: learning rate, in (0, 1] (paper: 0.005).
        gamma: discount, in [0, 1] (paper: 0.9).
        epsilon_initial, epsilon_final: exploration at the start and after the anneal,
            in [0, 1] (paper: 1 and 0).
        epsilon_anneal_steps: training env steps of the linear anneal, >= 0 (paper: 150k).
    """

    name = "linear"

    def __init__(
        self,
        seed: int,
        num_envs: int = 1,
        lr: float = 0.005,
        gamma: float = 0.9,
        epsilon_initial: float = 1.0,
        epsilon_final: float = 0.0,
        epsilon_anneal_steps: int = 150_000,
        max_steps: int = 300,
        fruit_probability: float = 0.5,
        eval_seed_base: int | None = None,
    ) -> None:
        super().__init__(seed, num_envs, max_steps, fruit_probability, eval_seed_base, flat_graph("pac_boy/flat"))
        self.lr = check_lr("lr", lr)
        self.gamma = check_gamma(gamma)
        self.epsilon_schedule = LinearSchedule(
            check_epsilon("epsilon_initial", epsilon_initial),
            check_epsilon("epsilon_final", epsilon_final),
            check_int("epsilon_anneal_steps", epsilon_anneal_steps, minimum=0),
        )
        self.weights = np.zeros((pac_boy_soc.NUM_FEATURES, NUM_ACTIONS), dtype=np.float64)
        self._memo: tuple[PacBoyState, np.ndarray, np.ndarray] | None = None

    # -- acting ----------------------------------------------------------------------------
    def q_values(self, state: PacBoyState) -> np.ndarray:
        """float64[B, 4]: Q(s, a) of each env of ``state``."""
        return self._q(*pac_boy_soc.active_features(state), state.pacboy.shape[0])

    def act(self, observation: np.ndarray, explore: bool = False) -> int:
        """The action for one observation of ``gymnasium.make("soc_envs/PacBoy-v0", obs_type="features")``.

        Args:
            observation: uint8[17252] binary features.
            explore: epsilon-greedy with the training schedule's current epsilon; else
                greedy. Ties are broken at random from the learner's ``act`` stream,
                which training never reads.
        """
        observation = np.asarray(observation)
        if observation.shape != (pac_boy_soc.NUM_FEATURES,):
            raise ValueError(f"observation must have shape ({pac_boy_soc.NUM_FEATURES},), got {observation.shape}")
        scores = self.weights[np.flatnonzero(observation)].sum(axis=0)[None]
        epsilon = self._epsilon() if explore else 0.0
        return int(epsilon_greedy(scores, epsilon, self._act_uniforms)[0])

    def _q(self, env: np.ndarray, feature: np.ndarray, batch: int) -> np.ndarray:
        # every env has its two ghost features, so each env's run of features is non-empty
        starts = np.searchsorted(env, np.arange(batch))
        return np.add.reduceat(self.weights[feature], starts, axis=0)

    def _features(self, state: PacBoyState) -> tuple[np.ndarray, np.ndarray]:
        # The training loop asks for the features of each state twice (acting, then
        # learning) and of each next state twice (target, then the next action); the
        # core never mutates a state it returned, so remembering the last one by
        # identity is safe there. Public q_values does not use this.
        if self._memo is None or self._memo[0] is not state:
            self._memo = (state, *pac_boy_soc.active_features(state))
        return self._memo[1], self._memo[2]

    def _acting_q_values(self, state: PacBoyState) -> np.ndarray:
        return self._q(*self._features(state), state.pacboy.shape[0])

    # -- learning --------------------------------------------------------------------------
    def _learn(self, state: PacBoyState, actions: np.ndarray, outcome: PacBoyStep, learning: frozenset[str]) -> None:
        batch = actions.shape[0]
        rows = np.arange(batch)
        env, feature = self._features(state)
        q = self._q(env, feature, batch)[rows, actions]
        next_q = self._acting_q_values(outcome.state).max(axis=1)
        target = outcome.reward + self.gamma * np.where(outcome.terminated, 0.0, next_q)
        delta = self.lr * (target - q)
        # add.at: with B > 1 two envs can share an active feature; their updates add up
        np.add.at(self.weights, (feature, actions[env]), delta[env])

    # -- checkpoints ------------------------------------------------------------------------
    def _config(self) -> dict[str, Any]:
        s = self.epsilon_schedule
        return {
            **self._base_config(),
            "lr": self.lr,
            "gamma": self.gamma,
            "epsilon_initial": s.initial,
            "epsilon_final": s.final,
            "epsilon_anneal_steps": s.anneal_steps,
        }

    def _arrays(self) -> dict[str, np.ndarray]:
        return {"weights": self.weights}

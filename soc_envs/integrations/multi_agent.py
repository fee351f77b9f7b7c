"""A PettingZoo parallel env as an RLlib-style multi-agent env, without importing RLlib.

RLlib's ``MultiAgentEnv`` contract (ray 2.x, new API stack), which :class:`MultiAgentAdapter`
implements and ``tests/test_multi_agent_contract.py`` checks clause by clause:

1. ``possible_agents`` lists every agent that can ever appear; ``observation_spaces`` and
   ``action_spaces`` are dicts over all of them (here from the parallel env's
   ``possible_agents``, not from the agents present at the first reset).
2. ``reset(seed=, options=)`` returns ``(observations, infos)``: dicts keyed by the agents
   that act first.
3. ``step(action_dict)`` returns ``(observations, rewards, terminateds, truncateds, infos)``.
   ``observations`` holds exactly the agents that must act next, plus agents that
   finished at this step (their last observation, which truncated agents need for
   bootstrapping). ``rewards`` are given with an agent's observation: what it earned
   since its previous observation. ``terminateds`` / ``truncateds`` have an entry per
   agent in ``observations`` and the key ``"__all__"``.
4. ``"__all__"`` is True exactly when the episode is over (no live agent is left): in
   ``terminateds`` if every agent of the last step terminated, else in ``truncateds``
   (a mix of terminated and truncated agents ends the episode as truncated; the
   per-agent flags keep the detail). Exactly one of the two is True at the end.
5. ``action_dict`` holds actions of the agents given an observation at the previous call
   only; an agent never receives anything after it finished.

Agents that do not act at every step: an agent whose info says ``decision_step: False``
(Catch's ``high_0`` between its decisions, every ``asi`` steps) gets no observation;
the adapter submits its previous action for it (the env ignores it) and sums its
rewards until its next observation. So for RLlib the high agent's time steps are its
decision steps (an SMDP), and the discount applies per decision, not per env step.

Observations: with ``float_observations=True`` (the default) ``Box`` observations are
cast to float32 with a float32 ``Box`` space of the same bounds (RLlib's default torch
encoders multiply float weights with the observations); other spaces pass through.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

ALL = "__all__"


def default_acts_next(agent: str, info: dict) -> bool:
    """An agent acts next unless its info says ``decision_step: False``."""
    return bool(info.get("decision_step", True))


def agent_group(agent: str) -> str:
    """The group of an agent: its name without the trailing ``_<number>`` (``fruit_3`` -> ``fruit``)."""
    group, sep, number = agent.rpartition("_")
    return group if sep and number.isdigit() else agent


class MultiAgentAdapter:
    """RLlib-style multi-agent env over a PettingZoo ``ParallelEnv`` (see the module docs).

    Args:
        env: the parallel env (e.g. ``pac_boy_v0.parallel_env(obs_type="one_hot")``).
        float_observations: cast ``Box`` observations (and spaces) to float32.
        acts_next: ``(agent, info) -> bool``: whether a live agent gets an observation
            (and so acts) at the next step; default :func:`default_acts_next`.

    Attributes:
        possible_agents: list[str], fixed.
        agents: list[str], the live agents of the wrapped env (updated at each call).
        observation_spaces, action_spaces: dict[str, Space] over ``possible_agents``.
    """

    def __init__(
        self,
        env: ParallelEnv,
        float_observations: bool = True,
        acts_next: Callable[[str, dict], bool] | None = None,
    ) -> None:
        if not isinstance(env, ParallelEnv):
            raise TypeError(f"expected a PettingZoo ParallelEnv, got {type(env).__name__}")
        if acts_next is not None and not callable(acts_next):
            raise TypeError("acts_next must be callable (agent, info) -> bool")
        self.par_env = env
        self.float_observations = bool(float_observations)
        self.acts_next = acts_next or default_acts_next
        self.possible_agents = list(env.possible_agents)
        self.agents: list[str] = []
        self.observation_spaces = {a: self._space(env.observation_space(a)) for a in self.possible_agents}
        self.action_spaces = {a: env.action_space(a) for a in self.possible_agents}
        self._waiting: set[str] = set()  # agents given an observation, whose action we expect
        self._last_action: dict[str, Any] = {}
        self._pending_reward: dict[str, float] = {}
        self._done = True

    def _space(self, space: spaces.Space) -> spaces.Space:
        if self.float_observations and isinstance(space, spaces.Box):
            return spaces.Box(space.low.astype(np.float32), space.high.astype(np.float32), dtype=np.float32)
        return space

    def _obs(self, agent: str, observation: Any) -> Any:
        if self.float_observations and isinstance(self.observation_spaces[agent], spaces.Box):
            return np.asarray(observation, dtype=np.float32)
        return observation

    def get_observation_space(self, agent_id: str) -> spaces.Space:
        """The observation space of any possible agent."""
        return self.observation_spaces[agent_id]

    def get_action_space(self, agent_id: str) -> spaces.Space:
        """The action space of any possible agent."""
        return self.action_spaces[agent_id]

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode; observations and infos of the agents that act first."""
        observations, infos = self.par_env.reset(seed=seed, options=options)
        self.agents = list(self.par_env.agents)
        self._done = False
        self._last_action, self._pending_reward = {}, {}
        acting = [a for a in self.agents if self.acts_next(a, infos.get(a, {}))]
        self._waiting = set(acting)
        return {a: self._obs(a, observations[a]) for a in acting}, {a: infos.get(a, {}) for a in acting}

    def step(self, action_dict: dict) -> tuple[dict, dict, dict, dict, dict]:
        """One env step; see the module docs for what each returned dict holds.

        Raises:
            ValueError: the episode is over (call ``reset``), or ``action_dict`` has an
                agent that was not asked to act, or lacks one that was.
            TypeError: ``action_dict`` is not a dict.
        """
        if self._done:
            raise ValueError("step() called before reset() or after the episode ended; call reset()")
        if not isinstance(action_dict, dict):
            raise TypeError(f"step() takes a dict of actions, got {type(action_dict).__name__}")
        extra = [a for a in action_dict if a not in self._waiting]
        missing = [a for a in self._waiting if a not in action_dict]
        if extra or missing:
            raise ValueError(
                f"actions must be given for exactly the agents observed last: extra {extra}, missing {missing}"
            )
        live = self.par_env.agents
        # agents that did not act this step (between decisions) resubmit their held action
        actions = {a: action_dict[a] if a in action_dict else self._held_action(a) for a in live}
        observations, rewards, terminations, truncations, infos = self.par_env.step(actions)  # may raise: no change yet
        self._last_action.update(action_dict)
        for agent, reward in rewards.items():
            self._pending_reward[agent] = self._pending_reward.get(agent, 0.0) + float(reward)
        self.agents = list(self.par_env.agents)
        self._done = not self.agents
        out_obs, out_rew, out_term, out_trunc, out_info = {}, {}, {}, {}, {}
        joined = [a for a in self.agents if a not in actions and a in observations]  # agents new this step
        for agent in [*actions, *joined]:
            finished = bool(terminations.get(agent, False)) or bool(truncations.get(agent, False)) or self._done
            if not finished and not self.acts_next(agent, infos.get(agent, {})):
                continue
            out_obs[agent] = self._obs(agent, observations[agent])
            out_rew[agent] = self._pending_reward.pop(agent, 0.0)
            out_term[agent] = bool(terminations.get(agent, False))
            out_trunc[agent] = bool(truncations.get(agent, False)) or (self._done and not out_term[agent])
            out_info[agent] = infos.get(agent, {})
        self._waiting = {a for a in out_obs if not (out_term[a] or out_trunc[a])}
        all_terminated = self._done and all(out_term.values())
        out_term[ALL] = all_terminated
        out_trunc[ALL] = self._done and not all_terminated
        return out_obs, out_rew, out_term, out_trunc, out_info

    def _held_action(self, agent: str) -> Any:
        if agent in self._last_action:
            return self._last_action[agent]
        space = self.action_spaces[agent]  # never acted yet: any valid action is ignored alike
        if isinstance(space, spaces.Discrete):
            return int(space.start)
        return np.zeros(space.shape, dtype=space.dtype)

    def render(self) -> Any:
        """The wrapped env's frame (its ``render_mode`` is fixed at construction)."""
        return self.par_env.render()

    def close(self) -> None:
        """Close the wrapped env."""
        self.par_env.close()

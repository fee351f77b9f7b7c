"""One SB3 policy shared by every agent: a parallel env as an SB3 ``VecEnv`` with one slot per agent.

Parameter sharing with a single-agent library: slot ``i`` of :class:`SharedPolicyVecEnv`
is ``possible_agents[i]``, so SB3 (PPO, A2C, DQN) trains one network on every agent's
transitions, each with the agent's own local reward, and the env's aggregator turns the
agents' actions into the flat action as usual. This is the SuperSuit recipe
(``black_death_v3`` -> ``pettingzoo_env_to_vec_env_v1`` -> ``concat_vec_envs_v1``) done
over our varying agent set, where SuperSuit 3.11 fails (it needs every agent present at
reset) or ends episodes a step late.

Slot semantics (N = ``len(possible_agents)``; observations ``float32[N, *obs_shape]``,
actions ``int[N]``, rewards ``float32[N]``, dones ``bool[N]``):

- a live agent's slot carries its observation, reward and action;
- an agent that finishes (Pac-Boy: its fruit is eaten) reports ``done=True`` at that
  step, its last observation in ``info["terminal_observation"]``; afterwards, and for
  agents absent from the episode, the slot is *dead*: zero observation, reward 0, its
  action ignored, ``info["live"] = False`` (SuperSuit's "black death");
- when the episode ends every slot reports ``done=True`` (``"TimeLimit.truncated"`` for
  truncated agents), the env resets, and the returned observations are the new episode's.

Limits: every slot needs the same observation and action space: pass ``observation=``
(``(agent, obs) -> float32 array``) to map heterogeneous agents into one space
(:func:`pac_boy_shared_observation` for Pac-Boy), and the action spaces must be equal
(Pac-Boy's ``Discrete(4)`` votes; Catch's two agents are too different to share). Dead
slots feed SB3 zero-reward transitions (harmless for value learning, but they count in
SB3's step budget: ``total_timesteps`` counts N slots per env step). One parallel env
is stepped per call; seeding: ``seed(s)`` seeds the next reset.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from soc_envs.core import pac_boy_maze as maze

ObservationFn = Callable[[str, Any], np.ndarray]


def pac_boy_shared_observation(agent: str, observation: Any) -> np.ndarray:
    """float32[153] for any Pac-Boy agent (``obs_type="index"``): who it is and where Pac-Boy is.

    ``[one-hot Pac-Boy cell (76) | one-hot target cell (76) | is_ghost (1)]``; the target
    is the agent's fruit cell (fruit agents) or its ghost's cell (ghost agents), so one
    network can serve every fruit agent ("go to *my* fruit") and both ghost agents.
    """
    kind, _, number = agent.partition("_")
    out = np.zeros(2 * maze.NUM_CELLS + 1, dtype=np.float32)
    if kind == "fruit":
        pac, target = int(observation), int(maze.FRUIT_CELLS[int(number)])
    elif kind == "ghost":
        pac, target = int(observation[0]), int(observation[1])
        out[-1] = 1.0
    else:
        raise ValueError(f"not a Pac-Boy agent: {agent!r}")
    out[pac] = 1.0
    out[maze.NUM_CELLS + target] = 1.0
    return out


SHARED_OBSERVATIONS: dict[str, tuple[ObservationFn, spaces.Box]] = {
    "pac_boy_v0": (pac_boy_shared_observation, spaces.Box(0, 1, (2 * maze.NUM_CELLS + 1,), np.float32)),
}
"""Presets by ``metadata["name"]``: the observation map and its space."""


class SharedPolicyVecEnv(VecEnv):
    """SB3 ``VecEnv`` whose slots are the agents of one PettingZoo parallel env (see the module docs).

    Args:
        env: the parallel env (Pac-Boy: ``pac_boy_v0.parallel_env(obs_type="index")``
            with the default preset).
        observation: ``(agent, obs) -> np.ndarray`` into ``observation_space``; None:
            the :data:`SHARED_OBSERVATIONS` preset for the env, else the identity.
        observation_space: the shared space (required with a custom ``observation``);
            None: the preset's, else the agents' common space.

    Raises:
        TypeError: ``env`` is not a ``ParallelEnv``.
        ValueError: agents' action spaces differ, or their observation spaces differ
            and no ``observation`` map is given.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        env: ParallelEnv,
        observation: ObservationFn | None = None,
        observation_space: spaces.Box | None = None,
    ) -> None:
        if not isinstance(env, ParallelEnv):
            raise TypeError(f"expected a PettingZoo ParallelEnv, got {type(env).__name__}")
        self.par_env = env
        self.slots = list(env.possible_agents)
        self._slot = {a: i for i, a in enumerate(self.slots)}
        action_spaces = {repr(env.action_space(a)) for a in self.slots}
        if len(action_spaces) != 1:
            raise ValueError(f"one shared policy needs one action space; the agents have {sorted(action_spaces)}")
        preset = SHARED_OBSERVATIONS.get(env.metadata.get("name")) if observation is None else None
        if preset is not None:
            observation, observation_space = preset
        if observation_space is None:
            obs_spaces = {repr(env.observation_space(a)) for a in self.slots}
            if observation is not None or len(obs_spaces) != 1:
                raise ValueError(
                    f"the agents' observation spaces differ ({len(obs_spaces)} kinds) or a custom map is given: "
                    "pass observation= and observation_space= mapping every agent into one space"
                )
            observation_space = env.observation_space(self.slots[0])
        self.observe = observation or (lambda agent, obs: np.asarray(obs, dtype=observation_space.dtype))
        self.render_mode = None
        super().__init__(len(self.slots), observation_space, env.action_space(self.slots[0]))
        self._actions: np.ndarray | None = None
        self._started = False

    def _zeros(self) -> np.ndarray:
        return np.zeros((self.num_envs, *self.observation_space.shape), dtype=self.observation_space.dtype)

    def _fill(self, observations: dict) -> np.ndarray:
        out = self._zeros()
        for agent in self.par_env.agents:
            out[self._slot[agent]] = self.observe(agent, observations[agent])
        return out

    def reset(self) -> np.ndarray:
        """Reset the parallel env (with the seed given to :meth:`seed`, if any); ``float32[N, ...]``."""
        seed = self._seeds[0] if self._seeds else None
        observations, _ = self.par_env.reset(seed=seed)
        self._reset_seeds()
        self._started = True
        return self._fill(observations)

    def step_async(self, actions: np.ndarray) -> None:
        """Store ``actions`` (``int[N]``, one per slot; dead slots' entries are ignored)."""
        if not self._started:
            raise ValueError("step() called before reset(); call reset() first")
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,):
            raise ValueError(f"actions must have shape ({self.num_envs},), one per agent slot, got {actions.shape}")
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        """Step the live agents; see the module docs for dead slots and episode ends."""
        acted = list(self.par_env.agents)
        step_actions = {a: self._actions[self._slot[a]].item() for a in acted}
        observations, rewards, terminations, truncations, infos = self.par_env.step(step_actions)
        episode_over = not self.par_env.agents
        reward = np.zeros(self.num_envs, dtype=np.float32)
        done = np.full(self.num_envs, episode_over)
        slot_infos: list[dict] = [{"agent": a, "live": False} for a in self.slots]
        for agent in acted:
            i = self._slot[agent]
            reward[i] = rewards[agent]
            finished = terminations[agent] or truncations[agent] or episode_over
            slot_infos[i] = {"agent": agent, "live": True, **infos.get(agent, {})}
            if finished:
                done[i] = True
                slot_infos[i]["terminal_observation"] = self.observe(agent, observations[agent])
                slot_infos[i]["TimeLimit.truncated"] = bool(truncations[agent]) and not terminations[agent]
        if episode_over:
            for i in np.flatnonzero(~np.isin(np.array(self.slots), acted)):
                slot_infos[i]["terminal_observation"] = self._zeros()[0]
            return self.reset(), reward, done, slot_infos
        return self._fill(observations), reward, done, slot_infos

    def close(self) -> None:
        """Close the parallel env."""
        self.par_env.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The parallel env's attribute, once per selected slot."""
        return [getattr(self.par_env, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set an attribute on the parallel env (shared by every slot)."""
        setattr(self.par_env, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        """Call a method of the parallel env once; the result repeated per selected slot."""
        result = getattr(self.par_env, method_name)(*args, **kwargs)
        return [result] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """No slot is a wrapped Gymnasium env."""
        return [False] * len(self._get_indices(indices))

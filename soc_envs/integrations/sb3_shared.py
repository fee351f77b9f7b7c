"""One SB3 policy shared by every agent: a parallel env as an SB3 ``VecEnv`` with one slot per agent.

Parameter sharing with a single-agent library: slot ``i`` of :class:`SharedPolicyVecEnv`
is ``possible_agents[i]``, so SB3 (PPO, A2C, DQN) trains one network on every agent's
transitions, each with the agent's own local reward, and the env's aggregator turns the
agents' actions into the flat action as usual. This is the SuperSuit recipe
(``black_death_v3`` -> ``pettingzoo_env_to_vec_env_v1`` -> ``concat_vec_envs_v1``) done
over our varying agent set, where SuperSuit 3.11 fails (it needs every agent present at
reset) or misses the episode's end.

Slot semantics (N = ``len(possible_agents)``; observations ``float32[N, D]``, the rows of
:class:`~soc_envs.integrations.one_space.OneSpace`; actions ``int[N]``, rewards
``float32[N]``, dones ``bool[N]``):

- a live agent's slot carries its observation, reward and action;
- an agent that finishes (Pac-Boy: its fruit is eaten) reports ``done=True`` at that
  step, its last observation in ``info["terminal_observation"]``; afterwards, and for
  agents absent from the episode, the slot is *dead*: zero observation, reward 0, its
  action ignored, ``info["live"] = False`` (SuperSuit's "black death");
- when the episode ends every slot reports ``done=True`` (``"TimeLimit.truncated"`` for
  truncated agents), the env resets, and the returned observations are the new episode's.

One space for every slot: the env is stepped through the one-space view
(:class:`~soc_envs.integrations.one_space.OneSpace`), the one way this package puts
agents into one space. Which view:

- an env that is already a ``OneSpace``: as it is (heterogeneous agents, e.g.
  ``SharedPolicyVecEnv(OneSpace(catch_v0.parallel_env(), dtype="float32"))``);
- ``observation=`` (``(agent, obs) -> array`` in ``observation_space``), or the
  :data:`SHARED_OBSERVATIONS` preset of the env (Pac-Boy:
  :func:`pac_boy_shared_observation`): the view over those observations, without a
  group tag (they identify the agent already);
- agents that share one observation space: the view of it (flattened, group tag in front);
- otherwise ``ValueError``: putting different agents into one space is a choice to make
  explicitly, with ``OneSpace``.

Limits: the agents' action spaces must be equal (Pac-Boy's ``Discrete(4)`` votes; SB3
has no action masks, so a ``OneSpace`` that masks actions is refused). Dead slots feed
SB3 zero-reward transitions (harmless for value learning, but they count in SB3's step
budget: ``total_timesteps`` counts N slots per env step). One parallel env is stepped per
call; seeding: ``seed(s)`` seeds the next reset.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from soc_envs.core import pac_boy_maze as maze
from soc_envs.integrations.one_space import OneSpace
from soc_envs.integrations.wrappers import _ParallelWrapper

ObservationFn = Callable[[str, Any], np.ndarray]


def pac_boy_shared_observation(agent: str, observation: Any) -> np.ndarray:
    """float32[153] for any Pac-Boy agent: who it is and where Pac-Boy is.

    ``[one-hot Pac-Boy cell (76) | one-hot target cell (76) | is_ghost (1)]``; the target
    is the agent's fruit cell (fruit agents) or its ghost's cell (ghost agents), so one
    network can serve every fruit agent ("go to *my* fruit") and both ghost agents.
    ``observation`` is the agent's observation under either ``obs_type``: an index
    (``"index"``: a fruit agent's cell, a ghost agent's ``[pac, ghost]``) or a one-hot
    (``"one_hot"``: ``uint8[76]``, ``uint8[5776]`` of ``pac * 76 + ghost``).
    """
    kind, _, number = agent.partition("_")
    out = np.zeros(2 * maze.NUM_CELLS + 1, dtype=np.float32)
    obs = np.asarray(observation)
    if kind == "fruit":
        pac = int(obs.argmax()) if obs.ndim else int(obs)
        target = int(maze.FRUIT_CELLS[int(number)])
    elif kind == "ghost":
        pac, target = divmod(int(obs.argmax()), maze.NUM_CELLS) if obs.size > 2 else (int(obs[0]), int(obs[1]))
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


class MappedObservations(_ParallelWrapper):
    """Every agent's observation through ``observe(agent, obs)``, all in one given ``space``.

    Args:
        env: the parallel env.
        observe: ``(agent, obs) -> np.ndarray`` in ``space``.
        space: every agent's observation space.
    """

    def __init__(self, env: ParallelEnv, observe: ObservationFn, space: spaces.Space) -> None:
        if not callable(observe):
            raise TypeError(f"observation must be a callable (agent, obs) -> array, got {type(observe).__name__}")
        if not isinstance(space, spaces.Space):
            raise TypeError(f"observation_space must be a gymnasium space, got {type(space).__name__}")
        super().__init__(env)
        self.observe = observe
        self.space = space

    def observation_space(self, agent: str) -> spaces.Space:
        """``space``, for every possible agent (ValueError for an unknown one)."""
        self.env.observation_space(agent)
        return self.space

    def _map(self, observations: dict) -> dict:
        return {agent: self.observe(agent, obs) for agent, obs in observations.items()}

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Reset; observations mapped."""
        observations, infos = self.env.reset(seed=seed, options=options)
        return self._map(observations), infos

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        """Step; observations mapped."""
        observations, *rest = self.env.step(actions)
        return (self._map(observations), *rest)


def shared_view(
    env: ParallelEnv, observation: ObservationFn | None = None, observation_space: spaces.Box | None = None
) -> OneSpace:
    """The one-space view that :class:`SharedPolicyVecEnv` steps (the rules are in the module docs).

    Raises:
        TypeError: ``env`` is not a ``ParallelEnv``.
        ValueError: the agents' action spaces differ (or a ``OneSpace`` masks them), their
            observation spaces differ and no map is given, or ``observation`` comes without
            ``observation_space``.
    """
    if not isinstance(env, ParallelEnv):
        raise TypeError(f"expected a PettingZoo ParallelEnv, got {type(env).__name__}")
    agents = list(env.possible_agents)
    action_spaces = {repr(env.action_space(a)) for a in agents}
    if len(action_spaces) != 1 or (isinstance(env, OneSpace) and env.masked):
        raise ValueError(
            "one shared policy needs one action space (SB3 has no action masks); "
            f"the agents have {sorted(action_spaces)}"
        )
    if isinstance(env, OneSpace):
        if observation is not None:
            raise ValueError("the env is a OneSpace view already; observation= would map its rows again")
        return env
    if observation is None and observation_space is not None:
        raise ValueError("observation_space= needs observation=, the map into it")
    if observation is None:
        observation, observation_space = SHARED_OBSERVATIONS.get(env.metadata.get("name"), (None, None))
    if observation is not None:
        if observation_space is None:
            raise ValueError("observation= needs observation_space=, the space its arrays lie in")
        dtype = getattr(observation_space, "dtype", None)
        mapped = MappedObservations(env, observation, observation_space)
        return OneSpace(mapped, dtype=np.float32 if dtype is None else dtype, group_tag=False)
    obs_spaces = {repr(env.observation_space(a)) for a in agents}
    if len(obs_spaces) != 1:
        raise ValueError(
            f"the agents' observation spaces differ ({len(obs_spaces)} kinds): wrap the env in "
            "soc_envs.integrations.one_space.OneSpace(env, dtype='float32') to put every agent into one space "
            "(flattened, zero-padded, with a group one-hot), or pass observation= and observation_space="
        )
    return OneSpace(env, dtype=np.float32)


class SharedPolicyVecEnv(VecEnv):
    """SB3 ``VecEnv`` whose slots are the agents of one PettingZoo parallel env (see the module docs).

    Args:
        env: the parallel env (Pac-Boy: ``pac_boy_v0.parallel_env()`` with the default
            preset; heterogeneous agents: a ``OneSpace`` of the env).
        observation: ``(agent, obs) -> np.ndarray`` into ``observation_space``; None:
            the :data:`SHARED_OBSERVATIONS` preset for the env, else the view's rows.
        observation_space: the space of ``observation``'s arrays (required with it).

    Attributes:
        par_env: the env given; view: the :class:`OneSpace` over it that is stepped.

    Raises:
        TypeError: ``env`` is not a ``ParallelEnv``.
        ValueError: see :func:`shared_view`.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        env: ParallelEnv,
        observation: ObservationFn | None = None,
        observation_space: spaces.Box | None = None,
    ) -> None:
        self.view = shared_view(env, observation, observation_space)
        self.par_env = env
        self.slots = list(env.possible_agents)
        self._slot = {a: i for i, a in enumerate(self.slots)}
        self.render_mode = None
        view_space = self.view.observation_space(self.slots[0])
        super().__init__(len(self.slots), view_space, self.view.action_space(self.slots[0]))
        self._actions: np.ndarray | None = None
        self._started = False

    def _zeros(self) -> np.ndarray:
        return np.zeros((self.num_envs, *self.observation_space.shape), dtype=self.observation_space.dtype)

    def _fill(self, rows: dict) -> np.ndarray:
        out = self._zeros()
        for agent in self.par_env.agents:
            out[self._slot[agent]] = rows[agent]
        return out

    def reset(self) -> np.ndarray:
        """Reset the parallel env (with the seed given to :meth:`seed`, if any); ``dtype[N, D]``."""
        seed = self._seeds[0] if self._seeds else None
        observations, _ = self.view.reset(seed=seed)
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
        observations, rewards, terminations, truncations, infos = self.view.step(step_actions)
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
                slot_infos[i]["terminal_observation"] = observations[agent]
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

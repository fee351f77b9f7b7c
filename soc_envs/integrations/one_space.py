"""One observation space and one action space for every agent of a parallel env (numpy + PettingZoo only).

Many MARL libraries need every agent of an env to share one observation space and one
action space: PufferLib's ``PettingZooPufferEnv`` (and so its vector envs and trainer),
SuperSuit's ``pettingzoo_env_to_vec_env_v1`` and every parameter-sharing loop. Our agents
are heterogeneous (Catch: ``high_0`` sees ``uint8[1, N, N]``, ``low_0`` ``uint8[bbox**2 + M]``;
Pac-Boy: fruit agents ``Discrete(76)`` or ``uint8[76]``, ghosts ``MultiDiscrete([76, 76])``
or ``uint8[5776]``). :class:`OneSpace` is a ``ParallelEnv`` over any of them that gives
every agent the same spaces.

**Observation** of a live agent: one row ``dtype[D]``, ``D = G + W``::

    [ group one-hot (G) | the agent's observation, flattened, zero-padded to W ]

- *flattened*: a ``Box`` or ``MultiBinary`` is raveled in C order; a ``Discrete(n,
  start)`` becomes a one-hot of ``n`` (position ``value - start``); a ``MultiDiscrete``
  the concatenation of one one-hot per entry (``sum(nvec)`` wide, as
  ``gymnasium.spaces.flatten`` does). ``W`` is the widest agent's width.
- *group one-hot*: agent ``a`` of group ``g`` has a 1 at position ``groups.index(g)``.
  Groups default to the agent-name prefix (``fruit_3`` -> ``fruit``) and are ordered by
  first appearance in ``possible_agents``: Catch ``("high", "low")``, Pac-Boy ``("fruit",
  "ghost")``. ``group_tag=False`` leaves it out (``G = 0``), for observations that
  already identify the group.
- *dtype*: chosen by the user; ``uint8`` keeps bandwidth low (every observation of our
  envs is 0/1), ``float32`` suits networks. An integer dtype takes only integer ``Box``
  observations whose bounds fit it (``ValueError`` otherwise, rather than truncating).

The observation space is ``Box(low, high, (D,), dtype)``, element-wise bounds covering
every agent (and 0, the padding). Examples (``G = 2``): Catch 24 ``D = 2 + 576``
(``high_0`` fills all 576, ``low_0`` the first 228); Pac-Boy ``obs_type="index"``
``D = 2 + 152`` (a fruit agent: a one-hot of Pac-Boy's cell in the first 76; a ghost:
Pac-Boy's cell, then its ghost's cell); Pac-Boy ``obs_type="one_hot"`` ``D = 2 + 5776``.

**A finished agent's slot.** Like the env, the view returns observations, rewards and
infos of the agents that acted only (an agent that finishes gets its last observation at
the step it finishes, then leaves ``agents``). Libraries that keep one slot per possible
agent fill the others: PufferLib with a zero row (``masks`` False, ``terminals`` True),
:class:`~soc_envs.integrations.sb3_shared.SharedPolicyVecEnv` and SuperSuit's black
death with a zero row too. With the group tag on, a zero row is never a live agent's
observation (every live row has its group bit set), so a learner can tell dead slots
apart even where a library's own mask does not (PufferLib marks every slot live at reset,
Pac-Boy's absent fruit agents included).

**Actions.** Equal action spaces pass through unchanged (one space object for every
agent). Unequal ``Discrete`` spaces with one ``start`` become the largest,
``Discrete(max n, start)``, and each agent gets an ``action_mask`` (``int8[max n]``, 1 for
its own actions; int8 as gymnasium's ``Discrete.sample(mask=)`` takes it): in
``infos[agent]["action_mask"]`` at reset and at every step, and from
:meth:`OneSpace.action_mask` and :meth:`OneSpace.action_masks` (all agents at once).
Catch with ``comm_penalty`` is such an env: ``high_0`` has 4 messages, ``low_0`` 3 actions.
Actions go to the env as they are, so an action outside an agent's mask is the env's
usual ``ValueError`` ("action 3 for low_0 is outside its action space Discrete(3)"),
raised before anything changes. Other unequal action spaces (Catch with ``aggregator="sum"``:
``Discrete(3)`` messages and ``Box(3)`` Q-values) cannot share a space: ``ValueError``.

**Cost per step**: one ``dtype[n, D]`` array for the ``n`` agents that acted (zeroed, then
each agent's data written: a copy of each ``Box`` observation, one write per one-hot),
plus a little Python per agent (a dict lookup and one or two writes); the rows of a step
are views of that array (a fresh one each step, so rows kept from earlier steps never
change). Pac-Boy
``obs_type="index"`` writes 2 bytes per agent into 154-byte rows; ``obs_type="one_hot"``
allocates 5,778 bytes per agent (about 225 kB per step at 39 live agents): prefer
``"index"`` when the bandwidth matters, the view one-hot encodes it anyway.

Example:
    >>> from soc_envs import catch_v0
    >>> env = OneSpace(catch_v0.parallel_env(size=24), dtype="float32")
    >>> observations, infos = env.reset(seed=0)
    >>> env.observation_space("low_0").shape, observations["low_0"][:2]
    ((578,), array([0., 1.], dtype=float32))
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from soc_envs.integrations.wrappers import _ParallelWrapper

_BOX, _DISCRETE, _MULTI = 0, 1, 2


def default_group(agent: str) -> str:
    """The agent-name prefix: ``"fruit_3"`` -> ``"fruit"``; a name without ``_<digits>`` is its own group."""
    prefix, sep, number = agent.rpartition("_")
    return prefix if sep and prefix and number.isdigit() else agent


def _flat_bounds(space: spaces.Space, who: str) -> tuple[np.ndarray, np.ndarray]:
    """float64[w] lower and upper bounds of ``space`` flattened as the module docs say."""
    if isinstance(space, spaces.Box):
        return space.low.astype(np.float64).reshape(-1), space.high.astype(np.float64).reshape(-1)
    if isinstance(space, spaces.MultiBinary):
        width = int(np.prod(space.shape))
        return np.zeros(width), np.ones(width)
    if isinstance(space, spaces.Discrete):
        return np.zeros(int(space.n)), np.ones(int(space.n))
    if isinstance(space, spaces.MultiDiscrete):
        width = int(space.nvec.sum())
        return np.zeros(width), np.ones(width)
    raise ValueError(
        f"the observation space of {who!r} is {space!r}; OneSpace flattens only Box, MultiBinary, "
        "Discrete and MultiDiscrete spaces"
    )


def _check_fits(space: spaces.Space, dtype: np.dtype, who: str) -> None:
    """ValueError if a ``Box`` observation would lose values when written as ``dtype``."""
    if not isinstance(space, spaces.Box) or dtype.kind == "f":
        return
    if space.dtype.kind not in "biu":
        raise ValueError(
            f"the observation of {who!r} is {space!r}, a float Box: dtype {dtype} would truncate it; "
            "use dtype='float32'"
        )
    info = np.iinfo(dtype)
    if not (np.all(space.low >= info.min) and np.all(space.high <= info.max)):
        raise ValueError(
            f"the bounds of {who!r}'s observation space {space!r} do not fit dtype {dtype} "
            f"([{info.min}, {info.max}]); use a wider dtype"
        )


def _shared_action_space(env: ParallelEnv) -> tuple[spaces.Space, dict[str, np.ndarray] | None]:
    """The one action space of every agent, and each agent's mask (None when every space is equal)."""
    agents = env.possible_agents
    by_agent = {a: env.action_space(a) for a in agents}
    first = by_agent[agents[0]]
    if all(space == first for space in by_agent.values()):
        return first, None
    if all(isinstance(s, spaces.Discrete) for s in by_agent.values()):
        starts = {int(s.start) for s in by_agent.values()}
        if len(starts) == 1:
            largest = max(int(s.n) for s in by_agent.values())
            shared = spaces.Discrete(largest, start=starts.pop())
            masks = {}
            for agent, space in by_agent.items():
                mask = np.zeros(largest, dtype=np.int8)
                mask[: int(space.n)] = 1
                mask.flags.writeable = False  # one array per agent, handed out at every step
                masks[agent] = mask
            return shared, masks
    kinds = sorted({repr(s) for s in by_agent.values()})
    raise ValueError(
        f"the agents' action spaces {kinds} cannot share one space: OneSpace passes equal spaces through "
        "and maps Discrete spaces with one start to the largest (with an action mask)"
    )


class OneSpace(_ParallelWrapper):
    """A parallel env whose agents all have one observation space and one action space (see the module docs).

    Args:
        env: the parallel env (any ``obs_type`` of ours, or any env whose observation
            spaces are ``Box`` / ``MultiBinary`` / ``Discrete`` / ``MultiDiscrete``).
        dtype: the observations' dtype, an integer or float numpy dtype (``"uint8"``,
            ``"float32"``, ...).
        groups: ``{agent: group name}`` for every possible agent; None: the agent-name
            prefix (:func:`default_group`).
        group_tag: put the group one-hot in front of each row (``G = len(groups)``).

    Attributes:
        groups: the group names, in the order of the one-hot (first appearance in
            ``possible_agents``).
        masked: whether the agents' action spaces differed (then infos carry ``action_mask``).

    Raises:
        TypeError: ``env`` is not a ``ParallelEnv``, or ``dtype`` / ``groups`` of the wrong type.
        ValueError: an observation space that cannot be flattened or does not fit
            ``dtype``, action spaces that cannot be shared, ``groups`` that do not cover
            exactly the possible agents.
    """

    def __init__(
        self,
        env: ParallelEnv,
        dtype: Any = np.uint8,
        groups: Mapping[str, str] | None = None,
        group_tag: bool = True,
    ) -> None:
        if not isinstance(env, ParallelEnv):
            raise TypeError(f"expected a PettingZoo ParallelEnv, got {type(env).__name__}")
        try:
            out_dtype = np.dtype(dtype)
        except TypeError as exc:
            raise TypeError(f"dtype must be a numpy dtype such as 'uint8' or 'float32', got {dtype!r}") from exc
        if out_dtype.kind not in "iuf":
            raise ValueError(f"dtype must be an integer or float dtype, got {out_dtype}")
        if not isinstance(group_tag, bool):
            raise TypeError(f"group_tag must be a bool, got {type(group_tag).__name__}")
        agents = list(env.possible_agents)
        if not agents:
            raise ValueError("the env has no possible agents")
        group_of = self._check_groups(groups, agents)
        obs_spaces = {a: env.observation_space(a) for a in agents}
        bounds = {a: _flat_bounds(obs_spaces[a], a) for a in agents}
        for agent, space in obs_spaces.items():
            _check_fits(space, out_dtype, agent)
        action_space, masks = _shared_action_space(env)
        # everything is checked: from here on nothing raises
        super().__init__(env)
        self.dtype = out_dtype
        self.groups = tuple(dict.fromkeys(group_of[a] for a in agents))
        self.group_tag = group_tag
        self.masked = masks is not None
        self._group_of = group_of
        self._masks = masks
        tag = len(self.groups) if group_tag else 0
        data = max(len(low) for low, _ in bounds.values())
        self.width = tag + data
        low, high = np.zeros(self.width), np.zeros(self.width)
        if tag:
            high[:tag] = 1
        for agent_low, agent_high in bounds.values():
            low[tag : tag + len(agent_low)] = np.minimum(low[tag : tag + len(agent_low)], agent_low)
            high[tag : tag + len(agent_high)] = np.maximum(high[tag : tag + len(agent_high)], agent_high)
        if out_dtype.kind == "f":
            info = np.finfo(out_dtype)
        else:
            info = np.iinfo(out_dtype)
        low, high = np.clip(low, info.min, info.max), np.clip(high, info.min, info.max)
        self._observation_space = spaces.Box(low.astype(out_dtype), high.astype(out_dtype), (self.width,), out_dtype)
        self._action_space = action_space
        # per agent: (kind, group position or -1, offset, extra): what encode() needs, looked up once per agent
        self._codes: dict[str, tuple[int, int, int, Any]] = {}
        for agent, space in obs_spaces.items():
            position = self.groups.index(group_of[agent]) if group_tag else -1
            if isinstance(space, spaces.Discrete):
                self._codes[agent] = (_DISCRETE, position, tag - int(space.start), None)
            elif isinstance(space, spaces.MultiDiscrete):
                nvec = space.nvec.reshape(-1).astype(np.int64)
                offsets = tag + np.concatenate([[0], np.cumsum(nvec)[:-1]]) - space.start.reshape(-1).astype(np.int64)
                self._codes[agent] = (_MULTI, position, 0, offsets)
            else:
                self._codes[agent] = (_BOX, position, tag, len(bounds[agent][0]))

    @staticmethod
    def _check_groups(groups: Mapping[str, str] | None, agents: list[str]) -> dict[str, str]:
        if groups is None:
            return {a: default_group(a) for a in agents}
        if not isinstance(groups, Mapping) or not all(isinstance(g, str) for g in groups.values()):
            raise TypeError("groups must map every possible agent to a group name (a str)")
        missing = [a for a in agents if a not in groups]
        unknown = [a for a in groups if a not in agents]
        if missing or unknown:
            raise ValueError(
                f"groups must name exactly the possible agents; missing {missing[:3]}, unknown {unknown[:3]}"
            )
        return {a: groups[a] for a in agents}

    # -- spaces ---------------------------------------------------------------------------
    def observation_space(self, agent: str) -> spaces.Box:
        """The one observation space, ``Box(low, high, (D,), dtype)``; ValueError for an unknown agent."""
        if agent not in self._codes:
            self.env.observation_space(agent)  # the env's own error for an unknown agent
            raise ValueError(f"unknown agent {agent!r}")
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Space:
        """The one action space (the same object for every agent); ValueError for an unknown agent."""
        if agent not in self._codes:
            self.env.action_space(agent)
            raise ValueError(f"unknown agent {agent!r}")
        return self._action_space

    def group_of(self, agent: str) -> str:
        """The group of ``agent`` (its one-hot position is ``groups.index(group_of(agent))``)."""
        if agent not in self._group_of:
            raise ValueError(f"unknown agent {agent!r}; possible agents start with {self.possible_agents[:3]}")
        return self._group_of[agent]

    def action_mask(self, agent: str) -> np.ndarray:
        """``int8[n]`` (read-only), 1 for the actions of ``agent``'s own space; all ones when not :attr:`masked`.

        Raises:
            ValueError: an unknown agent, or an action space that is not ``Discrete`` (no mask then).
        """
        self.action_space(agent)
        if self._masks is not None:
            return self._masks[agent]
        if not isinstance(self._action_space, spaces.Discrete):
            raise ValueError(f"action masks exist for Discrete action spaces only; this one is {self._action_space!r}")
        mask = np.ones(int(self._action_space.n), dtype=np.int8)
        mask.flags.writeable = False
        return mask

    def action_masks(self) -> np.ndarray:
        """``int8[N, n]``: :meth:`action_mask` of every possible agent, in ``possible_agents`` order."""
        return np.stack([self.action_mask(a) for a in self.possible_agents])

    # -- observations ---------------------------------------------------------------------
    def encode(self, observations: Mapping[str, Any]) -> np.ndarray:
        """``dtype[n, D]``: the rows of ``{agent: env observation}``, in the mapping's order (a new array)."""
        width = self.width
        out = np.zeros((len(observations), width), dtype=self.dtype)
        flat = out.reshape(-1)
        hot: list[int] = []
        codes = self._codes
        row = 0
        # one-hot entries are gathered into one fancy-index write (cheaper than a write each
        # for Pac-Boy's 40-odd agents); a Box agent's group bit is a plain write, so that
        # Catch (two Box agents) pays for no fancy indexing at all
        for agent, obs in observations.items():
            kind, position, offset, extra = codes[agent]
            if kind == _BOX:
                start = row + offset
                flat[start : start + extra] = np.asarray(obs).reshape(-1)
                if position >= 0:
                    flat[row + position] = 1
            else:
                if position >= 0:
                    hot.append(row + position)
                if kind == _DISCRETE:
                    hot.append(row + offset + int(obs))
                else:
                    hot.extend((row + extra + np.asarray(obs).reshape(-1)).tolist())
            row += width
        if hot:
            flat[hot] = 1
        return out

    def _rows(self, observations: dict) -> dict[str, np.ndarray]:
        return dict(zip(observations, self.encode(observations), strict=True))

    def _with_masks(self, infos: dict) -> dict:
        masks = self._masks
        return {agent: {**info, "action_mask": masks[agent]} for agent, info in infos.items()}

    # -- the episode loop -------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Reset the env; observations are rows ``dtype[D]``, infos gain ``action_mask`` when :attr:`masked`."""
        observations, infos = self.env.reset(seed=seed, options=options)
        if self._masks is not None:
            infos = self._with_masks(infos)
        return self._rows(observations), infos

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        """Step the env with ``actions`` unchanged; observations as rows, rewards and dones as the env's."""
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        if self._masks is not None:
            infos = self._with_masks(infos)
        return self._rows(observations), rewards, terminations, truncations, infos

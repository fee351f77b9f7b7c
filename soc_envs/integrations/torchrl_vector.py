"""TorchRL: B Catch or Pac-Boy games as one batched ``EnvBase`` over the vector cores (needs ``soc-envs[torchrl]``).

:class:`CatchTorchRLVectorEnv` and :class:`PacBoyTorchRLVectorEnv` have ``batch_size=[B]``
and the groups, keys, specs and values that :func:`~soc_envs.integrations.torchrl.make_torchrl_env`
(TorchRL's ``PettingZooWrapper``) gives one game, with a leading batch axis: Catch
``{"high": ["high_0"], "low": ["low_0"]}`` with the same ``info`` entries, Pac-Boy
``{"fruit": [fruit_0 .. fruit_74], "ghost": [ghost_0, ghost_1]}`` with one-hot
observations and the ``(group, "mask")`` of live agents. Every step is one call of
:class:`~soc_envs.vector.CatchVectorEnv` / :class:`~soc_envs.vector.PacBoyVectorEnv`
(numba kernels when installed) instead of a Python loop over agents and games.

Shapes (B games): ``("high", "observation")`` ``uint8[B, 1, 1, N, N]``, ``("low",
"observation")`` ``uint8[B, 1, bbox**2 + M]``, ``("fruit", "observation")`` ``uint8[B, 75, 76]``,
``("ghost", "observation")`` ``uint8[B, 2, 5776]``; per group ``action`` ``int64[B, n]``
(``float32[B, n, A]`` for a Q-value aggregator), ``mask`` ``bool[B, n]``, ``reward`` /
``done`` / ``terminated`` / ``truncated`` ``[B, n, 1]``; root ``done`` / ``terminated`` /
``truncated`` ``bool[B, 1]``.

**Equal to B wrapped single envs.** ``reset(seed=s)`` (or ``set_seed(s)`` then
``reset()``) starts game ``i`` as ``parallel_env().reset(seed=s + i)``; later episodes of
a game continue its stream like unseeded resets. Game ``i``'s tensordicts then hold the
values ``make_torchrl_env`` gives that single env, step by step (tested), including what
the wrapper writes for agents that are gone (observation 0, reward 0, ``done`` /
``terminated`` / ``truncated`` True, mask False) and at an episode end (every mask False).

**Episode ends: TorchRL's convention.** A step that ends game ``i`` returns its last
observation in ``"next"`` (so a truncated episode can bootstrap); the game waits for a
reset with ``"_reset"`` True in its row, which ``rollout``, ``step_and_maybe_reset`` and
the collectors send, and that reset returns the first observation of its next episode.
Stepping a game that ended without resetting it raises ``ValueError`` (nothing moves).
A ``"_reset"`` row for a game that has not ended (e.g. a ``StepCounter`` truncation)
restarts that game, as a single env's ``reset()`` would.

Example:
    >>> from torchrl.envs.utils import check_env_specs
    >>> env = PacBoyTorchRLVectorEnv(num_envs=64, seed=0)
    >>> check_env_specs(env)
    >>> rollout = env.rollout(300, break_when_any_done=False)  # [64, 300] transitions
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, TensorSpec, Unbounded
from torchrl.envs import EnvBase

from soc_envs import catch_v0, pac_boy_v0
from soc_envs.core import pac_boy_maze as maze
from soc_envs.core import pac_boy_soc
from soc_envs.envs._checks import check_seed
from soc_envs.vector import CatchVectorEnv, PacBoyVectorEnv

CATCH_INFO_KEYS = {
    "high": ("decision_step", "interval_end", "interval_reward", "interval_length"),
    "low": ("flat_reward",),
}
"""The info entries per Catch group: those of ``make_torchrl_env``'s preset (float32, as the wrapper stores them)."""


def _torch_dtype(dtype: np.dtype) -> torch.dtype:
    return torch.from_numpy(np.zeros(0, dtype=dtype)).dtype


def _spec(space: spaces.Space, lead: tuple[int, ...], device: torch.device) -> TensorSpec:
    """The spec of ``space`` for ``lead`` (B, n) copies, as ``PettingZooWrapper`` converts one agent's space."""
    if isinstance(space, spaces.Discrete) and space.start == 0:
        return Categorical(n=int(space.n), shape=lead, dtype=torch.int64, device=device)
    if isinstance(space, spaces.Box):
        shape, dtype = (*lead, *space.shape), _torch_dtype(space.dtype)
        if np.isfinite(space.low).all() and np.isfinite(space.high).all():
            low = torch.as_tensor(np.broadcast_to(space.low, shape).copy(), dtype=dtype)
            high = torch.as_tensor(np.broadcast_to(space.high, shape).copy(), dtype=dtype)
            return Bounded(low=low, high=high, shape=shape, dtype=dtype, device=device)
        return Unbounded(shape=shape, dtype=dtype, device=device)
    raise TypeError(f"no TorchRL spec for the agent space {space!r}")


def _flags(lead: tuple[int, ...], device: torch.device) -> dict[str, Categorical]:
    return {
        k: Categorical(n=2, shape=(*lead, 1), dtype=torch.bool, device=device)
        for k in ("done", "terminated", "truncated")
    }


def _t(array: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(array))


def _one_hot(index: np.ndarray, width: int, live: np.ndarray) -> torch.Tensor:
    """uint8[B, n, width]: a one at ``index`` (int64[B, n]) in the rows where ``live`` (bool[B, n]), else zeros."""
    out = torch.zeros((*index.shape, width), dtype=torch.uint8)
    return out.scatter_(2, _t(index)[..., None], _t(live)[..., None].to(torch.uint8))


class _VectorEnv(EnvBase):
    """The batched env's bookkeeping: specs from a single env's spaces, seeding, TorchRL's reset protocol.

    Subclasses build ``self._core`` and implement ``_keep(obs, infos)`` (keep what the
    core's ``reset`` / ``reset_games`` returned), ``_first()`` (the reset tensordict of
    every game, from what was kept) and ``_advance(td)`` (one step: the ``"next"``
    tensordict and bool[B] of the games that ended).
    """

    def __init__(
        self,
        core: Any,
        single: Any,
        groups: dict[str, list[str]],
        info: dict[str, tuple[str, ...]],
        device: Any,
    ) -> None:
        super().__init__(device=device, batch_size=torch.Size([core.num_envs]))
        self._core, self.group_map = core, groups
        self._sizes = {group: len(agents) for group, agents in groups.items()}
        b, dev = core.num_envs, self.device
        observation, action, reward, done = {}, {}, {}, _flags((b,), dev)
        for group, agents in groups.items():
            lead = (b, len(agents))
            entries = {
                "observation": _spec(single.observation_space(agents[0]), lead, dev),
                "mask": Categorical(n=2, shape=lead, dtype=torch.bool, device=dev),
            }
            if info.get(group):
                fields = {key: Unbounded(shape=lead, dtype=torch.float32, device=dev) for key in info[group]}
                entries["info"] = Composite(fields, shape=lead, device=dev)
            observation[group] = Composite(entries, shape=lead, device=dev)
            action[group] = Composite(action=_spec(single.action_space(agents[0]), lead, dev), shape=lead, device=dev)
            reward[group] = Composite(
                reward=Unbounded(shape=(*lead, 1), dtype=torch.float32, device=dev), shape=lead, device=dev
            )
            done[group] = Composite(_flags(lead, dev), shape=lead, device=dev)
        self.observation_spec = Composite(observation, shape=(b,), device=dev)
        self.action_spec = Composite(action, shape=(b,), device=dev)
        self.reward_spec = Composite(reward, shape=(b,), device=dev)
        self.done_spec = Composite(done, shape=(b,), device=dev)
        self._started = False
        # games that ended at the last step: the core has already started their next episode
        self._ended = np.zeros(b, dtype=bool)

    @property
    def backend(self) -> str:
        """Who runs the step: ``"numba"`` or ``"numpy"`` (see :mod:`soc_envs.kernels`)."""
        return self._core.backend

    def _set_seed(self, seed: int | None) -> None:
        """Seed game ``i``'s next episode with ``seed + i`` (None: no change)."""
        if seed is not None:
            self._start(check_seed(seed))

    def _start(self, seed: int | None) -> None:
        self._keep(*self._core.reset(seed=seed))
        self._started = True
        self._ended[:] = True  # each game's next episode is drawn: the next reset hands it out

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        seed = kwargs.pop("seed", None)
        kwargs.pop("set_state", None)  # nothing to restore: a reset draws from the games' streams
        if kwargs:
            raise TypeError(f"reset() got unexpected keyword arguments {sorted(kwargs)}")
        b = self.batch_size[0]
        wanted = np.ones(b, dtype=bool)
        if tensordict is not None and "_reset" in tensordict.keys():
            wanted = tensordict.get("_reset").reshape(b).cpu().numpy().astype(bool)
        if seed is not None:
            if not wanted.all():
                raise ValueError("reset(seed=) restarts every game; it cannot go with a partial '_reset'")
            self._start(check_seed(seed))
        elif not self._started:
            self._start(None)
        fresh = wanted & ~self._ended
        if fresh.all():
            self._start(None)
        elif fresh.any():
            self._keep(*self._core.reset_games(np.flatnonzero(fresh)))  # as their auto-reset would
        self._ended &= ~wanted
        return self._first()

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        if not self._started:
            raise ValueError("step() called before reset(); call reset() first")
        if self._ended.any():
            games = np.flatnonzero(self._ended)
            raise ValueError(
                f"games {games[:5].tolist()} ended at the last step and were not reset: call "
                "env.reset(td) with '_reset' True for them (rollout() and the collectors do), or step_and_maybe_reset()"
            )
        result, ended = self._advance(tensordict)
        self._ended = ended.copy()  # its own array: the tensordict's flags may share ``ended``'s memory
        return result

    def _actions(self, tensordict: TensorDictBase, group: str) -> np.ndarray:
        """The group's actions as numpy, [B, n] (or [B, n, A]), checked for shape."""
        key = (group, "action")
        if key not in tensordict.keys(include_nested=True):
            raise ValueError(f"the step's tensordict has no {key} entry")
        value = tensordict.get(key)
        expected = self.action_spec[key].shape
        if value.shape != expected:
            raise ValueError(f"{key} must have shape {tuple(expected)}, got {tuple(value.shape)}")
        return value.detach().cpu().numpy()

    def _group(self, group: str, fields: dict[str, Any]) -> TensorDict:
        return TensorDict(fields, batch_size=(self.batch_size[0], self._sizes[group]))

    def _root(
        self, groups: dict[str, TensorDict], done: np.ndarray, terminated: np.ndarray, truncated: np.ndarray
    ) -> TensorDict:
        """The root tensordict [B]: the groups and the root flags (bool[B] each, stored as [B, 1])."""
        fields = {"done": _t(done[:, None]), "terminated": _t(terminated[:, None]), "truncated": _t(truncated[:, None])}
        return TensorDict({**groups, **fields}, batch_size=self.batch_size, device=self.device)


class CatchTorchRLVectorEnv(_VectorEnv):
    """B Catch games as one TorchRL env, ``make_torchrl_env(catch_v0.parallel_env(...))`` batched (module docs).

    Args:
        num_envs: B.
        seed: if given, game ``i``'s first episode is seeded ``seed + i``.
        device: the torch device of the tensordicts.
        backend: ``"auto"``, ``"numpy"`` or ``"numba"`` (:mod:`soc_envs.kernels`).
        **kwargs: :func:`soc_envs.catch_v0.parallel_env`'s arguments (``size``, ``asi``,
            ``aggregator``, ``max_cycles``, ...; not ``render_mode``).
    """

    def __init__(
        self, num_envs: int, seed: int | None = None, device: Any = "cpu", backend: str = "auto", **kwargs: Any
    ) -> None:
        if "render_mode" in kwargs:
            raise TypeError("the batched env does not render; render a single catch_v0.parallel_env instead")
        single = catch_v0.parallel_env(**kwargs)  # checks the arguments; its spaces make the specs
        fields = dataclasses.asdict(single.config)
        fields["max_cycles"] = fields.pop("max_steps")
        core = CatchVectorEnv(num_envs, aggregator=single.aggregator, copy=True, backend=backend, **fields)
        self.config = core.config
        super().__init__(core, single, {"high": ["high_0"], "low": ["low_0"]}, CATCH_INFO_KEYS, device)
        self._obs: dict[str, np.ndarray] | None = None  # every game's current observation, from the core
        if seed is not None:
            self.set_seed(seed)

    def _keep(self, obs: dict[str, np.ndarray], infos: dict[str, Any]) -> None:
        self._obs = obs

    def _first(self) -> TensorDictBase:
        b = self.batch_size[0]
        mask = torch.ones((b, 1), dtype=torch.bool)
        zeros = torch.zeros((b, 1), dtype=torch.float32)
        # the reset infos' values: a decision is due, no interval or reward yet
        high_info = {"decision_step": torch.ones((b, 1)), "interval_end": zeros, "interval_reward": zeros.clone()}
        high_info["interval_length"] = zeros.clone()
        groups = {
            "high": self._group(
                "high", {"observation": _t(self._obs["high_0"][:, None]), "mask": mask, "info": high_info}
            ),
            "low": self._group(
                "low",
                {
                    "observation": _t(self._obs["low_0"][:, None]),
                    "mask": mask.clone(),
                    "info": {"flat_reward": zeros.clone()},
                },
            ),
        }
        for group in groups.values():
            group.update({k: torch.zeros((b, 1, 1), dtype=torch.bool) for k in ("done", "terminated", "truncated")})
        false = np.zeros(b, dtype=bool)
        return self._root(groups, false, false, false)

    def _advance(self, tensordict: TensorDictBase) -> tuple[TensorDictBase, np.ndarray]:
        high, low = self._actions(tensordict, "high"), self._actions(tensordict, "low")
        actions = {"high_0": high[:, 0], "low_0": low[:, 0]}
        obs, rewards, terminated, truncated, infos = self._core.step(actions)
        self._obs = obs  # fresh arrays (copy=True): the next episode's first observations where a game ended
        done = terminated | truncated
        shown = obs
        if done.any():  # TorchRL's "next" holds the last observation of an ended episode
            final, rows = infos["final_observation"], np.flatnonzero(done)
            shown = {agent: obs[agent].copy() for agent in obs}
            for agent in shown:
                shown[agent][rows] = final[agent][rows]
        going = torch.from_numpy(~done)[:, None]
        flags = {
            "done": _t(done[:, None, None]),
            "terminated": _t(terminated[:, None, None]),
            "truncated": _t(truncated[:, None, None]),
        }

        def f32(values: np.ndarray) -> torch.Tensor:
            return _t(values.astype(np.float32)[:, None])

        high_info = {
            "decision_step": f32(infos["decision_step"] & ~done),  # the single env's: no decision after the end
            "interval_end": f32(infos["interval_end"]),
            "interval_reward": f32(infos["interval_reward"]),
            "interval_length": f32(infos["interval_length"]),
        }
        groups = {
            "high": self._group(
                "high",
                {
                    "observation": _t(shown["high_0"][:, None]),
                    "mask": going,
                    "reward": _t(rewards[:, 0, None, None]),
                    "info": high_info,
                    **flags,
                },
            ),
            "low": self._group(
                "low",
                {
                    "observation": _t(shown["low_0"][:, None]),
                    "mask": going.clone(),
                    "reward": _t(rewards[:, 1, None, None]),
                    "info": {"flat_reward": f32(infos["flat_reward"])},
                    **{k: v.clone() for k, v in flags.items()},
                },
            ),
        }
        return self._root(groups, done, terminated, truncated), done


class PacBoyTorchRLVectorEnv(_VectorEnv):
    """B Pac-Boy games as one TorchRL env: ``make_torchrl_env(pac_boy_v0.parallel_env(obs_type="one_hot"))`` batched.

    Args:
        num_envs: B.
        seed: if given, game ``i``'s first episode is seeded ``seed + i``.
        device: the torch device of the tensordicts.
        backend: ``"auto"``, ``"numpy"`` or ``"numba"`` (:mod:`soc_envs.kernels`).
        **kwargs: :func:`soc_envs.pac_boy_v0.parallel_env`'s arguments (``action_type``,
            ``aggregator``, ``fruit_probability``, ``max_cycles``, ...); observations are
            always one-hot (``obs_type="one_hot"``, the only kind TorchRL's wrapper takes).
    """

    def __init__(
        self, num_envs: int, seed: int | None = None, device: Any = "cpu", backend: str = "auto", **kwargs: Any
    ) -> None:
        if kwargs.get("obs_type", "one_hot") != "one_hot":
            raise ValueError(f"observations are one-hot (obs_type='one_hot'), got obs_type={kwargs['obs_type']!r}")
        if "render_mode" in kwargs:
            raise TypeError("the batched env does not render; render a single pac_boy_v0.parallel_env instead")
        single = pac_boy_v0.parallel_env(**{**kwargs, "obs_type": "one_hot"})
        config = single.config
        core = PacBoyVectorEnv(
            num_envs,
            aggregator=single.aggregator,
            backend=backend,
            fruit_probability=config.fruit_probability,
            fruit_reward=config.fruit_reward,
            ghost_reward=config.ghost_reward,
            max_cycles=config.max_steps,
        )
        self.config = config
        groups = {
            "fruit": single.possible_agents[: maze.NUM_FRUITS],
            "ghost": single.possible_agents[maze.NUM_FRUITS :],
        }
        super().__init__(core, single, groups, {}, device)
        self._local: np.ndarray | None = None  # int64[B, 77], every agent's local state (the core's observation)
        self._live: np.ndarray | None = None  # bool[B, 77], the live agents of the current observation
        if seed is not None:
            self.set_seed(seed)

    def _keep(self, obs: np.ndarray, infos: dict[str, Any]) -> None:
        self._local, self._live = obs, infos["active"].copy()

    def _observation(self, local: np.ndarray, live: np.ndarray) -> dict[str, torch.Tensor]:
        f = maze.NUM_FRUITS
        return {
            "fruit": _one_hot(local[:, :f], maze.NUM_CELLS, live[:, :f]),
            "ghost": _one_hot(local[:, f:], pac_boy_soc.GHOST_STATES, live[:, f:]),
        }

    def _first(self) -> TensorDictBase:
        b, f = self.batch_size[0], maze.NUM_FRUITS
        # absent fruit agents: PadReset's filler (zeros), mask False; no flag is set at a reset
        obs = self._observation(self._local, self._live)
        groups = {}
        for group, live in (("fruit", self._live[:, :f]), ("ghost", self._live[:, f:])):
            fields = {"observation": obs[group], "mask": _t(live.copy())}
            n = live.shape[1]
            fields.update({k: torch.zeros((b, n, 1), dtype=torch.bool) for k in ("done", "terminated", "truncated")})
            groups[group] = self._group(group, fields)
        false = np.zeros(b, dtype=bool)
        return self._root(groups, false, false, false)

    def _advance(self, tensordict: TensorDictBase) -> tuple[TensorDictBase, np.ndarray]:
        f = maze.NUM_FRUITS
        fruit, ghost = self._actions(tensordict, "fruit"), self._actions(tensordict, "ghost")
        acted = self._live  # the agents that act at this step (a finished agent's action is ignored)
        local, rewards, terminated, truncated, infos = self._core.step(np.concatenate([fruit, ghost], axis=1))
        done = terminated | truncated
        after = infos["active"]  # the live agents once the step is over, before any reset
        seen = local
        if done.any():
            rows = np.flatnonzero(done)
            seen, after = local.copy(), after.copy()
            seen[rows], after[rows] = infos["final_observation"][rows], infos["final_active"][rows]
        # PettingZooWrapper's rules: an agent that acted gets its observation, reward and flags
        # (an eaten fruit agent terminates); one that did not is all zeros and done
        gone = ~acted
        agent_terminated = (acted & (terminated[:, None] | ~after)) | gone
        agent_truncated = (acted & truncated[:, None]) | gone
        agent_done = agent_terminated | agent_truncated
        mask = after & ~done[:, None]  # the env's agents after the step: nobody once the episode ended
        obs = self._observation(seen, acted)
        reward = np.where(acted, rewards, np.float32(0.0))
        groups = {}
        for group, cols in (("fruit", slice(0, f)), ("ghost", slice(f, None))):
            fields = {
                "observation": obs[group],
                "mask": _t(mask[:, cols]),
                "reward": _t(reward[:, cols, None]),
                "done": _t(agent_done[:, cols, None]),
                "terminated": _t(agent_terminated[:, cols, None]),
                "truncated": _t(agent_truncated[:, cols, None]),
            }
            groups[group] = self._group(group, fields)
        self._local, self._live = local, infos["active"].copy()  # after the resets: where the games are now
        root = self._root(groups, agent_done.all(axis=1), agent_terminated.all(axis=1), agent_truncated.all(axis=1))
        return root, done

"""The checkpoint state of an SB3 DQN learner's pieces, as plain data, and its global RNG streams.

:mod:`baselines.common.checkpoint` stores plain data only, so SB3's objects are taken
apart here into what decides their future, and put back into freshly built ones:

- :func:`model_state` / :func:`load_model_state`: the policy's and the optimiser's
  ``state_dict``, the counters SB3's training loop reads, ``_last_obs`` and friends, the
  episode-info buffers, the action space's generator and the replay buffer's filled rows;
- :func:`train_env_state` / :func:`load_train_env_state`: a one-env ``DummyVecEnv``
  mid-episode: the soc_envs flat env's own ``state_dict``, a fixed list of fields per
  wrapper (:data:`WRAPPER_FIELDS`) and the vec env's buffers;
- :func:`capture_global_rng` / :func:`restore_global_rng`: python's, numpy's and torch's
  global generator states, which SB3 draws from.

Loading checks shapes, dtypes and keys and raises ``ValueError`` on a state that does not fit.
"""

from __future__ import annotations

import random
from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker
from stable_baselines3 import DQN
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from baselines.sb3.wrappers import ClippedReward


def capture_global_rng(cuda: bool) -> dict[str, Any]:
    """The global generator states SB3 draws from (python, numpy, torch; CUDA's if ``cuda``)."""
    states = {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}
    if cuda:
        states["cuda"] = torch.cuda.get_rng_state_all()
    return states


def restore_global_rng(states: dict[str, Any]) -> None:
    """Set the global generators to what :func:`capture_global_rng` returned."""
    random.setstate(states["python"])
    np.random.set_state(states["numpy"])
    torch.set_rng_state(states["torch"])
    if "cuda" in states:
        torch.cuda.set_rng_state_all(states["cuda"])


# --- the checkpoint state of the SB3 pieces, as plain data ----------------------------------
# What SB3's training loop reads back from the model, within and across learn calls
# (_last_* are None before the first learn; the rest of the model is rebuilt from the config).
_MODEL_COUNTERS = (
    "num_timesteps",
    "_n_updates",
    "_n_calls",
    "_episode_num",
    "_total_timesteps",
    "_num_timesteps_at_start",
    "_current_progress_remaining",
    "exploration_rate",
)
_MODEL_ARRAYS = ("_last_obs", "_last_episode_starts", "_last_original_obs")
_EPISODE_BUFFERS = ("ep_info_buffer", "ep_success_buffer")  # deques of plain dicts / bools
_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
# Every wrapper the training env has, by type, and the attributes that make up its state.
# A wrapper not listed makes save fail, rather than a checkpoint silently missing its state.
WRAPPER_FIELDS: dict[type, tuple[str, ...]] = {
    Monitor: (
        "t_start",
        "rewards",
        "needs_reset",
        "episode_returns",
        "episode_lengths",
        "episode_times",
        "total_steps",
        "current_reset_info",
    ),
    ClippedReward: (),
    OrderEnforcing: ("_has_reset",),
    PassiveEnvChecker: (
        "checked_reset",
        "checked_step",
        "checked_render",
        "close_called",
        "checked_data_reuse",
        "_previous_data",
    ),
}


def _copy_into(target: np.ndarray, value: Any, what: str) -> None:
    """``target[...] = value`` when shape and dtype match, else ``ValueError``."""
    value = np.asarray(value)
    if value.shape != target.shape or value.dtype != target.dtype:
        saved, expected = f"{value.dtype}{list(value.shape)}", f"{target.dtype}{list(target.shape)}"
        raise ValueError(f"{what} is {saved}, this learner's is {expected}")
    target[...] = value


def _replay_state(buffer: Any) -> dict[str, Any]:
    """Position, fullness and the filled rows of every array of an SB3 ``ReplayBuffer``."""
    filled = buffer.buffer_size if buffer.full else buffer.pos  # the rest is still np.zeros, as in a fresh buffer
    names = [name for name in _BUFFER_ARRAYS if getattr(buffer, name, None) is not None]
    arrays = {name: getattr(buffer, name)[:filled] for name in names}
    return {"pos": int(buffer.pos), "full": bool(buffer.full), "arrays": arrays}


def _load_replay_state(buffer: Any, state: dict[str, Any]) -> None:
    pos, full = int(state["pos"]), bool(state["full"])
    if not 0 <= pos < buffer.buffer_size:
        raise ValueError(f"replay position {pos} outside a buffer of {buffer.buffer_size}")
    filled = buffer.buffer_size if full else pos
    names = [name for name in _BUFFER_ARRAYS if getattr(buffer, name, None) is not None]
    if sorted(state["arrays"]) != sorted(names):
        raise ValueError(f"replay arrays {sorted(state['arrays'])}, expected {sorted(names)}")
    for name in names:
        _copy_into(getattr(buffer, name)[:filled], state["arrays"][name], f"replay {name}")
    buffer.pos, buffer.full = pos, full


def _as_list(values: deque | None) -> list | None:
    return None if values is None else list(values)


def model_state(model: DQN) -> dict[str, Any]:
    """Weights, optimiser, counters, replay buffer and action-space generator of an SB3 DQN."""
    return {
        # q_net and q_net_target, and for DQN-scaled the Pop-Art statistics (buffers of the policy)
        "policy": model.policy.state_dict(),
        "optimizer": model.policy.optimizer.state_dict(),
        "counters": {name: getattr(model, name) for name in _MODEL_COUNTERS},
        "arrays": {name: getattr(model, name) for name in _MODEL_ARRAYS},
        "episode_buffers": {name: _as_list(getattr(model, name)) for name in _EPISODE_BUFFERS},
        "action_space_rng": model.action_space.np_random,
        "replay_buffer": _replay_state(model.replay_buffer),
    }


def load_model_state(model: DQN, state: dict[str, Any]) -> None:
    """Put what :func:`model_state` returned back into a freshly built ``model``; ``ValueError`` if it does not fit."""
    model.policy.load_state_dict(state["policy"])  # strict: every tensor, no other
    model.policy.optimizer.load_state_dict(state["optimizer"])
    for name in _MODEL_COUNTERS:
        setattr(model, name, state["counters"][name])
    for name in _MODEL_ARRAYS:
        value = state["arrays"][name]
        setattr(model, name, None if value is None else np.array(value))
    if model._last_obs is not None and model._last_obs.shape != (model.n_envs, *model.observation_space.shape):
        raise ValueError(f"_last_obs of shape {model._last_obs.shape} does not fit {model.observation_space}")
    for name, saved in state["episode_buffers"].items():
        if name not in _EPISODE_BUFFERS:
            raise ValueError(f"unknown model buffer {name!r}")
        setattr(model, name, None if saved is None else deque(saved, maxlen=model._stats_window_size))
    model.action_space.np_random.bit_generator.state = state["action_space_rng"].bit_generator.state
    _load_replay_state(model.replay_buffer, state["replay_buffer"])


def _wrappers(env: gym.Env) -> tuple[list[gym.Wrapper], gym.Env]:
    """The wrappers of ``env``, outermost first, and the unwrapped env."""
    chain = []
    while isinstance(env, gym.Wrapper):
        chain.append(env)
        env = env.env
    return chain, env


def train_env_state(venv: DummyVecEnv) -> dict[str, Any]:
    """A one-env ``DummyVecEnv`` mid-episode: the flat env's state, the wrappers' fields, the vec buffers.

    Raises:
        TypeError: a wrapper without a recipe in ``WRAPPER_FIELDS``.
    """
    (outer,) = venv.envs
    chain, flat = _wrappers(outer)
    wrappers = []
    for wrapper in chain:
        fields = WRAPPER_FIELDS.get(type(wrapper))
        if fields is None:
            raise TypeError(f"no checkpoint recipe for the training env's {type(wrapper).__name__} wrapper")
        wrappers.append({"type": type(wrapper).__name__, "fields": {name: getattr(wrapper, name) for name in fields}})
    return {
        "env": flat.state_dict(),
        "wrappers": wrappers,
        "vec_env": {
            "buf_obs": [venv.buf_obs[key] for key in venv.keys],
            "buf_dones": venv.buf_dones,
            "buf_rews": venv.buf_rews,
            "buf_infos": venv.buf_infos,
            "reset_infos": venv.reset_infos,
            "seeds": venv._seeds,  # the seed of the next reset: set by SB3's seeding until the first one
            "options": venv._options,
            "actions": getattr(venv, "actions", None),  # set by the first step
        },
    }


def load_train_env_state(venv: DummyVecEnv, state: dict[str, Any]) -> None:
    """Put what :func:`train_env_state` returned back into ``venv``; ``ValueError`` if its wrappers differ."""
    (outer,) = venv.envs
    chain, flat = _wrappers(outer)
    saved = state["wrappers"]
    if [type(w).__name__ for w in chain] != [entry["type"] for entry in saved]:
        raise ValueError(f"training env wrappers {[entry['type'] for entry in saved]}, this learner's {chain}")
    flat.load_state_dict(state["env"])
    for wrapper, entry in zip(chain, saved, strict=True):
        fields = WRAPPER_FIELDS[type(wrapper)]
        if sorted(entry["fields"]) != sorted(fields):
            raise ValueError(f"{entry['type']} fields {sorted(entry['fields'])}, expected {sorted(fields)}")
        for name in fields:
            setattr(wrapper, name, entry["fields"][name])
    vec = state["vec_env"]
    for key, value in zip(venv.keys, vec["buf_obs"], strict=True):
        _copy_into(venv.buf_obs[key], value, "buf_obs")
    _copy_into(venv.buf_dones, vec["buf_dones"], "buf_dones")
    _copy_into(venv.buf_rews, vec["buf_rews"], "buf_rews")
    venv.buf_infos, venv.reset_infos = list(vec["buf_infos"]), list(vec["reset_infos"])
    venv._seeds, venv._options = list(vec["seeds"]), list(vec["options"])
    if vec["actions"] is not None:
        venv.actions = np.array(vec["actions"])

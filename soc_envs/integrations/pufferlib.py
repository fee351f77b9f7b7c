"""PufferLib: our parallel envs as PufferLib envs, through the one-space view (needs ``pufferlib-core``).

PufferLib's ``PettingZooPufferEnv`` (and so ``pufferlib.vector`` and its trainer) takes
the spaces of the first agent for every agent; on our heterogeneous agents it fails at the
first reset ("could not broadcast input array from shape (228,) into shape (1,24,24)").
:func:`make_puffer_env` puts the env under :class:`~soc_envs.integrations.one_space.OneSpace`
first, so every agent has one ``Box(D)`` observation and one action space, then hands it
to ``PettingZooPufferEnv``.

What PufferLib then gives, per env of ``N = len(possible_agents)`` slots (slot ``i`` is
``possible_agents[i]``): ``observations`` ``dtype[N, D]`` (the view's rows),
``rewards`` ``float32[N]``, ``terminals`` / ``truncations`` / ``masks`` ``bool[N]``,
actions ``int32[N]`` (for ``Discrete`` spaces). Its rules, which we keep:

- an agent that is not live (finished, or absent from the episode) has a zero row,
  reward 0, ``terminals`` True and ``masks`` False after every step; at a reset every
  slot has ``masks`` True (PufferLib's choice: Pac-Boy's absent fruit agents too), but
  their rows are zero, which no live row is (the group bit of the view);
- an agent finishing gets its last observation, its reward and ``terminals`` True at
  that step;
- when the episode is over, the next ``step`` of a ``pufferlib.vector`` env resets it
  instead of stepping (the actions of that call are ignored; rewards 0, ``terminals``
  False): one step per episode carries no transition.

Infos (``infos="episode"``, the default, PufferLib's convention): ``{}`` at every step,
and at the step that ends an episode ``{"score": flat return, "episode_return": sum of
every agent's rewards, "episode_length": steps}``; the flat return sums the
``flat_reward`` of our envs' infos (an env without it: the agents' rewards). So the
multiprocessing backend sends nothing through its pipes between episode ends.
``infos="agents"`` passes the env's per-agent infos through instead (the view's
``action_mask`` included).

Seeding: ``reset(seed=s)`` seeds the env as usual; a vector env resets copy ``i`` with
``seed + i`` (``pufferlib.vector.make(..., seed=...)`` and ``vecenv.reset(seed)``); the
``seed`` given to :func:`make_puffer_env` seeds its first reset when that has none.

Install: ``pufferlib-core`` 3.0.23 pins ``torch==2.9.0`` (a CUDA build), so install it
without its dependencies beside our torch: ``pip install --no-deps
"pufferlib-core==3.0.23" "psutil>=5.9"`` (wheels for CPython 3.11 and 3.12 on x86-64
Linux). ``import pufferlib`` imports torch (its ``models`` and ``pytorch`` modules), so
torch must be installed (``soc-envs[learners]``); its compiled ``_C`` extension (CUDA
advantage kernels of the trainer, built against torch 2.9) does not load and is not needed
by ``emulation`` and ``vector``. See ``docs/integrations/pufferlib.md``.

Example:
    >>> import functools
    >>> from soc_envs import catch_v0
    >>> vecenv = make_puffer_vecenv(functools.partial(catch_v0.parallel_env, size=10), num_envs=4)
    >>> observations, infos = vecenv.reset(seed=0)
    >>> observations.shape  # 4 games x 2 agents, rows of 2 + 103 (the low agent: 10 x 10 box + message)
    (8, 105)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pufferlib.emulation
import pufferlib.vector
from pettingzoo import ParallelEnv

from soc_envs.envs._checks import check_seed
from soc_envs.integrations.one_space import OneSpace
from soc_envs.integrations.wrappers import _ParallelWrapper

INFO_MODES = ("episode", "agents")


class PufferReady(_ParallelWrapper):
    """The view as PufferLib reads it: episode-end infos, and a seed for the first reset.

    Args:
        env: the parallel env (normally a :class:`OneSpace`).
        seed: seeds the first :meth:`reset` that is given no seed.
        infos: ``"episode"`` or ``"agents"`` (see the module docs).
    """

    def __init__(self, env: ParallelEnv, seed: int | None = None, infos: str = "episode") -> None:
        if infos not in INFO_MODES:
            raise ValueError(f"infos must be one of {INFO_MODES}, got {infos!r}")
        first_seed = check_seed(seed)
        super().__init__(env)
        self.infos = infos
        self._first_seed = first_seed
        self._score = self._return = 0.0
        self._length = 0

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Reset; the first reset without a seed uses the seed given at construction."""
        if seed is None:
            seed = self._first_seed
        observations, infos = self.env.reset(seed=seed, options=options)
        self._first_seed = None
        self._score = self._return = 0.0
        self._length = 0
        return observations, infos if self.infos == "agents" else {}

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        """Step; in ``"episode"`` mode the infos are ``{}`` except at an episode's last step."""
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        if self.infos == "agents":
            return observations, rewards, terminations, truncations, infos
        total = sum(rewards.values())
        info = next(iter(infos.values()), {})
        self._score += info.get("flat_reward", total)
        self._return += total
        self._length += 1
        summary = {}
        if not self.env.agents:
            summary = {
                "score": float(self._score),
                "episode_return": float(self._return),
                "episode_length": self._length,
            }
        return observations, rewards, terminations, truncations, summary


def make_puffer_env(
    env: ParallelEnv | Callable[[], ParallelEnv],
    *,
    buf: dict | None = None,
    seed: int | None = None,
    infos: str = "episode",
    **options: Any,
) -> pufferlib.emulation.PettingZooPufferEnv:
    """Our env as PufferLib's ``PettingZooPufferEnv``, every agent in one space.

    Args:
        env: a parallel env, or a callable that builds one (what vector copies need:
            each copy must build its own, e.g. ``functools.partial(catch_v0.parallel_env, size=24)``).
        buf: PufferLib's shared buffers (``pufferlib.vector`` passes them).
        seed: the seed of the first reset that has none (``pufferlib.vector`` passes ``seed + i``).
        infos: ``"episode"`` (episode-end summaries only) or ``"agents"`` (the env's infos).
        **options: :class:`OneSpace` keywords: ``dtype`` (default ``uint8``), ``groups``, ``group_tag``.

    Returns:
        The PufferLib env; ``num_agents`` slots, one per possible agent.

    Raises:
        TypeError: ``env`` is neither a parallel env nor a callable returning one; a bad option.
        ValueError: agents that cannot share one space (see :class:`OneSpace`); a bad ``infos``.
    """
    if not isinstance(env, ParallelEnv):
        if not callable(env):
            raise TypeError(
                f"env must be a PettingZoo ParallelEnv or a callable returning one, got {type(env).__name__}"
            )
        env = env()
        if not isinstance(env, ParallelEnv):
            raise TypeError(f"the env callable must return a PettingZoo ParallelEnv, got {type(env).__name__}")
    ready = PufferReady(OneSpace(env, **options), seed=seed, infos=infos)
    return pufferlib.emulation.PettingZooPufferEnv(env=ready, buf=buf)


def make_puffer_vecenv(
    env_creator: Callable[[], ParallelEnv],
    num_envs: int,
    backend: str = "Serial",
    *,
    seed: int = 0,
    vector_kwargs: dict | None = None,
    **options: Any,
) -> Any:
    """``num_envs`` copies of our env as one ``pufferlib.vector`` env.

    Args:
        env_creator: builds one new parallel env per call (a module's ``parallel_env``, or a
            ``functools.partial`` of it with its config); a picklable callable suits every backend.
        num_envs: the number of copies (games); the vector env has ``num_envs * N`` slots,
            copy-major (slot ``k * N + i`` is agent ``possible_agents[i]`` of copy ``k``).
        backend: ``"Serial"`` or ``"Multiprocessing"`` (PufferLib's backends).
        seed: copy ``k`` is built with seed ``seed + k`` (PufferLib's rule).
        vector_kwargs: more ``pufferlib.vector.make`` keywords (``num_workers``,
            ``batch_size``, ``overwork``, ...).
        **options: :func:`make_puffer_env` keywords (``infos``, ``dtype``, ``groups``, ``group_tag``).

    Returns:
        PufferLib's vector env (``reset(seed)``, ``step(actions)``, ``send`` / ``recv``, ``close``).

    Raises:
        TypeError: ``env_creator`` is an env instance (the copies would share it) or not callable.
    """
    if isinstance(env_creator, ParallelEnv) or not callable(env_creator):
        raise TypeError(
            "env_creator must be a callable that builds a new parallel env for each copy "
            f"(e.g. functools.partial(catch_v0.parallel_env, size=24)), got {type(env_creator).__name__}"
        )
    return pufferlib.vector.make(
        make_puffer_env,
        env_args=[env_creator],
        env_kwargs=options,
        backend=backend,
        num_envs=num_envs,
        seed=seed,
        **(vector_kwargs or {}),
    )

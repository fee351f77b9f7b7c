"""``soc-bench speed`` cases of the one-space view and of PufferLib's vector env over it.

- ``view_*``: :class:`soc_envs.integrations.one_space.OneSpace` over our PettingZoo env,
  random actions, against the raw parallel env in the same run (env steps). The issue's
  targets: the view costs at most 1.5x the raw step on Catch (ratio >= 0.67) and 2x on
  Pac-Boy (ratio >= 0.5), with ``uint8`` rows.
- ``puffer_*``: ``pufferlib.vector`` (``Serial`` backend) stepping B copies of our env
  through :func:`soc_envs.integrations.pufferlib.make_puffer_env`, against our own vector
  env of the same B games (the ``vector_*`` cases' own loop; env steps of all copies). Skipped when ``pufferlib`` is not
  installed (the runner skips a case whose build raises ``ModuleNotFoundError``).

:func:`cases` lists them; ``baselines.bench.speed.cases`` appends them to its table.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from baselines.bench.speed import Case, Timed, _parallel_loop, _vector_catch, _vector_pac_boy


def _view(game: str, dtype: str, **config: object) -> Callable[[bool], tuple[Timed, Timed]]:
    def build(quick: bool) -> tuple[Timed, Timed]:
        from soc_envs import catch_v0, pac_boy_v0
        from soc_envs.integrations.one_space import OneSpace

        module = catch_v0 if game == "catch" else pac_boy_v0
        ours = _parallel_loop(OneSpace(module.parallel_env(**config), dtype=dtype), agent_steps=False)
        return ours, _parallel_loop(module.parallel_env(**config), agent_steps=False)

    return build


def _puffer(game: str, num_envs: int) -> Callable[[bool], tuple[Timed, Timed]]:
    def build(quick: bool) -> tuple[Timed, Timed]:
        from soc_envs import catch_v0, pac_boy_v0
        from soc_envs.integrations.pufferlib import make_puffer_vecenv

        # the reference: our vector env of the same B games, with the loop of its own speed case
        if game == "catch":
            creator, agents, width = functools.partial(catch_v0.parallel_env, size=24), 2, 3
            reference = _vector_catch(num_envs, 24)(quick)[0]
        else:
            creator, agents, width = pac_boy_v0.parallel_env, 77, 4
            reference = _vector_pac_boy(num_envs)(quick)[0]
        vecenv = make_puffer_vecenv(creator, num_envs, "Serial")
        vecenv.reset(seed=0)
        puffer_actions = np.random.default_rng(0).integers(0, width, (64, num_envs * agents)).astype(np.int32)

        def ours(steps: int) -> int:
            for t in range(steps):
                vecenv.step(puffer_actions[t % 64])
            return steps * num_envs

        return ours, reference

    return build


def cases() -> list[Case]:
    """The view and PufferLib cases, in table order."""
    raw = "the raw parallel env"
    out = [
        Case("view_catch24 uint8", raw, _view("catch", "uint8", size=24), ((500, 50), (500, 50))),
        Case("view_catch24 float32", raw, _view("catch", "float32", size=24), ((500, 50), (500, 50))),
        Case("view_pac_boy uint8", raw, _view("pac_boy", "uint8"), ((200, 20), (200, 20))),
        Case(
            "view_pac_boy obs_type=one_hot uint8",
            raw,
            _view("pac_boy", "uint8", obs_type="one_hot"),
            ((200, 20), (200, 20)),
        ),
    ]
    for name, game, b in (("puffer_catch24", "catch", 64), ("puffer_pac_boy", "pac_boy", 16)):
        out.append(Case(f"{name} Serial B={b}", f"our vector env, B={b}", _puffer(game, b), ((20, 3), (20, 3))))
    return out

"""``soc-bench speed`` cases of the third-party vector APIs over our cores, each against its reference in the same run.

- ``make_vec_*``: ``gymnasium.make_vec("soc_envs/Catch-v0" | "soc_envs/PacBoy-v0",
  num_envs=B)``, the batched flat views (:mod:`soc_envs.envs.flat_vector`), against the
  in-house vector env at the same B (the ``vector_*`` cases' own loop, random actions);
  the issue's target is a ratio of at least 0.8.
- ``torchrl_vector_*``: the batched TorchRL env (:mod:`soc_envs.integrations.torchrl_vector`)
  against TorchRL's ``PettingZooWrapper`` over one game (``make_torchrl_env``), both
  driven by ``step_and_maybe_reset`` with random actions; env steps are games x steps.

:func:`cases` returns :class:`baselines.bench.speed.Case` objects; this module imports
``baselines.bench.speed`` only inside its functions, so ``speed`` may import it at its top.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from baselines.bench.speed import Case, Timed

CATCH, PAC_BOY = "soc_envs/Catch-v0", "soc_envs/PacBoy-v0"


def _make_vec(env_id: str, num_envs: int) -> Callable[[bool], tuple[Timed, Timed]]:
    def build(quick: bool) -> tuple[Timed, Timed]:
        import gymnasium as gym

        import soc_envs  # noqa: F401  (registers the ids)
        from baselines.bench import speed

        kwargs = {"size": 24} if env_id == CATCH else {}
        env = gym.make_vec(env_id, num_envs=num_envs, **kwargs)
        env.reset(seed=0)
        actions = np.random.default_rng(0).integers(0, env.single_action_space.n, (64, num_envs))

        def ours(steps: int) -> int:
            for t in range(steps):
                env.step(actions[t % 64])
            return steps * num_envs

        # the in-house vector env with the loop of its own speed case
        in_house = speed._vector_catch(num_envs, 24) if env_id == CATCH else speed._vector_pac_boy(num_envs)
        return ours, in_house(quick)[0]

    return build


def _step_loop(env: Any, games: int) -> Timed:
    """``step_and_maybe_reset`` with random actions drawn up front (64 steps' worth, reused)."""
    import torch

    generator = torch.Generator().manual_seed(0)
    draws = {}
    for group in env.group_map:
        spec = env.full_action_spec[group, "action"]
        draws[group] = torch.randint(0, int(spec.space.n), (64, *spec.shape), generator=generator)
    state = {"td": env.reset()}

    def run(steps: int) -> int:
        td = state["td"]
        for t in range(steps):
            for group, actions in draws.items():
                td.set((group, "action"), actions[t % 64])
            _, td = env.step_and_maybe_reset(td)
        state["td"] = td
        return steps * games

    return run


def _torchrl_vector(game: str, num_envs: int) -> Callable[[bool], tuple[Timed, Timed]]:
    def build(quick: bool) -> tuple[Timed, Timed]:
        from soc_envs import catch_v0, pac_boy_v0
        from soc_envs.integrations.torchrl import make_torchrl_env
        from soc_envs.integrations.torchrl_vector import CatchTorchRLVectorEnv, PacBoyTorchRLVectorEnv

        if game == "catch":
            ours = CatchTorchRLVectorEnv(num_envs, seed=0, size=24)
            reference = make_torchrl_env(catch_v0.parallel_env(size=24), seed=0)
        else:
            ours = PacBoyTorchRLVectorEnv(num_envs, seed=0)
            reference = make_torchrl_env(pac_boy_v0.parallel_env(obs_type="one_hot"), seed=0)
        return _step_loop(ours, num_envs), _step_loop(reference, 1)

    return build


def cases() -> list[Case]:
    """The cases of this module, in table order."""
    from baselines.bench.speed import Case

    out = [Case("make_vec_catch24 B=1024", "in-house CatchVectorEnv, same B", _make_vec(CATCH, 1024), ((50, 5),) * 2)]
    for b in (64, 256, 1024):
        name, reference = f"make_vec_pac_boy B={b}", "in-house PacBoyVectorEnv, same B"
        out.append(Case(name, reference, _make_vec(PAC_BOY, b), ((20, 3),) * 2))
    wrapper = "TorchRL PettingZooWrapper (make_torchrl_env), one game"
    for b in (64, 1024):
        out.append(Case(f"torchrl_vector_catch24 B={b}", wrapper, _torchrl_vector("catch", b), ((20, 3), (100, 10))))
    for b in (64, 256):
        out.append(Case(f"torchrl_vector_pac_boy B={b}", wrapper, _torchrl_vector("pac_boy", b), ((10, 2), (20, 2))))
    return out

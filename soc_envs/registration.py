"""Registers every env: PettingZoo ids ``soc/<name>-v0``, Gymnasium ids ``soc_envs/Catch-v0``, ``soc_envs/PacBoy-v0``.

PettingZoo and Gymnasium have no plugin discovery, so this runs when ``soc_envs`` is
imported. PettingZoo releases before 1.27 have no registry: then only Gymnasium's is used.
The Gymnasium ids carry a ``vector_entry_point`` too, so ``gymnasium.make_vec(id,
num_envs=B)`` returns the batched view of :mod:`soc_envs.envs.flat_vector` (B games in
one call) instead of a ``SyncVectorEnv`` of B single views; ``vectorization_mode="sync"``
still gives the latter.
"""

from __future__ import annotations

import gymnasium

PETTINGZOO_IDS = {
    "soc/catch-v0": "soc_envs.catch_v0",
    "soc/pac-boy-v0": "soc_envs.pac_boy_v0",
    "soc/fruit-collection-v0": "soc_envs.fruit_collection_v0",
    "soc/falling-fruit-v0": "soc_envs.falling_fruit_v0",
}
GYMNASIUM_IDS = {
    "soc_envs/Catch-v0": "soc_envs.envs.flat:CatchFlatEnv",
    "soc_envs/PacBoy-v0": "soc_envs.envs.flat:PacBoyFlatEnv",
}
VECTOR_ENTRY_POINTS = {
    "soc_envs/Catch-v0": "soc_envs.envs.flat_vector:CatchFlatVectorEnv",
    "soc_envs/PacBoy-v0": "soc_envs.envs.flat_vector:PacBoyFlatVectorEnv",
}


def register_all() -> None:
    """Register every env of the suite (idempotent)."""
    for env_id, entry_point in GYMNASIUM_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, vector_entry_point=VECTOR_ENTRY_POINTS[env_id])
    try:
        from pettingzoo import aec_registry, parallel_registry, register
    except ImportError:  # PettingZoo < 1.27
        return
    for env_id, module in PETTINGZOO_IDS.items():
        kinds = (("parallel", parallel_registry, "parallel_env"), ("aec", aec_registry, "env"))
        for env_type, registry, function in kinds:
            if env_id not in registry:
                register(env_type, env_id, entry_point=f"{module}:{function}")

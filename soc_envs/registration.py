"""Registers every env: PettingZoo ids ``soc/<name>-v0``, Gymnasium ids ``soc_envs/Catch-v0``, ``soc_envs/PacBoy-v0``.

PettingZoo and Gymnasium have no plugin discovery, so this runs when ``soc_envs`` is
imported. PettingZoo releases before 1.27 have no registry: then only Gymnasium's is used.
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


def register_all() -> None:
    """Register every env of the suite (idempotent)."""
    for env_id, entry_point in GYMNASIUM_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)
    try:
        from pettingzoo import aec_registry, parallel_registry, register
    except ImportError:  # PettingZoo < 1.27
        return
    for env_id, module in PETTINGZOO_IDS.items():
        kinds = (("parallel", parallel_registry, "parallel_env"), ("aec", aec_registry, "env"))
        for env_type, registry, function in kinds:
            if env_id not in registry:
                register(env_type, env_id, entry_point=f"{module}:{function}")

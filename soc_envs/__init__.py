"""soc-envs: the environments of *Separation of Concerns in Reinforcement Learning*.

Catch and Pac-Boy as PettingZoo parallel envs whose agents have the paper's local
observations and rewards (:mod:`soc_envs.catch_v0`, :mod:`soc_envs.pac_boy_v0`), flat
single-agent Gymnasium views (``soc_envs/Catch-v0``, ``soc_envs/PacBoy-v0``), and the
aggregators that turn the agents' outputs into the flat action
(:mod:`soc_envs.aggregators`). The paper's small examples, fruit collection and falling
fruit (:mod:`soc_envs.fruit_collection_v0`, :mod:`soc_envs.falling_fruit_v0`), and the
dependency graph of every decomposition (:mod:`soc_envs.dependency`) come with them.
The game logic lives once, batched, in :mod:`soc_envs.core` (numpy only); vector envs
that step B games in one call are in :mod:`soc_envs.vector`, random and scripted
policies in :mod:`soc_envs.policies`, adapters for SB3, RLlib and TorchRL in
:mod:`soc_envs.integrations` (imported only on demand). Importing the package registers
every env; it never imports torch, numba or the learners of ``baselines``.
"""

from __future__ import annotations

from soc_envs import aggregators, catch_v0, falling_fruit_v0, fruit_collection_v0, pac_boy_v0
from soc_envs.registration import register_all

__version__ = "0.1.0"
__all__ = ["aggregators", "catch_v0", "falling_fruit_v0", "fruit_collection_v0", "pac_boy_v0", "__version__"]

register_all()

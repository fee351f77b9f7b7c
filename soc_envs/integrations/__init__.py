"""Adapters for third-party learning libraries (each imported only on demand).

Nothing here is imported by ``import soc_envs``; each module imports its library at the
top, so import the module only where the library is installed:

- :mod:`soc_envs.integrations.wrappers` (numpy + PettingZoo only): small parallel-env
  wrappers that make our strict envs fit libraries that send an action for every
  possible agent or expect the same info keys at every step.
- :mod:`soc_envs.integrations.one_space` (numpy + PettingZoo only): every agent in one
  observation space and one action space (flattened, zero-padded, with a group one-hot;
  an action mask for unequal ``Discrete`` spaces), for PufferLib, SuperSuit and
  parameter sharing.
- :mod:`soc_envs.integrations.multi_agent` (numpy + PettingZoo only): RLlib's
  ``MultiAgentEnv`` contract implemented without RLlib (tested in the main suite).
- :mod:`soc_envs.integrations.torchrl` (``pip install "soc-envs[torchrl]"``): TorchRL's
  ``PettingZooWrapper`` set up for a varying agent set.
- :mod:`soc_envs.integrations.torchrl_vector` (``pip install "soc-envs[torchrl]"``): B Catch
  or Pac-Boy games as one batched TorchRL ``EnvBase`` (``batch_size=[B]``), the wrapper's
  groups and keys, stepped by the vector cores.
- :mod:`soc_envs.integrations.rllib` (``pip install "ray[rllib]"``): that adapter on
  RLlib's ``MultiAgentEnv`` base class, plus an env creator and a policy mapping.
- :mod:`soc_envs.integrations.sb3_shared` (``pip install "soc-envs[learners]"``): one
  SB3 policy shared by every agent, as an SB3 ``VecEnv`` with one slot per agent, over
  the one-space view.
- :mod:`soc_envs.integrations.pufferlib` (``pip install --no-deps "pufferlib-core==3.0.23"
  "psutil>=5.9"`` beside torch: its torch pin would replace ours): our envs as PufferLib
  envs and ``pufferlib.vector`` envs, over the one-space view.
- :mod:`soc_envs.integrations.sb3_vec` (``pip install "soc-envs[learners]"``): the flat
  Catch and Pac-Boy views as one SB3 ``VecEnv`` of B games stepped in one call.

The guides are in ``docs/integrations/``.
"""

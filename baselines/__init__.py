"""The paper's learners and the benchmark that runs them, by role (folders in the spirit of SB3's package).

- :mod:`baselines.common`: what every learner shares: the learner contract and the epoch
  protocol (``learner``), evaluation phases (``evaluation``), seeding (``seeding``),
  checkpoint I/O (``checkpoint``, ``atomic``), exploration schedules (``exploration``),
  which SoC agents learn when (``training_schedule``) and argument checks (``checks``).
- :mod:`baselines.tabular`: the one driver of every batched table learner (``driver``),
  SoC tabular Q on Pac-Boy (``soc_pac_boy`` and its numba kernels) and the paper's small
  examples (``small_examples``).
- :mod:`baselines.linear`: linear Q-learning on Pac-Boy (``pac_boy``) and Catch (``catch``).
- :mod:`baselines.dqn`: our DQN: the agent and replay (``agent``), the paper's networks
  (``networks``), the SoC and flat Catch learners (``catch``), the paper's
  hyper-parameter table (``paper_table``).
- :mod:`baselines.sb3`: the SB3 baselines DQN-clipped and DQN-scaled (Pop-Art) with the
  paper's networks as features extractors.
- :mod:`baselines.bench`: ``soc-bench``: experiments as data, the runner, results, reports.

Learners are found by name through :mod:`baselines.bench.registry`.
"""

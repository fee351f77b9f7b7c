"""The paper's DQN hyper-parameters (appendix), written once: the Catch and the Pac-Boy column.

Plain frozen data, read by :class:`baselines.dqn.agent.DQNConfig` (our DQN; its defaults are
:data:`CATCH`) and by :func:`baselines.sb3.dqn.paper_config` (the SB3 baselines, both envs).
Each field's docstring gives the paper's value and, where the paper is silent or ambiguous,
our decision, marked **decided**. The networks' sizes are here too (:data:`CONV_FILTERS`, ...);
:mod:`baselines.dqn.networks` builds them.

Counts (``buffer_size``, ``train_freq``, ``target_update``, ``epsilon_anneal_steps``,
``learning_starts``) are in the agent's own transitions: env steps for a flat agent.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PaperDQNSettings:
    """One column of the paper's DQN table (plus our decisions where it is silent)."""

    train_steps_per_epoch: int
    """Training actions per epoch (paper: Catch 1000, Pac-Boy 20000)."""
    eval_steps_per_epoch: int
    """Evaluation steps per epoch (paper: Catch 1000, Pac-Boy 10000)."""
    buffer_size: int
    """Replay memory in transitions (paper: Catch 10000, Pac-Boy 100000)."""
    batch_size: int
    """Minibatch size (paper: 32 for both)."""
    train_freq: int
    """One gradient step every ``train_freq`` transitions (paper's learning frequency: Catch 4, Pac-Boy 1)."""
    target_update: int
    """Target network copy every ``target_update`` transitions (paper: Catch 100, Pac-Boy 1000;
    **decided**: counted in transitions, like SB3's ``target_update_interval``, not in updates)."""
    gamma: float
    """Discount of the flat agent (paper: Catch 0.99, Pac-Boy DQN 0.9)."""
    learning_rate: float
    """RMSprop step size (paper: Catch 0.001, Pac-Boy 0.00025)."""
    momentum: float
    """torch RMSprop's heavy-ball ``momentum``: 0, none (**decided**, the ``rmsprop`` reading of
    :data:`OPTIMIZER_READINGS`). The table's "momentum 0.95" names RMSprop's decay
    (:attr:`rms_alpha`, Keras' ``rho``), as in the authors' group's code (Maluuba/hra) and
    DeepMind's DQN; the measurement behind it is in ``docs/protocol.md``, section 3."""
    rms_alpha: float
    """RMSprop decay of the mean squared gradient: the table's "momentum 0.95" (Keras' ``rho``)."""
    rms_eps: float
    """RMSprop term added to the root mean square (not in the paper's table; **decided**: 1e-7,
    Keras 1.2's ``epsilon`` in the authors' group's code; torch adds it outside the square root, as
    Keras does)."""
    epsilon_initial: float
    """Training epsilon at the first transition (paper: 1 for both)."""
    epsilon_final: float
    """Training epsilon after the linear anneal (paper: Catch 0.01, Pac-Boy 0.1)."""
    epsilon_anneal_steps: int
    """Transitions of the linear anneal, counted from 0 (paper: Catch 10000, Pac-Boy 100000)."""
    learning_starts: int
    """No gradient step (SB3: uniformly random actions too) before this many transitions (the
    paper is silent; **decided**: a tenth of the replay memory, Catch 1000, Pac-Boy 10000, as
    DQN's 50k start was a twentieth of its 1M)."""
    popart_beta: float | None
    """Step size of the Pop-Art moment EMAs of DQN-scaled (paper: Pac-Boy 0.00025; Catch has no
    DQN-scaled, None)."""


CATCH = PaperDQNSettings(
    train_steps_per_epoch=1_000,
    eval_steps_per_epoch=1_000,
    buffer_size=10_000,
    batch_size=32,
    train_freq=4,
    target_update=100,
    gamma=0.99,
    learning_rate=1e-3,
    momentum=0.0,
    rms_alpha=0.95,
    rms_eps=1e-7,
    epsilon_initial=1.0,
    epsilon_final=0.01,
    epsilon_anneal_steps=10_000,
    learning_starts=1_000,
    popart_beta=None,
)
"""The paper's Catch column: the SoC agents (high and low) and the flat DQN, every size."""

PAC_BOY = PaperDQNSettings(
    train_steps_per_epoch=20_000,
    eval_steps_per_epoch=10_000,
    buffer_size=100_000,
    batch_size=32,
    train_freq=1,
    target_update=1_000,
    gamma=0.9,
    learning_rate=0.00025,
    momentum=0.0,
    rms_alpha=0.95,
    rms_eps=1e-7,
    epsilon_initial=1.0,
    epsilon_final=0.1,
    epsilon_anneal_steps=100_000,
    learning_starts=10_000,
    popart_beta=0.00025,
)
"""The paper's Pac-Boy DQN column (DQN-clipped and DQN-scaled)."""

BY_ENV: dict[str, PaperDQNSettings] = {"catch": CATCH, "pac_boy": PAC_BOY}
"""The columns by env name, as :func:`baselines.sb3.dqn.paper_config` names them."""

OPTIMIZER_READINGS: dict[str, dict[str, float]] = {
    "heavy_ball": {"momentum": 0.95, "rms_alpha": 0.95, "rms_eps": 0.01},
    "rmsprop": {"momentum": 0.0, "rms_alpha": 0.95, "rms_eps": 1e-7},
}
"""The two readings of the table's "momentum 0.95", as RMSprop fields (``torch.optim.RMSprop``
adds ``eps`` outside the square root, as Keras does):

- ``heavy_ball``: torch's heavy-ball ``momentum=0.95`` on RMSprop with decay 0.95 and DQN's
  0.01 (the reading of sessions 1-6);
- ``rmsprop``: no heavy-ball momentum, decay (Keras' ``rho``) 0.95, ``eps=1e-7``: the optimizer
  of the authors' group's public code of that year (Maluuba/hra: ``RMSprop(rho=.95,
  epsilon=1e-7)``): the default (:data:`CATCH`, :data:`PAC_BOY`) since session 7.

``catch24_optimizer`` (:mod:`baselines.bench.experiments`) runs both side by side."""

# --- networks (paper's appendix): (filter side, stride) of conv1 and conv2 ---
CONV_FILTERS = (16, 32)
"""Filters of the two conv layers (paper: 16 and 32, every env)."""
DENSE_UNITS = 256
"""Width of the dense layer after the convs (paper: 256)."""
CATCH_CONV_SMALL = ((5, 2), (5, 2))
"""Catch 24 and 48: conv1 5x5 / 2, conv2 5x5 / 2 (paper; **decided**: every size below 64)."""
CATCH_CONV_LARGE = ((8, 4), (4, 2))
"""Catch 84: conv1 8x8 / 4, conv2 4x4 / 2 (paper; **decided**: every size from 64 up)."""
PAC_BOY_CONV = ((3, 1), (3, 1))
"""Pac-Boy (11 x 11): conv1 3x3 / 1, conv2 3x3 / 1 (paper)."""
LOW_AGENT_HIDDEN = 128
"""Catch low-level agent: two dense layers of this width on the bounding box (paper: 128)."""

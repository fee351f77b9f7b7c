"""Exploration schedules (pure functions of the step count, so they need no saved state)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LinearSchedule:
    """Epsilon from ``initial`` to ``final`` linearly over ``anneal_steps`` steps, then constant.

    The paper's settings: Catch DQN 1 -> 0.01 over 10k; Pac-Boy DQN 1 -> 0.1 over 100k;
    Pac-Boy SoC 0.1 constant; Pac-Boy linear 1 -> 0 over 150k.
    """

    initial: float
    final: float
    anneal_steps: int

    def __post_init__(self) -> None:
        if not (0.0 <= self.initial <= 1.0 and 0.0 <= self.final <= 1.0):
            raise ValueError(f"epsilon values must be in [0, 1], got {self.initial}, {self.final}")
        if self.anneal_steps < 0:
            raise ValueError(f"anneal_steps must be >= 0, got {self.anneal_steps}")

    def __call__(self, step: int) -> float:
        """Epsilon after ``step`` training steps."""
        if self.anneal_steps == 0 or step >= self.anneal_steps:
            return self.final
        return self.initial + (self.final - self.initial) * step / self.anneal_steps

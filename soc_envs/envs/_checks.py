"""Validation of actions and env arguments at the adapter boundary: clear errors before any state changes."""

from __future__ import annotations

import numbers

import numpy as np
from gymnasium import spaces

from soc_envs.aggregators import ActionProduct, Aggregator


def check_seed(seed: object) -> int | None:
    """Return ``seed`` as int or None; TypeError for a non-int, ValueError for a negative one."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral):
        raise TypeError(f"seed must be an int or None, got {type(seed).__name__} {seed!r}")
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    return int(seed)


def check_render_mode(render_mode: object, modes: list[str]) -> str | None:
    """Return ``render_mode`` if None or one of ``modes``; TypeError / ValueError otherwise."""
    if render_mode is None:
        return None
    if not isinstance(render_mode, str):
        raise TypeError(f"render_mode must be a str or None, got {type(render_mode).__name__} {render_mode!r}")
    if render_mode not in modes:
        raise ValueError(f"render_mode must be None or one of {modes}, got {render_mode!r}")
    return render_mode


def check_product_aggregator(aggregator: object, table: np.ndarray, who: str) -> ActionProduct:
    """Return ``aggregator`` if it is an :class:`ActionProduct` of ``table``'s shape; None: the product over ``table``.

    For envs whose agents each choose a partial action (falling fruit, fruit collection's axes).

    Args:
        aggregator: the env's ``aggregator`` argument; a name never fits (no name gives a product of that shape).
        table: int64[A_0, A_1]: the flat action of each pair of partial actions, the default
            product's table; its shape is the shape required.
        who: what needs the product, as the ValueError names it (e.g. ``"falling fruit"``).

    Raises:
        TypeError: ``aggregator`` is neither None, a name nor an Aggregator.
        ValueError: it is a name, or an aggregator other than a product of that shape.
    """
    if aggregator is None:
        return ActionProduct(table.shape, table)
    if not isinstance(aggregator, (str, Aggregator)):
        raise TypeError(f"aggregator must be a name or an Aggregator, got {type(aggregator).__name__}")
    if not isinstance(aggregator, ActionProduct) or aggregator.shape != table.shape:
        raise ValueError(f"{who} needs an ActionProduct of shape {table.shape}, got {aggregator!r}")
    return aggregator


def check_action(who: str, space: spaces.Space, action: object) -> np.ndarray | int:
    """Return ``action`` in canonical form (int for Discrete, float32 array for Box).

    Raises:
        TypeError: the action has the wrong type (e.g. a float for a Discrete space).
        ValueError: the action has the right type but lies outside ``space``.
    """
    if isinstance(space, spaces.Discrete):
        value = action
        if isinstance(value, np.ndarray):
            if value.shape not in ((), (1,)):
                raise ValueError(f"action for {who} must be a single int, got an array of shape {value.shape}")
            value = value.reshape(()).item()
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
            raise TypeError(f"action for {who} must be an int in {space}, got {type(action).__name__} {action!r}")
        value = int(value)
        if not space.start <= value < space.start + space.n:
            raise ValueError(f"action {value} for {who} is outside its action space {space}")
        return value
    if isinstance(space, spaces.Box):
        try:
            value = np.asarray(action)
        except Exception as exc:  # pragma: no cover - numpy raises many kinds
            raise TypeError(f"action for {who} must be an array of {space.shape}, got {type(action).__name__}") from exc
        if value.dtype == object or not (np.issubdtype(value.dtype, np.number) or value.dtype == np.bool_):
            raise TypeError(f"action for {who} must be numeric, got dtype {value.dtype}")
        if value.shape != space.shape:
            raise ValueError(f"action for {who} must have shape {space.shape}, got {value.shape}")
        value = value.astype(space.dtype)
        if not np.all(np.isfinite(value)):
            raise ValueError(f"action for {who} contains NaN or infinite values: {value}")
        if not space.contains(value):
            raise ValueError(f"action for {who} is outside its action space {space}: {value}")
        return value
    raise TypeError(f"unsupported action space {space!r} for {who}")  # pragma: no cover


def check_joint_action(
    actions: object, live: list[str], possible: list[str], space_of: object
) -> dict[str, np.ndarray | int]:
    """Validate a parallel ``step`` dict: every live agent present, nobody else, each in its space.

    Args:
        actions: what the user passed to ``step``.
        live: the agents alive now (``env.agents``).
        possible: ``env.possible_agents``.
        space_of: ``env.action_space``.
    """
    if not isinstance(actions, dict):
        raise TypeError(f"step() takes a dict of actions keyed by agent, got {type(actions).__name__}")
    live_set = set(live)
    for agent in actions:
        if agent not in live_set:
            if agent in possible:
                raise ValueError(f"agent {agent!r} is not alive in this episode (its part ended); remove its action")
            raise ValueError(f"unknown agent {agent!r}; possible agents start with {possible[:3]}")
    missing = [a for a in live if a not in actions]
    if missing:
        raise ValueError(f"missing actions for live agents {missing[:5]}{' ...' if len(missing) > 5 else ''}")
    return {agent: check_action(agent, space_of(agent), actions[agent]) for agent in live}

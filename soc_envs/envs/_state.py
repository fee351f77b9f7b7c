"""What every env's ``state_dict`` / ``load_state_dict`` shares: plain-data pieces, checked before use.

An env state is a dict of plain data (numpy arrays, Python scalars, str, lists, dicts and
generator states, which are dicts of ints), so that it can go into a checkpoint that runs
no code when read (:mod:`baselines.common.checkpoint`). Loading builds every piece afresh
from the state first (each builder raises ``ValueError`` on a piece that does not fit) and
only then changes the env, so a rejected state leaves the env as it was.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from soc_envs.core.rng import BatchUniforms


def identity(name: str, config: Any, aggregator: Any = None, **extra: Any) -> dict[str, Any]:
    """What an env's state must match to be loaded: its name, config fields, aggregator settings and ``extra``."""
    settings = None if aggregator is None else aggregator_identity(aggregator)
    return {"env": name, "config": dataclasses.asdict(config), "aggregator": settings, **extra}


def aggregator_identity(aggregator: Any) -> dict[str, Any]:
    """An aggregator's settings: its repr, and its table if it has one (an ActionProduct's repr omits it)."""
    table = getattr(aggregator, "table", None)
    return {"repr": repr(aggregator), "table": None if table is None else np.asarray(table).tolist()}


def uniforms_state(uniforms: BatchUniforms | None) -> dict | None:
    """:meth:`BatchUniforms.state_dict`, or None."""
    return None if uniforms is None else uniforms.state_dict()


def check_state(state: object, expected: dict[str, Any], keys: tuple[str, ...]) -> None:
    """ValueError unless ``state`` is a dict with ``keys`` whose ``"identity"`` equals ``expected``."""
    if not isinstance(state, Mapping) or "identity" not in state:
        raise ValueError(f"not an env state: expected the dict of state_dict(), got {type(state).__name__}")
    found = state["identity"]
    if found != expected:
        raise ValueError(f"the state is of another env or config ({_difference(found, expected)}); nothing was loaded")
    missing = [k for k in keys if k not in state]
    if missing:
        raise ValueError(f"not a complete env state: it lacks {missing}")


def _difference(found: object, expected: dict[str, Any]) -> str:
    """The first few settings where ``found`` differs from ``expected``, as ``name: found vs this env's``."""
    if not isinstance(found, Mapping):
        return f"identity {found!r:.60}"
    config = found.get("config")
    flat_found = {**found, **(config if isinstance(config, Mapping) else {})}
    flat_expected = {**expected, **expected["config"]}
    names = [k for k in flat_expected if k != "config" and flat_found.get(k, "<missing>") != flat_expected[k]]
    parts = [f"{k}: {flat_found.get(k, '<missing>')!r} vs this env's {flat_expected[k]!r}" for k in names[:3]]
    return "; ".join(parts) or "its settings differ"


def generator_state(generator: np.random.Generator | None) -> dict | None:
    """The bit generator's state (a dict of ints and str), or None."""
    return None if generator is None else generator.bit_generator.state


def generator_from_state(state: dict | None) -> np.random.Generator | None:
    """A new PCG64 generator in ``state`` (None for None); ValueError for a state of another kind."""
    if state is None:
        return None
    generator = np.random.Generator(np.random.PCG64(0))
    try:
        generator.bit_generator.state = state
    except (TypeError, KeyError) as error:
        raise ValueError(f"not a PCG64 generator state: {error}") from None
    return generator


def adopt_generator(current: np.random.Generator | None, fresh: np.random.Generator | None) -> Any:
    """``current`` set to ``fresh``'s state (the same object stays), or ``fresh`` where there is no ``current``."""
    if current is None or fresh is None:
        return fresh
    current.bit_generator.state = fresh.bit_generator.state
    return current


def uniforms_from_state(state: dict | None) -> BatchUniforms | None:
    """A new :class:`BatchUniforms` in ``state`` (None for None); ValueError if it does not fit."""
    if state is None:
        return None
    try:
        generators = [generator_from_state(s) for s in state["generators"]]
        uniforms = BatchUniforms(generators, block=int(state["block"]))
        uniforms.load_state_dict(state)
    except (KeyError, TypeError) as error:
        raise ValueError(f"not a BatchUniforms state: {type(error).__name__}: {error}") from None
    return uniforms


def adopt_uniforms(current: BatchUniforms | None, fresh: BatchUniforms | None) -> BatchUniforms | None:
    """``current`` restored in place to ``fresh``'s state where both fit, else ``fresh``.

    In place, the generator objects stay the same, so whatever else holds them (an env's
    ``np_random``) follows.
    """
    if current is None or fresh is None or (current.batch_size, current.block) != (fresh.batch_size, fresh.block):
        return fresh
    current.load_state_dict(fresh.state_dict())
    return current


def scratch_uniforms() -> BatchUniforms:
    """Uniforms of one throwaway generator: to reset a core into a template of its state's shapes."""
    return BatchUniforms([np.random.Generator(np.random.PCG64(0))])


def check_agent_list(value: object, known: Any, what: str) -> list[str]:
    """``value`` as a list of agent names, each in ``known``; ValueError otherwise."""
    if not isinstance(value, list) or not all(isinstance(a, str) for a in value):
        raise ValueError(f"{what} must be a list of agent names, got {value!r:.80}")
    unknown = [a for a in value if a not in known]
    if unknown:
        raise ValueError(f"{what} {unknown[:3]} are not agents of this env")
    return list(value)


def arrays_of(state: Any) -> dict[str, Any]:
    """The fields of a core state dataclass as copies (a nested dataclass as a nested dict)."""
    out: dict[str, Any] = {}
    for field in dataclasses.fields(state):
        value = getattr(state, field.name)
        out[field.name] = arrays_of(value) if dataclasses.is_dataclass(value) else np.array(value, copy=True)
    return out


def arrays_into(template: Any, data: object) -> Any:
    """A new state of ``template``'s class holding ``data`` (what :func:`arrays_of` gave).

    Raises ValueError unless ``data`` has exactly ``template``'s fields, each of its shape and dtype.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"core state must be a dict, got {type(data).__name__}")
    names = [f.name for f in dataclasses.fields(template)]
    if sorted(data) != sorted(names):
        raise ValueError(f"core state has fields {sorted(data)}, expected {sorted(names)}")
    values = {}
    for name in names:
        reference, value = getattr(template, name), data[name]
        if dataclasses.is_dataclass(reference):
            values[name] = arrays_into(reference, value)
            continue
        array = np.asarray(value)
        if array.shape != reference.shape or array.dtype != reference.dtype:
            raise ValueError(
                f"core state field {name!r} is {array.dtype}{list(array.shape)}, "
                f"expected {reference.dtype}{list(reference.shape)}"
            )
        values[name] = array.copy()
    return type(template)(**values)


def space_rngs(space_by_key: Mapping[str, spaces.Space]) -> dict[str, dict]:
    """The states of the spaces' own generators (what ``space.sample()`` draws), for those that have one."""
    # a space creates its generator only when first sampled or seeded: _np_random is None until then
    generators = {key: space._np_random for key, space in space_by_key.items()}  # noqa: SLF001
    return {key: generator_state(g) for key, g in generators.items() if g is not None}


def space_rngs_from_state(state: object, keys: Any) -> dict[str, np.random.Generator]:
    """New generators for the space states of :func:`space_rngs`; ValueError for an unknown key."""
    if not isinstance(state, Mapping):
        raise ValueError(f"space generators must be a dict, got {type(state).__name__}")
    unknown = [k for k in state if k not in keys]
    if unknown:
        raise ValueError(f"space generators for unknown keys {unknown[:3]}")
    return {key: generator_from_state(s) for key, s in state.items()}


def load_space_rngs(space_by_key: Mapping[str, spaces.Space], generators: Mapping[str, np.random.Generator]) -> None:
    """Give each space its generator of ``generators`` (in place where it has one); the others none."""
    for key, space in space_by_key.items():
        space._np_random = adopt_generator(space._np_random, generators.get(key))  # noqa: SLF001

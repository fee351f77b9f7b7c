"""Type and range checks shared by the config dataclasses (``TypeError`` / ``ValueError``).

``check_int`` and ``check_float`` return the value as a plain Python ``int`` / ``float``:
a numpy scalar that passes comes back as the Python number, so whatever stores the
result never has to sniff types. :func:`store` checks a field of a frozen dataclass and
keeps the plain value, from its ``__post_init__``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable


def check_int(name: str, value: object, minimum: int | None = None) -> int:
    """Return ``value`` as int; TypeError if it is not an integer, ValueError if below ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an int, got {type(value).__name__} {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def check_float(
    name: str,
    value: object,
    minimum: float | None = None,
    maximum: float | None = None,
    *,
    open_minimum: bool = False,
) -> float:
    """Return ``value`` as a finite float; TypeError if not a real number, ValueError if NaN, infinite or out of range.

    No parameter of the suite or of its learners has a meaning at infinity (a reward, a
    probability, a discount, a learning rate), so infinity is refused even where no
    bound is given.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    value = float(value)
    if math.isnan(value):
        raise ValueError(f"{name} must not be NaN")
    if math.isinf(value):
        raise ValueError(f"{name} must be finite, got {value}")
    if minimum is not None and (value < minimum or (open_minimum and value == minimum)):
        bound = ">" if open_minimum else ">="
        raise ValueError(f"{name} must be {bound} {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {value}")
    return value


def check_choice(name: str, value: object, choices: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``choices``; TypeError / ValueError otherwise."""
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a str, got {type(value).__name__} {value!r}")
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")
    return value


def store(config: object, name: str, check: Callable[..., object], *, optional: bool = False, **bounds: object) -> None:
    """Check field ``name`` of the frozen dataclass ``config`` and store what ``check`` returns.

    Args:
        config: the dataclass, from its ``__post_init__`` (frozen: written with ``object.__setattr__``).
        name: the field; also the name the error messages give.
        check: :func:`check_int`, :func:`check_float` or :func:`check_choice`.
        optional: None is a valid value and is kept as None.
        **bounds: passed to ``check`` (``minimum=``, ``maximum=``, ...).
    """
    value = getattr(config, name)
    if optional and value is None:
        return
    object.__setattr__(config, name, check(name, value, **bounds))

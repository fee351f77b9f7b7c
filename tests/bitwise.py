"""``assert_same``: two results equal bit for bit, through nested dicts and tuples (the backend tests)."""

from __future__ import annotations

import numpy as np


def assert_same(got, expected, where: str = "") -> None:
    """Same keys, lengths, types, dtypes, shapes and bytes (so signed zeros and NaN payloads too)."""
    if isinstance(expected, dict):
        assert got.keys() == expected.keys(), where
        for key in expected:
            assert_same(got[key], expected[key], f"{where}/{key}")
    elif isinstance(expected, tuple):
        assert type(got) is tuple and len(got) == len(expected), where
        for i, (g, e) in enumerate(zip(got, expected, strict=True)):
            assert_same(g, e, f"{where}[{i}]")
    else:
        assert type(got) is type(expected), f"{where}: {type(got).__name__} vs {type(expected).__name__}"
        got, expected = np.asarray(got), np.asarray(expected)
        assert got.dtype == expected.dtype and got.shape == expected.shape, where
        assert got.tobytes() == expected.tobytes(), f"{where}: {got!r} vs {expected!r}"

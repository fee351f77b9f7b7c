"""Atomic file writes: a reader, or a process killed at any moment, sees the old file or the new one."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any


@contextmanager
def atomic_writer(path: str | Path, mode: str = "wb", make_parents: bool = False, **open_kwargs: Any) -> Iterator[IO]:
    """Yield a handle on a temporary file beside ``path``; on success fsync it and ``os.replace`` ``path``.

    On any error the temporary file is removed and ``path`` is left as it was.

    Args:
        path: the file to replace.
        mode: ``"wb"`` or ``"w"`` (text; ``open_kwargs`` such as ``newline`` apply).
        make_parents: create missing parent folders first.
        **open_kwargs: passed to the file object (e.g. ``newline=""``).
    """
    path = Path(path)
    if make_parents:
        path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **open_kwargs) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise

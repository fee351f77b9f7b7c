"""The one checkpoint format of every learner: JSON plus ``.npy`` arrays in a zip, nothing executable.

A checkpoint is a zip file holding ``checkpoint.json`` (a header and the learner's state as
a JSON tree) and one ``arrays/N.npy`` member per array of that tree (``np.save`` format,
read back with ``allow_pickle=False``). Loading it parses JSON and numpy's array format and
calls no constructor named by the file, so resuming a results folder someone shared
cannot run their code (a pickle can: it calls whatever the file names). What the tree may
hold:

- ``None``, ``bool``, ``int`` (any size), ``float`` (NaN and infinities too), ``str``;
- ``list``, ``tuple`` and ``dict`` (any keys of these kinds), nested;
- numpy arrays of any non-object dtype and numpy scalars (restored with their dtype);
- ``np.random.Generator`` objects (restored from their bit generator's state; only
  numpy's own bit generators are accepted);
- torch tensors (stored as arrays, restored on the CPU with their dtype; torch is imported
  only when a checkpoint holds one).

Anything else (a learner's env, a buffer object) is the learner's to turn into such data
(its ``state_dict``); :func:`save_checkpoint` raises ``TypeError`` naming the path in the
tree of anything it cannot write. The file is written atomically (:func:`atomic_writer`).
A missing, truncated, corrupted or foreign file raises :class:`CheckpointError` (a
``ValueError``) with one line naming the file, what is wrong, and what to do.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from baselines.common.atomic import atomic_writer

FORMAT = "soc-envs-checkpoint"
VERSION = 1
_HEADER = "checkpoint.json"
_BIT_GENERATORS = {
    "PCG64": np.random.PCG64,
    "PCG64DXSM": np.random.PCG64DXSM,
    "MT19937": np.random.MT19937,
    "Philox": np.random.Philox,
    "SFC64": np.random.SFC64,
}


class CheckpointError(ValueError):
    """A checkpoint that cannot be loaded: missing, truncated, corrupted, or not the expected learner's."""


def save_checkpoint(path: str | Path, learner: str, state: Any) -> None:
    """Write ``state`` (see the module docs for what it may hold) as ``learner``'s checkpoint at ``path``.

    Raises:
        TypeError: ``state`` holds something the format cannot store (the message names where).
    """
    arrays: list[np.ndarray] = []
    tree = _encode(state, arrays, "state")
    header = {"format": FORMAT, "version": VERSION, "learner": str(learner), "state": tree}
    text = json.dumps(header, allow_nan=True, separators=(",", ":"))
    with atomic_writer(path, "wb", make_parents=True) as handle, zipfile.ZipFile(handle, "w", zipfile.ZIP_STORED) as zf:
        zf.writestr(_HEADER, text)
        for number, array in enumerate(arrays):
            with zf.open(f"arrays/{number}.npy", "w", force_zip64=True) as member:
                np.save(member, array, allow_pickle=False)


def load_checkpoint(path: str | Path, learner: str) -> Any:
    """The state that :func:`save_checkpoint` wrote for ``learner`` at ``path``.

    Raises:
        CheckpointError: the file is missing, not a checkpoint, truncated or corrupted, of
            another format version, or holds another learner's state.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        with zipfile.ZipFile(path) as zf:
            header = json.loads(zf.read(_HEADER))
            if not isinstance(header, dict) or header.get("format") != FORMAT:
                raise CheckpointError(f"{path}: not a soc-envs checkpoint (no {FORMAT} header)")
            if header.get("version") != VERSION:
                raise CheckpointError(
                    f"{path}: checkpoint format version {header.get('version')!r}, this soc-envs reads {VERSION}; "
                    "rerun with the soc-envs that wrote it, or delete it to restart the run"
                )
            if header.get("learner") != learner:
                raise CheckpointError(f"{path} holds a {header.get('learner')!r} checkpoint, not {learner!r}")
            return _decode(header["state"], zf)
    except CheckpointError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, KeyError, EOFError, OSError, ValueError, TypeError) as error:
        # BadZipFile: truncated or not a zip, or a member's CRC does not match (corrupted);
        # KeyError: a member the header names is missing; ValueError: bad JSON or .npy data
        raise CheckpointError(
            f"{path}: truncated or corrupted checkpoint ({type(error).__name__}: {error}); "
            "delete it to restart this run from its last good checkpoint or from scratch"
        ) from None


# -- the tree --------------------------------------------------------------------------------
def _encode(value: Any, arrays: list[np.ndarray], where: str) -> Any:
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, int) and not isinstance(value, bool):
        return int(value)
    if isinstance(value, float):
        return float(value)
    if isinstance(value, np.ndarray):
        return {"$array": _store(value, arrays, where)}
    if isinstance(value, np.generic):
        return {"$scalar": _store(np.asarray(value), arrays, where)}
    if isinstance(value, np.random.Generator):
        state = value.bit_generator.state
        if state.get("bit_generator") not in _BIT_GENERATORS:
            raise TypeError(f"{where}: cannot checkpoint a {state.get('bit_generator')!r} generator")
        return {"$generator": _encode(state, arrays, f"{where}.state")}
    if isinstance(value, list):
        return [_encode(v, arrays, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, tuple):
        return {"$tuple": [_encode(v, arrays, f"{where}[{i}]") for i, v in enumerate(value)]}
    if isinstance(value, dict):
        if all(isinstance(k, str) and not k.startswith("$") for k in value):
            return {k: _encode(v, arrays, f"{where}.{k}") for k, v in value.items()}
        return {
            "$dict": [
                [_encode(k, arrays, f"{where} key"), _encode(v, arrays, f"{where}[{k!r}]")] for k, v in value.items()
            ]
        }
    if type(value).__module__.startswith("torch") and type(value).__name__ in ("Tensor", "Parameter"):
        array = value.detach().cpu().numpy()
        return {"$tensor": _store(array, arrays, where)}
    raise TypeError(f"{where}: a checkpoint cannot hold a {type(value).__module__}.{type(value).__qualname__}")


def _store(array: np.ndarray, arrays: list[np.ndarray], where: str) -> int:
    if array.dtype.hasobject:
        raise TypeError(f"{where}: a checkpoint cannot hold an object array")
    arrays.append(array)
    return len(arrays) - 1


def _decode(tree: Any, zf: zipfile.ZipFile) -> Any:
    if isinstance(tree, list):
        return [_decode(v, zf) for v in tree]
    if not isinstance(tree, dict):
        return tree
    if len(tree) == 1:
        ((tag, body),) = tree.items()
        if tag == "$array":
            return _load_array(zf, body)
        if tag == "$scalar":
            return _load_array(zf, body)[()]
        if tag == "$tuple":
            return tuple(_decode(v, zf) for v in body)
        if tag == "$dict":
            return {_hashable(_decode(k, zf)): _decode(v, zf) for k, v in body}
        if tag == "$generator":
            state = _decode(body, zf)
            bit_generator = _BIT_GENERATORS.get(state.get("bit_generator") if isinstance(state, dict) else None)
            if bit_generator is None:
                raise ValueError(f"unknown bit generator in {state!r:.80}")
            generator = np.random.Generator(bit_generator())
            generator.bit_generator.state = state
            return generator
        if tag == "$tensor":
            import torch

            return torch.from_numpy(np.array(_load_array(zf, body)))  # a writable copy
    return {k: _decode(v, zf) for k, v in tree.items()}


def _hashable(key: Any) -> Any:
    return tuple(_hashable(k) for k in key) if isinstance(key, list) else key


def _load_array(zf: zipfile.ZipFile, number: Any) -> np.ndarray:
    if not isinstance(number, int) or isinstance(number, bool):
        raise ValueError(f"bad array reference {number!r}")
    data = zf.read(f"arrays/{number}.npy")  # checks the member's CRC
    return np.load(io.BytesIO(data), allow_pickle=False)

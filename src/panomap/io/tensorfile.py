"""Pickle-free files of nested state: every tensor and array in safetensors, the rest as JSON.

panomap's map files (checkpoints, scene models, priors) hold nested dicts of tensors, numpy
arrays, numbers and strings. Pickle (``torch.save``) would store them in one call but runs code
from the file when it is opened, so a shared map could take over the machine. Here the arrays go
into a safetensors file (a JSON header plus raw little-endian buffers: nothing to execute) and
the rest of the structure goes into that header's metadata as one JSON string, in which every
array is replaced by a reference such as ``{"__tensor__": "t3"}``. Loading rebuilds only dicts,
lists, tuples, numbers, strings, numpy arrays and torch tensors.

One file per object keeps the write atomic (one rename), and the bytes depend only on the
content, so two identical runs write identical files.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from panomap.errors import DataError
from panomap.io.atomic import atomic_write_bytes

META_KEY = "panomap"
_MARKERS = ("__tensor__", "__ndarray__", "__tuple__", "__items__")
# Old files written with torch.save are zip archives ("PK") or bare pickles (protocol byte 0x80).
_PICKLE_MAGIC = (b"PK\x03\x04", b"\x80")


class _Encoder:
    def __init__(self) -> None:
        self.arrays: dict[str, np.ndarray] = {}

    def _store(self, array: np.ndarray) -> str:
        name = f"t{len(self.arrays)}"
        # np.ascontiguousarray would turn a 0-d array (Adam's step count) into shape (1,).
        self.arrays[name] = array if array.flags.c_contiguous else array.copy(order="C")
        return name

    def encode(self, obj: Any) -> Any:
        if obj is None or isinstance(obj, (bool, int, float, str)):
            return obj
        if isinstance(obj, np.generic):  # numpy scalars from reductions: plain JSON numbers
            return obj.item()
        if isinstance(obj, torch.Tensor):
            return {"__tensor__": self._store(obj.detach().cpu().numpy())}
        if isinstance(obj, np.ndarray):
            if obj.dtype == object:
                raise TypeError("object arrays cannot be stored without pickle")
            return {"__ndarray__": self._store(obj)}
        if isinstance(obj, tuple):
            return {"__tuple__": [self.encode(v) for v in obj]}
        if isinstance(obj, list):
            return [self.encode(v) for v in obj]
        if isinstance(obj, dict):
            if all(isinstance(k, str) and k not in _MARKERS for k in obj):
                return {k: self.encode(v) for k, v in obj.items()}
            return {"__items__": [[self.encode(k), self.encode(v)] for k, v in obj.items()]}
        raise TypeError(f"cannot store a {type(obj).__name__} in a panomap file")


def dumps(tree: Any, kind: str) -> bytes:
    """The safetensors bytes of ``tree`` tagged with ``kind`` (e.g. 'panomap-checkpoint-2')."""
    from safetensors.numpy import save

    enc = _Encoder()
    skeleton = enc.encode(tree)
    meta = json.dumps({"kind": kind, "tree": skeleton}, sort_keys=True, separators=(",", ":"))
    return save(enc.arrays, metadata={META_KEY: meta})


def save(path: Path, tree: Any, kind: str) -> Path:
    """Write ``tree`` to ``path`` atomically (see :mod:`panomap.io.atomic`)."""
    return atomic_write_bytes(Path(path), dumps(tree, kind))


class _Bad(Exception):
    """The file's structure is not what panomap writes."""


def _decode(node: Any, arrays: dict[str, np.ndarray]) -> Any:
    if node is None or isinstance(node, (bool, int, float, str)):
        return node
    if isinstance(node, list):
        return [_decode(v, arrays) for v in node]
    if not isinstance(node, dict):
        raise _Bad
    marker = [k for k in _MARKERS if k in node]
    if not marker:
        return {k: _decode(v, arrays) for k, v in node.items()}
    key = marker[0]
    if len(node) != 1:
        raise _Bad
    value = node[key]
    if key in ("__tensor__", "__ndarray__"):
        if not isinstance(value, str) or value not in arrays:
            raise _Bad
        array = arrays[value]
        return torch.from_numpy(array.copy()) if key == "__tensor__" else array.copy()
    if not isinstance(value, list):
        raise _Bad
    if key == "__tuple__":
        return tuple(_decode(v, arrays) for v in value)
    out = {}
    for item in value:
        if not isinstance(item, list) or len(item) != 2:
            raise _Bad
        k = _decode(item[0], arrays)
        if not isinstance(k, (bool, int, float, str, type(None))):
            raise _Bad
        out[k] = _decode(item[1], arrays)
    return out


def is_legacy(path: Path) -> bool:
    """True for a file that starts like a pickle or a torch.save zip (the old format)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(9)
    except OSError:
        return False
    # A safetensors file starts with its header's length (8 bytes, little endian) and then the
    # JSON header's "{": a length whose low byte is 0x80 (1 file in 256) looks like a pickle's
    # protocol byte, so the "{" decides.
    if len(head) == 9 and head[8:9] == b"{":
        return False
    return any(head.startswith(m) for m in _PICKLE_MAGIC)


def load(path: Path, kind: str, legacy_hint: str = "") -> Any:
    """Read a file written by :func:`save` with the same ``kind``; anything else is one
    :class:`DataError` sentence naming the file. Nothing in the file is ever executed."""
    from safetensors import safe_open

    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no such file.")
    if is_legacy(path):
        raise DataError(f"{path}: is in the old pickle-based format, which is no longer opened "
                        f"because loading it could run code; {legacy_hint or 'convert it once'}.")
    try:
        with safe_open(str(path), framework="numpy") as fh:
            meta = (fh.metadata() or {}).get(META_KEY)
            arrays = {k: fh.get_tensor(k) for k in fh.keys()}  # noqa: SIM118 (not a dict)
        doc = json.loads(meta) if meta is not None else None
    except Exception as err:  # safetensors, json and the OS raise many types for a bad file
        raise DataError(f"{path}: cannot be read as a panomap file "
                        f"({err.__class__.__name__}).") from None
    if not isinstance(doc, dict) or doc.get("kind") != kind or "tree" not in doc:
        found = doc.get("kind") if isinstance(doc, dict) else None
        what = f"a '{found}' file" if isinstance(found, str) else "not a panomap file"
        raise DataError(f"{path}: is {what}, not a '{kind}' file.")
    try:
        return _decode(doc["tree"], arrays)
    except (_Bad, RecursionError):
        raise DataError(f"{path}: is a damaged panomap file (its structure is not one panomap "
                        "writes).") from None

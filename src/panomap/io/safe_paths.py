"""Paths that come from files (a run folder's JSON, a ground-truth list) stay inside their folder.

A name such as ``../../home/x/.bashrc``, an absolute path or a link pointing out of the folder
would otherwise let a shared run folder make panomap read or write anywhere.
"""

from __future__ import annotations

import re
from pathlib import Path

from panomap.errors import DataError

_PLAIN_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,120}$")


def plain_name(name: object, source: Path, what: str) -> str:
    """``name`` if it is one plain file name (letters, digits, ``_.-``; no folder, no ``..``)."""
    if not isinstance(name, str) or not _PLAIN_NAME.match(name) or ".." in name:
        raise DataError(f"{source}: {what} {name!r} is not a plain file name.")
    return name


def inside(base: Path, rel: object, source: Path, what: str) -> Path:
    """``base / rel`` when ``rel`` is a relative path that stays inside ``base`` (links
    resolved); anything else is a DataError naming ``source``."""
    if not isinstance(rel, str) or not rel or "\x00" in rel or Path(rel).is_absolute():
        raise DataError(f"{source}: {what} {rel!r} is not a relative path inside {base}.")
    path = Path(base) / rel
    root = Path(base).resolve()
    if not path.resolve().is_relative_to(root):
        raise DataError(f"{source}: {what} {rel!r} points outside {base}.")
    return path

"""The data rows of an ASCII PCD, checked before Open3D reads them.

Open3D's reader returns as many rows as the header's POINTS says whatever the file holds: a file
with fewer rows came back padded with uninitialised memory (bounds of -2148642816 m), and a word
such as ``abc`` was read as 0. So the rows are counted and every value parsed here first; the
header's count is already bounded by the file's size, so this reads at most the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panomap.errors import DataError


def check_ascii_rows(path: Path, data_start: int, count: int, values_per_row: int) -> None:
    """Refuse an ASCII PCD whose data does not hold ``count`` rows of ``values_per_row``
    numbers each."""
    with open(path, "rb") as fh:
        fh.seek(data_start)
        text = fh.read().decode("latin-1")
    rows = [line.split() for line in text.splitlines()]
    rows = [r for r in rows if r]
    if len(rows) != count:
        raise DataError(f"{path}: its header declares {count} points but its data holds "
                        f"{len(rows)} rows (truncated or damaged file).")
    short = next((i for i, r in enumerate(rows) if len(r) != values_per_row), None)
    if short is not None:
        raise DataError(f"{path}: data row {short + 1} holds {len(rows[short])} values, not the "
                        f"{values_per_row} its header declares.")
    words = [w for r in rows for w in r]
    try:
        np.asarray(words, dtype=np.str_).astype(np.float64)
    except ValueError:
        bad = next(w for w in words if not _is_number(w))
        raise DataError(f"{path}: its data holds '{bad[:20]}', which is not a number.") from None


def _is_number(word: str) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True

"""Refuse PLY and PCD files whose header declares more points than the file can hold.

Open3D and plyfile size their buffers from the header's point count before reading the data, so
a 200-byte file claiming 10^12 points made the reader allocate ~21 GB and the machine's OOM
killer end the process (found by tests/test_fuzz_io.py). The header is read here first and the
count checked against the file size, so such a file is one sentence instead.
"""

from __future__ import annotations

from pathlib import Path

from panomap.errors import DataError
from panomap.io.pcd_ascii import check_ascii_rows

_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2,
              "uint16": 2, "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4,
              "double": 8, "float64": 8}
# LZF (PCD binary_compressed) shrinks a run of zeros at most ~100x.
_COMPRESSION = 128
_HEADER_LINES = 200


def _header(path: Path, end: bytes) -> list[list[str]]:
    words = []
    with open(path, "rb") as fh:
        for _ in range(_HEADER_LINES):
            line = fh.readline()
            if not line:
                break
            parts = line.decode("latin-1").split()
            words.append(parts)
            if parts and parts[0].encode() == end:
                break
    return words


def _too_many(path: Path, count: int, need: int) -> None:
    size = path.stat().st_size
    if count < 0 or need > size:
        raise DataError(f"{path}: its header declares {count} points, more than its {size} "
                        "bytes can hold (truncated or damaged file).")


def _bad_pcd_header(path: Path, what: str) -> DataError:
    return DataError(f"{path}: its PCD header {what} (truncated or damaged file).")


# Open3D's t::io PCD header parser (FilePCD.cpp, ReadPCDHeader): lines come from fgets into a
# 1024-byte buffer (so a longer line is several "lines"), the keyword is the first token and is
# matched by *prefix* in this order ("POINTSX 9" sets POINTS), the last value wins, HEIGHT sets
# points = WIDTH x HEIGHT, and the counts are 32-bit ints (an overflowing value saturates at
# 2^31 - 1). The reader then returns POINTS rows whatever the file holds (DATA ascii: the rest
# uninitialised), so the check below must see the numbers Open3D will use, not a stricter parse.
_O3D_LINE = 1023
_O3D_KEYS = ("#", "VERSION", "FIELDS", "COLUMNS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT",
             "VIEWPOINT", "POINTS", "DATA")
_INT32 = 2**31 - 1


def _o3d_header(path: Path) -> dict:
    """The header numbers as Open3D's tensor PCD reader takes them (see above)."""
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
    out: dict = {"width": None, "height": None, "points": None, "sizes": None, "counts": None,
                 "data": "ascii", "end": None}
    pos, n_fields = 0, 0
    while pos < len(head):
        nl = head.find(b"\n", pos, pos + _O3D_LINE)
        end = nl + 1 if nl >= 0 else min(pos + _O3D_LINE, len(head))
        line, pos = head[pos:end].decode("latin-1"), end
        words = line.split()
        if not words:
            continue
        key = next((k for k in _O3D_KEYS if words[0].startswith(k)), None)
        values = words[1:]
        if key in ("FIELDS", "COLUMNS"):
            n_fields = len(values)
            out["sizes"], out["counts"] = ["4"] * n_fields, ["1"] * n_fields
        elif key in ("SIZE", "COUNT"):
            out["sizes" if key == "SIZE" else "counts"] = values
        elif key in ("WIDTH", "HEIGHT", "POINTS"):
            out[key.lower()] = values[0] if values else ""
            if key == "HEIGHT":  # Open3D: points = width * height, with the width read so far
                out["points"] = ("hw", out["width"], out["height"])
        elif key == "DATA":
            kind = values[0] if values else ""
            out["data"] = ("binary_compressed" if kind.startswith("binary_compressed") else
                           "binary" if kind.startswith("binary") else "ascii")
            out["end"] = pos
            break
    return out


def _o3d_int(word) -> int:
    """A header number as ``sstream >> int`` reads it: a leading integer, saturated at int32."""
    import re

    m = re.match(r"[+-]?[0-9]+", word or "")
    if m is None:
        raise ValueError(word)
    return max(-_INT32 - 1, min(_INT32, int(m.group())))


def check_pcd(path: Path) -> None:
    """A PCD's point count, as Open3D will read it (see ``_o3d_header``), against its size. A
    header whose numbers are not positive whole numbers, or whose count disagrees with WIDTH x
    HEIGHT, is refused here rather than handed to Open3D, which sizes its point tensors from
    it (a mutated header made a read commit 21.6 GB in the fuzz tests); so is a compressed
    block whose declared sizes do not fit the header or the file."""
    h = _o3d_header(path)
    try:
        width, height = _o3d_int(h["width"] or "1"), _o3d_int(h["height"] or "1")
        points = h["points"]
        if isinstance(points, tuple):  # HEIGHT came last: Open3D uses WIDTH x HEIGHT
            count = _o3d_int(points[1]) * _o3d_int(points[2])  # no WIDTH before: refused
        else:
            count = _o3d_int(points) if points is not None else width * height
        sizes = [_o3d_int(w) for w in (h["sizes"] or ["4"])]
        counts = [_o3d_int(w) for w in (h["counts"] or ["1"] * len(sizes))]
    except ValueError:
        raise _bad_pcd_header(path, "has a count or size that is not a whole number") from None
    if min([width, height, count + 1, *sizes, *counts]) < 1 or len(counts) != len(sizes):
        raise _bad_pcd_header(path, "has a negative, zero or mismatched count or size")
    if width * height != count or count > _INT32:
        raise _bad_pcd_header(path, f"declares {count} points but WIDTH x HEIGHT = "
                                    f"{width * height}")
    if h["end"] is None:
        raise _bad_pcd_header(path, "has no DATA line")
    per_point = sum(s * c for s, c in zip(sizes, counts, strict=True))
    data = h["data"]
    if data == "binary":
        _too_many(path, count, count * per_point)
    elif data == "binary_compressed":
        _too_many(path, count, count * per_point // _COMPRESSION)
        _check_compressed_block(path, h["end"], count * per_point)
    else:  # ascii: at least one character and one separator per value
        _too_many(path, count, count * 2 * max(len(sizes), 1))
        check_ascii_rows(path, h["end"], count, sum(counts))


def _check_compressed_block(path: Path, start: int, raw_bytes: int) -> None:
    """The two uint32 at ``start`` (where Open3D's reader stands after the DATA line): the
    compressed and uncompressed size of the data block."""
    with open(path, "rb") as fh:
        fh.seek(start)
        sizes = fh.read(8)
    if len(sizes) < 8:
        raise _bad_pcd_header(path, "ends before its compressed data block")
    compressed = int.from_bytes(sizes[:4], "little")
    uncompressed = int.from_bytes(sizes[4:], "little")
    if uncompressed != raw_bytes or compressed > path.stat().st_size:
        raise _bad_pcd_header(path, f"has a compressed block of {compressed} -> {uncompressed} "
                                    f"bytes for {raw_bytes} bytes of points")


def _ply_count(word: str) -> int | None:
    """An element count as plyfile reads it (``int()``: also "+5" and "1_000")."""
    try:
        return int(word)
    except ValueError:
        return None


def check_ply(path: Path) -> None:
    """Every PLY element's count against the file size (binary: exact record sizes)."""
    header = _header(path, b"end_header")
    fmt = next((p[1] for p in header if p[:1] == ["format"] and len(p) > 1), "ascii")
    need, element, total = 0, None, 0
    for p in header:
        if p[:1] == ["element"] and len(p) == 3 and _ply_count(p[2]) is not None:
            count = _ply_count(p[2])
            if count < 0:  # numpy divides by the record size; with no properties that is 0
                raise DataError(f"{path}: its header declares {count} '{p[1]}' elements "
                                "(damaged file).")
            need += element[0] * max(element[1], 1) if element else 0
            element = [count, 0]
            total = max(total, count)
        elif p[:1] == ["property"] and element is not None and len(p) >= 3:
            element[1] += 1 if p[1] == "list" else _PLY_SIZES.get(p[1], 1)
    if element:
        need += element[0] * max(element[1], 1)
    if fmt == "ascii":
        need = total * 2
    _too_many(path, total, need)

"""Refuse PLY and PCD files whose header declares more points than the file can hold.

Open3D and plyfile size their buffers from the header's point count before reading the data, so
a 200-byte file claiming 10^12 points made the reader allocate ~21 GB and the machine's OOM
killer end the process (found by tests/test_fuzz_io.py). The header is read here first and the
count checked against the file size, so such a file is one sentence instead.
"""

from __future__ import annotations

from pathlib import Path

from panomap.errors import DataError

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


def check_pcd(path: Path) -> None:
    """A PCD's POINTS (or WIDTH x HEIGHT) against its size. A header whose numbers do not parse
    as positive integers is refused here rather than handed to Open3D, which sizes its buffers
    from whatever it makes of them (a mutated header made it allocate 24 GB in the fuzz tests);
    so is a compressed block whose declared sizes do not fit the header or the file."""
    fields = {p[0].upper(): p[1:] for p in _header(path, b"DATA") if p}
    try:
        width = int(fields.get("WIDTH", ["1"])[0])
        height = int(fields.get("HEIGHT", ["1"])[0])
        count = int(fields.get("POINTS", [str(width * height)])[0])
        sizes = [int(s) for s in fields.get("SIZE", ["4"])]
        counts = [int(c) for c in fields.get("COUNT", ["1"] * len(sizes))]
        data = fields.get("DATA", ["ascii"])[0].lower()
    except (KeyError, ValueError, IndexError):
        raise _bad_pcd_header(path, "has a count or size that is not a whole number") from None
    if min([width, height, count + 1, *sizes, *counts]) < 1 or len(counts) != len(sizes):
        raise _bad_pcd_header(path, "has a negative, zero or mismatched count or size")
    if width * height != count:
        raise _bad_pcd_header(path, f"declares {count} points but WIDTH x HEIGHT = "
                                    f"{width * height}")
    per_point = sum(s * c for s, c in zip(sizes, counts, strict=True))
    if data == "binary":
        _too_many(path, count, count * per_point)
    elif data == "binary_compressed":
        _too_many(path, count, count * per_point // _COMPRESSION)
        _check_compressed_block(path, count * per_point)
    else:  # ascii: at least one character and one separator per value
        _too_many(path, count, count * 2 * max(len(sizes), 1))


def _check_compressed_block(path: Path, raw_bytes: int) -> None:
    """The two uint32 after the header: compressed and uncompressed size of the data block."""
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
    end = head.find(b"\nDATA")
    end = head.find(b"\n", end + 1) if end >= 0 else -1
    if end < 0 or len(head) < end + 9:
        raise _bad_pcd_header(path, "ends before its compressed data block")
    compressed = int.from_bytes(head[end + 1:end + 5], "little")
    uncompressed = int.from_bytes(head[end + 5:end + 9], "little")
    if uncompressed != raw_bytes or compressed > path.stat().st_size:
        raise _bad_pcd_header(path, f"has a compressed block of {compressed} -> {uncompressed} "
                                    f"bytes for {raw_bytes} bytes of points")


def check_ply(path: Path) -> None:
    """Every PLY element's count against the file size (binary: exact record sizes)."""
    header = _header(path, b"end_header")
    fmt = next((p[1] for p in header if p[:1] == ["format"] and len(p) > 1), "ascii")
    need, element, total = 0, None, 0
    for p in header:
        if p[:1] == ["element"] and len(p) == 3 and p[2].lstrip("-").isdigit():
            need += element[0] * max(element[1], 1) if element else 0
            element = [int(p[2]), 0]
            total = max(total, int(p[2]))
        elif p[:1] == ["property"] and element is not None and len(p) >= 3:
            element[1] += 1 if p[1] == "list" else _PLY_SIZES.get(p[1], 1)
    if element:
        need += element[0] * max(element[1], 1)
    if fmt == "ascii":
        need = total * 2
    _too_many(path, total, need)

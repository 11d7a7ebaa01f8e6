"""Shared pieces of the tests/test_fuzz_*.py property tests.

Every reader gets arbitrary and mutated inputs; each must either read them or raise one
PanomapError sentence that names the file. Any other exception fails the test (and hypothesis
shrinks it to the smallest such input). Runs are derandomized, so CI sees the same cases.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections import Counter
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from panomap.errors import PanomapError

# CI runs 150 cases per reader; benchmarks/fuzz_readers.sh sets more for a longer campaign.
EXAMPLES = int(os.environ.get("PANOMAP_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                      HealthCheck.function_scoped_fixture])


@contextmanager
def scratch():
    with tempfile.TemporaryDirectory(prefix="panomap_fuzz_") as d:
        yield Path(d)


@contextmanager
def copied_run(src: Path):
    """A scratch copy ``<scratch>/run`` of the run folder ``src``, for one case to mutate."""
    with scratch() as d:
        shutil.copytree(src, d / "run")
        yield d / "run"


# (file name, "read" | "refused") -> count, for benchmarks/fuzz_readers.py's table.
OUTCOMES: Counter = Counter()


@contextmanager
def address_space_cap(extra_bytes: int = 3 << 30):
    """Cap this process's address space at its current size + ``extra_bytes`` while a fuzzed
    file is read. Some mutated PCD files made a read grow the process past 24 GB, in the whole
    suite only, until the OOM killer ended pytest (CI, 2026-12-16; root cause still open). The
    cap turns such a read into an allocation failure, which the reader must still report as one
    sentence, instead of taking the machine down."""
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    with open("/proc/self/statm") as fh:
        size = int(fh.read().split()[0]) * resource.getpagesize()
    cap = size + extra_bytes
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def reads_or_names(read: Callable[[], object], path: Path) -> object | None:
    """``read()``'s result, or None when it raised a PanomapError that names ``path``."""
    try:
        with address_space_cap():
            out = read()
        OUTCOMES[path.name, "read"] += 1
        return out
    except PanomapError as err:
        OUTCOMES[path.name, "refused"] += 1
        text = str(err)
        assert path.name in text or str(path.parent) in text, f"error does not name {path}: {err}"
        assert "\n" not in text.strip() and "Traceback" not in text, text
        return None


def mutate(data: bytes, draw) -> bytes:
    """A valid file broken the way disks and people break files: cut, flipped, spliced."""
    how = draw(st.sampled_from(["truncate", "flip", "splice", "append", "same"]))
    if not data or how == "same":
        return data
    if how == "truncate":
        return data[:draw(st.integers(0, len(data) - 1))]
    if how == "flip":
        out = bytearray(data)
        for _ in range(draw(st.integers(1, 8))):
            i = draw(st.integers(0, len(out) - 1))
            out[i] = draw(st.integers(0, 255))
        return bytes(out)
    if how == "splice":
        i = draw(st.integers(0, len(data)))
        return data[:i] + draw(st.binary(max_size=64)) + data[i:]
    return data + draw(st.binary(min_size=1, max_size=64))


NUMBER_WORDS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**30, 10**30).map(str),
    st.sampled_from(["nan", "inf", "-inf", "1e999", "0x10", "1,5", "", "#", "--1", "1e", "∞",
                     "\x00", "Tr:", "P0:", "calib_time:", "1_0"]),
    st.text(max_size=6),
)


def number_lines(min_words: int = 0, max_words: int = 14) -> st.SearchStrategy[str]:
    """Text files of whitespace-separated number-ish words, one row a line."""
    line = st.lists(NUMBER_WORDS, min_size=min_words, max_size=max_words).map(" ".join)
    return st.lists(line, max_size=6).map("\n".join)


# Any JSON value, nested a little: what a damaged or hostile JSON file may hold.
JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-2**40, 2**40) | st.floats() | st.text(max_size=8),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=6), kids,
                                                              max_size=4),
    max_leaves=12)

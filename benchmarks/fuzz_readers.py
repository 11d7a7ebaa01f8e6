"""A longer run of the reader property tests, with a table of how every input ended.

    PANOMAP_FUZZ_EXAMPLES=1000 python benchmarks/fuzz_readers.py

Runs tests/test_fuzz_io.py and tests/test_fuzz_files.py (CI runs them with 150 cases each) and
prints, per file name, how many generated inputs were read and how many were refused with a
one-sentence PanomapError naming the file; any other exception fails the run.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1] / "tests"


def main() -> int:
    os.environ.setdefault("PANOMAP_FUZZ_EXAMPLES", "1000")
    sys.path.insert(0, str(TESTS))
    import fuzz_helpers

    rc = pytest.main(["-q", "-p", "no:cacheprovider", "--hypothesis-show-statistics",
                      str(TESTS / "test_fuzz_io.py"), str(TESTS / "test_fuzz_files.py")])
    table: dict[str, dict[str, int]] = {}
    for (name, how), n in sorted(fuzz_helpers.OUTCOMES.items()):
        table.setdefault(name, {"read": 0, "refused": 0})[how] = n
    print(json.dumps({"examples_per_test": int(os.environ["PANOMAP_FUZZ_EXAMPLES"]),
                      "exit": int(rc), "outcomes": table}, indent=1))
    return int(rc)


if __name__ == "__main__":
    sys.exit(main())

"""A longer run of the reader property tests, with a table of how every input ended.

    PANOMAP_FUZZ_EXAMPLES=1000 python benchmarks/fuzz_readers.py

Runs tests/test_fuzz_io.py, tests/test_fuzz_files.py and tests/test_fuzz_outputs.py (CI runs
them with 150 cases each) and prints, per file name, how many generated inputs were read and how
many were refused with a one-sentence PanomapError naming the file; any other exception fails
the run. ``--json PATH`` also writes that table.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1] / "tests"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="Also write the table here.")
    args = ap.parse_args()
    os.environ.setdefault("PANOMAP_FUZZ_EXAMPLES", "1000")
    sys.path.insert(0, str(TESTS))
    import fuzz_helpers

    rc = pytest.main(["-q", "-p", "no:cacheprovider", "--hypothesis-show-statistics",
                      str(TESTS / "test_fuzz_io.py"), str(TESTS / "test_fuzz_files.py"),
                      str(TESTS / "test_fuzz_outputs.py")])
    table: dict[str, dict[str, int]] = {}
    for (name, how), n in sorted(fuzz_helpers.OUTCOMES.items()):
        table.setdefault(name, {"read": 0, "refused": 0})[how] = n
    report = {"examples_per_test": int(os.environ["PANOMAP_FUZZ_EXAMPLES"]), "exit": int(rc),
              "cases": sum(sum(v.values()) for v in table.values()), "outcomes": table}
    print(json.dumps(report, indent=1))
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))
    return int(rc)


if __name__ == "__main__":
    sys.exit(main())

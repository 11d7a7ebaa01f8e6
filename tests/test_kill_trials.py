"""Kill -9 during simulate, map and mesh on the tiny preset: 2 seeded trials each (the full 10
per command, instances and bench included, is `python benchmarks/kill_trials.py`; see
BENCHMARKS.md)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import pytest  # noqa: E402
from kill_trials import trials  # noqa: E402

pytestmark = pytest.mark.slow  # minutes of kill -9 trials: `make test` runs them, test-fast not


def test_killed_runs_leave_no_partial_output_and_rerun_to_the_same_bytes(tmp_path):
    report = trials(tmp_path / "kill", ["simulate", "map", "mesh"], count=2, seed=1,
                    log=lambda line: None)
    for name, res in report["commands"].items():
        for row in res["rows"]:
            assert not row["partial_problems"], (name, row)
            assert row["ok"], (name, row)
        assert res["killed"] >= 1, f"{name}: no trial killed the command while it ran"

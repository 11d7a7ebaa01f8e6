"""Shared fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

KITTI_MINI = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "semantickitti_seq00_mini"


@pytest.fixture(scope="session")
def kitti_mini() -> Path:
    """The 6 real KITTI seq-00 scans in ../shared (3 labelled); missing is a failure, not a skip."""
    assert KITTI_MINI.is_dir(), f"{KITTI_MINI} is missing: the real-data tests need ../shared"
    return KITTI_MINI

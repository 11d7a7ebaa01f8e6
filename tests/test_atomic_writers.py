"""The one atomic writer (``panomap.io.atomic``): folders and same-name temps, a writer that
fails half-way leaves nothing under the real name, and recordings go through it."""

from __future__ import annotations

import numpy as np
import pytest

from panomap.io.atomic import atomic_write
from panomap.io.bag_writer import Stamped, write_recording


def test_same_name_folder_is_moved_whole(tmp_path):
    target = tmp_path / "bag"

    def write(tmp):
        assert tmp.name == "bag" and tmp.parent.name == ".bag.tmp"  # the writer sees its name
        tmp.mkdir()
        (tmp / "bag.db3").write_bytes(b"x" * 10)

    atomic_write(target, write, same_name=True)
    assert (target / "bag.db3").read_bytes() == b"x" * 10
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


@pytest.mark.parametrize("same_name", [False, True])
def test_failing_writer_leaves_no_file_and_no_temp(tmp_path, same_name):
    def write(tmp):
        tmp.mkdir()
        (tmp / "part").write_bytes(b"half")
        raise RuntimeError("writer died")

    with pytest.raises(RuntimeError):
        atomic_write(tmp_path / "out", write, same_name=same_name)
    assert list(tmp_path.iterdir()) == []


def _scans(fail_at: int | None = None):
    rng = np.random.default_rng(0)
    for i in range(3):
        if i == fail_at:
            raise RuntimeError("source died")
        pts = rng.normal(size=(50, 3)).astype(np.float32)
        yield Stamped(pts, np.zeros(50, np.float32), np.eye(4), 10.0 + i)


@pytest.mark.parametrize("name", ["rec", "rec.bag", "rec.mcap"])
def test_interrupted_recording_leaves_nothing(tmp_path, name):
    with pytest.raises(RuntimeError, match="source died"):
        write_recording(tmp_path / name, _scans(fail_at=2))
    assert list(tmp_path.iterdir()) == []  # no partial recording, no temp
    out = write_recording(tmp_path / name, _scans())
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
    from panomap.io import open_dataset

    assert len(open_dataset(out)) == 3

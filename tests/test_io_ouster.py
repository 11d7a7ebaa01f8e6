"""Ouster captures written with ouster-sdk's own packet writer, read back by --dataloader ouster:
every non-zero range is a point at that range, reflectivity is the remission; bad captures are
one sentence."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from panomap.errors import DataError
from panomap.io import open_dataset
from panomap.io.ouster import OusterCapture, sensor_shape, write_ouster_capture


@pytest.fixture(scope="module")
def capture(tmp_path_factory) -> tuple[Path, list[np.ndarray], list[np.ndarray]]:
    h, w = sensor_shape()
    rows, cols = np.mgrid[0:h, 0:w]
    ranges, refl = [], []
    for i in range(3):
        rng = (4000 + 20 * rows + 3 * cols + 100 * i).astype(np.uint32)  # mm
        rng[(rows + cols + i) % 9 == 0] = 0  # no return
        ranges.append(rng)
        refl.append(((rows * 7 + cols + i) % 250).astype(np.uint16))
    pcap, _ = write_ouster_capture(tmp_path_factory.mktemp("ouster") / "drive.pcap", ranges,
                                   refl)
    return pcap, ranges, refl


def test_frames_read_back(capture):
    pcap, ranges, refl = capture
    scans = open_dataset(pcap, require_poses=False)
    assert type(scans).name == "ouster" and len(scans) == 3
    np.testing.assert_allclose(np.diff(scans.times), 0.1, atol=1e-6)
    for i in range(3):
        s = scans[i]
        valid = ranges[i].reshape(-1) > 0
        assert len(s) == int(valid.sum())
        # The XYZ table adds the beam origin's 15.8 mm lever arm to each range.
        norms = np.linalg.norm(s.points, axis=1)
        np.testing.assert_allclose(norms, ranges[i].reshape(-1)[valid] / 1000.0, atol=0.02)
        np.testing.assert_array_equal(s.remission, refl[i].reshape(-1)[valid])
    assert scans[0].points.shape == (int((ranges[0] > 0).sum()), 3)  # back to the start


def test_capture_needs_odometry_and_metadata(capture, tmp_path):
    pcap, _, _ = capture
    with pytest.raises(DataError, match="holds no poses; map it with --odometry kiss-icp"):
        open_dataset(pcap)
    lone = tmp_path / "lone.pcap"
    lone.write_bytes(pcap.read_bytes())
    (tmp_path / "other.txt").write_text("")
    with pytest.raises(DataError, match="no JSON there is Ouster metadata for its packets "
                       r"\(lone.json is not there\); name its sensor metadata with --metadata"):
        OusterCapture(lone, require_poses=False)
    # Metadata under another name is found by its content: the one JSON that fits the packets.
    (tmp_path / "sensor.json").write_text(pcap.with_suffix(".json").read_text())
    assert len(OusterCapture(lone, require_poses=False)) == 3
    (tmp_path / "copy.json").write_text(pcap.with_suffix(".json").read_text())
    with pytest.raises(DataError, match=r"2 JSON files there fit its packets \(copy.json, "
                       r"sensor.json\); name its sensor metadata with --metadata FILE"):
        OusterCapture(lone, require_poses=False)
    assert len(open_dataset(lone, require_poses=False, metadata=tmp_path / "copy.json")) == 3
    broken = tmp_path / "broken.pcap"
    broken.write_bytes(pcap.read_bytes())
    (tmp_path / "broken.json").write_text("{}")
    with pytest.raises(DataError, match="broken.json: is not Ouster sensor metadata"):
        OusterCapture(broken, require_poses=False)

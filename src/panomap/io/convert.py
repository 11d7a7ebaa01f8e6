"""Any dataset panomap reads (SemanticKITTI, a scan folder, a recording) to a ROS recording.

The scans keep their points, intensities and labels bit for bit; each pose becomes a /tf
transform at the scan's stamp (``times.txt`` when the dataset has one, else 10 Hz, to the
nanosecond), so mapping the recording reads back the same scans, stamps and poses bit for bit and
trains the same weights. The text-pose readers build every rotation from a quaternion and keep it
(``pose_quaternions``), and that quaternion is what /tf gets; the recording reader builds the
matrix from it with the same function (:func:`panomap.io.poses.rotation_matrices`).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
from tqdm import tqdm

from panomap.io.bag_writer import Frames, Stamped, format_of, write_recording
from panomap.io.base import Dataset
from panomap.io.registry import open_dataset

SCAN_PERIOD_S = 0.1  # a spinning LiDAR's 10 Hz, for datasets without times


def scan_stamps(dataset: Dataset) -> np.ndarray:
    times = getattr(dataset, "times", None)
    if times is not None and len(times) == len(dataset):
        return np.asarray(times, np.float64)
    # i * 100 ms in nanoseconds, divided once: the doubles nearest 0.1, 0.2 ..., which a
    # header's sec/nanosec give back exactly (i * 0.1 would not: 3 * 0.1 != 0.3).
    return np.arange(len(dataset)) * round(SCAN_PERIOD_S * 1e9) / 1e9


def stamped_scans(dataset: Dataset, count: int, progress: bool) -> Iterator[Stamped]:
    stamps = scan_stamps(dataset)
    quats = getattr(dataset, "pose_quaternions", None)  # the rotations' own, when read from text
    for i in tqdm(range(count), desc="converting", unit="scan", disable=not progress):
        s = dataset[i]
        yield Stamped(s.points, s.remission, s.pose, float(stamps[i]), s.semantic, s.instance,
                      None if quats is None else quats[i])


def convert_to_recording(src: Path, out: Path, fmt: str | None = None, sequence: str = "00",
                         dataloader: str | None = None, max_scans: int | None = None,
                         frames: Frames | None = None, progress: bool = True) -> tuple[Path, int]:
    """Write ``src``'s scans to ``out``; returns the path and the number of scans written."""
    dataset = open_dataset(src, sequence=sequence, dataloader=dataloader)
    count = len(dataset) if max_scans is None else min(max_scans, len(dataset))
    fmt = fmt or format_of(out)
    write_recording(out, stamped_scans(dataset, count, progress), fmt, frames)
    return Path(out), count

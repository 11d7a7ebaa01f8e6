"""Which dataloader reads a path: detected from the path, or named with ``--dataloader NAME``.

Adding a format means one module with a class following :class:`panomap.io.base.Dataset`, with a
``name``, a ``detect(path) -> bool`` classmethod and an ``__init__(root, sequence)``, plus one line
in :data:`DATALOADERS`. Detection tries them in order, so the most specific format comes first.
"""

from __future__ import annotations

import difflib
from pathlib import Path

from panomap.errors import ConfigError, DataError
from panomap.io.base import Dataset
from panomap.io.folder import FolderDataset
from panomap.io.ouster import OusterCapture
from panomap.io.rosbag import RosbagDataset
from panomap.io.semantic_kitti import SemanticKittiSequence
from panomap.io.velodyne import VelodyneCapture

DATALOADERS: dict[str, type] = {
    RosbagDataset.name: RosbagDataset,
    OusterCapture.name: OusterCapture,
    VelodyneCapture.name: VelodyneCapture,
    SemanticKittiSequence.name: SemanticKittiSequence,
    FolderDataset.name: FolderDataset,
}
# Dataloaders that take recording options (--topic, --base-frame, --sensor-frame, --odom-topic).
RECORDING_DATALOADERS = (RosbagDataset.name,)


def dataloader_class(name: str) -> type:
    """The dataloader registered as ``name``; a misspelt name suggests the closest one."""
    if name in DATALOADERS:
        return DATALOADERS[name]
    close = difflib.get_close_matches(name, list(DATALOADERS), n=1, cutoff=0.4)
    hint = f"did you mean '{close[0]}'?" if close else f"choose from {', '.join(DATALOADERS)}."
    raise ConfigError(f"--dataloader {name}: no such dataloader; {hint}")


def detect_dataloader(path: Path) -> type:
    """The first registered dataloader that recognises ``path``."""
    path = Path(path)
    if not path.exists():
        raise DataError(f"{path}: no such file or folder.")
    for cls in DATALOADERS.values():
        if cls.detect(path):
            return cls
    raise DataError(
        f"{path}: is neither a SemanticKITTI dataset (sequences/ or velodyne/), a folder of"
        " .ply/.pcd/.bin scans, nor a ROS bag, an MCAP file or a .pcap capture."
    )


def open_dataset(
    path: Path | str, sequence: str | int = "00", dataloader: str | None = None, *,
    require_poses: bool = True, **options
) -> Dataset:
    """Open ``path`` with the named dataloader, or with the one detected from the path.

    ``options`` (``topic``, ``base_frame`` ...) go to the recording dataloaders; options left as
    None are dropped, and one given to a format that has no use for it is an error.
    ``require_poses=False`` reads the scans whatever poses the data has or lacks, every pose the
    identity where there is none: what odometry estimates the poses from.
    """
    cls = dataloader_class(dataloader) if dataloader else detect_dataloader(Path(path))
    options = {k: v for k, v in options.items() if v is not None}
    if options and cls.name not in RECORDING_DATALOADERS:
        flags = ", ".join("--" + k.replace("_", "-") for k in options)
        raise ConfigError(f"{path}: {flags} apply only to ROS bags and MCAP files, and this is a"
                          f" {cls.name} dataset.")
    if not require_poses:
        options["require_poses"] = False
    return cls(Path(path), sequence, **options)

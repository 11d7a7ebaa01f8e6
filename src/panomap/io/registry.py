"""Which dataloader reads a path: detected from the path's own content, or named with
``--dataloader NAME``. Format detection lives here and nowhere else.

Adding a format means one module with a class following :class:`panomap.io.base.Dataset`, with a
``name``, an ``__init__(root, sequence, **options)`` and the ``options`` it takes, plus one line
in :data:`DATALOADERS` and one in :data:`RECOGNISES`. A recogniser looks only at the path itself
(a pcap's packet sizes, a bag's message types, a file's magic: :mod:`panomap.io.sniff`), never at
files beside it. When two dataloaders recognise a path, detection names both and asks for one.
"""

from __future__ import annotations

import difflib
from pathlib import Path

from panomap.errors import ConfigError, DataError
from panomap.io.base import Dataset
from panomap.io.folder import FolderDataset, holds_scans
from panomap.io.ouster import OusterCapture
from panomap.io.ouster_bag import OusterBag
from panomap.io.ouster_osf import OusterOsf
from panomap.io.rosbag import RosbagDataset, is_bag
from panomap.io.semantic_kitti import SemanticKittiSequence, looks_like_semantic_kitti
from panomap.io.sniff import (
    CLOUD_TYPE,
    OUSTER_PACKET_TYPES,
    VELODYNE_SCAN_TYPE,
    bag_types,
    is_osf,
    is_ouster_json,
    pcap_kinds,
)
from panomap.io.velodyne import PCAP_SUFFIXES, VelodyneCapture
from panomap.io.velodyne_bag import VelodyneBag

DATALOADERS: dict[str, type] = {
    RosbagDataset.name: RosbagDataset,
    OusterBag.name: OusterBag,
    VelodyneBag.name: VelodyneBag,
    OusterCapture.name: OusterCapture,
    OusterOsf.name: OusterOsf,
    VelodyneCapture.name: VelodyneCapture,
    SemanticKittiSequence.name: SemanticKittiSequence,
    FolderDataset.name: FolderDataset,
}


def _bag_types(path: Path) -> set[str]:
    return set(bag_types(path).values()) if is_bag(path) else set()


def _is_cloud_bag(path: Path) -> bool:
    """A bag with point clouds; one of sensor packets only is the packet readers' (a bag of
    neither is still taken here, so that ``info`` lists what it does hold)."""
    types = _bag_types(path)
    return is_bag(path) and (CLOUD_TYPE in types
                             or not types & {*OUSTER_PACKET_TYPES, VELODYNE_SCAN_TYPE})


def _pcap_of(kind: str):
    def recognise(path: Path) -> bool:
        return path.is_file() and path.suffix in PCAP_SUFFIXES and kind in pcap_kinds(path)
    return recognise


# Whether a dataloader can read a path, from the path's own content.
RECOGNISES = {
    RosbagDataset.name: _is_cloud_bag,
    OusterBag.name: lambda p: bool(_bag_types(p) & set(OUSTER_PACKET_TYPES)),
    VelodyneBag.name: lambda p: VELODYNE_SCAN_TYPE in _bag_types(p),
    OusterCapture.name: _pcap_of("ouster"),
    OusterOsf.name: is_osf,
    VelodyneCapture.name: _pcap_of("velodyne"),
    SemanticKittiSequence.name: looks_like_semantic_kitti,
    FolderDataset.name: holds_scans,
}
# Dataloaders that take recording options (--topic, --base-frame, --sensor-frame, --odom-topic).
RECORDING_DATALOADERS = (RosbagDataset.name,)
RECORDING_OPTIONS = ("topic", "base_frame", "sensor_frame", "odom_topic")
# A SemanticKITTI root also holds scan files; it is read as KITTI, not as a folder of scans.
SHADOWS = {SemanticKittiSequence.name: FolderDataset.name}
# Options a config supplies to every dataloader; the ones that have no use for them ignore them.
CONFIG_OPTIONS = ("min_frame_rotation_share",)


def accepted_options(cls: type) -> tuple[str, ...]:
    return getattr(cls, "options", RECORDING_OPTIONS if cls.name in RECORDING_DATALOADERS
                   else ())


def dataloader_class(name: str) -> type:
    """The dataloader registered as ``name``; a misspelt name suggests the closest one."""
    if name in DATALOADERS:
        return DATALOADERS[name]
    close = difflib.get_close_matches(name, list(DATALOADERS), n=1, cutoff=0.4)
    hint = f"did you mean '{close[0]}'?" if close else f"choose from {', '.join(DATALOADERS)}."
    raise ConfigError(f"--dataloader {name}: no such dataloader; {hint}")


def detect_dataloader(path: Path) -> type:
    """The one registered dataloader that recognises ``path`` (a SemanticKITTI root, which
    also holds scan files, is not a folder of scans too)."""
    path = Path(path)
    if not path.exists():
        raise DataError(f"{path}: no such file or folder.")
    found = [cls for name, cls in DATALOADERS.items() if RECOGNISES[name](path)]
    names = {cls.name for cls in found}
    found = [cls for cls in found if not any(SHADOWS.get(n) == cls.name for n in names)]
    if len(found) > 1:
        raise ConfigError(f"{path}: could be read by {' or by '.join(c.name for c in found)}; "
                          f"choose one with --dataloader {found[0].name}.")
    if found:
        return found[0]
    if path.suffix == ".json" and is_ouster_json(path):
        raise DataError(f"{path}: is Ouster sensor metadata, not a recording; give the capture "
                        "(.pcap) and name this file with --metadata.")
    raise DataError(
        f"{path}: is neither a SemanticKITTI dataset (sequences/ or velodyne/), a folder of"
        " .ply/.pcd/.bin scans, a ROS bag or MCAP file, an Ouster OSF file, nor a .pcap of"
        " Ouster or Velodyne lidar packets."
    )


def open_dataset(
    path: Path | str, sequence: str | int = "00", dataloader: str | None = None, *,
    require_poses: bool = True, **options
) -> Dataset:
    """Open ``path`` with the named dataloader, or with the one detected from the path.

    ``options`` (``topic``, ``base_frame``, ``metadata``, ``keep_partial_frames`` ...) go to the
    dataloaders that take them; options left as None are dropped, and one given to a format that
    has no use for it is an error, except ``min_frame_rotation_share`` (the config's share of a
    rotation a sensor frame must cover), which formats without frames ignore.
    ``require_poses=False`` reads the scans whatever poses the data has or lacks, every pose the
    identity where there is none: what odometry estimates the poses from.
    """
    cls = dataloader_class(dataloader) if dataloader else detect_dataloader(Path(path))
    accepted = accepted_options(cls)
    options = {k: v for k, v in options.items() if v is not None
               and (k in accepted or k not in CONFIG_OPTIONS)}
    if unknown := [k for k in options if k not in accepted]:
        takes = [_flag(k) for k in accepted if k not in CONFIG_OPTIONS]
        raise ConfigError(f"{path}: a {cls.name} dataset has no use for "
                          f"{', '.join(map(_flag, unknown))} (it takes "
                          f"{', '.join(takes) if takes else 'no options'}).")
    if not require_poses:
        options["require_poses"] = False
    return cls(Path(path), sequence, **options)


def _flag(option: str) -> str:
    return "--" + option.replace("_", "-")

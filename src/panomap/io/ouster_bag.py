"""ouster_ros packet bags: ROS 1/ROS 2 bags of ``ouster_ros/PacketMsg`` lidar packets whose
metadata topic (``std_msgs/String``) carries the sensor JSON, decoded with ``ouster-sdk``'s bag
source (which reads the bag with ``rosbags``); frames become scans as in
:mod:`panomap.io.ouster`. Such a bag holds no point clouds, so ``--dataloader rosbag`` cannot
read it."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

from panomap.errors import DataError
from panomap.io.ouster import OusterRecording
from panomap.io.sniff import OUSTER_PACKET_TYPES, bag_types

METADATA_TYPE = "std_msgs/String"


class OusterBag(OusterRecording):
    """``--dataloader ouster_bag``: the lidar frames of an ouster_ros packet bag."""

    name: ClassVar[str] = "ouster_bag"
    what: ClassVar[str] = "ouster_ros packet bag"

    def __init__(self, root: Path | str, sequence: str | int | None = None, *,
                 require_poses: bool = True, min_frame_rotation_share: float | None = None,
                 keep_partial_frames: bool | None = None) -> None:
        types = bag_types(Path(root))
        if not any(t in OUSTER_PACKET_TYPES for t in types.values()):
            raise DataError(f"{root}: holds no ouster_ros lidar packets (topics: "
                            f"{', '.join(sorted(types)) or 'none readable'}).")
        if METADATA_TYPE not in types.values():
            raise DataError(f"{root}: has ouster_ros packets but no metadata topic "
                            f"({METADATA_TYPE} with the sensor JSON), so they cannot be decoded.")
        self._open_recording(root, require_poses, min_frame_rotation_share, keep_partial_frames)

    def _open(self):
        return self._open_sdk(str(self._root))

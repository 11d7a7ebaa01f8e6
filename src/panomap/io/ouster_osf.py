"""Ouster OSF files (``.osf``, Ouster's own recording format, metadata inside), read with
``ouster-sdk``'s ``open_source``; frames become scans as in :mod:`panomap.io.ouster`."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

from panomap.io.ouster import OusterRecording


class OusterOsf(OusterRecording):
    """``--dataloader ouster_osf``: the lidar frames of an OSF file, every pose the identity."""

    name: ClassVar[str] = "ouster_osf"
    what: ClassVar[str] = "Ouster OSF file"

    def __init__(self, root: Path | str, sequence: str | int | None = None, *,
                 require_poses: bool = True, min_frame_rotation_share: float | None = None,
                 keep_partial_frames: bool | None = None) -> None:
        self._open_recording(root, require_poses, min_frame_rotation_share, keep_partial_frames)

    def _open(self):
        return self._open_sdk(str(self._root))

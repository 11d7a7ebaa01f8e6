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
from panomap.io.semantic_kitti import SemanticKittiSequence

DATALOADERS: dict[str, type] = {
    SemanticKittiSequence.name: SemanticKittiSequence,
    FolderDataset.name: FolderDataset,
}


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
        f"{path}: is neither a SemanticKITTI dataset (sequences/ or velodyne/) nor a folder of"
        " .ply/.pcd/.bin scans."
    )


def open_dataset(
    path: Path | str, sequence: str | int = "00", dataloader: str | None = None
) -> Dataset:
    """Open ``path`` with the named dataloader, or with the one detected from the path."""
    cls = dataloader_class(dataloader) if dataloader else detect_dataloader(Path(path))
    return cls(Path(path), sequence)

"""Reading and writing posed LiDAR scans: SemanticKITTI sequences and generic scan folders."""

from panomap.io.base import Dataset, Scan
from panomap.io.registry import DATALOADERS, open_dataset

__all__ = ["DATALOADERS", "Dataset", "Scan", "open_dataset"]

"""The continual scene model: Fourier-feature SDF + semantic MLPs trained from a LiDAR stream."""

from panomap.scene.query import MapQuery
from panomap.scene.scene_map import SceneMap

__all__ = ["MapQuery", "SceneMap"]

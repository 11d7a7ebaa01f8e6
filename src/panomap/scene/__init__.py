"""The continual scene model: Fourier-feature SDF + semantic MLPs trained from a LiDAR stream."""

from __future__ import annotations

__all__ = ["SceneMap"]


def __getattr__(name: str):
    # SceneMap needs torch; importing it lazily lets torch-free users of the package (the TSDF
    # baseline reuses the keyframe filtering of panomap.scene.stream) skip that import.
    if name == "SceneMap":
        from panomap.scene.scene_map import SceneMap

        return SceneMap
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

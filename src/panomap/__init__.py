"""panomap: city-scale continual neural semantic mapping from LiDAR.

``panomap.Run`` is the library's entry point: a run folder and its stages (see panomap.run).
"""

from __future__ import annotations

__version__ = "0.1.0"
__all__ = ["Run", "__version__"]


def __getattr__(name: str):
    # Imported on first use, so that `import panomap` (and `panomap --help`) stays light.
    if name == "Run":
        from panomap.run import Run

        return Run
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

"""panomap: city-scale continual neural semantic mapping from LiDAR.

``panomap.Run`` is the library's entry point: a run folder and its stages (see panomap.run);
``panomap.Config`` is the whole config tree (see panomap.config).
"""

from __future__ import annotations

__version__ = "0.1.0"
__all__ = ["Config", "Run", "__version__"]


def __getattr__(name: str):
    # Imported on first use, so that `import panomap` (and `panomap --help`) stays light.
    if name == "Run":
        from panomap.run import Run

        return Run
    if name == "Config":
        from panomap.config import Config

        return Config
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

"""panomap: city-scale continual neural semantic mapping from LiDAR.

``panomap.Run`` is the library's entry point: a run folder and its stages (see panomap.run);
``panomap.Config`` is the whole config tree (see panomap.config).
"""

from __future__ import annotations

import os

from panomap.version import __version__

# Idle OpenMP threads (torch's) sleep instead of spinning. Between torch's many small ops a
# spinning thread held the core that the compiled kernels' second thread needed, so two
# threads cost more CPU for the same wall time (docs/benchmarks-log/speed.md).
# libgomp reads this once, when torch loads it, so it is set before any torch import;
# panomap.device chooses the thread count. A value the user set is kept.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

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

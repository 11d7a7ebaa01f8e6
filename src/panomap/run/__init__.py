"""A run folder and the stages that fill it: ``panomap.Run``.

:mod:`panomap.run.folder` names every file of a run folder (``RunFolder``: layout, config, data
source, JSON); :mod:`panomap.run.stages` holds ``Run``, which adds the stages.
"""

from __future__ import annotations

from panomap.run.folder import RESULTS, RunFolder
from panomap.run.results import point_latest, timestamped_dir
from panomap.run.stages import Run

__all__ = ["RESULTS", "Run", "RunFolder", "point_latest", "timestamped_dir"]

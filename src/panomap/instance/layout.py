"""The files of a run that the instance stage reads and writes, as a Protocol.

``panomap.run.RunFolder`` names them (it is the one owner of a run's layout); the instance
stage, a layer below the run, takes any object with these paths instead of building them from
a bare folder.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol


class InstanceFiles(Protocol):
    mesh_path: Path  # RUN/mesh/scene.ply: the scene mesh the completions are pasted into
    panoptic_path: Path  # RUN/mesh/panoptic.ply
    instances_dir: Path  # RUN/instances/: one <id>.ply per completed car
    instances_json: Path  # RUN/instances/instances.json
    observed_dir: Path  # RUN/instances/observed/: each car's points and sensor origins
    instances_eval: Path  # RUN/instances/eval.json
    instance_baselines_dir: Path  # RUN/instances/baselines/<method>/<id>.ply
    instance_compare_dir: Path  # RUN/instances/compare/<id>.png

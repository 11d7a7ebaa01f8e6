"""Options the commands share: ``--config``, ``--set section.key=value``, ``--device``, DATA,
``--sequence``, ``--gt``, ``--overwrite``, ``--quiet``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

Config = Annotated[
    str | None,
    typer.Option("--config", "-c", help="A preset name (cpu, paper) or a YAML file; "
                 "default: the run's config.yaml where there is a run, else cpu."),
]
Set = Annotated[
    list[str] | None,
    typer.Option("--set", help="Change one config field, e.g. --set train.num_threads=2; "
                 "repeatable.", metavar="SECTION.KEY=VALUE"),
]
Device = Annotated[
    str | None, typer.Option("--device", help="auto, cpu or cuda (default: the config's).")
]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars.")]
Data = Annotated[Path, typer.Argument(
    help="A dataset: a SemanticKITTI root, a folder of scans or a recording.")]
Dataloader = Annotated[str | None, typer.Option(
    "--dataloader", "-d", help="Force a format: semantic_kitti, folder, rosbag, ouster, "
    "ouster_osf, ouster_bag, velodyne or velodyne_bag (default: told from the data's content).")]
Sequence = Annotated[str, typer.Option("--sequence", "-s", help="The SemanticKITTI sequence.")]
GroundTruth = Annotated[Path | None, typer.Option(
    "--gt", help="Ground truth (default DATA/ground_truth).")]
Overwrite = Annotated[bool, typer.Option(
    "--overwrite", help="Replace what --out already holds.")]
RunDir = Annotated[Path, typer.Argument(help="A run folder written by `panomap map`.")]


def resolve(config: str | None, sets: list[str] | None, base=None,
            flags: dict[str, object] | None = None):
    """``--config`` (else ``base``, else the defaults) with the ``--set`` assignments applied,
    then ``flags``: a command's own options by the field they set (``{"mesh.resolution_m":
    0.2}``), each validated like a ``--set``; a ``None`` value is an option not given."""
    from panomap.config import load_config, with_assignments, with_overrides

    cfg = load_config(config) if config is not None or base is None else base
    cfg = with_assignments(cfg, sets or [])
    sections: dict[str, dict[str, object]] = {}
    for key, value in (flags or {}).items():
        if value is not None:
            section, _, name = key.partition(".")
            sections.setdefault(section, {})[name] = value
    return with_overrides(cfg, "options", **sections) if sections else cfg

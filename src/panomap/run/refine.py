"""``map --odometry``'s refinement rounds: each scan's pose refined against the map just trained
(:mod:`panomap.odometry.refine`), the trajectory rewritten, the map trained again from scratch on
it; ``odometry.refine_rounds`` times (measured in docs/benchmarks-log/odometry.md).

The rounds done are recorded in RUN/odometry_quality.json (``refined_rounds``, and per round
the largest move and the reference errors when the data carry poses), so a finished run resumed
refines nothing; one interrupted in a round's training finishes that map on its poses when
resumed, then refines the rounds still owed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from tqdm import tqdm

from panomap.odometry.metrics import reference_errors
from panomap.odometry.refine import refine_poses
from panomap.odometry.scans import PosedScans
from panomap.run.odometry import read_trajectory, reference_poses, write_trajectory
from panomap.viz.trajectory import plot_trajectory

if TYPE_CHECKING:
    from panomap.run.stages import Run


def refine_rounds(run: Run, dataset: PosedScans, summary: dict, device: str | None,
                  progress: bool, callbacks: tuple) -> tuple[PosedScans, dict]:
    """The refined dataset and the last round's training summary (``summary`` when the config
    asks for no rounds, or the run has had them)."""
    cfg = run.config
    quality = run.read_json(run.odometry_quality) if run.odometry_quality.is_file() else {}
    done = int(quality.get("refined_rounds", 0))
    if cfg.odometry.refine_rounds <= done:
        return dataset, summary
    info = run._data_info()
    reference = reference_poses(run.data_path, info.get("sequence") or "00",
                                info.get("dataloader"), info.get("options", {}))
    rows = quality.setdefault("refinement", [])
    for k in tqdm(range(done + 1, cfg.odometry.refine_rounds + 1), desc="refine poses",
                  unit="round", disable=not progress):
        scene, before = run.scene_map(device), np.asarray(dataset.poses)
        poses = refine_poses(scene.sdf, dataset.scans, before, cfg.odometry, seed=k)
        write_trajectory(run, poses, getattr(dataset.scans, "times", None))
        dataset = PosedScans(dataset.scans, read_trajectory(run))
        moved = np.linalg.norm(poses[:, :3, 3] - before[:, :3, 3], axis=1)
        row = {"round": k, "largest_refinement_m": float(moved.max()),
               "scans_moved": int((np.abs(poses - before).max(axis=(1, 2)) > 0).sum())}
        if row["scans_moved"] == 0:  # the map kept every pose: another map would be the same
            rows.append(row | {"stopped": "no pose was refined"})
            quality["refined_rounds"] = cfg.odometry.refine_rounds
            run.write_json(run.odometry_quality, quality)
            break
        run.checkpoint.unlink(missing_ok=True)  # a new map on the new poses, not a resume
        summary = run.train(dataset, device=device, progress=progress, callbacks=callbacks)
        if reference is not None and len(reference) >= len(poses):
            err = reference_errors(dataset.poses, reference[: len(poses)])
            row |= {"ate_rmse_m": err["ate_rmse_m"], "rpe": err["rpe"]}
            quality["reference"] = err
        rows.append(row)
        quality["refined_rounds"] = k
        run.write_json(run.odometry_quality, quality)
    ref = quality.get("reference") if reference is not None else None
    plot_trajectory(dataset.poses, run.odometry_png,
                    reference[: len(dataset.poses)] if ref is not None else None,
                    ref["reference_from_estimate"] if ref is not None else None,
                    tuple(quality.get("flagged_scans", ())),
                    f"{run.odometry}, refined {quality['refined_rounds']}x: {run.root.name}")
    return dataset, summary

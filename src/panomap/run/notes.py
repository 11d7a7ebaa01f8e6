"""What a map's summary says beyond training: how good its estimated poses were, and, in words,
what the run lacks (no labels, poses from odometry), so a user of unposed or unlabelled scans is
told what panomap did not do rather than finding out from the map."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from panomap.run.folder import RunFolder

MAX_LISTED_WARNINGS = 5  # the summary names the first few; the JSON file holds them all


def odometry_summary(folder: RunFolder) -> dict | None:
    """The summary's part of RUN/odometry_quality.json (None when the map used the data's
    poses, or the file is missing: a run from before it was written)."""
    if folder.odometry is None or not folder.odometry_quality.is_file():
        return None
    q = folder.read_json(folder.odometry_quality)
    ref = q.get("reference")
    return {
        "method": q.get("method"), "scans": q.get("scans"), "travel_m": q.get("travel_m"),
        "residual_median_m": q.get("residual_median_m"), "fitness_min": q.get("fitness_min"),
        "warnings": q.get("warnings", []),
        # Rounds that moved poses (a round whose map kept every pose stops the refinement).
        "refined_rounds": sum(1 for r in q.get("refinement", []) if "stopped" not in r),
        "refinement_tried": bool(q.get("refinement")),
        "ate_rmse_m": ref["ate_rmse_m"] if ref else None,
        "rpe_translation_rmse_m": ref["rpe"]["translation_rmse_m"] if ref else None,
        "rpe_rotation_rmse_deg": ref["rpe"]["rotation_rmse_deg"] if ref else None,
    }


def lacks(folder: RunFolder, dataset, summary: dict | None = None) -> list[str]:
    """What the run did without, one phrase each (empty: nothing is missing)."""
    out = []
    if dataset is not None and dataset.num_labelled() == 0:
        removed = (summary or {}).get("removed_moving_free_space")
        out.append("no labels: semantics off, " + (
            "moving objects not removed" if removed is None else
            f"moving objects removed by free-space test ({removed:,} returns)"))
    if folder.odometry is not None:
        odo = odometry_summary(folder)
        rounds = odo["refined_rounds"] if odo is not None else 0
        tried = odo is not None and odo["refinement_tried"]
        out.append(f"poses from {folder.odometry.upper()}, " + (
            f"refined against the map ({rounds} round{'s' * (rounds != 1)})" if rounds
            else "the map too rough to refine them" if tried
            else "not refined against the map"))
        if odo is not None and odo["ate_rmse_m"] is None:
            out.append("no reference trajectory: pose error not measured, eval refused")
    return out


def notes(folder: RunFolder, dataset, summary: dict | None = None) -> dict:
    """The keys the map summary gains: ``odometry`` (when estimated) and ``lacks``."""
    odo = odometry_summary(folder)
    return {**({"odometry": odo} if odo is not None else {}),
            "lacks": lacks(folder, dataset, summary)}

"""``panomap eval RUN --gt DATA/ground_truth`` and ``panomap baseline tsdf DATA``."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from panomap.commands.meshing import check_run, run_config

baseline_app = typer.Typer(help="Baselines scored by the same evaluation.", no_args_is_help=True)


def panomap_memory(run_dir: Path, scene) -> dict:
    """The map is the network's parameters; the replay points are listed separately."""
    xyz, ids = scene.map_points()
    return {
        "map_bytes": int(scene.model_bytes),
        "what": "scene model parameters (float32)",
        "scene_model_file_bytes": (Path(run_dir) / "scene_model.pt").stat().st_size,
        "replay_points": int(len(xyz)),
        "replay_points_bytes": int(xyz.nbytes + ids.nbytes),
    }


def nearest_map_point_miou(scene, gt_xyz, gt_ids, eval_cfg) -> dict:
    """A diagnostic next to the head's mIoU: the paper's colouring rule (label of the nearest
    labelled map point) at the same GT points; it needs the replay points, not just the model."""
    from panomap.eval.evaluate import label_subset
    from panomap.eval.semantic import miou
    from panomap.mesh.colour import nearest_labels

    xyz, ids = scene.map_points()
    idx = label_subset(gt_ids, eval_cfg)
    if len(idx) == 0 or len(xyz) == 0:
        return {"miou": None}
    out = miou(gt_ids[idx], nearest_labels(gt_xyz[idx], xyz, ids))
    out["label_source"] = "nearest labelled map point (replay memory)"
    return out


def evaluate_run(run_dir: Path, gt: Path, eval_cfg) -> dict:
    """Score RUN/mesh/scene.ply and the run's semantic head; writes RUN/metrics.json."""
    from panomap.errors import DataError
    from panomap.eval.evaluate import evaluate_map, write_json
    from panomap.eval.ground_truth import load_gt_points
    from panomap.mesh.ply import read_semantic_ply
    from panomap.scene import SceneMap

    check_run(run_dir)
    mesh_path = Path(run_dir) / "mesh" / "scene.ply"
    if not mesh_path.is_file():
        raise DataError(f"{mesh_path}: does not exist; run `panomap mesh {run_dir}` first.")
    t0 = time.perf_counter()
    scene = SceneMap.load(run_dir)
    mesh = read_semantic_ply(mesh_path)
    gt_xyz, gt_ids = load_gt_points(gt)
    out = evaluate_map(mesh["vertices"], mesh["faces"], gt_xyz, gt_ids, scene.semantics,
                       eval_cfg, panomap_memory(run_dir, scene),
                       "semantic head at the GT points")
    out["semantic_nearest_map_point"] = nearest_map_point_miou(scene, gt_xyz, gt_ids, eval_cfg)
    out["method"] = "panomap"
    out["eval_seconds"] = time.perf_counter() - t0
    write_json(Path(run_dir) / "metrics.json", out)
    return out


def print_results(results: dict[str, dict], title: str) -> None:
    from panomap.eval.table import comparison_table, per_class_table, prbonn_table

    con = Console(width=max(Console().width, 110))  # the tables need ~105 columns
    con.print(comparison_table(results, title))
    con.print(prbonn_table(results))
    con.print(per_class_table(results))


def eval_cmd(
    run_dir: Annotated[Path, typer.Argument(help="A run folder with mesh/scene.ply.")],
    gt: Annotated[Path, typer.Option("--gt", help="DATA/ground_truth of a simulated city.")],
    threshold_m: Annotated[
        float | None, typer.Option("--threshold-m", help="P/R/F threshold (default 0.5).")
    ] = None,
) -> None:
    """Evaluate a run: Chamfer, P/R/F (paper and PRBonn protocols), mIoU, map memory."""
    from panomap.config import with_overrides

    cfg = run_config(run_dir)
    if threshold_m is not None:  # validated: a copy with update= would take -1 m
        cfg = with_overrides(cfg, "--threshold-m", eval={"threshold_m": threshold_m})
    out = evaluate_run(run_dir, gt, cfg.eval)
    print_results({"panomap": out}, f"eval {run_dir}")
    near = out["semantic_nearest_map_point"].get("miou")
    if near is not None:
        Console().print(f"mIoU by the nearest labelled map point instead of the head: "
                        f"{100 * near:.2f} %")
    Console().print(f"wrote {Path(run_dir) / 'metrics.json'}")


def tsdf_cmd(
    data: Annotated[Path, typer.Argument(help="A dataset root (SemanticKITTI layout or folder).")],
    voxel_m: Annotated[float, typer.Option("--voxel-m", help="TSDF voxel size.")] = 0.1,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Output folder.")] = None,
    sequence: Annotated[str, typer.Option("--sequence", "-s")] = "00",
    config: Annotated[
        str | None,
        typer.Option("--config", "-c", help="Take keyframes/range/dynamics from this config."),
    ] = None,
    gt: Annotated[
        Path | None, typer.Option("--gt", help="Ground truth (default DATA/ground_truth).")
    ] = None,
) -> None:
    """Fuse the keyframes with Open3D's VoxelBlockGrid TSDF, mesh and evaluate it."""
    from panomap.baseline.run import run_tsdf_baseline
    from panomap.config import load_config
    from panomap.errors import ConfigError
    from panomap.runs import new_run_dir

    if voxel_m <= 0:
        raise ConfigError(f"--voxel-m must be positive, not {voxel_m:g}.")
    cfg = load_config(config or "cpu")  # the same default as `panomap map`
    out_dir = new_run_dir(out)
    gt_dir = gt if gt is not None else Path(data) / "ground_truth"
    res = run_tsdf_baseline(data, sequence, cfg, voxel_m, out_dir,
                            gt_dir if gt_dir.is_dir() else None)
    if res is not None:
        print_results({"tsdf": res}, f"TSDF {voxel_m:g} m")
    Console().print(f"wrote {out_dir}")


def register(app: typer.Typer) -> None:
    app.command("eval")(eval_cmd)
    baseline_app.command("tsdf")(tsdf_cmd)
    app.add_typer(baseline_app, name="baseline")

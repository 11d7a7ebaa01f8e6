"""The KISS-ICP ground-ring lock and its remedy, the per-scan quality and its warnings, RPE with
evo's conventions, and what `map` and `eval` say about a run on estimated poses."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import QUICK
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from panomap.cli import app, main
from panomap.config import Config, with_assignments
from panomap.io import open_dataset
from panomap.odometry.ground import ground_mask, thin
from panomap.odometry.kiss import estimate_poses
from panomap.odometry.metrics import reference_errors, rpe
from panomap.odometry.quality import StepQuality, quality_report, warnings
from panomap.run import Run, RunFolder
from panomap.run.odometry import map_alignment, read_trajectory


def _pose(yaw_deg: float, t) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("z", yaw_deg, degrees=True).as_matrix()
    m[:3, 3] = t
    return m


def test_ground_mask_takes_a_sloped_road_and_leaves_walls_and_cars():
    rng = np.random.default_rng(0)
    xy = rng.uniform(-20, 20, size=(4000, 2))
    road = np.c_[xy, -1.7 + 0.05 * xy[:, 0]]  # a 5 % hill: 2 m higher at x = 20 than at 0
    wall = np.c_[rng.uniform(-20, 20, 800), np.full(800, 8.0), rng.uniform(-1.0, 4.0, 800)]
    car = np.c_[rng.uniform(3, 7, 300), rng.uniform(-3, -1, 300), rng.uniform(-1.2, -0.2, 300)]
    mask = ground_mask(np.r_[road, wall, car])
    assert mask[:4000].mean() > 0.95
    assert mask[4000:].mean() < 0.05  # the wall's foot and the car's sides stay
    kept = thin(mask, 0.1)
    assert kept[~mask].all() and kept[mask].sum() == pytest.approx(0.1 * mask.sum(), abs=1)


def test_rpe_and_alignment_follow_evo():
    gt = np.stack([_pose(2.0 * i, [i, 0.1 * i * i, 0.0]) for i in range(12)])
    # A constant 0.05 m sideways error in every step (in the step's frame) and the whole
    # estimate in another frame: RPE is exactly 0.05 m per frame, and the alignment undoes the
    # frame (ATE alone then shows the drift).
    bias = _pose(0.0, [0.0, 0.05, 0.0])
    est = [gt[0]]
    for i in range(1, len(gt)):
        est.append(est[-1] @ np.linalg.inv(gt[i - 1]) @ gt[i] @ bias)
    frame = _pose(40.0, [100.0, -5.0, 3.0])
    est = frame @ np.stack(est)
    r = rpe(est, gt)
    assert r["pairs"] == 11
    assert r["translation_rmse_m"] == pytest.approx(0.05, abs=1e-9)
    assert r["rotation_rmse_deg"] == pytest.approx(0.0, abs=1e-6)
    assert rpe(est, gt, delta=2)["pairs"] == 5
    exact = reference_errors(frame @ gt, gt)
    np.testing.assert_allclose(np.asarray(exact["reference_from_estimate"]) @ frame, np.eye(4),
                               atol=1e-9)
    assert exact["ate_rmse_m"] < 1e-9 and reference_errors(est, gt)["ate_rmse_m"] > 0.05


def _step(scan, step, predicted, residual=0.05) -> StepQuality:
    return StepQuality(scan, step, predicted, 0.0, 0.0, residual, 100, 120, 0.8)


def test_warnings_name_a_stall_a_jump_and_a_residual_outlier():
    cfg = Config().odometry
    steps = [_step(0, 0.0, 0.0, float("nan")), _step(1, 0.8, 0.0), _step(2, 0.8, 0.8),
             _step(3, 0.05, 0.8), _step(4, 0.8, 0.05), _step(5, 2.0, 0.8),
             _step(6, 0.8, 0.8, residual=0.4), _step(7, 0.8, 0.8)]
    said = warnings(steps, cfg)
    assert any(w.startswith("scan 3:") and "stall" in w for w in said)
    assert any(w.startswith("scan 5:") and "jump" in w for w in said)
    assert any(w.startswith("scan 6: residual") for w in said)
    assert not any(w.startswith(("scan 1:", "scan 2:", "scan 7:")) for w in said)
    assert quality_report(steps, cfg)["flagged_scans"] == [3, 5, 6]
    # A car standing still is no fault, and neither is a stop after driving slowly.
    parked = [_step(0, 0, 0, float("nan"))] + [_step(i, 0.01, 0.01) for i in range(1, 6)]
    assert warnings(parked, cfg) == []
    # The first step has no motion model (zero velocity): it is judged against the second.
    locked = [_step(0, 0, 0, float("nan")), _step(1, 0.12, 0.0), _step(2, 0.8, 0.12)]
    assert any(w.startswith("scan 1:") and "stall" in w for w in warnings(locked, cfg))


def test_thinning_the_ground_unlocks_the_first_step(tiny_city):
    """KISS-ICP as it is under-estimates the first steps of the tiny city (seed 1: 0.46 m of
    0.70 m; on seed 0 0.13 m of 0.87 m); with the ground thinned (the default) they are right."""
    data = open_dataset(tiny_city)
    gt = np.linalg.inv(data.poses[0]) @ data.poses
    true_first = float(np.linalg.norm(gt[1, :3, 3]))
    plain = with_assignments(Config(), ["odometry.ground=keep"]).odometry
    q: list = []
    est = estimate_poses(data, plain, progress=False, quality=q)
    assert np.linalg.norm(est[1, :3, 3]) < 0.75 * true_first
    assert reference_errors(est, gt)["ate_rmse_m"] > 0.1
    q = []
    est = estimate_poses(data, Config().odometry, progress=False, quality=q)
    assert abs(np.linalg.norm(est[1, :3, 3]) - true_first) < 0.1
    assert reference_errors(est, gt)["ate_rmse_m"] < 0.08
    assert warnings(q, Config().odometry) == []
    assert [s.scan for s in q] == list(range(len(data)))
    assert all(s.correspondences > 0 and 0 < s.fitness <= 1 for s in q[1:])


@pytest.fixture(scope="module")
def quick_yaml(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "quick.yaml"
    path.write_text(yaml.safe_dump(QUICK))
    return path


def test_map_reports_the_poses_and_eval_aligns_them(tiny_city, quick_yaml, tmp_path):
    run = tmp_path / "run"
    res = CliRunner().invoke(app, ["map", str(tiny_city), "--odometry", "kiss-icp", "--config",
                                   str(quick_yaml), "--out", str(run)])
    assert res.exit_code == 0, res.output
    assert "odometry warnings" in res.output and "pose error vs the data's poses" in res.output
    quality = json.loads((run / "odometry_quality.json").read_text())
    assert [s["scan"] for s in quality["steps"]] == [0, 1, 2]
    assert quality["reference"]["ate_rmse_m"] < 0.1 and quality["warnings"] == []
    assert (run / "odometry.png").stat().st_size > 10_000  # the trajectory beside the truth
    summary = json.loads((run / "map_summary.json").read_text())
    assert summary["odometry"]["ate_rmse_m"] == quality["reference"]["ate_rmse_m"]
    # QUICK's 8-iteration map is too rough: refinements would move the poses by decimetres, so
    # every one is refused, the poses stay KISS-ICP's and the summary says so.
    assert summary["lacks"] == ["poses from KISS-ICP, the map too rough to refine them"]
    assert quality["refinement"] == [{"round": 1, "largest_refinement_m": 0.0,
                                      "scans_moved": 0, "stopped": "no pose was refined"}]
    # The alignment takes the run's trajectory onto the data's poses.
    align = map_alignment(RunFolder(run))["gt_from_map"]
    est, truth = read_trajectory(RunFolder(run)), open_dataset(tiny_city).poses[:3]
    assert np.abs((align @ est)[:, :3, 3] - truth[:, :3, 3]).max() < 0.1
    res = CliRunner().invoke(app, ["mesh", str(run), "-q"])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(app, ["eval", str(run), "--set", "eval.num_sample_points=20000"])
    assert res.exit_code == 0, res.output
    assert "after aligning its trajectory to the data's poses" in " ".join(res.output.split())
    metrics = Run.open(run).read_json(run / "metrics.json")
    np.testing.assert_allclose(metrics["alignment"]["gt_from_map"], align)


def test_eval_of_unposed_odometry_is_refused_and_the_summary_says_why(tiny_city, quick_yaml,
                                                                        tmp_path, capsys):
    data = tmp_path / "bare"
    shutil.copytree(tiny_city / "sequences", data / "sequences")
    (data / "sequences" / "00" / "poses.txt").unlink()
    for labels in (data / "sequences" / "00" / "labels").iterdir():
        labels.unlink()
    run = tmp_path / "run"
    res = CliRunner().invoke(app, ["map", str(data), "--odometry", "kiss-icp", "--config",
                                   str(quick_yaml), "--out", str(run), "-q"])
    assert res.exit_code == 0, res.output
    lacks = json.loads((run / "map_summary.json").read_text())["lacks"]
    assert lacks[0].startswith("no labels: semantics off, moving objects removed by free-space "
                               "test (")
    assert json.loads((run / "map_summary.json").read_text())["removed_moving_free_space"] > 0
    assert "poses from KISS-ICP, the map too rough to refine them" in lacks
    assert any(x.startswith("no reference trajectory") for x in lacks)
    assert "reference" not in json.loads((run / "odometry_quality.json").read_text())
    with pytest.raises(SystemExit) as exc:
        main(["eval", str(run), "--gt", str(tiny_city / "ground_truth")])
    assert exc.value.code == 2
    said = " ".join(capsys.readouterr().err.split())
    assert "no reference trajectory" in said and "Traceback" not in said

"""KISS-ICP poses for unposed scans: the metrics, the estimate on the tiny city against its true
poses, `map --odometry kiss-icp` end to end (folder and recording), later stages on the run's
poses, and non-convergence."""

from __future__ import annotations

import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from helpers import QUICK, rigid
from typer.testing import CliRunner

from panomap.cli import app, main
from panomap.config import Config
from panomap.errors import DataError
from panomap.io import open_dataset
from panomap.io.poses import read_kitti_poses, read_tum_poses
from panomap.odometry.kiss import estimate_poses
from panomap.odometry.metrics import ate_rmse_m, pose_errors, umeyama_se3
from panomap.run import Run, RunFolder
from panomap.run.odometry import read_trajectory
from panomap.run.view import trajectory


def test_umeyama_and_ate_undo_a_rigid_motion():
    rng = np.random.default_rng(0)
    gt = np.stack([rigid(rng.normal(size=3) * 0.1, [i, 0.3 * i ** 1.5, 0.1 * i])
                   for i in range(20)])
    moved = rigid([0.1, -0.2, 0.7], [5.0, -3.0, 1.0]) @ gt
    align = umeyama_se3(moved[:, :3, 3], gt[:, :3, 3])
    np.testing.assert_allclose(align @ moved[0], gt[0], atol=1e-9)
    assert ate_rmse_m(moved, gt) < 1e-9
    # On a straight drive in 0.5 m steps, a 1 % scale error in the motion is a 1 % relative
    # translation error over 5 m and 1 % drift at the end.
    line = np.stack([rigid([0, 0, 0], [0.5 * i, 0, 0]) for i in range(30)])
    stretched = line.copy()
    stretched[:, :3, 3] *= 1.01
    err = pose_errors(stretched, line, lengths_m=(5.0,))
    assert err["relative"][0]["translation_pct"] == pytest.approx(1.0, abs=0.05)
    assert err["end_point_drift_pct"] == pytest.approx(1.0, abs=0.05)


@pytest.fixture(scope="module")
def unposed(tiny_city, tmp_path_factory) -> Path:
    """The tiny city's scans and labels with poses.txt removed."""
    root = tmp_path_factory.mktemp("unposed") / "city"
    shutil.copytree(tiny_city / "sequences", root / "sequences")
    (root / "sequences" / "00" / "poses.txt").unlink()
    return root


def test_kiss_icp_tracks_the_true_trajectory(unposed, tiny_city):
    gt = open_dataset(tiny_city).poses
    scans = open_dataset(unposed, require_poses=False)
    est = estimate_poses(scans, Config().odometry, progress=False)
    err = pose_errors(est, gt)
    # The car drives 6 m; poses left at the start would be metres off, and KISS-ICP without
    # the ground thinned is 0.17 m off (its first steps lock short: test_odometry_quality.py).
    assert err["trajectory_m"] > 5.0
    assert err["ate_rmse_m"] < 0.05
    assert err["end_point_error_m"] < 0.15


def test_map_with_kiss_icp_writes_kitti_and_tum_poses(unposed, tmp_path):
    cfg = tmp_path / "quick.yaml"
    cfg.write_text(yaml.safe_dump(QUICK))  # maps the first 3 scans
    run = tmp_path / "run"
    res = CliRunner().invoke(app, ["map", str(unposed), "--odometry", "kiss-icp", "--config",
                                   str(cfg), "--out", str(run), "-q"])
    assert res.exit_code == 0, res.output
    kitti = read_kitti_poses(run / "poses_kitti.txt")
    times, tum = read_tum_poses(run / "poses_tum.txt")
    assert len(kitti) == 3 and (run / "scene_model.safetensors").is_file()
    np.testing.assert_allclose(tum, kitti, atol=1e-6)
    np.testing.assert_allclose(times, [0.0, 0.1, 0.2])
    np.testing.assert_array_equal(kitti[0], np.eye(4))  # no poses in the data: starts at I
    # The run records that its map used these poses, and hands them to every later stage:
    # the data have no poses.txt at all, so opening them as they are would fail.
    assert Run.open(run).read_json(run / "run.json")["poses"] == "kiss-icp"
    ds = Run.open(run).dataset()
    np.testing.assert_array_equal(ds.poses, read_trajectory(RunFolder(run)))
    np.testing.assert_allclose(ds.poses, kitti, atol=1e-9, rtol=0)
    assert len(ds) == 3 and ds[2].has_labels


def test_later_stages_use_the_runs_estimated_poses(tiny_city, tmp_path, monkeypatch):
    """After `map --odometry kiss-icp` on data that carry poses of their own, `instances`, the
    viewer's trajectory and a resumed `map` read the run's estimate, not the data's poses."""
    cfg = tmp_path / "quick.yaml"
    cfg.write_text(yaml.safe_dump(QUICK))
    run = tmp_path / "run"
    res = CliRunner().invoke(app, ["map", str(tiny_city), "--odometry", "kiss-icp", "--config",
                                   str(cfg), "--out", str(run), "-q"])
    assert res.exit_code == 0, res.output
    est, truth = read_trajectory(RunFolder(run)), open_dataset(tiny_city).poses[:3]
    assert np.abs(est[1:, :3, 3] - truth[1:, :3, 3]).max() > 1e-3  # the estimate is not the data
    assert Run.open(run).odometry == "kiss-icp"

    import panomap.instance.pipeline as pipeline

    seen = {}

    def fake_instances(files, dataset, *args, **kwargs):  # files: the run's RunFolder
        seen["poses"] = np.array([dataset[i].pose for i in range(len(dataset))])
        return SimpleNamespace(completed=[], skipped_sparse=[], failed=[],
                               scene_mesh_used=False, panoptic_path=files.panoptic_path,
                               fit_cpu_s={})

    monkeypatch.setattr(pipeline, "run_instances", fake_instances)
    res = CliRunner().invoke(app, ["instances", str(run), "-q"])
    assert res.exit_code == 0, res.output
    np.testing.assert_array_equal(seen["poses"], est)
    positions, _ = trajectory(Run.open(run).dataset(), 2, None)
    np.testing.assert_array_equal(positions, est[:, :3, 3])
    # A resume without --odometry goes on with the run's poses (it would fail on the data's:
    # the map's bounds were set by the estimate), and leaves the record as it was.
    before = (run / "poses_kitti.txt").read_bytes()
    res = CliRunner().invoke(app, ["map", str(tiny_city), "--out", str(run), "--resume", "-q"])
    assert res.exit_code == 0, res.output
    assert (run / "poses_kitti.txt").read_bytes() == before
    assert Run.open(run).odometry == "kiss-icp"


def test_a_run_json_naming_unknown_poses_is_refused(tmp_path):
    run = Run.create(tmp_path / "run", data=tmp_path)
    info = run.read_json(run.run_json)
    assert info["poses"] == "data" and run.odometry is None
    run.write_json(run.run_json, info | {"poses": "gps"})
    with pytest.raises(DataError, match="says the map used poses from 'gps'"):
        run.dataset()


def test_map_a_recording_without_tf_through_kiss_icp(tiny_city, tmp_path):
    from panomap.io.bag_writer import Messages, RecordingWriter, Stamped

    kitti = open_dataset(tiny_city)
    msgs = Messages(ros1=False, mcap=True)
    out = RecordingWriter(tmp_path / "notf.mcap", "mcap", msgs)
    for i in range(3):
        s = kitti[i]
        out.write("/points", "sensor_msgs/msg/PointCloud2", int((1 + 0.1 * i) * 1e9),
                  msgs.cloud(Stamped(s.points, s.remission, s.pose, 1 + 0.1 * i), "lidar"))
    out.close()
    cfg = tmp_path / "quick.yaml"
    cfg.write_text(yaml.safe_dump(QUICK))
    res = CliRunner().invoke(app, ["map", str(tmp_path / "notf.mcap"), "--odometry", "kiss-icp",
                                   "--config", str(cfg), "--out", str(tmp_path / "run"), "-q"])
    assert res.exit_code == 0, res.output
    est = read_kitti_poses(tmp_path / "run" / "poses_kitti.txt")
    truth = np.linalg.inv(kitti.poses[0]) @ kitti.poses[:3]
    np.testing.assert_allclose(est[:, :3, 3], truth[:, :3, 3], atol=0.5)


@pytest.mark.parametrize(("setting", "message"), [
    ("odometry.max_correction_m=0.001", "KISS-ICP did not converge on scan 1"),
    ("odometry.min_points=100000000", "KISS-ICP cannot register scan 0"),
])
def test_kiss_icp_failure_is_one_sentence(unposed, tmp_path, capsys, setting, message):
    with pytest.raises(SystemExit) as exc:
        main(["map", str(unposed), "--odometry", "kiss-icp", "--set", setting, "--max-scans", "3",
              "--out", str(tmp_path / "run"), "-q"])
    assert exc.value.code == 2
    err = " ".join(capsys.readouterr().err.split())
    assert message in err and "Traceback" not in err

"""`panomap demo` end to end on the tiny city with a fast config, and the CLI's error path."""

from __future__ import annotations

import json

import numpy as np
import pytest

from panomap.cli import main
from panomap.demo import run_demo
from panomap.mesh.ply import read_semantic_ply

# cpu.yaml, shortened so that the whole pipeline fits the test budget; the demo uses it as is.
FAST = {
    "train": {"iterations_per_keyframe": 3, "final_iterations": 60},
    "mesh": {"resolution_m": 0.4},
    "eval": {"num_sample_points": 100_000, "miou_max_points": 50_000},
    "instance": {"fit_iterations": 10, "grid_resolution": 24},
}


@pytest.mark.slow
def test_demo_runs_end_to_end_on_tiny(tiny_city, tmp_path):
    run = tmp_path / "run"
    s = run_demo(out=run, preset="tiny", data=tiny_city, overrides=FAST, tsdf_voxel_m=0.2)
    for name in ("config.yaml", "scene_model.safetensors", "mesh/scene.ply", "metrics.json",
                 "mesh/panoptic.ply", "tsdf/mesh/scene.ply", "tsdf/metrics.json", "demo.json"):
        assert (run / name).is_file(), name
    for png in ("render_panomap.png", "render_panoptic.png", "render_tsdf.png"):
        assert 5_000 < (run / png).stat().st_size < 300_000
    m = json.loads((run / "metrics.json").read_text())
    # Loose floors for a 60-iteration map: a real surface and real labels, not the targets.
    assert m["paper"]["fscore"] > 0.5 and m["paper"]["num_pred"] == 100_000
    assert m["semantic"]["miou"] > 0.3 and "road" in m["semantic"]["per_class"]
    assert set(m["prbonn"]["by_threshold"]) == {"0.1", "0.2"}
    for scored in (m, s["tsdf"]):  # the baseline is scored against the GT mesh the same way
        assert set(scored["surface"]["by_threshold"]) == {"0.05", "0.1", "0.2"}
        assert 0.3 < scored["surface"]["by_threshold"]["0.2"]["precision"] <= 1.0
        assert "road" in scored["surface"]["per_class"]
    assert s["tsdf"]["memory"]["map_bytes"] > m["memory"]["map_bytes"] > 0
    assert s["instances"]["completed"] >= 1 and s["instances"]["failed"] == 0
    # What the README's figures say the demo ran on (benchmarks/readme_figures.py --run).
    assert s["machine"]["cores"] >= 1 and s["machine"]["load_average_end"] >= 0.0
    mesh = read_semantic_ply(run / "mesh" / "scene.ply")
    assert len(mesh["faces"]) > 1000
    assert {9, 13} <= set(np.unique(mesh["semantic"]).tolist())  # road and building


def test_cli_reports_a_missing_run_in_one_sentence(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["mesh", str(tmp_path / "nope")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "nope: run folder does not exist" in err and "Traceback" not in err


def test_a_failed_demo_leaves_no_empty_latest(tmp_path):
    from panomap.errors import DataError

    base = tmp_path / "results"
    earlier = base / "earlier"
    earlier.mkdir(parents=True)
    (base / "latest").symlink_to("earlier")
    with pytest.raises(DataError):
        run_demo(preset="tiny", data=tmp_path / "no-such-data", base=base, render=False)
    assert sorted(p.name for p in base.iterdir()) == ["earlier", "latest"]
    assert (base / "latest").resolve() == earlier.resolve()


def test_demo_resume_without_out_continues_latest(tmp_path):
    from panomap.demo import resume_target

    base = tmp_path / "results"
    (base / "2026-12-16_10-00-00").mkdir(parents=True)
    (base / "latest").symlink_to("2026-12-16_10-00-00")
    assert resume_target(None, base) == (base / "2026-12-16_10-00-00").resolve()
    assert resume_target(tmp_path / "x", base) == tmp_path / "x"

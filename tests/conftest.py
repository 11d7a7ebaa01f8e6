"""Shared fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

KITTI_MINI = Path(__file__).resolve().parents[2] / "shared" / "data" / "semantickitti_seq00_mini"


@pytest.fixture(scope="session")
def kitti_mini() -> Path:
    """The 6 real KITTI seq-00 scans in ../shared (3 labelled). A clone without ../shared skips
    the real-data tests, saying why (pytest -ra lists the reason)."""
    if not KITTI_MINI.is_dir():
        pytest.skip(f"real KITTI data not found at {KITTI_MINI} (the real-data tests need the "
                    "../shared checkout next to this one)")
    return KITTI_MINI


@pytest.fixture()
def kitti_copy(kitti_mini: Path, tmp_path: Path) -> Path:
    """A writable copy of frames 0-2 of the real sequence (all labelled), to break in tests.

    Returns the dataset root; the sequence is ``root/sequences/00``.
    """
    import shutil

    src = kitti_mini / "sequences" / "00"
    dst = tmp_path / "kitti" / "sequences" / "00"
    (dst / "velodyne").mkdir(parents=True)
    (dst / "labels").mkdir()
    for i in range(3):
        shutil.copyfile(src / "velodyne" / f"{i:06d}.bin", dst / "velodyne" / f"{i:06d}.bin")
        shutil.copyfile(src / "labels" / f"{i:06d}.label", dst / "labels" / f"{i:06d}.label")
    shutil.copyfile(src / "calib.txt", dst / "calib.txt")
    for name in ("poses.txt", "times.txt"):
        lines = (src / name).read_text().splitlines()[:3]
        (dst / name).write_text("\n".join(lines) + "\n")
    return tmp_path / "kitti"


@pytest.fixture(scope="session")
def tiny_city(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny simulated city (``panomap simulate --preset tiny --seed 1``), built once per session.

    Returns the dataset root: ``root/sequences/00`` (SemanticKITTI) and ``root/ground_truth``.
    """
    from panomap.sim import simulate

    return simulate("tiny", 1, tmp_path_factory.mktemp("tiny_city"))


# The viewer tests' run: cpu.yaml cut short (as tests/test_demo.py's FAST), mapped, meshed and
# completed once per session.
VIEWER_FAST = {
    "train": {"iterations_per_keyframe": 3, "final_iterations": 40, "num_threads": 1},
    "mesh": {"resolution_m": 0.4},
    "instance": {"fit_iterations": 10, "grid_resolution": 24},
}


@pytest.fixture(scope="session")
def viewer_run(tiny_city: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny run with every layer the viewer shows: mesh, panoptic cars, loss history, and the
    data it was made from (so the trajectory)."""
    from panomap.config import load_config, with_overrides
    from panomap.run import Run

    cfg = with_overrides(load_config("cpu"), "viewer test", **VIEWER_FAST)
    run = Run.create(tmp_path_factory.mktemp("viewer") / "run", cfg, data=tiny_city)
    run.train(progress=False)
    run.mesh(progress=False)
    run.complete_instances(progress=False)
    return run.root


@pytest.fixture(scope="session")
def street_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real run folder: the synthetic street mapped with 2 + 2 iterations (the fuzz tests'
    source of a valid scene model and checkpoint), built once per session."""
    import torch
    from helpers import StreetDataset, small_config

    from panomap.run import Run
    from panomap.scene.trainer import Trainer

    run = Run.create(tmp_path_factory.mktemp("street_run") / "run", small_config(2, 2),
                     latest=False)
    Trainer(run.config, StreetDataset(num_scans=2, beams=8, azimuths=90), run.root,
            torch.device("cpu")).run(False)
    return run.root

"""Run folders: one per run, even for runs started in the same second; latest follows; a run
records the config and the data it was made from and refuses to be trained over."""

from __future__ import annotations

import pytest

from panomap.config import load_config
from panomap.errors import DataError
from panomap.run import Run


def test_runs_in_the_same_second_get_their_own_folders(tmp_path):
    base = tmp_path / "results"
    runs = [Run.create(None, base=base).root for _ in range(3)]
    assert len({r.resolve() for r in runs}) == 3
    assert all(r.is_dir() and r.parent == base for r in runs)
    assert (base / "latest").resolve() == runs[-1].resolve()
    assert sorted(p.name for p in base.iterdir() if p.name.startswith(".")) == []


def test_latest_stays_when_asked(tmp_path):
    base = tmp_path / "results"
    first = Run.create(None, base=base).root
    Run.create(None, base=base, latest=False, prefix="tsdf-")
    assert (base / "latest").resolve() == first.resolve()


def test_given_folder_is_used_and_config_round_trips(tmp_path):
    cfg = load_config("cpu")
    run = Run.create(tmp_path / "a" / "b", cfg)
    assert run.root == tmp_path / "a" / "b" and run.root.is_dir()
    assert load_config(run.config_path) == cfg == Run.open(run.root).config


def test_a_fresh_run_records_its_data(tmp_path, tiny_city):
    run = Run.create(tmp_path / "run", data=tiny_city)
    assert Run.open(run.root).data_path == tiny_city.resolve()
    assert len(run.dataset()) > 0
    assert run.ground_truth() == tiny_city.resolve() / "ground_truth"


def test_a_run_without_recorded_data_says_so(tmp_path):
    run = Run.create(tmp_path / "run")
    with pytest.raises(DataError, match="which data"):
        run.dataset()
    with pytest.raises(DataError, match="--gt"):
        run.ground_truth()


def test_a_trained_run_is_not_overwritten_unless_asked(tmp_path):
    run = Run.create(tmp_path / "run")
    run.scene_model.write_bytes(b"model")
    (run.root / "mesh").mkdir()
    run.mesh_path.write_bytes(b"mesh")
    with pytest.raises(DataError, match="--overwrite"):
        Run.create(run.root)
    Run.create(run.root, overwrite=True)
    assert not run.scene_model.exists() and not run.mesh_path.exists()
    assert run.config_path.is_file()

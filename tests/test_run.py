"""Run folders: one per run, even for runs started in the same second; latest follows."""

from __future__ import annotations

from panomap.config import load_config
from panomap.runs import new_run_dir, write_resolved_config


def test_runs_in_the_same_second_get_their_own_folders(tmp_path):
    base = tmp_path / "results"
    runs = [new_run_dir(None, base) for _ in range(3)]
    assert len({r.resolve() for r in runs}) == 3
    assert all(r.is_dir() and r.parent == base for r in runs)
    assert (base / "latest").resolve() == runs[-1].resolve()
    assert sorted(p.name for p in base.iterdir() if p.name.startswith(".")) == []


def test_given_folder_is_used_and_config_round_trips(tmp_path):
    run = new_run_dir(tmp_path / "a" / "b")
    assert run == tmp_path / "a" / "b" and run.is_dir()
    cfg = load_config("cpu")
    assert load_config(write_resolved_config(run, cfg)) == cfg

"""Run folders under stress: a changed config on --resume, a second writer, a full disk."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from helpers import mapped_street

from panomap.errors import ConfigError
from panomap.runlock import LOCK_NAME, StaleLockWarning, run_lock
from panomap.scene.checkpoint import CHECKPOINT_NAME, load_state

PANOMAP = [sys.executable, "-m", "panomap.cli"]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> tuple[Path, Path]:
    """(data, run): a tiny street mapped to the end with 2 + 2 iterations."""
    return mapped_street(tmp_path_factory.mktemp("security_run"), mesh=False)


def _edit_config(run: Path, section: str, key: str, value) -> dict:
    path = run / "config.yaml"
    doc = yaml.safe_load(path.read_text())
    old = doc[section][key]
    doc[section][key] = value
    path.write_text(yaml.safe_dump(doc))
    return {"section": section, "key": key, "value": old}


def test_resume_refuses_a_changed_config_and_force_overrides(finished_run, capsys):
    from panomap.cli import main

    data, run = finished_run
    for section, key, value in (("sampling", "surface_points_per_iter", 512),
                                ("loss", "eikonal_weight", 0.5),
                                ("model", "hidden_dim", 32), ("train", "learning_rate", 1e-2)):
        undo = _edit_config(run, section, key, value)
        with pytest.raises(SystemExit) as done:
            main(["map", str(data), "--out", str(run), "--resume", "-q"])
        err = capsys.readouterr().err.replace("\n", "")
        assert done.value.code == 2 and f"'{section}.{key}'" in err and "--force" in err, err
        assert "Traceback" not in err
        _edit_config(run, **undo)
    # How a run executes (device, threads) may change on resume without --force.
    _edit_config(run, "train", "device", "auto")
    with pytest.raises(SystemExit) as done:
        main(["map", str(data), "--out", str(run), "--resume", "-q"])
    assert done.value.code == 0
    _edit_config(run, "loss", "eikonal_weight", 0.5)
    with pytest.raises(SystemExit) as done:
        main(["map", str(data), "--out", str(run), "--resume", "--force", "-q"])
    assert done.value.code == 0
    _edit_config(run, "loss", "eikonal_weight", 1.0)


def test_a_second_live_writer_is_refused_and_a_dead_ones_lock_is_taken_over(tmp_path):
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(f"""
            import sys, time
            from panomap.runlock import run_lock
            with run_lock({str(tmp_path)!r}):
                print("held", flush=True)
                time.sleep(600)  # killed below; long enough for a starved test
        """)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(ConfigError, match=f"is being written by process {holder.pid}"), \
                run_lock(tmp_path):
            pass
    finally:
        holder.kill()  # kill -9: the lock file stays behind with the dead PID in it
        holder.wait()
    assert (tmp_path / LOCK_NAME).read_text().strip() == str(holder.pid)
    with pytest.warns(StaleLockWarning, match=f"left by process {holder.pid}"), \
            run_lock(tmp_path):
        assert (tmp_path / LOCK_NAME).read_text().strip() == str(os.getpid())
    assert (tmp_path / LOCK_NAME).read_text() == ""  # released cleanly: nothing to warn about
    with run_lock(tmp_path):
        pass


def test_a_full_disk_fails_the_checkpoint_in_one_sentence_and_keeps_the_old_one(finished_run):
    data, run = finished_run
    before = (run / CHECKPOINT_NAME).read_bytes()
    limit = len(before) // 2  # room for the small files, not for a new checkpoint

    def small_disk():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    res = subprocess.run([*PANOMAP, "map", str(data), "--out", str(run), "--resume", "--force",
                          "-q"], preexec_fn=small_disk, capture_output=True, text=True)
    err = " ".join(res.stderr.split())
    assert res.returncode == 2, res.stderr
    assert f"{CHECKPOINT_NAME}: could not be written because the file-size limit" in err
    assert "Traceback" not in err and err.count(". ") == 0  # one sentence
    assert (run / CHECKPOINT_NAME).read_bytes() == before
    assert load_state(run / CHECKPOINT_NAME)["next_keyframe"] == 2
    assert not list(run.glob("*.tmp*"))

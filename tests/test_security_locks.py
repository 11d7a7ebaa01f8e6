"""One lock for every stage that writes to a run: while another process holds RUN/.panomap.lock,
mesh, instances, eval, render and convert-legacy refuse in one sentence and write nothing; a
lock file that is a link or a folder is one sentence too."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from helpers import mapped_street

from panomap.errors import DataError
from panomap.runlock import LOCK_NAME, run_lock

PANOMAP = [sys.executable, "-m", "panomap.cli"]


@pytest.fixture(scope="module")
def meshed(tmp_path_factory) -> Path:
    """A tiny street mapped (2 + 2 iterations) and meshed, with its data beside it."""
    return mapped_street(tmp_path_factory.mktemp("locks"))[1]


def _snapshot(run: Path) -> dict[str, bytes]:
    return {str(p.relative_to(run)): p.read_bytes() for p in sorted(run.rglob("*"))
            if p.is_file() and p.name != LOCK_NAME}


STAGES = [["mesh"], ["instances"], ["eval"], ["render"], ["render", "--panoptic"],
          ["convert-legacy"]]


@pytest.mark.parametrize("stage", STAGES, ids=" ".join)
def test_every_writing_stage_refuses_a_run_another_process_is_writing(meshed, stage):
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(f"""
            import time
            from panomap.runlock import run_lock
            with run_lock({str(meshed)!r}):
                print("held", flush=True)
                time.sleep(600)  # killed below
        """)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        before = _snapshot(meshed)
        res = subprocess.run([*PANOMAP, stage[0], str(meshed), *stage[1:]],
                             capture_output=True, text=True, timeout=300)
        err = " ".join(res.stderr.split())
        assert res.returncode == 2, res.stderr
        assert f"is being written by process {holder.pid}" in err, err
        assert "Traceback" not in err
        assert _snapshot(meshed) == before
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.parametrize("kind", ["link", "folder"])
def test_a_lock_file_that_is_a_link_or_a_folder_is_one_sentence(tmp_path, kind):
    run = tmp_path / "run"
    run.mkdir()
    victim = tmp_path / "victim"
    victim.write_text("keep me\n")
    if kind == "link":
        (run / LOCK_NAME).symlink_to(victim)
    else:
        (run / LOCK_NAME).mkdir()
    with pytest.raises(DataError, match=rf"{LOCK_NAME}: is a {kind}, not the run's lock file"), \
            run_lock(run):
        pass
    assert victim.read_text() == "keep me\n"


def test_mesh_on_a_run_whose_lock_is_a_folder_exits_2(meshed, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(meshed, run)
    (run / LOCK_NAME).unlink(missing_ok=True)
    (run / LOCK_NAME).mkdir()
    res = subprocess.run([*PANOMAP, "mesh", str(run), "-q"], capture_output=True, text=True)
    err = " ".join(res.stderr.split())
    assert res.returncode == 2 and "is a folder" in err and "Traceback" not in err, res.stderr

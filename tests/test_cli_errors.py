"""Impossible CLI options stop with one sentence and exit 2, before any work starts."""

from __future__ import annotations

import pytest

from panomap.cli import main


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["baseline", "tsdf", "DATA", "--voxel-m", "0"], "--voxel-m must be positive"),
        (["map", "DATA", "--resume", "RUN", "--max-scans", "3"], "drop --config, --out and"),
    ],
)
def test_impossible_options_exit_2_with_one_sentence(tmp_path, capsys, argv, needle):
    argv = [str(tmp_path / a) if a in ("DATA", "RUN") else a for a in argv]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err

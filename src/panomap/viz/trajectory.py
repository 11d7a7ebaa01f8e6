"""The estimated trajectory seen from above, against the reference when there is one:
``RUN/odometry.png`` (``map --odometry``), with the scans that earned a warning marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panomap.io.atomic import atomic_write


def plot_trajectory(est: np.ndarray, out_png: Path, reference: np.ndarray | None = None,
                    reference_from_estimate: np.ndarray | None = None,
                    flagged: tuple[int, ...] = (), title: str = "") -> Path:
    """x-y of ``est`` (N, 4, 4), moved by ``reference_from_estimate`` into the reference's
    frame when given (the ATE's alignment), beside ``reference``; ``flagged`` scans are ringed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xyz = np.asarray(est, np.float64)[:, :3, 3]
    if reference_from_estimate is not None:
        a = np.asarray(reference_from_estimate, np.float64)
        xyz = xyz @ a[:3, :3].T + a[:3, 3]
    fig, ax = plt.subplots(figsize=(6, 5))
    if reference is not None:
        ref = np.asarray(reference, np.float64)[:, :3, 3]
        ax.plot(ref[:, 0], ref[:, 1], "-", color="0.6", lw=3, label="reference (data's poses)")
    ax.plot(xyz[:, 0], xyz[:, 1], ".-", color="tab:blue", ms=3, lw=1,
            label="estimate" + (" (SE(3)-aligned)" if reference_from_estimate is not None else ""))
    bad = [i for i in flagged if 0 <= i < len(xyz)]
    if bad:
        ax.plot(xyz[bad, 0], xyz[bad, 1], "o", mfc="none", mec="tab:red", ms=9,
                label="scans with a warning")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_write(Path(out_png), lambda tmp: fig.savefig(tmp, format="png", dpi=90), ".png")
    plt.close(fig)
    return Path(out_png)

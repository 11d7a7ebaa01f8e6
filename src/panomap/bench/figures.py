"""One PNG per table (matplotlib, Agg): bars of ours, the paper's values as black markers."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panomap.bench.tables import Table
from panomap.io.atomic import atomic_write


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _num(x) -> float:
    return float(x) if isinstance(x, int | float) else np.nan


def _bars(ax, t: Table, metric: str, log: bool = False) -> None:
    col = t.columns.index(metric)
    labels = ["\n".join(str(c) for c in r[: t.label_columns]) for r in t.rows]
    ours = [_num(r[col]) for r in t.rows]
    x = np.arange(len(labels))
    ax.bar(x, ours, color="tab:blue", label="ours")
    keys = ["|".join(str(c) for c in r[: t.label_columns]) for r in t.rows]
    paper = [_num(t.paper.get((k, metric))) for k in keys]
    if not all(np.isnan(paper)):
        ax.plot(x, paper, "k_", markersize=18, markeredgewidth=2, label="paper (KITTI)")
        ax.legend(fontsize=7)
    crowded = len(labels) >= 6 or max((len(lb) for lb in labels), default=0) > 12
    ax.set_xticks(x, labels, fontsize=7, rotation=25 if crowded else 0,
                  ha="right" if crowded else "center")
    ax.set_title(metric, fontsize=9)
    # A log axis with no positive value (nothing finished yet: --tables-only on a fresh folder)
    # makes matplotlib raise at savefig.
    if log and np.any(np.nan_to_num(np.r_[ours, paper], nan=0.0) > 0):
        ax.set_yscale("log")


def quality_figure(t: Table, path: Path, metrics: list[str], log_first: bool = True) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 3.6))
    for i, (ax, m) in enumerate(zip(np.atleast_1d(axes), metrics, strict=True)):
        _bars(ax, t, m, log=log_first and i == 0)
    return _save(plt, fig, t, path)


def _save(plt, fig, t: Table, path: Path) -> Path:
    fig.suptitle(t.title, fontsize=10)
    fig.tight_layout()
    # A killed bench must not leave a PNG cut short under the final name.
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return path


def memory_figure(t: Table, growth: Table | None, path: Path) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(1, 2 if growth else 1, figsize=(10 if growth else 5, 3.8))
    axes = np.atleast_1d(axes)
    _bars(axes[0], t, "map + prior (MB)", log=True)
    if growth is not None:
        ax = axes[1]
        scans = [r[0] for r in growth.rows]
        for col, style in (("TSDF (MB)", "o-"), ("panomap cpu (MB)", "s-"),
                           ("panomap cpu_fourier (MB)", "s-."),
                           ("panomap paper (MB)", "s--"), ("panomap authors (MB)", "s:"),
                           ("SIREN (MB)", "^-"), ("replay cpu.yaml (MB)", "x--"),
                           ("replay unbounded (MB)", "x:")):
            c = growth.columns.index(col)
            ax.plot(scans, [_num(r[c]) for r in growth.rows], style, label=col[:-5])
        ax.set_xlabel("scans")
        ax.set_ylabel("MB")
        ax.set_yscale("log")
        ax.legend(fontsize=7)
        ax.set_title("memory vs scans", fontsize=9)
    return _save(plt, fig, t, path)


def write_figures(tables: list[Table], out: Path) -> list[Path]:
    by = {t.name: t for t in tables}
    out = Path(out)
    paths = [quality_figure(by["I"], out / "table1.png", ["CD (m^2)", "mIoU (%)", "F@0.5 (%)"]),
             quality_figure(by["II"], out / "table2.png", ["CD (m^2)", "mIoU (%)", "F@0.5 (%)"]),
             memory_figure(by["III"], by.get("III-growth"), out / "table3.png"),
             quality_figure(by["IV-paper"], out / "table4.png",
                            ["CD (m^2)", "P (%)", "R (%)", "F (%)"])]
    return paths

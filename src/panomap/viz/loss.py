"""The loss history of a training run and its plot: ``RUN/loss.json`` and ``RUN/loss.png``.

:class:`LossHistory` is a trainer callback (``callable(event, trainer, terms)``, see
``Trainer.callbacks``) that keeps every step's loss terms; :meth:`panomap.Run.train` attaches one
to every run, and the live viewer draws the same numbers.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from panomap.config import LossConfig
from panomap.io.atomic import atomic_write, atomic_write_text

TERMS = ("eik", "surf", "normal", "off", "sem")


class LossHistory:
    """Every step's loss terms and their weighted total; ``save`` writes loss.json and loss.png.

    A resumed run continues the history it finds in ``RUN/loss.json``.
    """

    def __init__(self, json_path: Path, png_path: Path, loss_cfg: LossConfig):
        self.json_path, self.png_path = Path(json_path), Path(png_path)
        w = loss_cfg
        self.weights = {"eik": w.eikonal_weight, "surf": w.surface_weight,
                        "normal": w.normal_weight, "off": w.off_surface_weight,
                        "sem": w.semantic_weight}
        self.data: dict[str, list[float]] = {"iteration": [], "total": [],
                                             **{k: [] for k in TERMS}}
        path = self.json_path
        if path.is_file():
            try:
                old = json.loads(path.read_text())
                if set(old) == set(self.data):
                    self.data = old
            except ValueError:
                pass  # a torn or foreign file: start the history again

    def __call__(self, event: str, trainer, terms: dict | None) -> None:
        if event != "step" or not terms:
            return
        self.data["iteration"].append(int(trainer.stats["iterations"]))
        for k in TERMS:
            self.data[k].append(float(terms.get(k, 0.0)))
        self.data["total"].append(sum(self.weights[k] * float(terms.get(k, 0.0)) for k in TERMS))

    def save(self) -> Path | None:
        if not self.data["iteration"]:
            return None
        atomic_write_text(self.json_path, json.dumps(self.data) + "\n")
        return plot_loss(self.data, self.png_path)


def plot_loss(data: dict, out_png: Path) -> Path:
    """The total and each term against the iteration, log scale (matplotlib, headless)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.6))
    x = np.asarray(data["iteration"])
    for k in ("total", *TERMS):
        y = np.asarray(data[k], dtype=float)
        if np.any(y > 0):
            ax.plot(x, np.where(y > 0, y, np.nan), lw=1.6 if k == "total" else 0.9,
                    color="black" if k == "total" else None, label=k)
    ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel("loss")
    ax.grid(alpha=0.3)
    ax.legend(ncol=6, fontsize=8, loc="upper right")
    fig.tight_layout()
    atomic_write(Path(out_png), lambda tmp: fig.savefig(tmp, format="png", dpi=90), ".png")
    plt.close(fig)
    return Path(out_png)

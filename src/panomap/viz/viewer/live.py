"""Trainer callbacks: the loss history (and its PNG) and the live view while mapping.

A callback is any ``callable(event, trainer, terms)`` in ``Trainer.callbacks``; the trainer calls
it with ``"step"`` after every optimiser step (``terms`` = that step's loss terms) and with
``"keyframe"`` after every keyframe. Nothing here reaches into the trainer beyond what it owns
publicly (model, normaliser, replay memory, dataset poses, stats).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from panomap.config import LossConfig, MeshConfig
from panomap.io.atomic import atomic_write_text
from panomap.viz.viewer.scene import ViewScene, add_loss, add_mesh_layer, add_trajectory, base_meta

LOSS_JSON, LOSS_PNG = "loss.json", "loss.png"
TERMS = ("eik", "surf", "normal", "off", "sem")


class LossHistory:
    """Every step's loss terms and their weighted total; ``save`` writes loss.json and loss.png.

    A resumed run continues the history it finds in ``RUN/loss.json``.
    """

    def __init__(self, run_dir: Path, loss_cfg: LossConfig):
        self.run_dir = Path(run_dir)
        w = loss_cfg
        self.weights = {"eik": w.eikonal_weight, "surf": w.surface_weight,
                        "normal": w.normal_weight, "off": w.off_surface_weight,
                        "sem": w.semantic_weight}
        self.data: dict[str, list[float]] = {"iteration": [], "total": [],
                                             **{k: [] for k in TERMS}}
        path = self.run_dir / LOSS_JSON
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
        atomic_write_text(self.run_dir / LOSS_JSON, json.dumps(self.data) + "\n")
        return plot_loss(self.data, self.run_dir / LOSS_PNG)


def plot_loss(data: dict, out_png: Path) -> Path:
    """The total and each term against the iteration, log scale (matplotlib, headless)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from panomap.io.atomic import atomic_write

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


class LiveView:
    """Re-meshes the map at a coarse resolution every ``every`` keyframes and shows it.

    The refreshes are held to ``budget`` (10 %) of the training time: a refresh is skipped when
    its cost, estimated by the last one, would take the spent viewer time above that share of
    the training wall time so far. During the final consolidation (no keyframes) it refreshes
    whenever that budget allows. ``log`` keeps (keyframe, triangles, seconds) per refresh.
    """

    def __init__(self, server, history: LossHistory | None, mesh_cfg: MeshConfig,
                 every: int = 5, budget: float = 0.10, title: str = "panomap map"):
        self.server, self.history, self.every, self.budget = server, history, every, budget
        self.mesh_cfg = mesh_cfg
        self.title, self.version = title, 1
        self.t_start = time.perf_counter()
        self.viewer_s, self.last_s, self.skipped = 0.0, 0.0, 0
        self.log: list[dict] = []

    def __call__(self, event: str, trainer, terms: dict | None) -> None:
        k, K = trainer.next_keyframe, trainer.num_keyframes
        if event == "keyframe":
            if k % self.every and k != K:
                return
        elif not (event == "step" and k == K):  # steps count only in the final consolidation,
            return  # which has no keyframes but may be most of the training time
        train_wall = time.perf_counter() - self.t_start - self.viewer_s
        if self.log and self.viewer_s + self.last_s > self.budget * train_wall:
            self.skipped += event == "keyframe"
            return
        what = f"keyframe {k}/{K}" if event == "keyframe" else \
            f"final iteration {trainer.final_done + 1}/{trainer.cfg.train.final_iterations}"
        self.refresh(trainer, what)

    def refresh(self, trainer, message: str, done: bool = False) -> None:
        t0 = time.perf_counter()
        scene = live_scene(trainer, self.mesh_cfg, self.title, self.version + 1)
        add_loss(scene, self.history.data if self.history else None)
        scene.meta["live_done"] = done
        self.version += 1
        self.server.set_scene(scene, message=f"live: {message}, {scene.num_faces:,} triangles")
        self.last_s = time.perf_counter() - t0
        self.viewer_s += self.last_s
        self.log.append({"keyframe": int(trainer.next_keyframe), "final": trainer.final_done,
                         "faces": scene.num_faces, "seconds": self.last_s})

    def summary(self) -> dict:
        wall = time.perf_counter() - self.t_start
        return {"refreshes": len(self.log), "skipped": self.skipped, "viewer_s": self.viewer_s,
                "train_wall_s": wall - self.viewer_s,
                "share": self.viewer_s / max(wall - self.viewer_s, 1e-9), "log": self.log}


def live_scene(trainer, mesh_cfg: MeshConfig, title: str, version: int) -> ViewScene:
    """The trainer's map right now: coarse semantic mesh, trajectory so far, keyframes."""
    from panomap.mesh.scene_mesh import mesh_scene
    from panomap.scene.scene_map import SceneMap

    scene = ViewScene(base_meta(title, version, live=True))
    mem = trainer.memory.data
    if len(mem["xyz"]):
        was_training = trainer.model.training
        view = SceneMap(trainer.model, trainer.norm, mem["xyz"], mem["label"],
                        device=trainer.device)
        try:
            sm = mesh_scene(view, mesh_cfg, progress=False)
        finally:
            trainer.model.train(was_training)  # SceneMap puts the model in eval mode
        if len(sm.mesh.faces):
            add_mesh_layer(scene, "semantic", sm.mesh.vertices, sm.mesh.faces, sm.labels)
    poses = np.asarray(trainer.dataset.poses)[:, :3, 3]
    done = trainer.indices[:trainer.next_keyframe]
    if done:
        add_trajectory(scene, poses[: done[-1] + 1], poses[done])
    return scene


def start_live_view(trainer, history: LossHistory | None, every: int, host: str, port: int,
                    coarse_factor: float = 4.0) -> LiveView:
    """Serve an empty live page now and refresh it from the trainer's keyframe callbacks; the
    mesh is ``coarse_factor`` times coarser than the run's own meshing resolution."""
    import sys

    from rich.console import Console

    from panomap.viz.viewer.server import ViewerServer

    title = f"panomap map: {Path(trainer.run_dir).resolve().name} (live)"
    server = ViewerServer(ViewScene(base_meta(title, 1, live=True)), host, port).start()
    m = trainer.cfg.mesh
    res = coarse_factor * m.resolution_m
    # The near-the-map mask must stay at least a coarse cell wide, or it cuts the coarse surface.
    mask = None if m.mask_distance_m is None else max(m.mask_distance_m, res)
    mesh_cfg = m.model_copy(update={"resolution_m": res, "mask_distance_m": mask})
    live = LiveView(server, history, mesh_cfg, every, title=title)
    trainer.callbacks.append(live)
    Console().print(f"live view: {server.url} (re-meshed at {live.mesh_cfg.resolution_m:g} m "
                    f"every {every} keyframes)", highlight=False)
    sys.stdout.flush()
    return live


def keep_serving(live: LiveView, trainer=None) -> None:
    """After training: show the final map (also coarse) and serve it until Ctrl-C."""
    if trainer is not None:
        live.refresh(trainer, "training done", done=True)
    print(f"training done; the live view stays at {live.server.url} until Ctrl-C", flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        live.server.stop()

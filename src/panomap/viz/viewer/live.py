"""The live view while mapping: a trainer callback that re-meshes the map coarsely and shows it.

A callback is any ``callable(event, trainer, terms)`` in ``Trainer.callbacks``; the trainer calls
it with ``"step"`` after every optimiser step (``terms`` = that step's loss terms) and with
``"keyframe"`` after every keyframe. Nothing here reaches into the trainer beyond what it owns
publicly (model, normaliser, replay memory, dataset poses, stats, callbacks).
"""

from __future__ import annotations

import time

import numpy as np

from panomap.config import Config, MeshConfig
from panomap.viz.loss import LossHistory
from panomap.viz.viewer.scene import ViewScene, add_loss, add_mesh_layer, add_trajectory, base_meta
from panomap.viz.viewer.server import ViewerServer, stop_on_sigterm


class LiveView:
    """Re-meshes the map at a coarse resolution every ``every`` keyframes and shows it.

    The refreshes are held to ``budget`` (10 %) of the training time: a refresh is skipped when
    its cost, estimated by the last one, would take the spent viewer time above that share of
    the training wall time so far, or when less than ``last cost / budget`` seconds have passed
    since the last one. During the final consolidation (no keyframes) it refreshes
    whenever that budget allows. ``log`` keeps (keyframe, triangles, seconds) per refresh.
    """

    summary_name = "viewer"  # Run.map adds summary() to map_summary.json under this key

    def __init__(self, server, mesh_cfg: MeshConfig, every: int = 5, budget: float = 0.10,
                 title: str = "panomap map"):
        self.server, self.mesh_cfg, self.every, self.budget = server, mesh_cfg, every, budget
        self.trainer = None  # the one whose callback this is (known from its first call)
        self.title, self.version = title, 1
        self.t_start = time.perf_counter()
        self.viewer_s, self.last_s, self.last_end, self.skipped = 0.0, 0.0, 0.0, 0
        self.log: list[dict] = []

    def __call__(self, event: str, trainer, terms: dict | None) -> None:
        self.trainer = trainer
        k, K = trainer.next_keyframe, trainer.num_keyframes
        if event == "keyframe":
            if k % self.every and k != K:
                return
        elif not (event == "step" and k == K):  # steps count only in the final consolidation,
            return  # which has no keyframes but may be most of the training time
        now = time.perf_counter()
        train_wall = now - self.t_start - self.viewer_s
        # Both the total and each interval keep the share: a refresh of c seconds waits for
        # c / budget seconds of training, so refreshes come evenly, not in a burst at the end.
        if self.log and (self.viewer_s + self.last_s > self.budget * train_wall
                         or (now - self.last_end) * self.budget < self.last_s):
            self.skipped += event == "keyframe"
            return
        what = f"keyframe {k}/{K}" if event == "keyframe" else \
            f"final iteration {trainer.final_done + 1}/{trainer.cfg.train.final_iterations}"
        self.refresh(trainer, what)

    def refresh(self, trainer, message: str, done: bool = False) -> None:
        t0 = time.perf_counter()
        scene = live_scene(trainer, self.mesh_cfg, self.title, self.version + 1)
        history = next((c for c in trainer.callbacks if isinstance(c, LossHistory)), None)
        add_loss(scene, history.data if history is not None else None)
        scene.meta["live_done"] = done
        self.version += 1
        self.server.set_scene(scene, message=f"live: {message}, {scene.num_faces:,} triangles")
        self.last_end = time.perf_counter()
        self.last_s = self.last_end - t0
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
            rgb = None
            if not sm.labels.any():  # no labelled points yet (or none at all): by height
                from panomap.mesh.colour import geometry_colors

                rgb = geometry_colors(sm.mesh.vertices, sm.mesh.faces, "height")
            add_mesh_layer(scene, "semantic", sm.mesh.vertices, sm.mesh.faces, sm.labels,
                           rgb=rgb)
    poses = np.asarray(trainer.dataset.poses)[:, :3, 3]
    done = trainer.indices[:trainer.next_keyframe]
    if done:
        add_trajectory(scene, poses[: done[-1] + 1], poses[done])
    return scene


def start_live_view(cfg: Config, title: str, every: int, host: str, port: int,
                    coarse_factor: float = 4.0) -> LiveView:
    """Serve an empty live page now; the returned callback (for ``Trainer.callbacks``) refreshes
    it. The mesh is ``coarse_factor`` times coarser than ``cfg.mesh.resolution_m``."""
    import sys

    from rich.console import Console

    m = cfg.mesh
    res = coarse_factor * m.resolution_m
    # The near-the-map mask must stay at least a coarse cell wide, or it cuts the coarse surface.
    mask = None if m.mask_distance_m is None else max(m.mask_distance_m, res)
    mesh_cfg = m.model_copy(update={"resolution_m": res, "mask_distance_m": mask})
    server = ViewerServer(ViewScene(base_meta(title, 1, live=True)), host, port).start()
    # Import the meshing stack now (trimesh alone took 9 s here under load), so the first
    # refresh costs what the others cost and the budget paces them by a fair estimate.
    import skimage.measure  # noqa: F401
    import trimesh  # noqa: F401

    import panomap.mesh.scene_mesh  # noqa: F401

    live = LiveView(server, mesh_cfg, every, title=title)
    Console().print(f"live view: {server.url} (re-meshed at {res:g} m every {every} keyframes)",
                    highlight=False)
    sys.stdout.flush()
    return live


def keep_serving(live: LiveView) -> None:
    """After training: show the final map (also coarse) and serve it until Ctrl-C."""
    if live.trainer is not None:
        live.refresh(live.trainer, "training done", done=True)
    print(f"training done; the live view stays at {live.server.url} until Ctrl-C", flush=True)
    try:
        with stop_on_sigterm():
            while True:
                time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        live.server.stop()

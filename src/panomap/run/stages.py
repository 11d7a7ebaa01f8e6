"""The stages that fill a run folder: ``Run``, a :class:`~panomap.run.folder.RunFolder` that
trains, meshes, evaluates, completes instances, runs the TSDF baseline and renders.

A Python user does what the commands do in a few lines::

    from panomap import Run
    run = Run.create("runs/small", data="small-city")
    run.train()
    run.mesh()
    print(run.evaluate()["paper"]["fscore"])
"""

from __future__ import annotations

import time
from pathlib import Path

from panomap.config import Config
from panomap.errors import DataError, Interrupted
from panomap.run.folder import RunFolder
from panomap.runlock import locked


class Run(RunFolder):
    """A run folder and its stages; every stage runs on the run's device (``train.device``)
    unless given one."""

    def train(self, dataset=None, device: str | None = None, resume: bool = False,
              force: bool = False, progress: bool = True, callbacks: tuple = ()) -> dict:
        """Train the scene model (from the checkpoint when ``resume``); writes map_summary.json
        and the loss history with its plot. ``callbacks`` join ``Trainer.callbacks`` (the live
        viewer is one). A resumed checkpoint must have been trained with the same config unless
        ``force``; the run folder is locked against a second writer meanwhile."""
        from panomap.device import pick_device
        from panomap.dynamic.filtered import FreeSpaceFiltered, without_moving_objects
        from panomap.runlock import run_lock
        from panomap.scene.checkpoint import LEGACY_CHECKPOINT_NAME
        from panomap.scene.trainer import Trainer
        from panomap.viz.loss import LossHistory

        with run_lock(self.root):
            cfg = self.config
            dev = pick_device(device or cfg.train.device)
            data = without_moving_objects(dataset if dataset is not None else self.dataset(),
                                          cfg.data)
            trainer = Trainer(cfg, data, self.root, dev)
            # An old checkpoint.pt alone is named by load_checkpoint, not silently retrained.
            if resume and (self.checkpoint.is_file()
                           or (self.root / LEGACY_CHECKPOINT_NAME).is_file()):
                trainer.load_checkpoint(self.checkpoint, force=force)
                if not force and self._finished(trainer):  # --force replays it anyway
                    return {**self.read_json(self.map_summary), "already_complete": True}
            history = LossHistory(self.loss_json, self.loss_png, cfg.loss)
            trainer.callbacks.extend([history, *callbacks])
            t0 = time.perf_counter()
            try:
                summary = trainer.run(progress=progress)
            except Interrupted as stop:  # checkpointed: say how to go on
                history.save()
                raise Interrupted(f"{self.root}: {stop}; continue with {self._resume_hint()}."
                                  ) from None
            history.save()
            self.metrics.unlink(missing_ok=True)  # it scored the model that was just replaced
            summary["wall_s"] = time.perf_counter() - t0
            summary["device"] = str(dev)
            if isinstance(data, FreeSpaceFiltered):  # no labels: moving objects by their rays
                summary["removed_moving_free_space"] = data.removed_points()
            self.write_json(self.map_summary, summary)
        return summary

    @classmethod
    def map(cls, data: str | Path, out: str | Path | None = None, config: Config | None = None,
            *, sequence: str = "00", dataloader: str | None = None,
            reader: dict | None = None, resume: bool = False, overwrite: bool = False,
            force: bool = False, max_scans: int | None = None, odometry: str | None = None,
            device: str | None = None, workers: int | None = None,
            ray_address: str | None = None, storage: str | Path | None = None,
            progress: bool = True, callbacks=()) -> tuple[Run, dict]:
        """Map ``data`` into a run folder, as ``panomap map`` does; returns the run and its
        summary (also RUN/map_summary.json).

        A new run in ``out`` (default ``results/<time>/``) with ``config`` (default the
        defaults), or, with ``resume``, the run in ``out`` continued on its own config.yaml
        (``config`` must then be None; a tiled run also maps scans that arrived since, up to
        ``max_scans``). ``config.tiles.size_m`` trains tiles, in this process or as ``workers``
        Ray tasks; ``odometry="kiss-icp"`` estimates the poses into the run first. ``reader``
        holds a recording's options (topic, frames). ``callbacks`` join the trainer's, or are
        a function of the run that makes them (the live view is one).
        """
        from panomap.run.mapping import map_run

        return map_run(cls, Path(data), Path(out) if out is not None else None, config,
                       sequence, dataloader, reader, resume, overwrite, force, max_scans,
                       odometry, device, workers, ray_address,
                       Path(storage) if storage is not None else None, progress, callbacks)

    def _finished(self, trainer) -> bool:
        """The checkpoint is past every keyframe and the final pass, and the map was saved."""
        return (trainer.next_keyframe >= trainer.num_keyframes
                and trainer.final_done >= self.config.train.final_iterations
                and self.scene_model.is_file() and self.map_summary.is_file())

    def _resume_hint(self) -> str:
        """The command that goes on: the recorded data, sequence and reader (run.json)."""
        info = self._data_info()
        if "data" not in info:
            return "Run.train(resume=True)"
        extra = "" if info.get("sequence", "00") == "00" else f" --sequence {info['sequence']}"
        if info.get("dataloader"):
            extra += f" --dataloader {info['dataloader']}"
        return f"`panomap map {info['data']}{extra} --out {self.root} --resume`"

    def train_tiles(self, data: str | Path | None = None, sequence: str | None = None,
                    dataloader: str | None = None, device: str | None = None,
                    resume: bool = False, workers: int | None = None,
                    ray_address: str | None = None, storage: str | Path | None = None,
                    progress: bool = True, **kwargs) -> dict:
        """Train a tiled map (``tiles.size_m`` of the config), in this process or as ``workers``
        Ray tasks; writes tiles.json, one folder per tile and map_summary.json. ``resume``
        continues the run's own tile index and maps keyframes that arrived since. The data,
        sequence and dataloader default to those run.json records."""
        from panomap.device import pick_device
        from panomap.tiles.runner import map_tiled

        cfg, info = self.config, self._data_info()
        data = data if data is not None else self.data_path
        sequence = sequence or info.get("sequence") or "00"
        dataloader = dataloader if dataloader is not None else info.get("dataloader")
        dev = str(pick_device(device or cfg.train.device))
        summary = map_tiled(cfg, Path(data), self.root, dev, sequence, dataloader, resume=resume,
                            workers=workers, ray_address=ray_address,
                            storage=Path(storage) if storage is not None else None,
                            progress=progress, **kwargs)
        summary["device"] = dev
        self.write_json(self.map_summary, summary)
        return summary

    @locked
    def mesh(self, mesh_cfg=None, device: str | None = None, progress: bool = True):
        """Write RUN/mesh/scene.ply; returns the :class:`panomap.mesh.scene_mesh.SceneMesh`."""
        from panomap.mesh.scene_mesh import mesh_scene

        self.require_model()
        cfg = mesh_cfg if mesh_cfg is not None else self.config.mesh
        self.use_threads()
        self.metrics.unlink(missing_ok=True)  # it scored the mesh about to be replaced
        return mesh_scene(self.scene_map(device), cfg, self.mesh_path, progress=progress)

    @locked
    def evaluate(self, gt: str | Path | None = None, eval_cfg=None,
                 device: str | None = None, progress: bool = False) -> dict:
        """Score RUN/mesh/scene.ply and the semantic head; writes RUN/metrics.json. A map made
        on estimated poses is scored after aligning its trajectory to the data's poses
        (``out["alignment"]``), and refused when the data have none."""
        from panomap.eval.scene import evaluate_scene
        from panomap.run.odometry import map_alignment

        align = map_alignment(self)  # first: a map that cannot be aligned is never scored
        self.require_model()
        if not self.mesh_path.is_file():
            raise DataError(f"{self.mesh_path}: does not exist; run `panomap mesh {self.root}` "
                            "first.")
        cfg = eval_cfg if eval_cfg is not None else self.config.eval
        self.use_threads()
        out = evaluate_scene(self.scene_map(device), self.scene_model, self.mesh_path,
                             self.ground_truth(gt), cfg,
                             gt_from_map=align["gt_from_map"] if align else None,
                             progress=progress)
        if align is not None:
            out["alignment"] = {"how": align["how"], "trajectory_ate_rmse_m": align["ate_rmse_m"],
                                "gt_from_map": align["gt_from_map"].tolist()}
        self.write_json(self.metrics, out)
        return out

    @locked
    def complete_instances(self, dataset=None, cfg: Config | None = None, cars=None,
                           device: str | None = None, progress: bool = True):
        """Complete the cars with the category prior; writes instances/ and mesh/panoptic.ply.

        Uses ``cfg`` (default the run's config): its instance section, its keyframes, its
        ``train.num_threads`` and (unless ``device``) its ``train.device``, so the fits run
        with the threads and on the device training had.
        """
        from panomap.device import pick_device
        from panomap.instance.pipeline import run_instances

        cfg = cfg if cfg is not None else self.config
        self.use_threads(cfg)
        return run_instances(self, dataset if dataset is not None else self.dataset(),
                             cfg.instance, cfg.sampling.keyframe_every, cars=cars,
                             progress=progress, device=pick_device(device or cfg.train.device))

    def tsdf_baseline(self, voxel_m: float = 0.1, gt: str | Path | None = None,
                      out: Run | None = None, progress: bool = True) -> dict | None:
        """Fuse the run's data with the TSDF baseline into ``out`` (default RUN/tsdf/) and score
        it when a ground truth is known; returns its metrics (None without a ground truth)."""
        from panomap.baseline.run import run_tsdf_baseline

        out = out if out is not None else self.baseline("tsdf")
        try:
            gt_dir = self.ground_truth(gt)
        except DataError:
            gt_dir = None
        metrics = run_tsdf_baseline(self.dataset(), self.config, voxel_m, out.mesh_path,
                                    gt_dir, progress=progress)
        if metrics is not None:
            out.write_json(out.metrics, metrics)
        return metrics

    @locked
    def render(self, panoptic: bool = False, out: Path | None = None, title: str = "") -> Path:
        """A PNG of RUN/mesh/scene.ply (or the panoptic mesh, completed cars coloured one by
        one), bird's-eye with a scale bar and oblique, with a class legend; default
        RUN/render_scene.png or RUN/render_panoptic.png."""
        from panomap.viz.render import render_panoptic, render_ply

        if panoptic:
            if not self.panoptic_path.is_file():
                raise DataError(f"{self.panoptic_path}: does not exist; run `panomap instances "
                                f"{self.root}` first.")
            return render_panoptic(self.panoptic_path, out or self.render_path("panoptic"),
                                   title or f"panoptic map: {self.root}")
        if not self.mesh_path.is_file():
            raise DataError(f"{self.mesh_path}: does not exist; run `panomap mesh {self.root}` "
                            "first.")
        return render_ply(self.mesh_path, out or self.render_path("scene"), title,
                          name=str(self.root))

    def use_threads(self, cfg: Config | None = None) -> int:
        """Apply the run's ``train.num_threads`` (``auto``: from the load average) to this
        process's compute; returns the count chosen, which the stage's summary shows."""
        from panomap.device import use_threads

        self.threads = use_threads((cfg if cfg is not None else self.config).train.num_threads)
        return self.threads

    def scene_map(self, device: str | None = None):
        """The trained map, tiled or not (a :class:`panomap.scene.MapQuery`), on the run's
        device unless given one."""
        from panomap.device import pick_device
        from panomap.tiles.load import load_map

        return load_map(self.root, pick_device(device or self.config.train.device))

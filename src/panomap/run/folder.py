"""A run folder's layout, its config, its data source and its JSON: ``RunFolder``.

This is the one place that names the files of a run folder::

    RUN/config.yaml          the resolved config that produced the run (every field)
    RUN/run.json             the data it was made from (path, sequence, dataloader), which
                             poses the map used ("poses": "data", or "kiss-icp"), version
    RUN/poses_kitti.txt, poses_tum.txt   the estimated trajectory (map --odometry kiss-icp), which
                             every later stage (instances, the viewer, tsdf) then uses too
    RUN/odometry_quality.json, odometry.png   per-scan registration quality, warnings, ATE/RPE
                             against a reference trajectory if the data have one; its plot
    RUN/checkpoint.safetensors     the resumable training state (safetensors + JSON, no pickle)
    RUN/scene_model.safetensors    the trained scene map (Run.scene_map, panomap.tiles.load_map)
    RUN/.panomap.lock        the PID of the process writing the run (panomap.runlock)
    RUN/map_summary.json     what training did (keyframes, iterations, time, memory)
    RUN/loss.json, loss.png  every training step's loss terms, and their plot
    RUN/mesh/scene.ply       the semantic mesh;  RUN/mesh/panoptic.ply  with the completed cars
    RUN/metrics.json         the evaluation against the ground truth
    RUN/instances/           the completed cars (see panomap.instance.pipeline)
    RUN/tsdf/                the TSDF baseline, itself laid out as a run (mesh/, metrics.json)
    RUN/render_<name>.png    pictures

The stages that fill it are :class:`panomap.run.Run`'s (:mod:`panomap.run.stages`).
"""

from __future__ import annotations

import json
import os
from datetime import datetime
from pathlib import Path
from typing import Any, Self

from panomap.config import Config, dump_config, load_config
from panomap.errors import DataError
from panomap.io.atomic import atomic_write_text
from panomap.io.swap import remove_leftovers
from panomap.run.results import point_latest, timestamped_dir

RESULTS = Path("results")
# The keyword options a run.json may pass to a dataloader (panomap.commands.recording's), typed.
_READER_OPTIONS = {**dict.fromkeys(("topic", "base_frame", "sensor_frame", "odom_topic",
                                    "metadata"), (str,)),
                   "keep_partial_frames": (bool,), "min_frame_rotation_share": (float, int)}
# Where a map's poses came from: the data's own, or an odometry method (panomap.run.odometry).
_POSE_SOURCES = ("data", "kiss-icp")


class RunFolder:
    """A run folder: its layout, its config and its data source (the stages are ``Run``'s)."""

    def __init__(self, root: str | Path):
        from panomap.scene.checkpoint import CHECKPOINT_NAME, SCENE_MODEL_NAME

        self.root = Path(root)
        self.config_path = self.root / "config.yaml"
        self.run_json = self.root / "run.json"
        self.checkpoint = self.root / CHECKPOINT_NAME
        self.scene_model = self.root / SCENE_MODEL_NAME
        self.map_summary = self.root / "map_summary.json"
        self.loss_json, self.loss_png = self.root / "loss.json", self.root / "loss.png"
        self.mesh_path = self.root / "mesh" / "scene.ply"
        self.panoptic_path = self.root / "mesh" / "panoptic.ply"
        self.metrics = self.root / "metrics.json"
        self.instances_dir = self.root / "instances"
        self.instances_json = self.instances_dir / "instances.json"
        self.observed_dir = self.instances_dir / "observed"  # each car's points and origins
        self.instances_eval = self.instances_dir / "eval.json"
        self.instance_baselines_dir = self.instances_dir / "baselines"
        self.instance_compare_dir = self.instances_dir / "compare"
        self.poses_kitti = self.root / "poses_kitti.txt"  # --odometry: the poses the map used
        self.poses_tum = self.root / "poses_tum.txt"
        self.odometry_quality = self.root / "odometry_quality.json"
        self.odometry_png = self.root / "odometry.png"
        self.demo_json = self.root / "demo.json"
        self.sim_data = self.root / "data"  # where `panomap demo` simulates its city
        self.tiles_index = self.root / "tiles.json"  # a tiled map (panomap.tiles) instead
        self.tiles_dir = self.root / "tiles"  # of scene_model.pt: one folder per tile

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.root)!r})"

    def render_path(self, name: str) -> Path:
        return self.root / f"render_{name}.png"

    def baseline(self, name: str) -> Self:
        """A baseline's folder inside this run, laid out like one (mesh/, metrics.json)."""
        return type(self)(self.root / name)

    # --- making and opening --------------------------------------------------------------------
    @classmethod
    def create(cls, out: str | Path | None = None, config: Config | None = None,
               data: str | Path | None = None, sequence: str = "00",
               dataloader: str | None = None, overwrite: bool = False,
               base: Path = RESULTS, latest: bool = True, prefix: str = "",
               data_options: dict[str, Any] | None = None, poses: str = "data") -> Self:
        """A new run in ``out`` (default ``results/<timestamp>/``, which ``results/latest`` then
        points at unless not ``latest``), with its config and data source recorded.

        A folder that already holds a run is refused unless ``overwrite``: training into it would
        leave the old mesh, metrics and instances next to a new model. ``poses`` says where the
        scans' poses come from: ``"data"``, or an odometry method (RUN/poses_kitti.txt).
        """
        run = cls(out if out is not None else timestamped_dir(base, prefix))
        run.check_links()
        if run.holds_results() and not overwrite:
            raise DataError(f"{run.root}: already holds a run; pass --overwrite to replace it, "
                            "or --resume to continue it.")
        if overwrite:
            run.clear()
        run.root.mkdir(parents=True, exist_ok=True)
        run.write_config(config if config is not None else load_config())
        if data is not None:
            run.record_data(data, sequence, dataloader, data_options, poses)
        if out is None and latest:
            point_latest(run.root)
        return run

    @classmethod
    def open(cls, root: str | Path) -> Self:
        run = cls(root)
        if not run.root.is_dir():
            raise DataError(f"{run.root}: run folder does not exist.")
        run.check_links()
        return run

    def check_links(self) -> None:
        """Refuse a run folder that holds a link anywhere inside it, or whose own outputs lead out
        of it: a shared folder with ``mesh -> ~/.ssh`` or ``loss.json -> ~/.bashrc`` would
        otherwise make panomap write, or read, wherever the link points. The walk never follows
        a link, so a loop or a link to ``/`` costs nothing."""
        if not self.root.is_dir():
            return
        for top, dirs, files in os.walk(self.root, followlinks=False):
            for name in dirs + files:
                p = Path(top) / name
                if p.is_symlink():
                    raise DataError(f"{p}: is a link to {os.path.realpath(p)}; panomap writes "
                                    "only inside its run folder, so replace the link with a "
                                    "plain file or folder.")

    def holds_results(self) -> bool:
        from panomap.scene.checkpoint import LEGACY

        old = [self.root / name for name in LEGACY]  # a run from before the safetensors format
        return self.root.is_dir() and any(
            p.exists() for p in (self.scene_model, self.checkpoint, self.mesh_path, self.metrics,
                                 self.instances_dir, self.tiles_index, *old))

    def clear(self) -> None:
        """Remove what a previous run left (its model, meshes, metrics, instances, baselines)."""
        import shutil

        for p in (self.checkpoint, self.scene_model, self.map_summary, self.metrics,
                  self.demo_json, self.run_json, self.loss_json, self.loss_png,
                  self.tiles_index, self.poses_kitti, self.poses_tum,
                  self.odometry_quality, self.odometry_png):
            p.unlink(missing_ok=True)
        for d in (self.root / "mesh", self.instances_dir, self.root / "tsdf", self.tiles_dir):
            shutil.rmtree(d, ignore_errors=True)
        for png in self.root.glob("render_*.png"):
            png.unlink()
        remove_leftovers(self.instances_dir)  # a killed `instances` run's staging folder

    # --- config and data source ----------------------------------------------------------------
    @property
    def config(self) -> Config:
        """RUN/config.yaml if the run has one, else the defaults."""
        return load_config(self.config_path) if self.config_path.is_file() else Config()

    def write_config(self, cfg: Config) -> Path:
        dump_config(cfg, self.config_path)
        return self.config_path

    def record_data(self, data: str | Path, sequence: str = "00", dataloader: str | None = None,
                    options: dict[str, Any] | None = None, poses: str | None = None) -> None:
        """Write RUN/run.json: the dataset and how to open it (``options`` are the reader's
        keyword arguments, e.g. a recording's topic) and which poses the map used (``poses``:
        ``"data"`` or an odometry method; None keeps the recorded one), so later stages need
        only the run."""
        from panomap.version import __version__

        info = self._data_info()
        info |= {"data": str(Path(data).resolve()), "sequence": sequence,
                 "dataloader": dataloader, "options": options or {},
                 "poses": poses or info.get("poses", "data"),
                 "panomap_version": __version__}
        info.setdefault("created", datetime.now().isoformat(timespec="seconds"))
        self.write_json(self.run_json, info)

    @property
    def data_path(self) -> Path | None:
        """The dataset the run was made from, or None if it was not recorded."""
        info = self._data_info()
        return Path(info["data"]) if "data" in info else None

    @property
    def odometry(self) -> str | None:
        """The odometry method whose poses the map used (RUN/poses_kitti.txt), or None when it
        used the data's own. A run.json from before this was recorded says so by the file."""
        poses = self._data_info().get("poses")
        if poses is None:
            return "kiss-icp" if self.poses_kitti.is_file() else None
        return None if poses == "data" else poses

    def dataset(self, data: str | Path | None = None):
        """The run's dataset (``data`` overrides the recorded path), posed as the map was: with
        the run's own trajectory after ``map --odometry``, whatever poses the data carry."""
        from panomap.io import open_dataset

        info = self._data_info()
        if data is None:
            if not info.get("data"):  # no run.json, or one whose data is null or ""
                raise DataError(f"{self.run_json}: does not say which data the run was made "
                                "from; pass the data path.")
            data = info["data"]
        sequence, dataloader = info.get("sequence") or "00", info.get("dataloader")
        if self.odometry is not None:
            from panomap.odometry.scans import PosedScans
            from panomap.run.odometry import read_trajectory

            scans = open_dataset(Path(data), sequence, dataloader, require_poses=False,
                                 **info.get("options", {}))
            return PosedScans(scans, read_trajectory(self))
        return open_dataset(data, sequence=sequence, dataloader=dataloader,
                            **info.get("options", {}))

    def ground_truth(self, gt: str | Path | None = None) -> Path:
        """``gt`` if given, else DATA/ground_truth of the recorded data."""
        if gt is not None:
            return Path(gt)
        data = self.data_path
        if data is None or not (data / "ground_truth").is_dir():
            where = "the run records no data" if data is None else f"{data} has no ground_truth/"
            raise DataError(f"{self.root}: {where}, so there is nothing to evaluate against; "
                            "pass --gt.")
        return data / "ground_truth"

    # --- JSON ----------------------------------------------------------------------------------
    @staticmethod
    def write_json(path: Path, data: Any) -> Path:
        return atomic_write_text(Path(path), json.dumps(data, indent=2, default=float) + "\n")

    @staticmethod
    def read_json(path: Path) -> Any:
        try:
            return json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError, UnicodeDecodeError, RecursionError) as err:
            why = err if isinstance(err, json.JSONDecodeError) else err.__class__.__name__
            raise DataError(f"{path}: cannot be read as JSON ({why}).") from None

    def _data_info(self) -> dict:
        """RUN/run.json, checked: the data path, sequence and dataloader are strings and the
        reader options are the recording readers' own (a shared run folder names no others)."""
        info = self.read_json(self.run_json) if self.run_json.is_file() else {}
        ok = isinstance(info, dict) and all(
            isinstance(info.get(k), (str, type(None))) for k in ("data", "sequence", "dataloader"))
        options = info.get("options", {}) if ok else {}
        ok = ok and isinstance(options, dict) and all(
            # Exact types: JSON's true is no number, though a Python bool is an int.
            k in _READER_OPTIONS and (v is None or type(v) in _READER_OPTIONS[k])
            for k, v in options.items())
        if not ok:
            raise DataError(f"{self.run_json}: is not a panomap run.json (an object with the "
                            "data path, sequence, dataloader and typed reader options).")
        if info.get("poses") not in (None, *_POSE_SOURCES):
            raise DataError(f"{self.run_json}: says the map used poses from "
                            f"{info.get('poses')!r}; panomap knows {', '.join(_POSE_SOURCES)}.")
        return info

    def require_model(self) -> None:
        """Refuse a run that has no trained map (or names the old pickle format it has)."""
        from panomap.scene.checkpoint import load_state

        if not self.scene_model.is_file() and (self.root / "scene_model.pt").is_file():
            load_state(self.scene_model)  # an old pickle run: names panomap convert-legacy
        if not self.scene_model.is_file() and not self.tiles_index.is_file():
            raise DataError(f"{self.root}: has no {self.scene_model.name}; train it first with "
                            "`panomap map`.")


"""Continual training of the scene model from a keyframe stream, with atomic checkpoints.

One keyframe at a time: ``iterations_per_keyframe`` Adam steps on batches mixing the newest
keyframe with the replay memory of the previous ones; then the keyframe joins the memory.
Optionally ``final_iterations`` more steps over the whole memory once the stream is done.
A checkpoint (model, optimiser, normalisation, replay memory, stream position, RNG states) is
written every ``checkpoint_every_keyframes`` keyframes and at the end, so ``--resume`` continues
exactly where the last checkpoint left off.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from panomap.config import Config
from panomap.device import use_threads
from panomap.io.base import Dataset
from panomap.scene.adam import FusedAdam
from panomap.scene.checkpoint import (
    CHECKPOINT_NAME,
    check_normalizer,
    check_points_state,
    check_same_config,
    load_state,
    load_weights,
    restoring,
    save_scene_model,
    save_state,
)
from panomap.scene.interrupt import Interrupted, stop_on_sigint
from panomap.scene.losses import scene_loss
from panomap.scene.model import SceneModel, model_bytes
from panomap.scene.normalize import Normalizer, make_normalizer
from panomap.scene.preprocess import keyframe_indices
from panomap.scene.replay import FIELDS as REPLAY_FIELDS
from panomap.scene.replay import ReplayMemory
from panomap.scene.resume_check import (
    check_memory,
    check_optimizer,
    check_position,
    check_weights,
)
from panomap.scene.sampling import Pool, Sampler
from panomap.scene.schedule import final_pass_lr
from panomap.scene.stream import iter_keyframes


class Trainer:
    def __init__(self, cfg: Config, dataset: Dataset, run_dir: Path, device: torch.device):
        self.cfg, self.dataset, self.run_dir, self.device = cfg, dataset, Path(run_dir), device
        self.threads = use_threads(cfg.train.num_threads)
        torch.manual_seed(cfg.train.seed)
        self.rng = np.random.default_rng(cfg.train.seed)
        self.norm: Normalizer = make_normalizer(
            cfg.scene.bounds_min_m, cfg.scene.bounds_max_m, dataset.poses, cfg.data.max_range_m
        )
        self.model = SceneModel(cfg.model, self.norm.half_extent_m, seed=cfg.train.seed).to(device)
        # fused: one kernel over each parameter instead of a dozen passes over the 1.3 M table
        # entries (docs/benchmarks-log/speed.md); the same update rule. FusedAdam, not
        # torch.optim.Adam, which imports torch's compiler (scene/adam.py says why).
        self.opt = (FusedAdam(self.model.parameters(), lr=cfg.train.learning_rate)
                    if device.type in ("cpu", "cuda")
                    else torch.optim.Adam(self.model.parameters(), lr=cfg.train.learning_rate))
        s = cfg.sampling
        self.memory = ReplayMemory(s.replay_voxel_size_m, s.replay_points_per_voxel,
                                   s.replay_max_points)
        self.sampler = Sampler(s, self.norm)
        self.indices = keyframe_indices(len(dataset), s.keyframe_every, cfg.data.max_scans)
        self.next_keyframe = 0
        self.final_done = 0
        self.stats = {"iterations": 0, "points": 0, "train_s": 0.0, "dropped_out_of_bounds": 0,
                      "removed_dynamic": 0, "keyframes": 0, "last_terms": {},
                      "surface_points": 0}
        # callable(event, trainer, terms): "step" after each step, "keyframe" after each keyframe
        # (the loss history and the live viewer in panomap.viz.viewer.live use it).
        self.callbacks: list = []

    @property
    def num_keyframes(self) -> int:
        return len(self.indices)

    # --- one step -------------------------------------------------------------------------
    def step(self, pool: Pool, lo: np.ndarray, hi: np.ndarray) -> dict[str, float]:
        b = self.sampler.sample(pool, lo, hi, self.rng)
        dev = self.device
        t0 = time.perf_counter()
        loss, terms = scene_loss(
            self.model,
            torch.from_numpy(b.surf_xyz).to(dev),
            torch.from_numpy(b.surf_normal).to(dev),
            torch.from_numpy(b.surf_label).to(dev),
            torch.from_numpy(b.off_xyz).to(dev),
            self.cfg.loss,
            None if b.ray_xyz is None else torch.from_numpy(b.ray_xyz).to(dev),
            None if b.ray_target_m is None else torch.from_numpy(b.ray_target_m).to(dev),
        )
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        self.stats["train_s"] += time.perf_counter() - t0
        self.stats["iterations"] += 1
        self.stats["points"] += len(b.surf_xyz) + len(b.off_xyz) + b.counts.get("ray", 0)
        self.stats["surface_points"] += len(b.surf_xyz)
        self.stats["last_terms"] = terms
        for cb in self.callbacks:
            cb("step", self, terms)
        return terms

    def train_keyframe(self, kf) -> None:
        self.memory.set_origin(kf.number, kf.sensor_m)
        if len(kf.xyz) and hasattr(self.model.encoding, "allocate"):  # a sparse grid grows
            self.model.encoding.allocate(torch.from_numpy(self.norm.to_unit(kf.xyz)).to(self.device),
                                         torch.from_numpy(kf.normal).to(self.device))
        if len(kf.xyz):  # a scan with no usable points only moves the stream on
            newest = kf.as_points()
            if self.uses_rays:
                newest["origin"] = np.broadcast_to(kf.sensor_m.astype(np.float32), kf.xyz.shape)
            pool = Pool(self.memory_points(), newest)
            lo, hi = self.norm.unit_box(kf.xyz.min(axis=0), kf.xyz.max(axis=0))
            for _ in range(self.cfg.train.iterations_per_keyframe):
                self.step(pool, lo, hi)
            self.memory.insert(kf.as_points(), self.rng)
        self.stats["dropped_out_of_bounds"] += kf.dropped_out_of_bounds
        self.stats["removed_dynamic"] += kf.removed_dynamic
        self.stats["keyframes"] += 1
        self.next_keyframe = kf.number + 1
        for cb in self.callbacks:
            cb("keyframe", self, None)

    def train_final(self, bar=None, stop=None) -> None:
        """Consolidation over the whole memory (no 'newest' keyframe: all points are old)."""
        total = self.cfg.train.final_iterations
        if self.final_done >= total or len(self.memory) == 0:
            return
        memory = self.memory_points()
        pool = Pool(memory, {k: v[:0] for k, v in memory.items()})
        xyz = self.memory.data["xyz"]
        lo, hi = self.norm.unit_box(xyz.min(axis=0), xyz.max(axis=0))
        every = self.cfg.train.checkpoint_every_keyframes * self.cfg.train.iterations_per_keyframe
        while self.final_done < total:
            for group in self.opt.param_groups:
                group["lr"] = final_pass_lr(self.cfg.train, self.final_done / total)
            self.step(pool, lo, hi)
            self.final_done += 1
            if bar is not None:
                bar.set_postfix_str(self.postfix(), refresh=False)
                bar.update(1)
            if self.final_done % every == 0:
                self.save_checkpoint()
            if stop:
                self.stop_here(f"at final-pass iteration {self.final_done} of {total}")

    @property
    def uses_rays(self) -> bool:
        s = self.cfg.sampling
        return s.ray_near_samples + s.ray_free_samples > 0 and self.cfg.loss.ray_weight > 0

    def memory_points(self) -> dict[str, np.ndarray]:
        """The replay memory, with each point's ray origin when the ray samples need it."""
        return self.memory.with_origins() if self.uses_rays else self.memory.data

    def postfix(self) -> str:
        """Short enough for an 80-column bar: the surface distance, the semantic loss and the
        throughput (every term is in map_summary.json)."""
        t = self.stats["last_terms"]
        pps = self.stats["points"] / max(self.stats["train_s"], 1e-9)
        shown = " ".join(f"{k}={t[k]:.2g}" for k in ("surf", "sem") if k in t)
        return f"{shown} {pps / 1000:.0f}k pts/s"

    # --- the whole stream -------------------------------------------------------------------
    def run(self, progress: bool = True) -> dict:
        from tqdm import tqdm

        K = self.num_keyframes
        bar = tqdm(total=K, initial=self.next_keyframe, disable=not progress, unit="kf",
                   desc="keyframes", dynamic_ncols=True)
        every = self.cfg.train.checkpoint_every_keyframes
        with stop_on_sigint() as stop:  # Ctrl-C: checkpoint at the next step boundary
            for kf in iter_keyframes(self.dataset, self.indices, self.next_keyframe,
                                     self.cfg.data, self.cfg.sampling, self.norm):
                self.train_keyframe(kf)
                bar.set_postfix_str(self.postfix(), refresh=False)
                bar.update(1)
                if self.next_keyframe % every == 0 and self.next_keyframe < K:
                    self.save_checkpoint()
                if stop and self.next_keyframe < K:
                    bar.close()
                    self.stop_here(f"after keyframe {self.next_keyframe} of {K}")
            bar.close()
            # The consolidation pass is most of the time on a small map: it gets its own bar.
            final = tqdm(total=self.cfg.train.final_iterations, initial=self.final_done,
                         disable=not progress or self.cfg.train.final_iterations == 0,
                         desc="final pass", unit="it", dynamic_ncols=True)
            self.train_final(final, stop)
            final.close()
        self.save_checkpoint()
        self.export()
        return self.summary()

    def stop_here(self, where: str) -> None:
        """Checkpoint now and raise :class:`Interrupted`: the state is one the uninterrupted
        run passes through, so ``--resume`` goes on from it exactly."""
        self.save_checkpoint()
        raise Interrupted(f"interrupted {where}")

    # --- persistence ------------------------------------------------------------------------
    def save_checkpoint(self) -> Path:
        rng = {"numpy": self.rng.bit_generator.state, "torch": torch.get_rng_state()}
        if self.device.type == "cuda":
            rng["cuda"] = torch.cuda.get_rng_state(self.device)
        state = {
            "format": 2, "config": self.cfg.model_dump(mode="json"),
            "model": self.model.state_dict(), "optimizer": self.opt.state_dict(),
            "normalizer": self.norm.state_dict(), "memory": self.memory.state_dict(),
            "next_keyframe": self.next_keyframe, "final_done": self.final_done,
            "stats": self.stats, "rng": rng,
        }
        path = self.run_dir / CHECKPOINT_NAME
        save_state(state, path)
        return path

    def load_checkpoint(self, path: Path, force: bool = False) -> None:
        """Continue from ``path``; refuses (unless ``force``) when this trainer's config differs
        from the one the checkpoint was trained with."""
        state = load_state(path, ("config", "model", "optimizer", "normalizer", "memory",
                                  "next_keyframe", "final_done", "stats", "rng"))
        with restoring(path):  # a damaged state is one sentence, not a traceback
            if not force:
                check_same_config(state["config"], self.cfg.model_dump(mode="json"), path)
            norm = check_normalizer(Normalizer.from_state_dict(state["normalizer"]), path)
            # The per-point fields (the memory's other entries, e.g. origins, have their own rows).
            check_points_state({k: state["memory"][k] for k in REPLAY_FIELDS}, path)
            if isinstance(state["stats"], dict):  # a checkpoint from before it was counted
                state["stats"].setdefault("surface_points", 0)
            if set(state["stats"]) != set(self.stats) or min(
                    int(state["next_keyframe"]), int(state["final_done"])) < 0:
                raise KeyError("stats")
            torch_rng = state["rng"]["torch"]
            if not isinstance(torch_rng, torch.Tensor) or torch_rng.dtype != torch.uint8:
                raise TypeError("rng")
            check_position(state, path, self.num_keyframes)
            check_memory(state["memory"], path, self.cfg.model.num_classes)
            check_weights(state["model"], self.model, path)
            self.norm = norm
            self.sampler.norm = self.norm
            load_weights(self.model, state["model"], path)
            self.opt.load_state_dict(state["optimizer"])
            check_optimizer(self.opt, path)
            self.memory.load_state_dict(state["memory"])
            self.next_keyframe = int(state["next_keyframe"])
            self.final_done = int(state["final_done"])
            self.stats = state["stats"]
            self.rng.bit_generator.state = state["rng"]["numpy"]
            torch.set_rng_state(state["rng"]["torch"])
            if self.device.type == "cuda" and "cuda" in state["rng"]:
                torch.cuda.set_rng_state(state["rng"]["cuda"], self.device)

    def export_points(self) -> tuple[np.ndarray, np.ndarray]:
        """The map points the query map keeps for the mesher's mask and nearest-label colours:
        the replay memory, thinned to one point per ``train.export_points_voxel_m``."""
        return self.memory.thinned(self.cfg.train.export_points_voxel_m)

    def export(self) -> Path:
        points = self.export_points()
        return save_scene_model(
            self.run_dir, self.model, self.cfg.model.model_dump(mode="json"),
            self.norm.state_dict(), *points, self.summary(points),
        )

    def summary(self, points: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
        """The run's figures; ``points``: :meth:`export_points`, when the caller has them."""
        s = self.stats
        xyz, ids = points if points is not None else self.export_points()
        weights = model_bytes(self.model, self.cfg.model.save_dtype)
        query = weights + int(xyz.nbytes + ids.nbytes)
        optim = _optimizer_bytes(self.opt)
        return {
            "keyframes": s["keyframes"], "iterations": s["iterations"],
            "train_s": s["train_s"], "points_per_s": s["points"] / max(s["train_s"], 1e-9),
            "dropped_out_of_bounds": s["dropped_out_of_bounds"],
            "removed_dynamic": s["removed_dynamic"], "replay_points": len(self.memory),
            "replay_bytes": self.memory.nbytes, "optimizer_bytes": optim,
            "model_bytes": weights, "map_points": int(len(xyz)),
            "query_map_bytes": query, "mapping_state_bytes": query + self.memory.nbytes + optim,
            "half_extent_m": self.norm.half_extent_m, "loss_terms": s["last_terms"],
            "surface_points_per_s": s["surface_points"] / max(s["train_s"], 1e-9),
            "threads": self.threads,
        }


def _optimizer_bytes(opt: torch.optim.Optimizer) -> int:
    """Bytes of the optimiser's state tensors (Adam: two moments per parameter)."""
    return int(sum(v.numel() * v.element_size() for st in opt.state.values()
                   for v in st.values() if torch.is_tensor(v)))

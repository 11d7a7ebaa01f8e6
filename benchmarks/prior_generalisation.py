"""How the car prior completes cars it was never built from: held-out types, a primitive family,
and detection errors.

    B=benchmarks/prior_generalisation.py
    nice -n 10 .venv/bin/python $B cache --per-type 40 --samples 16000
    nice -n 10 .venv/bin/python $B train --hold-out pickup --out /tmp/loto/pickup.pt --epochs 60
    nice -n 10 .venv/bin/python $B eval --prior /tmp/loto/pickup.pt --types pickup --cars 3
    nice -n 10 .venv/bin/python $B eval --prior priors/car.pt --types primitive --cars 8
    nice -n 10 .venv/bin/python $B robustness --prior priors/car.pt --cars 4

Cars are seen as :mod:`panomap.instance.views` simulates (an HDL-64 driving past one side, 5
scans over 16 m, 5 m away), boxed from their points as ``panomap instances`` boxes them
(:func:`panomap.instance.extract.fit_box`), completed with :func:`panomap.instance.fit.fit_car`
and scored against the whole true mesh, hidden sides and underside included
(:func:`panomap.instance.evaluate.score_completion`: CD-L1 and F@0.1 m, 20k points a side).
Evaluation cars use seeds from HELDOUT_SEED_BASE + 500,000, which no prior trains on. The
robustness run starts from the true box and adds one detection error at a time. torch uses one
thread; every figure in BENCHMARKS.md names the command that made it.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from panomap.config import Config, InstanceConfig
from panomap.instance.evaluate import EvalSettings, score_completion
from panomap.instance.extract import fit_box
from panomap.instance.fit import fit_car
from panomap.instance.prior import CarPrior
from panomap.instance.views import ViewSettings, drive_by, perturb_box, place
from panomap.sim.cars import CAR_TYPES, HELDOUT_SEED_BASE, make_car, make_primitive_car

EVAL_SEED_BASE = HELDOUT_SEED_BASE + 500_000
TRAIN_SEED_STRIDE = 10_000  # type k trains on seeds k * stride + i
SHIPPED = Config().instance  # the config's defaults: the fit ``panomap instances`` runs
DEFAULT_CACHE = Path.home() / ".cache" / "panomap" / "sdf" / "family7"


def eval_car(car_type: str, i: int):
    seed = EVAL_SEED_BASE + 1000 * (CAR_TYPES.index(car_type) + 1 if car_type in CAR_TYPES
                                    else 0) + i
    return make_primitive_car(seed) if car_type == "primitive" else make_car(seed, car_type)


def training_set(types: list[str], per_type: int):
    for k, t in enumerate(CAR_TYPES):
        if t in types:
            for i in range(per_type):
                seed = k * TRAIN_SEED_STRIDE + i
                yield f"{t}_{seed:06d}", make_car(seed, t).mesh


def cmd_cache(args) -> None:
    from panomap.instance.sdf_samples import build_cache

    build_cache(training_set(list(CAR_TYPES), args.per_type), args.cache, args.samples)


def cmd_train(args) -> None:
    from panomap.config import PriorConfig
    from panomap.instance.sdf_samples import build_cache, load_cache
    from panomap.instance.train_prior import train_prior

    types = [t for t in CAR_TYPES if t not in args.hold_out]
    paths = build_cache(training_set(types, args.per_type), args.cache, args.samples)
    cfg = PriorConfig(epochs=args.epochs, shapes_per_batch=8, points_per_shape=1024,
                      decoder_learning_rate=args.decoder_lr, latent_learning_rate=args.latent_lr,
                      time_limit_min=args.time_limit_min, seed=args.seed, latent_dim=64,
                      hidden_dim=args.hidden_dim, num_layers=6)
    t0 = time.process_time()
    prior = train_prior(load_cache(paths), [p.stem for p in paths], args.out, cfg,
                        resume=args.resume)
    print(json.dumps({"out": str(args.out), "shapes": len(paths), "held_out": args.hold_out,
                      "epochs": prior.info["epochs_done"],
                      "final_loss": prior.info["loss_history"][-1],
                      "cpu_s": round(time.process_time() - t0, 1)}))


XY = (10.0, -4.0)  # where every benchmark car stands: 5 m beside the drive-by's track


def seen(car, view_cfg: ViewSettings, seed: int):
    """The car placed at a yaw drawn from ``seed`` and seen by the drive-by: (view, yaw)."""
    yaw = float(np.random.default_rng(seed).uniform(-np.pi, np.pi))
    return drive_by(car.mesh, view_cfg, yaw=yaw, xy=XY), yaw


def complete(prior, car, view_cfg: ViewSettings, fit_cfg: InstanceConfig, box_error=None,
             seed: int = 0) -> dict:
    """One car seen, boxed (from its points, or its true box with ``box_error``), completed and
    scored; with the fit's residual."""
    view, yaw = seen(car, view_cfg, seed)
    if box_error is None:
        box = fit_box(view.points, view.origins, ground_z=0.0)
    else:
        box = perturb_box(view.box, *box_error, seed=seed)
    t0 = time.process_time()
    result = fit_car(prior, box, view.points, view.origins, fit_cfg)
    fit_cpu_s = time.process_time() - t0
    score = score_completion(None if result is None else result.mesh, place(car.mesh, yaw, XY),
                             EvalSettings())
    return {"type": car.car_type, "seed": car.seed, "points": len(view.points),
            "cd_l1_m": None if score is None else score["chamfer_l1_m"],
            "f_0.1": None if score is None else score["f_0.1"],
            "residual_m": None if result is None else result.residual_m,
            "box_height_m": None if result is None else round(float(result.box.size[2]), 3),
            "fit_cpu_s": round(fit_cpu_s, 2)}


def _fit_cfg(args) -> InstanceConfig:
    shipped = SHIPPED
    iterations, max_points, grid = ((shipped.fit_iterations, shipped.fit_max_points,
                                     shipped.grid_resolution) if args.shipped_fit
                                    else (args.iterations, args.max_points, 48))
    return InstanceConfig.model_validate(shipped.model_dump() | dict(
        fit_iterations=iterations, fit_max_points=max_points, grid_resolution=grid,
        fit_pose=not args.no_pose, fit_mirror=not args.no_mirror,
        fit_pose_learning_rate=args.pose_lr, observed_union_m=args.union_m,
        adapt_steps=args.adapt_steps, adapt_learning_rate=args.adapt_lr,
        adapt_anchor_weight=args.anchor_weight,
        censored_height_extra_m=() if args.no_height else shipped.censored_height_extra_m,
        fit_ground_depth_m=None if args.no_ground else shipped.fit_ground_depth_m,
        fit_select_by=args.select_by))


def _mean(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["cd_l1_m"] is not None]
    return {"cars": len(rows), "failed": len(rows) - len(ok),
            "cd_l1_m": float(np.mean([r["cd_l1_m"] for r in ok])) if ok else None,
            "f_0.1": float(np.mean([r["f_0.1"] for r in ok])) if ok else None}


def cmd_eval(args) -> None:
    prior = CarPrior.load(args.prior)
    fit_cfg = _fit_cfg(args)
    rows = []
    for t in args.types:
        for i in range(args.first_car, args.first_car + args.cars):
            rows.append(complete(prior, eval_car(t, i), ViewSettings(seed=i), fit_cfg, seed=i))
            print(json.dumps(rows[-1]), flush=True)
    by_type = {t: _mean([r for r in rows if r["type"] == t]) for t in args.types}
    out = {"prior": str(args.prior), "pose": not args.no_pose, "mirror": not args.no_mirror,
           "height": not args.no_height, "ground": not args.no_ground,
           "adapt_steps": args.adapt_steps, "union_m": args.union_m,
           "fit": {k: getattr(fit_cfg, k)
                   for k in ("fit_iterations", "fit_max_points", "grid_resolution",
                             "fit_select_by")},
           "by_type": by_type,
           "mean": _mean(rows), "cars": rows}
    print(json.dumps({"by_type": by_type, "mean": out["mean"]}, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")


# One detection error at a time, growing (the levels are options): yaw (its sign alternates over
# the cars), the box centre moved in a random horizontal direction, the size scaled; then
# one-side views with the true box: a shorter drive-by, down to one scan abeam (track 0 m).
def _errors(args) -> dict[str, list[tuple[float, float, float]]]:
    return {"yaw_deg": [(np.radians(d), 0.0, 0.0) for d in args.yaw_deg],
            "centre_m": [(0.0, m, 0.0) for m in args.centre_m],
            "size_pct": [(0.0, 0.0, f / 100.0) for f in args.size_pct]}


def cmd_robustness(args) -> None:
    prior = CarPrior.load(args.prior)
    cars = [eval_car(args.types[i % len(args.types)], 100 + i) for i in range(args.cars)]
    fit_cfg = _fit_cfg(args)

    def run(err, track: float = 16.0) -> dict:
        rows = []
        for i, c in enumerate(cars):
            e = (err[0] * (-1) ** i, err[1], err[2])
            view = ViewSettings(seed=i, track_m=track, num_scans=5 if track else 1)
            rows.append(complete(prior, c, view, fit_cfg, e, seed=i))
        return _mean(rows)

    curves = {"none": [{"level": 0.0, **run((0.0, 0.0, 0.0))}]}
    print("none", curves["none"][-1], flush=True)
    for axis, levels in _errors(args).items():
        for err in levels:
            level = {"yaw_deg": np.degrees(err[0]), "centre_m": err[1], "size_pct": 100 * err[2]}
            curves.setdefault(axis, []).append({"level": round(float(level[axis]), 3),
                                                **run(err)})
            print(axis, curves[axis][-1], flush=True)
    for track in args.tracks_m:
        curves.setdefault("track_m", []).append({"level": track, **run((0.0, 0.0, 0.0), track)})
        print("track_m", curves["track_m"][-1], flush=True)
    out = {"prior": str(args.prior), "pose": not args.no_pose, "mirror": not args.no_mirror,
           "types": args.types, "curves": curves}
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")


def cmd_censoring(args) -> None:
    """Per car, seen as ``eval`` sees it: its height, its box's, the median |n_z| of its
    highest hits and whether the fit treats its top as cut off."""
    from panomap.instance.ground import top_band_abs_nz, top_is_censored

    for t in args.types:
        for i in range(args.cars):
            car = eval_car(t, i)
            view, _ = seen(car, ViewSettings(seed=i), i)
            box = fit_box(view.points, view.origins, ground_z=0.0)
            print(json.dumps({"type": t, "seed": car.seed, "height_m": round(car.size_m[2], 3),
                              "box_height_m": round(float(box.size[2]), 3),
                              "top_abs_nz": round(top_band_abs_nz(view.points), 4),
                              "cut_off": top_is_censored(view.points, view.origins,
                                                         SHIPPED.sensor_top_elevation_deg)}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("cache")
    t = sub.add_parser("train")
    t.add_argument("--hold-out", nargs="*", default=[], choices=CAR_TYPES)
    t.add_argument("--out", type=Path, required=True)
    t.add_argument("--epochs", type=int, default=60)
    t.add_argument("--time-limit-min", type=float, default=4.0)
    t.add_argument("--hidden-dim", type=int, default=128)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--decoder-lr", type=float, default=1e-3)
    t.add_argument("--latent-lr", type=float, default=2e-3)
    t.add_argument("--resume", action="store_true")
    for p in (c, t):
        p.add_argument("--per-type", type=int, default=40)
        p.add_argument("--samples", type=int, default=16_000)
        p.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    e = sub.add_parser("eval")
    e.add_argument("--types", nargs="+", default=list(CAR_TYPES),
                   choices=[*CAR_TYPES, "primitive"])
    e.add_argument("--first-car", type=int, default=0, help="Index of the first car per type.")
    k = sub.add_parser("censoring", help="Which cars' tops the fit treats as cut off.")
    k.add_argument("--types", nargs="+", default=[*CAR_TYPES, "primitive"])
    k.add_argument("--cars", type=int, default=6)
    r = sub.add_parser("robustness")
    r.add_argument("--types", nargs="+", default=list(CAR_TYPES), choices=CAR_TYPES)
    r.add_argument("--yaw-deg", nargs="*", type=float, default=[5.0, 10.0])
    r.add_argument("--centre-m", nargs="*", type=float, default=[0.15, 0.3])
    r.add_argument("--size-pct", nargs="*", type=float, default=[-10.0, -5.0, 5.0, 10.0])
    r.add_argument("--tracks-m", nargs="*", type=float, default=[6.0, 0.0])
    for p in (e, r):
        p.add_argument("--prior", type=Path, required=True)
        p.add_argument("--cars", type=int, default=3)
        p.add_argument("--iterations", type=int, default=60)
        p.add_argument("--max-points", type=int, default=1000)
        p.add_argument("--shipped-fit", action="store_true",
                       help="Adam steps, points and grid as the config ships them (what "
                       "`panomap instances` runs) instead of the lighter 60 / 1000 / 48.")
        p.add_argument("--no-pose", action="store_true", help="Fit z only (the old fit).")
        p.add_argument("--no-mirror", action="store_true", help="No mirrored points.")
        p.add_argument("--no-height", action="store_true",
                       help="No taller boxes for cars cut off at the top beam.")
        p.add_argument("--no-ground", action="store_true",
                       help="No free space below the ground.")
        p.add_argument("--select-by", choices=("residual", "loss"),
                       default=SHIPPED.fit_select_by,
                       help="What picks the heading ('loss': the fit before 2026-12-20).")
        p.add_argument("--pose-lr", type=float, default=SHIPPED.fit_pose_learning_rate)
        p.add_argument("--adapt-steps", type=int, default=0,
                       help="Fine-tune the decoder on each car (0: off).")
        p.add_argument("--adapt-lr", type=float, default=SHIPPED.adapt_learning_rate)
        p.add_argument("--anchor-weight", type=float, default=SHIPPED.adapt_anchor_weight)
        p.add_argument("--union-m", type=float, default=0.0,
                       help="Replace the completion's faces this near the points by a mesh of "
                       "the points, carving what the sensor saw through (0: off).")
        p.add_argument("--json", type=Path)
    args = ap.parse_args()
    torch.set_num_threads(1)
    {"cache": cmd_cache, "train": cmd_train, "eval": cmd_eval, "censoring": cmd_censoring,
     "robustness": cmd_robustness}[args.cmd](args)


if __name__ == "__main__":
    main()

"""Ray-casting cost of one scan: ``python -m panomap.sim.bench [--preset small] [--scan 50]``.

Prints the static scene's size and cast time for the 64 x 2048 rays, and the movers' scene build
time and cast time on all rays versus only on the azimuth columns the movers cover.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _ms(fn, repeats: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats * 1000.0


def main(argv: list[str] | None = None) -> None:
    from panomap.sim import get_preset, plan
    from panomap.sim.city import City
    from panomap.sim.lidar import LidarModel, MeshScene, _cast_movers
    from panomap.sim.movers import movers_meshes

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--preset", default="small")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scan", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args(argv)
    preset = get_preset(args.preset)
    layout, poses, cars, people = plan(preset, args.seed)
    city = City(layout, preset.ground_cell_m)
    lidar = LidarModel()
    pose = poses[args.scan]
    origin = pose[:3, 3]
    dirs = np.einsum("ij,kj->ik", lidar.directions(), pose[:3, :3]).astype(np.float32)
    static = city.scene_at(origin[:2], lidar.max_range_m + 20.0)
    faces = int(static.semantic.shape[0])
    meshes = movers_meshes(layout.net, cars, people, args.scan, origin[:2], 100.0)
    movers = MeshScene(meshes)
    cast_ms = _ms(lambda: static.cast(origin, dirs), args.repeats)
    print(f"static scene: {faces} faces, cast {cast_ms:.1f} ms for {len(dirs)} rays")
    print(f"movers: {len(meshes)} meshes, {sum(m.num_faces for m in meshes)} faces, build "
          f"{_ms(lambda: MeshScene(meshes), args.repeats):.2f} ms, cast on all rays "
          f"{_ms(lambda: movers.cast(origin, dirs), args.repeats):.1f} ms, on their columns "
          f"{_ms(lambda: _cast_movers(lidar, movers, origin, dirs), args.repeats):.1f} ms")


if __name__ == "__main__":
    main()

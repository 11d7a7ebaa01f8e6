"""What stands in the city: buildings, fences, hedges, trees, poles, signs and parked cars.

Blocks are the rectangles between roads. Lots line every block side that faces a road; street
furniture stands on the sidewalk and parked cars in the parking strip. Every object is built at
once as a labelled mesh and filed under the tile that holds its anchor point.
"""

from __future__ import annotations

import numpy as np

from panomap.sim import furniture
from panomap.sim.parts import Layout, Side
from panomap.sim.presets import Preset
from panomap.sim.roads import LANE_W, PARK_OUTER, PARK_W, WALK_OUTER, WALK_W, RoadNetwork


def _blocks(net: RoadNetwork) -> list[tuple[float, float, float, float, list[bool]]]:
    """Lot rectangles (x0, x1, y0, y1) with which of (south, north, west, east) face a road."""
    h = net.half

    def spans(roads: np.ndarray) -> list[tuple[float, float, bool, bool]]:
        inner = [r for r in roads if -h < r < h]
        edges = [(-h, False)] + [(r, True) for r in inner] + [(h, False)]
        out = []
        for (a, ra), (b, rb) in zip(edges[:-1], edges[1:], strict=True):
            lo, hi = a + (WALK_OUTER if ra else 0.0), b - (WALK_OUTER if rb else 0.0)
            if hi - lo > 6.0:
                out.append((lo, hi, ra, rb))
        return out

    return [(x0, x1, y0, y1, [ry0, ry1, rx0, rx1])
            for x0, x1, rx0, rx1 in spans(net.x_roads) for y0, y1, ry0, ry1 in spans(net.y_roads)]


def _sides(x0: float, x1: float, y0: float, y1: float, faces: list[bool]) -> list[Side]:
    w, d = x1 - x0, y1 - y0
    cand = [
        Side(np.array([x0, y0]), np.array([1.0, 0.0]), np.array([0.0, 1.0]), w, d),
        Side(np.array([x1, y1]), np.array([-1.0, 0.0]), np.array([0.0, -1.0]), w, d),
        Side(np.array([x0, y1]), np.array([0.0, -1.0]), np.array([1.0, 0.0]), d, w),
        Side(np.array([x1, y0]), np.array([0.0, 1.0]), np.array([-1.0, 0.0]), d, w),
    ]
    return [s for s, f in zip(cand, faces, strict=True) if f]


def build_layout(preset: Preset, rng: np.random.Generator, progress: bool = False) -> Layout:
    net = RoadNetwork.generate(preset.half_size_m, preset.block_pitch_m, preset.road_phase,
                               preset.pitch_jitter_m, rng)
    lay = Layout(net, preset.tile_m)
    car_counter = [0]
    blocks = _blocks(net)
    if progress:
        from tqdm import tqdm

        blocks = tqdm(blocks, desc="city blocks", unit="block")
    for x0, x1, y0, y1, faces in blocks:
        taken: list[np.ndarray] = []  # footprints (x0, y0, x1, y1) already used in this block
        sides = _sides(x0, x1, y0, y1, faces)
        for side in sides:
            _lots(lay, side, preset, rng, taken)
        for side in sides:
            _street(lay, side, rng)
            if rng.random() < preset.parked_side_prob:
                _parking(lay, side, preset, rng, car_counter)
            # People walk on the inner part of the sidewalk, clear of trunks and lamp posts.
            lay.walks.append((side.at(0.0, PARK_OUTER + 0.7 * WALK_W),
                              side.at(side.length, PARK_OUTER + 0.7 * WALK_W)))
        _garden(lay, (x0, x1, y0, y1), rng, taken)
    return lay


def _rect(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([min(a[0], b[0]), min(a[1], b[1]), max(a[0], b[0]), max(a[1], b[1])])


def _free(rect: np.ndarray, taken: list[np.ndarray], margin: float = 0.5) -> bool:
    return all(rect[0] >= t[2] + margin or rect[2] <= t[0] - margin or rect[1] >= t[3] + margin
               or rect[3] <= t[1] - margin for t in taken)


def _lots(lay: Layout, side: Side, preset: Preset, rng: np.random.Generator,
          taken: list[np.ndarray]) -> None:
    net = lay.net
    s = rng.uniform(0.0, 3.0)
    while side.length - s > 6.0:
        width = min(rng.uniform(8.0, 20.0), side.length - s)
        depth = min(rng.uniform(8.0, 16.0), 0.45 * side.depth)
        setback = rng.uniform(0.5, 4.0)
        a, b = side.at(s, WALK_OUTER + setback), side.at(s + width, WALK_OUTER + setback + depth)
        rect = _rect(a, b)
        if _free(rect, taken) and rng.random() < preset.building_prob:
            taken.append(rect)
            tall = rng.random() < 0.2
            height = rng.uniform(12.0, 30.0) if tall else rng.uniform(4.0, 12.0)
            for part in furniture.building(net, rect, height, side.n, rng):
                lay.add(0.5 * (rect[:2] + rect[2:]), part)
        elif _free(rect, taken):
            taken.append(rect)
            furniture.front_boundary(lay, net, side, s, width, rng)
        gap = rng.uniform(0.5, 4.0)
        if gap > 1.0:  # a fence or hedge closes the gap between two lots
            furniture.front_boundary(lay, net, side, s + width,
                                     min(gap, side.length - s - width), rng)
        s += width + gap


def _street(lay: Layout, side: Side, rng: np.random.Generator) -> None:
    """Trees, lamps and signs on the sidewalk of one side."""
    net = lay.net
    s = rng.uniform(3.0, 8.0)
    while s < side.length - 3.0:
        if rng.random() < 0.7:
            p = side.at(s, PARK_OUTER + 1.2)
            lay.add(p, furniture.tree(net, p, rng))
        s += rng.uniform(7.0, 12.0)
    s = rng.uniform(5.0, 15.0)
    while s < side.length - 3.0:
        p = side.at(s + 3.5, PARK_OUTER + 0.4)  # between two trees' spacing, at the curb
        lay.add(p, furniture.lamp(net, p, -side.n, rng))
        s += rng.uniform(22.0, 30.0)
    for s_end in (1.0, side.length - 1.0):
        if rng.random() < 0.6:
            p = side.at(s_end, PARK_OUTER + 0.5)
            lay.add(p, furniture.sign(net, p, -side.n, rng))


def _parking(lay: Layout, side: Side, preset: Preset, rng: np.random.Generator,
             counter: list[int]) -> None:
    from panomap.sim.cars import HELDOUT_SEED_BASE

    heading = np.array([-side.n[1], side.n[0]])  # traffic keeps right: the kerb is on its right
    s = rng.uniform(1.0, 4.0)
    while s < side.length - 6.5:
        if rng.random() < preset.parked_fill:
            k = counter[0]
            counter[0] += 1
            seed = HELDOUT_SEED_BASE + (k % preset.car_pool if preset.car_pool else k)
            car = furniture.car_shape(seed)
            yaw = float(np.arctan2(heading[1], heading[0]) + (np.pi if rng.random() < 0.1 else 0))
            yaw += float(rng.normal(0.0, 0.03))
            p = side.at(s + car.size_m[0] / 2 + 0.3, LANE_W + PARK_W / 2 + rng.normal(0, 0.1))
            parked = furniture.parked_car(lay.net, car, p, yaw, instance_id=k + 1)
            lay.parked.append(parked)
            lay.add(p, parked.mesh)
            s += car.size_m[0] + rng.uniform(0.8, 3.0)
        else:
            s += rng.uniform(4.0, 7.0)


def _garden(lay: Layout, rect: tuple[float, float, float, float], rng: np.random.Generator,
            taken: list[np.ndarray]) -> None:
    """Bushes and a few trees on the open terrain of a block."""
    x0, x1, y0, y1 = rect
    n = int(rng.poisson(max(1.0, (x1 - x0) * (y1 - y0) / 150.0)))
    for _ in range(n):
        p = np.array([rng.uniform(x0 + 1, x1 - 1), rng.uniform(y0 + 1, y1 - 1)])
        r = rng.uniform(0.4, 1.3) if rng.random() < 0.7 else 2.5
        if not _free(np.r_[p - r, p + r], taken, margin=0.3):
            continue
        taken.append(np.r_[p - r, p + r])
        mesh = furniture.bush(lay.net, p, r, rng) if r < 2 else furniture.tree(lay.net, p, rng)
        lay.add(p, mesh)

"""Routes through the street grid: the ego vehicle's and the moving cars'.

A route is a walk over crossings (and the dead ends where roads leave the city) that keeps to the
right lane; corners are rounded with quadratic Bezier arcs. The ego vehicle advances 0.6-1.0 m
per scan, slower in turns, and tilts with the ground under its wheels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panomap.sim.roads import LANE_W, RoadNetwork

SENSOR_HEIGHT_M = 1.73
_DIRS = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]])


@dataclass
class Route:
    points: np.ndarray  # (M, 2) dense polyline
    s: np.ndarray  # (M,) arc length

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (K, 2) and headings (K,) at arc lengths ``s`` (clamped to the route)."""
        s = np.clip(np.asarray(s, float), 0.0, self.length)
        xy = np.stack([np.interp(s, self.s, self.points[:, k]) for k in (0, 1)], axis=1)
        a = np.clip(s - 0.5, 0.0, self.length)
        b = np.clip(s + 0.5, 0.0, self.length)
        d = np.stack([np.interp(b, self.s, self.points[:, k]) - np.interp(a, self.s,
                      self.points[:, k]) for k in (0, 1)], axis=1)
        return xy, np.arctan2(d[:, 1], d[:, 0])


class Grid:
    """Crossings plus dead ends where each road meets the city boundary."""

    def __init__(self, net: RoadNetwork) -> None:
        h = net.half
        self.xs = np.r_[-h, net.x_roads[np.abs(net.x_roads) < h], h]
        self.ys = np.r_[-h, net.y_roads[np.abs(net.y_roads) < h], h]

    def xy(self, node: tuple[int, int]) -> np.ndarray:
        return np.array([self.xs[node[0]], self.ys[node[1]]])

    def moves(self, node: tuple[int, int]) -> list[int]:
        """Directions (indices into _DIRS) along a road to a neighbouring node."""
        i, j = node
        out = []
        for k, (di, dj) in enumerate(_DIRS):
            road = 0 < j < len(self.ys) - 1 if di else 0 < i < len(self.xs) - 1
            if road and 0 <= i + di < len(self.xs) and 0 <= j + dj < len(self.ys):
                out.append(k)
        return out

    def is_dead_end(self, node: tuple[int, int]) -> bool:
        return node[0] in (0, len(self.xs) - 1) or node[1] in (0, len(self.ys) - 1)


def walk(grid: Grid, start: tuple[int, int], heading: int, length_m: float,
         rng: np.random.Generator, turn_prob: float = 0.5) -> list[tuple[int, int]]:
    """Nodes of a random walk of at least ``length_m`` (or until a dead end): no U-turns."""
    nodes = [start]
    travelled = 0.0
    while travelled < length_m:
        node = nodes[-1]
        options = [k for k in grid.moves(node) if k != (heading + 2) % 4]
        if not options:
            break
        ahead = [k for k in options if k == heading]
        turns = [k for k in options if k != heading and not grid.is_dead_end(_step(node, k))]
        if turns and (not ahead or rng.random() < turn_prob or grid.is_dead_end(
                _step(node, heading))):
            heading = int(rng.choice(turns))
        elif ahead:
            heading = ahead[0]
        else:
            heading = int(rng.choice(options))
        nxt = _step(node, heading)
        travelled += float(np.linalg.norm(grid.xy(nxt) - grid.xy(node)))
        nodes.append(nxt)
        if grid.is_dead_end(nxt):
            break
    return nodes


def _step(node: tuple[int, int], k: int) -> tuple[int, int]:
    return node[0] + int(_DIRS[k][0]), node[1] + int(_DIRS[k][1])


def lane_route(corners: np.ndarray, offset: float = LANE_W / 2, spacing: float = 0.2) -> Route:
    """Dense right-lane polyline through node positions ``corners`` (K, 2), corners rounded."""
    d = np.diff(corners, axis=0)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    right = np.stack([d[:, 1], -d[:, 0]], axis=1)
    pts = [corners[0] + offset * right[0]]
    for k in range(1, len(corners) - 1):
        d1, d2 = d[k - 1], d[k]
        cross = float(d1[0] * d2[1] - d1[1] * d2[0])
        if abs(cross) > 0.5:  # a turn: where the two lane lines meet
            c = corners[k] + offset * right[k - 1] + offset * right[k]
            turn_left = cross > 0
            r = 8.0 if turn_left else 5.0
            seg_in = np.linalg.norm(corners[k] - corners[k - 1])
            seg_out = np.linalg.norm(corners[k + 1] - corners[k])
            r = min(r, 0.45 * seg_in, 0.45 * seg_out)
            a, b = c - r * d1, c + r * d2
            u = np.linspace(0.0, 1.0, 16)[:, None]
            pts.extend((1 - u) ** 2 * a + 2 * u * (1 - u) * c + u**2 * b)
    pts.append(corners[-1] + offset * right[-1])
    return _densify(np.asarray(pts), spacing)


def _densify(pts: np.ndarray, spacing: float) -> Route:
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    keep = np.r_[True, seg > 1e-6]
    pts = pts[keep]
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    fine = np.arange(0.0, s[-1], spacing)
    fine = np.r_[fine, s[-1]]
    dense = np.stack([np.interp(fine, s, pts[:, k]) for k in (0, 1)], axis=1)
    return Route(dense, fine)


def ego_route(net: RoadNetwork, length_m: float, rng: np.random.Generator) -> tuple[Route, float]:
    """The ego route from near the city centre, and the arc length where the drive starts."""
    grid = Grid(net)
    inner = [(i, j) for i in range(1, len(grid.xs) - 1) for j in range(1, len(grid.ys) - 1)]
    dist = [np.linalg.norm(grid.xy(n)) for n in inner]
    centre = inner[int(np.argmin(dist))]
    moves = grid.moves(centre)
    # Prefer arriving from another crossing, so that the drive starts with city on all sides.
    inside = [k for k in moves if not grid.is_dead_end(_step(centre, (k + 2) % 4))]
    heading = int(rng.choice(inside or moves))
    back = _step(centre, (heading + 2) % 4)
    nodes = [back] + walk(grid, centre, heading, length_m, rng, turn_prob=0.7)
    route = lane_route(np.array([grid.xy(n) for n in nodes]))
    first_leg = float(np.linalg.norm(grid.xy(centre) - grid.xy(back)))
    return route, 0.5 * first_leg


def ego_arc_lengths(route: Route, start: float, num_scans: int, rng: np.random.Generator
                    ) -> np.ndarray:
    """Where the ego is at each scan: 0.6-1.0 m steps, a smooth speed profile, slower in turns."""
    k = np.arange(num_scans)
    phase, period = rng.uniform(0, 2 * np.pi), rng.uniform(40, 90)
    step = 0.8 + 0.15 * np.sin(2 * np.pi * k / period + phase)
    s = start + np.r_[0.0, np.cumsum(step[:-1])]
    _, h0 = route.at(s - 2.0)
    _, h1 = route.at(s + 2.0)
    turning = np.abs(np.angle(np.exp(1j * (h1 - h0)))) > 0.2
    step = np.clip(np.where(turning, step * 0.8, step), 0.6, 1.0)
    return start + np.r_[0.0, np.cumsum(step[:-1])]


def vehicle_poses(net: RoadNetwork, xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """World-from-LiDAR poses (K, 4, 4): the car sits on the ground with its wheels, the sensor
    1.73 m above the road."""
    f = np.stack([np.cos(yaw), np.sin(yaw)], 1)
    left = np.stack([-f[:, 1], f[:, 0]], 1)

    def h(p: np.ndarray) -> np.ndarray:
        return net.road_height(p[:, 0], p[:, 1])

    pitch = -np.arctan((h(xy + 1.4 * f) - h(xy - 1.4 * f)) / 2.8)
    roll = np.arctan((h(xy + 0.8 * left) - h(xy - 0.8 * left)) / 1.6)
    poses = np.tile(np.eye(4), (len(xy), 1, 1))
    for k in range(len(xy)):
        poses[k, :3, :3] = _rz(yaw[k]) @ _ry(pitch[k]) @ _rx(roll[k])
    poses[:, :2, 3] = xy
    poses[:, 2, 3] = h(xy) + SENSOR_HEIGHT_M
    return poses


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])

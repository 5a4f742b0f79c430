"""Limits of exploration (DESIGN.md section 4), computed from the scenario's ground truth: how fast an
explorer could cover a building at all, and how much of a mission's own time to X % is due to its route.

- ``greedy``: the greedy explorer that already knows the map: from where it stands it drives the shortest path
  (0.3 m clear of obstacles) to the viewpoint (a 0.3 m lattice) with the most not-yet-seen area per metre, seeing
  along the way with a 3.5 m, 720-ray 2D LiDAR on the true geometry. DESIGN.md quotes 101 s to 75 % for it.
- ``laps``: square laps around the room's centre at a fixed distance inside the outer walls, after a straight
  leg from the start: the shape of route the greedy explorer and ours drive.
- ``--runs DIR...``: a mission's true trajectory (``groundtruth.tum``) seen with the same ideal sensor: its time
  to X % with nothing lost to mapping (keyframes, ray gaps, the map's thresholds), only to the route, both at
  0.26 m/s and as driven (compare with the mission's own ``time_to_75_s``: the difference is the mapping's).

Coverage here is the fraction of the true free cells (0.05 m grid, connected to the start) within sight; times
are path length / 0.26 m/s (the Waffle's top speed; missions average about 0.25 m/s, as the wheel speed limit
slows turns). A second table splits each route's time to 75 % into its parts. The wheels' rims move at
v -+ omega b/2 and neither may pass 0.26 m/s, so |v| + (b/2) |omega| <= 0.26 m/s at every instant, and a route of
length L whose heading turns through Theta in all takes at least T = (L + (b/2) Theta) / 0.26 m/s (b/2 = 0.1435 m:
0.55 s per radian of turning, 3.5 s for one lap round a room, however wide the curves). Theta is counted on the
route simplified to 0.1 m (a grid path's staircase is not turning), from the start's heading; for a mission,
on its true headings. Run: ``.venv/bin/python benchmarks/explore_limits.py [--scenario warehouse] [--runs DIR
...]`` (about 15 s, and 15 s per run).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
from scipy import ndimage
from skimage.graph import MCP_Geometric

from sarbot.core.grid import FREE, distance_to
from sarbot.world.geometry import cast_rays, rasterize, scenario_shapes
from sarbot.world.scenario import Scenario, load_scenario

RES_M = 0.05  # the coverage grid of DESIGN.md section 4
RANGE_M = 3.5
SPEED_MPS = 0.26
HALF_TRACK_M = 0.1435  # the Waffle's wheel separation / 2
LIDAR_HEIGHT_M = 0.17
LEVELS = (0.5, 0.75, 0.9, 0.99)


class Sight:
    """The true free cells reachable from the start, and which of them a 2D LiDAR at a point sees."""

    def __init__(self, scenario: Scenario, rays: int = 720) -> None:
        self.scenario = scenario
        self.shapes = scenario_shapes(scenario)
        self.truth = rasterize(scenario, RES_M)
        free = self.truth.data == FREE
        labels, _ = ndimage.label(free)
        i, j = self.truth.world_to_cell(*scenario.robot.start[:2])
        self.reach = labels == labels[int(j), int(i)]
        h, w = free.shape
        self.index = np.full(h * w, -1, dtype=np.int64)
        cells = np.flatnonzero(self.reach.ravel())
        self.index[cells] = np.arange(len(cells))
        self.cells = len(cells)
        self.angles = np.linspace(-math.pi, math.pi, rays, endpoint=False)
        self.clear = self.reach & (distance_to(~free) * RES_M >= 0.3)  # where the robot's centre may go

    def seen_from(self, x: float, y: float) -> npt.NDArray[np.int64]:
        """Indices of the reachable free cells that rays from (x, y) pass over before their first hit."""
        r = cast_rays((x, y), self.angles, self.shapes, RANGE_M, LIDAR_HEIGHT_M)
        r = np.where(np.isfinite(r), r, RANGE_M)
        t = np.minimum(np.arange(0.0, RANGE_M + 1e-9, RES_M / 2)[None, :], r[:, None])
        px = x + np.cos(self.angles)[:, None] * t
        py = y + np.sin(self.angles)[:, None] * t
        i, j = self.truth.world_to_cell(px.ravel(), py.ravel())
        h, w = self.reach.shape
        k = self.index[np.clip(j, 0, h - 1) * w + np.clip(i, 0, w - 1)]
        return np.unique(k[k >= 0])


def along(sight: Sight, points: Sequence[tuple[float, float]], step_m: float = 0.2) -> list[tuple[float, float]]:
    """(path length m, coverage) sampled every ``step_m`` along a polyline, seeing from each sample."""
    seen = np.zeros(sight.cells, dtype=bool)
    seen[sight.seen_from(*points[0])] = True
    out, length = [(0.0, float(seen.mean()))], 0.0
    for a, b in itertools.pairwise(points):
        seg = math.hypot(b[0] - a[0], b[1] - a[1])
        n = max(1, math.ceil(seg / step_m))
        for s in range(1, n + 1):
            seen[sight.seen_from(a[0] + (b[0] - a[0]) * s / n, a[1] + (b[1] - a[1]) * s / n)] = True
            out.append((length + seg * s / n, float(seen.mean())))
        length += seg
    return out


def greedy(
    sight: Sight, lattice_m: float = 0.3, stop_at: float = 0.995
) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """The known-map greedy explorer's (path length, coverage) curve and its route (the cells it drives over)."""
    step = max(1, round(lattice_m / RES_M))
    vj, vi = np.nonzero(sight.clear)
    keep = (vj % step == 0) & (vi % step == 0)
    vj, vi = vj[keep], vi[keep]
    vx, vy = sight.truth.cell_to_world(vi, vj)
    views = [sight.seen_from(float(x), float(y)) for x, y in zip(vx, vy, strict=True)]
    cost = np.where(sight.clear, 1.0, np.inf)
    pos = (float(sight.scenario.robot.start[0]), float(sight.scenario.robot.start[1]))
    seen = np.zeros(sight.cells, dtype=bool)
    seen[sight.seen_from(*pos)] = True
    curve, length = [(0.0, float(seen.mean()))], 0.0
    route = [pos]
    while seen.mean() < stop_at:
        i, j = sight.truth.world_to_cell(*pos)
        mcp = MCP_Geometric(cost, fully_connected=True)
        dist, _ = mcp.find_costs([(int(j), int(i))])
        d = np.asarray(dist)[vj, vi] * RES_M
        gain = np.array([np.count_nonzero(~seen[v]) for v in views]) * RES_M**2
        score = np.where((gain > 0.5) & np.isfinite(d) & (d > 0.2), gain / np.maximum(d, 0.2), -1.0)
        k = int(np.argmax(score))
        if score[k] <= 0:
            break
        path = [sight.truth.cell_to_world(pi, pj) for pj, pi in mcp.traceback((int(vj[k]), int(vi[k])))]
        for (ax, ay), (bx, by) in itertools.pairwise(path):
            length += math.hypot(float(bx - ax), float(by - ay))
            seen[sight.seen_from(float(bx), float(by))] = True
            curve.append((length, float(seen.mean())))
            route.append((float(bx), float(by)))
        pos = (float(vx[k]), float(vy[k]))
    return curve, route


def lap(scenario: Scenario, inset_m: float) -> list[tuple[float, float]]:
    """From the start east to the lap, then once round a square ``inset_m`` inside the outer walls."""
    a = min(scenario.size) / 2 - inset_m
    return [(0.0, 0.0), (a, 0.0), (a, a), (-a, a), (-a, -a), (a, -a), (a, 0.0)]


def polyline_turning(
    points: Sequence[tuple[float, float]], start_yaw: float, simplify_m: float = 0.1
) -> npt.NDArray[np.float64]:
    """(2, N) path length and total turning so far (rad) along a polyline driven from heading ``start_yaw``: the
    heading changes at the vertices of the route simplified to ``simplify_m`` (Douglas-Peucker, OpenCV), the
    first being the turn from the start's heading onto the route."""
    pts = np.asarray(points, dtype=np.float64)
    step = np.hypot(*np.diff(pts, axis=0).T)
    lengths = np.concatenate([[0.0], np.cumsum(step)])
    kept = cv2.approxPolyDP(pts.astype(np.float32).reshape(-1, 1, 2), simplify_m, False).reshape(-1, 2)
    # the simplified vertices are points of the route: their path lengths, in order
    idx, at = [], 0
    for q in kept:
        at += int(np.argmin(np.hypot(*(pts[at:] - q).T)))
        idx.append(at)
    idx = sorted(set(idx))
    v = np.diff(pts[idx], axis=0)
    headings = np.arctan2(v[:, 1], v[:, 0])
    turns = np.abs(np.angle(np.exp(1j * np.diff(np.concatenate([[start_yaw], headings])))))
    # each turn is made at the start of its leg: the simplified vertex where the leg begins
    return np.stack([lengths[idx[:-1]], np.cumsum(turns)])


def heading_turning(lengths: npt.NDArray[np.float64], yaw: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(2, N) path length and total turning so far (rad) of a driven trajectory, from its true headings."""
    turned = np.abs(np.angle(np.exp(1j * np.diff(yaw))))
    return np.stack([lengths, np.concatenate([[0.0], np.cumsum(turned)])])


def split_75(
    curve: list[tuple[float, float]],
    turning: npt.NDArray[np.float64],
    stamps: npt.NDArray[np.float64] | None = None,
    on_map_s: float | None = None,
) -> list[float] | None:
    """The route's time to 75 % in parts: its length (m) and turning (rad) to 75 %, the time that length takes at
    top speed, the wheel-limited least time with the turning, and (a mission) its time as driven and on its own
    SLAM map (NaN where not known); None when the route never gets there."""
    hit = next((d for d, c in curve if c >= 0.75), None)
    if hit is None:
        return None
    theta = float(np.interp(hit, turning[0], turning[1])) if turning.shape[1] else 0.0
    driven = float(np.interp(hit, stamps[0], stamps[1])) if stamps is not None else math.nan
    on_map = float(on_map_s) if on_map_s is not None else math.nan
    return [hit, theta, hit / SPEED_MPS, (hit + HALF_TRACK_M * theta) / SPEED_MPS, driven, on_map]


def split_row(name: str, parts: list[float] | None) -> str:
    if parts is None:
        return f"| {name} | never | | | | | |"
    units = ("m", "rad", "s", "s", "s", "s")
    cells = ["" if math.isnan(v) else f"{v:.1f} {u}" for v, u in zip(parts, units, strict=True)]
    return f"| {name} | " + " | ".join(cells) + " |"


def row(name: str, curve: list[tuple[float, float]], stamps: npt.NDArray[np.float64] | None = None) -> str:
    """A table row: per level the time at 0.26 m/s and the path length; with ``stamps`` (the trajectory's sim time
    at each path length, as a (2, N) array of lengths and times) also the time as driven."""
    cells = []
    for level in LEVELS:
        hit = next((d for d, c in curve if c >= level), None)
        if hit is None:
            cells.append("never")
        elif stamps is None:
            cells.append(f"{hit / SPEED_MPS:.0f} s / {hit:.1f} m")
        else:
            driven = float(np.interp(hit, stamps[0], stamps[1]))
            cells.append(f"{hit / SPEED_MPS:.0f} s / {hit:.1f} m ({driven:.0f} s as driven)")
    return f"| {name} | {curve[-1][1]:.3f} | " + " | ".join(cells) + f" | {curve[-1][0]:.1f} m |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="warehouse")
    ap.add_argument("--insets", type=float, nargs="*", default=[2.0, 2.5, 3.0, 3.5])
    ap.add_argument("--runs", type=Path, nargs="*", default=[], help="mission folders with groundtruth.tum")
    args = ap.parse_args()
    scenario = load_scenario(args.scenario)
    sight = Sight(scenario)
    print(f"{args.scenario}: {sight.cells * RES_M**2:.0f} m2 of reachable free space; times at {SPEED_MPS} m/s\n")
    print("| route | coverage | " + " | ".join(f"{100 * v:.0f} %" for v in LEVELS) + " | length |")
    print("|---" * (len(LEVELS) + 3) + "|")
    splits: list[tuple[str, list[float] | None]] = []
    runs: list[list[float] | None] = []
    curve, route = greedy(sight)
    print(row("greedy explorer that knows the map", curve))
    start_yaw = float(scenario.robot.start[2])
    splits.append(("greedy explorer that knows the map", split_75(curve, polyline_turning(route, start_yaw))))
    if min(scenario.size) > 2 * max(args.insets, default=0.0):
        for inset in args.insets:
            points = lap(scenario, inset)
            curve = along(sight, points)
            print(row(f"square lap {inset:.1f} m inside the walls", curve))
            splits.append((f"square lap {inset:.1f} m", split_75(curve, polyline_turning(points, start_yaw))))
    for run in args.runs:
        g = np.loadtxt(run / "groundtruth.tum", ndmin=2)
        start = scenario.robot.start
        c, s = math.cos(start[2]), math.sin(start[2])
        g = g[::2]
        pts = [(start[0] + c * x - s * y, start[1] + s * x + c * y) for x, y in g[:, 1:3]]
        lengths = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(g[:, 1:3], axis=0).T))])
        stamps = np.stack([lengths, g[:, 0]])
        curve = along(sight, pts)
        print(row(f"{run} (its route, ideal sensing)", curve, stamps))
        yaw = start[2] + 2.0 * np.arctan2(g[:, 6], g[:, 7])
        report = run / "report.json"
        on_map = json.loads(report.read_text()).get("time_to_75_s") if report.exists() else None
        splits.append((str(run), split_75(curve, heading_turning(lengths, yaw), stamps, on_map)))
        runs.append(splits[-1][1])
    print("\nTime to 75 %: the route's length and turning to it, the time at top speed, the wheels' least time")
    print("(L + 0.1435 m x turning) / 0.26 m/s, and a mission's time as driven (ideal sensing) and on its own map.\n")
    print("| route | length | turning | at 0.26 m/s | wheel-limited | as driven | on its map |")
    print("|---" * 7 + "|")
    for name, parts in splits:
        print(split_row(name, parts))
    got = [p for p in runs if p is not None]
    if len(runs) > 1:
        mean = np.mean(np.array(got), axis=0).tolist() if got else None
        print(split_row(f"mean of the {len(got)} of {len(runs)} runs that reach 75 %", mean))


if __name__ == "__main__":
    main()

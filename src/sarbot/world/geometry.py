"""A scenario as 2D primitive shapes (oriented boxes and circles), with an analytic ray caster and a
ground-truth occupancy raster.

These are pure functions of the scenario: the MuJoCo builder, the scenario checks, the ground-truth metrics
and the LiDAR oracle tests all use them. Ray casting: slab method for boxes (in the box frame), the quadratic
for circles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from sarbot.core.grid import FREE, OCCUPIED, OccupancyGrid, grid_for_extent
from sarbot.world.scenario import BoxObstacle, Scenario

FloatArray = npt.NDArray[np.float64]
ShapeKind = Literal["outer_wall", "wall", "obstacle", "fire", "victim", "smoke"]

# Radius of the circle around base_footprint that holds the Waffle's footprint (farthest corner 0.258 m).
ROBOT_CLEARANCE_RADIUS_M = 0.26


@dataclass(frozen=True, slots=True)
class Shape2D:
    """A vertical prism standing on the floor: an oriented box (half sizes hx, hy) or a circle (radius)."""

    kind: ShapeKind
    field: str  # where it came from in the scenario, for messages ("obstacles.1")
    geom: Literal["box", "circle"]
    cx: float
    cy: float
    height_m: float
    hx: float = 0.0
    hy: float = 0.0
    yaw: float = 0.0
    radius: float = 0.0

    @property
    def solid(self) -> bool:
        """Blocks motion and LiDAR (smoke does neither)."""
        return self.kind != "smoke"

    def bounds(self) -> tuple[float, float, float, float]:
        if self.geom == "circle":
            return (
                self.cx - self.radius,
                self.cy - self.radius,
                self.cx + self.radius,
                self.cy + self.radius,
            )
        c, s = abs(math.cos(self.yaw)), abs(math.sin(self.yaw))
        ex, ey = c * self.hx + s * self.hy, s * self.hx + c * self.hy
        return (self.cx - ex, self.cy - ey, self.cx + ex, self.cy + ey)

    def distance(self, x: float, y: float) -> float:
        """Euclidean distance from a point to the shape (0 inside)."""
        return float(self.distances(np.array([x]), np.array([y]))[0])

    def distances(self, x: FloatArray, y: FloatArray) -> FloatArray:
        dx, dy = x - self.cx, y - self.cy
        if self.geom == "circle":
            return np.asarray(np.maximum(np.hypot(dx, dy) - self.radius, 0.0), dtype=np.float64)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        qx, qy = np.maximum(np.abs(lx) - self.hx, 0.0), np.maximum(np.abs(ly) - self.hy, 0.0)
        return np.asarray(np.hypot(qx, qy), dtype=np.float64)


def _segment_box(
    field: str,
    kind: ShapeKind,
    a: tuple[float, float],
    b: tuple[float, float],
    thickness: float,
    height: float,
) -> Shape2D:
    (x0, y0), (x1, y1) = a, b
    length = math.hypot(x1 - x0, y1 - y0)
    return Shape2D(
        kind,
        field,
        "box",
        (x0 + x1) / 2,
        (y0 + y1) / 2,
        height,
        hx=length / 2,
        hy=thickness / 2,
        yaw=math.atan2(y1 - y0, x1 - x0),
    )


def scenario_shapes(scenario: Scenario, include_outer_walls: bool = True) -> list[Shape2D]:
    """All objects of a scenario as shapes, outer walls first (each outer wall runs to the corners' outer edge)."""
    shapes: list[Shape2D] = []
    W, H = scenario.size
    t, h = scenario.wall_thickness, scenario.wall_height
    if include_outer_walls:
        shapes += [
            Shape2D("outer_wall", "size", "box", 0.0, H / 2, h, hx=W / 2 + t / 2, hy=t / 2),
            Shape2D("outer_wall", "size", "box", 0.0, -H / 2, h, hx=W / 2 + t / 2, hy=t / 2),
            Shape2D("outer_wall", "size", "box", W / 2, 0.0, h, hx=t / 2, hy=H / 2 + t / 2),
            Shape2D("outer_wall", "size", "box", -W / 2, 0.0, h, hx=t / 2, hy=H / 2 + t / 2),
        ]
    for k, w in enumerate(scenario.walls):
        shapes.append(_segment_box(f"walls.{k}", "wall", w.start, w.end, w.thickness, w.height or h))
    for k, o in enumerate(scenario.obstacles):
        if isinstance(o, BoxObstacle):
            shapes.append(
                Shape2D(
                    "obstacle",
                    f"obstacles.{k}",
                    "box",
                    o.center[0],
                    o.center[1],
                    o.height,
                    hx=o.size[0] / 2,
                    hy=o.size[1] / 2,
                    yaw=o.yaw,
                )
            )
        else:
            shapes.append(
                Shape2D(
                    "obstacle",
                    f"obstacles.{k}",
                    "circle",
                    o.center[0],
                    o.center[1],
                    o.height,
                    radius=o.radius,
                )
            )
    for k, f in enumerate(scenario.fires):
        shapes.append(
            Shape2D(
                "fire",
                f"fires.{k}",
                "box",
                f.center[0],
                f.center[1],
                f.height,
                hx=f.size[0] / 2,
                hy=f.size[1] / 2,
            )
        )
    for k, v in enumerate(scenario.victims):
        shapes.append(Shape2D("victim", f"victims.{k}", "circle", v.center[0], v.center[1], v.height, radius=v.radius))
    for k, sm in enumerate(scenario.smoke):
        shapes.append(Shape2D("smoke", f"smoke.{k}", "circle", sm.center[0], sm.center[1], sm.height, radius=sm.radius))
    return shapes


def _slab(p: float, u: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:
    """Parameter interval where p + t u lies in [-h, h]; a ray parallel to the slab is inside it for all t
    (touching counts) or never."""
    parallel = np.abs(u) < 1e-15
    safe = np.where(parallel, 1.0, u)
    t1, t2 = (-h - p) / safe, (h - p) / safe
    inside = abs(p) <= h
    lo = np.where(parallel, -np.inf if inside else np.inf, np.minimum(t1, t2))
    hi = np.where(parallel, np.inf if inside else -np.inf, np.maximum(t1, t2))
    return lo, hi


def _ray_box(ox: float, oy: float, dx: FloatArray, dy: FloatArray, s: Shape2D) -> FloatArray:
    """Distance along unit rays (ox, oy) + t (dx, dy) to an oriented box; inf where missed (slab method)."""
    c, sn = math.cos(s.yaw), math.sin(s.yaw)
    px, py = c * (ox - s.cx) + sn * (oy - s.cy), -sn * (ox - s.cx) + c * (oy - s.cy)
    ux, uy = c * dx + sn * dy, -sn * dx + c * dy
    tmin_x, tmax_x = _slab(px, ux, s.hx)
    tmin_y, tmax_y = _slab(py, uy, s.hy)
    tmin, tmax = np.maximum(tmin_x, tmin_y), np.minimum(tmax_x, tmax_y)
    hit = tmax >= np.maximum(tmin, 0.0)
    t = np.where(tmin >= 0.0, tmin, 0.0)  # origin inside: distance 0
    return np.asarray(np.where(hit, t, np.inf), dtype=np.float64)


def _ray_circle(ox: float, oy: float, dx: FloatArray, dy: FloatArray, s: Shape2D) -> FloatArray:
    fx, fy = ox - s.cx, oy - s.cy
    b = fx * dx + fy * dy
    cc = fx * fx + fy * fy - s.radius * s.radius
    disc = b * b - cc
    with np.errstate(invalid="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
    t0, t1 = -b - sq, -b + sq
    t = np.where(t0 >= 0.0, t0, np.where(t1 >= 0.0, 0.0, np.inf))
    return np.asarray(np.where(disc >= 0.0, t, np.inf), dtype=np.float64)


def cast_rays(
    origin_xy: tuple[float, float],
    angles_rad: npt.ArrayLike,
    shapes: list[Shape2D],
    max_range_m: float,
    sensor_height_m: float | None = None,
) -> FloatArray:
    """Exact 2D ray casting from one origin against solid shapes (taller than ``sensor_height_m`` if given);
    returns the first-hit distance per ray, +inf beyond ``max_range_m``."""
    a = np.asarray(angles_rad, dtype=np.float64)
    dx, dy = np.cos(a), np.sin(a)
    best = np.full(a.shape, np.inf)
    ox, oy = origin_xy
    for s in shapes:
        if not s.solid or (sensor_height_m is not None and s.height_m < sensor_height_m):
            continue
        t = _ray_box(ox, oy, dx, dy, s) if s.geom == "box" else _ray_circle(ox, oy, dx, dy, s)
        best = np.minimum(best, t)
    best[best > max_range_m] = np.inf
    return best


def rasterize(scenario: Scenario, resolution_m: float = 0.05, margin_m: float = 0.5) -> OccupancyGrid:
    """Ground-truth occupancy: a cell is occupied (100) when its centre lies in a solid shape, else free (0)."""
    W, H = scenario.size
    grid = grid_for_extent(
        -W / 2 - margin_m, -H / 2 - margin_m, W / 2 + margin_m, H / 2 + margin_m, resolution_m, fill=int(FREE)
    )
    ii, jj = np.meshgrid(np.arange(grid.width), np.arange(grid.height))
    x, y = grid.cell_to_world(ii, jj)
    data = grid.data
    for s in scenario_shapes(scenario):
        if not s.solid:
            continue
        # only the cells under the shape's bounding box (a large building has hundreds of shapes)
        x0, y0, x1, y1 = s.bounds()
        lo, hi = grid.world_to_cell(x0, y0), grid.world_to_cell(x1, y1)
        i0, j0 = max(int(lo[0]) - 1, 0), max(int(lo[1]) - 1, 0)
        i1, j1 = min(int(hi[0]) + 2, grid.width), min(int(hi[1]) + 2, grid.height)
        if i0 >= i1 or j0 >= j1:
            continue
        wx, wy = x[j0:j1, i0:i1], y[j0:j1, i0:i1]
        box = (wx >= x0) & (wx <= x1) & (wy >= y0) & (wy <= y1)
        inside = np.zeros_like(box)
        inside[box] = s.distances(wx[box], wy[box]) <= 0.0
        data[j0:j1, i0:i1][inside] = OCCUPIED
    # Everything outside the outer walls is unreachable: mark it occupied too, so free space = the interior.
    hw, hh = W / 2, H / 2
    data[(np.abs(x) > hw) | (np.abs(y) > hh)] = OCCUPIED
    return grid

"""Log-odds occupancy grid mapping (Thrun, Burgard, Fox, Probabilistic Robotics, ch. 9, inverse sensor model).

Each beam lowers the log-odds of the cells it passes through (free) and raises the cell at its end point
(occupied). What a beam without a return does is a choice (``no_return``):

- ``clear`` (sarbot's): a beam with no return (+inf) clears space up to ``free_range_m``, the stretch the caller
  trusts (nothing within the LiDAR's range along it);
- ``ignore`` (SLAM Toolbox's, Karto's ``OccupancyGrid::AddScan``): readings with no return, at or beyond the
  sensor's maximum range, below its minimum or NaN are skipped altogether; finite readings at or beyond the range
  threshold (``max_range_m``) are clipped to it and traced free without an end point.

Within one scan a cell is updated once (as free or as occupied, occupied winning), so that grazing beams do not
erase walls. The map grows as needed; its export uses the ROS values 100 / 0 / -1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sarbot.core.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from sarbot.core.transforms import Pose2D

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class LogOddsParams:
    hit: float = 0.9  # log-odds added at an end point (p = 0.71)
    miss: float = -0.7  # log-odds added along a beam (p = 0.33)
    clamp: float = 6.0
    occupied_above: float = 0.5  # export thresholds on the log-odds
    free_below: float = -0.5


def beam_cells(
    origin_xy: tuple[float, float],
    angles_rad: FloatArray,
    ranges_m: FloatArray,
    hit: npt.NDArray[np.bool_],
    resolution_m: float,
    grid_origin: tuple[float, float],
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Cells crossed by beams (free) and their end cells where ``hit`` (occupied), as (i, j) index arrays relative
    to ``grid_origin``. Beams are sampled every half cell; the free set excludes the occupied set."""
    ox, oy = grid_origin
    r = np.asarray(ranges_m, dtype=np.float64)
    c, s = np.cos(angles_rad), np.sin(angles_rad)
    step = resolution_m * 0.5
    n = np.maximum(np.floor(r / step).astype(np.int64), 0)
    total = int(n.sum())
    if total:
        # sample index within its beam: 0 .. n_k - 1
        first = np.cumsum(n) - n
        k = np.arange(total) - np.repeat(first, n)
        t = k * step
        # in place, on each beam's repeated direction (no index gathers): the same operations as
        # floor((x0 + t c - ox) / res), value for value
        fi = _cells(np.repeat(c, n), t, origin_xy[0], ox, resolution_m)
        fj = _cells(np.repeat(s, n), t, origin_xy[1], oy, resolution_m)
    else:
        fi = fj = np.zeros(0, dtype=np.int64)
    ex = origin_xy[0] + r[hit] * c[hit]
    ey = origin_xy[1] + r[hit] * s[hit]
    oi = np.floor((ex - ox) / resolution_m).astype(np.int64)
    oj = np.floor((ey - oy) / resolution_m).astype(np.int64)
    return fi, fj, oi, oj


def beam_lengths(
    ranges_m: FloatArray, max_range_m: float, free_range_m: float, no_return: str = "clear"
) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """Per beam: how far it is traced free (0: not at all) and whether its end point is a hit (the kernel of
    the two semantics in the module docstring)."""
    r = np.asarray(ranges_m, dtype=np.float64)
    if no_return == "ignore":
        usable = np.isfinite(r) & (r > 0)
        hit = usable & (r < max_range_m)
        return np.where(hit, r, np.where(usable, max_range_m, 0.0)), hit
    if no_return != "clear":
        raise ValueError(f"no_return: {no_return!r} is not 'clear' or 'ignore'")
    usable = ~np.isnan(r) & (r != -np.inf)
    hit = usable & np.isfinite(r) & (r <= max_range_m)
    return np.where(hit, r, np.where(usable, free_range_m, 0.0)), hit


def _cells(direction: FloatArray, t: FloatArray, start_m: float, origin_m: float, resolution_m: float) -> IntArray:
    """floor((start + t * direction - origin) / resolution) per sample, computed in ``direction``'s buffer."""
    np.multiply(direction, t, out=direction)
    direction += start_m
    direction -= origin_m
    direction /= resolution_m
    np.floor(direction, out=direction)
    return direction.astype(np.int64)


MAX_MAP_CELLS = 64_000_000  # 400 m x 400 m at 0.05 m (256 MB of log-odds): beyond, a pose has gone astray


class MapExtentError(ValueError):
    """The map would grow beyond :data:`MAX_MAP_CELLS` (a pose far off, a range far too long)."""


def _ros_values(
    observed: npt.NDArray[np.bool_], logodds: npt.NDArray[np.float32], p: LogOddsParams
) -> npt.NDArray[np.int8]:
    """ROS occupancy values of log-odds cells: 100 above ``occupied_above``, 0 below ``free_below``, else -1."""
    data = np.full(logodds.shape, UNKNOWN, dtype=np.int8)
    data[observed & (logodds < p.free_below)] = FREE
    data[observed & (logodds > p.occupied_above)] = OCCUPIED
    return data


class LogOddsMap:
    """A growable log-odds grid. ``data[j, i]`` like :class:`OccupancyGrid`; cells never observed stay unknown."""

    def __init__(self, resolution_m: float = 0.05, params: LogOddsParams | None = None, grow_margin_m: float = 4.0):
        self.resolution_m = resolution_m
        self.params = params or LogOddsParams()
        self._margin_cells = max(1, round(grow_margin_m / resolution_m))
        self.logodds = np.zeros((0, 0), dtype=np.float32)
        self.observed = np.zeros((0, 0), dtype=bool)
        self.origin_i = 0  # world cell index of data[0, 0]
        self.origin_j = 0
        # the last export (origin_i, origin_j, its int8 data) and the world cells changed since (i0, j0, i1, j1,
        # inclusive; None: none): an export recomputes only those, the rest of the map is the last one's copy
        self._export: tuple[int, int, npt.NDArray[np.int8]] | None = None
        self._dirty: tuple[int, int, int, int] | None = None

    def touch(self, i0: int, j0: int, i1: int, j1: int) -> None:
        """Note that world cells [i0, i1] x [j0, j1] changed: whoever writes ``logodds`` or ``observed`` directly
        calls this, so that the next :meth:`to_grid` exports them."""
        d = self._dirty
        self._dirty = (i0, j0, i1, j1) if d is None else (min(d[0], i0), min(d[1], j0), max(d[2], i1), max(d[3], j1))

    @property
    def origin_xy(self) -> tuple[float, float]:
        return self.origin_i * self.resolution_m, self.origin_j * self.resolution_m

    def cover(self, i0: int, j0: int, i1: int, j1: int) -> None:
        """Grow so that world cells [i0, i1] x [j0, j1] are inside."""
        self._ensure(i0, j0, i1, j1)

    def _ensure(self, i0: int, j0: int, i1: int, j1: int) -> None:
        """Grow so that world cells [i0, i1] x [j0, j1] are inside."""
        h, w = self.logodds.shape
        if w and i0 >= self.origin_i and j0 >= self.origin_j and i1 < self.origin_i + w and j1 < self.origin_j + h:
            return
        m = self._margin_cells
        if w == 0:
            ni0, nj0, ni1, nj1 = i0 - m, j0 - m, i1 + m, j1 + m
        else:
            ni0 = min(self.origin_i, i0 - m) if i0 < self.origin_i else self.origin_i
            nj0 = min(self.origin_j, j0 - m) if j0 < self.origin_j else self.origin_j
            ni1 = max(self.origin_i + w - 1, i1 + m) if i1 >= self.origin_i + w else self.origin_i + w - 1
            nj1 = max(self.origin_j + h - 1, j1 + m) if j1 >= self.origin_j + h else self.origin_j + h - 1
        cells = (nj1 - nj0 + 1) * (ni1 - ni0 + 1)
        if cells > MAX_MAP_CELLS:
            w_m, h_m = (ni1 - ni0 + 1) * self.resolution_m, (nj1 - nj0 + 1) * self.resolution_m
            raise MapExtentError(
                f"the map would span {w_m:.0f} x {h_m:.0f} m ({cells:,} cells, at most {MAX_MAP_CELLS:,})"
            )
        lo = np.zeros((nj1 - nj0 + 1, ni1 - ni0 + 1), dtype=np.float32)
        ob = np.zeros(lo.shape, dtype=bool)
        if w:
            dj, di = self.origin_j - nj0, self.origin_i - ni0
            lo[dj : dj + h, di : di + w] = self.logodds
            ob[dj : dj + h, di : di + w] = self.observed
        self.logodds, self.observed = lo, ob
        self.origin_i, self.origin_j = ni0, nj0

    def integrate(
        self,
        sensor_pose: Pose2D,
        angles_rad: FloatArray,
        ranges_m: FloatArray,
        max_range_m: float,
        free_range_m: float,
        no_return: str = "clear",
    ) -> None:
        """Update with one scan taken from ``sensor_pose`` (world frame); beam angles relative to the sensor.
        ``clear``: returns beyond ``max_range_m`` or +inf count as misses cleared up to ``free_range_m``; -inf/nan
        are skipped. ``ignore``: only finite readings count; those at or beyond ``max_range_m`` are traced free up
        to it, without an end point (see the module docstring)."""
        r = np.asarray(ranges_m, dtype=np.float64)
        a = np.asarray(angles_rad, dtype=np.float64) + sensor_pose.theta
        free_len, hit = beam_lengths(r, max_range_m, free_range_m, no_return)
        res = self.resolution_m
        ci, cj = math.floor(sensor_pose.x / res), math.floor(sensor_pose.y / res)
        if not np.any(free_len > 0):
            self._ensure(ci, cj, ci, cj)  # a scan that sees nothing still puts the robot's surroundings on the map
            return
        reach = float(np.max(free_len)) + self.resolution_m
        rc = math.ceil(reach / res)
        self._ensure(ci - rc, cj - rc, ci + rc, cj + rc)
        self.touch(ci - rc, cj - rc, ci + rc, cj + rc)
        fi, fj, oi, oj = beam_cells((sensor_pose.x, sensor_pose.y), a, free_len, hit, res, self.origin_xy)
        w = self.logodds.shape[1]
        occ = oj * w + oi
        free = fj * w + fi
        flat = self.logodds.reshape(-1)
        p = self.params
        # fancy assignment writes each repeated index once, from its value before the update: one update per cell
        # and scan without sorting; occupied wins over free for cells that are both
        before = flat[occ]
        flat[free] = np.maximum(flat[free] + p.miss, -p.clamp)
        flat[occ] = np.minimum(before + p.hit, p.clamp)
        obs = self.observed.reshape(-1)
        obs[free] = True
        obs[occ] = True

    def to_grid(self) -> OccupancyGrid:
        """Export with ROS values: 100 above ``occupied_above``, 0 below ``free_below``, -1 otherwise/unseen."""
        p = self.params
        if self.logodds.size == 0:  # nothing integrated yet: one unknown cell at the origin, never an empty array
            return OccupancyGrid(np.full((1, 1), UNKNOWN, dtype=np.int8), self.resolution_m, 0.0, 0.0)
        h, w = self.logodds.shape
        last = self._export
        if last is not None and last[0] == self.origin_i and last[1] == self.origin_j and last[2].shape == (h, w):
            # the last export, the changed cells recomputed: a scan changes a few metres around the robot, a
            # large map's thresholds over every cell cost more than the whole copy (twice a second)
            data = last[2].copy()
            box = self._dirty
            if box is not None:
                i0, j0 = max(0, box[0] - self.origin_i), max(0, box[1] - self.origin_j)
                i1, j1 = min(w, box[2] - self.origin_i + 1), min(h, box[3] - self.origin_j + 1)
                if i1 > i0 and j1 > j0:
                    data[j0:j1, i0:i1] = _ros_values(self.observed[j0:j1, i0:i1], self.logodds[j0:j1, i0:i1], p)
        else:
            data = _ros_values(self.observed, self.logodds, p)
        # read-only: the next export starts from this array, which the grid handed out shares
        data.flags.writeable = False
        self._export, self._dirty = (self.origin_i, self.origin_j, data), None
        ox, oy = self.origin_xy
        return OccupancyGrid(data, self.resolution_m, ox, oy)

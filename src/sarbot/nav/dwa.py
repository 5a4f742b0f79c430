"""Dynamic Window Approach local planner (Fox, Burgard, Thrun, "The Dynamic Window Approach to Collision
Avoidance", IEEE RAM 1997), with Nav2 DWB-style critics.

Samples (v, omega) inside the admissible velocities and the window reachable within one control period under the
acceleration limits, with the wheels' top speed applied as the robot applies it (a differential drive's wheel
rims move at v -+ omega b/2, so |v| + |omega| b/2 <= the rims' top speed; the turn keeps priority and v gives
way, as in the simulator and Nav2's velocity smoother), so that each rollout is the motion the robot will make.
Rolls each out for a horizon as a constant-twist arc, discards rollouts whose footprint circle meets the
costmap's inscribed zone or a current scan point, and scores the rest on: distance of the rollout's end to a
look-ahead point on the global path, its distance to the path, heading to the look-ahead point, obstacle cost
along it, and speed. A robot already inside the inscribed zone (where every cost is 253)
follows the costmap's clearance field out of it, never towards the obstacle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from sarbot.core.transforms import Pose2D, wrap_angles
from sarbot.nav.costmap import INSCRIBED, LETHAL, MAX_NON_OBSTACLE, Costmap

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class DwaParams:
    max_linear_mps: float = 0.26
    min_linear_mps: float = -0.1  # slow reversing is allowed
    max_angular_radps: float = 1.82
    # the wheels' top rim speed applies to |v| + |omega| half_track (0: no wheel limit; Waffle: 0.26 m/s, 0.1435 m)
    wheel_rim_speed_mps: float = 0.26
    half_track_m: float = 0.1435
    linear_accel_mps2: float = 2.5
    angular_accel_radps2: float = 3.2
    control_period_s: float = 0.1
    horizon_s: float = 1.5
    step_s: float = 0.1
    linear_samples: int = 9
    angular_samples: int = 21
    footprint_offset_m: float = -0.065  # footprint centre in base_footprint (x)
    footprint_radius_m: float = 0.21
    scan_clearance_m: float = 0.03  # extra margin to current scan points
    w_goal: float = 2.0
    w_path: float = 1.5
    w_heading: float = 0.4
    w_obstacle: float = 0.6
    w_speed: float = 0.5
    lookahead_m: float = 0.7


@dataclass(frozen=True, slots=True)
class DwaResult:
    linear_mps: float
    angular_radps: float
    valid: bool  # False: every sample collides (the caller should recover)
    trajectory_xy: FloatArray  # the chosen rollout (K x 2), world frame


def _arcs(
    pose: Pose2D, v: FloatArray, w: FloatArray, horizon_s: float, step_s: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """x, y, heading and the heading's cosine and sine (each (S, K)) along constant-twist arcs: exact unicycle
    integration, x = x0 + v/w (sin(th) - sin(th0)), y = y0 - v/w (cos(th) - cos(th0)), straight where w ~ 0."""
    t = np.arange(1, round(horizon_s / step_s) + 1) * step_s
    th = pose.theta + w[:, None] * t[None, :]
    sin_th, cos_th = np.sin(th), np.cos(th)
    straight = np.abs(w) < 1e-6
    wsafe = np.where(straight, 1.0, w)
    r = (v / wsafe)[:, None]
    s0, c0 = np.sin(pose.theta), np.cos(pose.theta)
    x = pose.x + r * (sin_th - s0)
    y = pose.y - r * (cos_th - c0)
    if straight.any():
        vt = v[straight, None] * t[None, :]
        x[straight] = pose.x + vt * c0
        y[straight] = pose.y + vt * s0
    return x, y, th, cos_th, sin_th


def rollout(pose: Pose2D, v: FloatArray, w: FloatArray, horizon_s: float, step_s: float) -> FloatArray:
    """Poses along constant-twist arcs: (S, K, 3) for S samples and K steps (exact unicycle integration)."""
    x, y, th, _, _ = _arcs(pose, v, w, horizon_s, step_s)
    return np.stack([x, y, th], axis=-1)


def linspace(start: float, stop: float, num: int) -> list[float]:
    """``numpy.linspace(start, stop, num)`` to the last bit (i * step + start, the end point exact), as a list:
    for a handful of samples ten times cheaper than the array call."""
    if num <= 1:
        return [float(start)] * num
    delta = stop - start
    step = delta / (num - 1)
    if step == 0 and delta != 0:  # the step underflows (subnormal ends): numpy then scales i / (num - 1) instead
        out = [i / (num - 1) * delta + start for i in range(num)]
    else:
        out = [i * step + start for i in range(num)]
    out[-1] = float(stop)
    return out


def wheel_limited(
    v: FloatArray, w: FloatArray, rim_speed_mps: float, half_track_m: float
) -> tuple[FloatArray, FloatArray]:
    """The distinct twists the robot makes for commands (v, w): |v| cut to rim_speed - |w| half_track (at least
    0), the turn rate kept up to what the wheels turning in place allow. Sorted by v, then w."""
    w = np.clip(w, -rim_speed_mps / half_track_m, rim_speed_mps / half_track_m)
    room = np.maximum(rim_speed_mps - np.abs(w) * half_track_m, 0.0)
    v = np.sign(v) * np.minimum(np.abs(v), room)
    order = np.lexsort((w, v))  # numpy.unique(axis=0)'s order, without its structured-array sort
    v, w = v[order], w[order]
    keep = np.ones(len(v), dtype=bool)
    keep[1:] = (v[1:] != v[:-1]) | (w[1:] != w[:-1])
    return v[keep], w[keep]


def lookahead_point(path_xy: FloatArray, xy: tuple[float, float], distance_m: float) -> tuple[FloatArray, int]:
    """The path point ``distance_m`` along the path past the point nearest to ``xy``; and that nearest index."""
    d = np.hypot(path_xy[:, 0] - xy[0], path_xy[:, 1] - xy[1])
    k = int(np.argmin(d))
    seg = np.hypot(*np.diff(path_xy[k:], axis=0).T) if len(path_xy) - k > 1 else np.zeros(0)
    acc = np.concatenate([[0.0], np.cumsum(seg)])
    m = int(np.searchsorted(acc, distance_m))
    return path_xy[min(k + m, len(path_xy) - 1)], k


def footprint_centres(traj: FloatArray, p: DwaParams) -> tuple[FloatArray, FloatArray]:
    """The footprint circle's centre (x, y) at each rollout pose of ``traj`` (..., 3)."""
    return _centres(traj[..., 0], traj[..., 1], np.cos(traj[..., 2]), np.sin(traj[..., 2]), p)


def _centres(
    x: FloatArray, y: FloatArray, cos_th: FloatArray, sin_th: FloatArray, p: DwaParams
) -> tuple[FloatArray, FloatArray]:
    """The footprint circle's centre from base poses given by position and heading's cosine and sine."""
    return x + p.footprint_offset_m * cos_th, y + p.footprint_offset_m * sin_th


def _near_points(pose: Pose2D, scan_xy: FloatArray | None, p: DwaParams) -> FloatArray | None:
    """The scan points within reach of any rollout (None without a scan)."""
    if scan_xy is None or not len(scan_xy):
        return None
    reach = p.horizon_s * p.max_linear_mps + 0.6
    return scan_xy[np.hypot(scan_xy[:, 0] - pose.x, scan_xy[:, 1] - pose.y) < reach]


def _distances(cx: FloatArray, cy: FloatArray, points: FloatArray, below_m: float = math.inf) -> FloatArray:
    """Distance from each footprint centre (cx, cy: any shape) to the nearest of ``points`` (N x 2); with
    ``below_m``, inf where that distance is ``below_m`` or more (the search stops early there).

    A k-d tree over the points: the same distances as comparing every centre with every point (sqrt of the
    least dx^2 + dy^2, bit for bit), a fifth of the time with a few hundred scan points in reach (a cluttered
    corridor's)."""
    centres = np.stack([np.ravel(cx), np.ravel(cy)], axis=1)
    d, _ = cKDTree(points).query(centres, k=1, distance_upper_bound=below_m)
    return np.asarray(d, dtype=np.float64).reshape(np.shape(cx))


def clearing_twist(
    pose: Pose2D, costmap: Costmap, scan_xy: FloatArray | None, p: DwaParams, min_gain_m: float = 0.02
) -> tuple[float, float] | None:
    """A recovery motion for a robot pressed against an obstacle's flank: over the whole admissible velocity
    range (reversing included, the wheel limit applied) the constant twist whose rollout keeps the footprint out
    of the inscribed zone and off the scan points and ends farthest from both; None unless that gains at least
    ``min_gain_m`` of clearance. Standing tangent to an obstacle at its inscribed zone's edge, with the footprint
    centred behind the axle, neither a spin (the back swings in) nor a straight backup may be clear while an arc
    is; and the DWA, scoring progress along a path that leads along the zone, keeps picking the few-millimetre
    steps that are (random building 19: 190 s in one spot, three goals failed)."""
    vs = np.linspace(p.min_linear_mps, p.max_linear_mps, p.linear_samples)
    ws = np.linspace(-p.max_angular_radps, p.max_angular_radps, p.angular_samples)
    V, W = (a.ravel() for a in np.meshgrid(vs, ws))
    if p.wheel_rim_speed_mps > 0.0:
        V, W = wheel_limited(V, W, p.wheel_rim_speed_mps, p.half_track_m)
    cx, cy = footprint_centres(rollout(pose, V, W, p.horizon_s, p.step_s), p)
    fx, fy = footprint_centres(np.array([[pose.x, pose.y, pose.theta]]), p)
    valid = np.all(costmap.cost_at(cx, cy) < INSCRIBED, axis=1)
    clear, here = costmap.clearance_at(cx, cy), float(costmap.clearance_at(fx, fy)[0])
    near = _near_points(pose, scan_xy, p)
    if near is not None and len(near):
        dmin = _distances(cx, cy, near)
        valid &= np.all(dmin > p.footprint_radius_m + p.scan_clearance_m, axis=1)
        clear = np.minimum(clear, dmin)
        here = min(here, float(_distances(fx, fy, near)[0]))
    if math.isinf(here):
        return None  # nothing in reach to clear
    end = np.where(valid, clear[:, -1], -np.inf)
    k = int(np.argmax(end))
    return (float(V[k]), float(W[k])) if end[k] >= here + min_gain_m else None


def dwa_step(
    pose: Pose2D,
    v0: float,
    w0: float,
    path_xy: FloatArray,
    costmap: Costmap,
    scan_xy: FloatArray | None,
    p: DwaParams,
) -> DwaResult:
    """One DWA decision for the robot at ``pose`` moving at (v0, w0) along the global path ``path_xy``."""
    dv, dw = p.linear_accel_mps2 * p.control_period_s, p.angular_accel_radps2 * p.control_period_s
    vs = linspace(max(p.min_linear_mps, v0 - dv), min(p.max_linear_mps, v0 + dv), p.linear_samples)
    ws = linspace(max(-p.max_angular_radps, w0 - dw), min(p.max_angular_radps, w0 + dw), p.angular_samples)
    if ws and ws[0] <= 0.0 <= ws[-1]:
        ws = sorted(set(ws) | {0.0})  # the straight line is always a sample
    V = np.tile(np.array(vs), len(ws))  # the grid of samples, row by row (numpy.meshgrid's order)
    W = np.repeat(np.array(ws), len(vs))
    if p.wheel_rim_speed_mps > 0.0:
        V, W = wheel_limited(V, W, p.wheel_rim_speed_mps, p.half_track_m)
    x, y, th, cos_th, sin_th = _arcs(pose, V, W, p.horizon_s, p.step_s)  # (S, K) each
    cx, cy = _centres(x, y, cos_th, sin_th, p)
    cost_u8 = costmap.cost_at(cx, cy)
    valid = np.all(cost_u8 < INSCRIBED, axis=1)
    scan_pen: FloatArray | float = 0.0
    near = _near_points(pose, scan_xy, p)  # scan points within reach
    dmin: FloatArray | None = None  # (S, K) distance of each rollout's footprint centres to them
    if near is not None and len(near):
        # only distances below the clearance margin count here (inf beyond: not a collision, no cost)
        dmin = _distances(cx, cy, near, p.footprint_radius_m + p.scan_clearance_m)
        # touching a point seen now is a collision; coming within the clearance margin only costs
        valid &= np.all(dmin > p.footprint_radius_m, axis=1)
        scan_pen = np.clip(
            (p.footprint_radius_m + p.scan_clearance_m - dmin.min(axis=1)) / p.scan_clearance_m, 0.0, 1.0
        )
    target, nearest = lookahead_point(path_xy, (pose.x, pose.y), p.lookahead_m)
    ex, ey, eth = x[:, -1], y[:, -1], th[:, -1]
    goal_d = np.hypot(ex - target[0], ey - target[1])
    path_d = _nearest_distance(ex, ey, path_xy[nearest:])
    heading = np.abs(wrap_angles(np.arctan2(target[1] - ey, target[0] - ex) - eth))
    # the mean cost along a rollout: integer costs, so the sum is exact in any order
    mean_cost = cost_u8.sum(axis=1, dtype=np.float64) / cost_u8.shape[1]
    # heading only matters once near the look-ahead point's direction; far off it, turning first is right
    score = (
        p.w_goal * goal_d
        + p.w_path * path_d
        + p.w_heading * heading
        + p.w_obstacle * (mean_cost / MAX_NON_OBSTACLE + scan_pen)
        - p.w_speed * V
    )
    if not valid.any():
        cost = cost_u8.astype(np.float64)
        if dmin is not None and near is not None:
            dmin = _distances(cx, cy, near)  # the escape compares clearances at every distance
        escape = _escape(pose, cx, cy, cost, near, dmin, goal_d, costmap, p)
        if escape is not None:
            return DwaResult(float(V[escape]), float(W[escape]), True, np.stack([x[escape], y[escape]], axis=1))
        return DwaResult(0.0, 0.0, False, np.stack([x[0], y[0]], axis=1))
    score[~valid] = np.inf
    k = int(np.argmin(score))
    return DwaResult(float(V[k]), float(W[k]), True, np.stack([x[k], y[k]], axis=1))


def _nearest_distance(x: FloatArray, y: FloatArray, points: FloatArray) -> FloatArray:
    """Per (x, y): the least ``hypot`` distance to ``points`` (N x 2), as numpy.hypot gives it. The squared
    distances pick the few candidates within a relative 1e-9 of each row's least; hypot runs on those only
    (its result is within an ulp of the true distance, so no other point can hold the least hypot)."""
    dx = x[:, None] - points[None, :, 0]
    dy = y[:, None] - points[None, :, 1]
    d2 = dx * dx + dy * dy
    m = d2.min(axis=1)
    rows, cols = np.nonzero(d2 <= m[:, None] * (1.0 + 1e-9))
    h = np.hypot(dx[rows, cols], dy[rows, cols])
    out = np.full(len(x), np.inf)
    np.minimum.at(out, rows, h)
    return out


def _escape(
    pose: Pose2D,
    cx: FloatArray,
    cy: FloatArray,
    cost: FloatArray,
    near_xy: FloatArray | None,
    near_d: FloatArray | None,
    goal_d: FloatArray,
    costmap: Costmap,
    p: DwaParams,
) -> int | None:
    """The rollout that gets a robot out of the inscribed zone (pushed there, or the map changed), or None.

    Inside the zone every cost is 253, so the costs cannot say which way is out: the clearance (distance of the
    footprint centre to the nearest obstacle cell or scan point) does. A rollout qualifies if its clearance never
    drops below the robot's present one; of those that end outside the zone the one nearest the look-ahead point
    wins, else the one that ends with the most clearance, if that is more than the present one. None where the
    robot is not inside the zone (it is blocked: the navigator recovers) or no rollout gets it out.
    """
    fx = np.array([pose.x + p.footprint_offset_m * math.cos(pose.theta)])
    fy = np.array([pose.y + p.footprint_offset_m * math.sin(pose.theta)])
    clear, here = costmap.clearance_at(cx, cy), float(costmap.clearance_at(fx, fy)[0])
    inside = float(costmap.cost_at(fx, fy)[0]) >= INSCRIBED
    if near_xy is not None and near_d is not None:
        clear = np.minimum(clear, near_d)
        here_scan = float(_distances(fx, fy, near_xy)[0])
        inside |= here_scan <= p.footprint_radius_m
        here = min(here, here_scan)
    if not inside:
        return None
    ok = np.all(clear >= here - 1e-6, axis=1) & np.all(cost < LETHAL, axis=1)
    out = ok & (cost[:, -1] < INSCRIBED) & (clear[:, -1] > p.footprint_radius_m)
    if out.any():
        return int(np.argmin(np.where(out, goal_d, np.inf)))
    end = np.where(ok, clear[:, -1], -np.inf)
    k = int(np.argmax(end))
    return k if end[k] > here + 1e-6 else None

"""Real-time correlative scan matching (Olson, "Real-Time Correlative Scan Matching", ICRA 2009).

The reference points (earlier scans placed in the world) are turned into a likelihood field: each cell holds
``exp(-d^2 / (2 sigma^2))`` with d the distance to the nearest reference point (a Euclidean distance transform).
A candidate pose scores the mean field value under the transformed scan points. The search is exhaustive over
a window of (x, y, theta) around the prior: for each rotation, all translations are scored at once by gathering
the field at ``point_index + offset`` (vectorised). Wide windows run coarse-to-fine: a max-pooled field (an upper
bound of the fine one, as in Olson's multi-resolution search) picks candidates that the fine field then checks.
The best cell is refined below the cell size by Gauss-Newton on the bilinearly interpolated field (as in Hector
SLAM), and the covariance is Olson's: the second moment of the score distribution over the search volume.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from sarbot.core.transforms import Pose2D, wrap_angle

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class LikelihoodField:
    """``values[j, i]`` in [0, 1] on a grid with lower-left corner ``origin`` (m) and cell size ``resolution_m``."""

    values: npt.NDArray[np.float32]
    origin_x_m: float
    origin_y_m: float
    resolution_m: float
    nearest_xy: npt.NDArray[np.float32] | None = None  # (H, W, 2): nearest reference point (cell mean)
    nearest_normal: npt.NDArray[np.float32] | None = None  # (H, W, 2): unit surface normal there

    def pooled(self, factor: int) -> LikelihoodField:
        """Field whose cell (i, j) holds the max over the fine cells [i, i + factor) x [j, j + factor), on the same
        fine lattice: an upper bound for every offset within a coarse step."""
        v = ndimage.maximum_filter(self.values, size=factor, origin=-(factor // 2), mode="constant", cval=0.0)
        return LikelihoodField(v.astype(np.float32), self.origin_x_m, self.origin_y_m, self.resolution_m)


@dataclass(frozen=True, slots=True)
class MatchResult:
    pose: Pose2D
    score: float  # mean field value under the scan points, in [0, 1]
    covariance: FloatArray  # 3x3 over (x, y, theta)
    points_used: int
    ambiguity: float = 0.0  # best score of a clearly different pose (> 0.3 m or 5 deg away) / best score


def likelihood_field(
    points_xy: FloatArray, center_xy: tuple[float, float], half_size_m: float, resolution_m: float, sigma_m: float
) -> LikelihoodField:
    """Build the field of reference points within a square window around ``center_xy``."""
    # the window, shrunk to the reference points' bounding box (plus a margin): cells far from every point
    # contribute nothing, and the transforms below cost in proportion to the area
    margin = 0.5
    x0, y0 = center_xy[0] - half_size_m, center_xy[1] - half_size_m
    x1, y1 = center_xy[0] + half_size_m, center_xy[1] + half_size_m
    if len(points_xy):
        x0, y0 = max(x0, float(points_xy[:, 0].min()) - margin), max(y0, float(points_xy[:, 1].min()) - margin)
        x1, y1 = min(x1, float(points_xy[:, 0].max()) + margin), min(y1, float(points_xy[:, 1].max()) + margin)
    ox = math.floor(x0 / resolution_m) * resolution_m
    oy = math.floor(y0 / resolution_m) * resolution_m
    nx_cells = max(4, math.ceil((x1 - ox) / resolution_m))
    ny_cells = max(4, math.ceil((y1 - oy) / resolution_m))
    if len(points_xy):
        i = np.floor((points_xy[:, 0] - ox) / resolution_m).astype(np.int64)
        j = np.floor((points_xy[:, 1] - oy) / resolution_m).astype(np.int64)
        ok = (i >= 0) & (i < nx_cells) & (j >= 0) & (j < ny_cells)
        flat = j[ok] * nx_cells + i[ok]
    else:
        flat = np.zeros(0, dtype=np.int64)
    if flat.size == 0:
        return LikelihoodField(np.zeros((ny_cells, nx_cells), np.float32), ox, oy, resolution_m)
    # mean reference point per occupied cell: distances are measured to it, not to the cell centre, so the field
    # keeps sub-cell precision (a wall on a cell boundary would otherwise shift by half a cell)
    shape = (ny_cells, nx_cells)
    size = nx_cells * ny_cells
    count = np.bincount(flat, minlength=size).astype(np.float64)
    sum_x = np.bincount(flat, weights=points_xy[ok, 0], minlength=size)
    sum_y = np.bincount(flat, weights=points_xy[ok, 1], minlength=size)
    occupied = (count > 0).reshape(shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        mx, my = (sum_x / count).reshape(shape), (sum_y / count).reshape(shape)
    nearest = ndimage.distance_transform_edt(~occupied, return_distances=False, return_indices=True)
    # each cell's nearest occupied cell as one flat index: one gather per layer
    near = (nearest[0] * nx_cells + nearest[1]).reshape(-1)
    gx, gy = mx.reshape(-1)[near].reshape(shape), my.reshape(-1)[near].reshape(shape)
    cx = ox + (np.arange(nx_cells) + 0.5) * resolution_m
    cy = oy + (np.arange(ny_cells) + 0.5) * resolution_m
    d2 = (gx - cx[None, :]) ** 2 + (gy - cy[:, None]) ** 2
    values = np.exp(-d2 / (2.0 * sigma_m**2)).astype(np.float32)
    normals = _cell_normals(flat, points_xy[ok], occupied)
    nearest_xy = np.stack([gx, gy], axis=-1).astype(np.float32)
    nearest_normal = normals.reshape(-1, 2)[near].reshape(*shape, 2).astype(np.float32)
    return LikelihoodField(values, ox, oy, resolution_m, nearest_xy, nearest_normal)


def _cell_normals(flat: npt.NDArray[np.int64], pts: FloatArray, occupied: npt.NDArray[np.bool_]) -> FloatArray:
    """Surface normal per occupied cell: the minor axis of the scatter of the points in its 13x13 neighbourhood
    (65 cm: with fewer points 1 cm range noise tilts normals by degrees, which lends a bare wall spurious
    information along itself; box-filtered moments, closed-form 2x2 eigen decomposition); zero where undefined."""
    shape = occupied.shape
    size = occupied.size
    cells = np.flatnonzero(occupied)

    def acc(weights: FloatArray | None) -> FloatArray:
        grid = np.bincount(flat, weights=weights, minlength=size).reshape(shape).astype(np.float64)
        return np.asarray(ndimage.uniform_filter(grid, size=13, mode="constant"), dtype=np.float64).reshape(-1)[cells]

    c = acc(None)
    sx, sy = acc(pts[:, 0]), acc(pts[:, 1])
    sxx, syy, sxy = acc(pts[:, 0] ** 2), acc(pts[:, 1] ** 2), acc(pts[:, 0] * pts[:, 1])
    mx, my = sx / c, sy / c
    cxx, cyy, cxy = sxx / c - mx**2, syy / c - my**2, sxy / c - mx * my
    major = 0.5 * np.arctan2(2 * cxy, cxx - cyy)  # direction of the surface
    out = np.zeros((size, 2))
    out[cells, 0], out[cells, 1] = -np.sin(major), np.cos(major)
    out[~np.isfinite(out)] = 0.0
    return out.reshape(*shape, 2)


def _scores(
    field: LikelihoodField, points: FloatArray, prior: Pose2D, thetas: FloatArray, offsets_cells: npt.NDArray[np.int64]
) -> FloatArray:
    """Mean field value for every (theta, dx, dy) with dx, dy in ``offsets_cells`` (cells): shape (T, A, A)."""
    off = offsets_cells.astype(np.int64)
    m = int(np.max(np.abs(off))) if off.size else 0
    pad = 2 * m + 1
    # a zero border twice as wide as the offsets: points far off the field are clipped to its middle, where every
    # offset still lands in the border (scored 0 as the field's outside is), with no bounds test per offset
    v = np.pad(field.values, pad)
    h, w = v.shape
    flat = v.reshape(-1)
    grid = (off[:, None] * w + off[None, :]).astype(np.int64)  # (A_y, A_x) flat offsets
    a = off.size
    out = np.empty((thetas.size, a, a))
    for t, th in enumerate(thetas):
        c, s = math.cos(th), math.sin(th)
        wx = prior.x + c * points[:, 0] - s * points[:, 1]
        wy = prior.y + s * points[:, 0] + c * points[:, 1]
        ci = np.clip(np.floor((wx - field.origin_x_m) / field.resolution_m).astype(np.int64) + pad, m, w - 1 - m)
        cj = np.clip(np.floor((wy - field.origin_y_m) / field.resolution_m).astype(np.int64) + pad, m, h - 1 - m)
        out[t] = flat[(cj * w + ci)[:, None, None] + grid[None]].mean(axis=0)  # (A_y, A_x)
    return out


def _bilinear(
    field: LikelihoodField, x: FloatArray, y: FloatArray, layer: npt.NDArray[np.float32] | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Interpolated value of ``layer`` (default: the likelihood) and its x/y gradient (per metre); cell values sit
    at cell centres; zero outside the field."""
    v = field.values if layer is None else layer
    h, w = v.shape
    gx = (x - field.origin_x_m) / field.resolution_m - 0.5
    gy = (y - field.origin_y_m) / field.resolution_m - 0.5
    i0 = np.floor(gx).astype(np.int64)
    j0 = np.floor(gy).astype(np.int64)
    fx, fy = gx - i0, gy - j0
    ok = (i0 >= 0) & (i0 + 1 < w) & (j0 >= 0) & (j0 + 1 < h)
    i0c, j0c = np.clip(i0, 0, w - 2), np.clip(j0, 0, h - 2)
    v00, v10 = v[j0c, i0c], v[j0c, i0c + 1]
    v01, v11 = v[j0c + 1, i0c], v[j0c + 1, i0c + 1]
    val = (1 - fy) * ((1 - fx) * v00 + fx * v10) + fy * ((1 - fx) * v01 + fx * v11)
    dx = ((1 - fy) * (v10 - v00) + fy * (v11 - v01)) / field.resolution_m
    dy = ((1 - fx) * (v01 - v00) + fx * (v11 - v10)) / field.resolution_m
    z = np.zeros_like(val)
    return np.where(ok, val, z), np.where(ok, dx, z), np.where(ok, dy, z)


POINT_SIGMA_M = 0.05  # SD of a point's distance to the reference surface (noise, mixed pixels, map blur)
POINT_CORRELATION = 4.0  # neighbouring beams are not independent: each counts as a quarter observation
TRUNCATE_M = 0.15  # points farther than this from any reference point are outliers (new space, clutter)


def refine(
    field: LikelihoodField,
    points: FloatArray,
    start: Pose2D,
    prior: Pose2D | None = None,
    prior_information: FloatArray | None = None,
    iterations: int = 15,
    point_sigma_m: float = POINT_SIGMA_M,
    point_correlation: float = POINT_CORRELATION,
) -> tuple[Pose2D, FloatArray]:
    """Point-to-line least squares (point-to-plane ICP, Chen and Medioni 1991) from the search's answer, with the
    correspondences read from the field's nearest-point layer: minimise
    sum_k (n_k . (T p_k - q_k))^2 / (c s^2) + (x - prior)^T Omega (x - prior) by Gauss-Newton; points farther than
    ``TRUNCATE_M`` from every reference point are outliers. Measuring along the normal keeps the ends of walls
    from pulling the scan along them.

    Returns the pose and its information matrix J^T J / (c s^2) + Omega, whose inverse is the match covariance:
    directions the scan does not constrain (along a bare wall) keep the prior's uncertainty.
    """
    assert field.nearest_xy is not None and field.nearest_normal is not None, "refine needs nearest-point layers"
    x = np.array([start.x, start.y, start.theta])
    x0 = np.array([prior.x, prior.y, prior.theta]) if prior is not None else x.copy()
    omega = np.zeros((3, 3)) if prior_information is None else np.asarray(prior_information, dtype=np.float64)
    max_step = np.array([field.resolution_m, field.resolution_m, math.radians(2.0)])
    w = 1.0 / (point_correlation * point_sigma_m**2)
    h, wd = field.values.shape
    H = omega.copy()
    for _ in range(iterations):
        c, s = math.cos(x[2]), math.sin(x[2])
        rx, ry = c * points[:, 0] - s * points[:, 1], s * points[:, 0] + c * points[:, 1]
        wx, wy = x[0] + rx, x[1] + ry
        i = np.floor((wx - field.origin_x_m) / field.resolution_m).astype(np.int64)
        j = np.floor((wy - field.origin_y_m) / field.resolution_m).astype(np.int64)
        inside = (i >= 0) & (i < wd) & (j >= 0) & (j < h)
        i, j = np.clip(i, 0, wd - 1), np.clip(j, 0, h - 1)
        q = field.nearest_xy[j, i]
        nrm = field.nearest_normal[j, i]
        ex, ey = wx - q[:, 0], wy - q[:, 1]
        inlier = inside & (np.hypot(ex, ey) < TRUNCATE_M)
        line = inlier & ((nrm[:, 0] != 0) | (nrm[:, 1] != 0))
        point = inlier & ~line
        # point-to-line rows where the surface is a line, point-to-point rows (x and y) elsewhere
        nx, ny = nrm[line, 0], nrm[line, 1]
        rows_r = [nx * ex[line] + ny * ey[line], ex[point], ey[point]]
        rows_j = [
            np.stack([nx, ny, nx * -ry[line] + ny * rx[line]], axis=1),
            np.stack([np.ones(point.sum()), np.zeros(point.sum()), -ry[point]], axis=1),
            np.stack([np.zeros(point.sum()), np.ones(point.sum()), rx[point]], axis=1),
        ]
        r = np.concatenate(rows_r)
        J = np.concatenate(rows_j)
        dx = x - x0
        dx[2] = wrap_angle(float(dx[2]))
        H = w * (J.T @ J) + omega
        g = -w * (J.T @ r) - omega @ dx
        step = np.clip(np.linalg.solve(H + 1e-9 * np.eye(3), g), -max_step, max_step)
        x += step
        if np.all(np.abs(step) < 1e-5):
            break
    return Pose2D(float(x[0]), float(x[1]), wrap_angle(float(x[2]))), H


def mean_score(field: LikelihoodField, points: FloatArray, pose: Pose2D) -> float:
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    wx = pose.x + c * points[:, 0] - s * points[:, 1]
    wy = pose.y + s * points[:, 0] + c * points[:, 1]
    return float(np.mean(_bilinear(field, wx, wy)[0])) if len(points) else 0.0


def match(
    field: LikelihoodField,
    points: FloatArray,
    prior: Pose2D,
    window_xy_m: float,
    window_theta_rad: float,
    theta_step_rad: float | None = None,
    coarse_factor: int = 1,
    candidates: int = 6,
    prior_information: FloatArray | None = None,
    point_sigma_m: float = POINT_SIGMA_M,
    point_correlation: float = POINT_CORRELATION,
) -> MatchResult:
    """Best pose of ``points`` (Nx2, robot frame) in ``field`` within the window around ``prior``.

    With ``prior_information`` (the inverse covariance of the prior, e.g. from odometry) the result is the
    posterior: the search penalises distance from the prior (Karto's distance/angle penalty) and the refinement
    and covariance include it. ``coarse_factor`` > 1 runs a coarse pass on the pooled field with that step (cells)
    and checks the best ``candidates`` coarse cells at full resolution.
    """
    res = field.resolution_m
    if len(points) == 0 or field.nearest_xy is None:  # nothing to match (no points, or none in the window)
        return MatchResult(prior, 0.0, np.diag([1e2, 1e2, 1e2]), 0)
    reach = float(np.max(np.hypot(points[:, 0], points[:, 1])))
    if theta_step_rad is None:
        # the farthest point moves about two cells per step: the refinement converges from within a step
        theta_step_rad = min(math.radians(1.0), 2.0 * res / max(reach, res))
    nt = max(0, math.ceil(window_theta_rad / theta_step_rad))
    thetas = prior.theta + theta_step_rad * np.arange(-nt, nt + 1, dtype=np.float64)
    na = max(0, math.ceil(window_xy_m / res))
    if coarse_factor > 1 and na > coarse_factor:
        nc = math.ceil(na / coarse_factor)
        coarse_off = coarse_factor * np.arange(-nc, nc + 1) - coarse_factor // 2
        cs = _scores(field.pooled(coarse_factor), points, prior, thetas, coarse_off)
        order = np.argsort(cs.reshape(-1))[::-1][:candidates]
        fine_off = np.arange(coarse_factor + 1)  # offsets within one coarse cell
        best_score, grid_pose = -np.inf, prior
        peaks: list[tuple[float, Pose2D]] = []
        for flat_idx in order:
            t, ay, ax = np.unravel_index(flat_idx, cs.shape)
            base = Pose2D(
                prior.x + float(coarse_off[ax]) * res, prior.y + float(coarse_off[ay]) * res, float(thetas[t])
            )
            sub_thetas = base.theta + theta_step_rad * np.arange(-1, 2, dtype=np.float64)
            fs = _scores(field, points, base, sub_thetas, fine_off)
            k = int(np.argmax(fs))
            tt, by, bx = np.unravel_index(k, fs.shape)
            peak = Pose2D(base.x + float(fine_off[bx]) * res, base.y + float(fine_off[by]) * res, float(sub_thetas[tt]))
            peaks.append((float(fs.reshape(-1)[k]), peak))
            if fs.reshape(-1)[k] > best_score:
                best_score = float(fs.reshape(-1)[k])
                grid_pose = peak
        # Olson's uniqueness test: a second, clearly different pose scoring nearly as well means the place is
        # ambiguous (a long wall, two alike boxes)
        rivals = [
            sc
            for sc, p in peaks
            if p.distance_to(grid_pose) > 0.3
            or abs(math.remainder(p.theta - grid_pose.theta, 2 * math.pi)) > math.radians(5)
        ]
        ambiguity = max(rivals) / best_score if rivals and best_score > 0 else 0.0
    else:
        ambiguity = 0.0
        off = np.arange(-na, na + 1)
        sc = _scores(field, points, prior, thetas, off)
        if prior_information is not None:
            # among near-equal responses prefer the one nearest the prior (Karto's distance/angle penalty)
            tt, yy, xx = np.meshgrid(thetas - prior.theta, off * res, off * res, indexing="ij")
            d = np.stack([xx, yy, tt], axis=-1)
            sc = sc - 0.02 * np.tanh(np.einsum("...i,ij,...j->...", d, prior_information, d) / 18.0)
        k = int(np.argmax(sc))
        t, ay, ax = np.unravel_index(k, sc.shape)
        grid_pose = Pose2D(prior.x + off[ax] * res, prior.y + off[ay] * res, float(thetas[t]))
    pose, info = refine(
        field,
        points,
        grid_pose,
        prior,
        prior_information,
        point_sigma_m=point_sigma_m,
        point_correlation=point_correlation,
    )
    score = mean_score(field, points, pose)
    cov = np.linalg.inv(info + np.diag([1e-4, 1e-4, 1e-4]))  # unconstrained directions: SD 100 m / 100 rad
    return MatchResult(pose, score, np.asarray(cov, dtype=np.float64), len(points), ambiguity)

"""Hazard localization in the map frame (the reference's Algorithm 1, steps 4-6, and beyond).

- Bearing (reference): beta = theta + hfov (u_c - u) / w (image columns grow to the right, angles to the left).
- Ray (sarbot): the pinhole ray through the detection's centroid pixel, in the optical frame, taken through
  map_T_base * base_T_cam (homogeneous transforms).
- Range: constant d (reference "paper mode": 2 m), the depth image (10th percentile over the detection's mask
  pixels: the object's front, robust to stray pixels), or the nearest LiDAR return around the bearing.
- Object centre: the visible surface point pushed along the ray by the object's radius (victim cylinder radius,
  half the fire box's size); for a round victim seen in depth, the circle of its known radius fitted to the
  visible arc (exact also when an obstacle hides part of it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from sarbot.core.messages import Detection, LaserScan
from sarbot.core.transforms import Pose2D, se3_from_pose2d, transform_points3, wrap_angle

FloatArray = npt.NDArray[np.float64]
RangeSource = Literal["depth", "lidar", "constant", "bearing"]


def bearing(u_px: float, width_px: int, hfov_rad: float, yaw_rad: float) -> float:
    """Reference eq.: bearing of image column ``u_px`` (radians, map frame)."""
    return wrap_angle(yaw_rad + hfov_rad * ((width_px - 1) / 2.0 - u_px) / width_px)


def pixel_ray(u_px: float, v_px: float, width_px: int, height_px: int, hfov_rad: float) -> FloatArray:
    """Unit ray through a pixel centre in the optical frame (x right, y down, z forward), pinhole model."""
    f = (width_px / 2.0) / math.tan(hfov_rad / 2.0)
    d = np.array([(u_px - (width_px - 1) / 2.0) / f, (v_px - (height_px - 1) / 2.0) / f, 1.0])
    return np.asarray(d / np.linalg.norm(d), dtype=np.float64)


@dataclass(frozen=True, slots=True)
class Estimate:
    kind: str
    x_m: float
    y_m: float
    range_m: float
    bearing_rad: float
    source: RangeSource
    origin_xy: tuple[float, float] | None = None  # the camera's position (map frame), for bearing-only fusion


def depth_range(
    depth_m: npt.NDArray[np.float32], mask: npt.NDArray[np.bool_] | None, det: Detection, percentile: float = 10.0
) -> float | None:
    """Depth of the object's nearest surface: the 10th percentile of the z-depth over the detection's pixels
    (mask inside its box when given). A median would sit behind the front of a round object (for a cylinder,
    r (1 - cos 30 deg) deeper); a low percentile is robust to stray pixels and finds the front. For a flat
    face seen obliquely the median (``percentile=50``) is the face's middle, where the centroid ray meets it."""
    x0, y0, x1, y1 = det.box_px
    patch = depth_m[y0:y1, x0:x1]
    if mask is not None:
        patch = patch[mask[y0:y1, x0:x1]]
    vals = patch[np.isfinite(patch)]
    return float(np.percentile(vals, percentile)) if vals.size else None


def plan_range(
    depth_m: npt.NDArray[np.float32],
    mask: npt.NDArray[np.bool_] | None,
    det: Detection,
    hfov_rad: float,
    min_pixels: int = 3,
    cols: FloatArray | None = None,
) -> float | None:
    """Horizontal distance from the camera to the object's front in plan view (``cols``: the object's
    :func:`surface_columns`, when the caller has them already). Each pixel's point at its z-depth
    is projected onto the ground plane (sqrt(x^2 + z^2), x = (u - c) z / f): unlike the z-depth, it does not
    shrink when the object stands off the optical axis. The front is the nearest column of the object (the
    median over each column's pixels, then a 3-column running median against stray columns): a box seen corner-on
    has a V-shaped profile, whose low percentile over all pixels lies behind the corner (by 10 % of the half
    diagonal for the 10th percentile: 6 cm for a 0.8 m box)."""
    if cols is None:
        cols = surface_columns(depth_m, mask, det, hfov_rad, min_pixels)
    if len(cols) == 0:
        return None
    # a column's median depth gives its median plan distance too (at a fixed column, monotone in depth)
    profile = np.hypot(cols[:, 0], cols[:, 1])
    if profile.size >= 3:
        profile = np.median(np.stack([profile[:-2], profile[1:-1], profile[2:]]), axis=0)
    return float(profile.min())


def visible_width(
    depth_m: npt.NDArray[np.float32],
    mask: npt.NDArray[np.bool_] | None,
    det: Detection,
    hfov_rad: float,
    edge_columns: int = 3,
    cols: FloatArray | None = None,
) -> float | None:
    """The object's extent (m) across the ray through the box's centre column, in plan view: the box's left and
    right edges placed at the depth of the object's outermost columns (the median of the outer ``edge_columns``
    on each side: a face seen at a grazing angle spans few columns, and its depth changes fast along them).
    Seen corner-on, a box's side corners lie as deep as its centre, not as near as its front corner: the box's
    pixel width at the front's range falls short by that ratio (12 cm of half width for the 0.8 m fire at
    2.5 m). ``cols``: the object's :func:`surface_columns`, when the caller has them already."""
    if cols is None:
        cols = surface_columns(depth_m, mask, det, hfov_rad)
    if len(cols) < 2:
        return None
    k = min(edge_columns, len(cols) // 2)
    z_left, z_right = float(np.median(cols[:k, 1])), float(np.median(cols[-k:, 1]))
    w = depth_m.shape[1]
    f = (w / 2.0) / math.tan(hfov_rad / 2.0)
    c = (w - 1) / 2.0
    x0, _, x1, _ = det.box_px
    left = np.array([(x0 - 0.5 - c) * z_left / f, z_left])  # the box's outer pixel edges
    right = np.array([(x1 - 0.5 - c) * z_right / f, z_right])
    b = math.atan2(0.5 * (x0 + x1 - 1) - c, f)  # the ray through the box's centre column
    across = np.array([math.cos(b), -math.sin(b)])
    return float(across @ (right - left))


def surface_columns(
    depth_m: npt.NDArray[np.float32],
    mask: npt.NDArray[np.bool_] | None,
    det: Detection,
    hfov_rad: float,
    min_pixels: int = 3,
    depth_window_m: tuple[float, float] | None = None,
) -> FloatArray:
    """The object's visible surface in plan view: one point per image column of the detection (the median
    z-depth over the column's object pixels), as (x, z) in the optical frame (x right, z forward), Nx2. The
    object's pixels: the mask's inside the box (all the box's without one), with a z-depth inside
    ``depth_window_m`` when given, at least ``min_pixels`` of them in a column."""
    x0, y0, x1, y1 = det.box_px
    w = depth_m.shape[1]
    f = (w / 2.0) / math.tan(hfov_rad / 2.0)
    z = depth_m[y0:y1, x0:x1].astype(np.float64)
    ok = np.isfinite(z)
    if mask is not None:
        ok &= mask[y0:y1, x0:x1]
    if depth_window_m is not None:
        ok &= (z >= depth_window_m[0]) & (z <= depth_window_m[1])
    cols = np.flatnonzero(ok.sum(axis=0) >= min_pixels)
    if cols.size == 0:
        return np.zeros((0, 2))
    # each column's median over its object pixels: the others blanked (NaN sorts last), the middle one or two
    # of each column's n (np.median's own arithmetic, vectorised)
    zz = np.sort(np.where(ok[:, cols], z[:, cols], np.nan), axis=0)
    n = ok[:, cols].sum(axis=0)
    k = np.arange(cols.size)
    zc = (zz[(n - 1) // 2, k] + zz[n // 2, k]) / 2.0
    u = (x0 + cols).astype(np.float64) - (w - 1) / 2.0
    return np.stack([u * zc / f, zc], axis=1)


def box_faces(
    depth_m: npt.NDArray[np.float32],
    cols: FloatArray,
    det: Detection,
    hfov_rad: float,
    depth_margin_m: float = 0.1,
    min_rows_fraction: float = 0.3,
) -> FloatArray:
    """A box-shaped object's visible faces (plan view, as :func:`surface_columns`) from depth alone, given its
    surface columns ``cols`` by colour: the colour rule catches only some of a fire's bands (face-on at 3 m its
    columns span 0.61 of the 0.8 m face; in the hall's light mostly the flame on top, which has no depth). The
    faces are the box's pixels within a square footprint's reach (three quarters of the box's width at its
    range: a square's side corners lie half its visible width behind its front corner) of the front (the box's
    10th depth percentile, or the colour columns' nearest, a 3-column running median, where nearer), either side
    of it (a face seen off the optical axis runs through a range of z-depths), plus a margin; a column counts
    where such pixels fill ``min_rows_fraction`` of the box's height (a face fills most of it; the
    floor beside the object, a few rows)."""
    x0, y0, x1, y1 = det.box_px
    box = depth_m[y0:y1, x0:x1]
    box = box[np.isfinite(box)]
    if not box.size:
        return np.zeros((0, 2))
    # the box's near pixels (its faces fill most of it); the colour columns' front where nearer. Either may be
    # the nearest face's far end: a face seen off the optical axis runs through a range of z-depths
    front = float(np.percentile(box, 10))
    if len(cols):
        z = cols[:, 1]
        if z.size >= 3:
            z = np.median(np.stack([z[:-2], z[1:-1], z[2:]]), axis=0)
        front = min(front, float(z.min()))
    f = (depth_m.shape[1] / 2.0) / math.tan(hfov_rad / 2.0)
    reach = 0.75 * (x1 - x0) * front / f
    window = (front - reach - depth_margin_m, front + reach + depth_margin_m)
    return surface_columns(depth_m, None, det, hfov_rad, max(3, int(min_rows_fraction * (y1 - y0))), window)


def fit_circle_centre(
    points_xy: FloatArray,
    radius_m: float,
    initial_xy: FloatArray,
    gate_m: float = 0.1,
    trim_m: float = 0.02,
    iterations: int = 10,
) -> FloatArray | None:
    """Centre of a circle of known radius through points on part of its rim: Gauss-Newton on the residuals
    |p_i - c| - r (the geometric fit of Chernov 2010 with r fixed). A round object's centre follows from any
    visible arc, also when an obstacle hides part of it (the centroid ray of a partly hidden victim is off).
    Points farther than ``gate_m`` from the initial circle are not the object (background in a mask column);
    after a first fit, points off it by more than ``trim_m`` go and the fit is repeated. None when the points
    cannot carry it (under 5 points, or no convergence)."""
    c = np.asarray(initial_xy, dtype=np.float64).copy()
    pts = np.asarray(points_xy, dtype=np.float64)
    pts = pts[np.abs(np.hypot(*(pts - c).T) - radius_m) <= gate_m]
    for rnd in range(2):
        if len(pts) < 5:
            return None
        step = np.full(2, np.inf)
        for _ in range(iterations):
            d = pts - c
            n = np.hypot(d[:, 0], d[:, 1])
            if np.any(n < 1e-9):
                return None
            J = -d / n[:, None]  # d(|p - c|)/dc
            step, *_ = np.linalg.lstsq(J, radius_m - n, rcond=None)
            c += step
            if float(np.hypot(*step)) < 1e-6:
                break
        if float(np.hypot(*step)) >= 1e-4:
            return None
        if rnd == 0:
            pts = pts[np.abs(np.hypot(*(pts - c).T) - radius_m) <= trim_m]
    return c


def fit_box_centre(
    points_xy: FloatArray,
    viewer_xy: FloatArray,
    step_deg: float = 0.5,
    near_m: float = 0.01,
    trim_m: float = 0.03,
) -> tuple[FloatArray, FloatArray, float] | None:
    """Centre, sides (m, both the square's side) and yaw (rad: the first side's direction, within a step of
    [0, pi/2)) of a square footprint from points on its visible faces (plan view) seen from ``viewer_xy``: the
    L-shape fit of Zhang et al. 2017 ("Efficient L-shape fitting for vehicle detection using laser scanners").
    For each yaw on a ``step_deg`` grid the points are projected on the rectangle's two axes, and the yaw scores
    by the paper's closeness criterion: the sum over points of 1 / max(d, near_m), d the point's distance to the
    nearest of the four edges that the extreme projections put through the points.

    The footprint is taken as square, its side the longer of the points' two spans (the one seen more squarely
    lengthened by half its points' spacing at each free end: the points sit at image columns' centres, short of
    the face's ends by half a column's footprint). The viewer sees at most one
    face across each axis, the one on its side. Where it sees one (the viewer's projection lies outside the
    points' span), the centre lies half a side behind that face; where it sees none, the centre is the middle of
    the span. Corner-on, face-on and anything between come out exact on exact points, whatever the yaw, where
    the front's range plus half the visible width is exact only face-on and corner-on. None under 5 points."""
    pts = np.asarray(points_xy, dtype=np.float64)
    if len(pts) < 5:
        return None
    coarse = np.radians(np.arange(0.0, 90.0, step_deg))
    c1, c2 = _box_projections(pts, coarse)
    d1, d2 = _edge_distances(c1), _edge_distances(c2)
    k = int(np.argmax((1.0 / np.maximum(np.minimum(d1, d2), near_m)).sum(axis=1)))
    # closeness is flat within near_m (a yaw a degree off moves a 1 m face's far end by less than 2 cm): the yaw
    # is refined by least squares around it (the same paper's variance criterion), each point on the face it lies
    # nearest to, points more than ``trim_m`` off their face left out after a first pass
    across1 = d1[k] <= d2[k]  # the point lies on a face across the first axis (constant first coordinate)
    fine = coarse[k] + np.radians(np.linspace(-2.0 * step_deg, 2.0 * step_deg, 201))
    c1, c2 = _box_projections(pts, fine)
    keep = np.ones(len(pts), dtype=bool)
    for _ in range(2):
        r1 = _face_residuals(c1, across1 & keep)
        r2 = _face_residuals(c2, ~across1 & keep)
        k = int(np.argmin((r1**2).sum(axis=1) + (r2**2).sum(axis=1)))
        keep = np.abs(np.where(across1, _face_residuals(c1[k : k + 1], across1, keep)[0], 0.0)) <= trim_m
        keep &= np.abs(np.where(~across1, _face_residuals(c2[k : k + 1], ~across1, keep)[0], 0.0)) <= trim_m
    yaw = float(fine[k])
    axes = np.array([[math.cos(yaw), math.sin(yaw)], [-math.sin(yaw), math.cos(yaw)]])
    proj = np.stack([c1[k], c2[k]])
    lo, hi = proj.min(axis=1), proj.max(axis=1)
    # square: the longer span is the side. A face seen at a grazing angle spans few image columns and its far
    # end is often missing from the detector's box (warehouse, 3 m at 30 degrees: 0.68 of 0.8 m), and face-on
    # the one face's width is all there is to go by
    view = axes @ np.asarray(viewer_xy, dtype=np.float64)
    facing = (view < lo) | (view > hi)  # a face across this axis is in view
    span = hi - lo
    # a span runs between its face's outermost points, each a column's footprint short of the face's end: the
    # face seen more squarely (the finer spacing of its points along it; a grazing face's columns lie far apart)
    # gets half its spacing added at each end that no face across it marks (two face-on, one corner-on)
    spacing = np.full(2, np.inf)
    for a, on in ((0, ~across1 & keep), (1, across1 & keep)):
        if on.sum() > 2:
            spacing[a] = float(np.median(np.diff(np.sort(proj[a, on]))))
    fine = int(np.argmin(spacing))
    if np.isfinite(spacing[fine]):
        span[fine] += spacing[fine] * (1.0 if facing[fine] else 2.0) / 2.0
    sides = np.full(2, float(span.max()))
    centre = np.where(facing, np.where(view < lo, lo + sides / 2.0, hi - sides / 2.0), (lo + hi) / 2.0)
    return axes.T @ centre, sides, yaw


def _box_projections(pts: FloatArray, yaws: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The points' coordinates along the two axes of a rectangle at each yaw (yaws x points, twice)."""
    c, s = np.cos(yaws)[:, None], np.sin(yaws)[:, None]
    return c * pts[:, 0] + s * pts[:, 1], -s * pts[:, 0] + c * pts[:, 1]


def _edge_distances(c: FloatArray) -> FloatArray:
    """Each point's distance to the nearer of the two edges through the extreme coordinates (per row)."""
    return np.asarray(np.minimum(c - c.min(axis=1, keepdims=True), c.max(axis=1, keepdims=True) - c))


def _face_residuals(c: FloatArray, on: npt.NDArray[np.bool_], fit: npt.NDArray[np.bool_] | None = None) -> FloatArray:
    """Coordinates of the points ``on`` a face less the face's (the median of those also in ``fit``; zeros for
    other points and where no point is on the face), per row."""
    sel = on if fit is None else on & fit
    if not sel.any():
        return np.zeros(c.shape)
    return np.where(on, c - np.median(c[:, sel], axis=1, keepdims=True), 0.0)


def occluded_edge(
    depth_m: npt.NDArray[np.float32],
    mask: npt.NDArray[np.bool_] | None,
    det: Detection,
    gap_m: float = 0.2,
    strip_px: int = 10,
    min_fraction: float = 0.25,
) -> bool:
    """Does a nearer surface border the detection's box on its left or right? Then that edge is where something
    in front hides the object, not the object's own edge: the box, its centre and its width are of a part only
    (the hall's fire behind a pillar looked whole at 3-4 m and came out 25-30 cm off). Tested in strips
    ``strip_px`` wide just outside each edge, in the rows above the image's middle (a level camera sees no floor
    there, and the floor in front of an object is nearer than it): occluded when at least ``min_fraction`` of a
    strip lies ``gap_m`` nearer than the object's front (its depth's 10th percentile)."""
    front = depth_range(depth_m, mask, det)
    if front is None:
        return False
    h, w = depth_m.shape
    x0, y0, x1, y1 = det.box_px
    rows = slice(max(0, y0), min(y1, h // 2))
    if rows.start >= rows.stop:
        return False
    for a, b in ((x0 - 2 - strip_px, x0 - 2), (x1 + 2, x1 + 2 + strip_px)):
        strip = depth_m[rows, max(0, a) : min(w, b)]
        if strip.size and float(np.mean(strip < front - gap_m)) >= min_fraction:
            return True
    return False


def beam_passed_round_object(
    x0_px: float,
    x1_px: float,
    width_px: int,
    hfov_rad: float,
    front_range_m: float,
    radius_m: float,
    tolerance: float = 1.5,
) -> bool:
    """Is a LiDAR range too far for the round object whose image spans columns [x0, x1)? A cylinder of radius r
    whose front is at range R subtends 2 asin(r / (R + r)); a blob ``tolerance`` times wider than that was seen
    nearer, so the beam went past the object (beside it, or over a low one) to what stands behind. Only the
    too-wide side is tested: a blob cut by the image border or partly hidden is narrower, not wider."""
    f = (width_px / 2.0) / math.tan(hfov_rad / 2.0)
    c = width_px / 2.0
    seen = math.atan((x1_px - c) / f) - math.atan((x0_px - c) / f)
    expected = 2.0 * math.asin(min(1.0, radius_m / (front_range_m + radius_m)))
    return seen > tolerance * expected


def lidar_range(scan: LaserScan, bearing_in_scan_rad: float, window_rad: float = math.radians(2.0)) -> float | None:
    """Nearest finite return among the beams within ``window_rad`` of a bearing (scan frame): the object's front."""
    d = np.abs((scan.angles_rad - bearing_in_scan_rad + math.pi) % (2 * math.pi) - math.pi)
    r = scan.ranges_m[(d <= window_rad) & scan.valid()]
    return float(np.min(r)) if r.size else None


def localize(
    det: Detection,
    pose: Pose2D,
    base_T_cam: FloatArray,
    width_px: int,
    height_px: int,
    hfov_rad: float,
    range_m: float,
    z_depth: bool,
    object_radius_m: float,
    source: RangeSource,
) -> Estimate:
    """Map-frame centre of a detected object seen from ``pose``. ``range_m`` is z-depth along the optical axis
    (``z_depth``) or the distance along the ray."""
    ray = pixel_ray(det.centroid_px[0], det.centroid_px[1], width_px, height_px, hfov_rad)
    dist = range_m / ray[2] if z_depth else range_m
    cam_p = ray * (dist + object_radius_m)
    T = se3_from_pose2d(pose) @ base_T_cam
    p = transform_points3(T, cam_p[None, :])[0]
    cam_origin = T[:3, 3]
    return Estimate(
        det.kind, float(p[0]), float(p[1]), float(dist), math.atan2(p[1] - cam_origin[1], p[0] - cam_origin[0]), source
    )


def localize_reference(det: Detection, pose: Pose2D, width_px: int, hfov_rad: float, d_m: float = 2.0) -> Estimate:
    """The reference's "paper mode": bearing from the column and a constant range from the robot."""
    b = bearing(det.centroid_px[0], width_px, hfov_rad, pose.theta)
    return Estimate(det.kind, pose.x + d_m * math.cos(b), pose.y + d_m * math.sin(b), d_m, b, "constant")


def localize_lidar(
    pose: Pose2D, base_T_scan: Pose2D, bearing_scan_rad: float, range_m: float, object_radius_m: float
) -> Estimate:
    """Map-frame centre of an object whose surface the LiDAR beam at ``bearing_scan_rad`` hit at ``range_m``:
    the hit point pushed on along the beam by the object's radius."""
    s = pose.compose(base_T_scan)
    b = s.theta + bearing_scan_rad
    d = range_m + object_radius_m
    return Estimate("", s.x + d * math.cos(b), s.y + d * math.sin(b), range_m, wrap_angle(b), "lidar")

"""The perception node: detect victims and fire in a camera frame, place each detection in the map frame, fuse
the views into hazards, and describe each detection event (the reference's DETECTION SUMMARY)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from sarbot.core.messages import DepthImage, Detection, Hazard, Image, LaserScan, PoseAnchor
from sarbot.core.transforms import Pose2D, se3_from_pose2d, transform_points3, wrap_angle
from sarbot.perception.detectors import BlobParams, detect_victims, fire_mask, valid_frame, victim_mask
from sarbot.perception.fire import FireDetector, FireDetectorParams, make_fire_detector
from sarbot.perception.fusion import HazardTracker
from sarbot.perception.localize import (
    Estimate,
    RangeSource,
    beam_passed_round_object,
    box_faces,
    depth_range,
    fit_box_centre,
    fit_circle_centre,
    lidar_range,
    localize,
    localize_lidar,
    localize_reference,
    occluded_edge,
    plan_range,
    surface_columns,
    visible_width,
)

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class PerceptionParams:
    range_source: RangeSource = "depth"  # "depth" (LiDAR as fallback), "lidar", or "constant" (paper mode)
    constant_range_m: float = 2.0
    victim_radius_m: float = 0.3
    victim_circle_fit: bool = True  # with depth: the victim's centre from a circle fitted to its visible arc
    fire_half_size_m: float = 0.4  # assumed half size with the colour rule (its blob is not the fire's extent)
    fire_size_from_width: bool = True  # with a learned detector, whose box is the fire's extent: measure it
    fire_max_half_size_m: float = 1.0
    # with depth and a learned detector: the fire's centre from a square fitted to its visible faces
    fire_box_fit: bool = True
    # a learned fire box needs this many flame-coloured pixels (the HSV rule's mask) in it (0: no test)
    fire_min_colour_px: int = 10
    min_area_px: int = 400
    max_range_m: float = 4.0  # farther detections are too uncertain to place
    fire_max_box_fraction: float = 0.6  # a fire box wider than this share of the image is treated as cut
    edge_margin_px: int = 4  # blobs this close to the image border are cut by it (their centroid is biased)
    keep_cut_views: bool = True  # keep them as partial views: the track exists, and the mission looks again
    gate_m: float = 0.8
    smoke_gate_m: float = 2.5
    smoke_source_gate_m: float = 1.0  # smoke whose rays pass this close to a reported fire is placed at that fire
    smoke_alone_min_views: int = 1  # views a smoke report at no fire needs (at least min_views)
    # a box edge bordered by a surface this much nearer than the object is an occluder's edge: a partial view
    # (0: no test)
    occlusion_gap_m: float = 0.2
    min_views: int = 2
    min_width_fraction: float = 0.6  # of the object's expected width in pixels at the measured range
    fire_detector: str = "yolo"  # registry name: "yolo" (the shipped YOLOv8n model) or "hsv" (paper-mode fallback)
    yolo_model: str | None = None  # None: the model shipped in the package
    yolo_conf: float = 0.35
    yolo_smoke_conf: float | None = None  # smoke's own score threshold (None: yolo_conf)
    yolo_threads: int = 1
    smoke_nominal_range_m: float = 2.0  # provisional point on a smoke ray until two rays triangulate it


@dataclass(frozen=True, slots=True)
class DetectionEvent:
    stamp_s: float
    detection: Detection
    estimate: Estimate
    robot_pose: Pose2D
    total_of_kind: int
    hazards: list[Hazard] = field(default_factory=list)


@dataclass(frozen=True, slots=True)
class FrameResult:
    """One analysed camera frame: each kept detection with its map-frame estimate, whether it was whole and
    whether the image border cut it."""

    stamp_s: float
    pose: Pose2D
    placed: list[tuple[Detection, Estimate, bool, bool]]  # detection, estimate, whole, cut by the border
    anchor: PoseAnchor | None = None  # the pose as SLAM holds it (see HazardTracker.reanchor)


class PerceptionNode:
    def __init__(
        self,
        params: PerceptionParams,
        base_T_cam: FloatArray,
        base_T_scan: Pose2D,
        fire_detector: FireDetector | None = None,
    ) -> None:
        self.p = params
        self.fire_detector = fire_detector or make_fire_detector(
            params.fire_detector,
            FireDetectorParams(
                params.min_area_px,
                params.yolo_model,
                params.yolo_conf,
                threads=params.yolo_threads,
                smoke_conf_threshold=params.yolo_smoke_conf,
            ),
        )
        self.base_T_cam = base_T_cam
        self.base_T_scan = base_T_scan
        self._measured_fire_size = params.fire_size_from_width and params.fire_detector != "hsv"
        # the fit needs the box to span the fire (a learned detector's does; the colour rule's blob does not)
        self._fits_box = params.fire_box_fit and self._measured_fire_size and params.range_source == "depth"
        self.tracker = HazardTracker(
            params.gate_m,
            params.min_views,
            smoke_gate_m=params.smoke_gate_m,
            smoke_source_gate_m=params.smoke_source_gate_m,
            smoke_alone_min_views=params.smoke_alone_min_views,
        )
        self.frames = 0
        self.detections: dict[str, int] = {"fire": 0, "victim": 0, "smoke": 0}

    def process(
        self,
        image: Image,
        depth: DepthImage | None,
        pose: Pose2D,
        scan: LaserScan | None,
        anchor: PoseAnchor | None = None,
    ) -> list[DetectionEvent]:
        """Detect, place and fuse one frame: :meth:`analyse` then :meth:`integrate`."""
        return self.integrate(self.analyse(image, depth, pose, scan, anchor))

    def analyse(
        self,
        image: Image,
        depth: DepthImage | None,
        pose: Pose2D,
        scan: LaserScan | None,
        anchor: PoseAnchor | None = None,
    ) -> FrameResult:
        """Detections of one frame placed in the map frame from ``pose`` (held by SLAM as ``anchor``). Reads no
        tracker state and changes none, so it may run on a worker thread while the mission goes on;
        :meth:`integrate` applies it."""
        rgb = image.rgb
        blob = BlobParams(min_area_px=self.p.min_area_px)
        out: list[tuple[Detection, Estimate, bool, bool]] = []
        hot = self.fire_detector.detect(rgb, image.stamp_s) if valid_frame(rgb) else []
        for kind, dets, mask_fn, radius in (
            ("victim", detect_victims(rgb, blob, image.stamp_s), victim_mask, self.p.victim_radius_m),
            ("fire", [d for d in hot if d.kind == "fire"], fire_mask, self.p.fire_half_size_m),
            ("smoke", [d for d in hot if d.kind == "smoke"], None, 0.0),
        ):
            if not dets:
                continue
            mask = mask_fn(rgb) > 0 if mask_fn is not None else None
            for det in dets:
                x0, y0, x1, y1 = det.box_px
                if kind == "fire" and mask is not None and int(mask[y0:y1, x0:x1].sum()) < self.p.fire_min_colour_px:
                    continue  # no flame colour in the box: a wall end seen edge-on, not a fire
                cut = x0 <= self.p.edge_margin_px or x1 >= image.width_px - self.p.edge_margin_px
                # a fire box this wide is a close-up (under a metre): the model's box no longer spans the flames
                # there (warehouse seed 6: 21-27 cm off), so such a view is a lead, as a cut one
                cut = cut or (kind == "fire" and x1 - x0 > self.p.fire_max_box_fraction * image.width_px)
                if cut and (kind == "smoke" or not self.p.keep_cut_views):
                    continue
                if kind == "smoke":
                    est: Estimate | None = self._bearing_only(det, image, pose)
                else:
                    assert mask is not None
                    obj = _object_mask(mask, det, self.p.min_area_px, depth.depth_m if depth is not None else None)
                    if depth is not None:
                        obj = drop_occluder_rim(obj, depth.depth_m, det.box_px)
                    est = self._place(det, image, depth, obj, pose, scan, radius)
                    if est is not None and kind == "fire" and depth is not None and self._fits_box:
                        est = self._fit_box(est, depth, obj, det, image.hfov_rad, pose)
                if est is None or (kind != "smoke" and est.range_m > self.p.max_range_m):
                    continue
                whole = not cut and self._whole(det, image, est, radius)
                if whole and kind != "smoke" and depth is not None and est.source == "depth" and self.p.occlusion_gap_m:
                    whole = not occluded_edge(depth.depth_m, obj, det, self.p.occlusion_gap_m)
                out.append((det, est, whole, cut))
        return FrameResult(image.stamp_s, pose, out, anchor)

    def integrate(self, result: FrameResult) -> list[DetectionEvent]:
        """Fuse one analysed frame into the hazard tracks; the frame's detection events."""
        self.frames += 1
        events = []
        for det, est, whole, cut in result.placed:
            self.detections[det.kind] += 1
            self.tracker.add(est, whole=whole, cut=cut, frame=result.pose, anchor=result.anchor)
            events.append(DetectionEvent(result.stamp_s, det, est, result.pose, self.detections[det.kind]))
        if events:
            hz = self.tracker.hazards()
            events = [
                DetectionEvent(e.stamp_s, e.detection, e.estimate, e.robot_pose, e.total_of_kind, hz) for e in events
            ]
        return events

    def _place(
        self,
        det: Detection,
        image: Image,
        depth: DepthImage | None,
        mask: npt.NDArray[np.bool_],
        pose: Pose2D,
        scan: LaserScan | None,
        radius: float,
    ) -> Estimate | None:
        if det.kind == "fire":
            # the flame texture's bright bands are uneven across the face: the box's middle column is steadier
            x0, _, x1, _ = det.box_px
            det = Detection(
                det.kind, det.box_px, ((x0 + x1 - 1) / 2.0, det.centroid_px[1]), det.score, det.area_px, det.stamp_s
            )
        w, h, hfov = image.width_px, image.height_px, image.hfov_rad
        if self.p.range_source == "constant":
            return localize_reference(det, pose, w, hfov, self.p.constant_range_m)
        # the object's front (a low percentile, robust to stray pixels): the centre lies a radius behind it for a
        # round victim, and half the visible width behind it for a box fire at any yaw (see _depth_offset). The
        # colour rule's blob misses the face's darker bands, so its width is not the fire's: with it, the
        # middle of the face (the median) and the assumed half size, as before.
        pct = 10.0 if (det.kind == "victim" or self._measured_fire_size) else 50.0
        if det.kind == "fire" and self._measured_fire_size and depth is not None and self.p.range_source == "depth":
            # in plan view: the front's horizontal distance along the level ray through the box's centre column,
            # then half the visible width on (exact face-on and corner-on; localize.visible_width)
            cols = surface_columns(depth.depth_m, mask, det, hfov)  # once, for the front and the width
            rh = plan_range(depth.depth_m, mask, det, hfov, cols=cols)
            if rh is not None:
                level = Detection(det.kind, det.box_px, (det.centroid_px[0], (h - 1) / 2.0), det.score, det.area_px)
                width = visible_width(depth.depth_m, mask, det, hfov, cols=cols)
                off = self._depth_offset(det, image, rh, radius, width)
                return localize(level, pose, self.base_T_cam, w, h, hfov, rh, False, off, "depth")
        r = (
            depth_range(depth.depth_m, mask, det, pct)
            if (depth is not None and self.p.range_source == "depth")
            else None
        )
        if r is not None:
            est = localize(
                det, pose, self.base_T_cam, w, h, hfov, r, True, self._depth_offset(det, image, r, radius), "depth"
            )
            if det.kind == "victim" and self.p.victim_circle_fit and depth is not None:
                est = self._fit_round(est, depth, mask, det, hfov, pose, radius)
            return est
        if scan is None or (depth is not None and self.p.range_source == "depth"):
            # the depth image saw the object's pixels and none has a depth: the object lies past the camera's
            # reach, or what shows of it has none (a fire's translucent flame tongues over a nearer box). The
            # LiDAR's beam, in its plane below, would range whatever stands in front: random building 5 reported
            # a second fire on a clutter box over which the real one showed, 3 m farther.
            return None
        # LiDAR: the beam towards the object, seen from the LiDAR (not the camera: they sit 14 cm apart). The
        # camera ray gives the direction; a first range guess along it gives the point whose bearing from the
        # LiDAR picks the beam (one fixed-point step is enough at these distances).
        dx, dy = self._ray_dir_map(det, image, pose)
        cam = pose.compose(Pose2D(float(self.base_T_cam[0, 3]), float(self.base_T_cam[1, 3]), 0.0))
        lid = pose.compose(self.base_T_scan)
        guess = 2.0
        lr = None
        for _ in range(2):
            px, py = cam.x + guess * dx, cam.y + guess * dy
            b_scan = wrap_angle(math.atan2(py - lid.y, px - lid.x) - lid.theta)
            lr = lidar_range(scan, b_scan)
            if lr is None:
                return None
            guess = math.hypot(
                lid.x + lr * math.cos(lid.theta + b_scan) - cam.x, lid.y + lr * math.sin(lid.theta + b_scan) - cam.y
            )
        assert lr is not None
        if det.kind == "victim" and beam_passed_round_object(det.box_px[0], det.box_px[2], w, hfov, lr, radius):
            return None  # the range is of something behind the victim: placing it there is a false report
        e = localize_lidar(pose, self.base_T_scan, b_scan, lr, self._depth_offset(det, image, lr, radius))
        return Estimate(det.kind, e.x_m, e.y_m, e.range_m, e.bearing_rad, "lidar")

    def _fit_round(
        self,
        est: Estimate,
        depth: DepthImage,
        mask: npt.NDArray[np.bool_],
        det: Detection,
        hfov: float,
        pose: Pose2D,
        radius: float,
    ) -> Estimate:
        """The centre of the circle of the victim's radius through its visible surface (plan view), starting
        from the front-plus-radius estimate; that estimate stands when the fit fails or wanders off."""
        cols = surface_columns(depth.depth_m, mask, det, hfov)
        if len(cols) < 5:
            return est
        pts, _ = self._plan_points(cols, pose)
        c = fit_circle_centre(pts, radius, np.array([est.x_m, est.y_m]))
        if c is None or math.hypot(c[0] - est.x_m, c[1] - est.y_m) > radius:
            return est
        return Estimate(est.kind, float(c[0]), float(c[1]), est.range_m, est.bearing_rad, est.source)

    def _fit_box(
        self,
        est: Estimate,
        depth: DepthImage,
        mask: npt.NDArray[np.bool_],
        det: Detection,
        hfov: float,
        pose: Pose2D,
    ) -> Estimate:
        """The centre of the square fitted to the fire's visible faces (plan view: localize.box_faces,
        localize.fit_box_centre), from the estimate the range alone gives; that estimate stands when the fit
        fails or lands farther than the fire's largest half size from it."""
        cols = box_faces(depth.depth_m, surface_columns(depth.depth_m, mask, det, hfov), det, hfov)
        fit = fit_box_centre(*self._plan_points(cols, pose))
        if fit is None or math.hypot(fit[0][0] - est.x_m, fit[0][1] - est.y_m) > self.p.fire_max_half_size_m:
            return est
        return Estimate(est.kind, float(fit[0][0]), float(fit[0][1]), est.range_m, est.bearing_rad, est.source)

    def _plan_points(
        self, cols: npt.NDArray[np.float64], pose: Pose2D
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Surface columns (optical x, z) in the map frame's plan view along level rays, and the camera's xy."""
        map_T_cam = se3_from_pose2d(pose) @ self.base_T_cam
        cam = np.stack([cols[:, 0], np.zeros(len(cols)), cols[:, 1]], axis=1)
        return transform_points3(map_T_cam, cam)[:, :2], map_T_cam[:2, 3]

    def _bearing_only(self, det: Detection, image: Image, pose: Pose2D) -> Estimate:
        """A ray through the box centre from the camera, with a provisional point at a nominal range."""
        dx, dy = self._ray_dir_map(det, image, pose)
        n = math.hypot(dx, dy)
        cam = pose.compose(Pose2D(float(self.base_T_cam[0, 3]), float(self.base_T_cam[1, 3]), 0.0))
        r = self.p.smoke_nominal_range_m
        return Estimate(
            det.kind, cam.x + r * dx / n, cam.y + r * dy / n, r, math.atan2(dy, dx), "bearing", (cam.x, cam.y)
        )

    def _depth_offset(
        self, det: Detection, image: Image, range_m: float, radius: float, width_m: float | None = None
    ) -> float:
        """How far behind the object's front the centre lies. Victims: their (known) radius. Fires come in any
        size: half their visible width across the ray (``width_m``, from depth at the box's edges; else the box's
        width at the measured range). A square footprint of side s seen at yaw a shows a width s (cos a + sin a),
        and its centre lies s (cos a + sin a) / 2 behind its nearest corner: half the visible width, face-on and
        corner-on alike. Capped at ``fire_max_half_size_m``. With the colour rule: the assumed
        ``fire_half_size_m``."""
        if det.kind != "fire" or not self._measured_fire_size:
            return radius
        if width_m is None:
            f = (image.width_px / 2.0) / math.tan(image.hfov_rad / 2.0)
            width_m = (det.box_px[2] - det.box_px[0]) * range_m / f
        return min(max(0.5 * width_m, 0.05), self.p.fire_max_half_size_m)

    def _whole(self, det: Detection, image: Image, est: Estimate, radius: float) -> bool:
        """Is the blob about as wide as the object at that range? A sliver (a fire box half out of view, a victim
        behind a corner) has a biased centroid: the fusion uses such views only while it has no whole one."""
        if est.source in ("constant", "bearing") or radius <= 0:
            return True
        f = (image.width_px / 2.0) / math.tan(image.hfov_rad / 2.0)
        expected = f * 2.0 * radius / max(est.range_m, 0.1)
        return (det.box_px[2] - det.box_px[0]) >= self.p.min_width_fraction * expected

    def _ray_dir_map(self, det: Detection, image: Image, pose: Pose2D) -> tuple[float, float]:
        from sarbot.perception.localize import pixel_ray

        ray = pixel_ray(det.centroid_px[0], det.centroid_px[1], image.width_px, image.height_px, image.hfov_rad)
        d = self.base_T_cam[:3, :3] @ ray
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        return (c * d[0] - s * d[1], s * d[0] + c * d[1])

    def hazards(self) -> list[Hazard]:
        return self.tracker.hazards()

    def reanchor(self, resolve: Callable[[PoseAnchor], Pose2D]) -> None:
        """Re-place the anchored views where SLAM now puts the poses they were taken from."""
        self.tracker.reanchor(resolve)


def _object_mask(
    colour: npt.NDArray[np.bool_],
    det: Detection,
    min_pixels: int = 400,
    depth_m: npt.NDArray[np.float32] | None = None,
    occluder_gap_m: float = 0.5,
) -> npt.NDArray[np.bool_]:
    """The detection's pixels for its depth: the colour mask inside its box when the mask covers enough of it
    or holds ``min_pixels`` (an HSV blob, a learned box around a flame-coloured face, or one drawn around a fire
    mostly hidden by something in front), else the box's central part (a learned box around something the
    colour rule misses; its rim holds background). A learned box extends behind an occluder (a pillar in front of
    the fire): when the few colour pixels there are lie clearly deeper than the box's central part, the centre is
    the occluder, and the colour pixels are the fire."""
    x0, y0, x1, y1 = det.box_px
    inside = colour[y0:y1, x0:x1]
    if inside.size and (inside.mean() >= 0.15 or int(inside.sum()) >= min_pixels):
        return colour
    m = np.zeros_like(colour)
    w, h = x1 - x0, y1 - y0
    m[y0 + h // 4 : y1 - h // 4, x0 + w // 4 : x1 - w // 4] = True
    if depth_m is not None and int(inside.sum()) >= 50:
        z_colour = depth_m[colour & np.isfinite(depth_m)]
        z_centre = depth_m[m & np.isfinite(depth_m)]
        if z_colour.size >= 50 and z_centre.size and np.median(z_colour) > np.percentile(z_centre, 10) + occluder_gap_m:
            return colour
    return m


def drop_occluder_rim(
    mask: npt.NDArray[np.bool_],
    depth_m: npt.NDArray[np.float32],
    box_px: tuple[int, int, int, int],
    gap_m: float = 0.3,
) -> npt.NDArray[np.bool_]:
    """The mask without its rim pixels that lie clearly nearer than its median depth: at a silhouette beside a
    nearer occluder the colour image blends the object's colour into the occluder's edge pixels (anti-aliasing, a
    real camera's mixed pixels) while their depth is the occluder's. A low depth percentile would pick them up:
    warehouse seed 8 saw a victim's 9-pixel sliver beside a box corner, placed it on the corner 2 m in front of
    it, twice, and reported it. An object's own rim lies behind its front, never in front of it."""
    x0, y0, x1, y1 = box_px
    m = mask[y0:y1, x0:x1]
    z = depth_m[y0:y1, x0:x1]
    ok = m & np.isfinite(z)
    if int(ok.sum()) < 10:
        return mask
    inner = np.zeros_like(m)
    inner[1:-1, 1:-1] = m[1:-1, 1:-1] & m[:-2, 1:-1] & m[2:, 1:-1] & m[1:-1, :-2] & m[1:-1, 2:]
    bad = m & ~inner & (z < float(np.median(z[ok])) - gap_m)
    if not bad.any():
        return mask
    out = mask.copy()
    out[y0:y1, x0:x1] &= ~bad
    return out


def summary_lines(e: DetectionEvent) -> list[str]:
    """The reference's DETECTION SUMMARY block for one event."""
    kind = e.detection.kind.upper()
    p = e.robot_pose
    lines = [
        "===== DETECTION SUMMARY =====",
        f"*** {kind} DETECTED! ***",
        f"Robot pose: X={p.x:.2f} Y={p.y:.2f} yaw={math.degrees(p.theta):.1f} deg",
        f"Estimated position: X={e.estimate.x_m:.2f} Y={e.estimate.y_m:.2f} "
        + (
            "(bearing only: placed where the views' rays cross)"
            if e.estimate.source == "bearing"
            else f"(range {e.estimate.range_m:.2f} m from {e.estimate.source})"
        ),
        f"Confidence: {e.detection.area_px} px",
        f"Total {e.detection.kind} detections: {e.total_of_kind}",
    ]
    for k, label in (("fire", "Fire"), ("victim", "Human"), ("smoke", "Smoke")):
        locs = [f"({h.x_m:.2f}, {h.y_m:.2f})" for h in e.hazards if h.kind == k]
        if k == "smoke" and not locs and e.detection.kind != "smoke":
            continue  # the reference's block lists fires and humans; smoke only once there is some
        lines.append(f"{label} locations: {', '.join(locs) if locs else 'none yet'}")
    return lines

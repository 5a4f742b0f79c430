"""Multi-view fusion and data association of hazard estimates.

Each estimate joins the nearest track of its kind within a gate (else starts a track). A track's position is
the mean of its views (the reference's step 6) or, by default, a robust one: the median of its views once it
has three; views of the whole object outrank partial ones. A track is reported once it has ``min_views`` views,
so a single spurious detection is not a report.

Bearing-only estimates (smoke: the depth camera and the LiDAR see through it) carry their viewing ray; such a
track is placed by the least-squares intersection of its rays (:mod:`sarbot.perception.triangulate`) once they
are far enough apart, and a new ray joins the track it passes closest to. Smoke rises from its source: a smoke
track whose rays pass close to a reported fire is placed at that fire (one smoke report per fire).

A view may carry the SLAM anchor of the pose it was placed from (:class:`sarbot.core.messages.PoseAnchor`).
:meth:`HazardTracker.reanchor` re-places every such view on the pose graph's current keyframe poses: the pose a
view was taken from is the online estimate, which before a loop closure can be tens of centimetres off; after
the closure the keyframe it hangs on is not (landmark views attached to the graph, as in graph SLAM).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sarbot.core.messages import Hazard, PoseAnchor
from sarbot.core.transforms import Pose2D
from sarbot.perception.localize import Estimate
from sarbot.perception.triangulate import intersect_rays, ray_distance, rays_distance

Ray = tuple[float, float, float, float]  # origin x, y and unit direction x, y (m)


def _moved(pose: Pose2D, x: float, y: float, ray: Ray | None) -> tuple[float, float, Ray | None]:
    """A point and an optional ray carried through ``pose`` (its frame -> the outer frame)."""
    px, py = pose.transform_points([[x, y]])[0]
    if ray is None:
        return float(px), float(py), None
    ox, oy = pose.transform_points([[ray[0], ray[1]]])[0]
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    return float(px), float(py), (float(ox), float(oy), c * ray[2] - s * ray[3], s * ray[2] + c * ray[3])


@dataclass
class Track:
    kind: str
    xs: list[float] = field(default_factory=list)
    ys: list[float] = field(default_factory=list)
    whole: list[bool] = field(default_factory=list)  # the object was seen whole (not cut by the image edge)
    rays: list[Ray] = field(default_factory=list)  # bearing-only views
    cut: list[bool] = field(default_factory=list)  # the object was cut by the image border: a lead, not a report
    # per view: the SLAM anchor of the pose it was placed from, and the view in that pose's frame (point, and the
    # ray's origin and direction for a bearing-only view), so that it can be re-placed when the graph moves
    anchors: list[PoseAnchor | None] = field(default_factory=list)
    local: list[tuple[float, float, Ray | None]] = field(default_factory=list)
    ranges_m: list[float] = field(default_factory=list)  # per view: robot to estimate (nan: not known)

    def __post_init__(self) -> None:
        # views given to the constructor are not anchored (they stay where they are)
        n = len(self.xs) - len(self.local)
        if n > 0:
            self.anchors += [None] * n
            self.local += [(x, y, None) for x, y in zip(self.xs[-n:], self.ys[-n:], strict=True)]
        self.whole += [True] * (len(self.xs) - len(self.whole))
        self.cut += [False] * (len(self.xs) - len(self.cut))
        self.ranges_m += [math.nan] * (len(self.xs) - len(self.ranges_m))

    def add_view(
        self,
        x: float,
        y: float,
        whole: bool,
        cut: bool,
        ray: Ray | None = None,
        frame: Pose2D | None = None,
        anchor: PoseAnchor | None = None,
    ) -> None:
        self.xs.append(x)
        self.ys.append(y)
        self.whole.append(whole)
        self.cut.append(cut)
        self.ranges_m.append(math.nan if frame is None else math.hypot(x - frame.x, y - frame.y))
        if ray is not None:
            self.rays.append(ray)
        if frame is None or anchor is None:
            self.anchors.append(None)
            self.local.append((x, y, ray))
            return
        self.anchors.append(anchor)
        self.local.append(_moved(frame.inverse(), x, y, ray))

    def reanchor(self, resolve: Callable[[PoseAnchor], Pose2D]) -> None:
        """Re-place the anchored views from where their poses lie now (``resolve``); others stay."""
        rays = []
        for k, (a, (lx, ly, lray)) in enumerate(zip(self.anchors, self.local, strict=True)):
            if a is None:
                if lray is not None:
                    rays.append(lray)
                continue
            self.xs[k], self.ys[k], ray = _moved(resolve(a), lx, ly, lray)
            if ray is not None:
                rays.append(ray)
        if len(rays) == len(self.rays):  # (rays given to the constructor have no view: they stay as they are)
            self.rays = rays

    def triangulated(self) -> tuple[float, float] | None:
        if len(self.rays) < 2:
            return None
        r = np.asarray(self.rays)
        hit = intersect_rays(r[:, :2], r[:, 2:])
        return None if hit is None else (float(hit[0][0]), float(hit[0][1]))

    def near_whole(self, near_m: float) -> list[int]:
        """The whole views taken within ``near_m`` of the object."""
        return [k for k, (w, r) in enumerate(zip(self.whole, self.ranges_m, strict=True)) if w and r <= near_m]

    def position(self, robust: bool) -> tuple[float, float]:
        """Median (robust, from 3 views) or mean of the views: of the whole views once there are any, else of
        those not cut by the image border (a cut object's centroid is biased), else of all. Bearing-only tracks:
        the rays' intersection once it is observable. (Whole fire views within 3 m ranked above farther ones
        made the 10-seed warehouse acceptance worse: 3.9 against 3.2 cm worst error on average.)"""
        tri = self.triangulated()
        if tri is not None:
            return tri
        use = (
            [k for k, w in enumerate(self.whole) if w]
            or [k for k, c in enumerate(self.cut) if not c]
            or list(range(len(self.xs)))
        )
        xs, ys = [self.xs[k] for k in use], [self.ys[k] for k in use]
        if robust and len(xs) >= 3:
            return float(np.median(xs)), float(np.median(ys))
        return float(np.mean(xs)), float(np.mean(ys))


def rays_cross(first: Ray, origin: np.ndarray, direction: np.ndarray, max_range_m: float = 12.0) -> bool:
    """Do two viewing rays meet in front of both cameras within ``max_range_m`` (or coincide: the same view)?"""
    o1, d1 = np.array(first[:2]), np.array(first[2:])
    d2 = direction / np.linalg.norm(direction)
    cross = d1[0] * d2[1] - d1[1] * d2[0]
    if abs(cross) < math.sin(math.radians(3.0)):
        return ray_distance(origin, o1, d1) < 0.3 and float(d1 @ d2) > 0  # near-parallel: same line of sight
    v = origin - o1
    t1 = (v[0] * d2[1] - v[1] * d2[0]) / cross
    t2 = (v[0] * d1[1] - v[1] * d1[0]) / cross
    return bool(0.0 < t1 < max_range_m and 0.0 < t2 < max_range_m)


class HazardTracker:
    def __init__(
        self,
        gate_m: float = 0.8,
        min_views: int = 2,
        robust: bool = True,
        smoke_gate_m: float | None = None,
        smoke_source_gate_m: float = 0.0,
        smoke_alone_min_views: int = 1,
    ) -> None:
        self.gate_m, self.min_views, self.robust = gate_m, min_views, robust
        # a smoke track whose rays pass (median) this close to a reported fire is that fire's smoke: it is placed at
        # the fire, its source (0: off; smoke is then placed by its rays alone)
        self.smoke_source_gate_m = smoke_source_gate_m
        # smoke at no reported fire is reported from this many views (with min_views): a false alarm of the detector
        # (a thin wall seen edge-on) lasts a few frames, a column stays in view for many
        self.smoke_alone_min_views = smoke_alone_min_views
        # a smoke column is wider than the gate (office: 2 m across): rays through its box centres meet up to a
        # radius from its axis, and one column gave two tracks 1.6 m apart (a false report)
        self.smoke_gate_m = gate_m if smoke_gate_m is None else smoke_gate_m
        self.tracks: list[Track] = []

    def position(self, track: Track) -> tuple[float, float]:
        return track.position(self.robust)

    def gate(self, kind: str) -> float:
        """Association and merge distance (m) for ``kind``."""
        return self.smoke_gate_m if kind == "smoke" else self.gate_m

    def add(
        self,
        e: Estimate,
        whole: bool = True,
        cut: bool = False,
        frame: Pose2D | None = None,
        anchor: PoseAnchor | None = None,
    ) -> Track:
        """Associate one estimate (placed from pose ``frame``, held by SLAM as ``anchor``) with a track."""
        best, best_d = None, math.inf
        for t in self.tracks:
            if t.kind != e.kind:
                continue
            x, y = self.position(t)
            if e.origin_xy is not None and t.rays:
                ray = np.array([e.x_m - e.origin_xy[0], e.y_m - e.origin_xy[1]])
                if t.triangulated() is not None:
                    d = ray_distance(np.array([x, y]), np.asarray(e.origin_xy), ray)
                else:  # the track is a ray so far: join it if the two rays cross ahead of both cameras
                    d = 0.0 if rays_cross(t.rays[0], np.asarray(e.origin_xy), ray) else math.inf
            else:
                d = math.hypot(e.x_m - x, e.y_m - y)
            if d < best_d:
                best, best_d = t, d
        if best is None or best_d > self.gate(e.kind):
            best = Track(e.kind)
            self.tracks.append(best)
        view_ray = None
        if e.source == "bearing" and e.origin_xy is not None:
            ox, oy = e.origin_xy
            n = math.hypot(e.x_m - ox, e.y_m - oy)
            if n > 1e-9:
                view_ray = (ox, oy, (e.x_m - ox) / n, (e.y_m - oy) / n)
        best.add_view(e.x_m, e.y_m, whole, cut, view_ray, frame, anchor)
        self._merge_into(best)
        return best

    def reanchor(self, resolve: Callable[[PoseAnchor], Pose2D]) -> None:
        """Re-place every anchored view on the SLAM graph's current poses, then merge tracks that now meet."""
        for t in self.tracks:
            t.reanchor(resolve)
        for t in list(self.tracks):
            if t in self.tracks:
                self._merge_into(t)

    def _merge_into(self, track: Track) -> None:
        """Tracks of one object that started apart (early views far off) and have come within the gate: one."""
        x, y = self.position(track)
        for other in [t for t in self.tracks if t is not track and t.kind == track.kind]:
            ox, oy = self.position(other)
            if math.hypot(ox - x, oy - y) <= self.gate(track.kind):
                track.xs += other.xs
                track.ys += other.ys
                track.whole += other.whole
                track.cut += other.cut
                track.rays += other.rays
                track.anchors += other.anchors
                track.local += other.local
                track.ranges_m += other.ranges_m
                self.tracks.remove(other)

    def hazards(self) -> list[Hazard]:
        out = []
        for t in self.tracks:
            if len(t.xs) >= self.min_views and t.kind != "smoke":
                if t.cut and all(t.cut):
                    continue  # seen only cut by the image border (a biased centroid): the mission looks again
                out.append(self._hazard(t, *self.position(t)))
        return out + self._smoke(out)

    def _hazard(self, t: Track, x: float, y: float) -> Hazard:
        cov = np.cov(np.stack([t.xs, t.ys])) if len(t.xs) > 1 else np.full((2, 2), np.nan)
        return Hazard(t.kind, x, y, len(t.xs), np.asarray(cov, dtype=np.float64))  # type: ignore[arg-type]

    def _smoke(self, reported: list[Hazard]) -> list[Hazard]:
        """Smoke hazards: a track that is some fire's smoke (its rays pass close to the fire: smoke rises from its
        source) at that fire, one per fire however many tracks the column gave; the others where their rays
        cross, once that is observable and they have ``smoke_alone_min_views`` views."""
        fires = [h for h in reported if h.kind == "fire"]
        at_fire: dict[int, list[Track]] = {}
        out = []
        for t in self.tracks:
            if t.kind != "smoke" or len(t.xs) < self.min_views:
                continue
            k = self._source(t, fires)
            if k is not None:
                at_fire.setdefault(k, []).append(t)
            elif len(t.xs) >= self.smoke_alone_min_views and not (t.rays and t.triangulated() is None):
                out.append(self._hazard(t, *self.position(t)))  # (bearing-only and not yet observable: no position)
        for k, tracks in sorted(at_fire.items()):
            f = fires[k]  # the smoke's place is the fire's, and so is its uncertainty
            out.append(Hazard("smoke", f.x_m, f.y_m, sum(len(t.xs) for t in tracks), f.covariance))
        return out

    def _source(self, t: Track, fires: list[Hazard]) -> int | None:
        """The index of the fire that smoke track ``t``'s rays pass closest to (median), if within the gate."""
        if self.smoke_source_gate_m <= 0.0 or not fires or not t.rays:
            return None
        r = np.asarray(t.rays)
        med = [float(np.median(rays_distance(np.array([f.x_m, f.y_m]), r))) for f in fires]
        k = int(np.argmin(med))
        return k if med[k] <= self.smoke_source_gate_m else None

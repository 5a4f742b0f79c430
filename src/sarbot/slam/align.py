"""Aligning two robots' maps whose start poses are unknown to each other (inter-robot loop closure).

:func:`global_match` places a scan or local submap of robot B (points around B's pose, in B's base frame) in
robot A's map with no prior: the correlative search over every position of A's map and every heading, coarse
to fine (the matcher's pooled-field pass, Olson 2009), then the refinement; the pose it finds, composed with the
inverse of B's pose in B's own frame, is one measurement of B's map frame in A's. A symmetric building matches
in several places equally well, so no single measurement is trusted: :class:`FrameVotes` keeps every
measurement, clusters those that agree (within ``agree_m`` and ``agree_rad``), and accepts a cluster once it holds
``min_votes`` measurements from places at least ``spread_m`` apart in B's frame and at least ``dominance`` times
as many as any rival cluster (a pairwise-consistency test, as in Mangelson et al. 2018's PCM, by clustering);
its transform is the robust mean of its measurements (a GTSAM Pose2 with Huber-weighted prior factors). Before a
frame is used, the two whole maps must agree under it (:func:`map_conflict`): walls of one in the other's free
space refute it.
:func:`warp_grid` brings B's occupancy grid into A's frame (nearest-neighbour resampling on A's cell lattice).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import gtsam
import numpy as np

from sarbot.core.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from sarbot.core.transforms import FloatArray, Pose2D
from sarbot.slam.matcher import MatchResult, likelihood_field, match


def occupied_points(grid: OccupancyGrid) -> FloatArray:
    """Centres (m, the grid's frame) of the occupied cells."""
    jj, ii = np.nonzero(grid.data == OCCUPIED)
    r = grid.resolution_m
    return np.stack([grid.origin_x_m + (ii + 0.5) * r, grid.origin_y_m + (jj + 0.5) * r], axis=1)


def global_match(
    reference_xy: FloatArray,
    points_local: FloatArray,
    resolution_m: float = 0.05,
    sigma_m: float = 0.05,
    theta_step_rad: float = math.radians(1.5),
    coarse_factor: int = 16,
) -> MatchResult:
    """The pose of ``points_local`` (Nx2, the other robot's base frame) in the map of ``reference_xy`` (its
    occupied points), searched over the whole map and every heading."""
    if len(reference_xy) == 0 or len(points_local) == 0:
        return MatchResult(Pose2D.identity(), 0.0, np.eye(3) * 1e2, 0)
    lo, hi = reference_xy.min(axis=0), reference_xy.max(axis=0)
    cx, cy = (float(v) for v in (lo + hi) / 2)
    half = float(np.max(hi - lo)) / 2 + 0.5
    ref_field = likelihood_field(reference_xy, (cx, cy), half + 1.0, resolution_m, sigma_m)
    return match(
        ref_field,
        points_local,
        Pose2D(cx, cy, 0.0),
        half,
        math.pi,
        theta_step_rad=theta_step_rad,
        coarse_factor=coarse_factor,
        candidates=32,
    )


def warp_grid(grid: OccupancyGrid, a_T_b: Pose2D) -> OccupancyGrid:
    """``grid`` (in frame B) resampled into frame A, where ``a_T_b`` is B's frame in A's: a grid on A's cell
    lattice (origin a multiple of the resolution) covering the transformed extent."""
    r = grid.resolution_m
    h, w = grid.data.shape
    corners = np.array([[0, 0], [w, 0], [0, h], [w, h]], dtype=np.float64) * r + [grid.origin_x_m, grid.origin_y_m]
    moved = a_T_b.transform_points(corners)
    i0, j0 = (math.floor(v / r + 1e-6) for v in moved.min(axis=0))  # a corner on a cell boundary stays on it
    i1, j1 = (math.ceil(v / r - 1e-6) for v in moved.max(axis=0))
    # destination cell centre -> frame B -> source cell (affine); codes 0 unknown, 1 free, 2 occupied
    b_T_a = a_T_b.inverse()
    c, s = math.cos(b_T_a.theta), math.sin(b_T_a.theta)
    ox, oy = (i0 + 0.5) * r, (j0 + 0.5) * r  # destination cell (0, 0)'s centre in A
    # source pixel coordinates (column u, row v) of destination pixel (x, y): u = (B.x - origin) / r - 0.5
    m = np.array(
        [
            [c, -s, (c * ox - s * oy + b_T_a.x - grid.origin_x_m) / r - 0.5],
            [s, c, (s * ox + c * oy + b_T_a.y - grid.origin_y_m) / r - 0.5],
        ]
    )
    codes = np.zeros(grid.data.shape, dtype=np.uint8)
    codes[grid.data == FREE] = 1
    codes[grid.data == OCCUPIED] = 2
    out = cv2.warpAffine(
        codes,
        m,
        (max(1, i1 - i0), max(1, j1 - j0)),
        flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )
    data = np.full(out.shape, UNKNOWN, dtype=np.int8)
    data[out == 1] = FREE
    data[out == 2] = OCCUPIED
    return OccupancyGrid(data, r, i0 * r, j0 * r)


def map_conflict(a: OccupancyGrid, b: OccupancyGrid) -> tuple[float, int]:
    """How much two maps of one frame disagree: of the occupied cells in the part both know, the share where the
    other map says free, and how many occupied cells that part holds. A wrong alignment puts walls in the other
    robot's free space; a right one only where the maps' edges blur."""
    r = a.resolution_m
    ai, aj = round(a.origin_x_m / r), round(a.origin_y_m / r)
    bi, bj = round(b.origin_x_m / r), round(b.origin_y_m / r)
    i0, j0 = max(ai, bi), max(aj, bj)
    i1, j1 = min(ai + a.width, bi + b.width), min(aj + a.height, bj + b.height)
    if i1 <= i0 or j1 <= j0:
        return 0.0, 0
    da = a.data[j0 - aj : j1 - aj, i0 - ai : i1 - ai]
    db = b.data[j0 - bj : j1 - bj, i0 - bi : i1 - bi]
    known = (da != UNKNOWN) & (db != UNKNOWN)
    occupied = known & ((da == OCCUPIED) | (db == OCCUPIED))
    # a wall cell blurs by a cell: compare each map's occupied cells with the other's free cells one cell in
    kernel = np.ones((3, 3), np.uint8)
    free_a = cv2.erode((da == FREE).astype(np.uint8), kernel) > 0
    free_b = cv2.erode((db == FREE).astype(np.uint8), kernel) > 0
    clash = known & (((da == OCCUPIED) & free_b) | ((db == OCCUPIED) & free_a))
    n = int(occupied.sum())
    return (float(clash.sum()) / n if n else 0.0), n


@dataclass
class FrameVotes:
    """Measurements of one teammate's map frame in this robot's, and the one accepted (None until then)."""

    agree_m: float = 0.3
    agree_rad: float = math.radians(4.0)
    min_votes: int = 3
    spread_m: float = 1.5
    dominance: float = 2.0
    votes: list[tuple[Pose2D, tuple[float, float], float]] = field(default_factory=list)  # a_T_b, where, score
    accepted: Pose2D | None = None

    def add(self, a_T_b: Pose2D, where_b: tuple[float, float], score: float) -> Pose2D | None:
        """One measurement (``where_b``: the teammate's pose it came from, its own frame); the accepted transform
        after it (None while no cluster passes)."""
        self.votes.append((a_T_b, where_b, score))
        clusters = self._clusters()
        if not clusters:
            return self.accepted
        sizes = [len(c) for c in clusters]
        best = int(np.argmax(sizes))
        rival = max((n for k, n in enumerate(sizes) if k != best), default=0)
        members = clusters[best]
        places = [self.votes[i][1] for i in members]
        spread = max(math.hypot(a[0] - b[0], a[1] - b[1]) for a in places for b in places)
        if len(members) >= self.min_votes and spread >= self.spread_m and len(members) >= self.dominance * rival:
            self.accepted = _robust_mean([self.votes[i][0] for i in members], self.agree_m, self.agree_rad)
        return self.accepted

    def refute(self, a_T_b: Pose2D) -> None:
        """Drop the votes that agree with ``a_T_b`` (a frame the maps contradict) and its acceptance."""
        self.votes = [
            v
            for v in self.votes
            if v[0].distance_to(a_T_b) >= self.agree_m
            or abs(math.remainder(v[0].theta - a_T_b.theta, 2 * math.pi)) >= self.agree_rad
        ]
        self.accepted = None

    def _clusters(self) -> list[list[int]]:
        """Groups of measurements that agree with the group's first (greedy, in order of score)."""
        order = sorted(range(len(self.votes)), key=lambda i: -self.votes[i][2])
        out: list[list[int]] = []
        for i in order:
            p = self.votes[i][0]
            for c in out:
                q = self.votes[c[0]][0]
                if (
                    p.distance_to(q) < self.agree_m
                    and abs(math.remainder(p.theta - q.theta, 2 * math.pi)) < self.agree_rad
                ):
                    c.append(i)
                    break
            else:
                out.append([i])
        return out


def _robust_mean(poses: list[Pose2D], sd_m: float, sd_rad: float) -> Pose2D:
    """The Pose2 that the measurements agree on: one variable, a Huber-weighted prior factor per measurement."""
    graph = gtsam.NonlinearFactorGraph()
    noise = gtsam.noiseModel.Robust.Create(
        gtsam.noiseModel.mEstimator.Huber.Create(1.345), gtsam.noiseModel.Diagonal.Sigmas([sd_m, sd_m, sd_rad])
    )
    for p in poses:
        graph.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(p.x, p.y, p.theta), noise))
    init = gtsam.Values()
    init.insert(0, gtsam.Pose2(poses[0].x, poses[0].y, poses[0].theta))
    out = gtsam.LevenbergMarquardtOptimizer(graph, init).optimize().atPose2(0)
    return Pose2D(float(out.x()), float(out.y()), float(out.theta()))

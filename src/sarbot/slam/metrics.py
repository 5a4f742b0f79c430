"""Trajectory error metrics (Sturm et al. 2012, TUM RGB-D benchmark; Kuemmerle et al. 2009 for relative errors).

- ATE: Euclidean distance between estimated and reference positions, after the rigid-body alignment that
  minimises it (Umeyama 1991 without scale), or in the shared start frame when ``align=False``.
- RPE over consecutive pairs: the error of the relative motion, (ref_i^-1 ref_j)^-1 (est_i^-1 est_j).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sarbot.core.grid import OCCUPIED, OccupancyGrid
from sarbot.core.transforms import Pose2D


@dataclass(frozen=True, slots=True)
class ErrorStats:
    mean: float
    std: float
    rmse: float
    max: float

    def as_dict(self, digits: int = 5) -> dict[str, float]:
        return {k: round(getattr(self, k), digits) for k in ("mean", "std", "rmse", "max")}


def _stats(e: np.ndarray) -> ErrorStats:
    if e.size == 0:
        return ErrorStats(math.nan, math.nan, math.nan, math.nan)
    return ErrorStats(float(e.mean()), float(e.std()), float(np.sqrt(np.mean(e**2))), float(e.max()))


def align_rigid(est_xy: np.ndarray, ref_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R (2x2) and translation t minimising sum |R est + t - ref|^2 (Kabsch/Umeyama, no scale)."""
    me, mr = est_xy.mean(axis=0), ref_xy.mean(axis=0)
    H = (est_xy - me).T @ (ref_xy - mr)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return R, mr - R @ me


def position_errors(est: Sequence[Pose2D], ref: Sequence[Pose2D], align: bool = True) -> np.ndarray:
    """Each pose's position error (m) after the rigid alignment (or in the shared start frame)."""
    e = np.array([(p.x, p.y) for p in est], dtype=np.float64).reshape(-1, 2)
    r = np.array([(p.x, p.y) for p in ref], dtype=np.float64).reshape(-1, 2)
    if align and len(e) >= 2:
        R, t = align_rigid(e, r)
        e = e @ R.T + t
    return np.hypot(*(e - r).T) if len(e) else np.zeros(0)


def ate(est: Sequence[Pose2D], ref: Sequence[Pose2D], align: bool = True) -> ErrorStats:
    return _stats(position_errors(est, ref, align))


def stats(values: np.ndarray) -> ErrorStats:
    """Mean, SD, RMS and maximum of a set of errors (NaN when empty)."""
    return _stats(np.asarray(values, dtype=np.float64))


def map_consistency(
    grid: OccupancyGrid,
    sensors: Sequence[Pose2D],
    angles_rad: Sequence[np.ndarray],
    ranges_m: Sequence[np.ndarray],
    max_range_m: float,
) -> float:
    """Fraction of the scans' end points (returns within ``max_range_m``) that fall on an occupied cell of
    ``grid`` or one of its 8 neighbours: near 1 when every scan agrees with the map its poses build, lower where
    poses put the same wall in two places. Needs no reference trajectory."""
    occ = grid.data == OCCUPIED
    # one cell of slack: a wall's end point lands on either side of the cell boundary
    grown = occ.copy()
    grown[1:, :] |= occ[:-1, :]
    grown[:-1, :] |= occ[1:, :]
    g2 = grown.copy()
    g2[:, 1:] |= grown[:, :-1]
    g2[:, :-1] |= grown[:, 1:]
    hits = total = 0
    for pose, a, r in zip(sensors, angles_rad, ranges_m, strict=True):
        ok = np.isfinite(r) & (r > 0) & (r <= max_range_m)
        if not ok.any():
            continue
        pts = pose.transform_points(np.stack([r[ok] * np.cos(a[ok]), r[ok] * np.sin(a[ok])], axis=1))
        i, j = grid.world_to_cell(pts[:, 0], pts[:, 1])
        inside = grid.in_bounds(i, j)
        total += len(pts)
        hits += int(np.count_nonzero(g2[j[inside], i[inside]]))
    return hits / total if total else math.nan


def rpe(est: Sequence[Pose2D], ref: Sequence[Pose2D]) -> tuple[ErrorStats, ErrorStats]:
    """(translation m, rotation deg) errors over consecutive pairs."""
    te, re = [], []
    for k in range(len(est) - 1):
        d = ref[k].between(ref[k + 1]).inverse().compose(est[k].between(est[k + 1]))
        te.append(math.hypot(d.x, d.y))
        re.append(abs(math.degrees(d.theta)))
    return _stats(np.array(te)), _stats(np.array(re))

"""Pairing a log's scans with poses from elsewhere: raw odometry files, reference trajectories, relation files.

A log's scans are paired with another source's scans by their stamps where both clocks are usable (the same
clock, stamps that advance), and otherwise by their ranges: two recordings of one scan have the same ranges up to
print rounding, so nearly every beam (80 % of them) agrees within centimetres, while another pose disagrees on the
beams that see the walls ahead and behind (a wall along the path alone keeps its ranges as the robot moves).
Relations (Kuemmerle et al. 2009, "On measuring the accuracy of SLAM algorithms") are relative poses
between two scans named by their stamps.
"""

from __future__ import annotations

import gzip
import json
import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from sarbot.core.transforms import Pose2D
from sarbot.slam.carmen import CarmenFormatError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

RANGE_MATCH_M = 0.03  # 80th percentile of |range difference| below which two scans are one recording
STAMP_MATCH_S = 1e-3


@dataclass(frozen=True, slots=True)
class PosedScans:
    """Scans of another file: absolute stamps (s), poses and ranges (NaN where the beam had no reading)."""

    stamps_s: FloatArray
    poses: list[Pose2D]
    ranges_m: list[FloatArray]


@dataclass(frozen=True, slots=True)
class Pairing:
    """``index[k]``: the other source's scan for scan ``k`` of the log (-1: none); ``method``: stamp or ranges."""

    index: IntArray
    method: str

    @property
    def matched(self) -> int:
        return int(np.count_nonzero(self.index >= 0))


@dataclass(frozen=True, slots=True)
class Relation:
    """The relative pose from the scan at ``stamp_a_s`` to the one at ``stamp_b_s``."""

    stamp_a_s: float
    stamp_b_s: float
    delta: Pose2D


def _read_text(path: Path) -> str:
    try:
        raw = path.read_bytes()
        if raw[:2] == b"\x1f\x8b":
            raw = gzip.decompress(raw)
        return raw.decode("utf-8")
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise CarmenFormatError(f"{path}: cannot read: {exc}") from None


def read_odometry_json(path: str | os.PathLike[str]) -> PosedScans:
    """Raw odometry per scan as JSON ``{"map": {"<stamp>": {"x", "y", "theta", "range": [...]}}}`` (the Intel
    log's preprocessed GMapping odometry), plain or gzip, in stamp order."""
    p = Path(path)
    try:
        doc = json.loads(_read_text(p))
        entries = doc["map"]
        rows = []
        for key, e in entries.items():
            stamp, x, y, th = float(key), float(e["x"]), float(e["y"]), float(e["theta"])
            ranges = np.asarray(e["range"], dtype=np.float64)
            if not all(math.isfinite(v) for v in (stamp, x, y, th)) or ranges.ndim != 1:
                raise ValueError(f"entry {key!r}: not finite numbers")
            rows.append((stamp, Pose2D(x, y, th), ranges))
    except json.JSONDecodeError as exc:
        raise CarmenFormatError(f"{p}: not JSON: {exc}") from None
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise CarmenFormatError(
            f"{p}: not an odometry file ({{'map': {{stamp: {{x, y, theta, range}}}}}}): {exc}"
        ) from None
    if not rows:
        raise CarmenFormatError(f"{p}: no odometry entries")
    rows.sort(key=lambda r: r[0])
    return PosedScans(np.array([r[0] for r in rows]), [r[1] for r in rows], [r[2] for r in rows])


def stamps_usable(stamps_s: FloatArray) -> bool:
    """Stamps that can pair scans: (almost) all distinct and advancing. Logs that printed epoch stamps with six
    significant digits (1.13486e+09) give one value for every scan."""
    if stamps_s.size < 2:
        return False
    steps = np.diff(stamps_s)
    return bool(np.mean(steps > 0) >= 0.99 and np.unique(stamps_s).size >= 0.99 * stamps_s.size)


def pair_by_stamps(stamps_s: FloatArray, other_s: FloatArray, tol_s: float = STAMP_MATCH_S) -> IntArray:
    """For each stamp, the index of the other source's stamp within ``tol_s`` (-1: none)."""
    order = np.argsort(other_s, kind="stable")
    sorted_other = other_s[order]
    pos = np.clip(np.searchsorted(sorted_other, stamps_s), 1, max(len(sorted_other) - 1, 1))
    out = np.full(stamps_s.size, -1, dtype=np.int64)
    if sorted_other.size == 0:
        return out
    for k, (t, j) in enumerate(zip(stamps_s, pos, strict=True)):
        cands = [i for i in (j - 1, j) if 0 <= i < sorted_other.size]
        best = min(cands, key=lambda i: abs(sorted_other[i] - t))
        if abs(sorted_other[best] - t) <= tol_s:
            out[k] = order[best]
    return out


def _range_matrix(ranges: Sequence[FloatArray], n: int) -> FloatArray:
    m = np.full((len(ranges), n), np.nan)
    for k, r in enumerate(ranges):
        if r.size == n:
            m[k] = np.where(np.isfinite(r), r, np.nan)
    return m


def pair_by_ranges(ranges: Sequence[FloatArray], other: Sequence[FloatArray], tol_m: float = RANGE_MATCH_M) -> IntArray:
    """For each scan, the other source's scan of the same beam count whose ranges differ least (80th percentile of
    the absolute differences over the beams both have, at most ``tol_m``; -1: none), in order: each scan's partner
    comes after the previous scan's (a robot standing still records the same scan many times). Beams past a
    sensor's maximum differ between recordings (one prints the maximum, one no reading), so only beams finite in
    both count."""
    out = np.full(len(ranges), -1, dtype=np.int64)
    if not ranges or not other:
        return out
    if len(other) < len(ranges):  # search from the smaller side (a keyframe file against its full log)
        back = pair_by_ranges(other, ranges, tol_m)
        for j, k in enumerate(back):
            if k >= 0:
                out[k] = j
        return out
    n = max(r.size for r in ranges)
    a, b = _range_matrix(ranges, n), _range_matrix(other, n)
    ok_b = np.isfinite(b)
    b_filled = np.where(ok_b, b, 0.0)
    lo = 0  # both recordings keep the scans' order: each scan pairs after the previous one's partner
    for k in range(len(a)):
        ok = np.isfinite(a[k]) & ok_b[lo:]
        diff = np.where(ok, np.abs(b_filled[lo:] - np.where(np.isfinite(a[k]), a[k], 0.0)), np.nan)
        counts = ok.sum(axis=1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # rows without a common beam: NaN, not a warning
            med = np.nanpercentile(np.where(counts[:, None] >= n // 4, diff, np.nan), 80, axis=1)
        if med.size == 0 or np.all(np.isnan(med)):
            continue
        j = int(np.nanargmin(med))
        if med[j] <= tol_m:
            out[k] = lo + j
            lo += j + 1
    return out


def pair_scans(
    stamps_s: FloatArray, ranges: Sequence[FloatArray], other_stamps_s: FloatArray, other_ranges: Sequence[FloatArray]
) -> Pairing:
    """Pair by stamps where both clocks are usable and most stamps pair; by ranges otherwise."""
    if stamps_usable(stamps_s) and stamps_usable(other_stamps_s):
        idx = pair_by_stamps(stamps_s, other_stamps_s)
        if np.count_nonzero(idx >= 0) >= 0.5 * min(len(stamps_s), len(other_stamps_s)):
            return Pairing(idx, "stamp")
    return Pairing(pair_by_ranges(ranges, other_ranges), "ranges")


def read_relations(path: str | os.PathLike[str]) -> list[Relation]:
    """A relations file: lines ``t1 t2 x y z roll pitch yaw`` (the relative pose from the scan at t1 to the
    scan at t2, in t1's frame); a malformed line is an error naming its line."""
    p = Path(path)
    out = []
    for number, line in enumerate(_read_text(p).splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        parts = line.split()
        try:
            if len(parts) != 8:
                raise ValueError(f"{len(parts)} fields, expected 8 (t1 t2 x y z roll pitch yaw)")
            v = [float(s) for s in parts]
            if not all(math.isfinite(x) for x in v):
                raise ValueError("a value that is not a finite number")
        except ValueError as exc:
            raise CarmenFormatError(f"{p}:{number}: {exc}") from None
        out.append(Relation(v[0], v[1], Pose2D(v[2], v[3], v[7])))
    if not out:
        raise CarmenFormatError(f"{p}: no relations")
    return out


def relation_errors(
    relations: Sequence[Relation], stamps_s: FloatArray, poses: Sequence[Pose2D | None]
) -> tuple[FloatArray, FloatArray]:
    """Translation (m) and rotation (rad, absolute) errors of the estimate over the relations whose two ends
    are scans of ``stamps_s`` with a pose: |(ref_ab)^-1 (est_a^-1 est_b)| (Kuemmerle et al. 2009, eq. 2)."""
    idx_a = pair_by_stamps(np.array([r.stamp_a_s for r in relations]), stamps_s)
    idx_b = pair_by_stamps(np.array([r.stamp_b_s for r in relations]), stamps_s)
    te, re = [], []
    for rel, a, b in zip(relations, idx_a, idx_b, strict=True):
        pa = poses[a] if a >= 0 else None
        pb = poses[b] if b >= 0 else None
        if pa is None or pb is None:
            continue
        e = rel.delta.inverse().compose(pa.between(pb))
        te.append(math.hypot(e.x, e.y))
        re.append(abs(math.remainder(e.theta, 2 * math.pi)))
    return np.array(te), np.array(re)

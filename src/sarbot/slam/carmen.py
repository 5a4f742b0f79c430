"""Carmen laser logs (``FLASER`` / ``ODOM`` lines, plain or gzip) and synthetic odometry for logs without it.

FLASER: ``FLASER n r_1 .. r_n x y theta odom_x odom_y odom_theta ipc_timestamp host logger_timestamp``; beams
are spread evenly over 180 degrees from -90 degrees (Carmen's front-laser convention): an increment of
pi / (n - n mod 2), so 180 and 181 beams give 1 degree, 360 and 361 give 0.5 degree. Readings at the logger's
maximum (no return) become +inf. The logs in ``../shared/data/carmen`` carry corrected poses only (no raw
odometry), so :func:`synthesize_odometry` adds seeded noise to the reference pose increments (DESIGN.md section 4).
"""

from __future__ import annotations

import gzip
import itertools
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from sarbot.core.messages import LaserScan
from sarbot.core.transforms import Pose2D

FloatArray = npt.NDArray[np.float64]


class CarmenFormatError(ValueError):
    """The file is not a readable Carmen log; the message names it."""


@dataclass
class CarmenLog:
    path: Path
    scans: list[LaserScan] = field(default_factory=list)
    poses: list[Pose2D] = field(default_factory=list)  # reference (corrected) laser pose per scan
    malformed_lines: int = 0
    max_range_m: float = 0.0
    stamp_glitches: int = 0  # scans whose stamp lies before the previous scan's
    start_stamp_s: float = 0.0  # the first scan's stamp as written (scans' stamps count from it)

    @property
    def stamps_s(self) -> FloatArray:
        """Each scan's stamp as written in the file (s)."""
        return np.array([s.stamp_s + self.start_stamp_s for s in self.scans])


def _open_text(path: Path) -> list[str]:
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise CarmenFormatError(f"{path}: cannot read: {exc}") from None
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError) as exc:
            raise CarmenFormatError(f"{path}: broken gzip data: {exc}") from None
    try:
        return raw.decode("ascii", errors="strict").splitlines()
    except UnicodeDecodeError:
        raise CarmenFormatError(f"{path}: not a Carmen log (binary data)") from None


MAX_STEP_M = 50.0  # between consecutive scans' reference poses: a robot does not jump farther
MAX_GAP_S = 24 * 3600.0  # between consecutive scans' stamps


def read_carmen(path: str | os.PathLike[str], require_stamps: bool = True) -> CarmenLog:
    """Parse FLASER lines; malformed ones (fewer than 2 beams, too few fields, a value that is not a finite
    number) are skipped and counted. No FLASER line at all is an error, and so are stamps that go back or leap by
    more than a day, a log whose stamps never advance, and a reference pose that jumps more than 50 m between
    two scans: each names its line. Small steps back in time are counted (``stamp_glitches``) and kept.
    ``require_stamps=False`` reads a reference trajectory whose stamps are unusable (paired by ranges instead)."""
    p = Path(path)
    log = CarmenLog(p)
    raw_scans: list[tuple[float, FloatArray]] = []
    last: tuple[int, float, Pose2D] | None = None
    for number, line in enumerate(_open_text(p), 1):
        if not line.startswith("FLASER"):
            continue
        parts = line.split()
        try:
            n = int(parts[1])
            if n < 2 or len(parts) < 2 + n + 6 + 1:
                raise ValueError("short line")
            ranges = np.array([float(v) for v in parts[2 : 2 + n]])
            x, y, th = (float(v) for v in parts[2 + n : 5 + n])
            stamp = float(parts[8 + n])
            if not (np.all(np.isfinite(ranges)) and math.isfinite(x + y + th + stamp)):
                raise ValueError("non-finite value")
        except (ValueError, IndexError):
            log.malformed_lines += 1
            continue
        pose = Pose2D(x, y, th)
        if last is not None:
            prev_line, prev_stamp, prev_pose = last
            if require_stamps and abs(stamp - prev_stamp) > MAX_GAP_S:
                raise CarmenFormatError(
                    f"{p}:{number}: timestamp {stamp:.6f} after {prev_stamp:.6f} (line {prev_line}): "
                    "stamps may not leap by more than a day"
                )
            if stamp < prev_stamp:
                log.stamp_glitches += 1  # real logs have a few (Intel: one, 0.11 s back): counted, kept
            step = math.hypot(x - prev_pose.x, y - prev_pose.y)
            if step > MAX_STEP_M:
                raise CarmenFormatError(
                    f"{p}:{number}: the pose jumps {step:.0f} m from line {prev_line}: not one robot's trajectory"
                )
        last = (number, stamp, pose)
        raw_scans.append((stamp, ranges))
        log.poses.append(pose)
    if not raw_scans:
        raise CarmenFormatError(f"{p}: not a Carmen log (no FLASER lines)")
    if (
        require_stamps
        and len(raw_scans) > 1
        and raw_scans[-1][0] == raw_scans[0][0]
        and all(t == raw_scans[0][0] for t, _ in raw_scans)
    ):
        raise CarmenFormatError(f"{p}: every scan has the same timestamp ({raw_scans[0][0]:g}): not a recorded log")
    log.max_range_m = max(float(r.max()) for _, r in raw_scans)
    t0 = log.start_stamp_s = raw_scans[0][0]
    for stamp, ranges in raw_scans:
        n = ranges.size
        r = np.where(ranges >= log.max_range_m - 1e-3, np.inf, ranges)
        r = np.where(r <= 0.0, np.nan, r)
        log.scans.append(LaserScan(stamp - t0, -math.pi / 2, math.pi / (n - n % 2), 0.0, log.max_range_m, r, "laser"))
    return log


@dataclass(frozen=True, slots=True)
class OdometryNoise:
    """Noise on each increment between consecutive reference poses (in the earlier pose's frame):
    x and y get SD ``trans_frac`` x distance; heading gets SD ``rot_frac`` x |rotation| + ``rot_per_m`` x distance."""

    trans_frac: float = 0.05
    rot_frac: float = 0.05
    rot_per_m: float = 0.01  # rad per metre


def synthesize_odometry(poses: list[Pose2D], noise: OdometryNoise, rng: np.random.Generator) -> list[Pose2D]:
    """Noisy dead-reckoning from reference poses: each increment is perturbed and integrated, starting at the
    first reference pose (so odometry drifts, as a real robot's does)."""
    if not poses:
        return []
    out = [poses[0]]
    for a, b in itertools.pairwise(poses):
        d = a.between(b)
        dist = math.hypot(d.x, d.y)
        sxy = noise.trans_frac * dist
        sth = noise.rot_frac * abs(d.theta) + noise.rot_per_m * dist
        e = rng.normal(0.0, 1.0, 3)
        out.append(out[-1].compose(Pose2D(d.x + sxy * e[0], d.y + sxy * e[1], d.theta + sth * e[2])))
    return out

"""Trajectories in TUM format (``timestamp tx ty tz qx qy qz qw`` per line), as read by evo and other tools."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from sarbot.core.atomic import atomic_write_text
from sarbot.core.transforms import Pose2D, yaw_from_quat


def write_tum(path: str | os.PathLike[str], stamps_s: Sequence[float], poses: Sequence[Pose2D]) -> Path:
    if len(stamps_s) != len(poses):
        raise ValueError("stamps and poses differ in length")
    lines = [
        f"{t:.6f} {p.x:.6f} {p.y:.6f} 0.000000 0.000000 0.000000 {math.sin(p.theta / 2):.9f} "
        f"{math.cos(p.theta / 2):.9f}"
        for t, p in zip(stamps_s, poses, strict=True)
    ]
    return atomic_write_text(path, "\n".join(lines) + ("\n" if lines else ""))


def read_tum(path: str | os.PathLike[str]) -> tuple[npt.NDArray[np.float64], list[Pose2D]]:
    stamps, poses = [], []
    for k, line in enumerate(Path(path).read_text().splitlines()):
        if not line.strip() or line.startswith("#"):
            continue
        parts = line.split()
        if len(parts) != 8:
            raise ValueError(f"{path}:{k + 1}: expected 8 numbers, got {len(parts)}")
        t, x, y, _z, qx, qy, qz, qw = (float(v) for v in parts)
        stamps.append(t)
        poses.append(Pose2D(x, y, yaw_from_quat((qw, qx, qy, qz))))
    return np.asarray(stamps), poses


def path_length_m(poses: Sequence[Pose2D]) -> float:
    if len(poses) < 2:
        return 0.0
    xy = np.array([(p.x, p.y) for p in poses])
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))

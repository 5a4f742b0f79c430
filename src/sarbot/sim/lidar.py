"""LiDAR by ray casting (MuJoCo ``mj_multiRay``) plus the LDS-01 measurement model.

The ray kernel returns exact distances; :func:`measure` adds Gaussian range noise from the caller's generator and
applies the REP 117 conventions: +inf past ``range_max_m`` (or no hit), -inf closer than ``range_min_m``.
"""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

from sarbot.sim.mjcf import LIDAR_GROUPS

FloatArray = npt.NDArray[np.float64]


def beam_directions(n_beams: int) -> FloatArray:
    """Unit directions (n x 3) in the sensor frame for angles 0, 2 pi / n, ... (CCW from +x)."""
    a = np.arange(n_beams, dtype=np.float64) * (2.0 * np.pi / n_beams)
    return np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)


def cast(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    origin: FloatArray,
    rotation: FloatArray,
    directions: FloatArray,
    cutoff_m: float,
) -> FloatArray:
    """Exact first-hit distances (m) of rays from ``origin`` along ``rotation @ directions`` against the LiDAR's
    geom groups; +inf where nothing is hit within ``cutoff_m``."""
    world_dirs = np.ascontiguousarray(directions @ rotation.T).reshape(-1)
    n = directions.shape[0]
    geomid = np.zeros(n, dtype=np.int32)
    dist = np.zeros(n, dtype=np.float64)
    mujoco.mj_multiRay(
        model,
        data,
        np.ascontiguousarray(origin, dtype=np.float64),
        world_dirs,
        LIDAR_GROUPS,
        1,
        -1,
        geomid,
        dist,
        None,
        n,
        float(cutoff_m),
    )
    dist[geomid < 0] = np.inf
    return dist


def measure(
    true_ranges_m: FloatArray,
    range_min_m: float,
    range_max_m: float,
    noise_sd_m: float,
    rng: np.random.Generator,
) -> FloatArray:
    """The sensor's reading of exact ranges: Gaussian noise, then REP 117 out-of-range values."""
    noisy = (
        true_ranges_m + rng.normal(0.0, noise_sd_m, size=true_ranges_m.shape)
        if noise_sd_m > 0
        else true_ranges_m.copy()
    )
    out = np.where(true_ranges_m > range_max_m, np.inf, noisy)
    out = np.where(true_ranges_m < range_min_m, -np.inf, out)
    return np.asarray(out, dtype=np.float64)

"""LiDAR by ray casting (MuJoCo ``mj_multiRay``) plus the LDS-01 measurement model.

The ray kernel returns exact distances; :func:`measure` adds Gaussian range noise from the caller's generator and
applies the REP 117 conventions: +inf past ``range_max_m`` (or no hit), -inf closer than ``range_min_m``.
:func:`inject_faults` degrades a reading on purpose (``sim.faults``): beams with no valid reading (NaN, as REP 117
marks an erroneous one: a dark or glossy surface, a dirty window) and spurious short returns (dust, smoke,
spray: a hit somewhere between the sensor and the true surface).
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
    groups: npt.NDArray[np.uint8] = LIDAR_GROUPS,
    exclude_body: int = -1,
) -> FloatArray:
    """Exact first-hit distances (m) of rays from ``origin`` along ``rotation @ directions`` against the geom
    ``groups`` (the LiDAR's), the geoms of body ``exclude_body`` left out; +inf where nothing is hit within
    ``cutoff_m``."""
    world_dirs = np.ascontiguousarray(directions @ rotation.T).reshape(-1)
    n = directions.shape[0]
    geomid = np.zeros(n, dtype=np.int32)
    dist = np.zeros(n, dtype=np.float64)
    mujoco.mj_multiRay(
        model,
        data,
        np.ascontiguousarray(origin, dtype=np.float64),
        world_dirs,
        groups,
        1,
        exclude_body,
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


def inject_faults(
    ranges_m: FloatArray,
    range_min_m: float,
    range_max_m: float,
    dropout_frac: float,
    spurious_frac: float,
    rng: np.random.Generator,
) -> FloatArray:
    """A reading with faults: each beam independently invalid (NaN) with probability ``dropout_frac``, else a
    spurious return uniform between ``range_min_m`` and its true range (capped at ``range_max_m``) with probability
    ``spurious_frac``. No draw is made for a fault whose probability is 0, so a reading without faults leaves the
    generator as it was."""
    out = np.array(ranges_m, dtype=np.float64)
    n = out.shape[0]
    if spurious_frac > 0:
        spurious = rng.random(n) < spurious_frac
        far = np.where(np.isfinite(out) & (out > range_min_m), np.minimum(out, range_max_m), range_max_m)
        short = range_min_m + rng.random(n) * (far - range_min_m)
        out = np.where(spurious, short, out)
    if dropout_frac > 0:
        out[rng.random(n) < dropout_frac] = np.nan
    return out

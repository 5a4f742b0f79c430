"""How much noisier the odometry is than its model: innovation-based adaptive noise estimation (Mehra 1970, "On
the identification of variances and adaptive Kalman filtering"), applied to the scan matcher's prior.

Each scan match fuses the odometry's prediction x0 (information Omega) with the scan (information H_s) into the
posterior x (information H = H_s + Omega). The scan alone would have given x_s = H_s^-1 (H x - Omega x0), so the
innovation nu = x_s - x0 = H_s^-1 H (x - x0) needs no second match. Where the scan fixes a direction well, nu
there is the odometry's error plus the scan's; its square, less the scan's variance, over the odometry model's
variance, estimates the factor by which the model understates the odometry. A running median over recent
matches (robust to a bad match), divided by the median of chi-square(1) (0.455), gives the factor, never below 1:
a model that is right or conservative is left alone, one that is too tight (a real robot's odometry, which a
wheel model fitted elsewhere understates) is widened until the scans can correct it.

The same innovation measures the odometry's distance scale (:class:`OdometryDistanceScale`): a real robot's
wheels over- or under-report distance by a few per cent, and where the scans leave the distance along a corridor
to the odometry, the map stretches or shrinks with it (Intel's wheels report about 4 % too far, and its map came
out 1 % too large).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

CHI2_1_MEDIAN = 0.4549


def scan_only_innovation(
    delta: FloatArray, information: FloatArray, prior_information: FloatArray
) -> tuple[FloatArray, FloatArray] | None:
    """What the scan alone says of the odometry's prediction: nu = H_s^-1 H (x - x0) with H_s = H - Omega, and
    H_s^-1 (the scan's covariance); None when the scan carries no information."""
    hs = information - prior_information
    w, v = np.linalg.eigh(0.5 * (hs + hs.T))
    if w[-1] <= 0:
        return None
    w = np.maximum(w, 1e-9 * w[-1])
    hs_inv = (v / w) @ v.T
    return np.asarray(hs_inv @ (information @ delta), dtype=np.float64), np.asarray(hs_inv, dtype=np.float64)


class OdometryDistanceScale:
    """The factor k by which the odometry's distances are off (a wheel radius, worn tyres): the odometry's distance
    d along a step's direction is k times the distance s the scan alone measured (its innovation, as above). The
    scan's distance is the clean regressor (a regression on the noisy odometry distance would be biased low by
    its noise, the errors-in-variables problem), so k = sum w d / s over sum w, each step weighted by
    s^2 / (the scan's variance along the step + the odometry model's), so that along a bare corridor, where the
    scans do not measure distance, a step counts for nothing. Prior k ~ N(1, prior_sd^2); turns (the sensor
    moves off the wheels' track), short steps and steps whose ratio is off by more than ``max_ratio_error`` (a bad
    match) are left out."""

    def __init__(
        self, prior_sd: float = 0.05, min_step_m: float = 0.1, max_turn_rad: float = 0.1, max_ratio_error: float = 0.2
    ) -> None:
        self._num = self._den = 1.0 / prior_sd**2
        self.min_step_m = min_step_m
        self.max_turn_rad = max_turn_rad
        self.max_ratio_error = max_ratio_error
        self.steps = 0

    @property
    def factor(self) -> float:
        """k: the odometry's distance over the true one; a step's distance divided by it is the true one."""
        return self._num / self._den

    def add(
        self, step_xy: FloatArray, scan_xy: FloatArray, scan_cov_xy: FloatArray, odometry_var: float, turn_rad: float
    ) -> None:
        """One matched step: the odometry's displacement and the scan-only one (x, y, the same frame), the scan's
        2x2 translation covariance, the odometry model's variance of a coordinate, and the odometry's turn."""
        s = float(np.hypot(scan_xy[0], scan_xy[1]))
        if s < self.min_step_m or abs(turn_rad) > self.max_turn_rad:
            return
        t = np.asarray(scan_xy, dtype=np.float64) / s
        var = float(t @ scan_cov_xy @ t) + odometry_var
        ratio = float(t @ step_xy) / s
        if not (math.isfinite(var) and var > 0 and math.isfinite(ratio)) or abs(ratio - 1.0) > self.max_ratio_error:
            return
        w = s * s / var  # the information of the ratio
        self._num += w * ratio
        self._den += w
        self.steps += 1


class OdometryNoiseScale:
    """Variance factors for the odometry model: translation (x, y) and heading."""

    def __init__(self, window: int = 25, max_factor: float = 400.0, min_samples: int = 5) -> None:
        self._xy: deque[float] = deque(maxlen=window)
        self._th: deque[float] = deque(maxlen=window)
        self.max_factor = max_factor
        self.min_samples = min_samples
        self.xy_factor = 1.0
        self.theta_factor = 1.0

    def add(
        self, delta: FloatArray, information: FloatArray, prior_information: FloatArray, model_cov: FloatArray
    ) -> None:
        """One match: ``delta`` = posterior - prior (x, y, theta), the posterior's ``information``, the prior's
        information used in the match, and the unscaled odometry model's covariance of the step."""
        innovation = scan_only_innovation(delta, information, prior_information)
        if innovation is None:
            return
        nu, hs_inv = innovation
        # heading: the scan fixes it wherever it matched at all
        var_scan_th = hs_inv[2, 2]
        self._th.append((nu[2] ** 2 - var_scan_th) / model_cov[2, 2])
        # translation: along the direction the scan fixes best (never along a bare corridor)
        cxy = hs_inv[:2, :2]
        wx, vx = np.linalg.eigh(0.5 * (cxy + cxy.T))
        u = vx[:, 0]
        along = float(u @ nu[:2])
        self._xy.append((along**2 - wx[0]) / float(u @ model_cov[:2, :2] @ u))
        self.theta_factor = self._factor(self._th)
        self.xy_factor = self._factor(self._xy)

    def _factor(self, values: deque[float]) -> float:
        if len(values) < self.min_samples:
            return 1.0
        f = float(np.median(np.asarray(values))) / CHI2_1_MEDIAN
        return min(self.max_factor, max(1.0, f)) if math.isfinite(f) else 1.0

    def scale(self, cov: FloatArray) -> FloatArray:
        """The model's covariance with the measured factors applied."""
        s = np.array([math.sqrt(self.xy_factor), math.sqrt(self.xy_factor), math.sqrt(self.theta_factor)])
        return np.asarray(cov * np.outer(s, s), dtype=np.float64)

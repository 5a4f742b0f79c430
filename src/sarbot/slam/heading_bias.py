"""Online estimate of the odometry's heading-rate bias: a gyro's residual bias after its start-up calibration.

Model (the usual random-constant gyro bias, e.g. Farrell, *Aided Navigation*, sec. 4.9): the odometry heading
drifts from the true heading at a constant rate b (rad/s), theta_odom(t) = theta(t) + b t + c. Keyframes whose
pose a scan match fixed (and the start, whose pose is given) measure theta(t) up to the match's noise, so their
residual r_k = theta_slam(t_k) - theta_odom(t_k) = -b t_k - c + noise lies on a straight line in time. The slope is
the posterior mean of a one-regressor Bayesian linear regression with a zero-mean Gaussian prior on b (the IMU's
calibrated-bias spec) and a flat prior on the intercept (Bishop, *PRML*, eqs. 3.53-3.54):

    b = -sum (t - tm)(r - rm) / (sum (t - tm)^2 + sigma_r^2 / sigma_b^2)

which stays near zero until the keyframes span enough time to tell a drift from the matches' noise. The SLAM
node subtracts b dt from each odometry heading increment, so that where the scans cannot be matched (open space,
too few returns) the pose coasts on an odometry whose heading no longer drifts. The posterior SD of b (eq. 3.54,
with the residuals' scatter about the line as sigma_r where that is larger) sets how far the node trusts the
odometry heading (``slam.gyro_bias_memory_s``: docs/slam.md).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def heading_bias_sd_radps(stamps_s: npt.ArrayLike, noise_sd_rad: float, prior_sd_radps: float) -> float:
    """Posterior SD of b for the same regression (PRML eq. 3.54): the prior's SD with < 2 points."""
    t = np.asarray(stamps_s, dtype=np.float64)
    if t.size < 2:
        return float(prior_sd_radps)
    dt = t - t.mean()
    return float(noise_sd_rad / np.sqrt(dt @ dt + (noise_sd_rad / prior_sd_radps) ** 2))


def heading_bias_radps(
    stamps_s: npt.ArrayLike, residuals_rad: npt.ArrayLike, noise_sd_rad: float, prior_sd_radps: float
) -> float:
    """Posterior mean of the heading-rate bias b (rad/s) from residuals r = theta_slam - theta_odom (unwrapped)
    at ``stamps_s``; ``noise_sd_rad``: SD of one residual; ``prior_sd_radps``: prior SD of b. Zero with < 2 points."""
    t = np.asarray(stamps_s, dtype=np.float64)
    r = np.asarray(residuals_rad, dtype=np.float64)
    if t.size < 2:
        return 0.0
    dt, dr = t - t.mean(), r - r.mean()
    return float(-(dt @ dr) / (dt @ dt + (noise_sd_rad / prior_sd_radps) ** 2))


class HeadingBiasEstimator:
    """Collects (stamp, odometry heading) of the keyframes and re-estimates b from their current SLAM headings."""

    def __init__(self, noise_sd_rad: float, prior_sd_radps: float) -> None:
        self.noise_sd_rad = noise_sd_rad
        self.prior_sd_radps = prior_sd_radps
        self.bias_radps = 0.0
        self.bias_sd_radps = prior_sd_radps  # posterior SD of the estimate
        self._stamps: list[float] = []
        self._odom_heading: list[float] = []  # unwrapped: the sum of the raw odometry heading increments
        self._anchored: list[int] = []  # keyframe indices whose heading a match (or the start) fixed

    def add(self, keyframe: int, stamp_s: float, odom_heading_rad: float, anchored: bool) -> None:
        """Record keyframe ``keyframe`` (indices come in order, one call each)."""
        assert keyframe == len(self._stamps)
        self._stamps.append(stamp_s)
        self._odom_heading.append(odom_heading_rad)
        if anchored:
            self._anchored.append(keyframe)

    def restart(self) -> None:
        """Forget the anchors so far (keeping the estimate, at the prior's SD): from now on headings are measured
        against another reference (the walls' axes, slam/manhattan.py), whose offset from the old one is unknown;
        one line through both would tilt by it."""
        self._anchored = []
        self.bias_sd_radps = self.prior_sd_radps

    def update(self, slam_heading_rad: FloatArray) -> float:
        """Re-estimate from every keyframe's current SLAM heading (wrapped; indexed like the keyframes)."""
        idx = np.asarray(self._anchored, dtype=np.int64)
        if idx.size < 2:
            return self.bias_radps
        theta = np.asarray(slam_heading_rad, dtype=np.float64)[idx]
        # the residual changes slowly from keyframe to keyframe: unwrap it as a sequence
        resid = np.unwrap(theta - np.asarray(self._odom_heading)[idx])
        stamps = np.asarray(self._stamps)[idx]
        self.bias_radps = heading_bias_radps(stamps, resid, self.noise_sd_rad, self.prior_sd_radps)
        # the SD trusts the line only as far as the residuals keep to it: their scatter about the fitted line, when
        # larger than the assumed noise (a mismatch, a drift that is not a constant rate), widens it
        fit = resid - resid.mean() + self.bias_radps * (stamps - stamps.mean())
        scatter = float(np.sqrt(fit @ fit / max(1, fit.size - 2)))
        self.bias_sd_radps = heading_bias_sd_radps(stamps, max(self.noise_sd_rad, scatter), self.prior_sd_radps)
        return self.bias_radps

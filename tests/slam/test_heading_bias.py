"""The heading-rate bias estimate: the ridge slope on synthetic residuals, and the SLAM node learning a gyro's
bias in a room and coasting on the corrected odometry where the scans have no returns."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.messages import Odometry
from sarbot.core.transforms import Pose2D, wrap_angle
from sarbot.slam.config import SlamConfig
from sarbot.slam.heading_bias import heading_bias_radps, heading_bias_sd_radps
from sarbot.slam.node import SlamNode

from .conftest import room, scan_at


@settings(max_examples=30, deadline=None)
@given(st.floats(-1e-3, 1e-3), st.floats(-3.0, 3.0), st.integers(0, 2**31 - 1))
def test_slope_of_noisy_residuals(bias: float, offset: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, 300.0, 200))
    r = -bias * t - offset + rng.normal(0.0, 0.002, t.size)
    # a weak prior (1 rad/s): the least-squares slope, whose SD here is 0.002 / (87 s * sqrt(200)) = 1.6e-6
    assert abs(heading_bias_radps(t, r, 0.002, 1.0) - bias) < 1e-5


def test_prior_keeps_a_short_span_near_zero() -> None:
    t = np.array([0.0, 1.0, 2.0])
    r = -1e-3 * t  # 1 mrad/s seen over 2 s: not told from the noise of 5 mrad residuals
    assert abs(heading_bias_radps(t, r, 0.005, 1e-4)) < 1e-5
    assert heading_bias_radps([1.0], [0.3], 0.005, 1e-4) == 0.0


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 300), st.floats(1.0, 600.0), st.floats(1e-4, 1e-1), st.floats(1e-6, 1e-2))
def test_bias_sd_shrinks_from_the_prior_with_the_span(n: int, span: float, noise: float, prior: float) -> None:
    t = np.linspace(0.0, span, n)
    sd = heading_bias_sd_radps(t, noise, prior)
    assert 0.0 < sd <= prior
    # the least-squares SD (no prior) bounds it from above as well
    assert sd <= noise / math.sqrt(float(np.sum((t - t.mean()) ** 2)))
    # twice the span, twice the keyframes: a smaller SD
    assert heading_bias_sd_radps(np.linspace(0.0, 2 * span, 2 * n), noise, prior) < sd
    assert heading_bias_sd_radps([3.0], noise, prior) == prior


def ellipse(k: int, n: int) -> Pose2D:
    """The k-th of n poses on a lap of an ellipse (2.6 m x 1.8 m half-axes) inside the test room, facing along it."""
    a = 2 * math.pi * k / n
    return Pose2D(2.6 * math.cos(a), 1.8 * math.sin(a), math.atan2(1.8 * math.cos(a), -2.6 * math.sin(a)))


def run(estimate: bool, bias_radps: float) -> tuple[SlamNode, float]:
    """Two laps in the room (5 Hz scans, 0.25 m/s), then 30 s straight with no returns: heading error at the end."""
    shapes = room()
    rng = np.random.default_rng(11)
    lap = 280
    path = [ellipse(k, lap) for k in range(2 * lap + 1)]
    last = path[-1]
    path += [last.compose(Pose2D(0.05 * k, 0.0, 0.0)) for k in range(1, 151)]
    slam = SlamNode(SlamConfig(heading_bias_estimation=estimate), start=path[0])
    odom = path[0]
    for t, p in enumerate(path):
        if t:
            d = path[t - 1].between(p)
            odom = odom.compose(Pose2D(d.x, d.y, d.theta + bias_radps * 0.2))  # the gyro turns b more per second
        scan = scan_at(p, shapes if t <= 2 * lap else [], rng, stamp=0.2 * t)
        slam.process(scan, Odometry(0.2 * t, odom, 0.0, 0.0))
    return slam, abs(wrap_angle(slam.pose.theta - path[-1].theta))


def test_node_learns_the_bias_and_coasts_on_corrected_odometry() -> None:
    bias = math.radians(0.03)  # deg/s: 3.3 degrees over the 112 s of the two laps
    learned, err_on = run(True, bias)
    assert abs(learned.heading_bias.bias_radps - bias) < 0.25 * bias
    plain, err_off = run(False, bias)
    assert plain.heading_bias.bias_radps == 0.0
    # 30 s of coasting: 0.9 degrees of drift without the estimate
    assert err_off > math.radians(0.6)
    assert err_on < 0.4 * err_off


def test_residuals_off_the_line_widen_the_estimates_sd() -> None:
    """A heading step (a mismatch) in the residuals leaves the line, and the SD then follows their scatter rather
    than the assumed noise: the gyro model trusts such an estimate less."""
    from sarbot.slam.heading_bias import HeadingBiasEstimator

    def estimator(step_rad: float) -> HeadingBiasEstimator:
        est = HeadingBiasEstimator(0.002, math.radians(0.01))
        t = np.linspace(0.0, 100.0, 120)
        slam_heading = np.where(t > 50.0, step_rad, 0.0)  # odometry heading 0 throughout
        for k, s in enumerate(t):
            est.add(k, float(s), 0.0, anchored=True)
        est.update(slam_heading)
        return est

    clean, stepped = estimator(0.0), estimator(0.02)
    assert clean.bias_sd_radps == pytest.approx(
        heading_bias_sd_radps(np.linspace(0.0, 100.0, 120), 0.002, math.radians(0.01))
    )
    assert stepped.bias_sd_radps > 2.0 * clean.bias_sd_radps


def test_a_restart_drops_the_anchors_of_the_old_reference() -> None:
    """Headings measured against a new reference from 40 s on, offset from the old one by 0.5 degrees: one line
    through both tilts by the step; after a restart at the step only the new ones count and the slope is right."""
    from sarbot.slam.heading_bias import HeadingBiasEstimator

    bias = math.radians(0.005)
    t = np.linspace(0.0, 120.0, 300)
    # residual theta_slam - theta_odom = -b t (+ the new reference's offset after 40 s)
    slam_heading = bias * t - bias * t + np.where(t >= 40.0, math.radians(0.5), 0.0)
    odom_heading = bias * t
    est = {}
    for restart in (False, True):
        e = HeadingBiasEstimator(1e-4, math.radians(0.01))
        for k, (s, h) in enumerate(zip(t, odom_heading, strict=True)):
            if restart and s >= 40.0 and t[k - 1] < 40.0:
                e.restart()
                assert e.bias_sd_radps == math.radians(0.01)
            e.add(k, float(s), float(h), anchored=True)
        e.update(slam_heading)
        est[restart] = e.bias_radps
    assert abs(est[True] - bias) < 0.02 * bias
    assert abs(est[False] - bias) > 0.5 * bias

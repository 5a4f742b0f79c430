import numpy as np
import pytest

from sarbot.slam.odometry_scale import OdometryDistanceScale, OdometryNoiseScale


def simulate(true_sd_factor: float, n: int = 200, seed: int = 1) -> OdometryNoiseScale:
    """Matches where the odometry's real error is ``true_sd_factor`` times its model's SD."""
    rng = np.random.default_rng(seed)
    model = np.diag([0.02**2, 0.02**2, 0.01**2])  # the model's step covariance
    scan_cov = np.diag([0.005**2, 0.02**2, 0.002**2])  # the scan fixes x and heading well, y less
    est = OdometryNoiseScale(window=n)
    for _ in range(n):
        odo_err = rng.normal(0, 1, 3) * np.sqrt(np.diag(model)) * true_sd_factor
        scan_err = rng.normal(0, 1, 3) * np.sqrt(np.diag(scan_cov))
        # fusion as the matcher does it, with the unscaled model as the prior
        omega, hs = np.linalg.inv(model), np.linalg.inv(scan_cov)
        info = omega + hs
        # prior at -odo_err from the truth (0), scan at scan_err: posterior minus prior
        x0 = -odo_err
        post = np.linalg.solve(info, omega @ x0 + hs @ scan_err)
        est.add(post - x0, info, omega, model)
    return est


@pytest.mark.parametrize("factor", [1.0, 3.0, 10.0])
def test_noise_factor_is_measured(factor: float) -> None:
    est = simulate(factor)
    assert est.theta_factor == pytest.approx(max(1.0, factor**2), rel=0.35)
    assert est.xy_factor == pytest.approx(max(1.0, factor**2), rel=0.35)


def test_a_conservative_model_is_left_alone() -> None:
    est = simulate(0.3)
    assert est.theta_factor == 1.0 and est.xy_factor == 1.0
    cov = np.diag([1.0, 1.0, 1.0])
    assert np.array_equal(est.scale(cov), cov)


def test_needs_a_few_matches_first() -> None:
    est = OdometryNoiseScale(min_samples=5)
    model = np.diag([1e-4, 1e-4, 1e-4])
    for _ in range(4):
        est.add(np.array([0.5, 0.5, 0.5]), np.eye(3) * 1e6 + np.linalg.inv(model), np.linalg.inv(model), model)
    assert est.theta_factor == 1.0


def _distance_scale(true_k: float, odo_sd_frac: float, n: int = 2000, seed: int = 2) -> OdometryDistanceScale:
    """Straight steps of 0.2-0.8 m in random directions; the odometry reports k times the distance plus noise of
    ``odo_sd_frac`` of it per axis; the scan measures the step within 5 mm, except on a third of the steps (a bare
    corridor along the step: 1 m SD along it, where its innovation says nothing)."""
    rng = np.random.default_rng(seed)
    est = OdometryDistanceScale()
    for k in range(n):
        d = rng.uniform(0.2, 0.8)
        a = rng.uniform(-np.pi, np.pi)
        true = d * np.array([np.cos(a), np.sin(a)])
        odo = true_k * true + rng.normal(0.0, odo_sd_frac * d, 2)
        along = np.outer(true, true) / d**2
        corridor = k % 3 == 0
        cov = (1.0**2 if corridor else 0.005**2) * along + 0.005**2 * (np.eye(2) - along)
        scan = true + (0.3 * rng.normal() * true / d if corridor else rng.normal(0.0, 0.005, 2))
        est.add(odo, scan, cov, (odo_sd_frac * d) ** 2, 0.0)
    return est


@pytest.mark.parametrize("true_k", [0.96, 1.0, 1.04])
def test_the_odometrys_distance_scale_is_measured_without_bias(true_k: float) -> None:
    """Within 0.5 % of the truth (the estimate's SD here is about 0.15 %), although the odometry is noisy (5 % per
    axis) and a third of the steps lie along a corridor the scan cannot measure."""
    est = _distance_scale(true_k, 0.05)
    assert est.factor == pytest.approx(true_k, abs=0.005)
    assert est.steps > 1300
    # without noise the corridor steps alone could bias it: they weigh nothing
    assert _distance_scale(true_k, 0.0).factor == pytest.approx(true_k, abs=0.001)


def test_turns_short_steps_and_bad_matches_do_not_count() -> None:
    est = OdometryDistanceScale()
    est.add(np.array([0.5, 0.0]), np.array([0.5, 0.0]), np.eye(2) * 1e-4, 1e-4, 0.3)  # a turn
    est.add(np.array([0.05, 0.0]), np.array([0.05, 0.0]), np.eye(2) * 1e-4, 1e-4, 0.0)  # a short step
    est.add(np.array([0.5, 0.0]), np.array([0.3, 0.0]), np.eye(2) * 1e-4, 1e-4, 0.0)  # off by 67 %
    assert est.steps == 0 and est.factor == 1.0
    est.add(np.array([0.52, 0.0]), np.array([0.5, 0.0]), np.eye(2) * 1e-6, 1e-6, 0.0)
    assert est.steps == 1 and est.factor == pytest.approx(1.04, abs=1e-3)

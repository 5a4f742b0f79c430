import numpy as np
import pytest

from sarbot.slam.odometry_scale import OdometryNoiseScale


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

"""SlamNode on synthetic scans: loop-closure gating in a corridor that fixes heading but not position."""

import math

import numpy as np
import pytest

from sarbot.core.messages import Odometry
from sarbot.core.transforms import Pose2D
from sarbot.slam.config import SlamConfig
from sarbot.slam.node import SlamNode
from sarbot.world.geometry import Shape2D

from .conftest import scan_at


def corridor() -> list[Shape2D]:
    """Two bare walls 2 m apart and 40 m long: seen from inside with a 3.5 m LiDAR, every stretch looks alike."""
    return [
        Shape2D("wall", "n", "box", 0.0, 1.0, 1.0, hx=20.0, hy=0.05),
        Shape2D("wall", "s", "box", 0.0, -1.0, 1.0, hx=20.0, hy=0.05),
    ]


def drive(config: SlamConfig, map_every: int = 0, shapes: list[Shape2D] | None = None) -> SlamNode:
    """8 m along the corridor, a U-turn, 8 m back: the way back revisits every place (reading the map every
    ``map_every`` scans, as a mission does). Odometry is exact: any keyframe error is the SLAM's own."""
    shapes = corridor() if shapes is None else shapes
    rng = np.random.default_rng(5)
    path = [Pose2D(0.05 * k, 0.0, 0.0) for k in range(161)]
    turn = [Pose2D(8.0, 0.0, math.pi * k / 20) for k in range(1, 21)]
    back = [Pose2D(8.0 - 0.05 * k, 0.0, math.pi) for k in range(1, 161)]
    slam = SlamNode(config)
    for t, p in enumerate(path + turn + back):
        scan = scan_at(p, shapes, rng, stamp=0.2 * t)
        slam.process(scan, Odometry(0.2 * t, p, 0.0, 0.0))
        if map_every and t % map_every == 0:
            slam.map()
    return slam


def test_a_closure_that_cannot_fix_position_is_not_added() -> None:
    gated = drive(SlamConfig())
    assert gated.rejected_closures >= 1
    assert gated.loop_closures == 0
    # without the gates the same look-alike matches pass the score, chi-square and confirmation tests
    ungated = drive(SlamConfig(loop_max_sigma_xy_m=100.0, loop_max_ambiguity=1.0))
    assert ungated.loop_closures >= 1
    # the ambiguity gate alone stops them too: each has a rival pose along the corridor that scores as well
    assert drive(SlamConfig(loop_max_sigma_xy_m=100.0)).loop_closures == 0


def _keyframe_errors(slam: SlamNode) -> list[float]:
    """Distance of each keyframe to the true pose of its scan (drive's path, one scan per 0.2 s)."""
    out = []
    for pose, kf in zip(slam.keyframe_poses(), slam.keyframes, strict=True):
        t = round(kf.stamp_s / 0.2)
        true = (0.05 * t, 0.0) if t <= 160 else ((8.0, 0.0) if t <= 180 else (8.0 - 0.05 * (t - 180), 0.0))
        out.append(math.hypot(pose.x - true[0], pose.y - true[1]))
    return out


def test_a_closure_that_pins_position_loosely_is_not_added() -> None:
    """One small feature in a bare corridor (a 0.2 m jog in its wall): closures there fix the position along the
    corridor only to 6-11 cm, and what they fix it to is the match's guess. The default gate (3 cm; 4 cm: office
    missions: SLAM 2.7 / 3.4 -> 0.7 / 0.7 cm) leaves them out and the keyframes stay within 5 mm of the truth;
    the old gate (0.3 m) adds them, and they move the way back by more than that."""
    shapes = [*corridor(), Shape2D("obstacle", "jog", "box", 4.0, 0.9, 1.0, hx=0.1, hy=0.1)]
    gated = drive(SlamConfig(), shapes=shapes)
    assert gated.loop_closures == 0 and gated.rejected_closures >= 1
    assert max(_keyframe_errors(gated)) < 0.005
    loose = drive(SlamConfig(loop_max_sigma_xy_m=0.3), shapes=shapes)
    assert loose.loop_closures >= 1
    assert max(_keyframe_errors(loose)) > 0.005


def test_rate_limited_rebuilds_end_in_the_same_fresh_map() -> None:
    """With map rebuilds deferred after loop closures, the map read with ``fresh=True`` is the full rebuild from
    the optimised keyframes: the same grid as with immediate rebuilds."""
    base = SlamConfig(
        loop_max_sigma_xy_m=100.0, loop_max_ambiguity=1.0
    )  # the corridor's look-alike closures: closures to rebuild for
    eager = drive(base.model_copy(update={"map_rebuild_min_keyframes": 0}))
    lazy = drive(base.model_copy(update={"map_rebuild_min_keyframes": 1000}))
    assert eager.loop_closures >= 1 and lazy.loop_closures == eager.loop_closures
    stale = lazy.map()  # not rebuilt: the scans since the closures went into the old map
    assert lazy._map_dirty
    fresh = lazy.map(fresh=True)
    assert not lazy._map_dirty
    reference = eager.map(fresh=True)
    assert fresh.data.shape == reference.data.shape
    assert np.array_equal(fresh.data, reference.data)
    assert stale.data.shape[0] > 0


def rebuilding_config(**more: bool) -> SlamConfig:
    """Closures that rebuild the map: the corridor's look-alike ones, let in, with loose wheel odometry (5 % of the
    distance) so that they come far enough apart for two rebuilds (the corridor's walls would hold the heading and
    make them fewer: off)."""
    return SlamConfig(
        manhattan_heading=False,
        loop_max_sigma_xy_m=100.0,
        loop_max_ambiguity=1.0,
        map_rebuild_min_keyframes=2,
        odom_trans_frac=0.05,
        odom_sigma_floor_xy_m=0.005,
        **more,
    )


def test_rebuilds_on_a_second_thread_end_in_the_same_fresh_map() -> None:
    """Rebuilt on a second thread, the map swaps in at the next read; the SLAM itself (its poses) does not
    depend on it, and the final map is the same grid as with rebuilds on the main thread."""
    base = rebuilding_config()
    sync = drive(base.model_copy(update={"map_rebuild_async": False}), map_every=3)
    threaded = drive(base.model_copy(update={"map_rebuild_async": True}), map_every=3)
    assert threaded.rebuilds >= 2 and threaded.rebuilds == sync.rebuilds
    assert threaded.pose == sync.pose
    assert threaded.thread_cpu_s > 0 and sync.thread_cpu_s == 0
    during = threaded.map()
    assert during.data.shape[0] > 0
    final, reference = threaded.map(fresh=True), sync.map(fresh=True)
    assert np.array_equal(final.data, reference.data)


def _along_a_bare_wall(config: SlamConfig, seed: int) -> tuple[float, float]:
    """20 m beside one bare wall (1 m away; 2 cm range noise) on exact odometry: the final position error (m)
    and the largest heading error (rad). The scans fix the distance to the wall and the heading only up to the
    matcher's noise, which walks from keyframe to keyframe unless the odometry holds it."""
    from sarbot.core.transforms import wrap_angle

    shapes = [Shape2D("wall", "s", "box", 10.0, -1.0, 1.0, hx=12.0, hy=0.05)]
    rng = np.random.default_rng(seed)
    path = [Pose2D(0.05 * k, 0.0, 0.0) for k in range(401)]
    slam = SlamNode(config, start=path[0])
    worst = 0.0
    for t, p in enumerate(path):
        slam.process(scan_at(p, shapes, rng, stamp=0.2 * t, noise=0.02), Odometry(0.2 * t, p, 0.0, 0.0))
        worst = max(worst, abs(wrap_angle(slam.pose.theta - p.theta)))
    assert slam.matches > 50  # the wall is matched throughout
    return slam.pose.distance_to(path[-1]), worst


def test_a_gyro_heading_trusted_as_far_as_its_bias_is_known_holds_the_matcher_on_a_bare_wall() -> None:
    """Measured (seeds 1-3): the gyro model with a calibrated gyro (bias prior 0.001 deg/s) ends 0.1-0.2 cm off with
    at most 0.02 degrees of heading error; the former wheel model (5 % of the distance) let the matcher slide 6.5-8.2
    cm and turn 0.5-0.6 degrees."""
    # the odometry models alone: a straight wall also gives the walls' heading (slam/manhattan.py), which holds both
    gyro = SlamConfig(heading_bias_prior_sd_dps=0.001, manhattan_heading=False)
    loose = SlamConfig(
        gyro_bias_memory_s=0.0,
        odom_trans_frac=0.05,
        odom_rot_frac=0.05,
        odom_sigma_floor_xy_m=0.005,
        manhattan_heading=False,
    )
    for seed in (1, 2, 3):
        pos, heading = _along_a_bare_wall(gyro, seed)
        assert pos < 0.01 and heading < math.radians(0.1)
        pos_loose, heading_loose = _along_a_bare_wall(loose, seed)
        assert pos_loose > 0.03 and heading_loose > math.radians(0.3)


def test_the_gyro_models_heading_sd_follows_the_bias_estimate() -> None:
    """Before any keyframe the heading SD of a step is the prior's (bias SD x memory); the wheel model's grows with
    the distance instead."""
    step = Pose2D(0.2, 0.0, 0.0)
    gyro = SlamNode(SlamConfig())
    sd = math.sqrt(gyro._odometry_covariance(step)[2, 2])
    cfg = gyro.config
    assert sd == pytest.approx(cfg.gyro_sigma_floor_rad + math.radians(cfg.heading_bias_prior_sd_dps) * 30.0)
    gyro.heading_bias.bias_sd_radps /= 10.0  # a bias known ten times better: a tighter heading
    assert math.sqrt(gyro._odometry_covariance(step)[2, 2]) < 0.3 * sd
    wheel = SlamNode(SlamConfig(gyro_bias_memory_s=0.0))
    w = wheel.config
    expected = w.odom_rot_per_m * 0.2 + w.odom_sigma_floor_theta_rad
    assert math.sqrt(wheel._odometry_covariance(step)[2, 2]) == pytest.approx(expected)


def test_a_match_edge_knows_the_heading_at_least_as_well_as_the_odometry() -> None:
    """The match is the posterior given the odometry: its edge's heading variance is capped at the odometry's
    (the match floor would otherwise make matched steps softer than unmatched ones), correlations kept."""
    slam = SlamNode(SlamConfig())
    step = Pose2D(0.2, 0.0, 0.05)
    odom = slam._odometry_covariance(step)[2, 2]
    loose = np.array([[4e-4, 1e-5, 2e-5], [1e-5, 3e-4, -1e-5], [2e-5, -1e-5, 100 * odom]])
    capped = slam._no_looser_than(loose, step)
    assert capped[2, 2] == pytest.approx(odom)
    assert np.array_equal(capped[:2, :2], loose[:2, :2])
    corr = loose[0, 2] / math.sqrt(loose[0, 0] * loose[2, 2])
    assert capped[0, 2] / math.sqrt(capped[0, 0] * capped[2, 2]) == pytest.approx(corr)
    assert np.all(np.linalg.eigvalsh(capped) > 0)
    tight = loose.copy()
    tight[2, 2] = 0.5 * odom
    assert np.array_equal(slam._no_looser_than(tight, step), tight)


def _same_map(a, b) -> None:  # type: ignore[no-untyped-def]
    """Two log-odds maps hold the same cells (world-aligned; cells one lacks are unobserved zeros)."""
    i0, j0 = min(a.origin_i, b.origin_i), min(a.origin_j, b.origin_j)
    i1 = max(a.origin_i + a.logodds.shape[1], b.origin_i + b.logodds.shape[1])
    j1 = max(a.origin_j + a.logodds.shape[0], b.origin_j + b.logodds.shape[0])
    out = []
    for m in (a, b):
        lo = np.zeros((j1 - j0, i1 - i0), np.float32)
        ob = np.zeros(lo.shape, bool)
        h, w = m.logodds.shape
        lo[m.origin_j - j0 : m.origin_j - j0 + h, m.origin_i - i0 : m.origin_i - i0 + w] = m.logodds
        ob[m.origin_j - j0 : m.origin_j - j0 + h, m.origin_i - i0 : m.origin_i - i0 + w] = m.observed
        out.append((lo, ob))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])


@pytest.mark.parametrize("threaded", [False, True])
def test_a_local_rebuild_is_the_whole_rebuild_from_the_poses_it_holds(threaded: bool) -> None:
    """After closures rebuilt in tiles (slam/map_patch.py), the map is cell for cell the map built whole from
    every keyframe at the pose the map holds for it (each moved one's optimised pose); those poses are all
    within the tolerance of the optimised ones."""
    base = rebuilding_config(map_rebuild_async=threaded, map_rebuild_local=True)
    slam = drive(base, map_every=3)
    slam.map()
    slam._take_rebuild()
    assert slam.rebuilds >= 2 and slam.local_rebuilds >= 1
    held = [Pose2D(*p) for p in slam._in_map]  # type: ignore[misc]
    _same_map(slam._map, slam._build(held, slam.keyframes))
    slam.graph.refresh()
    tol = base.map_rebuild_tolerance_cells * base.resolution_m
    reach = max(slam.config.max_range_m, slam.config.free_range_m) + base.resolution_m
    for k, p in enumerate(held[: slam._rebuilt_at]):
        q = slam._sensor_pose(k)
        assert math.hypot(q.x - p.x, q.y - p.y) + reach * abs(q.theta - p.theta) <= tol + 1e-12
    # the whole rebuild and the local one end in the same fresh map
    whole = drive(base.model_copy(update={"map_rebuild_local": False}), map_every=3)
    assert whole.local_rebuilds == 0 and whole.pose == slam.pose
    assert np.array_equal(whole.map(fresh=True).data, slam.map(fresh=True).data)


def test_a_turn_on_the_spot_leaves_the_sensor_position_to_the_scans() -> None:
    """A LiDAR off the turning axis moves on a turn on the spot, which wheel odometry does not report: the
    translation SD of a turn (odom_trans_per_rad) lets the scans place it, where a model of distance alone pins
    it to the odometry within millimetres."""
    from .conftest import room

    shapes = room()
    rng = np.random.default_rng(7)

    def final_error(config: SlamConfig) -> float:
        slam = SlamNode(config, start=Pose2D(0.0, 0.0, 0.0))
        radius = 0.064  # the sensor's distance from the turning axis (a Waffle's LDS-01)
        for k in range(13):
            th = 0.5 * k
            true = Pose2D(-radius + radius * math.cos(th), radius * math.sin(th), th)
            slam.process(scan_at(true, shapes, rng, stamp=0.2 * k), Odometry(0.2 * k, Pose2D(0.0, 0.0, th), 0.0, 0.0))
        return slam.pose.distance_to(true)

    assert SlamNode(SlamConfig())._odometry_model(Pose2D(0.0, 0.0, 0.5))[0, 0] == pytest.approx(
        (0.03 * 0.5 + SlamConfig().odom_sigma_floor_xy_m) ** 2
    )
    with_turns = final_error(SlamConfig())
    distance_only = final_error(SlamConfig(odom_trans_per_rad=0.0))
    assert with_turns < 0.02
    assert distance_only > 2 * with_turns


def test_the_search_window_covers_three_sds_of_the_odometry_the_scans_measured() -> None:
    """The match window is the configured one while the odometry is as good as its model, and grows to three SDs
    of the step as measured (odometry_scale), up to the configured maximum."""
    slam = SlamNode(SlamConfig(gyro_bias_memory_s=0.0, heading_bias_estimation=False))
    cfg = slam.config
    step = Pose2D(0.3, 0.0, 0.3)
    assert slam._search_window(slam._odometry_covariance(step)) == (cfg.window_xy_m, cfg.window_theta_rad)
    slam.odometry_scale.theta_factor = 300.0  # a heading some 17 times noisier than modelled
    cov = slam._odometry_covariance(step)
    xy, theta = slam._search_window(cov)
    assert xy == cfg.window_xy_m
    assert theta == pytest.approx(min(3.0 * math.sqrt(cov[2, 2]), cfg.window_max_theta_rad))
    assert cfg.window_theta_rad < theta <= cfg.window_max_theta_rad
    slam.odometry_scale.xy_factor = slam.odometry_scale.theta_factor = 1e6
    assert slam._search_window(slam._odometry_covariance(step)) == (cfg.window_max_xy_m, cfg.window_max_theta_rad)


def test_the_node_learns_how_far_its_odometry_overstates_distance() -> None:
    """Wheels that report 5 % too far: the matched steps measure it (slam.odometry_distance_estimation) and each
    step's distance is divided by it; with the estimate off the factor stays 1."""
    from .conftest import room

    shapes = room()

    def drive(config: SlamConfig) -> SlamNode:
        rng = np.random.default_rng(6)
        slam = SlamNode(config, start=Pose2D(-3.0, -1.8, 0.0))
        path = [Pose2D(-3.0 + 0.1 * k, -1.8, 0.0) for k in range(61)]
        path += [Pose2D(3.0, -1.8 + 0.1 * k, math.pi / 2) for k in range(1, 37)]
        for t, p in enumerate(path):
            odom = Pose2D(-3.0 + 1.05 * (p.x + 3.0), -1.8 + 1.05 * (p.y + 1.8), p.theta)
            slam.process(scan_at(p, shapes, rng, stamp=0.2 * t), Odometry(0.2 * t, odom, 0.0, 0.0))
        return slam

    learned = drive(SlamConfig(odometry_distance_estimation=True))
    assert learned.distance_scale.steps > 20
    assert learned.distance_scale.factor == pytest.approx(1.05, abs=0.01)
    assert drive(SlamConfig()).distance_scale.factor == 1.0  # off by default

import gzip
import math
from pathlib import Path

import numpy as np
import pytest

from sarbot.core.transforms import Pose2D
from sarbot.slam.carmen import CarmenFormatError, OdometryNoise, read_carmen, synthesize_odometry
from sarbot.slam.metrics import ate, rpe

DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "carmen"


def flaser(ranges: list[float], pose: tuple[float, float, float], t: float) -> str:
    r = " ".join(f"{v:g}" for v in ranges)
    p = " ".join(f"{v:g}" for v in pose)
    return f"FLASER {len(ranges)} {r} {p} {p} {t:g} host {t:g}"


def test_parse_and_skip_malformed(tmp_path: Path) -> None:
    lines = [
        "# comment",
        "PARAM robot_frontlaser_offset 0.0 nohost 0",
        flaser([1.0, 2.0, 50.0, 3.0], (0.0, 0.0, 0.0), 10.0),
        "FLASER 4 1.0 2.0",  # truncated
        "FLASER x 1 2 3",  # not a number
        "ODOM 0 0 0 0 0 0 10.1 host 10.1",
        flaser([1.5, 2.5, 3.5, 50.0], (0.5, 0.1, 0.2), 11.0),
    ]
    path = tmp_path / "t.log.gz"
    path.write_bytes(gzip.compress("\n".join(lines).encode()))
    log = read_carmen(path)
    assert len(log.scans) == 2 and log.malformed_lines == 2
    s = log.scans[0]
    assert s.angle_min_rad == pytest.approx(-math.pi / 2)
    assert s.angle_increment_rad == pytest.approx(math.pi / 4)
    assert np.isposinf(s.ranges_m[2]) and s.ranges_m[0] == 1.0  # the logger's maximum means no return
    assert log.scans[1].stamp_s == pytest.approx(1.0)
    assert log.poses[1] == Pose2D(0.5, 0.1, 0.2)


def test_not_a_carmen_log(tmp_path: Path) -> None:
    p = tmp_path / "x.log"
    p.write_text("hello\nworld\n")
    with pytest.raises(CarmenFormatError, match=r"x\.log: not a Carmen log"):
        read_carmen(p)
    b = tmp_path / "b.log"
    b.write_bytes(bytes(range(256)))
    with pytest.raises(CarmenFormatError, match=r"b\.log"):
        read_carmen(b)


def test_synthetic_odometry_is_seeded_and_drifts() -> None:
    truth = [Pose2D(0.1 * k, 0.0, 0.0) for k in range(200)]
    a = synthesize_odometry(truth, OdometryNoise(), np.random.default_rng(5))
    b = synthesize_odometry(truth, OdometryNoise(), np.random.default_rng(5))
    c = synthesize_odometry(truth, OdometryNoise(), np.random.default_rng(6))
    assert a == b and a != c
    assert a[0] == truth[0]
    t, _ = rpe(a, truth)
    assert t.mean == pytest.approx(0.1 * 0.05 * math.sqrt(math.pi / 2), rel=0.25)  # Rayleigh mean of 2D noise
    assert ate(a, truth, align=False).max > 0.05


@pytest.mark.slow
def test_intel_prefix_beats_odometry(tmp_path: Path) -> None:
    """SLAM on the first 300 scans of the real Intel log (the full-log figures are in docs/slam.md)."""
    path = DATA / "intel-corrected.log.gz"
    if not path.exists():
        pytest.skip(f"real data not found at {path} (../shared/data/carmen)")
    from sarbot.core.messages import Odometry
    from sarbot.runners.slam_log import LOG_CONFIG
    from sarbot.slam.node import SlamNode

    log = read_carmen(path)
    n = 300
    odom = synthesize_odometry(log.poses[:n], OdometryNoise(), np.random.default_rng(1))
    slam = SlamNode(LOG_CONFIG, start=log.poses[0])
    stamps = {}
    for k in range(n):
        slam.process(log.scans[k], Odometry(log.scans[k].stamp_s, odom[k], 0.0, 0.0))
        stamps[log.scans[k].stamp_s] = k
    idx = [stamps[kf.stamp_s] for kf in slam.keyframes]
    est, ref, odo = slam.keyframe_poses(), [log.poses[k] for k in idx], [odom[k] for k in idx]
    t, r = rpe(est, ref)
    assert t.mean < 0.03 and r.mean < 1.0
    assert ate(est, ref).mean < 0.3 * ate(odo, ref).mean


@pytest.mark.slow
def test_a_long_loop_back_to_where_the_robot_turned_first_closes(tmp_path: Path) -> None:
    """ACES, synthetic odometry seed 2: after 250 m the robot comes back to the spot it turned on at the start,
    2.8 m and 7 degrees off. Three attempts there match truly (within 6 cm of the reference) and agree, but hit two
    views of the old place (the keyframe nearest the drifted estimate repeats): the correction must be accepted,
    or the map stays bent (ATE mean 0.74 m)."""
    path = DATA / "aces-corrected.log.gz"
    if not path.exists():
        pytest.skip(f"real data not found at {path} (../shared/data/carmen)")
    from sarbot.runners.slam_log import run_carmen

    m = run_carmen(path, tmp_path, seed=2)
    assert m["slam"]["ate_aligned_m"]["mean"] < 0.25
    assert m["slam"]["ate_aligned_m"]["max"] < 0.6

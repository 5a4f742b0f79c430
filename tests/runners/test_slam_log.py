"""slam-log on a small synthetic Carmen log: odometry sources, reference pairing, relations, outputs."""

import gzip
import json
import math
from pathlib import Path

import numpy as np
import pytest

from sarbot.core.transforms import Pose2D
from sarbot.runners.slam_log import LOG_CONFIG, run_carmen
from sarbot.slam.carmen import CarmenFormatError, OdometryNoise, synthesize_odometry
from sarbot.slam.config import WHEEL_ODOMETRY, SlamConfig
from sarbot.world.geometry import cast_rays
from tests.slam.conftest import room

BEAMS = np.linspace(-math.pi / 2, math.pi / 2, 180, endpoint=False)


def loop_poses(n: int = 90) -> list[Pose2D]:
    """Twice round a 5 x 3 m rectangle inside the room, facing along the path."""
    corners = [(-2.5, -1.8), (2.5, -1.8), (2.5, 1.8), (-2.5, 1.8)]
    pts = []
    for _lap in range(2):
        for (ax, ay), (bx, by) in zip(corners, corners[1:] + corners[:1], strict=True):
            for t in np.linspace(0, 1, n // 8, endpoint=False):
                pts.append((ax + t * (bx - ax), ay + t * (by - ay), math.atan2(by - ay, bx - ax)))
    return [Pose2D(x, y, th) for x, y, th in pts]


def write_log(path: Path, poses: list[Pose2D], scan_poses: list[Pose2D], stamps: list[float]) -> list[np.ndarray]:
    shapes = room()
    lines, ranges = [], []
    for p, s, t in zip(poses, scan_poses, stamps, strict=True):
        r = cast_rays((s.x, s.y), BEAMS + s.theta, shapes, 50.0)
        r = np.where(np.isfinite(r), np.round(r, 3), 50.0)
        ranges.append(r)
        pose = f"{p.x:.6f} {p.y:.6f} {p.theta:.6f}"
        lines.append(f"FLASER {r.size} {' '.join(f'{v:.3f}' for v in r)} {pose} {pose} {t:.6f} host {t:.6f}")
    path.write_bytes(gzip.compress("\n".join(lines).encode()))
    return ranges


def test_one_configuration_everywhere() -> None:
    from sarbot.mission.config import MissionConfig

    assert MissionConfig().slam == SlamConfig()  # missions run the defaults
    assert SlamConfig(**WHEEL_ODOMETRY) == LOG_CONFIG  # slam-log: the same, described for wheel odometry
    diff = {k for k, v in LOG_CONFIG.model_dump().items() if v != SlamConfig().model_dump()[k]}
    assert diff == set(WHEEL_ODOMETRY)
    lds = SlamConfig().for_sensor(3.5, 360)  # the Waffle's LDS-01
    assert (lds.max_range_m, lds.free_range_m, lds.match_range_m, lds.min_match_points) == (3.5, 3.5, 3.5, 120)
    sick = SlamConfig().for_sensor(81.9, 361)
    assert (sick.max_range_m, sick.free_range_m, sick.match_range_m, sick.min_match_points) == (20.0, 5.0, 8.0, 120)
    assert SlamConfig().for_sensor(50.0, 180).min_match_points == 60


def test_synthetic_odometry_outputs(tmp_path: Path) -> None:
    truth = loop_poses()
    stamps = [1000.0 + 0.5 * k for k in range(len(truth))]
    log = tmp_path / "room-corrected.log.gz"
    write_log(log, truth, truth, stamps)
    rel = tmp_path / "room.relations"
    pairs = [(3, 40), (10, 55), (20, 21)]
    rel.write_text(
        "".join(
            f"{stamps[a]:.6f} {stamps[b]:.6f} {truth[a].between(truth[b]).x:.6f} "
            f"{truth[a].between(truth[b]).y:.6f} 0 0 0 {truth[a].between(truth[b]).theta:.6f}\n"
            for a, b in pairs
        )
    )
    out = tmp_path / "out"
    m = run_carmen(log, out, seed=3, relations=rel)
    for name in (
        "trajectory.tum",
        "reference.tum",
        "odometry.tum",
        "map.pgm",
        "map.png",
        "graph.g2o",
        "closures.csv",
        "error.png",
        "metrics.json",
    ):
        assert (out / name).is_file(), name
    assert m["odometry"]["source"] == "synthetic" and m["reference"]["method"] == "same scans"
    assert m["reference"]["paired"] == len(truth)
    assert m["slam"]["ate_aligned_m"]["mean"] < 0.5 * m["odometry_only"]["ate_aligned_m"]["mean"]
    assert m["slam"]["ate_aligned_m"]["mean"] < 0.05
    r = m["slam"]["relations"]
    assert r["used"] == 3 and r["of"] == 3 and r["trans_m"]["mean"] < 0.05
    assert m["loop_closures"] >= 1  # the second lap closes on the first
    header = (out / "closures.csv").read_text().splitlines()
    assert header[0].startswith("keyframe,candidate,stamp_s") and len(header) - 1 == m["closure_attempts"]
    assert any(",accepted," in row for row in header[1:])
    # each matched attempt against the reference: the laps are exact, so the accepted ones are on it
    assert header[0].endswith(",reference_error_m,reference_error_deg")
    c = m["closures_against_reference"]
    assert c["accepted"] == m["loop_closures"] and c["accepted_off_reference"] == 0
    assert 1 <= c["checked"] <= m["closure_attempts"]
    accepted_errors = [float(row.split(",")[-2]) for row in header[1:] if ",accepted," in row]
    assert max(accepted_errors) < 0.05
    text = (out / "metrics.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    json.loads(text)
    assert 0.5 < m["map_consistency"]["slam"] <= 1.0 and 0.5 < m["map_consistency"]["reference"] <= 1.0


def test_log_odometry_with_a_reference_paired_by_ranges(tmp_path: Path) -> None:
    truth = loop_poses()
    odo = synthesize_odometry(truth, OdometryNoise(), np.random.default_rng(7))
    stamps = [2000.0 + 0.5 * k for k in range(len(truth))]
    raw = tmp_path / "room.clf.gz"
    write_log(raw, odo, truth, stamps)  # the poses are raw odometry, the scans are taken at the true poses
    ref = tmp_path / "room-corrected.log.gz"
    keep = list(range(0, len(truth), 3))
    write_log(ref, [truth[k] for k in keep], [truth[k] for k in keep], [1.13486e9] * len(keep))  # broken stamps
    m = run_carmen(raw, tmp_path / "out", reference=ref)
    assert m["odometry"]["source"] == "room.clf.gz (its poses)"
    assert m["reference"] == {
        "source": "room-corrected.log.gz",
        "paired": len(keep),
        "of": len(truth),
        "reference_poses": len(keep),
        "method": "ranges",
    }
    assert m["slam"]["ate_aligned_m"]["mean"] < 0.5 * m["odometry_only"]["ate_aligned_m"]["mean"]
    # a reference of every third scan: no consistency of its own over the log, but both on its scans
    c = m["map_consistency"]
    assert c["reference"] is None and c["paired"]["scans"] == len(keep)
    assert 0.5 < c["paired"]["reference"] <= 1.0 and 0.5 < c["paired"]["slam"] <= 1.0
    assert c["paired"]["reference"] >= c["paired"]["slam"] - 0.05  # the true poses are no less consistent


def test_odometry_file_paired_by_ranges(tmp_path: Path) -> None:
    truth = loop_poses()
    log = tmp_path / "room-corrected.log.gz"
    ranges = write_log(log, truth, truth, [0.5 * k for k in range(len(truth))])
    odo = synthesize_odometry(truth, OdometryNoise(), np.random.default_rng(2))
    doc = {
        "map": {
            f"{5e8 + 0.5 * k + 0.01 * k * k:.6f}": {
                "x": p.x,
                "y": p.y,
                "theta": p.theta,
                "range": [float(v) for v in r],
            }
            for k, (p, r) in enumerate(zip(odo, ranges, strict=True))
            if k != 5
        }
    }  # one scan missing
    f = tmp_path / "odo.json"
    f.write_text(json.dumps(doc))
    m = run_carmen(log, tmp_path / "out", odometry_file=f)
    assert m["odometry"] == {"source": "odo.json", "paired": len(truth) - 1, "method": "ranges"}
    assert m["scans"] == len(truth) - 1 and any("1 scans without odometry" in w for w in m["warnings"])
    assert m["reference"]["paired"] == m["reference"]["of"] == len(truth) - 1
    with pytest.raises(CarmenFormatError, match="exclude each other"):
        run_carmen(log, tmp_path / "o2", odometry="synthetic", odometry_file=f)


def test_a_closure_off_the_reference_is_counted(tmp_path: Path) -> None:
    """The reference check measures the match, not the SLAM: a reference moved by 0.5 m at one keyframe makes
    exactly the attempts that involve it (and matched) off the reference."""
    from sarbot.runners.slam_log import LogInputs, _closures_against_reference, reference_errors
    from sarbot.slam.loop_closure import ClosureAttempt

    ref: list[Pose2D | None] = [Pose2D(0.2 * k, 0.0, 0.0) for k in range(10)]
    inputs = LogInputs(log=None, odometry=[], reference=ref, relation_stamps_s=np.zeros(10))  # type: ignore[arg-type]
    kf_scan = {k: k for k in range(10)}

    def attempt(k: int, i: int, outcome: str, measured: Pose2D | None) -> ClosureAttempt:
        nan = math.nan
        return ClosureAttempt(k, i, 0.0, 0.0, 0.9, 0.0, 0.01, nan, nan, nan, outcome, "", measured)

    true = Pose2D(1.6, 0.0, 0.0)  # keyframe 9 seen from keyframe 1
    attempts = [
        attempt(9, 1, "accepted", true),
        attempt(9, 1, "accepted", Pose2D(1.6, 0.3, 0.0)),  # 0.3 m off
        attempt(9, 1, "rejected", true),  # true, not accepted
        attempt(9, 1, "accepted", Pose2D(1.6, 0.0, math.radians(2.0))),  # 2 degrees off
        attempt(9, 1, "rejected", None),  # no match to check
    ]
    ref[5] = None
    attempts.append(attempt(9, 5, "accepted", true))  # no reference pose: not checked
    errors = reference_errors(attempts, inputs, kf_scan)
    assert errors[0] == pytest.approx((0.0, 0.0), abs=1e-9)
    assert errors[1] == pytest.approx((0.3, 0.0), abs=1e-9)
    assert errors[3] == pytest.approx((0.0, 2.0), abs=1e-9)
    assert errors[4] is None and errors[5] is None
    c = _closures_against_reference(attempts, errors)
    assert c == {
        "checked": 4,
        "tolerance_m_deg": [0.15, 1.5],
        "accepted": 3,
        "accepted_off_reference": 2,
        "true_not_accepted": 1,
    }
    assert _closures_against_reference(attempts[4:], errors[4:]) is None

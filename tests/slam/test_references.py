import gzip
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.transforms import Pose2D
from sarbot.slam.carmen import CarmenFormatError
from sarbot.slam.references import (
    Relation,
    pair_by_ranges,
    pair_by_stamps,
    pair_scans,
    read_odometry_json,
    read_relations,
    relation_errors,
    stamps_usable,
)


def scans(n: int, beams: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.uniform(0.5, 8.0, beams) for _ in range(n)]


def test_pair_by_ranges_finds_each_scan_despite_print_rounding_and_missing_beams() -> None:
    full = scans(60, 180, 1)
    order = np.sort(np.random.default_rng(2).permutation(60)[:20])  # a keyframe subset, in order
    rounded = []
    for j in order:
        r = np.round(full[j], 2)  # printed with two decimals
        r[::7] = np.inf  # beams one recording has and the other does not
        rounded.append(r)
    idx = pair_by_ranges(rounded, full)
    assert list(idx) == list(order)
    back = pair_by_ranges(full, rounded)  # the other way round: 20 of 60 pair, the rest -1
    assert np.count_nonzero(back >= 0) == 20 and all(back[j] == k for k, j in enumerate(order))


def test_pair_by_ranges_keeps_the_order_of_repeated_scans() -> None:
    still = scans(1, 90, 8) * 5 + scans(3, 90, 9)  # a robot standing still records one scan five times
    idx = pair_by_ranges(still, still)
    assert list(idx) == list(range(8))


def test_pair_by_ranges_refuses_other_scans() -> None:
    assert np.all(pair_by_ranges(scans(5, 90, 3), scans(8, 90, 4)) == -1)
    assert np.all(pair_by_ranges(scans(5, 90, 3), scans(8, 60, 3)) == -1)  # other beam count


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(0, 1e6, allow_nan=False), min_size=2, max_size=40, unique=True), st.floats(-0.4e-3, 0.4e-3))
def test_pair_by_stamps_is_nearest_within_tolerance(stamps: list[float], jitter: float) -> None:
    a = np.array(sorted(stamps))
    b = a[::-1] + jitter  # another order, within the tolerance
    idx = pair_by_stamps(a, b)
    if np.min(np.diff(a)) > 2e-3:
        assert np.allclose(b[idx], a + jitter)
    far = pair_by_stamps(a + 10.0 * (np.max(a) - np.min(a) + 1.0), b)
    assert np.all(far == -1)


def test_unusable_stamps_fall_back_to_ranges() -> None:
    assert not stamps_usable(np.full(50, 1.13486e9))
    assert stamps_usable(np.arange(50.0))
    full = scans(30, 100, 5)
    p = pair_scans(np.full(10, 1.13486e9), full[5:15], np.arange(30.0), full)
    assert p.method == "ranges" and list(p.index) == list(range(5, 15)) and p.matched == 10
    p = pair_scans(np.arange(5, 15.0), full[5:15], np.arange(30.0), full)
    assert p.method == "stamp" and list(p.index) == list(range(5, 15))


def test_relations_metric() -> None:
    truth = [Pose2D(k * 0.5, 0.1 * k, 0.05 * k) for k in range(10)]
    stamps = np.arange(10.0) + 100.0
    rels = [Relation(100.0 + a, 100.0 + b, truth[a].between(truth[b])) for a, b in [(0, 1), (2, 7), (3, 9)]]
    rels.append(Relation(50.0, 100.0, Pose2D(1.0, 0.0, 0.0)))  # one end is not a scan here: not used
    te, re = relation_errors(rels, stamps, truth)
    assert te.size == 3 and np.allclose(te, 0.0, atol=1e-12) and np.allclose(re, 0.0, atol=1e-12)
    bent = list(truth)
    bent[7] = bent[7].compose(Pose2D(0.1, 0.0, 0.02))
    te, re = relation_errors(rels, stamps, bent)
    assert te[1] == pytest.approx(0.1) and re[1] == pytest.approx(0.02) and te[0] == pytest.approx(0.0, abs=1e-12)


def test_read_relations_and_odometry_files(tmp_path: Path) -> None:
    f = tmp_path / "r.relations"
    f.write_text("976052905.167303 976052911.885496 -0.05699 -0.12843 0 0 0 -1.68221\n")
    (r,) = read_relations(f)
    assert r.stamp_a_s == pytest.approx(976052905.167303) and r.delta.theta == pytest.approx(-1.68221)
    f.write_text("1 2 0 0 0 0 0 0\n1 2 nan 0 0 0 0 0\n")
    with pytest.raises(CarmenFormatError, match=r"r\.relations:2: a value that is not a finite number"):
        read_relations(f)
    f.write_text("1 2 3\n")
    with pytest.raises(CarmenFormatError, match=r"r\.relations:1: 3 fields"):
        read_relations(f)
    o = tmp_path / "o.json.gz"
    doc = {
        "map": {
            "2.5": {"x": 1, "y": 2, "theta": 0.5, "range": [1, 2]},
            "1.0": {"x": 0, "y": 0, "theta": 0, "range": [1, 2]},
        }
    }
    o.write_bytes(gzip.compress(json.dumps(doc).encode()))
    odo = read_odometry_json(o)
    assert list(odo.stamps_s) == [1.0, 2.5] and odo.poses[1] == Pose2D(1.0, 2.0, 0.5)
    o.write_text('{"map": {"1": {"x": 1}}}')
    with pytest.raises(CarmenFormatError, match=r"o\.json\.gz: not an odometry file"):
        read_odometry_json(o)
    assert math.isfinite(odo.stamps_s[0])

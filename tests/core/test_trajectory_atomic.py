import math
from pathlib import Path

import pytest

from sarbot.core.atomic import atomic_write_text
from sarbot.core.trajectory import path_length_m, read_tum, write_tum
from sarbot.core.transforms import Pose2D


def test_tum_roundtrip(tmp_path: Path) -> None:
    poses = [Pose2D(0, 0, 0), Pose2D(1, 0, math.pi / 2), Pose2D(1, 1, -3.0)]
    write_tum(tmp_path / "t.tum", [0.0, 0.5, 1.0], poses)
    stamps, back = read_tum(tmp_path / "t.tum")
    assert list(stamps) == [0.0, 0.5, 1.0]
    for p, q in zip(poses, back, strict=True):
        assert q.x == pytest.approx(p.x) and q.theta == pytest.approx(p.theta, abs=1e-6)
    assert path_length_m(poses) == pytest.approx(2.0)


def test_atomic_write_keeps_old_file_on_failure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "r.json"
    atomic_write_text(target, "old")

    def crash(*_: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr("sarbot.core.atomic.os.replace", crash)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_text(target, "new")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]  # no temporary file left behind


def test_json_is_strict_and_files_get_the_umask_mode(tmp_path: Path) -> None:
    import json
    import os

    import numpy as np

    from sarbot.core.atomic import atomic_write_json

    f = atomic_write_json(
        tmp_path / "r.json",
        {"a": float("nan"), "b": [1.0, float("inf")], "c": np.float64(-np.inf), "d": (2, np.int64(3))},
    )
    assert json.loads(f.read_text()) == {"a": None, "b": [1.0, None], "c": None, "d": [2, 3]}
    assert "NaN" not in f.read_text() and "Infinity" not in f.read_text()
    old = os.umask(0o027)
    try:
        g = atomic_write_json(tmp_path / "g.json", {})
    finally:
        os.umask(old)
    assert g.stat().st_mode & 0o777 == 0o640

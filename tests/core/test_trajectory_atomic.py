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

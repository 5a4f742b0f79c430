"""``sarbot detect`` on photos and videos: annotated outputs, one JSON line per box, unreadable inputs named."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from sarbot.perception.yolo import RawDetection, YoloDetector
from sarbot.runners.detect import InputError, annotate, collect_inputs, detect_files, read_image


def fire_like_frame() -> np.ndarray:
    """A frame the shipped model answers on: an orange block on grey (it need not find a fire here)."""
    img = np.full((240, 320, 3), 110, np.uint8)
    img[80:200, 120:220] = (250, 120, 20)
    return img


@pytest.fixture
def inputs(tmp_path: Path) -> Path:
    d = tmp_path / "in"
    d.mkdir()
    frame = fire_like_frame()
    cv2.imwrite(str(d / "a.png"), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    assert ok
    (d / "b.jpg").write_bytes(jpg.tobytes())
    (d / "short.jpg").write_bytes(jpg.tobytes()[: len(jpg) // 3])  # truncated
    (d / "text.png").write_text("not an image")
    (d / "broken.mp4").write_bytes(b"\x00" * 100)
    video = cv2.VideoWriter(str(d / "clip.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 5, (320, 240))
    for _ in range(4):
        video.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    video.release()
    (d / "notes.txt").write_text("ignored: not an image or video suffix")
    return d


def test_collect_inputs_takes_files_and_folders_and_names_what_is_missing(inputs: Path, tmp_path: Path) -> None:
    names = [p.name for p in collect_inputs([inputs, inputs / "a.png"])]
    assert names == ["a.png", "b.jpg", "broken.mp4", "clip.avi", "short.jpg", "text.png", "a.png"]
    with pytest.raises(InputError, match="no such file or folder"):
        collect_inputs([tmp_path / "nope.jpg"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no images or videos"):
        collect_inputs([tmp_path / "empty"])


def test_truncated_and_non_images_are_refused_with_a_reason(inputs: Path) -> None:
    assert read_image(inputs / "b.jpg").shape == (240, 320, 3)
    with pytest.raises(ValueError, match="truncated"):
        read_image(inputs / "short.jpg")
    with pytest.raises(ValueError, match="not an image"):
        read_image(inputs / "text.png")


def test_detect_files_writes_annotations_and_one_line_per_box(inputs: Path, tmp_path: Path) -> None:
    det = YoloDetector(conf_threshold=0.001, threads=1)  # a low threshold: every input gives boxes
    out = tmp_path / "out"
    s = detect_files(det, collect_inputs([inputs]), out, video_stride=2)
    assert s.images == 2 and s.frames == 2  # frames 0 and 2 of 4
    assert {p for p, _ in s.unreadable} == {str(inputs / n) for n in ("short.jpg", "text.png", "broken.mp4")}
    rows = [json.loads(ln) for ln in (out / "detections.jsonl").read_text().splitlines()]
    assert rows and sum(s.detections.values()) == len(rows)
    assert {r["class"] for r in rows} <= {"fire", "smoke"}
    assert {r["frame"] for r in rows if r["file"].endswith("clip.avi")} == {0, 2}
    assert all(r["frame"] is None for r in rows if not r["file"].endswith("clip.avi"))
    for r in rows:
        x0, y0, x1, y1 = r["box"]
        assert 0 <= x0 <= x1 <= 320 and 0 <= y0 <= y1 <= 240 and 0.001 <= r["confidence"] <= 1
    assert sorted(p.name for p in out.iterdir()) == [
        "a.png",
        "b.jpg",
        "clip_000000.jpg",
        "clip_000002.jpg",
        "detections.jsonl",
    ]
    # the same boxes as the detector gives on the image itself
    direct = det.raw(read_image(inputs / "a.png"))
    assert len([r for r in rows if r["file"].endswith("a.png")]) == len(direct)


def test_annotate_draws_each_box() -> None:
    img = np.zeros((50, 60, 3), np.uint8)
    out = annotate(img, [RawDetection(0, 0.9, (10.0, 10.0, 40.0, 40.0))], {0: "fire"})
    assert out.shape == img.shape and out[40, 25].any() and not out[45, 55].any()

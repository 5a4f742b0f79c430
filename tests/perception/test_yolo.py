"""YOLOv8 ONNX kernels (letterbox, decode + NMS) against hand-made tensors, and the detector's model handling."""

from pathlib import Path

import numpy as np
import pytest

from sarbot.perception.yolo import Letterbox, ModelError, YoloDetector, decode, letterbox


def test_letterbox_keeps_aspect_and_centres() -> None:
    img = np.zeros((480, 640, 3), dtype=np.uint8)
    img[:, :, 0] = 200
    blob, lb = letterbox(img, 320)
    assert blob.shape == (1, 3, 320, 320)
    assert blob.dtype == np.float32
    assert lb.scale == pytest.approx(0.5)
    assert (lb.pad_x, lb.pad_y) == (0.0, 40.0)
    # grey (114) bands above and below, the image in the middle
    assert blob[0, 0, 10, 160] == pytest.approx(114 / 255)
    assert blob[0, 0, 160, 160] == pytest.approx(200 / 255)
    assert blob[0, 0, 319, 160] == pytest.approx(114 / 255)


def _pred(boxes: list[tuple[float, float, float, float, int, float]], n_classes: int = 2) -> np.ndarray:
    """(1, 4 + C, N) like a YOLOv8 export: cx, cy, w, h in input pixels, then class scores."""
    out = np.zeros((1, 4 + n_classes, len(boxes)), dtype=np.float32)
    for k, (cx, cy, w, h, c, s) in enumerate(boxes):
        out[0, :4, k] = (cx, cy, w, h)
        out[0, 4 + c, k] = s
    return out


def test_decode_maps_boxes_back_to_the_image() -> None:
    lb = Letterbox(0.5, 0.0, 40.0)
    out = _pred([(160, 160, 40, 20, 0, 0.9)])
    (d,) = decode(out, lb, 640, 480)
    assert d.class_id == 0
    assert d.score == pytest.approx(0.9)
    # input (140..180, 150..170) -> original ((140-0)/0.5, (150-40)/0.5, ...)
    assert d.box_px == pytest.approx((280.0, 220.0, 360.0, 260.0))


def test_decode_thresholds_and_suppresses_per_class() -> None:
    lb = Letterbox(1.0, 0.0, 0.0)
    out = _pred(
        [
            (100, 100, 50, 50, 0, 0.9),
            (102, 101, 50, 50, 0, 0.8),  # overlaps the first, same class: suppressed
            (101, 100, 50, 50, 1, 0.7),  # same place, other class: kept
            (300, 300, 40, 40, 0, 0.1),  # under the threshold
        ]
    )
    dets = decode(out, lb, 640, 640, conf_threshold=0.25, iou_threshold=0.45)
    assert [(d.class_id, round(d.score, 2)) for d in dets] == [(0, 0.9), (1, 0.7)]


def test_decode_rejects_a_wrong_shape() -> None:
    with pytest.raises(ValueError, match="expected"):
        decode(np.zeros((1, 3, 10), dtype=np.float32), Letterbox(1, 0, 0), 10, 10)


def test_missing_or_broken_model_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="not found"):
        YoloDetector(tmp_path / "nope.onnx")
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(ModelError, match="not a readable ONNX model"):
        YoloDetector(bad)

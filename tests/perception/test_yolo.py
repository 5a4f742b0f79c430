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


def test_letterbox_for_a_dynamic_input_is_the_smallest_stride_rectangle() -> None:
    frame = np.full((480, 640, 3), 200, dtype=np.uint8)
    blob, lb = letterbox(frame, 320, stride=32)
    assert blob.shape == (1, 3, 256, 320) and lb.scale == pytest.approx(0.5) and (lb.pad_x, lb.pad_y) == (0.0, 8.0)
    assert blob[0, 0, 4, 160] == pytest.approx(114 / 255) and blob[0, 0, 8, 160] == pytest.approx(200 / 255)
    # the same pixels as in the square, only less padding round them
    square, _ = letterbox(frame, 320)
    assert np.array_equal(blob[0, :, 8:248], square[0, :, 40:280])
    portrait, pl = letterbox(np.zeros((700, 300, 3), np.uint8), 320, stride=32)
    assert portrait.shape == (1, 3, 320, 160) and pl.scale == pytest.approx(320 / 700)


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


def test_shipped_model_finds_the_sim_fire_and_nothing_elsewhere() -> None:
    """The shipped model on rendered warehouse frames: the fire from 1.5-4 m and up to 15 degrees off-axis is
    found, with a box around it; frames of walls, boxes and victims give no fire or smoke."""
    import math

    from sarbot.core.transforms import Pose2D
    from sarbot.sim.backend import MujocoRobot
    from sarbot.world.scenario import load_scenario

    det = YoloDetector()
    assert set(det.kind_of.values()) == {"fire", "smoke"}
    robot = MujocoRobot(load_scenario("warehouse"), rng=np.random.default_rng(0))
    try:
        for dist, off in ((1.5, 0.0), (2.5, 10.0), (4.0, -15.0), (3.0, 5.0)):
            robot.reset(Pose2D(5.0 - dist, 3.0, math.radians(off)))
            image, _ = robot.capture()
            fires = [d for d in det.detect(image.rgb) if d.kind == "fire"]
            assert fires, (dist, off)
            u = (fires[0].box_px[0] + fires[0].box_px[2]) / 2
            f = 320 / math.tan(math.radians(31))
            expected_u = 319.5 + f * math.tan(math.radians(off))  # the fire's centre column
            assert abs(u - expected_u) < 40, (u, expected_u)
        for pose in (Pose2D(0, 0, math.pi), Pose2D(-3.5, 3.5, 2.36), Pose2D(2.0, -2.0, -1.2), Pose2D(-6, -6, 0.8)):
            robot.reset(pose)
            image, _ = robot.capture()
            assert det.detect(image.rgb) == [], pose
    finally:
        robot.close()


def test_bad_frames_give_no_detections() -> None:
    det = YoloDetector()
    assert det.detect(np.zeros((480, 640, 3), dtype=np.uint8)) == []
    assert det.detect(np.full((480, 640, 3), 255, dtype=np.uint8)) == []
    assert det.detect(np.zeros((480, 640), dtype=np.uint8)) == []
    assert det.detect(np.zeros((4, 4, 3), dtype=np.uint8)) == []


def test_smoke_has_its_own_score_threshold() -> None:
    """The office's smoke column seen from its room: found at the common threshold; a smoke threshold above its
    score drops the smoke and keeps the fire (and the fire's own threshold is untouched)."""
    import math

    from sarbot.core.transforms import Pose2D
    from sarbot.sim.backend import MujocoRobot
    from sarbot.world.scenario import load_scenario

    robot = MujocoRobot(load_scenario("office"), rng=np.random.default_rng(0))
    try:
        robot.reset(Pose2D(3.4, 3.0, math.atan2(0.6, 1.8)))  # 1.9 m from the fire at (5.2, 3.6), facing it
        image, _ = robot.capture()
    finally:
        robot.close()
    plain = YoloDetector().detect(image.rgb)
    smoke = [d.score for d in plain if d.kind == "smoke"]
    assert smoke and any(d.kind == "fire" for d in plain)
    strict = YoloDetector(kind_conf={"smoke": max(smoke) + 1e-3}).detect(image.rgb)
    assert [d.kind for d in strict] == [d.kind for d in plain if d.kind == "fire"]


def tiny_model(path: Path, out_shape: list[int], names: str = "{0: 'fire', 1: 'smoke'}") -> Path:
    """An ONNX graph that is no detector: (1, 3, 32, 32) in, a Reshape of it out."""
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper

    shape = helper.make_tensor("shape", TensorProto.INT64, [len(out_shape)], out_shape)
    graph = helper.make_graph(
        [helper.make_node("Reshape", ["images", "shape"], ["out"])],
        "tiny",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, 32, 32])],
        [helper.make_tensor_value_info("out", TensorProto.FLOAT, out_shape)],
        [shape],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    helper.set_model_props(model, {"names": names, "imgsz": "[32, 32]"})
    onnx.save(model, str(path))
    return path


def test_a_model_that_is_not_a_yolo_detector_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="not a YOLOv8 detector"):
        YoloDetector(tiny_model(tmp_path / "img.onnx", [1, 3, 32, 32]))
    with pytest.raises(ModelError, match=r"not a YOLOv8 detector: output \[1, 7, 512\]"):
        YoloDetector(tiny_model(tmp_path / "seven.onnx", [1, 7, 512]))  # 3 classes' rows for 2 names
    ok = YoloDetector(tiny_model(tmp_path / "six.onnx", [1, 6, 512]))  # the shape of a 2-class detector
    assert ok.imgsz == 32 and ok.names == {0: "fire", 1: "smoke"}
    with pytest.raises(ModelError, match="fixed 32 px input; --imgsz 64"):
        YoloDetector(tmp_path / "six.onnx", imgsz=64)
    with pytest.raises(ModelError, match="maps to fire or smoke"):
        YoloDetector(tiny_model(tmp_path / "cats.onnx", [1, 6, 512], "{0: 'cat', 1: 'dog'}"))


def test_shipped_model_carries_its_licence_and_attribution() -> None:
    """Fine-tuned from Ultralytics' COCO weights (AGPL-3.0) on CC BY 4.0 photos: both travel with the file."""
    det = YoloDetector()
    assert det.licence is not None and det.licence.startswith("AGPL-3.0")
    assert det.attribution is not None and "CC BY 4.0" in det.attribution
    for credit in ("aj-garcia-736tc", "-jwzpw", "custom-thxhn"):
        assert credit in det.attribution

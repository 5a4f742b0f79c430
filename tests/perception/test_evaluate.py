"""Detector metrics: AP on hand-checked rankings, greedy matching, label parsing."""

from pathlib import Path

import numpy as np
import pytest

from sarbot.perception.evaluate import average_precision, box_iou, match_tp, read_yolo_labels


def test_box_iou() -> None:
    a = np.array([[0, 0, 10, 10]], dtype=float)
    b = np.array([[0, 0, 10, 10], [5, 0, 15, 10], [20, 20, 30, 30]], dtype=float)
    assert box_iou(a, b)[0] == pytest.approx([1.0, 1 / 3, 0.0])


def test_ap_of_a_perfect_ranking_is_one_and_a_leading_false_positive_costs() -> None:
    assert average_precision(np.array([0.5, 1.0]), np.array([1.0, 1.0])) == pytest.approx(1.0)
    # ranking FP, TP: precision 0 then 0.5 at recall 1 -> envelope 0.5 everywhere
    assert average_precision(np.array([0.0, 1.0]), np.array([0.0, 0.5])) == pytest.approx(0.5, abs=0.01)
    # half the objects never found: area 0.5
    assert average_precision(np.array([0.5]), np.array([1.0])) == pytest.approx(0.5, abs=0.01)


def test_match_tp_one_box_one_match_by_score() -> None:
    truth = np.array([[0, 0, 0, 10, 10]], dtype=float)
    pred = np.array([[0, 0.6, 0, 0, 10, 10], [0, 0.9, 1, 0, 10, 10], [1, 0.95, 0, 0, 10, 10]], dtype=float)
    tp = match_tp(pred, truth)
    # the 0.9 box (IoU 0.9) takes the object at every threshold up to 0.9, the 0.6 box is then a duplicate;
    # the class-1 box never matches a class-0 object
    assert tp[1, 0] and not tp[0, 0] and not tp[2].any()
    assert not tp[1, -1]  # IoU 0.9 < 0.95


def test_read_yolo_labels(tmp_path: Path) -> None:
    f = tmp_path / "a.txt"
    f.write_text("1 0.5 0.5 0.2 0.4\n\n")
    boxes = read_yolo_labels(f, 100, 50)
    assert boxes.tolist() == [[1.0, 40.0, 15.0, 60.0, 35.0]]
    assert read_yolo_labels(tmp_path / "missing.txt", 10, 10).shape == (0, 5)
    f.write_text("0 0.5 x 0.2 0.4\n")
    with pytest.raises(ValueError, match=r"a\.txt:1"):
        read_yolo_labels(f, 10, 10)


def test_evaluate_counts_false_alarms_and_lists_hard_examples(tmp_path: Path) -> None:
    import cv2

    from sarbot.perception.evaluate import Sample, evaluate

    fire = np.array([[0, 10, 10, 40, 40]], dtype=float)  # class, x0, y0, x1, y1: 30 px a side
    cases = {
        "false_alarm": (np.zeros((0, 5)), [[1, 0.8, 0, 0, 20, 20]]),
        "found": (fire, [[0, 0.9, 10, 10, 40, 40]]),
        "missed": (fire, [[0, 0.2, 10, 10, 40, 40]]),  # only below the threshold
        "quiet": (np.zeros((0, 5)), [[0, 0.1, 0, 0, 20, 20]]),
        "stray": (fire, [[0, 0.9, 10, 10, 40, 40], [1, 0.7, 44, 44, 60, 60]]),  # found, plus a box on nothing
    }
    samples = []
    for name, (boxes, _) in cases.items():
        path = tmp_path / f"{name}.jpg"
        cv2.imwrite(str(path), np.full((64, 64, 3), 40, np.uint8))
        samples.append(Sample(path, boxes))
    preds = {tmp_path / f"{n}.jpg": np.array(p, dtype=float).reshape(-1, 6) for n, (_, p) in cases.items()}
    order = iter(samples)

    def predict(rgb: np.ndarray) -> np.ndarray:
        assert rgb.shape == (64, 64, 3)
        return preds[next(order).image]

    res = evaluate(samples, predict, {0: "fire", 1: "smoke"}, conf_threshold=0.35)
    assert (res.empty_frames, res.false_alarm_rate) == (2, 0.5)
    assert (res.fire_frames, res.fire_detection_rate) == (3, pytest.approx(2 / 3))
    assert [p.stem for p in res.hard_examples] == ["false_alarm", "missed", "stray"]


def test_confusion_counts_pair_boxes_by_overlap_whatever_their_class() -> None:
    from sarbot.perception.evaluate import confusion_counts

    truth = np.array([[0, 0, 0, 10, 10], [1, 20, 20, 30, 30], [0, 50, 50, 60, 60]], dtype=float)
    pred = np.array(
        [
            [0, 0.9, 0, 0, 10, 10],  # fire on the fire
            [0, 0.8, 20, 20, 30, 31],  # fire on the smoke
            [1, 0.7, 80, 80, 90, 90],  # smoke on nothing
        ]
    )
    m = confusion_counts(pred, truth, [0, 1])
    # rows predicted (fire, smoke, background), columns true
    assert m.tolist() == [[1, 1, 0], [0, 0, 1], [1, 0, 0]]
    assert confusion_counts(np.zeros((0, 6)), truth, [0, 1])[2].tolist() == [2, 1, 0]


def test_evaluate_names_unreadable_images_and_keeps_the_rest(tmp_path: Path) -> None:
    import cv2

    from sarbot.perception.evaluate import evaluate, load_split

    (tmp_path / "images" / "val").mkdir(parents=True)
    (tmp_path / "labels" / "val").mkdir(parents=True)
    cv2.imwrite(str(tmp_path / "images" / "val" / "ok.png"), np.full((32, 32, 3), 50, np.uint8))
    (tmp_path / "labels" / "val" / "ok.txt").write_text("0 0.5 0.5 0.5 0.5\n")
    _, jpg = cv2.imencode(".jpg", np.full((32, 32, 3), 50, np.uint8))
    (tmp_path / "images" / "val" / "cut.jpg").write_bytes(jpg.tobytes()[:200])
    (tmp_path / "images" / "val" / "junk.png").write_text("no image")
    samples = load_split(tmp_path / "images" / "val")
    assert [s.image.name for s in samples] == ["cut.jpg", "junk.png", "ok.png"]
    res = evaluate(samples, lambda rgb: np.array([[0, 0.9, 8, 8, 24, 24]]), {0: "fire"}, conf_threshold=0.35)
    assert res.images == 1 and sorted(p.name for p, _ in res.unreadable) == ["cut.jpg", "junk.png"]
    assert res.classes[0].ap50 == 1.0 and res.confusion.tolist() == [[1, 0], [0, 0]]
    rec, prec = res.pr_curves["fire"]
    assert rec.tolist() == [1.0] and prec.tolist() == [1.0]


def test_a_bad_label_in_a_split_names_its_file_and_line(tmp_path: Path) -> None:
    import cv2

    from sarbot.perception.datasets import DatasetError
    from sarbot.perception.evaluate import load_split

    (tmp_path / "images" / "val").mkdir(parents=True)
    (tmp_path / "labels" / "val").mkdir(parents=True)
    cv2.imwrite(str(tmp_path / "images" / "val" / "a.png"), np.zeros((8, 8, 3), np.uint8))
    (tmp_path / "labels" / "val" / "a.txt").write_text("0 0.5 0.5 0.5 0.5\n0 0.5 0.5 -1 0.5\n")
    with pytest.raises(DatasetError, match=r"a\.txt:2: box size"):
        load_split(tmp_path / "images" / "val")

"""Detector evaluation on a YOLO-format split: mAP50, mAP50-95, precision and recall (``sarbot eval-detector``).

Average precision follows COCO: detections of a class ranked by score are matched greedily to unused
ground-truth boxes at each IoU threshold (0.50:0.05:0.95); AP is the mean of the monotone precision envelope at
101 recall points. Precision and recall are reported at the detector's confidence threshold (what the robot runs
with) at IoU 0.5. Beyond the benchmark metrics, the frame-level figures the mission depends on: the share of
visible fires of at least ``min_side_px`` detected (IoU >= 0.5), and the share of frames with no fire or smoke in
which anything is reported (false-alarm frames).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IOU_THRESHOLDS = np.round(np.arange(0.5, 0.96, 0.05), 2)
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")


@dataclass(frozen=True, slots=True)
class Sample:
    image: Path
    boxes: FloatArray  # (M, 5): class, x0, y0, x1, y1 in pixels


def box_iou(a: FloatArray, b: FloatArray) -> FloatArray:
    """IoU matrix between (N, 4) and (M, 4) boxes (x0, y0, x1, y1)."""
    ix0 = np.maximum(a[:, None, 0], b[None, :, 0])
    iy0 = np.maximum(a[:, None, 1], b[None, :, 1])
    ix1 = np.minimum(a[:, None, 2], b[None, :, 2])
    iy1 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(ix1 - ix0, 0, None) * np.clip(iy1 - iy0, 0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    return np.asarray(inter / np.maximum(area_a[:, None] + area_b[None, :] - inter, 1e-12), dtype=np.float64)


def read_yolo_labels(path: Path, width_px: int, height_px: int) -> FloatArray:
    """A YOLO label file as (M, 5) pixel boxes; a missing file is an image with no objects. Lines that are not
    ``class cx cy w h`` raise ValueError naming the file and line."""
    if not path.is_file():
        return np.zeros((0, 5))
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        parts = line.split()
        try:
            c, cx, cy, w, h = (float(v) for v in parts[:5])
        except ValueError:
            raise ValueError(f"{path}:{n}: expected 'class cx cy w h', got {line!r}") from None
        if len(parts) != 5:
            raise ValueError(f"{path}:{n}: expected 5 fields, got {len(parts)}")
        rows.append(
            [c, (cx - w / 2) * width_px, (cy - h / 2) * height_px, (cx + w / 2) * width_px, (cy + h / 2) * height_px]
        )
    return np.asarray(rows, dtype=np.float64).reshape(-1, 5)


def load_split(images_dir: Path) -> list[Sample]:
    """Images of a YOLO split (``.../images/<split>``) with their labels (``.../labels/<split>``)."""
    if not images_dir.is_dir():
        raise FileNotFoundError(f"{images_dir}: no such image folder")
    labels_dir = Path(str(images_dir).replace(f"{Path('/images/')}", f"{Path('/labels/')}", 1))
    if labels_dir == images_dir:
        labels_dir = images_dir.parent.parent / "labels" / images_dir.name
    out = []
    for img in sorted(p for p in images_dir.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES):
        head = cv2.imread(str(img), cv2.IMREAD_UNCHANGED)
        if head is None:
            continue
        h, w = head.shape[:2]
        out.append(Sample(img, read_yolo_labels(labels_dir / f"{img.stem}.txt", w, h)))
    return out


def average_precision(recall: FloatArray, precision: FloatArray) -> float:
    """COCO's 101-point AP: the mean over r = 0, 0.01, ..., 1 of the best precision at recall >= r (0 where the
    recall is never reached). ``recall`` is non-decreasing (detections by descending score)."""
    if len(recall) == 0:
        return 0.0
    envelope = np.flip(np.maximum.accumulate(np.flip(np.asarray(precision, dtype=np.float64))))
    idx = np.searchsorted(np.asarray(recall, dtype=np.float64), np.linspace(0, 1, 101) - 1e-12, side="left")
    padded = np.concatenate([envelope, [0.0]])
    return float(np.mean(padded[idx]))


def match_tp(pred: FloatArray, truth: FloatArray, iou_thresholds: FloatArray = IOU_THRESHOLDS) -> npt.NDArray[np.bool_]:
    """(N, T) true-positive flags of predictions (N, 6: class, score, box) against truth (M, 5) of one image:
    by descending score, each prediction takes the best-overlapping unused box of its class."""
    tp = np.zeros((len(pred), len(iou_thresholds)), dtype=bool)
    if len(pred) == 0 or len(truth) == 0:
        return tp
    iou = box_iou(pred[:, 2:6], truth[:, 1:5])
    same = pred[:, None, 0] == truth[None, :, 0]
    iou = np.where(same, iou, 0.0)
    order = np.argsort(-pred[:, 1], kind="stable")
    for t, thr in enumerate(iou_thresholds):
        used = np.zeros(len(truth), dtype=bool)
        for i in order:
            cand = np.where(~used & (iou[i] >= thr), iou[i], -1.0)
            j = int(np.argmax(cand))
            if cand[j] >= 0:
                used[j] = True
                tp[i, t] = True
    return tp


@dataclass(frozen=True, slots=True)
class ClassMetrics:
    name: str
    instances: int
    ap50: float
    ap50_95: float
    precision: float
    recall: float


@dataclass(frozen=True, slots=True)
class EvalResult:
    images: int
    classes: list[ClassMetrics]
    fire_detection_rate: float | None  # visible fires >= min_side_px detected at IoU 0.5
    fire_frames: int
    false_alarm_rate: float | None  # frames without fire/smoke in which something was reported
    empty_frames: int
    ms_per_image: float
    # images with a confident detection that matches no box (at IoU 0.5) or a visible fire left undetected: what
    # hard-example mining feeds back into training
    hard_examples: list[Path] = field(default_factory=list)

    @property
    def map50(self) -> float:
        return float(np.mean([c.ap50 for c in self.classes])) if self.classes else 0.0

    @property
    def map50_95(self) -> float:
        return float(np.mean([c.ap50_95 for c in self.classes])) if self.classes else 0.0

    @property
    def precision(self) -> float:
        return float(np.mean([c.precision for c in self.classes])) if self.classes else 0.0

    @property
    def recall(self) -> float:
        return float(np.mean([c.recall for c in self.classes])) if self.classes else 0.0


def evaluate(
    samples: Sequence[Sample],
    predict: Callable[[npt.NDArray[np.uint8]], FloatArray],
    names: dict[int, str],
    conf_threshold: float,
    min_side_px: float = 20.0,
    fire_class: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> EvalResult:
    """Run ``predict`` (RGB -> (N, 6) class, score, x0, y0, x1, y1; scored down to a low threshold so the
    precision-recall curve is complete) over ``samples`` and score it."""
    import time

    stats: list[tuple[FloatArray, npt.NDArray[np.bool_]]] = []
    truth_classes: list[float] = []
    fires_seen = fires_found = empty = false_alarm = 0
    hard_examples: list[Path] = []
    t_total = 0.0
    for k, s in enumerate(samples):
        bgr = cv2.imread(str(s.image), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"{s.image}: cannot read the image")
        rgb = np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)
        t0 = time.perf_counter()
        pred = predict(rgb)
        t_total += time.perf_counter() - t0
        tp = match_tp(pred, s.boxes)
        stats.append((pred, tp))
        truth_classes.extend(s.boxes[:, 0].tolist())
        sure = pred[:, 1] >= conf_threshold if len(pred) else np.zeros(0, dtype=bool)
        confident = pred[sure] if len(pred) else pred
        hard = bool(np.any(~tp[sure, 0])) if len(pred) else False
        if len(s.boxes) == 0:
            empty += 1
            false_alarm += int(len(confident) > 0)
        fires = s.boxes[s.boxes[:, 0] == fire_class]
        big = fires[np.minimum(fires[:, 3] - fires[:, 1], fires[:, 4] - fires[:, 2]) >= min_side_px]
        if len(big):
            fires_seen += len(big)
            cf = confident[confident[:, 0] == fire_class] if len(confident) else confident
            found = int(np.sum(box_iou(big[:, 1:5], cf[:, 2:6]).max(axis=1) >= 0.5)) if len(cf) else 0
            fires_found += found
            hard = hard or found < len(big)
        if hard:
            hard_examples.append(s.image)
        if progress is not None:
            progress(k + 1, len(samples))
    all_pred = np.concatenate([p for p, _ in stats]) if stats else np.zeros((0, 6))
    all_tp = np.concatenate([t for _, t in stats]) if stats else np.zeros((0, len(IOU_THRESHOLDS)), dtype=bool)
    tc = np.asarray(truth_classes)
    classes = []
    for cid, name in sorted(names.items()):
        n_gt = int(np.sum(tc == cid))
        sel = all_pred[:, 0] == cid if len(all_pred) else np.zeros(0, dtype=bool)
        scores, tps = all_pred[sel, 1], all_tp[sel]
        order = np.argsort(-scores, kind="stable")
        scores, tps = scores[order], tps[order]
        if n_gt == 0:
            classes.append(ClassMetrics(name, 0, 0.0, 0.0, 0.0, 0.0))
            continue
        ctp = np.cumsum(tps, axis=0).astype(np.float64)
        cfp = np.cumsum(~tps, axis=0).astype(np.float64)
        aps = []
        for t in range(len(IOU_THRESHOLDS)):
            rec = ctp[:, t] / n_gt if len(ctp) else np.zeros(0)
            prec = ctp[:, t] / np.maximum(ctp[:, t] + cfp[:, t], 1e-12) if len(ctp) else np.zeros(0)
            aps.append(average_precision(rec, prec))
        at = scores >= conf_threshold
        n_tp = float(tps[at, 0].sum()) if len(tps) else 0.0
        n_det = float(at.sum())
        classes.append(
            ClassMetrics(name, n_gt, aps[0], float(np.mean(aps)), n_tp / n_det if n_det else 0.0, n_tp / n_gt)
        )
    return EvalResult(
        len(samples),
        classes,
        fires_found / fires_seen if fires_seen else None,
        fires_seen,
        false_alarm / empty if empty else None,
        empty,
        1000.0 * t_total / max(len(samples), 1),
        hard_examples,
    )

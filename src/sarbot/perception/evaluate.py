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

import numpy as np
import numpy.typing as npt

from sarbot.perception.datasets import IMAGE_SUFFIXES, labels_for, read_image, read_label_file

FloatArray = npt.NDArray[np.float64]
IOU_THRESHOLDS = np.round(np.arange(0.5, 0.96, 0.05), 2)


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


def read_yolo_labels(path: Path, width_px: int, height_px: int, n_classes: int | None = None) -> FloatArray:
    """A YOLO label file as (M, 5) pixel boxes; a missing file is an image with no objects. A line that is not
    ``class cx cy w h`` with finite numbers and a positive size (and, given ``n_classes``, a known class) raises
    :class:`~sarbot.perception.datasets.DatasetError` (a ValueError) naming the file and line."""
    if not path.is_file():
        return np.zeros((0, 5))
    rows = [
        [c, (cx - w / 2) * width_px, (cy - h / 2) * height_px, (cx + w / 2) * width_px, (cy + h / 2) * height_px]
        for c, cx, cy, w, h in read_label_file(path, n_classes if n_classes is not None else 1_000_000)
    ]
    return np.asarray(rows, dtype=np.float64).reshape(-1, 5)


def load_split(images_dir: Path, n_classes: int | None = None) -> list[Sample]:
    """Images of a YOLO split (``.../images/<split>``) with their labels (``.../labels/<split>``). The image size
    comes from the file's header; an image whose header cannot be read still becomes a sample, and
    :func:`evaluate` names it as unreadable."""
    from PIL import Image, UnidentifiedImageError

    if not images_dir.is_dir():
        raise FileNotFoundError(f"{images_dir}: no such image folder")
    labels_dir = labels_for(images_dir)
    out = []
    for img in sorted(p for p in images_dir.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES):
        try:
            with Image.open(img) as im:
                w, h = im.size
        except (UnidentifiedImageError, OSError):
            out.append(Sample(img, np.zeros((0, 5))))
            continue
        out.append(Sample(img, read_yolo_labels(labels_dir / f"{img.stem}.txt", w, h, n_classes)))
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
    unreadable: list[tuple[Path, str]] = field(default_factory=list)  # images that could not be decoded, and why
    # per class name: (recall, precision) over the detections by descending score, at IoU 0.5
    pr_curves: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    # (C + 1, C + 1) counts at the confidence threshold and IoU 0.5: rows predicted class, columns true class;
    # the last row and column are the background (a missed object; a box on nothing)
    confusion: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros((1, 1), dtype=np.int64))

    def _mean(self, attr: str) -> float:
        """The mean over the classes that have objects in the split (as ultralytics averages)."""
        present = [getattr(c, attr) for c in self.classes if c.instances > 0]
        return float(np.mean(present)) if present else 0.0

    @property
    def map50(self) -> float:
        return self._mean("ap50")

    @property
    def map50_95(self) -> float:
        return self._mean("ap50_95")

    @property
    def precision(self) -> float:
        return self._mean("precision")

    @property
    def recall(self) -> float:
        return self._mean("recall")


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
    unreadable: list[tuple[Path, str]] = []
    ids = sorted(names)
    confusion = np.zeros((len(ids) + 1, len(ids) + 1), dtype=np.int64)
    t_total = 0.0
    for k, s in enumerate(samples):
        try:
            rgb = read_image(s.image)
        except ValueError as exc:
            unreadable.append((s.image, str(exc)))
            continue
        t0 = time.perf_counter()
        pred = predict(rgb)
        t_total += time.perf_counter() - t0
        tp = match_tp(pred, s.boxes)
        stats.append((pred, tp))
        truth_classes.extend(s.boxes[:, 0].tolist())
        sure = pred[:, 1] >= conf_threshold if len(pred) else np.zeros(0, dtype=bool)
        confident = pred[sure] if len(pred) else pred
        confusion += confusion_counts(confident, s.boxes, ids)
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
    curves: dict[str, tuple[FloatArray, FloatArray]] = {}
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
            if t == 0:
                curves[name] = (rec, prec)
        at = scores >= conf_threshold
        n_tp = float(tps[at, 0].sum()) if len(tps) else 0.0
        n_det = float(at.sum())
        classes.append(
            ClassMetrics(name, n_gt, aps[0], float(np.mean(aps)), n_tp / n_det if n_det else 0.0, n_tp / n_gt)
        )
    return EvalResult(
        len(samples) - len(unreadable),
        classes,
        fires_found / fires_seen if fires_seen else None,
        fires_seen,
        false_alarm / empty if empty else None,
        empty,
        1000.0 * t_total / max(len(samples) - len(unreadable), 1),
        hard_examples,
        unreadable,
        curves,
        confusion,
    )


def confusion_counts(
    pred: FloatArray, truth: FloatArray, ids: Sequence[int], iou: float = 0.5
) -> npt.NDArray[np.int64]:
    """One image's confusion counts (as :attr:`EvalResult.confusion`): predictions (N, 6) and true boxes (M, 5)
    paired greedily by IoU (>= ``iou``, whatever their classes), the highest IoU first."""
    index = {c: k for k, c in enumerate(ids)}
    bg = len(ids)
    out = np.zeros((bg + 1, bg + 1), dtype=np.int64)
    used_p: set[int] = set()
    used_t: set[int] = set()
    if len(pred) and len(truth):
        m = box_iou(pred[:, 2:6], truth[:, 1:5])
        for i, j in zip(*np.unravel_index(np.argsort(-m, axis=None, kind="stable"), m.shape), strict=True):
            if m[i, j] < iou:
                break
            if i in used_p or j in used_t:
                continue
            used_p.add(int(i))
            used_t.add(int(j))
            out[index.get(int(pred[i, 0]), bg), index.get(int(truth[j, 0]), bg)] += 1
    for i in range(len(pred)):
        if i not in used_p:
            out[index.get(int(pred[i, 0]), bg), bg] += 1
    for j in range(len(truth)):
        if j not in used_t:
            out[bg, index.get(int(truth[j, 0]), bg)] += 1
    return out

"""YOLOv8 object detection with ONNX Runtime (fire and smoke).

A YOLOv8 ONNX export takes a letterboxed RGB image (1, 3, H, W; S x S for a static export) scaled to 0..1 and
returns (1, 4 + C, N): for each of N anchor points a box centre/size in input pixels and C class scores (already
sigmoid; no objectness in v8). :func:`letterbox` and :func:`decode` are the pure kernels (resize keeping the
aspect ratio and pad with grey 114; score threshold, per-class non-maximum suppression via OpenCV, boxes mapped
back to the original image); :class:`YoloDetector` wraps a session, reading the class names and input size from
the model's metadata (ultralytics writes ``names`` and ``imgsz``). Class names map onto hazard kinds (``fire``,
``smoke``) through a configurable table, so a model trained on another dataset's names (``flame``) works too.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from sarbot.core.messages import Detection, HazardKind

DEFAULT_MODEL = "fire_smoke_yolov8n.onnx"
DEFAULT_CLASS_MAP: dict[str, HazardKind] = {"fire": "fire", "flame": "fire", "smoke": "smoke"}


class ModelError(ValueError):
    """A detector model that cannot be used; the message names the file."""


@dataclass(frozen=True, slots=True)
class Letterbox:
    """How an image was fitted into the network input: input = original * scale + pad."""

    scale: float
    pad_x: float
    pad_y: float


def letterbox(
    rgb: npt.NDArray[np.uint8], size: int, stride: int | None = None
) -> tuple[npt.NDArray[np.float32], Letterbox]:
    """(1, 3, H, W) float32 in 0..1, and the transform. The image keeps its aspect ratio (its longer side to
    ``size``), centred on grey: in a size x size square, or, with ``stride`` (a model with a dynamic input), in the
    smallest rectangle of multiples of the stride that holds it (ultralytics' predict: a 640 x 480 frame goes in as
    320 x 256, a fifth less work than the square)."""
    h, w = rgb.shape[:2]
    scale = min(size / w, size / h)
    nw, nh = round(w * scale), round(h * scale)
    resized = cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_LINEAR) if (nw, nh) != (w, h) else rgb
    cw, ch = (size, size) if stride is None else (-(-nw // stride) * stride, -(-nh // stride) * stride)
    pad_x, pad_y = (cw - nw) / 2.0, (ch - nh) / 2.0
    top, left = round(pad_y - 0.1), round(pad_x - 0.1)  # ultralytics' rounding of odd paddings
    canvas = np.full((ch, cw, 3), 114, dtype=np.uint8)
    canvas[top : top + nh, left : left + nw] = resized
    blob = canvas.transpose(2, 0, 1)[None].astype(np.float32) / np.float32(255.0)
    return np.ascontiguousarray(blob), Letterbox(scale, float(left), float(top))


@dataclass(frozen=True, slots=True)
class RawDetection:
    class_id: int
    score: float
    box_px: tuple[float, float, float, float]  # x0, y0, x1, y1 in the original image


def decode(
    output: npt.NDArray[np.float32],
    lb: Letterbox,
    width_px: int,
    height_px: int,
    conf_threshold: float = 0.25,
    iou_threshold: float = 0.45,
) -> list[RawDetection]:
    """Boxes above ``conf_threshold`` after per-class NMS, in original-image pixels, best first."""
    pred = output[0] if output.ndim == 3 else output
    if pred.shape[0] < 5:
        raise ValueError(f"expected (4 + classes, N) predictions, got shape {output.shape}")
    scores_all = pred[4:]
    cls = np.argmax(scores_all, axis=0)
    score = scores_all[cls, np.arange(pred.shape[1])]
    keep = score >= conf_threshold
    if not np.any(keep):
        return []
    cx, cy, bw, bh = pred[0, keep], pred[1, keep], pred[2, keep], pred[3, keep]
    cls, score = cls[keep], score[keep]
    x0 = np.clip((cx - bw / 2 - lb.pad_x) / lb.scale, 0, width_px)
    y0 = np.clip((cy - bh / 2 - lb.pad_y) / lb.scale, 0, height_px)
    x1 = np.clip((cx + bw / 2 - lb.pad_x) / lb.scale, 0, width_px)
    y1 = np.clip((cy + bh / 2 - lb.pad_y) / lb.scale, 0, height_px)
    xywh = np.stack([x0, y0, x1 - x0, y1 - y0], axis=1).astype(np.float64)
    idx = cv2.dnn.NMSBoxesBatched(
        xywh.tolist(), score.astype(float).tolist(), cls.astype(int).tolist(), 0.0, iou_threshold
    )
    order = sorted((int(i) for i in np.asarray(idx).reshape(-1)), key=lambda i: -float(score[i]))
    return [
        RawDetection(int(cls[i]), float(score[i]), (float(x0[i]), float(y0[i]), float(x1[i]), float(y1[i])))
        for i in order
    ]


def _metadata_names(meta: Mapping[str, str], source: str) -> dict[int, str]:
    text = meta.get("names")
    if text is None:
        raise ModelError(f"{source}: the model's metadata has no class 'names' (export it with ultralytics)")
    try:
        names = ast.literal_eval(text)
    except (ValueError, SyntaxError) as exc:
        raise ModelError(f"{source}: cannot read the class names in its metadata: {text!r}") from exc
    if isinstance(names, list):
        names = dict(enumerate(names))
    return {int(k): str(v) for k, v in names.items()}


def _metadata_imgsz(meta: Mapping[str, str], input_shape: list[Any]) -> int:
    if "imgsz" in meta:
        size = ast.literal_eval(meta["imgsz"])
        return int(size[0] if isinstance(size, list | tuple) else size)
    side = input_shape[-1]
    return int(side) if isinstance(side, int) else 640


def default_model_path() -> Path:
    return Path(str(resources.files("sarbot.perception") / "models" / DEFAULT_MODEL))


class YoloDetector:
    """A YOLOv8 ONNX model on ONNX Runtime (CPU). ``threads`` caps the intra-op threads (1 keeps runs
    reproducible and leaves the other core to the simulator). ``kind_conf``: a higher score threshold for some
    hazard kinds (each class's own operating point on its precision-recall curve) in :meth:`detect`."""

    def __init__(
        self,
        model_path: str | Path | None = None,
        conf_threshold: float = 0.35,
        iou_threshold: float = 0.45,
        class_map: Mapping[str, HazardKind] | None = None,
        threads: int = 1,
        require_hazard_classes: bool = True,
        kind_conf: Mapping[HazardKind, float] | None = None,
        imgsz: int | None = None,
    ) -> None:
        import onnxruntime as ort

        path = Path(model_path) if model_path is not None else default_model_path()
        if not path.is_file():
            raise ModelError(f"{path}: detector model not found")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types for unreadable models
            raise ModelError(f"{path}: not a readable ONNX model: {exc}") from exc
        meta = self.session.get_modelmeta().custom_metadata_map
        self.path = path
        self.names = _metadata_names(meta, str(path))
        inp = self.session.get_inputs()[0]
        self.input_name = inp.name
        shape = list(inp.shape)
        if len(shape) != 4 or (isinstance(shape[1], int) and shape[1] != 3):
            raise ModelError(f"{path}: not an image detector (input {inp.name} has shape {shape}, not N x 3 x H x W)")
        outputs = self.session.get_outputs()
        out_shape = list(outputs[0].shape) if outputs else []
        if len(out_shape) != 3 or (isinstance(out_shape[1], int) and out_shape[1] != 4 + len(self.names)):
            raise ModelError(
                f"{path}: not a YOLOv8 detector: output {out_shape} is not (1, 4 + {len(self.names)} classes, N)"
            )
        self.imgsz = _metadata_imgsz(meta, shape)
        static = isinstance(shape[-1], int) and shape[-1] > 0
        # a dynamic input takes each image in its own smallest rectangle (multiples of the model's stride)
        stride = meta.get("stride", "32")
        self.stride: int | None = None if static else (int(stride) if stride.isdigit() and int(stride) > 0 else 32)
        if imgsz is not None and imgsz != self.imgsz:
            if static:
                raise ModelError(
                    f"{path}: the model takes a fixed {shape[-1]} px input; --imgsz {imgsz} cannot be used"
                )
            self.imgsz = imgsz
        cmap = dict(DEFAULT_CLASS_MAP if class_map is None else class_map)
        self.kind_of: dict[int, HazardKind] = {k: cmap[n] for k, n in self.names.items() if n in cmap}
        if not self.kind_of and require_hazard_classes:
            some = sorted(self.names.values())
            listed = ", ".join(some[:8]) + (f", ... ({len(some)} in all)" if len(some) > 8 else "")
            raise ModelError(
                f"{path}: none of the model's classes ({listed}) maps to fire or smoke; set perception.yolo.class_map"
            )
        self.conf_threshold, self.iou_threshold = conf_threshold, iou_threshold
        self.kind_conf = dict(kind_conf or {})
        # the terms the weights come with (the shipped model: AGPL-3.0, CC BY photos to credit), as its metadata says
        self.licence: str | None = meta.get("license")
        self.attribution: str | None = meta.get("attribution")

    def raw(self, rgb: npt.NDArray[np.uint8]) -> list[RawDetection]:
        """All classes' detections (used by ``eval-detector``); [] for frames that are not HxWx3 uint8 or are
        uniform (see :func:`~sarbot.perception.detectors.valid_frame`)."""
        from sarbot.perception.detectors import valid_frame

        if not valid_frame(rgb):
            return []
        blob, lb = letterbox(rgb, self.imgsz, self.stride)
        (out,) = self.session.run(None, {self.input_name: blob})
        return decode(np.asarray(out), lb, rgb.shape[1], rgb.shape[0], self.conf_threshold, self.iou_threshold)

    def detect(self, rgb: npt.NDArray[np.uint8], stamp_s: float = 0.0) -> list[Detection]:
        """Fire/smoke detections with box, box centre and score (area = box area in pixels)."""
        out = []
        for r in self.raw(rgb):
            kind = self.kind_of.get(r.class_id)
            if kind is None or r.score < self.kind_conf.get(kind, 0.0):
                continue
            x0, y0, x1, y1 = (
                math.floor(r.box_px[0]),
                math.floor(r.box_px[1]),
                math.ceil(r.box_px[2]),
                math.ceil(r.box_px[3]),
            )
            if x1 <= x0 or y1 <= y0:
                continue
            out.append(
                Detection(
                    kind,
                    (x0, y0, x1, y1),
                    ((r.box_px[0] + r.box_px[2]) / 2, (r.box_px[1] + r.box_px[3]) / 2),
                    r.score,
                    (x1 - x0) * (y1 - y0),
                    stamp_s,
                )
            )
        return out

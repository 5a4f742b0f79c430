"""Fire/smoke detectors behind one registry (``perception.fire_detector``).

- ``yolo`` (default): the shipped YOLOv8n ONNX model (:mod:`sarbot.perception.yolo`), classes fire and smoke.
- ``hsv``: the flame-colour fallback of the reference's "paper mode" (:func:`detect_fire_hsv`), fire only.

A detector takes an RGB frame and returns :class:`Detection` objects of kind ``fire`` or ``smoke``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from sarbot.core.messages import Detection, HazardKind
from sarbot.core.registry import Registry
from sarbot.perception.detectors import BlobParams, detect_fire_hsv


class FireDetector(Protocol):
    def detect(self, rgb: npt.NDArray[np.uint8], stamp_s: float = 0.0) -> list[Detection]: ...


@dataclass(frozen=True, slots=True)
class FireDetectorParams:
    min_area_px: int = 300
    model_path: str | None = None  # None: the model shipped in the package
    conf_threshold: float = 0.35
    iou_threshold: float = 0.45
    threads: int = 1
    smoke_conf_threshold: float | None = None  # a learned detector's own threshold for smoke (None: conf_threshold)


_DETECTORS: Registry[Callable[[FireDetectorParams], FireDetector]] = Registry("fire detector")
register_fire_detector = _DETECTORS.register  # a factory: FireDetectorParams -> FireDetector


class HsvFireDetector:
    def __init__(self, min_area_px: int) -> None:
        self.blob = BlobParams(min_area_px=min_area_px)

    def detect(self, rgb: npt.NDArray[np.uint8], stamp_s: float = 0.0) -> list[Detection]:
        return detect_fire_hsv(rgb, self.blob, stamp_s)


@register_fire_detector("hsv")
def _hsv(p: FireDetectorParams) -> FireDetector:
    return HsvFireDetector(p.min_area_px)


@register_fire_detector("yolo")
def _yolo(p: FireDetectorParams) -> FireDetector:
    from sarbot.perception.yolo import YoloDetector

    kind_conf: dict[HazardKind, float] = {} if p.smoke_conf_threshold is None else {"smoke": p.smoke_conf_threshold}
    return YoloDetector(p.model_path, p.conf_threshold, p.iou_threshold, threads=p.threads, kind_conf=kind_conf)


def fire_detector_names() -> list[str]:
    return _DETECTORS.names()


def make_fire_detector(name: str, params: FireDetectorParams) -> FireDetector:
    return _DETECTORS.get(name)(params)

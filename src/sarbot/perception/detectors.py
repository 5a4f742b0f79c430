"""Colour detectors (OpenCV). Victims: the reference's HSV range (Algorithm 1 step 3), with morphological clean-up
and every blob reported (two victims in one frame stay two). Fire: an HSV flame-colour detector, the fallback of
the reference's "paper mode" until the YOLOv8 model is trained (bright, saturated red-to-yellow pixels).

Images are RGB uint8 (``Image.rgb``); OpenCV's hue runs 0..180.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from sarbot.core.messages import Detection, HazardKind

VICTIM_HSV_LOW = (100, 100, 50)
VICTIM_HSV_HIGH = (130, 255, 255)


@dataclass(frozen=True, slots=True)
class BlobParams:
    min_area_px: int = 400
    open_px: int = 3
    close_px: int = 5


def valid_frame(rgb: npt.NDArray[np.uint8]) -> bool:
    """An HxWx3 uint8 frame with something in it: a uniform frame (a black or saturated white camera, a lens
    covered) holds nothing to detect, and a learned detector may still fire on it (all white looks like haze)."""
    if not (rgb.ndim == 3 and rgb.shape[2] == 3 and rgb.dtype == np.uint8 and rgb.shape[0] >= 8 and rgb.shape[1] >= 8):
        return False
    sample = rgb[::8, ::8]
    return int(sample.max()) - int(sample.min()) >= 12


def blobs(
    mask: npt.NDArray[np.uint8],
    kind: HazardKind,
    params: BlobParams,
    stamp_s: float = 0.0,
    score_of: npt.NDArray[np.float32] | None = None,
) -> list[Detection]:
    """Connected regions of a binary mask (after opening and closing) at least ``min_area_px`` large."""
    k_open = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (params.open_px, params.open_px))
    k_close = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (params.close_px, params.close_px))
    m = cv2.morphologyEx(mask, cv2.MORPH_OPEN, k_open)
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, k_close)
    n, labels, stats, cents = cv2.connectedComponentsWithStats(m, connectivity=8)
    out = []
    for k in range(1, n):
        x, y, w, h, area = (int(v) for v in stats[k])
        if area < params.min_area_px:
            continue
        score = 1.0 if score_of is None else float(score_of[labels == k].mean())
        out.append(
            Detection(kind, (x, y, x + w, y + h), (float(cents[k, 0]), float(cents[k, 1])), score, area, stamp_s)
        )
    out.sort(key=lambda d: -d.area_px)
    return out


def victim_mask(rgb: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    return np.asarray(cv2.inRange(hsv, VICTIM_HSV_LOW, VICTIM_HSV_HIGH), dtype=np.uint8)


def detect_victims(
    rgb: npt.NDArray[np.uint8], params: BlobParams | None = None, stamp_s: float = 0.0
) -> list[Detection]:
    """Every blue blob in the reference's HSV range; its pixel area is the reference's "confidence"."""
    if not valid_frame(rgb):
        return []
    return blobs(victim_mask(rgb), "victim", params or BlobParams(), stamp_s)


def fire_mask(rgb: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    warm = (hsv[..., 0] <= 35) | (hsv[..., 0] >= 170)
    bright = hsv[..., 2] >= 150
    saturated = hsv[..., 1] >= 130  # skin (about 100) is warm and bright too, but paler
    r, b = rgb[..., 0].astype(np.int16), rgb[..., 2].astype(np.int16)
    return np.asarray((warm & bright & saturated & (r - b > 60)) * 255, dtype=np.uint8)


def detect_fire_hsv(
    rgb: npt.NDArray[np.uint8], params: BlobParams | None = None, stamp_s: float = 0.0
) -> list[Detection]:
    if not valid_frame(rgb):
        return []
    # flame bands of different colours come apart in the mask: a wide closing joins one fire's pieces
    p = params or BlobParams(min_area_px=300)
    return blobs(fire_mask(rgb), "fire", BlobParams(p.min_area_px, p.open_px, max(p.close_px, 41)), stamp_s)

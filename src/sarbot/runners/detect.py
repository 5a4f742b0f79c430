"""``sarbot detect``: the fire and smoke detector on anyone's photos and videos, as ``yolo predict`` does.

Inputs are image files, folders (their images and videos, sorted, not recursive) and videos (anything OpenCV's
``VideoCapture`` opens). Every image or frame gets one pass of the detector; the annotated image (or frame) is
written to the output folder, and every box goes to one JSON Lines file, ``detections.jsonl``: ``{"file",
"frame", "class", "confidence", "box": [x0, y0, x1, y1]}`` in pixels (``frame`` is null for a still image). An
image that cannot be decoded, or is truncated, is named and counted, never skipped silently; a video that cannot
be opened likewise.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from sarbot.core.atomic import atomic_write_bytes, atomic_write_text
from sarbot.perception.datasets import IMAGE_SUFFIXES, read_image
from sarbot.perception.yolo import RawDetection, YoloDetector

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg")
COLOURS_BGR = [(0, 80, 255), (160, 160, 160), (255, 120, 40), (60, 200, 60), (200, 60, 200)]


class InputError(ValueError):
    """A path given to ``detect`` that does not exist or holds no image or video."""


@dataclass
class DetectSummary:
    images: int = 0
    frames: int = 0  # video frames analysed
    detections: dict[str, int] = field(default_factory=dict)  # per class name
    unreadable: list[tuple[str, str]] = field(default_factory=list)  # (path, why)
    files_with_detections: int = 0
    written: list[Path] = field(default_factory=list)


def collect_inputs(paths: Sequence[Path]) -> list[Path]:
    """The files to analyse: each file as given, each folder's images and videos (sorted). A path that does not
    exist, or a folder with nothing to analyse, raises :class:`InputError` naming it."""
    out: list[Path] = []
    for p in paths:
        if p.is_dir():
            found = sorted(
                q for q in p.iterdir() if q.is_file() and q.suffix.lower() in IMAGE_SUFFIXES + VIDEO_SUFFIXES
            )
            if not found:
                raise InputError(f"{p}: no images or videos in this folder")
            out += found
        elif p.is_file():
            out.append(p)
        else:
            raise InputError(f"{p}: no such file or folder")
    return out


def annotate(rgb: npt.NDArray[np.uint8], dets: Sequence[RawDetection], names: dict[int, str]) -> npt.NDArray[np.uint8]:
    """The image (BGR, for writing) with each box and its label."""
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    thick = max(1, round(min(bgr.shape[:2]) / 300))
    for d in dets:
        colour = COLOURS_BGR[d.class_id % len(COLOURS_BGR)]
        x0, y0, x1, y1 = (round(v) for v in d.box_px)
        cv2.rectangle(bgr, (x0, y0), (x1, y1), colour, thick)
        label = f"{names.get(d.class_id, str(d.class_id))} {d.score:.2f}"
        (tw, th), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
        ty = max(y0, th + 4)
        cv2.rectangle(bgr, (x0, ty - th - 4), (x0 + tw + 4, ty), colour, -1)
        cv2.putText(bgr, label, (x0 + 2, ty - 3), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return np.asarray(bgr, dtype=np.uint8)


def _frames(path: Path, stride: int) -> Iterator[tuple[int, npt.NDArray[np.uint8]]]:
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # FFmpeg's own messages; the failure is reported here
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise ValueError("cannot be opened as a video")
        k = 0
        while True:
            ok, bgr = cap.read()
            if not ok:
                if k == 0:
                    raise ValueError("no frame could be decoded")
                return
            if k % stride == 0:
                yield k, np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
            k += 1
    finally:
        cap.release()


def _write_image(path: Path, bgr: npt.NDArray[np.uint8]) -> None:
    ok, buf = cv2.imencode(path.suffix, bgr)
    if not ok:
        raise OSError(f"{path}: cannot encode the annotated image")
    atomic_write_bytes(path, buf.tobytes())


def detect_files(
    detector: YoloDetector,
    files: Sequence[Path],
    out_dir: Path,
    save_images: bool = True,
    video_stride: int = 1,
    progress: Callable[[int, int, str], None] | None = None,
) -> DetectSummary:
    """Run ``detector`` over ``files`` (from :func:`collect_inputs`), writing annotated images or frames and
    ``detections.jsonl`` into ``out_dir``. Returns what was done; unreadable inputs are listed, not raised."""
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = DetectSummary()
    lines: list[str] = []
    used: set[str] = set()

    def unique(name: str) -> str:  # two inputs of the same name from different folders
        stem, suffix, k = Path(name).stem, Path(name).suffix, 1
        while name in used:
            name, k = f"{stem}_{k}{suffix}", k + 1
        used.add(name)
        return name

    def handle(src: Path, frame: int | None, rgb: npt.NDArray[np.uint8], name: str) -> None:
        dets = detector.raw(rgb)
        for d in dets:
            cls = detector.names.get(d.class_id, str(d.class_id))
            summary.detections[cls] = summary.detections.get(cls, 0) + 1
            box = [round(v, 1) for v in d.box_px]
            lines.append(
                json.dumps(
                    {"file": str(src), "frame": frame, "class": cls, "confidence": round(d.score, 4), "box": box}
                )
            )
        if save_images:
            dest = out_dir / name
            _write_image(dest, annotate(rgb, dets, detector.names))
            summary.written.append(dest)
        if dets:
            summary.files_with_detections += 1

    for k, src in enumerate(files):
        if progress is not None:
            progress(k, len(files), src.name)
        if src.suffix.lower() in VIDEO_SUFFIXES:
            try:
                for frame, rgb in _frames(src, video_stride):
                    handle(src, frame, rgb, unique(f"{src.stem}_{frame:06d}.jpg"))
                    summary.frames += 1
            except ValueError as exc:
                summary.unreadable.append((str(src), str(exc)))
            continue
        try:
            rgb = read_image(src)
        except ValueError as exc:
            summary.unreadable.append((str(src), str(exc)))
            continue
        handle(
            src, None, rgb, unique(src.name if src.suffix.lower() in (".jpg", ".jpeg", ".png") else f"{src.stem}.jpg")
        )
        summary.images += 1
    if progress is not None:
        progress(len(files), len(files), "")
    atomic_write_text(out_dir / "detections.jsonl", "".join(f"{ln}\n" for ln in lines))
    return summary

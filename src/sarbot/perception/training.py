"""Training and export of the YOLOv8 fire/smoke detector with ultralytics (the optional ``train`` extra).

The reference trained YOLOv8n for 100 epochs with Adam at learning rate 0.001, augmenting with horizontal flips,
+-15 degree rotation, +-30% brightness/contrast, Gaussian noise, mosaic and random crops (DESIGN.md section 1).
:func:`reference_augmentations` maps those onto ultralytics' training arguments (noise is rendered into the sim
images by ``make-dataset``; ultralytics itself has none). Training resumes from ``last.pt`` when interrupted, and
the best weights are exported to ONNX, whose metadata carries the class names and input size that
:mod:`sarbot.perception.yolo` reads.

ultralytics (and torch) are imported only inside the functions, so the main install never needs them.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any


class TrainingUnavailableError(RuntimeError):
    """ultralytics is not installed: the message says how to install the ``train`` extra."""


def _ultralytics() -> Any:
    try:
        import ultralytics
    except ImportError as exc:
        raise TrainingUnavailableError(
            "training needs the optional 'train' extra: pip install 'sarbot[train]' "
            "(ultralytics + torch; see docs/perception.md for a CPU-only torch)"
        ) from exc
    return ultralytics


@dataclass(frozen=True, slots=True)
class TrainSpec:
    data: Path  # a YOLO data.yaml
    out: Path  # runs folder: out/<name>/weights/{last,best}.pt
    name: str = "fire"
    model: str = "yolov8n.yaml"  # architecture (from scratch) or a .pt to fine-tune
    epochs: int = 100
    imgsz: int = 320
    batch: int = 16
    workers: int = 2
    device: str = "cpu"
    seed: int = 0
    patience: int = 30
    fraction: float = 1.0  # share of the train split to use (quick runs)
    close_mosaic: int = 10  # the last N epochs train without mosaic (ultralytics default)
    warmup_epochs: float = 3.0  # learning-rate warm-up (ultralytics default); a fine-tune from a start needs less
    pretrained: str | None = None  # a checkpoint whose matching tensors initialise ``model`` (pretrained.py)


def reference_augmentations() -> dict[str, float]:
    """The reference's augmentations as ultralytics arguments."""
    return {
        "fliplr": 0.5,  # horizontal flips
        "degrees": 15.0,  # rotation +-15 degrees
        "hsv_v": 0.3,  # brightness +-30 %
        "hsv_s": 0.3,
        "hsv_h": 0.01,
        "mosaic": 1.0,
        "scale": 0.5,  # random zoom in/out: with translate, the random crops
        "translate": 0.1,
    }


def train_args(spec: TrainSpec) -> dict[str, Any]:
    """Keyword arguments for ``YOLO.train`` (reference optimiser: Adam, lr 0.001)."""
    return {
        "data": str(spec.data),
        "epochs": spec.epochs,
        "imgsz": spec.imgsz,
        "batch": spec.batch,
        "workers": spec.workers,
        "device": spec.device,
        "seed": spec.seed,
        "deterministic": True,
        "patience": spec.patience,
        "fraction": spec.fraction,
        "close_mosaic": spec.close_mosaic,
        "warmup_epochs": spec.warmup_epochs,
        "optimizer": "Adam",
        "lr0": 0.001,
        "project": str(spec.out.resolve()),
        "name": spec.name,
        "exist_ok": True,
        # ultralytics loads a .pt model's weights only with pretrained=True: fine-tuning starts from them
        "pretrained": spec.pretrained or spec.model.endswith(".pt"),
        "plots": False,
        "verbose": False,
        **reference_augmentations(),
    }


def last_weights(spec: TrainSpec) -> Path:
    return spec.out / spec.name / "weights" / "last.pt"


def cpu_seconds() -> float:
    """CPU time of this process and its finished children (the data loader's workers), in seconds."""
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def record_compute(run_dir: Path, wall_s: float, cpu_s: float, device: str) -> dict[str, Any]:
    """Add one training call's wall and CPU seconds to ``run_dir/compute.json`` (summed over resumed calls)."""
    import contextlib
    import json

    from sarbot.core.atomic import atomic_write_json

    path = run_dir / "compute.json"
    doc: dict[str, Any] = {"calls": 0, "wall_s": 0.0, "cpu_s": 0.0, "devices": []}
    if path.is_file():
        with contextlib.suppress(ValueError):  # a damaged record starts over rather than stopping the training
            doc |= json.loads(path.read_text())
    doc["calls"] += 1
    doc["wall_s"] = round(doc["wall_s"] + wall_s, 1)
    doc["cpu_s"] = round(doc["cpu_s"] + cpu_s, 1)
    doc["devices"] = sorted(set(doc["devices"]) | {device})
    atomic_write_json(path, doc)
    return doc


def train(spec: TrainSpec, resume: bool = True) -> Path:
    """Train (resuming an interrupted run of the same name) and return the best weights' path. The wall and CPU
    time of each call add up in ``out/name/compute.json``."""
    import time

    t0, c0 = time.perf_counter(), cpu_seconds()
    try:
        return _train(spec, resume)
    finally:
        if (spec.out / spec.name).is_dir():
            record_compute(spec.out / spec.name, time.perf_counter() - t0, cpu_seconds() - c0, spec.device)


def _use_every_core() -> None:
    """ultralytics trains on the CPU with one core fewer than the machine has (``NUM_THREADS``), which on a
    two-core machine halves the speed; a training run here is the machine's main job, so it takes them all."""
    import importlib
    import os

    import torch

    torch_utils: Any = importlib.import_module("ultralytics.utils.torch_utils")

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    torch_utils.NUM_THREADS = max(1, cores)
    torch.set_num_threads(torch_utils.NUM_THREADS)


def _train(spec: TrainSpec, resume: bool) -> Path:
    ul = _ultralytics()
    if spec.device == "cpu":
        _use_every_core()
    last = last_weights(spec)
    if resume and last.is_file():
        model = ul.YOLO(str(last))
        try:
            model.train(resume=True)
        except AssertionError as exc:  # "... training to N epochs is finished, nothing to resume"
            if "nothing to resume" not in str(exc):
                raise
    else:
        model = ul.YOLO(spec.model)
        model.train(**train_args(spec))
    best = spec.out / spec.name / "weights" / "best.pt"
    return best if best.is_file() else last


def export_onnx(weights: Path, dest: Path, imgsz: int = 320) -> Path:
    """Export trained weights to ONNX (opset 12, input ``imgsz`` as the longer side, dynamic height and width: the
    detector feeds each image in its smallest rectangle, a 640 x 480 frame as 320 x 256) at ``dest``; returns
    ``dest``."""
    ul = _ultralytics()
    model = ul.YOLO(str(weights))
    produced = Path(model.export(format="onnx", imgsz=imgsz, opset=12, simplify=True, dynamic=True))
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_suffix(dest.suffix + ".tmp")
    shutil.copyfile(produced, tmp)
    tmp.replace(dest)
    return dest

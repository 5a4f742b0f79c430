"""YOLO-format detection data sets: label checking and merging several sets into one training folder.

A YOLO set is a ``data.yaml`` (``path``, ``train``, ``val``, ``names``) over ``images/<split>/`` with one
``labels/<split>/<stem>.txt`` per image, each line ``class cx cy w h`` normalised to the image (0..1). The
detector's training mixes sets (real photos and the simulator's images): :func:`merge_datasets` copies them into
one folder, image names prefixed by their set, after checking every label line (:func:`read_label_file`), so
that a bad line stops the merge with its file and line instead of being trained on. The sources are only read:
ultralytics writes caches and re-saves JPEGs it finds corrupt next to the data it trains on.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import yaml

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")  # what Pillow and OpenCV both read


class DatasetError(ValueError):
    """A data set or label file that cannot be used: the message names the file (and line)."""


@dataclass(frozen=True, slots=True)
class YoloSet:
    root: Path
    splits: dict[str, Path]  # split name -> image folder
    names: dict[int, str]


def read_label_file(path: Path, n_classes: int) -> list[tuple[int, float, float, float, float]]:
    """The boxes of one YOLO label file; a line that is not ``class cx cy w h`` with a known class id, finite
    numbers, a positive size and a centre inside the image raises :class:`DatasetError` naming file and line."""
    rows = []
    for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != 5:
            raise DatasetError(f"{path}:{n}: expected 'class cx cy w h', got {len(parts)} fields")
        try:
            c, cx, cy, w, h = float(parts[0]), *(float(v) for v in parts[1:])
        except ValueError:
            raise DatasetError(f"{path}:{n}: expected numbers, got {line.strip()!r}") from None
        if not all(math.isfinite(v) for v in (c, cx, cy, w, h)):
            raise DatasetError(f"{path}:{n}: not a finite number: {line.strip()!r}")
        if c != int(c) or not 0 <= c < n_classes:
            raise DatasetError(f"{path}:{n}: class {parts[0]} is not one of 0..{n_classes - 1}")
        if w <= 0 or h <= 0 or w > 1 or h > 1:
            raise DatasetError(f"{path}:{n}: box size {w:g} x {h:g} is not in (0, 1]")
        if not (0 <= cx <= 1 and 0 <= cy <= 1):
            raise DatasetError(f"{path}:{n}: box centre ({cx:g}, {cy:g}) lies outside the image")
        rows.append((int(c), cx, cy, w, h))
    return rows


def load_data_yaml(path: Path) -> YoloSet:
    """A ``data.yaml``: its image folders (``path`` relative to the file's folder) and class names."""
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise DatasetError(f"{path}: cannot read: {exc}") from exc
    if not isinstance(doc, dict) or "names" not in doc:
        raise DatasetError(f"{path}: not a YOLO data.yaml (needs 'names' and 'train')")
    root = Path(doc.get("path") or ".")
    root = root if root.is_absolute() else (path.parent / root)
    raw = doc["names"]
    names = dict(enumerate(raw)) if isinstance(raw, list) else {int(k): str(v) for k, v in dict(raw).items()}
    splits = {}
    for split in ("train", "val"):
        if doc.get(split) is None:
            continue
        folder = root / str(doc[split])
        if not folder.is_dir():
            raise DatasetError(f"{path}: {split}: no image folder {folder}")
        splits[split] = folder
    if "train" not in splits:
        raise DatasetError(f"{path}: no 'train' split")
    return YoloSet(root, splits, names)


def check_dataset(path: Path) -> dict[str, int]:
    """Every label of a YOLO set checked (:func:`read_label_file`) without copying anything; images and boxes
    per split. Raises :class:`DatasetError` naming the first bad file and line."""
    s = load_data_yaml(path)
    counts: dict[str, int] = {}
    for split, folder in s.splits.items():
        labels = labels_for(folder)
        for img in (q for q in folder.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES):
            counts[f"{split}_images"] = counts.get(f"{split}_images", 0) + 1
            f = labels / f"{img.stem}.txt"
            if f.is_file():
                counts[f"{split}_boxes"] = counts.get(f"{split}_boxes", 0) + len(read_label_file(f, len(s.names)))
    return counts


def labels_for(images_dir: Path) -> Path:
    """YOLO's rule: the label folder is the image folder's path with its last ``images`` part made ``labels``."""
    parts = list(images_dir.parts)
    for k in range(len(parts) - 1, -1, -1):
        if parts[k] == "images":
            parts[k] = "labels"
            return Path(*parts)
    return images_dir.parent / "labels"


def merge_datasets(
    sources: Sequence[Path],
    out: Path,
    names: dict[int, str] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, int]:
    """Copy the ``train`` and ``val`` splits of several YOLO sets into ``out`` (``out/data.yaml``), every label
    checked. All sets must name the same classes in the same order (``names``, default the first set's).
    Returns the images and boxes per split. Writes into a temporary folder and renames it when complete."""
    sets = [load_data_yaml(p) for p in sources]
    names = names or sets[0].names
    for p, s in zip(sources, sets, strict=True):
        if s.names != names:
            raise DatasetError(f"{p}: classes {s.names} differ from {names}")
    jobs: list[tuple[str, Path, Path, str]] = []
    for k, s in enumerate(sets):
        for split, folder in s.splits.items():
            for img in sorted(q for q in folder.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES):
                jobs.append((split, img, labels_for(folder) / f"{img.stem}.txt", f"s{k}_"))
    tmp = out.with_name(out.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    counts: dict[str, int] = {}
    for i, (split, img, label, prefix) in enumerate(jobs):
        rows = read_label_file(label, len(names)) if label.is_file() else []
        (tmp / "images" / split).mkdir(parents=True, exist_ok=True)
        (tmp / "labels" / split).mkdir(parents=True, exist_ok=True)
        shutil.copyfile(img, tmp / "images" / split / f"{prefix}{img.name}")
        text = "".join(f"{c} {cx:.6f} {cy:.6f} {w:.6f} {h:.6f}\n" for c, cx, cy, w, h in rows)
        (tmp / "labels" / split / f"{prefix}{img.stem}.txt").write_text(text)
        counts[f"{split}_images"] = counts.get(f"{split}_images", 0) + 1
        for c, *_ in rows:
            key = f"{split}_{names[c]}"
            counts[key] = counts.get(key, 0) + 1
        if progress is not None:
            progress(i + 1, len(jobs))
    doc = {"path": str(out.resolve()), "train": "images/train", "names": names}
    if (tmp / "images" / "val").is_dir():
        doc["val"] = "images/val"
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "data.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    if out.exists():
        shutil.rmtree(out)
    tmp.replace(out)
    return counts


def read_image(path: Path) -> npt.NDArray[np.uint8]:
    """An image as HxWx3 RGB uint8; raises ValueError saying why it cannot be read (truncated files included:
    Pillow decodes the whole file and refuses a short one, where OpenCV returns a partly grey image)."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            im.load()
            rgb = np.asarray(im.convert("RGB"), dtype=np.uint8)
    except UnidentifiedImageError:
        raise ValueError("not an image") from None
    except (OSError, SyntaxError) as exc:  # Pillow: "image file is truncated", broken data streams
        raise ValueError(str(exc) or type(exc).__name__) from None
    if rgb.ndim != 3 or rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise ValueError("empty image")
    return rgb

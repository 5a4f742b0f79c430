"""Atomic file output: write to a temporary file in the same folder, fsync, then rename over the target, so a
crash or Ctrl-C never leaves a half-written file and never destroys the previous version. Files get the mode the
umask gives a new file (0644 under the usual 022), not the temporary file's private 0600. JSON is strict: a
NaN or infinite number is written as null (JSON has no such numbers; a reader would choke on ``NaN``)."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any


def _umask_mode() -> int:
    mask = os.umask(0)  # the only portable way to read the umask: set it and put it back at once
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fchmod(fh.fileno(), _umask_mode())
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def finite_or_none(obj: Any) -> Any:
    """``obj`` with every NaN or infinite float (also numpy's) replaced by None, through dicts, lists and tuples."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_or_none(v) for v in obj]
    if hasattr(obj, "item") and hasattr(obj, "dtype") and getattr(obj, "ndim", 1) == 0:
        return finite_or_none(obj.item())  # a numpy scalar
    return obj


def atomic_write_json(path: str | os.PathLike[str], obj: Any) -> Path:
    """``obj`` as strict JSON (NaN and infinities as null)."""
    return atomic_write_text(path, json.dumps(finite_or_none(obj), indent=2, sort_keys=False, allow_nan=False) + "\n")

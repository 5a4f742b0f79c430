"""A pretrained start for the fire/smoke detector: an ultralytics YOLOv8n initialised from an int8 ONNX export.

The only COCO-pretrained YOLOv8n at hand is an ONNX file quantized by onnxruntime (``ConvInteger`` weights, one
scale and zero point per tensor or per output channel). Its batch norms were folded into the convolutions at
export (w' = w * gamma / sqrt(var + eps), b' = beta - gamma * mean / sqrt(var + eps)), so each convolution comes
back as a weight and a bias:

1. dequantize every convolution: real = (q - zero_point) * scale (:func:`dequantize`, ONNX ``DequantizeLinear``);
2. put each folded pair into the unfolded ultralytics layer ``conv`` + ``bn`` with an identity batch norm
   (gamma = 1, beta = b', mean = 0, var = 1 - eps), which computes the same function (:func:`unfold_into`);
3. save it as an ultralytics checkpoint that ``YOLO.train(pretrained=...)`` transfers from (the class layer of
   the head is rebuilt for our two classes; every other tensor transfers).

:func:`dequantize` and :func:`fused_convolutions` need only numpy and the ``onnx`` package; :func:`save_checkpoint`
needs the ``train`` extra (ultralytics + torch). The weights are Ultralytics' (AGPL-3.0): a model fine-tuned from
them carries that licence.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float32]
BN_EPS = 1e-3  # ultralytics' BatchNorm2d eps in YOLOv8's Conv blocks


class PretrainedFormatError(ValueError):
    """The ONNX file is not a quantized (or plain) YOLOv8 export whose convolutions can be read back."""


@dataclass(frozen=True, slots=True)
class FusedConv:
    """One convolution of the export with its batch norm folded in: weight (out, in, kh, kw) and bias (out,)."""

    name: str  # the layer's path in the ultralytics model, e.g. "model.2.cv1.conv"
    weight: FloatArray
    bias: FloatArray | None


def dequantize(q: npt.NDArray[Any], scale: npt.NDArray[Any], zero_point: npt.NDArray[Any]) -> FloatArray:
    """ONNX DequantizeLinear: (q - zero_point) * scale, per tensor (scalar scale) or per output channel (axis 0)."""
    s = np.asarray(scale, dtype=np.float32)
    z = np.asarray(zero_point).astype(np.float32)
    if s.ndim == 1 and s.size > 1:
        if s.size != q.shape[0]:
            raise PretrainedFormatError(f"{s.size} scales for a weight of {q.shape[0]} output channels")
        shape = (-1,) + (1,) * (q.ndim - 1)
        s, z = s.reshape(shape), z.reshape(shape)
    return ((q.astype(np.float32) - z) * s).astype(np.float32)


def fused_convolutions(path: str | Path) -> list[FusedConv]:
    """Every convolution of a YOLOv8 ONNX export, dequantized where it is int8, in graph order."""
    import onnx
    from onnx import numpy_helper

    try:
        model = onnx.load(str(path))
    except Exception as exc:  # onnx raises DecodeError and others for a file that is not a model
        raise PretrainedFormatError(f"{path}: not an ONNX model ({exc})") from exc
    init = {i.name: numpy_helper.to_array(i) for i in model.graph.initializer}
    out: list[FusedConv] = []
    for node in model.graph.node:
        if node.op_type == "ConvInteger":
            wq = node.input[1]
            if not wq.endswith(".weight_quantized"):
                raise PretrainedFormatError(f"{path}: ConvInteger {node.name} has an unnamed weight {wq!r}")
            base = wq[: -len(".weight_quantized")]
            try:
                w = dequantize(init[wq], init[base + ".weight_scale"], init[base + ".weight_zero_point"])
            except KeyError as exc:
                raise PretrainedFormatError(f"{path}: {base}: missing {exc.args[0]}") from exc
        elif node.op_type == "Conv" and node.input[1] in init:
            base = node.input[1].removesuffix(".weight")
            w = init[node.input[1]].astype(np.float32)
        else:
            continue
        b = init.get(base + ".bias")
        out.append(FusedConv(base, w, None if b is None else b.astype(np.float32)))
    if not out:
        raise PretrainedFormatError(f"{path}: no convolution weights found")
    return out


def unfold_into(state: dict[str, Any], convs: list[FusedConv], eps: float = BN_EPS) -> tuple[int, list[str]]:
    """Write folded convolutions into an unfolded state dict in place (numpy arrays or torch tensors).

    A layer ``X.conv`` with a batch norm ``X.bn`` takes the weight and an identity norm holding the bias; a plain
    convolution (the head's last layers) takes weight and bias as they are. A tensor whose shape differs (the
    class layer, for another number of classes) is left alone. Returns (tensors written, layers left out)."""
    written, skipped = 0, []
    for c in convs:
        prefix = c.name.removesuffix(".conv")
        bn = prefix + ".bn"
        if c.name.endswith(".conv") and bn + ".weight" in state:
            wkey, targets = c.name + ".weight", {bn + ".bias": c.bias}
            norm = {bn + ".weight": 1.0, bn + ".running_mean": 0.0, bn + ".running_var": 1.0 - eps}
        else:
            wkey, targets, norm = c.name + ".weight", {c.name + ".bias": c.bias}, {}
        if wkey not in state or tuple(state[wkey].shape) != c.weight.shape:
            skipped.append(c.name)
            continue
        _assign(state[wkey], c.weight)
        written += 1
        for key, value in targets.items():
            if value is not None and key in state and tuple(state[key].shape) == value.shape:
                _assign(state[key], value)
                written += 1
        for key, fill in norm.items():
            _assign(state[key], np.full(tuple(state[key].shape), fill, dtype=np.float32))
            written += 1
    return written, skipped


def _assign(target: Any, array: FloatArray) -> None:
    """Copy ``array`` into ``target`` in place: a numpy array, or a torch tensor (of its own dtype)."""
    if isinstance(target, np.ndarray):
        target[...] = array
        return
    import torch

    target.copy_(torch.from_numpy(np.ascontiguousarray(array)).to(target.dtype))


def export_classes(path: str | Path) -> dict[int, str] | None:
    """The class names an ultralytics export records in its metadata (``names``), or None without them."""
    import ast

    import onnx

    try:
        props = {p.key: p.value for p in onnx.load(str(path), load_external_data=False).metadata_props}
        names = ast.literal_eval(props["names"]) if "names" in props else None
    except (KeyError, ValueError, SyntaxError):
        return None
    except Exception as exc:  # onnx's DecodeError and others: not a model
        raise PretrainedFormatError(f"{path}: not an ONNX model ({exc})") from exc
    if not isinstance(names, dict) or not all(isinstance(k, int) for k in names):
        return None
    return {int(k): str(v) for k, v in names.items()}


def _class_width(convs: list[FusedConv]) -> int | None:
    """The width of the head's class branch (its first convolution's outputs), or None without one."""
    for c in convs:
        if c.name.endswith("cv3.0.0.conv"):
            return int(c.weight.shape[0])
    return None


def _detection_model(architecture: str, names: dict[int, str], width: int | None) -> Any:
    """``architecture`` with ``len(names)`` classes and the class branch ``width`` wide. Ultralytics sizes that
    branch from the number of classes (max(channels, min(classes, 100))), but a model fine-tuned from the COCO
    start keeps the COCO head's width (80) with two classes: such a model is built as for ``width`` classes and
    its last class layers are cut to the classes it has."""
    import importlib

    import torch

    tasks: Any = importlib.import_module("ultralytics.nn.tasks")
    n = len(names)
    model = tasks.DetectionModel(architecture, nc=n, verbose=False)
    head = model.model[-1]
    if width is not None and int(head.cv3[0][0].conv.weight.shape[0]) != width:
        model = tasks.DetectionModel(architecture, nc=width, verbose=False)
        head = model.model[-1]
        for branch in head.cv3:
            branch[-1] = torch.nn.Conv2d(branch[-1].in_channels, n, 1)
        head.nc, head.no = n, n + 4 * head.reg_max
        model.yaml["nc"] = n
    model.names = names
    return model


def save_checkpoint(onnx_path: str | Path, dest: str | Path, architecture: str = "yolov8n.yaml") -> dict[str, int]:
    """Build ``architecture`` with the export's classes (its metadata's ``names``; 80 without them), fill it
    from ``onnx_path`` and save an ultralytics checkpoint at ``dest`` to fine-tune from: the COCO export, or one
    of sarbot's own two-class models (to go on training it). Returns counts: tensors written, convolutions."""
    from sarbot.perception.training import _ultralytics

    ul = _ultralytics()
    convs = fused_convolutions(onnx_path)
    names = export_classes(onnx_path)
    yolo = ul.YOLO(architecture)
    if names is not None and len(names) != len(yolo.model.names):
        yolo.model = _detection_model(architecture, names, _class_width(convs))
    state = yolo.model.state_dict()
    written, skipped = unfold_into(state, convs)
    if skipped:
        raise PretrainedFormatError(f"{onnx_path}: layers that do not fit {architecture}: {', '.join(skipped)}")
    yolo.model.load_state_dict(state)
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(dest.name + ".tmp.pt")
    yolo.save(str(tmp))
    tmp.replace(dest)
    return {"tensors": written, "convolutions": len(convs)}

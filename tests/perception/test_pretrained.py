"""The pretrained start: int8 convolutions dequantized and unfolded into conv + identity batch norm."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.perception.pretrained import (
    BN_EPS,
    FusedConv,
    PretrainedFormatError,
    dequantize,
    fused_convolutions,
    unfold_into,
)

COCO_INT8 = Path(__file__).resolve().parents[3] / "shared" / "data" / "weights" / "yolov8n_coco_int8.onnx"


@given(st.integers(0, 2**31 - 1), st.booleans())
@settings(max_examples=30, deadline=None)
def test_dequantize_is_onnx_dequantize_linear(seed: int, per_channel: bool) -> None:
    rng = np.random.default_rng(seed)
    q = rng.integers(-128, 128, size=(4, 3, 3, 3)).astype(np.int8)
    scale = rng.uniform(1e-3, 0.1, size=4 if per_channel else ()).astype(np.float32)
    zp = rng.integers(-5, 5, size=4 if per_channel else ()).astype(np.int8)
    out = dequantize(q, scale, zp)
    for o in range(4):  # the definition, one output channel at a time
        s, z = (scale[o], zp[o]) if per_channel else (scale, zp)
        np.testing.assert_allclose(out[o], (q[o].astype(np.float32) - np.float32(z)) * np.float32(s), rtol=1e-6)


def test_dequantize_rejects_scales_that_do_not_fit() -> None:
    with pytest.raises(PretrainedFormatError, match="3 scales"):
        dequantize(np.zeros((4, 1, 1, 1), np.int8), np.ones(3, np.float32), np.zeros(3, np.int8))


def bn_conv_1x1(x: np.ndarray, state: dict[str, np.ndarray], name: str) -> np.ndarray:
    """What ultralytics' Conv computes for a 1x1 kernel: batch norm (eval) of the convolution."""
    w = state[f"{name}.conv.weight"][:, :, 0, 0]
    y = np.einsum("oc,c...->o...", w, x)
    g, b = state[f"{name}.bn.weight"], state[f"{name}.bn.bias"]
    m, v = state[f"{name}.bn.running_mean"], state[f"{name}.bn.running_var"]
    return g[:, None] * (y - m[:, None]) / np.sqrt(v[:, None] + BN_EPS) + b[:, None]


def test_unfolded_layers_compute_the_folded_convolution() -> None:
    rng = np.random.default_rng(1)
    w, b = rng.normal(size=(5, 3, 1, 1)).astype(np.float32), rng.normal(size=5).astype(np.float32)
    head_w, head_b = rng.normal(size=(2, 5, 1, 1)).astype(np.float32), rng.normal(size=2).astype(np.float32)
    state = {
        "model.0.conv.weight": np.zeros((5, 3, 1, 1), np.float32),
        **{f"model.0.bn.{k}": rng.normal(size=5).astype(np.float32) for k in ("weight", "bias", "running_mean")},
        "model.0.bn.running_var": np.ones(5, np.float32) * 3,
        "model.22.cv3.0.2.weight": np.zeros((2, 5, 1, 1), np.float32),  # a plain conv with a bias
        "model.22.cv3.0.2.bias": np.zeros(2, np.float32),
    }
    convs = [
        FusedConv("model.0.conv", w, b),
        FusedConv("model.22.cv3.0.2", head_w, head_b),
        FusedConv("model.22.cv3.1.2", head_w, head_b),  # not in the model: left out
    ]
    written, skipped = unfold_into(state, convs)
    assert skipped == ["model.22.cv3.1.2"] and written == 1 + 1 + 3 + 2  # weight, beta, identity norm; head
    x = rng.normal(size=(3, 7)).astype(np.float32)
    np.testing.assert_allclose(
        bn_conv_1x1(x, state, "model.0"), np.einsum("oc,cn->on", w[:, :, 0, 0], x) + b[:, None], rtol=1e-5, atol=1e-5
    )
    np.testing.assert_array_equal(state["model.22.cv3.0.2.bias"], head_b)


def test_a_class_layer_of_another_size_is_left_alone() -> None:
    state = {"model.22.cv3.0.2.weight": np.zeros((2, 5, 1, 1), np.float32), "model.22.cv3.0.2.bias": np.zeros(2)}
    written, skipped = unfold_into(state, [FusedConv("model.22.cv3.0.2", np.ones((80, 5, 1, 1), np.float32), None)])
    assert written == 0 and skipped == ["model.22.cv3.0.2"] and not state["model.22.cv3.0.2.weight"].any()


def test_a_file_that_is_not_a_model(tmp_path: Path) -> None:
    pytest.importorskip("onnx")
    bad = tmp_path / "x.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(PretrainedFormatError, match=r"x\.onnx"):
        fused_convolutions(bad)


def test_the_coco_int8_export_reads_back_as_yolov8n_layers() -> None:
    pytest.importorskip("onnx")
    if not COCO_INT8.is_file():
        pytest.skip(f"{COCO_INT8} not found (../shared/data is beside the repository in CI)")
    convs = fused_convolutions(COCO_INT8)
    by_name = {c.name: c for c in convs}
    assert len(convs) == 64 and by_name["model.0.conv"].weight.shape == (16, 3, 3, 3)
    assert by_name["model.22.cv3.0.2"].weight.shape == (80, 80, 1, 1)  # the 80 COCO classes
    assert all(np.isfinite(c.weight).all() and c.weight.std() > 0 for c in convs)
    assert by_name["model.0.conv"].bias is not None  # batch norm folded: every conv has a bias


SHIPPED = Path(__file__).resolve().parents[2] / "src" / "sarbot" / "perception" / "models" / "fire_smoke_yolov8n.onnx"


def test_a_two_class_export_is_rebuilt_with_its_classes(tmp_path: Path) -> None:
    """The shipped (float, two-class) model rebuilt as a checkpoint computes what the ONNX file computes, so a
    later training run can go on from it (in a child process: importing ultralytics patches PIL's Image.open)."""
    import importlib.util
    import subprocess
    import sys

    from sarbot.perception.pretrained import export_classes

    assert export_classes(SHIPPED) == {0: "fire", 1: "smoke"}
    if importlib.util.find_spec("torch") is None or importlib.util.find_spec("ultralytics") is None:
        pytest.skip("the optional 'train' extra (torch, ultralytics) is not installed")
    code = f"""
import numpy as np, onnxruntime as ort, torch
from sarbot.perception.pretrained import save_checkpoint
from ultralytics import YOLO
save_checkpoint({str(SHIPPED)!r}, {str(tmp_path / "start.pt")!r})
yolo = YOLO({str(tmp_path / "start.pt")!r})
assert yolo.names == {{0: "fire", 1: "smoke"}}, yolo.names
model = yolo.model.float().eval()
x = np.random.default_rng(0).random((1, 3, 320, 320), dtype=np.float32)
ref = ort.InferenceSession({str(SHIPPED)!r}).run(None, {{"images": x}})[0]
with torch.no_grad():
    out = model(torch.from_numpy(x))[0].numpy()
assert out.shape == ref.shape and np.allclose(out, ref, atol=1e-2 * float(np.abs(ref).max()))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]


def test_an_export_with_the_coco_heads_width_is_rebuilt(tmp_path: Path) -> None:
    """A model fine-tuned from the COCO start keeps the COCO head's class-branch width (80) with two classes; it
    too is rebuilt to compute what its ONNX export computes (ultralytics alone would size that branch 64)."""
    import importlib.util
    import subprocess
    import sys

    if importlib.util.find_spec("torch") is None or importlib.util.find_spec("ultralytics") is None:
        pytest.skip("the optional 'train' extra (torch, ultralytics) is not installed")
    code = f"""
import numpy as np, onnxruntime as ort, torch
from sarbot.perception.pretrained import _detection_model, save_checkpoint
from ultralytics import YOLO
torch.manual_seed(0)
wide = YOLO("yolov8n.yaml")
wide.model = _detection_model("yolov8n.yaml", {{0: "fire", 1: "smoke"}}, 80)
assert wide.model.model[-1].cv3[0][0].conv.weight.shape[0] == 80
wide.save({str(tmp_path / "wide.pt")!r})
onnx_path = YOLO({str(tmp_path / "wide.pt")!r}).export(format="onnx", imgsz=320, opset=12, simplify=False)
save_checkpoint(onnx_path, {str(tmp_path / "start.pt")!r})
yolo = YOLO({str(tmp_path / "start.pt")!r})
assert yolo.names == {{0: "fire", 1: "smoke"}}, yolo.names
model = yolo.model.float().eval()
x = np.random.default_rng(0).random((1, 3, 320, 320), dtype=np.float32)
ref = ort.InferenceSession(onnx_path).run(None, {{"images": x}})[0]
with torch.no_grad():
    out = model(torch.from_numpy(x))[0].numpy()
assert out.shape == ref.shape and np.allclose(out, ref, atol=1e-2 * float(np.abs(ref).max()))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]


def test_classes_of_an_export_without_names_are_unknown(tmp_path: Path) -> None:
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper

    from sarbot.perception.pretrained import export_classes

    graph = helper.make_graph(
        [helper.make_node("Identity", ["x"], ["y"])],
        "g",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1])],
    )
    onnx.save(helper.make_model(graph), str(tmp_path / "bare.onnx"))
    assert export_classes(tmp_path / "bare.onnx") is None
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    with pytest.raises(PretrainedFormatError, match=r"junk\.onnx"):
        export_classes(tmp_path / "junk.onnx")

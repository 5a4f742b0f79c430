"""Training arguments: the reference's recipe maps onto ultralytics' keywords (no torch needed)."""

from pathlib import Path

from sarbot.perception.training import TrainSpec, last_weights, train_args


def test_train_args_carry_the_reference_recipe_and_the_spec() -> None:
    spec = TrainSpec(Path("data.yaml"), Path("runs"), name="sim2", model="best.pt", epochs=12, close_mosaic=3)
    args = train_args(spec)
    assert args["optimizer"] == "Adam" and args["lr0"] == 0.001
    assert args["degrees"] == 15.0 and args["fliplr"] == 0.5 and args["hsv_v"] == 0.3 and args["mosaic"] == 1.0
    assert args["epochs"] == 12 and args["close_mosaic"] == 3 and args["name"] == "sim2"
    assert args["project"] == str(Path("runs").resolve()) and args["data"] == "data.yaml"
    assert last_weights(spec) == Path("runs/sim2/weights/last.pt")
    assert args["pretrained"]  # fine-tuning a .pt starts from its weights


def test_an_architecture_yaml_trains_from_scratch() -> None:
    assert not train_args(TrainSpec(Path("d.yaml"), Path("r")))["pretrained"]


def test_close_mosaic_defaults_to_ultralytics_own() -> None:
    assert train_args(TrainSpec(Path("d.yaml"), Path("r")))["close_mosaic"] == 10


def test_compute_adds_up_over_resumed_calls(tmp_path: Path) -> None:
    import json

    from sarbot.perception.training import cpu_seconds, record_compute

    assert cpu_seconds() > 0
    record_compute(tmp_path, 10.0, 15.5, "cpu")
    doc = record_compute(tmp_path, 5.0, 4.5, "0")
    assert doc == {"calls": 2, "wall_s": 15.0, "cpu_s": 20.0, "devices": ["0", "cpu"]}
    assert json.loads((tmp_path / "compute.json").read_text()) == doc


def test_a_pretrained_checkpoint_is_passed_on() -> None:
    args = train_args(TrainSpec(Path("d.yaml"), Path("r"), pretrained="coco.pt"))
    assert args["pretrained"] == "coco.pt"  # ultralytics transfers the matching tensors from this file


def test_warm_up_is_the_specs() -> None:
    assert train_args(TrainSpec(Path("d.yaml"), Path("r")))["warmup_epochs"] == 3.0  # ultralytics' own
    assert train_args(TrainSpec(Path("d.yaml"), Path("r"), warmup_epochs=0.5))["warmup_epochs"] == 0.5


def test_cpu_training_takes_every_core() -> None:
    """ultralytics would keep a core free; a training run takes them all (in a child process: importing
    ultralytics patches PIL's Image.open for the whole process)."""
    import importlib.util
    import subprocess
    import sys

    import pytest

    if importlib.util.find_spec("torch") is None or importlib.util.find_spec("ultralytics") is None:
        pytest.skip("the optional 'train' extra (torch, ultralytics) is not installed")
    code = (
        "import os, torch\n"
        "from sarbot.perception.training import _use_every_core\n"
        "from ultralytics.utils import torch_utils\n"
        "_use_every_core()\n"
        "assert torch_utils.NUM_THREADS == len(os.sched_getaffinity(0)) == torch.get_num_threads()\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]

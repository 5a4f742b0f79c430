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

"""make-dataset: labels come from the segmentation render (visible parts only, fire seen through smoke), the
YOLO files are well formed, and the same seed gives the same dataset."""

from pathlib import Path

import numpy as np
import yaml

from sarbot.core.transforms import Pose2D
from sarbot.perception.evaluate import read_yolo_labels
from sarbot.sim.dataset import DatasetSpec, SceneCamera, instance_boxes, make_dataset, random_scenario, yolo_lines
from sarbot.world.scenario import check_geometry, load_scenario


def test_fire_box_in_view_and_none_when_facing_away() -> None:
    cam = SceneCamera(load_scenario("warehouse"))
    try:
        rgb, fire, smoke = cam.render(Pose2D(2.5, 3.0, 0.0))  # the fire (5, 3) straight ahead
        boxes = instance_boxes(fire, 4, 12)
        assert len(boxes) == 1
        x0, _, x1, _ = boxes[0]
        assert abs((x0 + x1) / 2 - rgb.shape[1] / 2) < 30
        assert not (smoke >= 0).any()  # the warehouse has no smoke
        _, fire2, _ = cam.render(Pose2D(2.5, 3.0, np.pi))
        assert instance_boxes(fire2, 4, 12) == []
    finally:
        cam.close()


def test_fire_inside_smoke_is_labelled_through_it() -> None:
    cam = SceneCamera(load_scenario("office"))  # fire (5.2, 3.6) inside a smoke column of radius 1.0
    try:
        _, fire, smoke = cam.render(Pose2D(3.0, 3.0, 0.27))
        assert len(instance_boxes(fire, 4, 12)) == 1
        assert len(instance_boxes(smoke, 4, 12)) == 1
    finally:
        cam.close()


def test_yolo_lines_round_trip(tmp_path: Path) -> None:
    text = yolo_lines([(0, (10, 20, 110, 70)), (1, (0, 0, 640, 480))], 640, 480)
    f = tmp_path / "x.txt"
    f.write_text(text)
    boxes = read_yolo_labels(f, 640, 480)
    assert np.allclose(boxes, [[0, 10, 20, 110, 70], [1, 0, 0, 640, 480]], atol=1e-3)
    assert yolo_lines([], 640, 480) == ""


def test_random_scenarios_are_valid() -> None:
    rng = np.random.default_rng(0)
    for k in range(20):
        s = random_scenario(rng, f"r{k}")
        assert not [p for p in check_geometry(s) if not p.startswith("robot.start")]
        assert s.fires


def test_small_dataset_is_complete_and_reproducible(tmp_path: Path) -> None:
    spec = DatasetSpec(images=8, images_per_scene=4, val_fraction=0.5)
    a = make_dataset(tmp_path / "a", spec, np.random.default_rng(4))
    b = make_dataset(tmp_path / "b", spec, np.random.default_rng(4))
    assert a == b
    assert a["train_images"] + a["val_images"] == 8
    assert a["val_images"] > 0
    data = yaml.safe_load((tmp_path / "a" / "data.yaml").read_text())
    assert data["names"] == {0: "fire", 1: "smoke"}
    for split in ("train", "val"):
        imgs = sorted((tmp_path / "a" / "images" / split).glob("*.jpg"))
        labels = sorted((tmp_path / "a" / "labels" / split).glob("*.txt"))
        assert [p.stem for p in imgs] == [p.stem for p in labels]
        for lab in labels:
            assert lab.read_text() == (tmp_path / "b" / "labels" / split / lab.name).read_text()

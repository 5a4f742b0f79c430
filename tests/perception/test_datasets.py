"""YOLO data sets: every bad label line named with its file and line; several sets merged into one."""

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from sarbot.perception.datasets import DatasetError, labels_for, load_data_yaml, merge_datasets, read_label_file


@pytest.mark.parametrize(
    ("line", "needle"),
    [
        ("0 0.5 0.5 nan 0.2", "not a finite number"),
        ("0 0.5 inf 0.1 0.2", "not a finite number"),
        ("0 0.5 0.5 -0.1 0.2", "box size"),
        ("0 0.5 0.5 1.5 0.2", "box size"),
        ("2 0.5 0.5 0.1 0.2", "class 2 is not one of 0..1"),
        ("0.5 0.5 0.5 0.1 0.2", "class 0.5"),
        ("0 1.5 0.5 0.1 0.2", "outside the image"),
        ("0 0.5 0.5 0.1", "4 fields"),
        ("fire 0.5 0.5 0.1 0.2", "expected numbers"),
    ],
)
def test_a_bad_label_line_names_its_file_and_line(tmp_path: Path, line: str, needle: str) -> None:
    f = tmp_path / "a.txt"
    f.write_text(f"0 0.5 0.5 0.2 0.2\n\n{line}\n")
    with pytest.raises(DatasetError, match=needle) as info:
        read_label_file(f, 2)
    assert str(info.value).startswith(f"{f}:3:")


def test_good_lines_read_back(tmp_path: Path) -> None:
    f = tmp_path / "a.txt"
    f.write_text("0 0.5 0.5 0.2 0.2\n1 1 0 1 0.01\n")
    assert read_label_file(f, 2) == [(0, 0.5, 0.5, 0.2, 0.2), (1, 1.0, 0.0, 1.0, 0.01)]


def make_set(root: Path, names: dict[int, str], images: dict[str, list[str]]) -> Path:
    """A tiny YOLO set: images (16 x 16 PNG) per split with their label lines."""
    for key, lines in images.items():
        split, stem = key.split("/")
        (root / "images" / split).mkdir(parents=True, exist_ok=True)
        (root / "labels" / split).mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(root / "images" / split / f"{stem}.png"), np.full((16, 16, 3), 90, np.uint8))
        if lines:
            (root / "labels" / split / f"{stem}.txt").write_text("\n".join(lines) + "\n")
    doc = {"path": ".", "train": "images/train", "val": "images/val", "names": names}
    (root / "data.yaml").write_text(yaml.safe_dump(doc))
    return root / "data.yaml"


def test_merge_copies_every_split_with_prefixes_and_counts(tmp_path: Path) -> None:
    names = {0: "fire", 1: "smoke"}
    a = make_set(tmp_path / "a", names, {"train/x": ["0 0.5 0.5 0.2 0.2"], "val/y": ["1 0.5 0.5 0.3 0.3"]})
    b = make_set(tmp_path / "b", names, {"train/x": ["0 0.5 0.5 0.2 0.2", "1 0.2 0.2 0.1 0.1"], "val/z": []})
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    counts = merge_datasets([a, b], tmp_path / "mix")
    assert counts == {"train_images": 2, "train_fire": 2, "train_smoke": 1, "val_images": 2, "val_smoke": 1}
    mix = load_data_yaml(tmp_path / "mix" / "data.yaml")
    assert mix.names == names
    assert sorted(p.name for p in mix.splits["train"].iterdir()) == ["s0_x.png", "s1_x.png"]  # same name, both kept
    assert (tmp_path / "mix" / "labels" / "train" / "s1_x.txt").read_text().count("\n") == 2
    assert (tmp_path / "mix" / "labels" / "val" / "s1_z.txt").read_text() == ""  # an image with no objects
    assert not (tmp_path / "mix.partial").exists()
    # the sources are only read
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if "mix" not in p.parts) == before


def test_merge_stops_at_a_bad_label_and_keeps_what_was_there(tmp_path: Path) -> None:
    names = {0: "fire", 1: "smoke"}
    a = make_set(tmp_path / "a", names, {"train/x": ["0 0.5 0.5 0.2 0.2"], "val/y": []})
    merge_datasets([a], tmp_path / "mix")
    b = make_set(tmp_path / "b", names, {"train/x": ["0 0.5 0.5 nan 0.2"], "val/y": []})
    with pytest.raises(DatasetError, match=r"b/labels/train/x.txt:1"):
        merge_datasets([a, b], tmp_path / "mix")
    assert (tmp_path / "mix" / "data.yaml").is_file()  # the earlier merge is untouched


def test_sets_with_other_classes_do_not_merge(tmp_path: Path) -> None:
    a = make_set(tmp_path / "a", {0: "fire", 1: "smoke"}, {"train/x": [], "val/y": []})
    b = make_set(tmp_path / "b", {0: "smoke", 1: "fire"}, {"train/x": [], "val/y": []})
    with pytest.raises(DatasetError, match="differ"):
        merge_datasets([a, b], tmp_path / "mix")


def test_data_yaml_errors_name_the_file(tmp_path: Path) -> None:
    f = tmp_path / "data.yaml"
    f.write_text("names: [fire]\ntrain: images/train\n")
    with pytest.raises(DatasetError, match="no image folder"):
        load_data_yaml(f)
    f.write_text("just text")
    with pytest.raises(DatasetError, match=r"not a YOLO data\.yaml"):
        load_data_yaml(f)


def test_labels_sit_beside_images_by_yolo_rule() -> None:
    assert labels_for(Path("/d/images/train")) == Path("/d/labels/train")
    assert labels_for(Path("/images/x/images/val")) == Path("/images/x/labels/val")

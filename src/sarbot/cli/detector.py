"""Detector commands of the ``sarbot`` CLI: ``make-dataset``, ``train-detector`` (optional ``train`` extra),
``eval-detector`` and ``detect`` (photos and videos). Registered on the main app by :func:`register`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from sarbot.cli.common import console, fail, output_file, output_folder, progress_bar


def make_dataset_cmd(
    out: Annotated[Path, typer.Option(help="output folder (images/, labels/, data.yaml)")],
    images: Annotated[int, typer.Option(min=1, help="number of images")] = 2000,
    per_scene: Annotated[int, typer.Option("--per-scene", min=1, help="images per scene")] = 50,
    val_fraction: Annotated[float, typer.Option(min=0.0, max=0.9, help="share of scenes held back")] = 0.2,
    seed: Annotated[int, typer.Option(min=0, max=2**63 - 1, help="seed of scenes, poses, lighting and noise")] = 2026,
) -> None:
    """Render labelled fire/smoke images from the simulator in YOLO format (boxes from the segmentation)."""
    import numpy as np

    from sarbot.sim.camera import RenderError
    from sarbot.sim.dataset import DatasetSpec, make_dataset

    output_folder(out)
    if (out / "data.yaml").exists():
        fail(f"{out}: already holds a dataset (data.yaml); choose another --out")
    spec = DatasetSpec(images=images, images_per_scene=per_scene, val_fraction=val_fraction)
    with progress_bar() as bar:
        task = bar.add_task("rendering", total=images)
        try:
            counts = make_dataset(out, spec, np.random.default_rng(seed), lambda k, n: bar.update(task, completed=k))
        except RenderError as exc:
            fail(str(exc))
    console.print(
        f"train {counts['train_images']} images ({counts['train_fire']} fire, {counts['train_smoke']} smoke boxes), "
        f"val {counts['val_images']} ({counts['val_fire']} fire, {counts['val_smoke']} smoke) -> {out / 'data.yaml'}"
    )


def train_detector_cmd(
    data: Annotated[
        list[Path],
        typer.Option(help="YOLO data.yaml (make-dataset's, your own); repeat it to train on several sets merged"),
    ],
    out: Annotated[Path, typer.Option(help="training runs folder (weights, logs)")] = Path("runs/detector"),
    name: Annotated[str, typer.Option(help="run name: re-running the same name resumes it")] = "fire",
    epochs: Annotated[int, typer.Option(min=1)] = 100,
    imgsz: Annotated[int, typer.Option(min=32, help="input size (multiple of 32)")] = 320,
    batch: Annotated[int, typer.Option(min=1)] = 16,
    model: Annotated[str, typer.Option(help="architecture yaml (from scratch) or .pt weights to fine-tune")] = (
        "yolov8n.yaml"
    ),
    device: Annotated[str, typer.Option(help="cpu, or a CUDA device index")] = "cpu",
    seed: Annotated[int, typer.Option(min=0, max=2**63 - 1)] = 0,
    export: Annotated[Path | None, typer.Option(help="also export the best weights to this ONNX file")] = None,
    fresh: Annotated[bool, typer.Option("--fresh", help="start over instead of resuming")] = False,
    close_mosaic: Annotated[int, typer.Option("--close-mosaic", min=0, help="last N epochs without mosaic")] = 10,
    warmup_epochs: Annotated[
        float, typer.Option("--warmup-epochs", min=0.0, help="learning-rate warm-up, in epochs")
    ] = 3.0,
    pretrained: Annotated[
        Path | None,
        typer.Option(help="initial weights: an ultralytics .pt, or a YOLOv8 ONNX export (int8 or float) to rebuild"),
    ] = None,
) -> None:
    """Train YOLOv8 with the reference's augmentations and optimiser (needs the optional 'train' extra). Several
    --data sets are checked and merged into OUT/NAME/dataset first; re-running the same name resumes."""
    from sarbot.perception.datasets import DatasetError, check_dataset, merge_datasets
    from sarbot.perception.pretrained import PretrainedFormatError, save_checkpoint
    from sarbot.perception.training import TrainingUnavailableError, TrainSpec, export_onnx, train

    for d in data:
        if not d.is_file():
            fail(f"{d}: data.yaml not found")
    if imgsz % 32:
        fail(f"--imgsz {imgsz}: must be a multiple of 32")
    if pretrained is not None and not pretrained.is_file():
        fail(f"--pretrained {pretrained}: file not found")
    output_folder(out)
    run_dir = out / name
    data_yaml = data[0]
    try:
        if len(data) > 1:
            merged = run_dir / "dataset"
            if not (merged / "data.yaml").is_file() or fresh:
                with progress_bar() as bar:
                    task = bar.add_task("merging data sets", total=None)
                    counts = merge_datasets(data, merged, progress=lambda k, n: bar.update(task, completed=k, total=n))
                console.print(", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
            data_yaml = merged / "data.yaml"
        else:
            check_dataset(data_yaml)  # ultralytics would train on a bad label without a word
        start = str(pretrained) if pretrained is not None else None
        if pretrained is not None and pretrained.suffix.lower() == ".onnx":
            start = str(run_dir / "pretrained.pt")
            if not Path(start).is_file() or fresh:
                info = save_checkpoint(pretrained, start)
                console.print(f"rebuilt {info['convolutions']} convolutions of {pretrained.name} -> {start}")
    except (DatasetError, PretrainedFormatError) as exc:
        fail(str(exc))
    except TrainingUnavailableError as exc:
        fail(str(exc))
    spec = TrainSpec(
        data_yaml, out, name, model, epochs, imgsz, batch, device=device, seed=seed, close_mosaic=close_mosaic,
        warmup_epochs=warmup_epochs, pretrained=start,
    )  # fmt: skip
    try:
        best = train(spec, resume=not fresh)
        console.print(f"best weights: {best}")
        if export is not None:
            console.print(f"exported {export_onnx(best, export, imgsz)}")
    except TrainingUnavailableError as exc:
        fail(str(exc))


def eval_detector_cmd(
    images: Annotated[Path, typer.Argument(help="an image folder of a YOLO split, e.g. DATA/images/val")],
    model: Annotated[Path | None, typer.Option(help="ONNX model (default: the shipped one)")] = None,
    conf: Annotated[float, typer.Option(min=0.0, max=1.0, help="confidence for precision/recall")] = 0.35,
    class_map: Annotated[
        str | None, typer.Option("--class-map", help="dataset id=model name pairs, e.g. '0=smoke,1=fire'")
    ] = None,
    limit: Annotated[int | None, typer.Option(min=1, help="evaluate only the first N images")] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="write the figures to this JSON file")] = None,
    hard_examples: Annotated[
        Path | None,
        typer.Option(
            "--hard-examples",
            help="write the paths of images with a false detection or a missed fire to this file (one per line: "
            "a YOLO image list for training)",
        ),
    ] = None,
    plots: Annotated[
        Path | None, typer.Option(help="write pr_curve.png and confusion_matrix.png into this folder")
    ] = None,
) -> None:
    """mAP50, mAP50-95, precision and recall of an ONNX detector on a labelled split, plus the fire detection
    rate (visible fires >= 20 px) and the false-alarm rate on frames without fire or smoke."""
    import numpy as np

    from sarbot.core.atomic import atomic_write_json
    from sarbot.perception.evaluate import Sample, evaluate, load_split
    from sarbot.perception.yolo import ModelError, YoloDetector

    try:
        det = YoloDetector(model, conf_threshold=0.001, threads=2, require_hazard_classes=False)
        samples = load_split(images)
    except (ModelError, FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    names = det.names
    if class_map:
        # relabel the dataset's class ids onto the model's ids by name
        by_name = {n: k for k, n in names.items()}
        remap: dict[int, int] = {}
        for item in class_map.split(","):
            try:
                ds_id, model_name = item.split("=")
                key = int(ds_id)
                if key in remap:
                    fail(f"--class-map: dataset id {key} is mapped twice")
                remap[key] = by_name[model_name.strip()]
            except (ValueError, KeyError):
                fail(f"--class-map {item!r}: expected ID=NAME with NAME one of {sorted(by_name)}")
        samples = [
            Sample(s.image, np.column_stack([[remap.get(int(c), -1) for c in s.boxes[:, 0]], s.boxes[:, 1:]]))
            if len(s.boxes)
            else s
            for s in samples
        ]
    if limit:
        samples = samples[:limit]
    for p, what in ((json_out, "--json"), (hard_examples, "--hard-examples")):
        if p is not None:
            output_file(p, what)
    if plots is not None:
        output_folder(plots, "--plots")
    if not samples:
        fail(f"{images}: no images")

    def predict(rgb: np.ndarray) -> np.ndarray:
        r = det.raw(rgb)
        return np.array([[d.class_id, d.score, *d.box_px] for d in r], dtype=np.float64).reshape(-1, 6)

    fire_id = next((k for k, n in names.items() if n == "fire"), 0)
    with progress_bar() as bar:
        task = bar.add_task(f"evaluating {det.path.name}", total=len(samples))
        res = evaluate(
            samples, predict, names, conf, fire_class=fire_id, progress=lambda k, n: bar.update(task, completed=k)
        )
    table = Table(title=f"{det.path.name} on {images} ({res.images} images, input {det.imgsz} px)")
    for col in ("class", "instances", "mAP50", "mAP50-95", "precision", "recall"):
        table.add_column(col, justify="right")
    for c in res.classes:
        table.add_row(
            c.name, str(c.instances), f"{c.ap50:.3f}", f"{c.ap50_95:.3f}", f"{c.precision:.3f}", f"{c.recall:.3f}"
        )
    table.add_row(
        "all",
        str(sum(c.instances for c in res.classes)),
        f"{res.map50:.3f}",
        f"{res.map50_95:.3f}",
        f"{res.precision:.3f}",
        f"{res.recall:.3f}",
    )
    console.print(table)
    rate = "n/a" if res.fire_detection_rate is None else f"{100 * res.fire_detection_rate:.1f}%"
    fa = "n/a" if res.false_alarm_rate is None else f"{100 * res.false_alarm_rate:.2f}%"
    console.print(
        f"fires >= 20 px detected: {rate} of {res.fire_frames}; false-alarm frames: {fa} of {res.empty_frames}; "
        f"inference {res.ms_per_image:.1f} ms/image (conf {conf})"
    )
    for path, why in res.unreadable:
        console.print(f"[yellow]unreadable:[/] {escape(str(path))}: {escape(why)}", highlight=False)
    if res.unreadable:
        console.print(f"{len(res.unreadable)} unreadable images left out of the figures")
    if plots is not None:
        from sarbot.viz.detector_plots import save_confusion, save_pr_curves

        try:
            plots.mkdir(parents=True, exist_ok=True)
            save_pr_curves(plots / "pr_curve.png", res.pr_curves, f"{det.path.name} on {images.name}")
            save_confusion(
                plots / "confusion_matrix.png", res.confusion, [n for _, n in sorted(names.items())], f"conf {conf}"
            )
        except OSError as exc:
            fail(f"--plots {plots}: cannot write: {exc}")
        console.print(f"wrote {plots / 'pr_curve.png'} and {plots / 'confusion_matrix.png'}")
    if hard_examples is not None:
        from sarbot.core.atomic import atomic_write_text

        atomic_write_text(hard_examples, "".join(f"{p.resolve()}\n" for p in res.hard_examples))
        console.print(f"{len(res.hard_examples)} hard examples -> {hard_examples}")
    if json_out is not None:
        atomic_write_json(
            json_out,
            {
                "model": str(det.path),
                "images": res.images,
                "imgsz": det.imgsz,
                "conf": conf,
                "map50": round(res.map50, 4),
                "map50_95": round(res.map50_95, 4),
                "precision": round(res.precision, 4),
                "recall": round(res.recall, 4),
                "classes": {
                    c.name: {
                        "instances": c.instances,
                        "ap50": round(c.ap50, 4),
                        "ap50_95": round(c.ap50_95, 4),
                        "precision": round(c.precision, 4),
                        "recall": round(c.recall, 4),
                    }
                    for c in res.classes
                },
                "fire_detection_rate": res.fire_detection_rate,
                "fire_instances": res.fire_frames,
                "false_alarm_rate": res.false_alarm_rate,
                "empty_frames": res.empty_frames,
                "ms_per_image": round(res.ms_per_image, 2),
            },
        )
        console.print(f"wrote {json_out}")


def detect_cmd(
    paths: Annotated[list[Path], typer.Argument(help="images, folders of images and videos, videos")],
    model: Annotated[Path | None, typer.Option(help="ONNX model (default: the shipped one)")] = None,
    conf: Annotated[float, typer.Option(min=0.0, max=1.0, help="confidence threshold")] = 0.25,
    imgsz: Annotated[int | None, typer.Option(min=32, help="input size, for a model with a dynamic input")] = None,
    out: Annotated[Path, typer.Option(help="output folder: annotated images, detections.jsonl")] = Path("runs/detect"),
    no_save: Annotated[bool, typer.Option("--no-save", help="write detections.jsonl only")] = False,
    video_stride: Annotated[int, typer.Option("--video-stride", min=1, help="analyse every Nth video frame")] = 1,
) -> None:
    """Detect fire and smoke in photos and videos: annotated images or frames and one JSON Lines file of boxes
    (file, frame, class, confidence, box in pixels)."""
    from sarbot.perception.yolo import ModelError, YoloDetector
    from sarbot.runners.detect import InputError, collect_inputs, detect_files

    try:
        files = collect_inputs(paths)
        det = YoloDetector(model, conf_threshold=conf, threads=2, imgsz=imgsz)
    except (InputError, ModelError) as exc:
        fail(str(exc))
    output_folder(out)
    with progress_bar() as bar:
        task = bar.add_task(f"detecting ({det.path.name}, {det.imgsz} px)", total=len(files))
        try:
            s = detect_files(
                det,
                files,
                out,
                save_images=not no_save,
                video_stride=video_stride,
                progress=lambda k, n, name: bar.update(task, completed=k),
            )
        except OSError as exc:
            fail(f"--out {out}: cannot write: {exc}")
    table = Table(title=f"{det.path.name} on {len(files)} file(s), confidence >= {conf}")
    table.add_column("figure")
    table.add_column("value", justify="right")
    table.add_row("images / video frames analysed", f"{s.images} / {s.frames}")
    table.add_row("with a detection", str(s.files_with_detections))
    for name in sorted(det.names.values()):
        table.add_row(f"{name} boxes", str(s.detections.get(name, 0)))
    table.add_row("unreadable", str(len(s.unreadable)))
    console.print(table)
    for path, why in s.unreadable:
        console.print(f"[yellow]unreadable:[/] {escape(path)}: {escape(why)}", highlight=False)
    console.print(f"wrote {out / 'detections.jsonl'}" + ("" if no_save else f" and {len(s.written)} annotated images"))
    if det.licence:
        console.print(f"model licence: {escape(det.licence)}", highlight=False)
    if det.attribution:
        console.print(f"model attribution: {escape(det.attribution)}", highlight=False)
    if s.unreadable and not s.images and not s.frames:
        raise typer.Exit(2)


def register(app: typer.Typer) -> None:
    app.command("make-dataset")(make_dataset_cmd)
    app.command("train-detector")(train_detector_cmd)
    app.command("eval-detector")(eval_detector_cmd)
    app.command("detect")(detect_cmd)

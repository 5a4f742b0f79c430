"""Labelled fire/smoke images rendered by the simulator, in YOLO format (``sarbot make-dataset``).

Each scene is a built-in scenario or a random room (walls, clutter, fires with or without smoke, smoke alone,
victims as distractors). Each image puts the camera at a random collision-free pose: looking at a fire or a smoke
volume from 0.7-6 m, up to 40 degrees off-axis (so objects are also cut by the image border), or anywhere (frames
with nothing to find). Lighting and smoke density vary per image; some images get sensor noise.

Boxes come from the simulator's segmentation render, so only the visible parts of an object count: a fire's
pixels are taken with the smoke made invisible (smoke is translucent: the fire shows through it), a smoke
volume's pixels with everything drawn. Whole scenes are held back for the validation split, so that val images are
not near-copies of train images. Class ids: 0 fire, 1 smoke (as the real-photo set in ``../shared/data/fire``).

This is a data tool and may use simulator ground truth; the autonomy stack never does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import mujoco
import numpy as np
import numpy.typing as npt
import yaml

from sarbot.core.atomic import atomic_write_bytes, atomic_write_text
from sarbot.core.transforms import Pose2D
from sarbot.sim.backend import MujocoRobot
from sarbot.sim.config import SimConfig
from sarbot.world.geometry import scenario_shapes
from sarbot.world.scenario import (
    BoxObstacle,
    CylinderObstacle,
    Fire,
    RobotSpec,
    Scenario,
    Smoke,
    Victim,
    Wall,
    builtin_names,
    load_scenario,
)

CLASS_NAMES = ("fire", "smoke")
CAMERA_CLEARANCE_M = 0.3


@dataclass(frozen=True, slots=True)
class DatasetSpec:
    images: int = 1500
    images_per_scene: int = 50
    val_fraction: float = 0.2
    builtin_fraction: float = 0.3  # share of scenes that are the built-in scenarios
    min_box_px: int = 4  # boxes narrower or lower than this are not labelled
    min_pixels: int = 12
    jpeg_quality: int = 92


def random_scenario(rng: np.random.Generator, name: str) -> Scenario:
    """A random rectangular room with a partition wall, clutter, 1-2 fires (most with smoke), maybe smoke alone,
    and 0-2 victims."""
    w, h = float(rng.uniform(7.0, 16.0)), float(rng.uniform(6.0, 12.0))
    hx, hy = w / 2 - 0.6, h / 2 - 0.6
    walls = []
    if rng.random() < 0.6:
        x = float(rng.uniform(-hx / 2, hx / 2))
        walls.append(Wall(start=(x, -h / 2), end=(x, float(rng.uniform(-hy / 3, hy / 2))), thickness=0.1))

    def spot(margin: float) -> tuple[float, float]:
        return (float(rng.uniform(-hx + margin, hx - margin)), float(rng.uniform(-hy + margin, hy - margin)))

    obstacles: list[BoxObstacle | CylinderObstacle] = []
    for _ in range(int(rng.integers(0, 5))):
        if rng.random() < 0.6:
            size = (float(rng.uniform(0.3, 1.5)), float(rng.uniform(0.3, 1.5)))
            obstacles.append(
                BoxObstacle(
                    shape="box",
                    center=spot(0.9),
                    size=size,
                    height=float(rng.uniform(0.3, 1.2)),
                    yaw=float(rng.uniform(0, math.pi)),
                )
            )
        else:
            obstacles.append(
                CylinderObstacle(shape="cylinder", center=spot(0.5), radius=float(rng.uniform(0.1, 0.4)), height=1.0)
            )
    ihx, ihy = w / 2 - 0.1, h / 2 - 0.1  # inner faces of the 0.2 m outer walls

    def fit(c: tuple[float, float], r: float) -> float:
        return min(r, ihx - abs(c[0]) - 0.01, ihy - abs(c[1]) - 0.01)  # a smoke column stays inside the walls

    fires, smoke = [], []
    for _ in range(int(rng.integers(1, 3))):
        c = spot(0.6)
        s = float(rng.uniform(0.35, 1.0))
        fires.append(Fire(center=c, size=(s, s * float(rng.uniform(0.7, 1.3))), height=float(rng.uniform(0.4, 1.2))))
        if rng.random() < 0.65:
            smoke.append(
                Smoke(
                    center=c,
                    radius=fit(c, float(rng.uniform(0.8, 1.6))),
                    height=float(rng.uniform(1.5, 2.5)),
                    density=float(rng.uniform(0.2, 0.8)),
                )
            )
    if rng.random() < 0.25:
        c = spot(1.0)
        smoke.append(Smoke(center=c, radius=fit(c, float(rng.uniform(0.6, 1.4))), height=2.0, density=0.5))
    victims = [Victim(center=spot(0.5)) for _ in range(int(rng.integers(0, 3)))]
    return Scenario(
        name=name,
        size=(w, h),
        walls=walls,
        obstacles=obstacles,
        fires=fires,
        smoke=smoke,
        victims=victims,
        robot=RobotSpec(start=(0.0, 0.0, 0.0)),
    )


class SceneCamera:
    """A scenario in MuJoCo with its fire and smoke geoms indexed, rendering labelled onboard-camera views."""

    def __init__(self, scenario: Scenario, config: SimConfig | None = None) -> None:
        cfg = config or SimConfig()
        self.scenario = scenario
        self.robot = MujocoRobot(scenario, cfg, np.random.default_rng(0))
        m = self.robot.model
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(m.ngeom)]
        # geom id -> instance label (fire k / smoke k): a fire's box and its flame tongues are one object
        self.fire_of = np.full(m.ngeom + 1, -1, dtype=np.int32)
        self.smoke_of = np.full(m.ngeom + 1, -1, dtype=np.int32)
        for g, n in enumerate(names):
            parts = n.split("_")
            if parts[0] == "fire" and len(parts) >= 2 and parts[1].isdigit():
                self.fire_of[g] = int(parts[1])
            elif parts[0] == "smoke" and len(parts) >= 2 and parts[1].isdigit():
                self.smoke_of[g] = int(parts[1])
        self.smoke_geoms = np.flatnonzero(self.smoke_of[:-1] >= 0)
        self.flame_geoms = np.array([g for g, n in enumerate(names) if "_flame_" in n], dtype=np.int64)
        self._rgba0 = m.geom_rgba.copy()
        self._light0 = (m.light_diffuse.copy(), m.light_ambient.copy())
        self._head0 = (m.vis.headlight.diffuse.copy(), m.vis.headlight.ambient.copy())
        shapes = scenario_shapes(scenario)
        self._solids = [s for s in shapes if s.solid]
        self._smokes = [s for s in shapes if s.kind == "smoke"]
        self.fire_centres = [f.center for f in scenario.fires]
        self.smoke_centres = [(s.center, s.radius) for s in scenario.smoke]

    def pose_ok(self, x: float, y: float) -> bool:
        hx, hy = self.scenario.inner_half_extent
        if abs(x) > hx - CAMERA_CLEARANCE_M or abs(y) > hy - CAMERA_CLEARANCE_M:
            return False
        px, py = np.array([x]), np.array([y])
        if any(float(s.distances(px, py)[0]) < CAMERA_CLEARANCE_M for s in self._solids):
            return False
        return not any(float(s.distances(px, py)[0]) <= 0.05 for s in self._smokes)  # not inside a smoke volume

    def sample_pose(self, rng: np.random.Generator) -> Pose2D | None:
        u = rng.random()
        targets: list[tuple[float, float]] = []
        if u < 0.55 and self.fire_centres:
            targets = [self.fire_centres[int(rng.integers(len(self.fire_centres)))]]
        elif u < 0.75 and self.smoke_centres:
            targets = [self.smoke_centres[int(rng.integers(len(self.smoke_centres)))][0]]
        hx, hy = self.scenario.inner_half_extent
        for _ in range(60):
            if targets:
                tx, ty = targets[0]
                r, phi = float(rng.uniform(0.7, 6.0)), float(rng.uniform(-math.pi, math.pi))
                x, y = tx + r * math.cos(phi), ty + r * math.sin(phi)
                yaw = phi + math.pi + float(rng.uniform(-0.7, 0.7))
            else:
                x, y = float(rng.uniform(-hx, hx)), float(rng.uniform(-hy, hy))
                yaw = float(rng.uniform(-math.pi, math.pi))
            if self.pose_ok(x, y):
                return Pose2D(x, y, yaw)
        return None

    def vary(self, rng: np.random.Generator) -> None:
        """Random lighting and smoke/flame opacity for the next image."""
        m = self.robot.model
        m.geom_rgba[:] = self._rgba0
        if len(self.smoke_geoms):
            m.geom_rgba[self.smoke_geoms, 3] = rng.uniform(0.15, 0.75, len(self.smoke_geoms))
            grey = rng.uniform(0.35, 0.75, len(self.smoke_geoms))
            m.geom_rgba[self.smoke_geoms, :3] = grey[:, None]
        if len(self.flame_geoms):
            m.geom_rgba[self.flame_geoms, 3] = rng.uniform(0.4, 0.95, len(self.flame_geoms))
        light = float(rng.uniform(0.55, 1.35))
        m.light_diffuse[:] = np.clip(self._light0[0] * light, 0, 1)
        m.light_ambient[:] = np.clip(self._light0[1] * light, 0, 1)
        m.vis.headlight.diffuse[:] = np.clip(self._head0[0] * light, 0, 1)
        m.vis.headlight.ambient[:] = np.clip(self._head0[1] * light, 0, 1)

    def render(self, pose: Pose2D) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.int32], npt.NDArray[np.int32]]:
        """(RGB, fire instance per pixel, smoke instance per pixel); -1 where none."""
        r = self.robot
        r.teleport(pose)
        image, _ = r.capture()
        m = r.model
        alpha = m.geom_rgba[self.smoke_geoms, 3].copy()
        m.geom_rgba[self.smoke_geoms, 3] = 0.0  # invisible geoms are not drawn, so the fire behind shows
        seg_fire = r.segmentation()
        m.geom_rgba[self.smoke_geoms, 3] = alpha
        seg_all = r.segmentation() if len(self.smoke_geoms) else seg_fire
        fire = self.fire_of[seg_fire]
        smoke = self.smoke_of[seg_all]
        return image.rgb, fire, smoke

    def close(self) -> None:
        self.robot.close()


def instance_boxes(
    instances: npt.NDArray[np.int32], min_box_px: int, min_pixels: int
) -> list[tuple[int, int, int, int]]:
    """Bounding box (x0, y0, x1, y1; x1/y1 exclusive) of each instance id >= 0 large enough to label."""
    out = []
    for k in np.unique(instances):
        if k < 0:
            continue
        ys, xs = np.nonzero(instances == k)
        if len(xs) < min_pixels:
            continue
        x0, x1, y0, y1 = int(xs.min()), int(xs.max()) + 1, int(ys.min()), int(ys.max()) + 1
        if x1 - x0 >= min_box_px and y1 - y0 >= min_box_px:
            out.append((x0, y0, x1, y1))
    return out


def yolo_lines(boxes: list[tuple[int, tuple[int, int, int, int]]], width_px: int, height_px: int) -> str:
    """YOLO label text: ``class cx cy w h`` normalised to 0..1, one line per box."""
    lines = []
    for cls, (x0, y0, x1, y1) in boxes:
        cx, cy = (x0 + x1) / 2 / width_px, (y0 + y1) / 2 / height_px
        lines.append(f"{cls} {cx:.6f} {cy:.6f} {(x1 - x0) / width_px:.6f} {(y1 - y0) / height_px:.6f}")
    return "\n".join(lines) + ("\n" if lines else "")


def make_dataset(
    out: Path,
    spec: DatasetSpec,
    rng: np.random.Generator,
    progress: Callable[[int, int], None] | None = None,
    config: SimConfig | None = None,
) -> dict[str, int]:
    """Render ``spec.images`` labelled images into ``out`` (images/{train,val}, labels/{train,val}, data.yaml).

    Returns counts (images and boxes per split and class). ``data.yaml`` is written last: a folder with it is
    complete."""
    n_scenes = max(1, math.ceil(spec.images / spec.images_per_scene))
    n_val = max(1, round(n_scenes * spec.val_fraction)) if n_scenes > 1 else 0
    val_scenes = set(rng.choice(n_scenes, size=n_val, replace=False).tolist()) if n_val else set()
    builtins = builtin_names()
    counts = {"train_images": 0, "val_images": 0, "train_fire": 0, "train_smoke": 0, "val_fire": 0, "val_smoke": 0}
    for split in ("train", "val"):
        (out / "images" / split).mkdir(parents=True, exist_ok=True)
        (out / "labels" / split).mkdir(parents=True, exist_ok=True)
    done = 0
    for scene in range(n_scenes):
        if rng.random() < spec.builtin_fraction:
            scenario = load_scenario(builtins[int(rng.integers(len(builtins)))])
        else:
            scenario = random_scenario(rng, f"random_{scene}")
        split = "val" if scene in val_scenes else "train"
        cam = SceneCamera(scenario, config)
        try:
            for _ in range(min(spec.images_per_scene, spec.images - done)):
                pose = cam.sample_pose(rng)
                if pose is None:
                    continue
                cam.vary(rng)
                rgb, fire, smoke = cam.render(pose)
                boxes = [(0, b) for b in instance_boxes(fire, spec.min_box_px, spec.min_pixels)]
                boxes += [(1, b) for b in instance_boxes(smoke, spec.min_box_px, spec.min_pixels)]
                if rng.random() < 0.3:
                    noise = rng.normal(0.0, float(rng.uniform(2.0, 10.0)), rgb.shape)
                    rgb = np.clip(rgb.astype(np.float64) + noise, 0, 255).astype(np.uint8)
                stem = f"{scene:04d}_{done:06d}"
                ok, jpg = cv2.imencode(
                    ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, spec.jpeg_quality]
                )
                assert ok
                atomic_write_bytes(out / "images" / split / f"{stem}.jpg", jpg.tobytes())
                atomic_write_text(out / "labels" / split / f"{stem}.txt", yolo_lines(boxes, rgb.shape[1], rgb.shape[0]))
                counts[f"{split}_images"] += 1
                counts[f"{split}_fire"] += sum(1 for c, _ in boxes if c == 0)
                counts[f"{split}_smoke"] += sum(1 for c, _ in boxes if c == 1)
                done += 1
                if progress is not None:
                    progress(done, spec.images)
        finally:
            cam.close()
    data = {
        "path": str(out.resolve()),
        "train": "images/train",
        "val": "images/val",
        "names": dict(enumerate(CLASS_NAMES)),
    }
    atomic_write_text(out / "data.yaml", yaml.safe_dump(data, sort_keys=False))
    return counts

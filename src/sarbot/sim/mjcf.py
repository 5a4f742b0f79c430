"""Builds the MuJoCo model (MJCF) of a scenario and the TurtleBot3 Waffle programmatically.

Geom groups: 0 structure (walls, obstacles), 1 hazards (fires, victims), 2 floor, 3 robot, 4 visual only
(smoke, flames; no collisions). The LiDAR casts against groups 0 and 1 only, so it never sees the robot, the
floor or smoke; the onboard camera shows every group but the robot's own. A world with a team holds one Waffle
per robot: robot 0's names are the single robot's, robot k's carry the suffix ``_k`` (:func:`robot_name`); each
LiDAR then also casts against group 3 with its own base body excluded, so it sees its teammates.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import cv2
import numpy as np

from sarbot.sim.config import SimConfig
from sarbot.world.geometry import Shape2D, scenario_shapes
from sarbot.world.scenario import Scenario

GROUP_STRUCTURE, GROUP_HAZARD, GROUP_FLOOR, GROUP_ROBOT, GROUP_VISUAL = 0, 1, 2, 3, 4
LIDAR_GROUPS = np.array([1, 1, 0, 0, 0, 0], dtype=np.uint8)
TEAM_LIDAR_GROUPS = np.array([1, 1, 0, 1, 0, 0], dtype=np.uint8)  # teammates too (the own base body excluded)

BASE_BODY = "base_footprint"
LEFT_WHEEL, RIGHT_WHEEL = "wheel_left_joint", "wheel_right_joint"
ONBOARD_CAMERA, TOPDOWN_CAMERA = "camera_rgb", "topdown"
SCAN_SITE = "base_scan"

VICTIM_RGBA = "0.08 0.18 0.78 1"  # HSV (OpenCV) about (115, 230, 200): inside the reference's victim range
SKIN_RGBA = "0.87 0.67 0.53 1"


def robot_name(name: str, index: int) -> str:
    """The name of a robot's element in the model: robot 0 keeps the single robot's names."""
    return name if index == 0 else f"{name}_{index}"


@dataclass(frozen=True, slots=True)
class BuiltModel:
    xml: str
    assets: dict[str, bytes]


def flame_texture(size_px: int = 128) -> bytes:
    """A procedural flame image (PNG): tongues of white-yellow, orange and red over dark embers. Deterministic."""
    h = w = size_px
    xs = np.linspace(0.0, 1.0, w)
    # flame height per column: a few overlapping tongues
    top = 0.55 + 0.2 * np.sin(xs * 2 * math.pi * 3.0) ** 2 + 0.12 * np.sin(xs * 2 * math.pi * 7.0 + 1.0)
    rows = np.linspace(1.0, 0.0, h)[:, None]  # 1 at the image top, 0 at the bottom
    t = rows / np.clip(top[None, :], 0.2, 1.0)
    img = np.zeros((h, w, 3), dtype=np.uint8)
    img[...] = (30, 10, 90)  # BGR embers
    img[t < 1.0] = (0, 40, 220)
    img[t < 0.75] = (0, 140, 255)
    img[t < 0.45] = (120, 230, 255)
    img[t < 0.2] = (200, 250, 255)
    # MuJoCo's cube mapping lays image rows along a side face's horizontal: rotate so flames rise upwards.
    img = np.ascontiguousarray(np.rot90(img, k=-1))
    ok, png = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover - cv2 always encodes a uint8 image
        raise RuntimeError("cannot encode flame texture")
    return png.tobytes()


def _fmt(*v: float) -> str:
    return " ".join(f"{x:.6g}" for x in v)


def _shape_geom(
    parent: ET.Element,
    s: Shape2D,
    name: str,
    group: int,
    rgba: str | None = None,
    material: str | None = None,
    z0: float = 0.0,
    height: float | None = None,
) -> ET.Element:
    hh = (height if height is not None else s.height_m) / 2
    attrs = {"name": name, "group": str(group), "pos": _fmt(s.cx, s.cy, z0 + hh)}
    if s.geom == "box":
        attrs |= {"type": "box", "size": _fmt(s.hx, s.hy, hh), "euler": _fmt(0, 0, math.degrees(s.yaw))}
    else:
        attrs |= {"type": "cylinder", "size": _fmt(s.radius, hh)}
    if rgba:
        attrs["rgba"] = rgba
    if material:
        attrs["material"] = material
    return ET.SubElement(parent, "geom", attrs)


def _robot(world: ET.Element, cfg: SimConfig, index: int = 0) -> None:
    def n(name: str) -> str:
        return robot_name(name, index)

    rc = cfg.robot
    r, sep = rc.wheel_radius_m, rc.wheel_separation_m
    x_rear, x_front = rc.footprint_x_m
    body = ET.SubElement(world, "body", {"name": n(BASE_BODY), "pos": "0 0 0"})
    ET.SubElement(body, "freejoint", {"name": n("base_free")})
    wheel_mass, caster_mass = 0.08, 0.02
    chassis_mass = rc.mass_kg - 2 * wheel_mass - 2 * caster_mass
    z_bottom = 0.02
    ET.SubElement(
        body,
        "geom",
        {
            "name": n("chassis"),
            "type": "box",
            "group": str(GROUP_ROBOT),
            "mass": _fmt(chassis_mass),
            "pos": _fmt((x_rear + x_front) / 2, 0, (z_bottom + rc.height_m) / 2),
            "size": _fmt((x_front - x_rear) / 2, rc.footprint_width_m / 2, (rc.height_m - z_bottom) / 2),
            "rgba": "0.25 0.25 0.28 1",
        },
    )
    for side, y in (("left", sep / 2), ("right", -sep / 2)):
        wb = ET.SubElement(body, "body", {"name": n(f"wheel_{side}"), "pos": _fmt(0, y, r)})
        ET.SubElement(
            wb,
            "joint",
            {
                "name": n(f"wheel_{side}_joint"),
                "type": "hinge",
                "axis": "0 1 0",
                "armature": "0.0005",
                "damping": "0.0001",
            },
        )
        # contact through a 6 mm wide tread: a rigid cylinder as wide as the tyre (18 mm) touches the floor at both
        # rims and scrubs when turning, skewing the turn rate against the odometry model by 0.4 %
        ET.SubElement(
            wb,
            "geom",
            {
                "name": n(f"wheel_{side}_geom"),
                "type": "cylinder",
                "zaxis": "0 1 0",
                "size": _fmt(r, rc.tread_width_m / 2),
                "mass": _fmt(wheel_mass),
                "group": str(GROUP_ROBOT),
                "friction": "1.0 0.005 0.0001",
                "solref": "0.005 1",
                "priority": "1",
                "rgba": "0.1 0.1 0.1 1",
            },
        )
        ET.SubElement(
            wb,
            "geom",
            {
                "name": n(f"wheel_{side}_tyre"),
                "type": "cylinder",
                "zaxis": "0 1 0",
                "size": _fmt(r * 0.999, rc.wheel_width_m / 2),
                "mass": "0",
                "contype": "0",
                "conaffinity": "0",
                "group": str(GROUP_ROBOT),
                "rgba": "0.1 0.1 0.1 1",
            },
        )
    caster_r = 0.01
    # The Waffle has two rear ball casters; one on the centre line gives the same support polygon's depth with a
    # statically determinate three-point stance, so both drive wheels always carry load (with four stiff
    # contacts the body rocks onto three and a wheel lifts, which skews turning).
    ET.SubElement(
        body,
        "geom",
        {
            "name": n("caster"),
            "type": "sphere",
            "size": _fmt(caster_r),
            "pos": _fmt(-0.177, 0.0, caster_r),
            "condim": "1",
            "priority": "1",
            "friction": "0 0 0",
            "mass": _fmt(2 * caster_mass),
            "solref": "0.005 1",
            "group": str(GROUP_ROBOT),
            "rgba": "0.6 0.6 0.6 1",
        },
    )
    lx, ly, lz = rc.lidar_mount_m
    ET.SubElement(
        body, "site", {"name": n(SCAN_SITE), "pos": _fmt(lx, ly, lz), "size": "0.02", "group": str(GROUP_ROBOT)}
    )
    ET.SubElement(
        body,
        "geom",
        {
            "name": n("lidar_housing"),
            "type": "cylinder",
            "size": "0.035 0.01",
            "pos": _fmt(lx, ly, lz - 0.01),
            "group": str(GROUP_ROBOT),
            "mass": "0",
            "contype": "0",
            "conaffinity": "0",
            "rgba": "0.15 0.15 0.15 1",
        },
    )
    cx, cy, cz = rc.camera_mount_m
    cam = cfg.camera
    fovy = 2 * math.degrees(math.atan(math.tan(math.radians(cam.hfov_deg) / 2) * cam.height_px / cam.width_px))
    # MuJoCo cameras look along their -z with +y up: image right = body -y, image up = body +z.
    ET.SubElement(
        body,
        "camera",
        {"name": n(ONBOARD_CAMERA), "pos": _fmt(cx, cy, cz), "xyaxes": "0 -1 0 0 0 1", "fovy": _fmt(fovy)},
    )


def build_mjcf(scenario: Scenario, cfg: SimConfig, robots: int = 1) -> BuiltModel:
    """MJCF text and assets for ``scenario`` with ``robots`` Waffles (placed by the backend at their starts)."""
    W, H = scenario.size
    extent = max(W, H) / 2 + 1.0
    root = ET.Element("mujoco", {"model": f"sarbot_{scenario.name}"})
    ET.SubElement(root, "compiler", {"angle": "degree", "autolimits": "true"})
    ET.SubElement(root, "option", {"timestep": _fmt(1.0 / cfg.physics_hz), "integrator": "implicitfast"})
    ET.SubElement(root, "statistic", {"extent": _fmt(extent), "center": "0 0 0.5"})
    visual = ET.SubElement(root, "visual")
    # sarbot's renderers size their offscreen buffers themselves (sim/camera.py); 1280 is for other viewers of the
    # model (a saved scene opened elsewhere), the samples are the camera's setting
    ET.SubElement(visual, "global", {"offwidth": "1280", "offheight": "1280"})
    ET.SubElement(visual, "quality", {"shadowsize": "0", "offsamples": str(cfg.camera.antialias_samples)})
    ET.SubElement(visual, "headlight", {"ambient": "0.35 0.35 0.35", "diffuse": "0.45 0.45 0.45", "specular": "0 0 0"})
    ET.SubElement(visual, "map", {"znear": _fmt(cfg.camera.near_m / extent), "zfar": _fmt(cfg.camera.far_m / extent)})

    asset = ET.SubElement(root, "asset")
    ET.SubElement(
        asset,
        "texture",
        {
            "name": "sky",
            "type": "skybox",
            "builtin": "gradient",
            "width": "64",
            "height": "64",
            "rgb1": "0.42 0.44 0.48",
            "rgb2": "0.12 0.12 0.14",
        },
    )
    ET.SubElement(
        asset,
        "texture",
        {
            "name": "floor_tex",
            "type": "2d",
            "builtin": "checker",
            "width": "256",
            "height": "256",
            "rgb1": "0.55 0.55 0.52",
            "rgb2": "0.48 0.48 0.45",
        },
    )
    ET.SubElement(asset, "material", {"name": "floor", "texture": "floor_tex", "texrepeat": _fmt(W / 2, H / 2)})
    ET.SubElement(asset, "texture", {"name": "fire_tex", "type": "cube", "file": "flame.png"})
    ET.SubElement(
        asset,
        "material",
        {"name": "fire", "texture": "fire_tex", "emission": "0.9", "specular": "0", "rgba": "1 1 1 1"},
    )
    ET.SubElement(asset, "material", {"name": "wall", "rgba": "0.78 0.76 0.72 1", "specular": "0.05"})
    ET.SubElement(asset, "material", {"name": "obstacle", "rgba": "0.55 0.42 0.28 1", "specular": "0.05"})

    world = ET.SubElement(root, "worldbody")
    ET.SubElement(
        world,
        "light",
        {
            "name": "sun",
            "directional": "true",
            "pos": "0 0 10",
            "dir": "0.3 0.2 -1",
            "diffuse": "0.55 0.55 0.55",
            "castshadow": "false",
        },
    )
    ET.SubElement(
        world,
        "geom",
        {
            "name": "floor",
            "type": "plane",
            "size": _fmt(W / 2 + 1, H / 2 + 1, 0.1),
            "material": "floor",
            "group": str(GROUP_FLOOR),
            "friction": "1.0 0.005 0.0001",
        },
    )
    counts: dict[str, int] = {}
    for s in scenario_shapes(scenario):
        k = counts.get(s.kind, 0)
        counts[s.kind] = k + 1
        name = f"{s.kind}_{k}"
        if s.kind in ("outer_wall", "wall"):
            _shape_geom(world, s, name, GROUP_STRUCTURE, material="wall")
        elif s.kind == "obstacle":
            _shape_geom(world, s, name, GROUP_STRUCTURE, material="obstacle")
        elif s.kind == "fire":
            _shape_geom(world, s, name, GROUP_HAZARD, material="fire")
            for f, (dx, dy, scale) in enumerate(((0.0, 0.0, 1.0), (0.18, 0.1, 0.7), (-0.15, -0.12, 0.6))):
                # translucent flame tongues above the burning box: visual only
                ET.SubElement(
                    world,
                    "geom",
                    {
                        "name": f"{name}_flame_{f}",
                        "type": "ellipsoid",
                        "group": str(GROUP_VISUAL),
                        "contype": "0",
                        "conaffinity": "0",
                        "mass": "0",
                        "pos": _fmt(s.cx + dx * s.hx, s.cy + dy * s.hy, s.height_m + 0.2 * scale),
                        "size": _fmt(0.6 * s.hx * scale, 0.6 * s.hy * scale, 0.3 * scale),
                        "rgba": "1.0 0.45 0.05 0.75",
                        "material": "fire",
                    },
                )
        elif s.kind == "victim":
            body_h = s.height_m - 0.3
            _shape_geom(world, s, name, GROUP_HAZARD, rgba=VICTIM_RGBA, height=body_h)
            ET.SubElement(
                world,
                "geom",
                {
                    "name": f"{name}_head",
                    "type": "sphere",
                    "group": str(GROUP_HAZARD),
                    "size": "0.15",
                    "pos": _fmt(s.cx, s.cy, body_h + 0.15),
                    "rgba": SKIN_RGBA,
                },
            )
        elif s.kind == "smoke":
            density = next(sm.density for k2, sm in enumerate(scenario.smoke) if f"smoke.{k2}" == s.field)
            g = _shape_geom(world, s, name, GROUP_VISUAL, rgba=_fmt(0.55, 0.55, 0.55, 0.85 * density))
            g.set("contype", "0")
            g.set("conaffinity", "0")
            g.set("mass", "0")
    for k in range(robots):
        _robot(world, cfg, k)
    ET.SubElement(
        world,
        "camera",
        {
            "name": TOPDOWN_CAMERA,
            "pos": _fmt(0, 0, 8),
            "xyaxes": "1 0 0 0 1 0",
            "projection": "orthographic",
            "fovy": _fmt(max(W, H) + 1.0),
        },
    )

    rc = cfg.robot
    max_w = rc.max_linear_mps / rc.wheel_radius_m * 1.2
    act = ET.SubElement(root, "actuator")
    for k, side in ((k, side) for k in range(robots) for side in ("left", "right")):
        ET.SubElement(
            act,
            "velocity",
            {
                "name": robot_name(f"motor_{side}", k),
                "joint": robot_name(f"wheel_{side}_joint", k),
                "kv": _fmt(rc.motor_gain_nm_per_radps),
                "ctrlrange": _fmt(-max_w, max_w),
                "forcerange": _fmt(-rc.motor_torque_limit_nm, rc.motor_torque_limit_nm),
            },
        )
    ET.indent(root)
    return BuiltModel(ET.tostring(root, encoding="unicode"), {"flame.png": flame_texture()})

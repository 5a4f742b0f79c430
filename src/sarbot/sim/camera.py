"""Onboard RGB-D camera: MuJoCo offscreen rendering (EGL) of the colour and depth images from one camera, so that
depth is aligned pixel for pixel with colour. Shadows and reflections are off by default (about 13 ms a frame
with a software renderer instead of about 60 ms)."""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

from sarbot.sim.mjcf import GROUP_ROBOT


class RenderError(RuntimeError):
    """Offscreen rendering is unavailable (no EGL/OSMesa); the message says what to install."""


class CameraRenderer:
    """Renders RGB, depth (z-depth, m) and segmentation (geom ids) images of one named camera."""

    def __init__(self, model: mujoco.MjModel, camera: str, width_px: int, height_px: int, far_m: float,
                 shadows: bool = False, reflections: bool = False, show_robot: bool = False) -> None:
        try:
            self._renderer = mujoco.Renderer(model, height_px, width_px)
        except Exception as exc:  # the GL back end raises assorted errors when no context can be made
            raise RenderError(
                f"cannot create an offscreen renderer with MUJOCO_GL={__import__('os').environ.get('MUJOCO_GL')}: "
                f"{exc}. Install libegl1 libegl-mesa0 libgl1 (make setup does), or set MUJOCO_GL=osmesa."
            ) from exc
        self._camera = camera
        self._far_m = far_m
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = 1
        if not show_robot:
            self._option.geomgroup[GROUP_ROBOT] = 0
        self._shadows, self._reflections = shadows, reflections

    def _update(self, data: mujoco.MjData) -> None:
        self._renderer.update_scene(data, camera=self._camera, scene_option=self._option)
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self._shadows)
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(self._reflections)

    def rgb(self, data: mujoco.MjData) -> npt.NDArray[np.uint8]:
        self._update(data)
        return np.asarray(self._renderer.render(), dtype=np.uint8).copy()

    def depth(self, data: mujoco.MjData) -> npt.NDArray[np.float32]:
        self._renderer.enable_depth_rendering()
        try:
            self._update(data)
            d = np.asarray(self._renderer.render(), dtype=np.float32).copy()
        finally:
            self._renderer.disable_depth_rendering()
        d[d >= self._far_m * 0.999] = np.inf
        return d

    def segmentation(self, data: mujoco.MjData) -> npt.NDArray[np.int32]:
        """Geom id per pixel (-1 for background or non-geom objects)."""
        self._renderer.enable_segmentation_rendering()
        try:
            self._update(data)
            seg = np.asarray(self._renderer.render()).copy()
        finally:
            self._renderer.disable_segmentation_rendering()
        ids = seg[..., 0].astype(np.int32)
        ids[seg[..., 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
        return ids

    def close(self) -> None:
        self._renderer.close()

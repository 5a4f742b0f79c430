"""Onboard RGB-D camera by MuJoCo offscreen rendering (EGL by default).

One render pass gives both images: the colour buffer and the depth buffer are read back together
(``mjr_readPixels``), so depth is aligned pixel for pixel with colour and costs no second pass. Depth is z-depth
along the optical axis in metres, recovered from MuJoCo's reversed-Z float depth buffer (the inverse of the
OpenGL perspective projection, as in MuJoCo's own Renderer). Translucent geoms (smoke, flame tongues) are not
written to the depth buffer: depth sees through them (a real depth camera would range dense smoke). Shadows,
reflections and the skybox are off (a software renderer draws 640x480 in about 12 ms).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
import numpy.typing as npt

from sarbot.sim.mjcf import GROUP_ROBOT


class RenderError(RuntimeError):
    """Offscreen rendering is unavailable (no EGL/OSMesa); the message says what to install."""


class CameraRenderer:
    """Renders one named camera of a model: RGB + depth in one pass, or a segmentation image (geom ids)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        camera: str,
        width_px: int,
        height_px: int,
        far_m: float,
        shadows: bool = False,
        reflections: bool = False,
        show_robot: bool = False,
        samples: int | None = None,
    ) -> None:
        self._model = model
        self._w, self._h = width_px, height_px
        # the offscreen buffer is made at the model's offwidth x offheight with its offsamples when the context is:
        # this renderer's own size (a buffer for the largest view would hold several times the pixels, and with
        # multisampling four samples of each) and ``samples`` (None: the model's); the model is left as it was
        saved = (model.vis.global_.offwidth, model.vis.global_.offheight, model.vis.quality.offsamples)
        model.vis.global_.offwidth, model.vis.global_.offheight = width_px, height_px
        if samples is not None:
            model.vis.quality.offsamples = samples
        try:
            self._gl = mujoco.GLContext(width_px, height_px)
            self._gl.make_current()
            self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        except Exception as exc:  # the GL back ends raise assorted errors when no context can be made
            raise RenderError(
                f"cannot create an offscreen OpenGL context with MUJOCO_GL={os.environ.get('MUJOCO_GL')}: {exc}. "
                "Install libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri (make run/test do), or set MUJOCO_GL=osmesa."
            ) from exc
        finally:
            model.vis.global_.offwidth, model.vis.global_.offheight, model.vis.quality.offsamples = saved
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._ctx)
        self._ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self._cam.fixedcamid < 0:
            raise ValueError(f"no camera named {camera!r} in the model")
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = 1
        if not show_robot:
            self._option.geomgroup[GROUP_ROBOT] = 0
        self._shadows, self._reflections = shadows, reflections
        self._rect = mujoco.MjrRect(0, 0, width_px, height_px)
        self._rgb = np.empty((height_px, width_px, 3), dtype=np.uint8)
        self._depth = np.empty((height_px, width_px), dtype=np.float32)
        self._far_m = far_m
        extent = model.stat.extent
        zn, zf = np.float32(model.vis.map.znear * extent), np.float32(model.vis.map.zfar * extent)
        self._clip_far_m = float(zf)
        # reversed-Z perspective: depth_m = d / (buffer + c)
        c = -(zf + zn) / (zf - zn)
        d = -(np.float32(2) * zf * zn) / (zf - zn)
        self._c, self._d = float(np.float32(-0.5) * c - np.float32(0.5)), float(np.float32(-0.5) * d)

    def _render(self, data: mujoco.MjData, segmentation: bool = False) -> None:
        self._gl.make_current()
        mujoco.mjv_updateScene(
            self._model, data, self._option, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL.value, self._scene
        )
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self._shadows)
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(self._reflections)
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = int(segmentation)
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = int(segmentation)
        mujoco.mjr_render(self._rect, self._scene, self._ctx)

    def rgbd(self, data: mujoco.MjData) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.float32]]:
        """(RGB HxWx3 uint8, depth HxW float32 in metres, inf past the far limit), row 0 at the top."""
        self._render(data)
        mujoco.mjr_readPixels(self._rgb, self._depth, self._rect, self._ctx)
        rgb = np.ascontiguousarray(self._rgb[::-1])
        depth = (self._d / (self._depth[::-1].astype(np.float64) + self._c)).astype(np.float32)
        depth[depth >= min(self._far_m, self._clip_far_m * 0.999)] = np.inf
        return rgb, depth

    def rgb(self, data: mujoco.MjData) -> npt.NDArray[np.uint8]:
        self._render(data)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._ctx)
        return np.ascontiguousarray(self._rgb[::-1])

    def segmentation(self, data: mujoco.MjData) -> npt.NDArray[np.int32]:
        """Geom id per pixel, -1 for the background and for non-geom objects (ground truth for labels/tests)."""
        self._render(data, segmentation=True)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._ctx)
        img = self._rgb[::-1].astype(np.int64)
        segid = img[..., 0] + img[..., 1] * 256 + img[..., 2] * 65536  # 0 = background, else scene geom + 1
        lut = np.full(self._scene.ngeom + 1, -1, dtype=np.int32)
        for k in range(self._scene.ngeom):
            g = self._scene.geoms[k]
            if g.segid >= 0 and g.objtype == int(mujoco.mjtObj.mjOBJ_GEOM):
                lut[g.segid + 1] = g.objid
        return np.asarray(lut[np.clip(segid, 0, self._scene.ngeom)], dtype=np.int32)

    def close(self) -> None:
        if getattr(self, "_ctx", None) is not None:
            self._ctx.free()
            self._gl.free()
            self._ctx = None

"""Offscreen RGB, depth and segmentation from the wrist camera (``MUJOCO_GL=egl`` on CPU).

The camera's intrinsics come from the compiled model (D435-like, ``arm_constants``), so the
OpenCV camera matrix returned here is the one the rendered images obey: pixel centres at
integer coordinates, principal point at ``(W - 1) / 2, (H - 1) / 2`` (no principal offset).
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

__all__ = ["Frames", "WristCamera", "camera_matrix"]


class Frames(NamedTuple):
    """One capture. rgb: (H, W, 3) uint8; depth: (H, W) float32 m along the optical axis;
    segmentation: (H, W) int32 geom id (-1 background)."""

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray


def camera_matrix(model: mujoco.MjModel, camera: int, width: int, height: int) -> np.ndarray:
    """(3, 3) OpenCV intrinsics of ``camera`` rendered at ``width`` x ``height`` px."""
    fy = 0.5 * height / np.tan(0.5 * np.deg2rad(model.cam_fovy[camera]))
    fx = fy  # square pixels (MuJoCo keeps the aspect of the viewport)
    return np.array([[fx, 0.0, 0.5 * width - 0.5], [0.0, fy, 0.5 * height - 0.5], [0, 0, 1]])


class WristCamera:
    """Renders the named camera. Args: model; camera name; width, height in px; ``fast``
    turns shadows, reflections and the skybox off (about 6x faster on llvmpipe)."""

    def __init__(self, model: mujoco.MjModel, camera: str, width: int = 320, height: int = 240,
                 fast: bool = False):  # fmt: skip
        self.model, self.camera = model, model.camera(camera).id
        self.width, self.height = width, height
        self._r = mujoco.Renderer(model, height, width)
        if fast:
            for f in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                      mujoco.mjtRndFlag.mjRND_SKYBOX):  # fmt: skip
                self._r.scene.flags[f] = 0
        self.K = camera_matrix(model, self.camera, width, height)

    def capture(self, data: mujoco.MjData, depth: bool = True, seg: bool = True) -> Frames:
        r = self._r
        r.update_scene(data, camera=self.camera)
        rgb = r.render().copy()
        d = s = None
        if depth:
            r.enable_depth_rendering()
            r.update_scene(data, camera=self.camera)
            d = r.render().copy()
            r.disable_depth_rendering()
        if seg:
            r.enable_segmentation_rendering()
            r.update_scene(data, camera=self.camera)
            raw = r.render()
            r.disable_segmentation_rendering()
            s = np.where(raw[:, :, 1] == int(mujoco.mjtObj.mjOBJ_GEOM), raw[:, :, 0], -1)
        return Frames(rgb, d, s)

    def pose(self, data: mujoco.MjData) -> np.ndarray:
        """(4, 4) world pose of the OpenCV camera frame (x right, y down, z forward)."""
        T = np.eye(4)
        R = data.cam_xmat[self.camera].reshape(3, 3)
        T[:3, :3] = R @ np.diag([1.0, -1.0, -1.0])  # MuJoCo camera looks along -z, y up
        T[:3, 3] = data.cam_xpos[self.camera]
        return T

    def close(self):
        self._r.close()

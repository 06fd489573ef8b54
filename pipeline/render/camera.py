"""Pinhole camera maths shared by the scene (placement) and the labels (projection).

Camera frame, named once: ``forward`` points from the camera to its target,
``right`` is image +x (columns grow to the right), ``up`` is image -y (rows grow
downward). Pixel coordinates are continuous, (0, 0) at the top-left corner of the
top-left pixel, so pixel (i, j) has its centre at (i + 0.5, j + 0.5). The field
of view is horizontal, as ``render.py`` gives it to Mitsuba (``fov_axis: x``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from pipeline.config import CameraConfig


@dataclass(frozen=True)
class Camera:
    """A posed pinhole camera.

    Attributes
    ----------
    origin : (3,) float64
        Position in head space, metres.
    world_from_camera : (4, 4) float64
        Columns: right, up, forward, origin (camera looks along its +forward).
    fx, fy, cx, cy : float
        Intrinsics in pixels (square pixels: fx == fy).
    width, height : int
    """

    origin: np.ndarray
    world_from_camera: np.ndarray
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project head-space points.

        Parameters
        ----------
        points : (L, 3) float
            Head space, metres.

        Returns
        -------
        pixels : (L, 2) float64
            (x, y) in pixel coordinates (see module docstring).
        z : (L,) float64
            Distance along ``forward`` (camera-space depth), metres.
        """
        rel = np.asarray(points, np.float64) - self.origin
        right, up, forward = (self.world_from_camera[:3, i] for i in range(3))
        z = rel @ forward
        x = self.cx + self.fx * (rel @ right) / z
        y = self.cy - self.fy * (rel @ up) / z
        return np.column_stack([x, y]), z

    def to_json(self) -> dict:
        """Intrinsics and extrinsics for labels (OpenCV-style K plus world_from_camera)."""
        return {
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "world_from_camera": self.world_from_camera.tolist(),
            "convention": "columns right, up, forward, origin; pixel (0,0) = top-left corner",
        }


def camera_origin(camera: CameraConfig) -> np.ndarray:
    """Camera position: ``distance`` from ``target`` at ``yaw`` (about +Y, positive
    toward the subject's left) and ``pitch`` (positive from above), degrees."""
    yaw, pitch = math.radians(camera.yaw), math.radians(camera.pitch)
    direction = np.array(
        [math.sin(yaw) * math.cos(pitch), math.sin(pitch), math.cos(yaw) * math.cos(pitch)]
    )
    return np.asarray(camera.target, np.float64) + camera.distance * direction


def at_frame(camera: CameraConfig, index: int, n_frames: int) -> CameraConfig:
    """The camera of frame ``index``: ``turntable`` degrees of yaw spread linearly over
    frames 0..n_frames-1 (the first frame at ``yaw``)."""
    if camera.turntable == 0.0 or n_frames < 2:
        return camera
    yaw = camera.yaw + camera.turntable * index / (n_frames - 1)
    return dataclasses.replace(camera, yaw=yaw)


def fit_face(camera: CameraConfig, points: np.ndarray, resolution: tuple[int, int]) -> CameraConfig:
    """The camera re-aimed at the centre of ``points (L, 3)`` (head space) from the
    distance at which their bounding box fills ``camera.fit_face`` of the image height
    (or width, if that is the tighter one). A camera without ``fit_face`` is returned."""
    if camera.fit_face is None or len(points) == 0:
        return camera
    lo, hi = points.min(0), points.max(0)
    centre = 0.5 * (lo + hi)
    width, height = resolution
    tan_x = math.tan(math.radians(camera.fov) / 2)
    tan_y = tan_x * height / width
    half_h, half_w = 0.5 * (hi[1] - lo[1]), 0.5 * (hi[0] - lo[0])
    depth = 0.5 * (hi[2] - lo[2])  # the nearest landmarks sit this far in front of the centre
    distance = max(half_h / tan_y, half_w / tan_x) / camera.fit_face + depth
    return dataclasses.replace(
        camera, target=tuple(float(c) for c in centre), distance=float(distance)
    )


def build(camera: CameraConfig, resolution: tuple[int, int]) -> Camera:
    """The camera a config describes, at ``resolution`` (W, H) pixels."""
    origin = camera_origin(camera)
    forward = np.asarray(camera.target, np.float64) - origin
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    world_from_camera = np.eye(4)
    world_from_camera[:3, 0], world_from_camera[:3, 1] = right, up
    world_from_camera[:3, 2], world_from_camera[:3, 3] = forward, origin
    width, height = resolution
    focal = (width / 2) / math.tan(math.radians(camera.fov) / 2)
    return Camera(origin, world_from_camera, focal, focal, width / 2, height / 2, width, height)

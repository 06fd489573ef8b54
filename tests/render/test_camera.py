"""Camera maths: projection agrees with what Mitsuba renders."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.config import CameraConfig
from pipeline.render import camera


def test_target_projects_to_image_centre_and_axes_are_image_axes():
    cam = camera.build(
        CameraConfig(fov=40.0, distance=1.0, yaw=25.0, pitch=10.0, target=(0.0, 0.1, 0.0)),
        (200, 100),
    )
    pixels, z = cam.project(np.array([[0.0, 0.1, 0.0]]))
    np.testing.assert_allclose(pixels[0], [100.0, 50.0], atol=1e-9)
    assert z[0] == pytest.approx(1.0)
    right, up = cam.world_from_camera[:3, 0], cam.world_from_camera[:3, 1]
    px_right, _ = cam.project(np.array([[0.0, 0.1, 0.0]]) + 0.01 * right)
    px_up, _ = cam.project(np.array([[0.0, 0.1, 0.0]]) + 0.01 * up)
    assert px_right[0, 0] > 100 and px_right[0, 1] == pytest.approx(50.0)
    assert px_up[0, 1] < 50 and px_up[0, 0] == pytest.approx(100.0)


def test_horizontal_fov_spans_the_image_width():
    cam = camera.build(CameraConfig(fov=90.0, distance=1.0, target=(0.0, 0.0, 0.0)), (64, 32))
    # At 90 degrees horizontal, a point 1 m to the side at 1 m depth lands on the right edge.
    pixels, _ = cam.project(np.array([[1.0, 0.0, 0.0]]))
    assert pixels[0, 0] == pytest.approx(64.0)


def test_front_camera_sees_subject_left_on_image_right():
    cam = camera.build(CameraConfig(distance=0.7, target=(0.0, 0.0, 0.0)), (100, 100))
    pixels, _ = cam.project(np.array([[0.05, 0.0, 0.1]]))  # +X = subject's left
    assert pixels[0, 0] > 50


def test_fit_face_frames_the_points():
    points = np.array([[-0.05, -0.1, 0.05], [0.05, 0.04, 0.1]])
    fitted = camera.fit_face(CameraConfig(fov=30.0, fit_face=0.8), points, (100, 100))
    cam = camera.build(fitted, (100, 100))
    np.testing.assert_allclose(fitted.target, [0.0, -0.03, 0.075])
    corners = np.array([[x, y, 0.1] for x in (-0.05, 0.05) for y in (-0.1, 0.04)])
    pixels, _ = cam.project(corners)
    span = pixels[:, 1].max() - pixels[:, 1].min()
    assert 75 <= span <= 85  # the taller extent fills 80 % of the height (front plane)
    assert camera.fit_face(CameraConfig(), points, (100, 100)) == CameraConfig()

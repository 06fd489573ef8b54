"""Axes, units, shape letters and naming, fixed once for the whole project.

Head space (every array after the asset boundary):
    right-handed, metres; +Y up, +Z out of the face (toward the default camera),
    +X toward the subject's left, so an AU's ``L`` side has x > 0.
    Origin on the mid-sagittal plane (x = 0), at the height of the eyeball centres
    (y = 0), z = 0 roughly through the ear canals. Chin-to-crown height is about
    ``HEAD_HEIGHT`` metres.

Units: metres in arrays; degrees in YAML, radians in code; seconds in YAML, frame
indices only from ``timeline.py``. Intensities and contraction factors lie in
[0, 1]. Colour is linear float32 everywhere except the JPG writer (sRGB).

Images are ``(H, W, C)``, row 0 on top. Frame indices are 0-based in arrays and
1-based only in file names and labels (``<job>.0001.jpg`` is frame index 0).

Shape letters used in docstrings: V vertices, F faces, Z zones, M muscles,
K contraction channels, A action units, T frames, L landmarks, H x W pixels.

Transforms are named ``dst_from_src`` (``world_from_head``) so chains read right to
left. Zone rules from the seed speak of "up" (= +Y here) and "depth" (= -Z here:
into the head, away from the viewer).
"""

from __future__ import annotations

import numpy as np

HEAD_HEIGHT = 0.23
"""Nominal chin-to-crown height of the head asset, metres."""

UP_AXIS = 1
"""Index of the up axis (Y) in a position triple."""

FORWARD_AXIS = 2
"""Index of the axis that points out of the face (Z); seed "depth" is its negative."""

POSITION_DTYPE = np.float32
FACE_DTYPE = np.uint32

head_from_blender = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]], dtype=np.float64)
"""Rotation taking Blender's Z-up, face-toward--Y coordinates to head space."""

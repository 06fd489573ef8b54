"""Head pose and gaze: rigid motions applied after the face is deformed.

Takes the rig, the deformed ``Poses`` and the factors; gives ``Poses`` in which the
eyeballs (and corneas) are turned about their centres by the gaze channels (AU 61-64)
and then everything, skin and every part, is turned about ``NECK_PIVOT`` and shifted by
the head channels (AU 51-58). Parts that a stage moves are added to ``Poses.parts``.
The angles and their signs are tabled in ``docs/deformation.md``. A frame with all of
these channels at 0 returns the input arrays unchanged.
"""

from __future__ import annotations

import numpy as np

from pipeline.deform.deform import Poses
from pipeline.face.records import Rig
from pipeline.motion.channels import (
    GAZE_CHANNELS,
    GAZE_SIDE,
    GAZE_VERTICAL,
    HEAD_CHANNELS,
    HEAD_NOD,
    HEAD_SHIFT,
    HEAD_TILT,
    HEAD_TURN,
)

NECK_PIVOT = np.array([0.0, -0.10, -0.03])
"""Head-space point the head turns about: the top of the neck, behind the jaw."""
EYE_ROLES = ("eye", "cornea")


def rotation(axis: int, angle: np.ndarray) -> np.ndarray:
    """``(T, 3, 3)`` right-handed rotations by ``angle (T,)`` radians about a head axis."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros((len(angle), 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[:, axis, axis] = 1.0
    out[:, i, i], out[:, j, j] = c, c
    out[:, i, j], out[:, j, i] = -s, s
    return out


def head_motion(head: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations ``(T, 3, 3)`` and shifts ``(T, 3)`` from the 8 head channels ``(T, 8)``."""
    turn_l, turn_r, up, down, tilt_l, tilt_r, forward, back = head.T.astype(np.float64)
    rotations = (
        rotation(1, HEAD_TURN * (turn_l - turn_r))
        @ rotation(0, -HEAD_NOD * (up - down))
        @ rotation(2, -HEAD_TILT * (tilt_l - tilt_r))
    )
    shifts = np.zeros((len(head), 3))
    shifts[:, 2] = HEAD_SHIFT * (forward - back)
    return rotations, shifts


def gaze_rotation(gaze: np.ndarray) -> np.ndarray:
    """Eyeball rotations ``(T, 3, 3)`` from the 4 gaze channels ``(T, 4)``."""
    left, right, up, down = gaze.T.astype(np.float64)
    return rotation(1, GAZE_SIDE * (left - right)) @ rotation(0, -GAZE_VERTICAL * (up - down))


def eye_parts(rig: Rig) -> dict[str, np.ndarray]:
    """Eye and cornea parts by name -> the centre they turn about, ``(3,)``: the nearest
    eyeball centre of the rig (eyelids) or, without one, the part's centroid."""
    centres = None if rig.eyelids is None else np.asarray(rig.eyelids.centres)
    out = {}
    for part in rig.parts:
        if part.role in EYE_ROLES:
            centroid = part.positions.mean(0).astype(np.float64)
            if centres is not None:
                centroid = centres[np.argmin(np.linalg.norm(centres - centroid, axis=1))]
            out[part.name] = centroid
    return out


def apply(rig: Rig, poses: Poses, factors: np.ndarray) -> Poses:
    """Turn eyes by gaze, then the whole head by head pose.

    Parameters
    ----------
    poses
        Deformed skin ``(T, V, 3)`` and moving parts.
    factors : (T, K) float
        The same factors, in ``rig.channel_names`` order.
    """
    names = rig.channel_names
    head = factors[:, [names.index(c) for c in HEAD_CHANNELS]]
    gaze = factors[:, [names.index(c) for c in GAZE_CHANNELS]]
    if not head.any() and not gaze.any():
        return poses
    parts = dict(poses.parts)
    if gaze.any():
        turn = gaze_rotation(gaze)
        rest = {p.name: p.positions for p in rig.parts}
        for name, centre in eye_parts(rig).items():
            current = parts.get(
                name, np.broadcast_to(rest[name], (len(factors),) + rest[name].shape)
            )
            parts[name] = (np.einsum("tij,tvj->tvi", turn, current - centre) + centre).astype(
                np.float32
            )
    skin = poses.skin
    if head.any():
        turn, shift = head_motion(head)
        for part in rig.parts:
            current = parts.get(
                part.name, np.broadcast_to(part.positions, (len(factors),) + part.positions.shape)
            )
            parts[part.name] = _rigid(current, turn, shift)
        skin = _rigid(skin, turn, shift)
    return Poses(np.ascontiguousarray(skin, np.float32), parts)


def _rigid(points: np.ndarray, turn: np.ndarray, shift: np.ndarray) -> np.ndarray:
    moved = np.einsum("tij,tvj->tvi", turn, points - NECK_PIVOT) + NECK_PIVOT + shift[:, None]
    return moved.astype(np.float32)

"""Signed-distance primitives and operators over point arrays.

Every function takes ``p : (N, 3) float32`` points in head space (metres) and returns
``d : (N,) float32`` signed distances, negative inside. Several primitives (ellipsoids,
warped tubes) return bounds rather than exact distances; they are exact on the zero set,
which is all the sculpt and the normal bake rely on, and close to exact nearby, which the
narrow-band sampler relies on (it evaluates with a safety margin).
"""

from __future__ import annotations

import numpy as np

Array = np.ndarray


def rotation(rx: float = 0.0, ry: float = 0.0, rz: float = 0.0) -> Array:
    """Rotation matrix from Euler angles in degrees, applied as ``Rz @ Ry @ Rx``.

    Returns
    -------
    r : (3, 3) float32
        Columns are the primitive's local axes expressed in head space.
    """
    ax, ay, az = np.radians([rx, ry, rz])
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    r_x = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    r_y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    r_z = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return (r_z @ r_y @ r_x).astype(np.float32)


def to_local(p: Array, centre, rot: Array | None = None) -> Array:
    """Points relative to ``centre`` in the frame whose axes are the columns of ``rot``."""
    q = p - np.asarray(centre, dtype=np.float32)
    return q if rot is None else q @ rot


def mirror(p: Array) -> Array:
    """Fold x to |x| so bilateral features are written once (for the subject's left)."""
    q = p.copy()
    q[:, 0] = np.abs(q[:, 0])
    return q


def length(q: Array) -> Array:
    return np.sqrt(np.einsum("ij,ij->i", q, q))


def sphere(p: Array, centre, radius: float) -> Array:
    return length(p - np.asarray(centre, dtype=np.float32)) - np.float32(radius)


def ellipsoid(p: Array, centre, radii, rot: Array | None = None) -> Array:
    """Ellipsoid bound (Quilez): exact on the surface, a good estimate within ~radius/2."""
    q = to_local(p, centre, rot)
    r = np.asarray(radii, dtype=np.float32)
    k0 = length(q / r)
    k1 = length(q / (r * r))
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-9)


def capsule(p: Array, a, b, radius: float) -> Array:
    a = np.asarray(a, dtype=np.float32)
    ba = np.asarray(b, dtype=np.float32) - a
    pa = p - a
    h = np.clip(pa @ ba / np.dot(ba, ba), 0.0, 1.0)
    return length(pa - h[:, None] * ba) - np.float32(radius)


def round_cone(p: Array, a, b, ra: float, rb: float) -> Array:
    """Capsule whose radius varies linearly from ``ra`` at ``a`` to ``rb`` at ``b``.

    A bound, not exact where the radii differ strongly; used for nose bridge and neck.
    """
    a = np.asarray(a, dtype=np.float32)
    ba = np.asarray(b, dtype=np.float32) - a
    pa = p - a
    h = np.clip(pa @ ba / np.dot(ba, ba), 0.0, 1.0)
    return length(pa - h[:, None] * ba) - (ra + (rb - ra) * h).astype(np.float32)


def round_box(p: Array, centre, half, rounding: float, rot: Array | None = None) -> Array:
    q = np.abs(to_local(p, centre, rot)) - (np.asarray(half, dtype=np.float32) - rounding)
    outside = length(np.maximum(q, 0.0))
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside - np.float32(rounding)


def torus(p: Array, centre, major: float, minor: float, rot: Array | None = None) -> Array:
    """Torus around the local z axis."""
    q = to_local(p, centre, rot)
    ring = np.sqrt(q[:, 0] ** 2 + q[:, 1] ** 2) - major
    return np.sqrt(ring**2 + q[:, 2] ** 2) - np.float32(minor)


def smin(a: Array, b: Array, k: float) -> Array:
    """Smooth union (quadratic polynomial smooth minimum) with blend radius ``k``."""
    if k <= 0:
        return np.minimum(a, b)
    h = np.maximum(k - np.abs(a - b), 0.0) / k
    return np.minimum(a, b) - h * h * (k * 0.25)


def smax(a: Array, b: Array, k: float) -> Array:
    """Smooth intersection; ``smax(a, -b, k)`` is a smooth subtraction of ``b`` from ``a``."""
    return -smin(-a, -b, k)


def union(*ds: Array, k: float = 0.0) -> Array:
    out = ds[0]
    for d in ds[1:]:
        out = smin(out, d, k)
    return out


def subtract(a: Array, b: Array, k: float = 0.0) -> Array:
    return smax(a, -b, k) if k > 0 else np.maximum(a, -b)


def shell(d: Array, thickness: float) -> Array:
    """Hollow shell of total ``thickness`` centred on the zero set of ``d``."""
    return np.abs(d) - np.float32(thickness * 0.5)


def smoothstep(e0: float, e1: float, x: Array) -> Array:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)

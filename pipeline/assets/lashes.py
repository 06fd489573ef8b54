"""Eyelashes: thin tapered strands rooted along each lid margin, bound to the skin.

Each strand is a triangular tube (three vertices per ring) that narrows to a point.
Its vertices are bound to one skin triangle near its root: the build stores, per lash
vertex, the triangle's three skin vertices, the root's barycentric coordinates and the
vertex's offset in the triangle's frame (``pipeline.face.attach``), so the lashes follow
every lid motion of the rig, rotation included, and the head pose.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from . import mesh, sculpt
from .params import HeadParams

Array = np.ndarray

RINGS = 6
"""Rings of three vertices along a strand; a tip vertex closes it."""
UPPER_COUNT = 110
LOWER_COUNT = 48
UPPER_LENGTH = 0.0092
LOWER_LENGTH = 0.0050
ROOT_RADIUS = 0.000085


def triangle_frames(a: Array, b: Array, c: Array) -> Array:
    """Orthonormal frames ``(..., 3, 3)`` (columns: edge ab, in-plane normal, face normal)
    of triangles with corners ``a, b, c (..., 3)``; ``pipeline.face.attach`` mirrors it."""
    e1 = b - a
    e1 = e1 / np.linalg.norm(e1, axis=-1, keepdims=True)
    n = np.cross(b - a, c - a)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    e2 = np.cross(n, e1)
    return np.stack([e1, e2, n], axis=-1)


def margin_line(v: Array, n: Array, hp: HeadParams, side: int, upper: bool) -> tuple[Array, Array]:
    """The lid margin's front edge: one skin point per 0.4 mm of the fissure, ``(M, 3)``,
    and the fissure parameter ``s`` in [0, 1] (medial to lateral) of each."""
    c = np.array(hp.eye_centre(side))
    q = v - c
    dx = q[:, 0] * side
    wm, wl = hp.fissure_medial, hp.fissure_lateral
    xs = np.arange(-wm + 0.0016, wl - 0.0010, 0.0004)
    pts, ss = [], []
    for x in xs:
        m = float(sculpt.lid_margin(hp, np.float32(x), upper))
        band = (np.abs(dx - x) < 0.0006) & (q[:, 2] > 0.0) & (n[:, 2] > -0.2)
        if upper:
            band &= (q[:, 1] > m - 0.0004) & (q[:, 1] < m + 0.0012)
        else:
            band &= (q[:, 1] < m + 0.0004) & (q[:, 1] > m - 0.0012)
        idx = np.flatnonzero(band)
        if len(idx) == 0:
            continue
        # The front edge: the most forward skin of the margin at this x.
        pts.append(v[idx[np.argmax(q[idx, 2])]])
        ss.append((x + wm) / (wm + wl))
    pts = np.array(pts)
    # Smooth the picked vertices along the lid (the mesh is irregular).
    k = np.array([1.0, 2.0, 3.0, 2.0, 1.0])
    k /= k.sum()
    padded = np.concatenate([pts[:1].repeat(2, 0), pts, pts[-1:].repeat(2, 0)])
    smooth = np.stack([np.convolve(padded[:, a], k, mode="valid") for a in range(3)], axis=1)
    return smooth, np.array(ss)


def _strand(root: Array, d0: Array, bend_axis: Array, length: float, curl: float) -> Array:
    """Centre line ``(RINGS + 1, 3)`` of a strand that turns by ``curl`` radians."""
    pts = [root]
    seg = length / RINGS
    p = root.copy()
    for i in range(RINGS):
        a = curl * (i + 0.5) / RINGS
        k = bend_axis
        d = d0 * np.cos(a) + np.cross(k, d0) * np.sin(a) + k * np.dot(k, d0) * (1 - np.cos(a))
        p = p + seg * d
        pts.append(p)
    return np.array(pts)


def _bind_roots(
    roots: Array, tree: cKDTree, skin_v: Array, skin_f: Array
) -> tuple[Array, Array, Array]:
    """Closest skin point to each root among the 8 triangles with the nearest centroids:
    ``(points (R, 3), barycentrics (R, 3), triangles (R, 3))``."""
    _, near = tree.query(roots, k=8)
    best_p, best_b, best_t = None, None, None
    for j in range(near.shape[1]):
        tri = skin_f[near[:, j]]
        pt, bc = mesh.closest_on_triangles(
            roots, skin_v[tri[:, 0]], skin_v[tri[:, 1]], skin_v[tri[:, 2]]
        )
        d = np.linalg.norm(pt - roots, axis=1)
        if best_p is None:
            best_p, best_b, best_t, best_d = pt, bc, tri, d
        else:
            better = d < best_d
            best_p[better], best_b[better], best_t[better] = pt[better], bc[better], tri[better]
            best_d = np.minimum(best_d, d)
    return best_p, best_b, best_t


def _lash_shape(
    rng: np.random.Generator, s: float, length: float, upper: bool, up: Array, lateral: Array
) -> tuple[float, Array, Array, float]:
    """One lash at ``s`` along the margin: ``(length, root direction, bend axis, curl)``."""
    shape = np.sin(np.pi * np.clip(s, 0.02, 0.98) ** 0.75)
    ln = length * (0.45 + 0.55 * shape) * rng.uniform(0.85, 1.12)
    tilt = np.radians((12.0 if upper else 10.0) + rng.normal(0.0, 5.0))
    d0 = np.array([0.0, 0.0, 1.0]) * np.cos(tilt) + up * np.sin(tilt)
    d0 = d0 + lateral * (0.55 * (s - 0.35) + rng.normal(0.0, 0.06))
    d0 /= np.linalg.norm(d0)
    axis = np.cross(d0, up)
    axis /= np.linalg.norm(axis)
    curl = np.radians((38.0 if upper else 25.0) + rng.normal(0.0, 8.0))
    return ln, d0, axis, curl


def _tube(centre: Array, axis: Array, side_dir: Array, base: int) -> tuple[list, list]:
    """Vertices and faces (indices from ``base``) of a tapered three-sided tube along
    ``centre``, closed by a cone to its last point."""
    positions, faces = [], []
    for i, p in enumerate(centre[:-1]):
        r = ROOT_RADIUS * (1.0 - 0.7 * i / RINGS)
        for j in range(3):
            ang = 2 * np.pi * j / 3
            positions.append(p + r * (np.cos(ang) * axis + np.sin(ang) * side_dir))
    positions.append(centre[-1])
    tip = base + len(positions) - 1
    for i in range(RINGS - 1):
        for j in range(3):
            a0 = base + 3 * i + j
            a1 = base + 3 * i + (j + 1) % 3
            b0, b1 = a0 + 3, a1 + 3
            faces += [(a0, a1, b0), (a1, b1, b0)]  # outward: rings run ccw
    last = base + 3 * (RINGS - 1)
    for j in range(3):
        faces.append((last + j, last + (j + 1) % 3, tip))
    return positions, faces


def build_lashes(
    skin_v: Array, skin_f: Array, skin_n: Array, hp: HeadParams, side: int, seed: int
) -> tuple[Array, Array, Array, Array, Array]:
    """Upper and lower lashes of one eye.

    Returns
    -------
    positions : (Vp, 3) float32
    faces : (Fp, 3) uint32
        Outward winding.
    skin_vertices : (Vp, 3) uint32
        The skin triangle each vertex is bound to.
    bary : (Vp, 3) float32
        Barycentric coordinates of the strand's root in that triangle.
    offset : (Vp, 3) float32
        The vertex minus the root, in the triangle's :func:`triangle_frames` frame.
    """
    rng = np.random.default_rng(seed + (11 if side > 0 else 13))
    v64 = skin_v.astype(np.float64)
    tree = cKDTree(v64[skin_f].mean(axis=1))
    positions, faces, tris, barys, offsets = [], [], [], [], []
    lateral = np.array([float(side), 0.0, 0.0])
    rows = ((True, UPPER_COUNT, UPPER_LENGTH), (False, LOWER_COUNT, LOWER_LENGTH))
    for upper, count, length in rows:
        line, ss = margin_line(v64, skin_n, hp, side, upper)
        # Cumulative length along the margin: roots evenly spaced, jittered, two rows.
        seglen = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))]
        at = (np.arange(count) + 0.5 + rng.uniform(-0.35, 0.35, count)) / count * seglen[-1]
        roots = np.stack([np.interp(at, seglen, line[:, a]) for a in range(3)], axis=1)
        s = np.interp(at, seglen, ss)
        row = (np.arange(count) % 2) * 0.00018
        roots[:, 2] -= row  # the second row sits a little behind the first
        best_p, best_b, best_t = _bind_roots(roots, tree, v64, skin_f)
        frames = triangle_frames(v64[best_t[:, 0]], v64[best_t[:, 1]], v64[best_t[:, 2]])
        up = np.array([0.0, 1.0, 0.0]) if upper else np.array([0.0, -1.0, 0.0])
        for k in range(count):
            ln, d0, axis, curl = _lash_shape(rng, s[k], length, upper, up, lateral)
            # Start a little under the skin so no gap shows at the root.
            root = best_p[k] - 0.00008 * d0
            centre = _strand(root, d0, axis, ln, curl)
            verts, tube_faces = _tube(centre, axis, np.cross(d0, axis), len(positions))
            positions += verts
            faces += tube_faces
            tris += [best_t[k]] * len(verts)
            barys += [best_b[k]] * len(verts)
            offsets.append((np.array(verts) - best_p[k]) @ frames[k])
    return (
        np.array(positions, np.float32),
        np.array(faces, np.uint32),
        np.array(tris, np.uint32),
        np.array(barys, np.float32),
        np.concatenate(offsets).astype(np.float32),
    )

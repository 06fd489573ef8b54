"""Rasterisation in UV space and baking of surface attributes into texel images.

Texel ``(row, col)`` of an ``S x S`` image has its centre at
``u = (col + 0.5) / S`` and ``v = 1 - (row + 0.5) / S`` (OBJ convention, row 0 on top).
Where UV charts overlap (the mouth's and sockets' insides map onto the outer skin),
the triangle farthest from the projection centre wins, i.e. the visible outer skin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

Array = np.ndarray


@dataclass(frozen=True)
class TexelSamples:
    """Surface samples at the covered texels of one UV layout.

    Attributes
    ----------
    size : int
        Image side ``S``.
    rows, cols : (T,) int64
        Texel coordinates of the ``T`` covered texels.
    tri : (T,) int64
        Triangle under each texel.
    bary : (T, 3) float32
        Barycentric coordinates within that triangle.
    """

    size: int
    rows: Array
    cols: Array
    tri: Array
    bary: Array

    def interpolate(self, faces: Array, values: Array) -> Array:
        """Barycentric interpolation of per-vertex ``values (V, C)`` → ``(T, C)``."""
        f = faces[self.tri]
        return np.einsum("tk,tkc->tc", self.bary, values[f].astype(np.float32))

    def to_image(self, values: Array, fill: float | Array = 0.0, dilate: int = 8) -> Array:
        """Scatter ``(T, C)`` texel values into an ``(S, S, C)`` image.

        Empty texels within ``dilate`` pixels of a covered one copy the nearest covered
        value, so bilinear lookups at chart borders don't pull in the fill colour.
        """
        s = self.size
        c = values.shape[1]
        img = np.empty((s, s, c), np.float32)
        img[...] = fill
        img[self.rows, self.cols] = values
        covered = np.zeros((s, s), bool)
        covered[self.rows, self.cols] = True
        if dilate > 0:
            # Imported here: scipy.ndimage takes a third of a second to import, and a
            # render imports this module for the wrinkle layers' names alone.
            from scipy import ndimage

            dist, (ir, ic) = ndimage.distance_transform_edt(~covered, return_indices=True)
            grow = (~covered) & (dist <= dilate)
            img[grow] = img[ir[grow], ic[grow]]
        return img


def rasterize(uv: Array, faces: Array, size: int, priority: Array) -> TexelSamples:
    """Find, for every texel centre, the covering triangle and barycentrics.

    Parameters
    ----------
    uv : (V, 2) float32
        May exceed [0, 1] in u (seam copies); such texels wrap around.
    faces : (F, 3) uint32
    size : int
    priority : (F,) float
        Where triangles overlap in UV the highest priority wins.
    """
    px = np.stack([uv[:, 0] * size - 0.5, (1.0 - uv[:, 1]) * size - 0.5], axis=1).astype(np.float64)
    tri_px = px[faces]  # (F, 3, 2)
    lo = np.ceil(tri_px.min(axis=1)).astype(np.int64)
    hi = np.floor(tri_px.max(axis=1)).astype(np.int64)
    ext = np.maximum(hi - lo + 1, 0)
    span = ext.max(axis=1)
    out_t, out_r, out_c, out_b = [], [], [], []
    order = np.argsort(span, kind="stable")
    bucket = 1
    start = 0
    n = len(order)
    while start < n:
        while start < n and span[order[start]] == 0:
            start += 1
        if start >= n:
            break
        while span[order[start]] > bucket:
            bucket *= 2
        end = np.searchsorted(span[order], bucket, side="right")
        ids = order[start:end]
        per = max(1, 2_000_000 // (bucket * bucket))
        oy, ox = np.mgrid[0:bucket, 0:bucket]
        ox, oy = ox.ravel(), oy.ravel()
        for s in range(0, len(ids), per):
            t = ids[s : s + per]
            cx = lo[t, 0][:, None] + ox[None]
            cy = lo[t, 1][:, None] + oy[None]
            a, b, c = tri_px[t, 0], tri_px[t, 1], tri_px[t, 2]
            den = (b[:, 1] - c[:, 1]) * (a[:, 0] - c[:, 0]) + (c[:, 0] - b[:, 0]) * (
                a[:, 1] - c[:, 1]
            )
            ok_den = np.abs(den) > 1e-12
            den = np.where(ok_den, den, 1.0)[:, None]
            w0 = (
                (b[:, 1] - c[:, 1])[:, None] * (cx - c[:, 0:1])
                + (c[:, 0] - b[:, 0])[:, None] * (cy - c[:, 1:2])
            ) / den
            w1 = (
                (c[:, 1] - a[:, 1])[:, None] * (cx - c[:, 0:1])
                + (a[:, 0] - c[:, 0])[:, None] * (cy - c[:, 1:2])
            ) / den
            w2 = 1.0 - w0 - w1
            eps = -1e-7
            inside = (w0 >= eps) & (w1 >= eps) & (w2 >= eps) & ok_den[:, None]
            inside &= (cx <= hi[t, 0][:, None]) & (cy <= hi[t, 1][:, None])
            inside &= (cy >= 0) & (cy < size)
            ti, k = np.nonzero(inside)
            out_t.append(t[ti])
            out_r.append(cy[ti, k])
            out_c.append(np.mod(cx[ti, k], size))
            out_b.append(np.stack([w0[ti, k], w1[ti, k], w2[ti, k]], axis=1))
        start = end
    tri = np.concatenate(out_t)
    rows = np.concatenate(out_r)
    cols = np.concatenate(out_c)
    bary = np.clip(np.concatenate(out_b), 0.0, 1.0)
    bary /= bary.sum(axis=1, keepdims=True)
    # One winner per texel: highest priority, ties broken by triangle index (determinism).
    key = rows * size + cols
    sel = np.lexsort((tri, -priority[tri], key))
    key_sorted = key[sel]
    first = np.ones(len(sel), bool)
    first[1:] = key_sorted[1:] != key_sorted[:-1]
    w = sel[first]
    return TexelSamples(size, rows[w], cols[w], tri[w], bary[w].astype(np.float32))


def triangle_dpdu(positions: Array, faces: Array, uv: Array) -> Array:
    """Per-triangle ``dp/du`` exactly as Mitsuba's mesh computes it (``(F, 3) float64``).

    Mitsuba's normal map frame is ``s = normalize(dp/du - n (n . dp/du))``,
    ``t = n x s`` with ``n`` the interpolated shading normal; ``dp/du`` does not change
    when v is flipped for Mitsuba, so the same frame holds for the OBJ-convention UVs.
    """
    p = positions.astype(np.float64)[faces]
    t = uv.astype(np.float64)[faces]
    dp0, dp1 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    du0, du1 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    det = du0[:, 0] * du1[:, 1] - du0[:, 1] * du1[:, 0]
    inv = np.where(np.abs(det) > 1e-20, 1.0 / np.where(det == 0, 1.0, det), 0.0)
    return (du1[:, 1:2] * dp0 - du0[:, 1:2] * dp1) * inv[:, None]


def tangent_frames(normals: Array, dpdu: Array) -> tuple[Array, Array]:
    """Mitsuba's normal-map frame: returns ``s, t`` as ``(T, 3) float64``."""
    n = normals.astype(np.float64)
    s = dpdu - n * np.einsum("ij,ij->i", n, dpdu)[:, None]
    ls = np.linalg.norm(s, axis=1, keepdims=True)
    # Degenerate UVs (poles) get an arbitrary but valid frame; their map is left flat.
    fallback = np.cross(n, np.array([0.0, 1.0, 0.0]))
    s = np.where(ls > 1e-12, s / np.maximum(ls, 1e-30), fallback)
    s /= np.maximum(np.linalg.norm(s, axis=1, keepdims=True), 1e-30)
    t = np.cross(n, s)
    return s, t

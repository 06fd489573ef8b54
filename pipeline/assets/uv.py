"""Texture coordinates: a warped spherical projection for the skin, lat-long for eyes.

UVs follow the OBJ convention: ``v = 0`` is the bottom row of the texture image (PNG row
``H - 1``), ``v = 1`` the top row. The skin's seam runs down the back of the head
(azimuth 180 deg); vertices of faces that straddle it are duplicated so every vertex has
exactly one UV, and the copies get ``u > 1`` (textures wrap).
"""

from __future__ import annotations

import numpy as np

Array = np.ndarray

PROJECTION_CENTRE = (0.0, -0.005, -0.005)
"""Centre of the skin's spherical projection (head space, metres)."""


def outer_priority(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``(F,)`` rasterisation priority of the skin's faces (``bake.rasterize``): their
    centroids' distance from :data:`PROJECTION_CENTRE`, so where the mouth's and sockets'
    insides map onto the outer skin in UV, the outer skin wins."""
    centre = np.array(PROJECTION_CENTRE)
    return np.linalg.norm(positions[faces].mean(axis=1) - centre, axis=1)


UNFOLD_SMOOTHING = 300.0
"""Implicit Laplacian smoothing time of the surface the UVs are projected from."""
AZIMUTH_WARP = 1.4
"""Exponential warp of azimuth: the front of the face gets ~1.9x the texels of the back."""


def _warp(s: Array) -> Array:
    a = AZIMUTH_WARP
    return (1.0 - np.exp(-a * s)) / (1.0 - np.exp(-a))


def skin_uv(positions: Array) -> Array:
    """Spherical UV around :data:`PROJECTION_CENTRE`, azimuth around +Y from +Z.

    Parameters
    ----------
    positions : (V, 3) float32

    Returns
    -------
    uv : (V, 2) float32
        ``u = 0.5`` on the face's midline, growing toward the subject's left (+X) so
        that ``dp/du`` points along +X on the face and ``dp/du x dp/dv`` points outward;
        ``v`` grows with elevation.
    """
    q = positions.astype(np.float64) - np.array(PROJECTION_CENTRE)
    az = np.arctan2(q[:, 0], q[:, 2])
    u = 0.5 + 0.5 * np.sign(az) * _warp(np.abs(az) / np.pi)
    el = np.arctan2(q[:, 1], np.hypot(q[:, 0], q[:, 2]))
    v = 0.5 + el / np.pi
    return np.stack([u, v], axis=1).astype(np.float32)


def unfolded(positions: Array, faces: Array, tau: float = UNFOLD_SMOOTHING) -> Array:
    """The surface smoothed by one implicit step ``(I + tau L) p' = p`` (uniform ``L``).

    Projected from :data:`PROJECTION_CENTRE`, the sculpt's overhangs (nose dorsum and
    alae over the cheeks, nostrils, lids) fold onto the skin behind them, which then
    shows the texels painted for the overhang; the smoothed surface is nearly
    star-shaped about the centre, so :func:`skin_uv` of it keeps those regions apart.

    Parameters
    ----------
    positions : (V, 3) float32
    faces : (F, 3) uint32
        A mesh without seam copies (one vertex per surface point).

    Returns
    -------
    (V, 3) float64
    """
    from scipy.sparse import coo_matrix, diags, identity
    from scipy.sparse.linalg import factorized

    n = len(positions)
    e = faces.astype(np.int64)
    e = np.concatenate([e[:, [0, 1]], e[:, [1, 2]], e[:, [2, 0]]])
    rows, cols = np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]]
    adj = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)).tocsr()
    adj.data[:] = 1.0  # an edge shared by two faces counts once
    lap = identity(n) - diags(1.0 / np.asarray(adj.sum(axis=1)).ravel()) @ adj
    solve = factorized((identity(n) + tau * lap).tocsc())
    p = positions.astype(np.float64)
    return np.stack([solve(np.ascontiguousarray(p[:, k])) for k in range(3)], axis=1)


def cylinder_uv(positions: Array, axis_z: float, y0: float, height: float) -> Array:
    """UV of a part around a vertical axis at depth ``axis_z`` (teeth, mouth cavity).

    ``u`` is the azimuth seen from the axis (0.5 straight ahead, +X to larger ``u``),
    ``v = (y - y0) / height``. Inner and outer walls share texels; their painters give
    colours that depend on height and azimuth only where the two differ.

    Returns
    -------
    (V, 2) float32
    """
    q = positions.astype(np.float64)
    u = 0.5 + np.arctan2(q[:, 0], q[:, 2] - axis_z) / (2 * np.pi)
    v = (q[:, 1] - y0) / height
    return np.stack([u, v], axis=1).astype(np.float32)


def split_seam(positions: Array, faces: Array, uv: Array) -> tuple[Array, Array, Array, Array]:
    """Duplicate vertices of seam-straddling faces so no face's UVs wrap around.

    Returns
    -------
    positions : (V', 3) float32
    faces : (F, 3) uint32
    uv : (V', 2) float32
    source : (V',) int64
        Index of the original vertex each output vertex copies.
    """
    fu = uv[faces, 0]
    wrap = (fu.max(axis=1) - fu.min(axis=1)) > 0.5
    faces = faces.astype(np.int64).copy()
    src = np.arange(len(positions))
    fw = faces[wrap]
    low = uv[fw, 0] < 0.5
    need = np.unique(fw[low])
    new_index = np.full(len(positions), -1, np.int64)
    new_index[need] = len(positions) + np.arange(len(need))
    fw[low] = new_index[fw[low]]
    faces[wrap] = fw
    uv2 = uv[need].copy()
    uv2[:, 0] += 1.0
    positions = np.concatenate([positions, positions[need]])
    uv = np.concatenate([uv, uv2])
    src = np.concatenate([src, need])
    # A vertex all of whose faces straddle the seam now lives only as its copy: drop it.
    used = np.zeros(len(positions), bool)
    used[faces.ravel()] = True
    remap = np.cumsum(used) - 1
    return (
        positions[used],
        remap[faces].astype(np.uint32),
        uv[used].astype(np.float32),
        src[used],
    )


def uv_sphere(
    centre, radius: float, n_lat: int = 48, n_lon: int = 96
) -> tuple[Array, Array, Array]:
    """Sphere with its poles on the Z axis, the +Z pole being the pupil.

    ``u`` is the azimuth around Z (``atan2(y, x)``), ``v = 1`` at the +Z pole, so the
    texture's top rows hold pupil and iris. Each ring has ``n_lon + 1`` vertices (the
    seam is duplicated) and each pole ``n_lon`` copies (one per wedge).

    Returns
    -------
    positions : (V, 3) float32, faces : (F, 3) uint32 (outward), uv : (V, 2) float32
    """
    theta = np.linspace(0.0, np.pi, n_lat + 1)  # from +Z
    phi = np.linspace(-np.pi, np.pi, n_lon + 1)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    # Poles: shift each copy's u to the middle of its wedge for an even texture lookup.
    ph_pole = ph.copy()
    ph_pole[[0, -1], :-1] += 0.5 * (phi[1] - phi[0])
    ph = np.where(np.isin(np.arange(n_lat + 1), [0, n_lat])[:, None], ph_pole, ph)
    pos = np.stack(
        [np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1
    ) * radius + np.asarray(centre)
    uv = np.stack([(ph + np.pi) / (2 * np.pi), 1.0 - th / np.pi], axis=-1)
    idx = np.arange((n_lat + 1) * (n_lon + 1)).reshape(n_lat + 1, n_lon + 1)
    a, b = idx[:-1, :-1], idx[:-1, 1:]
    c, d = idx[1:, :-1], idx[1:, 1:]
    # Ring i at polar angle theta_i; outward = counter-clockwise seen from outside.
    tri = np.concatenate([np.stack([a, c, d], -1), np.stack([a, d, b], -1)])
    tri = tri.reshape(-1, 3)
    p = pos.reshape(-1, 3)
    # Drop degenerate triangles at the poles (two vertices at the same pole point).
    e1 = p[tri[:, 1]] - p[tri[:, 0]]
    e2 = p[tri[:, 2]] - p[tri[:, 0]]
    area = np.linalg.norm(np.cross(e1, e2), axis=1)
    tri = tri[area > 1e-12 * radius * radius]
    # Keep only vertices that are used (the last pole copy of each ring is unused).
    used = np.zeros(len(p), bool)
    used[tri.ravel()] = True
    remap = np.cumsum(used) - 1
    return (
        p[used].astype(np.float32),
        remap[tri].astype(np.uint32),
        uv.reshape(-1, 2)[used].astype(np.float32),
    )

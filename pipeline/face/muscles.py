"""Muscle displacement bases: Waters linear muscles and elliptic sphincters, in numpy.

Works on rest positions ``(V, 3) float32`` in head space (``pipeline.conventions``) and
gives each muscle's displacement at contraction factor Cf = 1, ``(V, 3) float32``. Both
rules are linear in Cf, so a frame's displacement is ``Cf * basis``: the rig builds the
bases once (``pipeline.face.rig``) and ``pipeline.deform.deform`` only scales and sums.
The rules (Waters 1987, seed eqs. 1.8-1.11; the sphincter; restriction, slide, bulge and
smoothing) are written out in ``docs/deformation.md``.
"""

from __future__ import annotations

import numpy as np

DEPTH_BAND = 0.008
"""Width (metres) of the smooth fade at a muscle's depth cut. At 4 mm the mentalis' cut
under the chin bent single edges by 76 deg (AU 17); 8 mm leaves every AU's reach as it was."""


def smoothstep(x: np.ndarray) -> np.ndarray:
    """``3x^2 - 2x^3`` on x clipped to [0, 1]: C1, 0 and 1 at the ends."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def linear_falloff(
    positions: np.ndarray,
    attachment: np.ndarray,
    insertion: np.ndarray,
    angle: float,
    start: float,
    end: float,
    smooth: bool = True,
) -> np.ndarray:
    """Waters' falloff ``delta`` (eqs. 1.9-1.11) of every vertex.

    Parameters
    ----------
    positions : (V, 3) float
        Rest positions, head space, metres.
    attachment, insertion : (3,) float
        A and I, metres.
    angle : float
        Zone half-angle beta, radians, in (0, pi/2).
    start, end : float
        Radii of arcs S and E, metres from A, ``0 <= start < end``.
    smooth : bool
        C1 falloffs (smoothstep on delta_A, raised cosine for delta_R).

    Returns
    -------
    (V,) float64
        ``delta`` in [0, 1]; 0 outside the cone and beyond arc E.
    """
    p = np.asarray(positions, np.float64)
    a = np.asarray(attachment, np.float64)
    ai = np.asarray(insertion, np.float64) - a
    av = p - a
    dist = np.linalg.norm(av, axis=1)
    axis = ai / np.linalg.norm(ai)
    cos_alpha = np.where(dist > 0, av @ axis / np.maximum(dist, 1e-30), 1.0)
    cos_beta = np.cos(angle)
    delta_a = np.clip((cos_alpha - cos_beta) / (1.0 - cos_beta), 0.0, 1.0)
    x = np.clip((dist - start) / (end - start), 0.0, 1.0)
    if smooth:
        delta_a = smoothstep(delta_a)
        delta_r = 0.5 * (1.0 + np.cos(np.pi * x))
    else:
        delta_r = np.cos(0.5 * np.pi * x)
    delta = np.where(dist > start, delta_a * delta_r, delta_a)
    return np.where(dist < end, delta, 0.0)


def linear_basis(
    positions: np.ndarray,
    attachment: np.ndarray,
    insertion: np.ndarray,
    angle: float,
    start: float,
    end: float,
    pull: float,
    restriction: np.ndarray | None = None,
    smooth: bool = True,
) -> np.ndarray:
    """Displacement of every vertex at Cf = 1 (eq. 1.8): ``-k * delta * AV``.

    ``k = pull / (delta(I) * |AI|)`` makes the insertion move ``pull`` metres.

    Parameters
    ----------
    positions : (V, 3) float
    attachment, insertion : (3,) float
    angle, start, end, smooth
        See ``linear_falloff`` (``start``/``end`` in metres).
    pull : float
        Metres the insertion moves toward A at Cf = 1.
    restriction : (V,) float or None
        Per-vertex factor in [0, 1] (1 = free to move).

    Returns
    -------
    (V, 3) float32

    Raises
    ------
    ValueError
        If the insertion gets no pull (it lies on arc E or beyond), or ``k`` would
        exceed 1 (vertices would overshoot the attachment).
    """
    a = np.asarray(attachment, np.float64)
    i = np.asarray(insertion, np.float64)
    length = float(np.linalg.norm(i - a))
    if length <= 0:
        raise ValueError("attachment and insertion coincide")
    delta_i = float(linear_falloff(i[None], a, i, angle, start, end, smooth)[0])
    if delta_i <= 1e-6:
        raise ValueError("the insertion lies on or beyond arc E, so it would not move")
    strength = pull / (delta_i * length)
    if strength > 1.0:
        raise ValueError(
            f"pull {pull} m needs strength {strength:.2f} > 1 (vertices would pass the attachment)"
        )
    delta = linear_falloff(positions, a, i, angle, start, end, smooth)
    if restriction is not None:
        delta = delta * restriction
    basis = -strength * delta[:, None] * (np.asarray(positions, np.float64) - a)
    return basis.astype(np.float32)


def sphincter_basis(
    positions: np.ndarray,
    centre: np.ndarray,
    semi_axes: tuple[float, float],
    squeeze: tuple[float, float],
    pucker: float,
    restriction: np.ndarray | None = None,
    smooth: bool = True,
) -> np.ndarray:
    """Elliptic squeeze toward ``centre`` at Cf = 1.

    Parameters
    ----------
    positions : (V, 3) float
    centre : (3,) float
        Metres, head space.
    semi_axes : (2,) float
        Ellipse semi-axes along x and up, metres.
    squeeze : (2,) float
        Fraction of the (x, up) offset from the centre removed where the weight is 1.
    pucker : float
        Metres forward (+z) at weight 1.
    restriction : (V,) float or None
    smooth : bool
        Raised-cosine weight (C1 at the rim) instead of ``cos(r pi/2)``.

    Returns
    -------
    (V, 3) float32
    """
    p = np.asarray(positions, np.float64)
    d = p - np.asarray(centre, np.float64)
    r = np.sqrt((d[:, 0] / semi_axes[0]) ** 2 + (d[:, 1] / semi_axes[1]) ** 2)
    x = np.clip(r, 0.0, 1.0)
    weight = 0.5 * (1.0 + np.cos(np.pi * x)) if smooth else np.cos(0.5 * np.pi * x)
    weight = np.where(r < 1.0, weight, 0.0)
    if restriction is not None:
        weight = weight * restriction
    basis = np.zeros_like(p)
    basis[:, 0] = -squeeze[0] * d[:, 0]
    basis[:, 1] = -squeeze[1] * d[:, 1]
    basis[:, 2] = pucker
    return (weight[:, None] * basis).astype(np.float32)


def depth_restriction(z: np.ndarray, z_min: float, smooth: bool = True) -> np.ndarray:
    """1 in front of ``z_min`` (head-space z), 0 behind; a smoothstep over
    ``DEPTH_BAND`` when ``smooth`` so the cut leaves no step in the skin.

    Returns
    -------
    (V,) float64
    """
    z = np.asarray(z, np.float64)
    if smooth:
        return smoothstep((z - (z_min - DEPTH_BAND)) / DEPTH_BAND)
    return (z >= z_min).astype(np.float64)


def gaussian_neighbours(points: np.ndarray, sigma: float):
    """``(n, n)`` sparse matrix of ``exp(-d^2 / 2 sigma^2)`` between the ``points (n, 3)``
    closer than ``3 sigma`` (coincident ones included), 1 on the diagonal."""
    from scipy.sparse import coo_matrix
    from scipy.spatial import cKDTree

    q = np.asarray(points, np.float64)
    n = len(q)
    pairs = cKDTree(q).query_pairs(3.0 * sigma, output_type="ndarray")
    w = np.exp(-0.5 * np.sum((q[pairs[:, 0]] - q[pairs[:, 1]]) ** 2, axis=1) / sigma**2)
    rows = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(n)])
    cols = np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(n)])
    return coo_matrix((np.concatenate([w, w, np.ones(n)]), (rows, cols)), shape=(n, n)).tocsr()


POOLED_SIGMA_MIN = 0.012
"""Metres: ``smooth_fields`` with a Gaussian at least this wide pools the vertices it
averages into cells of a third of sigma (4 mm and more, on the 2.2 mm mesh): the orbital
orbicularis oculi's 16 mm Gaussian paired 28 million vertices and took 7.5 s of the rig
build's 12.3; pooled, the build takes 6.1 s and its basis moves by at most 21 um of 3.4 mm."""


def _pooled_gaussian_mean(points: np.ndarray, values: np.ndarray, sigma: float) -> np.ndarray:
    """``(n, C)``: at each of ``points (n, 3)`` the Gaussian mean of ``values (n, C)``, with
    the points pooled into cells of ``sigma / 3``: each cell counts as its points' number
    at their centroid, with their values' sum. Cells lie on a grid through the origin, so
    a head mirror-symmetric about x = 0 stays so."""
    from scipy.spatial import cKDTree

    n = len(points)
    keys = np.floor(points / (sigma / 3.0)).astype(np.int64)
    _, cell, count = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    cell = cell.ravel()
    centroid = np.zeros((len(count), 3))
    np.add.at(centroid, cell, points)
    centroid /= count[:, None]
    value_sum = np.zeros((len(count), values.shape[1]))
    np.add.at(value_sum, cell, values)
    near = cKDTree(centroid).query_ball_point(points, 3.0 * sigma)
    rows = np.repeat(np.arange(n), [len(k) for k in near])
    cols = np.concatenate(near).astype(np.int64)
    w = np.exp(-0.5 * np.sum((points[rows] - centroid[cols]) ** 2, axis=1) / sigma**2)
    total = np.bincount(rows, w * count[cols], n)
    sums = [np.bincount(rows, w * value_sum[cols, c], n) for c in range(values.shape[1])]
    return np.stack(sums, axis=1) / total[:, None]


def smooth_fields(positions: np.ndarray, fields: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian-smoothed ``fields (M, V, 3)``: each vertex gets the mean of the vertices
    closer than ``3 sigma`` in space, weighted ``exp(-d^2 / 2 sigma^2)`` (from
    ``POOLED_SIGMA_MIN`` on, of their pooled cells: ``_pooled_gaussian_mean``).

    Spatial, not along the mesh, so the result depends on where vertices are and not on
    how they are triangulated: a mirror-symmetric head stays mirror-symmetric. Only the
    vertices within ``3 sigma`` of a non-zero value are touched (the rest stay 0).

    Returns
    -------
    (M, V, 3) float64
    """
    from scipy.spatial import cKDTree

    p = np.asarray(positions, np.float64)
    values = np.asarray(fields, np.float64)
    out = np.zeros_like(values)
    support = np.any(values != 0, axis=(0, 2))
    if not support.any():
        return out
    near, _ = cKDTree(p[support]).query(p, distance_upper_bound=3.0 * sigma)
    region = np.flatnonzero(np.isfinite(near))
    n = len(region)
    stacked = values[:, region].transpose(1, 0, 2).reshape(n, -1)  # (n, M * 3)
    if sigma >= POOLED_SIGMA_MIN:
        smoothed = _pooled_gaussian_mean(p[region], stacked, sigma)
    else:
        matrix = gaussian_neighbours(p[region], sigma)
        total = np.asarray(matrix.sum(axis=1)).ravel()
        smoothed = (matrix @ stacked) / total[:, None]
    out[:, region] = smoothed.reshape(n, len(values), 3).transpose(1, 0, 2)
    return out


SLIDE_FACING = 0.3
"""Least forward (+z) component of a rest normal that ``slide_normals`` keeps as is."""


def slide_normals(positions: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``(V, 3)`` normals the skin slides along: a vertex facing the front keeps its own,
    one facing away (the inner walls of the lips, the nostrils) takes its nearest
    front-facing vertex's, so the inside of a lip slides with the lip's outside instead of
    shearing against it."""
    from scipy.spatial import cKDTree

    n = np.asarray(normals, np.float64)
    front = n[:, 2] >= SLIDE_FACING
    if front.all() or not front.any():
        return n
    _, nearest = cKDTree(positions[front]).query(positions[~front])
    out = n.copy()
    out[~front] = n[front][nearest]
    return out


def smoothed_normals(
    positions: np.ndarray, normals: np.ndarray, support: np.ndarray, sigma: float
) -> np.ndarray:
    """``(V, 3)``: at each ``support (V,) bool`` vertex, the unit mean of the support's
    ``normals`` weighted as in :func:`smooth_fields`; elsewhere the vertex's own normal.
    Only the support's pairs are formed: a slide changes nothing where the basis is 0,
    and the 12 mm forehead Gaussian over the support's 36 mm surroundings doubled the
    time of a rig build."""
    n = np.asarray(normals, np.float64)
    out = n.copy()
    index = np.flatnonzero(support)
    if not len(index):
        return out
    averaged = gaussian_neighbours(np.asarray(positions, np.float64)[index], sigma) @ n[index]
    out[index] = averaged / np.linalg.norm(averaged, axis=1, keepdims=True)
    return out


def slide(basis: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``basis (V, 3)`` without its component along the unit rest ``normals (V, 3)``."""
    b = np.asarray(basis, np.float64)
    n = np.asarray(normals, np.float64)
    return b - np.einsum("vi,vi->v", b, n)[:, None] * n

"""Meshing of SDFs: narrow-band sampling, marching cubes, decimation, clean-up, OBJ I/O.

Meshes are plain arrays: ``positions : (V, 3) float32`` and ``faces : (F, 3) uint32`` with
counter-clockwise winding seen from outside (outward normals), as Mitsuba's one-sided
materials need.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix, diags, identity
from scipy.sparse.csgraph import connected_components

Array = np.ndarray
SDF = Callable[[Array], Array]


def grid_axes(lo, hi, step: float) -> list[Array]:
    """Sample coordinates per axis; a box symmetric in x gets a mirror-symmetric x axis."""
    axes = []
    for a in range(3):
        n = int(np.ceil((hi[a] - lo[a]) / step)) + 1
        if a == 0 and np.isclose(lo[0], -hi[0]):
            n += n % 2  # even count: samples at +-(i + 1/2) * step, none on the midline
            axes.append(((np.arange(n) - (n - 1) / 2) * step).astype(np.float32))
        else:
            axes.append((lo[a] + np.arange(n) * step).astype(np.float32))
    return axes


def sample_narrow_band(
    fn: SDF, axes: list[Array], block: int = 8, margin: float = 2.0, chunk: int = 400_000
) -> Array:
    """Evaluate ``fn`` on a grid, exactly only in blocks near the zero set.

    Blocks whose centre is farther from the surface than ``margin`` times their
    half-diagonal get the centre value everywhere, which keeps the sign right (all that
    marching cubes needs there) at a fraction of the cost.

    Returns
    -------
    vol : (nx, ny, nz) float32
    """
    shape = tuple(len(a) for a in axes)
    nb = [int(np.ceil(s / block)) for s in shape]
    step = float(axes[1][1] - axes[1][0])
    centres = np.stack(
        np.meshgrid(
            *[
                np.asarray(axes[a][0] + (np.arange(nb[a]) * block + (block - 1) / 2) * step)
                for a in range(3)
            ],
            indexing="ij",
        ),
        axis=-1,
    ).reshape(-1, 3)
    dc = _chunked(fn, centres.astype(np.float32), chunk).reshape(nb)
    radius = block * step * np.sqrt(3.0) / 2.0
    active = np.abs(dc) < margin * radius + 2 * step
    vol = np.repeat(np.repeat(np.repeat(dc, block, 0), block, 1), block, 2)
    vol = np.ascontiguousarray(vol[: shape[0], : shape[1], : shape[2]], dtype=np.float32)
    ids = np.argwhere(active)
    off = np.stack(np.meshgrid(*[np.arange(block)] * 3, indexing="ij"), -1).reshape(-1, 3)
    per = max(1, chunk // off.shape[0])
    for s in range(0, len(ids), per):
        idx = (ids[s : s + per, None, :] * block + off[None]).reshape(-1, 3)
        ok = np.all(idx < np.array(shape), axis=1)
        idx = idx[ok]
        pts = np.stack([axes[a][idx[:, a]] for a in range(3)], axis=1)
        vol[idx[:, 0], idx[:, 1], idx[:, 2]] = fn(pts)
    return vol


def _chunked(fn: SDF, p: Array, chunk: int) -> Array:
    return np.concatenate([fn(p[s : s + chunk]) for s in range(0, len(p), chunk)])


def sdf_to_mesh(fn: SDF, lo, hi, step: float, narrow: bool = True) -> tuple[Array, Array]:
    """Marching cubes of the zero set of ``fn`` inside the box ``[lo, hi]``.

    Returns
    -------
    positions : (V, 3) float32
    faces : (F, 3) uint32
        Outward winding.
    """
    axes = grid_axes(lo, hi, step)
    if narrow:
        vol = sample_narrow_band(fn, axes)
    else:
        g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        vol = _chunked(fn, g, 400_000).reshape(tuple(len(a) for a in axes))
    # Imported here: scikit-image is only for building an asset, and this module's mesh
    # helpers are also on every render's and rig build's path.
    from skimage.measure import marching_cubes

    verts, faces, _, _ = marching_cubes(vol, 0.0, spacing=(step, step, step))
    verts = verts + np.array([axes[0][0], axes[1][0], axes[2][0]])
    # skimage's default ("descent") winding already faces increasing SDF, i.e. outward.
    return verts.astype(np.float32), faces.astype(np.uint32)


def sdf_gradient(fn: SDF, p: Array, h: float = 1e-4) -> Array:
    """Central-difference gradient, ``(N, 3) float32``."""
    g = np.empty_like(p)
    for a in range(3):
        e = np.zeros(3, np.float32)
        e[a] = h
        g[:, a] = (fn(p + e) - fn(p - e)) / (2 * h)
    return g


def project_to_surface(fn: SDF, p: Array, iters: int = 3) -> Array:
    """Newton steps along the gradient so points land on the zero set."""
    p = p.astype(np.float32).copy()
    for _ in range(iters):
        d = fn(p)
        g = sdf_gradient(fn, p)
        g2 = np.maximum(np.einsum("ij,ij->i", g, g), 1e-6)
        step = (d / g2)[:, None] * g
        # Large steps mean a vertex strayed toward another sheet (lip slit): do not jump.
        step = np.clip(step, -0.0004, 0.0004)
        p -= step
    return p


def decimate(
    positions: Array,
    faces: Array,
    target_vertices: int,
    agg: float = 7.0,
    preserve_border: bool = False,
):
    """Quadric decimation (fast_simplification) to about ``target_vertices`` vertices.

    The decimator sweeps faces in index order and stops once the target is met, so a
    light reduction would thin out whichever part comes first (marching cubes emits
    vertices sorted along x: one side of the face). A fixed shuffle of vertex and face
    order spreads collapses evenly and keeps the result deterministic.
    """
    target_faces = int(2 * target_vertices)
    rng = np.random.default_rng(12345)
    perm = rng.permutation(len(positions))
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    faces = inv[faces.astype(np.int64)][rng.permutation(len(faces))]
    positions = positions[perm]
    import fast_simplification  # only for building an asset (see marching_cubes above)

    pts, tri = fast_simplification.simplify(
        positions.astype(np.float64),
        faces.astype(np.int64),
        target_count=target_faces,
        agg=agg,
        preserve_border=preserve_border,
    )
    return pts.astype(np.float32), tri.astype(np.uint32)


def clean(positions: Array, faces: Array, decimals: int = 6) -> tuple[Array, Array]:
    """Quantise to the OBJ precision, weld coincident vertices, drop degenerate faces.

    Rounding first means the mesh in memory is exactly what :func:`write_obj` stores, so
    two vertices closer than the written precision cannot turn into a zero-area face
    after a round trip. Face pairs that share all three vertices (folds the decimator
    leaves behind) are removed together, which keeps every edge manifold.
    """
    p = np.round(positions.astype(np.float64), decimals)
    uniq, inv = np.unique(p, axis=0, return_inverse=True)
    f = inv.ravel()[faces.astype(np.int64)]
    ok = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    f = f[ok]
    key = np.sort(f, axis=1)
    _, first, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    f = f[cnt[first.ravel()] == 1]
    area = np.linalg.norm(face_normals(uniq, f, normalize=False), axis=1)
    f = f[area > 1e-14]
    v, f, _ = remove_unreferenced(uniq.astype(np.float32), f.astype(np.uint32))
    return v, f


def nonmanifold_edges(faces: Array) -> Array:
    """Edges shared by more than two faces, ``(K, 2)`` sorted vertex pairs."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    u, c = np.unique(e, axis=0, return_counts=True)
    return u[c > 2]


def remove_unreferenced(positions: Array, faces: Array) -> tuple[Array, Array, Array]:
    """Drop vertices no face uses.

    Returns
    -------
    positions : (V', 3), faces : (F, 3), old_index : (V',) int64
    """
    used = np.zeros(len(positions), bool)
    used[faces.ravel()] = True
    old = np.flatnonzero(used)
    remap = np.full(len(positions), -1, np.int64)
    remap[old] = np.arange(len(old))
    return positions[old], remap[faces].astype(np.uint32), old


def largest_component(positions: Array, faces: Array, min_fraction: float = 0.01):
    """Keep connected components with at least ``min_fraction`` of the faces."""
    n = len(positions)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, labels = connected_components(g, directed=False)
    face_label = labels[faces[:, 0]]
    counts = np.bincount(face_label)
    keep = counts[face_label] >= min_fraction * len(faces)
    return remove_unreferenced(positions, faces[keep])[:2]


def face_normals(positions: Array, faces: Array, normalize: bool = True) -> Array:
    v = positions[faces]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    if normalize:
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20)
    return n


def area_weighted_normals(positions: Array, faces: Array) -> Array:
    """``(V, 3) float64`` unit vertex normals, each the sum of its faces' unnormalised
    normals (so weighted by face area), computed in float64."""
    f = np.asarray(faces, np.int64)
    p = np.asarray(positions, np.float64)
    n = face_normals(p, f, normalize=False)
    out = np.zeros_like(p)
    for k in range(3):
        np.add.at(out, f[:, k], n)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-30)


def vertex_normals(positions: Array, faces: Array) -> Array:
    """Angle-weighted vertex normals (the weighting Mitsuba uses when it recomputes them).

    Returns
    -------
    normals : (V, 3) float32
    """
    p = positions.astype(np.float64)
    v = p[faces]
    fn = face_normals(p, faces)
    out = np.zeros_like(p)
    for i in range(3):
        a = v[:, (i + 1) % 3] - v[:, i]
        b = v[:, (i + 2) % 3] - v[:, i]
        cosang = np.einsum("ij,ij->i", a, b) / np.maximum(
            np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-20
        )
        ang = np.arccos(np.clip(cosang, -1.0, 1.0))
        np.add.at(out, faces[:, i], fn * ang[:, None])
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-20)
    return out.astype(np.float32)


def closest_on_triangles(p: Array, a: Array, b: Array, c: Array) -> tuple[Array, Array]:
    """Closest points on triangles ``(a, b, c)`` (row by row) to points ``p``, and their
    barycentric coordinates ``(N, 3)`` (Ericson, Real-Time Collision Detection 5.1.5:
    the Voronoi region of a corner, then of an edge, else the face; vectorised)."""
    ab, ac = b - a, c - a
    ap, bp, cp = p - a, p - b, p - c
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    den = va + vb + vc
    den = np.where(np.abs(den) > 1e-30, den, 1e-30)
    bary = np.stack([1.0 - (vb + vc) / den, vb / den, vc / den], axis=1)
    zero, one = np.zeros(len(p)), np.ones(len(p))

    def region(mask: Array, *coords: Array) -> None:
        bary[mask] = np.stack(coords, axis=1)[mask]

    with np.errstate(divide="ignore", invalid="ignore"):
        # Edges first: the corner regions below take precedence where both hold.
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        region((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), zero, 1.0 - t, t)
        t = d2 / (d2 - d6)
        region((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1.0 - t, zero, t)
        t = d1 / (d1 - d3)
        region((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1.0 - t, t, zero)
    region((d6 >= 0) & (d5 <= d6), zero, zero, one)
    region((d3 >= 0) & (d4 <= d3), zero, one, zero)
    region((d1 <= 0) & (d2 <= 0), one, zero, zero)
    point = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:3] * c
    return point, bary


def closest_points(
    positions: Array,
    faces: Array,
    points: Array,
    normals: Array | None = None,
    candidates: int = 24,
    min_cos: float = 0.3,
) -> tuple[Array, Array, Array, Array]:
    """The closest point of a mesh to each of ``points``, among the ``candidates`` faces
    whose centroids are nearest. With ``normals`` (unit, one per point) a face turned more
    than ``arccos(min_cos)`` away from the point's normal is taken only if no other is
    near (compatible-normal matching: the inside of a lip never stands for its outside).

    Returns
    -------
    point : (N, 3) float64, distance : (N,) float64, face : (N,) int64, bary : (N, 3) float64
    """
    from scipy.spatial import cKDTree

    v = np.asarray(positions, np.float64)
    f = np.asarray(faces, np.int64)
    q = np.asarray(points, np.float64)
    k = min(candidates, len(f))
    _, near = cKDTree(v[f].mean(axis=1)).query(q, k=k)
    near = near.reshape(len(q), k)
    flat = near.ravel()
    rep = np.repeat(q, k, axis=0)
    pt, bary = closest_on_triangles(rep, v[f[flat, 0]], v[f[flat, 1]], v[f[flat, 2]])
    dist = np.linalg.norm(pt - rep, axis=1).reshape(len(q), k)
    cost = dist
    if normals is not None:
        fn = face_normals(v, f)[flat].astype(np.float64)
        cos = np.einsum("ij,ij->i", fn, np.repeat(normals, k, axis=0)).reshape(len(q), k)
        cost = dist + np.where(cos > min_cos, 0.0, 1.0)  # 1 m: beyond any real match
    best = np.argmin(cost, axis=1)
    rows = np.arange(len(q)) * k + best
    return pt[rows], dist[np.arange(len(q)), best], flat[rows], bary[rows]


def welded_averaging(positions: Array, faces: Array) -> tuple[csr_matrix, Array]:
    """Neighbour averaging on the mesh with coincident vertices (UV seam copies) welded:
    ``(step, weld)``, ``step`` the row-normalised ``(W, W)`` adjacency plus identity of
    the ``W`` welded vertices and ``weld (V,)`` each vertex's welded index."""
    p = np.asarray(positions, np.float64)
    _, weld = np.unique(np.round(p, 7), axis=0, return_inverse=True)
    weld = weld.ravel()
    n = int(weld.max()) + 1
    f = weld[np.asarray(faces, np.int64)]
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    adjacency = coo_matrix((np.ones(len(rows)), (rows, cols)), (n, n)).tocsr() > 0
    adjacency = adjacency.astype(np.float64) + identity(n, format="csr")
    step = diags(1.0 / np.asarray(adjacency.sum(1)).ravel()) @ adjacency
    return step.tocsr(), weld


def interior_edges(faces: Array) -> tuple[Array, Array]:
    """Edges shared by exactly two faces: ``(E, 2)`` vertex pairs and ``(E, 2)`` face pairs."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    owner = np.tile(np.arange(len(faces)), 3)
    key = np.sort(edges, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, owner = key[order], owner[order]
    same = np.all(key[1:] == key[:-1], axis=1)
    # An edge of three or more faces (non-manifold) would pair arbitrarily: leave it out.
    before = np.r_[False, same[:-1]]
    after = np.r_[same[1:], False]
    pair = same & ~before & ~after
    return key[:-1][pair], np.column_stack([owner[:-1][pair], owner[1:][pair]])


def boundary_edges(faces: Array) -> Array:
    """Edges used by exactly one face, ``(B, 2)`` with the face's orientation."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]).astype(np.int64)
    key = np.sort(e, axis=1)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return e[cnt[inv.ravel()] == 1]


def boundary_loops(faces: Array) -> list[list[int]]:
    """Closed loops of boundary vertices, each in the direction its faces run."""
    be = boundary_edges(faces)
    nxt: dict[int, int] = {}
    for a, b in be.tolist():
        nxt.setdefault(a, b)
    loops, seen = [], set()
    for start in sorted(nxt):
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen and v in nxt:
            seen.add(v)
            loop.append(v)
            v = nxt[v]
        if v == start and len(loop) >= 3:
            loops.append(loop)
    return loops


def fill_small_holes(faces: Array, max_edges: int = 40) -> Array:
    """Close boundary loops of at most ``max_edges`` edges with a triangle fan.

    Fan triangles run against the loop direction so the winding matches the neighbours.
    """
    extra = []
    for loop in boundary_loops(faces):
        if len(loop) <= max_edges:
            v0 = loop[0]
            extra += [(v0, loop[i + 1], loop[i]) for i in range(1, len(loop) - 1)]
    if not extra:
        return faces
    return np.concatenate([faces, np.array(extra, dtype=faces.dtype)])


def write_obj(path: Path, positions: Array, faces: Array, uv: Array | None = None, header=""):
    """Write an OBJ whose vertex order is kept by loaders (one ``vt`` per ``v``).

    Text formatting is fixed (6 decimals = micrometres) so rebuilds are byte-identical.
    """
    lines = [f"# {header}\n"] if header else []
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in positions.tolist()]
    f1 = faces.astype(np.int64) + 1
    if uv is not None:
        lines += [f"vt {u:.6f} {v:.6f}\n" for u, v in uv.tolist()]
        lines += [f"f {a}/{a} {b}/{b} {c}/{c}\n" for a, b, c in f1.tolist()]
    else:
        lines += [f"f {a} {b} {c}\n" for a, b, c in f1.tolist()]
    Path(path).write_text("".join(lines).replace("-0.000000", "0.000000"))


def vertex_adjacency(faces: Array, n_vertices: int) -> csr_matrix:
    """Symmetric ``(V, V)`` matrix of the mesh's edges, 1 per edge (a face that repeats a
    vertex gives it a self-loop of 2; a graph Laplacian ``D - A`` is blind to it)."""
    f = np.asarray(faces, np.int64)
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), 1)
    edges = np.unique(edges, axis=0)
    shape = (n_vertices, n_vertices)
    adjacency = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=shape)
    return (adjacency + adjacency.T).tocsr()


def vertex_areas(positions: Array, faces: Array) -> Array:
    """``(V,)`` barycentric vertex areas (a third of each adjacent face's area): the lumped
    mass matrix's diagonal."""
    area = 0.5 * np.linalg.norm(face_normals(positions, faces, normalize=False), axis=1)
    return np.bincount(np.asarray(faces).ravel(), np.repeat(area / 3.0, 3), len(positions))


def cotangent_weights(positions: Array, faces: Array) -> csr_matrix:
    """Symmetric ``(V, V)`` matrix of the cotangent edge weights ``(cot a + cot b) / 2``
    (``a``, ``b``: the angles opposite the edge), each angle's term clipped at 0.

    ``D - W`` is the cotangent Laplacian: its harmonic fields depend on the surface, not
    on how densely it is triangulated, where the graph Laplacian of ``vertex_adjacency``
    bends a field towards the finer side. The clip keeps every weight non-negative (an
    obtuse angle's negative cotangent would break the maximum principle)."""
    p = np.asarray(positions, np.float64)
    f = np.asarray(faces, np.int64)
    rows, cols, values = [], [], []
    for k in range(3):
        i, j, o = f[:, k], f[:, (k + 1) % 3], f[:, (k + 2) % 3]
        u, v = p[i] - p[o], p[j] - p[o]
        cross = np.linalg.norm(np.cross(u, v), axis=1)
        cot = np.einsum("ij,ij->i", u, v) / np.maximum(cross, 1e-30)
        half = 0.5 * np.maximum(cot, 0.0)
        rows += [i, j]
        cols += [j, i]
        values += [half, half]
    n = len(p)
    w = coo_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))), (n, n))
    w = w.tocsr()
    w.setdiag(0.0)
    w.eliminate_zeros()
    return w


SLIVER_QUALITY = 0.3
"""Faces below this quality (``4 sqrt(3) area / sum of squared edges``) get relaxed."""


def face_quality(positions: Array, faces: Array) -> Array:
    """``(F,)`` ``4 sqrt(3) area / sum of squared edge lengths``: 1 equilateral, 0 degenerate."""
    p = np.asarray(positions, np.float64)
    f = np.asarray(faces, np.int64)
    a, b, c = p[f[:, 0]], p[f[:, 1]], p[f[:, 2]]
    squares = ((b - a) ** 2).sum(-1) + ((c - b) ** 2).sum(-1) + ((a - c) ** 2).sum(-1)
    double_area = np.linalg.norm(np.cross(b - a, c - a), axis=-1)
    return 2.0 * np.sqrt(3.0) * double_area / np.maximum(squares, 1e-30)


FLIP_BELOW = 0.4
"""Faces below this quality get their longest edges offered for a flip."""
FLIP_MAX_BEND_DEG = 15.0
"""A flip is only made where both the old and the new pair of faces bend less than this:
the quad is nearly flat, so the flip changes the triangulation, not the surface."""


def directed_edge_faces(faces: Array) -> dict[tuple[int, int], int]:
    """Map each directed edge ``(u, v)`` of a consistently wound mesh to its face."""
    f = np.asarray(faces, np.int64)
    face_of = {}
    for k in range(3):
        tails, heads = f[:, k].tolist(), f[:, (k + 1) % 3].tolist()
        for face, (u, v) in enumerate(zip(tails, heads, strict=True)):
            face_of[(u, v)] = face
    return face_of


def _unit_normal(positions: Array, tri) -> Array:
    """Unit normal of one face ``tri`` (float64 positions)."""
    n = np.cross(positions[tri[1]] - positions[tri[0]], positions[tri[2]] - positions[tri[0]])
    return n / max(float(np.linalg.norm(n)), 1e-30)


def _unlink(face_of: dict, tri) -> None:
    a, b, c = (int(x) for x in tri)
    for edge in ((a, b), (b, c), (c, a)):
        face_of.pop(edge, None)


def _link(face_of: dict, tri, face: int) -> None:
    a, b, c = (int(x) for x in tri)
    face_of[(a, b)] = face_of[(b, c)] = face_of[(c, a)] = face


def _apply_flip(faces: Array, face_of: dict, pair, new, touched: set[int]) -> None:
    """Replace faces ``pair`` by the triangles ``new`` in place, in ``face_of`` too."""
    for face in pair:
        _unlink(face_of, faces[face])
    for face, tri in zip(pair, new, strict=True):
        faces[face] = tri
        _link(face_of, tri, face)
    touched.update(pair)


def _flip_quad(
    faces: Array, face_of: dict, f1: int, k: int, touched: set[int]
) -> tuple[int, int, int, int, int] | None:
    """The flip of edge ``k`` of face ``f1``: edge ``a b`` of ``(a, b, c)`` and its
    neighbour ``(b, a, d)`` (face ``f2``), as ``(a, b, c, d, f2)``; None when the edge is
    on the boundary, ``f2`` is in ``touched`` or ``c d`` is already an edge."""
    tri = faces[f1].tolist()
    a, b, c = tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]
    f2 = face_of.get((b, a))
    if f2 is None or f2 in touched:
        return None
    other = faces[f2].tolist()
    d = other[(other.index(a) + 1) % 3]
    if d == c or (c, d) in face_of or (d, c) in face_of:
        return None
    return a, b, c, d, f2


def flip_slivers(positions: Array, faces: Array, passes: int = 6) -> Array:
    """Flip the edges of sliver faces where that makes both triangles rounder.

    Quadric decimation leaves needles and caps (about 2.4 % of faces below quality
    0.3), whose normals swing under any smooth deformation. Each pass visits the faces
    below :data:`FLIP_BELOW`, worst first, and offers each of its edges, longest
    first: edge ``a b`` of faces ``(a, b, c)`` and ``(b, a, d)`` becomes ``c d`` when
    ``c d`` is not an edge yet, the quad bends less than :data:`FLIP_MAX_BEND_DEG`
    before and after, both new faces keep the old side out, and the worse new face is
    at least 1.2 times as round as the worse old one. A face takes part in at most one
    flip a pass. Vertices, their order and the boundary stay; orientation is kept.

    Returns
    -------
    (F, 3) int64 faces.
    """
    p = np.asarray(positions, np.float64)
    f = np.asarray(faces, np.int64).copy()
    cos_bend = np.cos(np.radians(FLIP_MAX_BEND_DEG))

    for _ in range(passes):
        quality = face_quality(p, f)
        face_of = directed_edge_faces(f)
        touched: set[int] = set()
        flips = 0
        order = np.argsort(quality, kind="stable")
        for f1 in order[quality[order] < FLIP_BELOW].tolist():
            if f1 in touched:
                continue
            tri = f[f1].tolist()
            lengths = [np.linalg.norm(p[tri[(k + 1) % 3]] - p[tri[k]]) for k in range(3)]
            for k in np.argsort(lengths, kind="stable")[::-1].tolist():
                quad = _flip_quad(f, face_of, f1, k, touched)
                if quad is None:
                    continue
                a, b, c, d, f2 = quad
                n1, n2 = _unit_normal(p, f[f1]), _unit_normal(p, f[f2])
                new1, new2 = np.array([c, a, d]), np.array([d, b, c])
                m1, m2 = _unit_normal(p, new1), _unit_normal(p, new2)
                if n1 @ n2 < cos_bend or m1 @ m2 < cos_bend:
                    continue
                if m1 @ (n1 + n2) <= 0.0 or m2 @ (n1 + n2) <= 0.0:
                    continue
                worst_new = face_quality(p, np.stack([new1, new2])).min()
                if worst_new <= 1.2 * min(quality[f1], quality[f2]):
                    continue
                _apply_flip(f, face_of, (f1, f2), (new1, new2), touched)
                flips += 1
                break
        if flips == 0:
            break
    return f


def folded_faces(positions: Array, faces: Array) -> Array:
    """Indices of the faces whose normal points against the sum of their edge
    neighbours' normals: fold-overs, a face flipped onto the far side of its
    neighbours. A face without neighbours is not folded."""
    f = np.asarray(faces, np.int64)
    n = face_normals(np.asarray(positions, np.float64), f)
    _, pairs = interior_edges(f)
    a, b = pairs[:, 0], pairs[:, 1]
    around = np.zeros_like(n)
    np.add.at(around, a, n[b])
    np.add.at(around, b, n[a])
    return np.flatnonzero(np.einsum("ij,ij->i", n, around) < 0.0)


def unfold_faces(positions: Array, faces: Array, passes: int = 4) -> tuple[Array, Array]:
    """Repair the fold-overs quadric decimation leaves (:func:`folded_faces`).

    A folded face with an interior vertex of valence 3 loses that vertex: its three
    faces become the triangle of its ring, wound as they were. Otherwise each of the
    face's edges is offered for a flip, ``a b`` of ``(a, b, c)`` and ``(b, a, d)``
    becoming ``c d``, taken when ``c d`` is not an edge yet and both new faces point
    along the normals around the old pair. Positions stay; vertices left without a
    face are dropped, so indices may shift.

    Returns
    -------
    positions : (V', 3), faces : (F', 3) uint32
    """
    p = np.asarray(positions, np.float64)
    f = np.asarray(faces, np.int64).copy()

    for _ in range(passes):
        folded = folded_faces(p, f)
        if len(folded) == 0:
            break
        face_of = directed_edge_faces(f)
        faces_at: dict[int, list[int]] = {}
        for face, tri in enumerate(f.tolist()):
            for x in tri:
                faces_at.setdefault(x, []).append(face)
        fn = face_normals(p, f)
        keep = np.ones(len(f), bool)
        touched: set[int] = set()
        for f1 in folded.tolist():
            if f1 in touched:
                continue
            tri = f[f1].tolist()
            for x in tri:
                ring = faces_at[x]
                if len(ring) != 3 or touched.intersection(ring):
                    continue
                nxt = {}  # the edge opposite x in each ring face, wound as the face
                for face in ring:
                    t = f[face].tolist()
                    k = t.index(x)
                    nxt[t[(k + 1) % 3]] = t[(k + 2) % 3]
                a = next(iter(nxt))
                if len(nxt) != 3 or nxt.get(nxt.get(nxt[a])) != a:
                    continue  # x lies on the boundary
                for face in ring:
                    _unlink(face_of, f[face])
                f[ring[0]] = (a, nxt[a], nxt[nxt[a]])
                _link(face_of, f[ring[0]], ring[0])
                keep[ring[1:]] = False
                touched.update(ring)
                break
            else:  # no valence-3 vertex to drop: flip an edge
                for k in range(3):
                    quad = _flip_quad(f, face_of, f1, k, touched)
                    if quad is None:
                        continue
                    a, b, c, d, f2 = quad
                    around = sum(
                        fn[g] for x in (a, b, c, d) for g in faces_at[x] if g not in (f1, f2)
                    )
                    new1, new2 = np.array([c, a, d]), np.array([d, b, c])
                    if _unit_normal(p, new1) @ around <= 0 or _unit_normal(p, new2) @ around <= 0:
                        continue
                    _apply_flip(f, face_of, (f1, f2), (new1, new2), touched)
                    break
        if not touched:
            break
        f = f[keep]
    v, f, _ = remove_unreferenced(np.asarray(positions), f)
    return v, f


def relax_slivers(fn: SDF, positions: Array, faces: Array, iterations: int = 8) -> Array:
    """Move the vertices around sliver faces towards their neighbours' centroid, on the surface.

    Quadric decimation leaves about 2 % of faces as slivers, whose normals swing under
    any deformation (they flip under a smooth jaw opening). Each iteration moves the
    vertices of faces below :data:`SLIVER_QUALITY` and their 1-ring by half their
    tangential umbrella vector, at most 0.4 mm, then projects them back onto ``fn``'s
    zero set. Border vertices stay; the topology is unchanged.

    Returns
    -------
    (V, 3) float32 positions.
    """
    p = np.asarray(positions, np.float64).copy()
    f = np.asarray(faces, np.int64)
    n = len(p)
    adjacency = vertex_adjacency(f, n)
    degree = np.maximum(np.asarray(adjacency.sum(1)).ravel(), 1.0)
    fixed = np.zeros(n, bool)
    fixed[np.unique(boundary_edges(f))] = True
    for _ in range(iterations):
        cross = face_normals(p, f, normalize=False)
        near = np.zeros(n, bool)
        near[f[face_quality(p, f) < SLIVER_QUALITY].ravel()] = True
        near |= (adjacency @ near.astype(np.float64)) > 0
        normal = np.zeros_like(p)
        for k in range(3):
            np.add.at(normal, f[:, k], cross)
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
        step = (adjacency @ p) / degree[:, None] - p
        step -= (step * normal).sum(1)[:, None] * normal
        step *= 0.5
        step[fixed | ~near] = 0.0
        length = np.linalg.norm(step, axis=1, keepdims=True)
        p += step * np.minimum(1.0, 0.0004 / np.maximum(length, 1e-12))
        p = project_to_surface(fn, p).astype(np.float64)
    return p.astype(np.float32)

"""Vertex groups (deformation zones) and landmarks of the skin mesh.

Groups are defined as smooth weight fields over head space, evaluated at the final skin
vertices, so they do not depend on how the decimator placed vertices; every field is
written once for the subject's left (x > 0) and mirrored, which keeps ``*_left`` and
``*_right`` symmetric. A vertex belongs to a group where its weight exceeds
:data:`MIN_WEIGHT` (any weight above 0 for :data:`UNCUT_GROUPS`).
"""

from __future__ import annotations

import numpy as np

from . import sculpt
from .params import HeadParams
from .sdf import smoothstep

Array = np.ndarray
MIN_WEIGHT = 0.01
UNCUT_GROUPS = ("jaw",)
"""Groups stored down to weight 0, not cut at :data:`MIN_WEIGHT`: the jaw turns its
weights about a hinge up to 19 cm from the skin (the neck's lower end), where the cut's
0.01 step moved neighbours 0.6 mm apart and folded the neck (72 deg at AU 27)."""

REQUIRED = (
    "brow_left",
    "brow_right",
    "brow_inner",
    "mouth_corner_left",
    "mouth_corner_right",
    "forehead",
    "upper_lid_left",
    "upper_lid_right",
    "lower_lid_left",
    "lower_lid_right",
    "lip_upper",
    "lip_lower",
    "jaw",
    "nose",
    "cheek_left",
    "cheek_right",
    "chin",
    "nasolabial_left",
    "nasolabial_right",
)


def _bump(p: Array, centre, radii) -> Array:
    """Compact smooth bump: 1 at ``centre``, 0 outside the ellipsoid ``radii``."""
    q = (p - np.asarray(centre, np.float32)) / np.asarray(radii, np.float32)
    r = np.sqrt(np.einsum("ij,ij->i", q, q))
    return smoothstep(1.0, 0.0, r)


def _bump2(p: Array, centre, radii, zmin: float) -> Array:
    """Bump in the frontal (x, y) plane on the surface in front of ``z = zmin``."""
    q = (p[:, :2] - np.asarray(centre, np.float32)) / np.asarray(radii, np.float32)
    r = np.sqrt(np.einsum("ij,ij->i", q, q))
    return smoothstep(1.0, 0.0, r) * (p[:, 2] > zmin)


def _front(n: Array, lo: float = -0.2, hi: float = 0.3) -> Array:
    return smoothstep(lo, hi, n[:, 2])


def brow_curve(hp: HeadParams, s: Array) -> tuple[Array, Array]:
    """Centre line of the left eyebrow, medial (s = 0) to lateral (s = 1): ``x, y``."""
    x = 0.0125 + 0.0445 * s
    y = 0.0153 + 0.0058 * (1.0 - ((s - 0.60) / 0.60) ** 2) - 0.0012 * s**3 + 0.0005
    return x, y


def upper_lip_border(hp: HeadParams, x: Array) -> Array:
    """Height of the upper vermilion border (top of the upper-lip tube), metres."""
    s = np.clip(np.abs(x) / hp.mouth_half_width, 0.0, 1.0)
    taper = np.sqrt(np.maximum(1.0 - s * s, 0.0))
    fall = 0.40 + 0.60 * taper**0.8
    t = np.abs(x)
    bow = 0.0011 * np.exp(-(((t - 0.0058) / 0.0035) ** 2)) - 0.0007 * np.exp(-((t / 0.0022) ** 2))
    return sculpt.mouth_line_y(hp, x) + 0.0030 + 0.0060 * fall + bow * taper


def lower_lip_border(hp: HeadParams, x: Array) -> Array:
    w = hp.mouth_half_width - 0.001
    s = np.clip(np.abs(x) / w, 0.0, 1.0)
    taper = np.sqrt(np.maximum(1.0 - s * s, 0.0))
    fall = 0.40 + 0.60 * taper**0.8
    return sculpt.mouth_line_y(hp, x) - 0.0044 - 0.0062 * fall


def _lid_weights(p: Array, n: Array, hp: HeadParams, side: int, upper: bool) -> Array:
    c = np.array(hp.eye_centre(side), np.float32)
    q = p - c
    dx, dy, dz = q[:, 0] * side, q[:, 1], q[:, 2]
    r = np.sqrt(dx * dx + dy * dy + dz * dz)
    lateral = smoothstep(-hp.fissure_medial - 0.006, -hp.fissure_medial + 0.001, dx)
    lateral *= smoothstep(hp.fissure_lateral + 0.007, hp.fissure_lateral - 0.0005, dx)
    depth = smoothstep(-0.004, 0.002, dz)
    near = smoothstep(0.024, 0.018, r)
    if upper:
        m = sculpt.lid_margin(hp, dx, True)
        w = (dy > m - 0.0012) * smoothstep(m + 0.0125, m + 0.0045, dy)
    else:
        m = sculpt.lid_margin(hp, dx, False)
        w = (dy < m + 0.0012) * smoothstep(m - 0.0110, m - 0.0035, dy)
    return (w * lateral * depth * near).astype(np.float32)


def _past_corner(p: Array, hp: HeadParams) -> Array:
    """``(V,)`` in [0, 1]: how far a point lies along the line from the mouth corner (at
    the lips' depth less 4 mm) back to the jaw's hinge side (x = 5 cm, the hinge's
    depth); 0 in front of the corner's depth. The split between what the jaw carries
    and what stays rises along this line, from the mouth line to the hinge."""
    ax, z = np.abs(p[:, 0]), p[:, 2]
    corner_z = float(sculpt.arch_z(hp, np.float32(hp.mouth_half_width))) - 0.004
    corner = np.array([hp.mouth_half_width, corner_z])
    d = np.array([0.050 - corner[0], hp.jaw_hinge[2] - corner[1]])
    return np.clip(((ax - corner[0]) * d[0] + (z - corner[1]) * d[1]) / np.dot(d, d), 0.0, 1.0)


def _jaw_weights(p: Array, hp: HeadParams) -> Array:
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    ax = np.abs(x)
    hy, hz = hp.jaw_hinge[1], hp.jaw_hinge[2]
    u = _past_corner(p, hp)
    yb = sculpt.mouth_line_y(hp, x) + u * (hy - float(sculpt.mouth_line_y(hp, np.float32(1.0))))
    # Hard split between the lips (they are separate surfaces), widening smoothly past
    # the mouth corners so the cheeks stretch instead of creasing. The width grows as
    # ``wide`` itself, which starts with zero slope, from 19 mm off the midline: its
    # square root from 16 mm (until 2026-12) started with infinite slope, and folded the
    # lower lip 2 mm inside the corner (41.7 deg at AU 26).
    wide = np.maximum(smoothstep(0.019, 0.036, ax), u)
    delta = 0.0004 + 0.0140 * wide
    w = 1.0 - smoothstep(yb - delta, yb + delta, y)
    w *= smoothstep(hz - 0.020, hz + 0.006, z)
    w *= smoothstep(_jaw_border_y(z) - 0.030, _jaw_border_y(z) - 0.002, y)
    # The lower lip's share of the jaw's motion tapers to nothing at the commissure, so an
    # open mouth is an oval with closed corners, not a box with vertical walls. The taper
    # spans the whole half-width: from a fifth of it (until 2026-12) it was steeper, and
    # tilted the lips' meeting faces near the corner (AU 26 23 deg, AU 27 12 flipped faces).
    # Its shape is ``eased_ramp``'s, which bends less at the midline: smoothstep's
    # curvature there, 6 / a^2, folded the meeting faces on the midline by 33.9 deg at
    # AU 27 (the ramp's is 3.7 / a^2: 21.8). The fade to the jaw's full weight below the lip
    # spans 18 mm: over 12 mm it creased the lower lip's inner face 12 mm off the midline
    # (23.3 deg at AU 27).
    a = hp.mouth_half_width + 0.0015
    share = 1.0 - eased_ramp(ax / a, LIP_SHARE_EASE)
    mouth_line = sculpt.mouth_line_y(hp, x)
    near_lips = smoothstep(mouth_line - 0.024, mouth_line - 0.006, y)
    w *= 1.0 - (1.0 - share) * near_lips * smoothstep(a + 0.024, a + 0.004, ax)
    return w.astype(np.float32)


LIP_SHARE_EASE = (0.4, 0.75)
"""Where (fractions of the mouth's half-width) the lower lip's falling share of the jaw's
motion stops curving in and starts curving out (``eased_ramp``)."""


def eased_ramp(t: Array, ease: tuple[float, float]) -> Array:
    """0 to 1 over ``t`` in [0, 1] (clipped): quadratic up to ``ease[0]``, straight to
    ``ease[1]``, quadratic to 1; C1, with zero slope at both ends and the constant slope
    ``2 / (1 + ease[1] - ease[0])`` in between."""
    t1, t2 = ease
    t = np.clip(t, 0.0, 1.0)
    slope = 2.0 / (1.0 + t2 - t1)
    head = slope * t * t / (2.0 * t1)
    middle = slope * (t - 0.5 * t1)
    tail = 1.0 - slope * (1.0 - t) ** 2 / (2.0 * (1.0 - t2))
    return np.where(t < t1, head, np.where(t < t2, middle, tail))


def _jaw_border_y(z: Array) -> Array:
    """Height (m) of the mandible's lower border at depth ``z``."""
    return np.interp(z, [-0.01, 0.01, 0.04, 0.07, 0.09], [-0.080, -0.088, -0.100, -0.110, -0.113])


JAW_RELAX_DEPTH = 0.07
"""How far behind the hinge (m) the relaxed jaw weights reach."""
JAW_RELAX_DROP = 0.11
"""How far below the mandible's border (m) the relaxed jaw weights reach."""


def relax_jaw(positions: Array, faces: Array, jaw: Array, hp: HeadParams) -> Array:
    """Jaw weights below and behind the mandible, replaced by a biharmonic field on the mesh.

    The formula's falloff under the chin is about 2.5 cm of surface long, while the open
    jaw (22 deg) carries the chin's underside 3.6 cm back towards the throat: the skin
    between folds over. A biharmonic field spreads the same 1 -> 0 drop over the whole
    path from the mandible to the lower neck (about 9 cm), and joins the fixed weights C1
    (it is solved with two rings of them fixed). Coincident vertices (UV seams) are welded
    for the solve. The Laplacian is the cotangent one: the graph Laplacian's field
    followed the mesh's density, and its 0.05 steps between neighbours 1 mm apart, carried
    9 mm by the open jaw, creased the skin below the ear (dihedral change 70 deg at AU 26).
    The harmonic field (with ``smoothstep`` for the C1 join, until 2026-12) kept kinks
    where the neck's triangles are irregular, which the open jaw's 21 mm there folded by
    24.6 deg (AU 27); the biharmonic one is smooth across them.

    Parameters
    ----------
    positions : (V, 3) skin vertices, head space (m); faces : (F, 3) int
    jaw : (V,) float32 weights from :func:`vertex_weights`

    Returns
    -------
    (V,) float32, equal to ``jaw`` outside the relaxed region.
    """
    import scipy.sparse as sparse
    import scipy.sparse.linalg as sparse_linalg

    from .mesh import cotangent_weights, vertex_areas

    p = np.asarray(positions, np.float64)
    y, z = p[:, 1], p[:, 2]
    hy, hz = hp.jaw_hinge[1], hp.jaw_hinge[2]
    border = _jaw_border_y(z)
    free = (
        ((y < border - 0.002) | (z < hz + 0.006))
        & (y < hy - 0.005)
        & (z > hz - JAW_RELAX_DEPTH)
        & (y > border - JAW_RELAX_DROP)
    )
    _, weld = np.unique(np.round(p / 1e-6).astype(np.int64), axis=0, return_inverse=True)
    weld = weld.ravel()
    n = int(weld.max()) + 1
    welded = np.zeros((n, 3))
    welded[weld] = p
    welded_faces = weld[np.asarray(faces, np.int64)]
    weights = cotangent_weights(welded, welded_faces)
    laplacian = (sparse.diags(np.asarray(weights.sum(1)).ravel()) - weights).tocsr()
    mass_inverse = sparse.diags(1.0 / vertex_areas(welded, welded_faces))
    bilaplacian = (laplacian.T @ mass_inverse @ laplacian).tocsr()
    value = np.zeros(n)
    value[weld] = jaw
    is_free = np.zeros(n, bool)
    is_free[weld] = free
    fi, ki = np.flatnonzero(is_free), np.flatnonzero(~is_free)
    rhs = -(bilaplacian[fi][:, ki] @ value[ki])
    value[fi] = np.clip(sparse_linalg.spsolve(bilaplacian[fi][:, fi].tocsc(), rhs), 0.0, 1.0)
    return value[weld].astype(np.float32)


def vertex_weights(positions: Array, normals: Array, hp: HeadParams) -> dict[str, Array]:
    """All group weight fields at the skin vertices.

    Returns
    -------
    weights : dict of (V,) float32 in [0, 1]
    """
    p = positions.astype(np.float32)
    n = normals.astype(np.float32)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    front = _front(n)
    out: dict[str, Array] = {}
    ml = sculpt.mouth_line_y(hp, x)
    above = y > ml
    for side, tag in ((1, "left"), (-1, "right")):
        xs = x * side
        s = np.clip((xs - 0.0125) / 0.0445, 0.0, 1.0)
        bx, by = brow_curve(hp, s)
        along = smoothstep(-0.006, 0.0, xs - 0.0125) * smoothstep(0.008, 0.0, xs - 0.057)
        across = smoothstep(0.0105, 0.0, np.abs(y - by - 0.001))
        out[f"brow_{tag}"] = along * across * front * (z > 0.045)
        mc = (side * hp.mouth_half_width, hp.mouth_y - 0.0005)
        out[f"mouth_corner_{tag}"] = _bump2(p, mc, (0.018, 0.016), 0.07) * front
        out[f"upper_lid_{tag}"] = _lid_weights(p, n, hp, side, True)
        out[f"lower_lid_{tag}"] = _lid_weights(p, n, hp, side, False)
        out[f"cheek_{tag}"] = _bump2(p, (side * 0.041, -0.027), (0.024, 0.022), 0.04) * front
        a = np.array([side * 0.0200, -0.0370, 0.0925], np.float32)
        b = np.array([side * 0.0310, -0.0690, 0.0835], np.float32)
        ab = b - a
        t = np.clip((p - a) @ ab / np.dot(ab, ab), 0.0, 1.0)
        dist = np.linalg.norm(p - (a + t[:, None] * ab), axis=1)
        out[f"nasolabial_{tag}"] = smoothstep(0.010, 0.002, dist) * front
    out["brow_inner"] = _bump2(p, (0.0, 0.015), (0.016, 0.013), 0.07) * front
    fh = smoothstep(0.020, 0.032, y) * smoothstep(0.095, 0.070, y)
    fh *= smoothstep(0.066, 0.045, np.abs(x)) * front * (z > 0.02)
    out["forehead"] = fh
    mouth_x = smoothstep(hp.mouth_half_width + 0.006, hp.mouth_half_width - 0.002, np.abs(x))
    ub = upper_lip_border(hp, x)
    # Behind the mouth corner, where the lips' inner walls join, the jaw's split is soft
    # (``_jaw_weights``); a hard cut at the mouth line there folded the pocket (32 deg at
    # AU 26), so the upper lip's edge softens with the same depth.
    edge = 0.0004 + 0.014 * _past_corner(p, hp)
    out["lip_upper"] = (
        smoothstep(ml - edge, ml + edge, y)
        * mouth_x
        * smoothstep(hp.subnasale_y - 0.001, ub, y)
        * (z > 0.075)
    ).astype(np.float32)
    lb = lower_lip_border(hp, x)
    out["lip_lower"] = ((~above) * mouth_x * smoothstep(lb - 0.008, lb, y) * (z > 0.075)).astype(
        np.float32
    )
    out["jaw"] = _jaw_weights(p, hp)
    out["nose"] = (
        np.minimum(1.6 * _bump(p, (0.0, -0.016, 0.104), (0.022, 0.030, 0.030)), 1.0)
        * smoothstep(hp.subnasale_y - 0.003, hp.subnasale_y + 0.0005, y)
        * (z > 0.08)
    )
    out["chin"] = _bump2(p, (0.0, -0.100), (0.021, 0.019), 0.06) * front
    return {k: np.clip(v, 0.0, 1.0).astype(np.float32) for k, v in out.items()}


def groups_from_weights(weights: dict[str, Array]) -> dict[str, Array]:
    """``{name: uint32 sorted indices, name.weights: float32}`` in the groups.npz layout."""
    out: dict[str, Array] = {}
    for name in sorted(weights):
        w = weights[name]
        cut = 0.0 if name in UNCUT_GROUPS else MIN_WEIGHT
        idx = np.flatnonzero(w > cut).astype(np.uint32)
        out[name] = idx
        out[f"{name}.weights"] = w[idx].astype(np.float32)
    return out


# --------------------------------------------------------------------------- landmarks


def _snap_front(
    p: Array, n: Array, xy: Array, zmin: float = 0.04, nz: float = 0.15, tie: float = 0.0
) -> Array:
    """Index of the front-facing vertex nearest to each ``(x, y)`` target (frontal view);
    of the vertices within ``tie`` metres of the nearest distance, the most forward."""
    ok = np.flatnonzero((n[:, 2] > nz) & (p[:, 2] > zmin))
    out = []
    for tx, ty in np.asarray(xy):
        d2 = (p[ok, 0] - tx) ** 2 + (p[ok, 1] - ty) ** 2
        # Among near ties keep the most forward vertex: the visible surface.
        reach = (np.sqrt(d2.min()) + tie) ** 2 if tie else d2.min() + 1e-8
        near = np.flatnonzero(d2 <= reach)
        out.append(int(ok[near[np.argmax(p[ok[near], 2])]]))
    return np.array(out, np.int64)


def _jaw_contour(p: Array, n: Array, count: int = 17) -> Array:
    """Frontal-silhouette points of the face from the subject's right temple to the left.

    Like iBUG's annotation, the contour runs from about eye height on one side around
    the chin to the other side, with points evenly spaced along its length.
    """
    yc = -0.030
    # Face surface only: in front of the ears and, under the chin, in front of the throat.
    zmin = np.interp(p[:, 1], [-0.125, -0.100, -0.060], [0.065, 0.040, 0.020])
    ok = np.flatnonzero((p[:, 2] > zmin) & (p[:, 1] < 0.004) & (p[:, 1] > -0.125))
    rel = np.stack([p[ok, 0], p[ok, 1] - yc], axis=1)
    phi = np.arctan2(rel[:, 0], -rel[:, 1])  # 0 straight down, + toward subject's left
    rad = np.hypot(rel[:, 0], rel[:, 1])
    dense = []
    for a in np.radians(np.arange(-112.0, 112.5, 1.0)):
        m = np.abs(phi - a) < np.radians(1.5)
        if np.any(m):
            dense.append(int(ok[m][np.argmax(rad[m])]))
    dense = np.array(dense)
    xy = p[dense, :2].astype(np.float64)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    pick = np.searchsorted(arc, np.linspace(0.0, arc[-1], count))
    return dense[np.clip(pick, 0, len(dense) - 1)].astype(np.int64)


def _lid_y(hp: HeadParams, dx: float, upper: bool) -> float:
    """Height of a lid landmark ``dx`` from the eye centre: just on the lid, off its margin."""
    return float(sculpt.lid_margin(hp, np.float32(dx), upper)) + (0.0004 if upper else -0.0003)


def _brow_points(p: Array, n: Array, hp: HeadParams) -> tuple[Array, Array]:
    """iBUG 17..21 (right brow, outer to inner) and 22..26 (left brow, inner to outer)."""
    s = np.array([1.0, 0.78, 0.56, 0.34, 0.10])
    bx, by = brow_curve(hp, s)
    by = by + 0.0015
    brow_r = _snap_front(p, n, np.stack([-bx, by], 1))
    brow_l = _snap_front(p, n, np.stack([bx[::-1], by[::-1]], 1))
    return brow_r, brow_l


def _nose_points(p: Array, n: Array, hp: HeadParams) -> tuple[Array, int, Array]:
    """iBUG 27..29 (bridge), 30 (tip) and 31..35 (nostrils, right to left)."""
    nose_tip = int(np.flatnonzero(np.abs(p[:, 0]) < 0.01)[np.argmax(p[np.abs(p[:, 0]) < 0.01, 2])])
    bridge = _snap_front(p, n, [(0.0, hp.nasion[1]), (0.0, -0.0070), (0.0, -0.0185)])
    nostrils = _snap_front(
        p,
        n,
        [
            (-0.0110, -0.0365),
            (-0.0056, -0.0392),
            (0.0, hp.subnasale_y + 0.0003),
            (0.0056, -0.0392),
            (0.0110, -0.0365),
        ],
        nz=-0.9,
        zmin=0.09,
    )
    return bridge, nose_tip, nostrils


def _eye_points(p: Array, n: Array, hp: HeadParams, side: int) -> Array:
    """iBUG 36..41 (``side`` -1: the right eye) or 42..47 (``side`` +1: the left eye)."""
    cx = side * hp.eye_x
    lat, med = hp.fissure_lateral, hp.fissure_medial
    # Order per iBUG: right eye 36 outer, 37-38 upper, 39 inner, 40-41 lower;
    # left eye 42 inner, 43-44 upper, 45 outer, 46-47 lower.
    if side < 0:
        dxs = [
            (lat, None),
            (0.4 * lat, True),
            (-0.4 * med, True),
            (-med, None),
            (-0.4 * med, False),
            (0.4 * lat, False),
        ]
    else:
        dxs = [
            (-med, None),
            (-0.4 * med, True),
            (0.4 * lat, True),
            (lat, None),
            (0.4 * lat, False),
            (-0.4 * med, False),
        ]
    pts = []
    for dx, upper in dxs:
        if upper is None:
            yy = hp.canthus_lateral_y if dx > 0 else hp.canthus_medial_y
            dx = dx - np.sign(dx) * 0.0008
        else:
            yy = _lid_y(hp, dx, upper)
        pts.append((cx + side * dx, yy))
    return _snap_front(p, n, pts, zmin=hp.eye_z)


def _lip_points(p: Array, n: Array, hp: HeadParams) -> tuple[Array, Array]:
    """iBUG 48..59 (outer lip contour) and 60..67 (inner)."""
    mw = hp.mouth_half_width
    ox = np.array([-mw, -0.0150, -0.0058, 0.0, 0.0058, 0.0150, mw])
    outer_up = np.stack([ox, upper_lip_border(hp, ox) - 0.0004], 1)
    outer_up[[0, -1], 1] = sculpt.mouth_line_y(hp, np.float32(mw))
    lx = np.array([0.0150, 0.0075, 0.0, -0.0075, -0.0150])
    outer_lo = np.stack([lx, lower_lip_border(hp, lx) + 0.0005], 1)
    # The outer lip points lie on the visible lip, never on the inner wall behind a
    # mouth corner, which a frontal view sees at almost the same (x, y).
    outer = _snap_front(p, n, np.concatenate([outer_up, outer_lo]), zmin=0.07, tie=0.0005)
    ix = np.array([-(mw - 0.0025), -0.010, 0.0, 0.010, mw - 0.0025])
    ml = sculpt.mouth_line_y(hp, ix)
    inner_up = np.stack([ix, ml + hp.slit_half + 0.0003], 1)
    inner_up[[0, -1], 1] = ml[[0, -1]]
    jx = np.array([0.010, 0.0, -0.010])
    inner_lo = np.stack([jx, sculpt.mouth_line_y(hp, jx) - hp.slit_half - 0.0003], 1)
    inner = _snap_front(p, n, np.concatenate([inner_up, inner_lo]), zmin=0.08)
    return outer, inner


def _named_points(p: Array, n: Array, hp: HeadParams, ibug: Array) -> dict[str, int]:
    """The named points: most are iBUG points, plus the chin (pogonion) and mid-lid points."""
    chin_pts = np.flatnonzero((np.abs(p[:, 0]) < 0.004) & (p[:, 1] < -0.085) & (p[:, 1] > -0.105))
    pogonion = int(chin_pts[np.argmax(p[chin_pts, 2])])

    def mid_lid(side: int, upper: bool) -> int:
        return int(_snap_front(p, n, [(side * hp.eye_x, _lid_y(hp, 0.0, upper))], zmin=hp.eye_z)[0])

    return {
        "mouth_corner_left": int(ibug[54]),
        "mouth_corner_right": int(ibug[48]),
        "nose_tip": int(ibug[30]),
        "chin": pogonion,
        "menton": int(ibug[8]),
        "nasion": int(ibug[27]),
        "subnasale": int(ibug[33]),
        "brow_inner_left": int(ibug[22]),
        "brow_inner_right": int(ibug[21]),
        "brow_outer_left": int(ibug[26]),
        "brow_outer_right": int(ibug[17]),
        "brow_mid_left": int(ibug[24]),
        "brow_mid_right": int(ibug[19]),
        "eye_inner_left": int(ibug[42]),
        "eye_outer_left": int(ibug[45]),
        "eye_inner_right": int(ibug[39]),
        "eye_outer_right": int(ibug[36]),
        "upper_lid_left": mid_lid(1, True),
        "upper_lid_right": mid_lid(-1, True),
        "lower_lid_left": mid_lid(1, False),
        "lower_lid_right": mid_lid(-1, False),
        "lip_upper_centre": int(ibug[51]),
        "lip_lower_centre": int(ibug[57]),
        "lip_upper_inner": int(ibug[62]),
        "lip_lower_inner": int(ibug[66]),
    }


def landmarks(positions: Array, normals: Array, hp: HeadParams) -> dict:
    """iBUG 300-W 68-point indices plus named points.

    iBUG's "right" is the subject's right (x < 0), which appears on the image's left.
    """
    p = positions.astype(np.float32)
    n = normals.astype(np.float32)
    jaw = _jaw_contour(p, n)
    brow_r, brow_l = _brow_points(p, n, hp)
    bridge, nose_tip, nostrils = _nose_points(p, n, hp)
    eyes = [_eye_points(p, n, hp, side) for side in (-1, 1)]
    outer, inner = _lip_points(p, n, hp)
    ibug = np.concatenate(
        [jaw, brow_r, brow_l, bridge, [nose_tip], nostrils, eyes[0], eyes[1], outer, inner]
    ).astype(int)
    assert len(ibug) == 68
    return {"ibug68": [int(i) for i in ibug], "named": _named_points(p, n, hp, ibug)}

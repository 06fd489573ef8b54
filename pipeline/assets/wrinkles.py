"""Bake the expression-wrinkle layers of the skin into its UV space: ``wrinkles.npz``.

``python -m pipeline.assets wrinkles [--asset assets/head]`` reads the asset's ``skin.obj``,
``landmarks.json`` and the size of ``skin_normal.png`` and writes ``wrinkles.npz`` only; the
full build runs the same step after writing those files, so both give the same bytes.

Each layer of :data:`LAYERS` is a height field in metres (negative = into
the skin) painted as a function of the rest-pose surface point and placed by the asset's
landmarks, so it follows a re-sculpted head. A crease is a narrow valley with the skin
bunched into soft shoulders on both sides (:func:`crease`); lines wander, taper and vary in
depth along their length (value noise), and are sized for an adult at FACS intensity E:
forehead lines ~0.35 mm deep, the nasolabial fold ~0.7 mm. The height's gradient, projected
on the tangent plane and expressed in Mitsuba's normal-map frame (as in
:func:`pipeline.assets.build.bake_normal_map`), is the layer's offset to the normal map.

File layout (``np.load``): ``size`` the normal map's side ``S``; per layer ``<name>.index``
``(N,) uint32`` flat texel index ``row * S + col`` (PNG rows, row 0 on top),
``<name>.delta`` ``(N, 2) float16`` offset to the red and green texture values at full
strength, ``<name>.left`` ``(N,) float16`` the texel's share of the subject's left side;
``source`` the SHA-256 (hex, as bytes) of the files it was baked from (:data:`SOURCES`).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import bake, uv
from .noise import lattice_hash, value_noise
from .npz import save_npz
from .sdf import mirror, smoothstep

Array = np.ndarray
FILE = "wrinkles.npz"
SEED = 20090617
"""Noise seed of the wrinkle patterns (fixed: the file is a pure function of the asset)."""
MIN_DELTA = 2e-4
"""Texels whose offset stays below this (texture units) are left out of a layer."""
STEP = 4e-5
"""Central-difference step of the height gradient, metres (a tenth of the narrowest crease)."""
MIDLINE = 0.0015
"""Half-width (metres) of the blend between the left and right halves at x = 0."""
LAYERS = (
    "forehead_medial",
    "forehead_lateral",
    "glabella",
    "crow_feet",
    "lower_lid",
    "nose",
    "nasolabial",
    "chin",
    "lips",
)
"""The layers of :data:`FILE`, in the order a frame's layer weights list them."""


@dataclass(frozen=True)
class Anchors:
    """Landmark positions the patterns are placed by, mirrored to the subject's left
    (x >= 0) and averaged over both sides, head space metres: ``(x, y, z)`` each."""

    brow_inner: Array
    brow_mid: Array
    eye_inner: Array
    eye_outer: Array
    lower_lid: Array
    nasion: Array
    bridge: Array
    alar: Array
    mouth_corner: Array
    lip_top: Array
    lip_bottom: Array
    stomion: Array
    chin: Array
    lip_upper_line: Array
    """``(4, 2)`` (x, y) of the upper lip's red border from the midline to the corner."""
    lip_lower_line: Array


def anchors(positions: Array, landmarks: dict) -> Anchors:
    """Anchors from ``landmarks.json`` (iBUG 68 order, vertex indices into the skin)."""
    ib = positions[np.asarray(landmarks["ibug68"])].astype(np.float64)

    def pair(right: list[int], left: list[int]) -> Array:
        r, lft = ib[right].mean(axis=0), ib[left].mean(axis=0)
        return np.array([(abs(r[0]) + abs(lft[0])) / 2, (r[1] + lft[1]) / 2, (r[2] + lft[2]) / 2])

    def mid(*idx: int) -> Array:
        p = ib[list(idx)].mean(axis=0)
        return np.array([0.0, p[1], p[2]])

    chin = positions[landmarks["named"]["chin"]] if "chin" in landmarks.get("named", {}) else ib[8]
    return Anchors(
        brow_inner=pair([21], [22]),
        brow_mid=pair([19], [24]),
        eye_inner=pair([39], [42]),
        eye_outer=pair([36], [45]),
        lower_lid=pair([40, 41], [46, 47]),
        nasion=mid(27),
        bridge=mid(28),
        alar=pair([31], [35]),
        mouth_corner=pair([48], [54]),
        lip_top=mid(51),
        lip_bottom=mid(57),
        stomion=mid(62, 66),
        chin=np.array([0.0, float(chin[1]), float(chin[2])]),
        lip_upper_line=np.array(
            [mid(51)[:2], *(pair([r], [lft])[:2] for r, lft in ((50, 52), (49, 53), (48, 54)))]
        ),
        lip_lower_line=np.array(
            [mid(57)[:2], *(pair([r], [lft])[:2] for r, lft in ((58, 56), (59, 55), (48, 54)))]
        ),
    )


def crease(d: Array, width: float) -> Array:
    """Profile of one crease across signed distance ``d`` (m): -1 at the valley floor, soft
    shoulders of bunched skin to both sides, zero mean so it adds no overall tilt."""
    t2 = (d / width) ** 2
    return -(np.exp(-t2) - np.exp(-t2 / 9.0) / 3.0) * 1.5


def taper(x: Array, a: float, b: float, ramp: float) -> Array:
    """1 inside ``[a, b]``, smooth fall to 0 over ``ramp`` beyond both ends."""
    return smoothstep(a - ramp, a, x) * smoothstep(b + ramp, b, x)


def _noise1(s: Array, cell: float, seed: int) -> Array:
    """Value noise along one coordinate, ``(N,)`` in about [-1, 1]."""
    q = np.zeros((len(s), 3), np.float32)
    q[:, 0] = s
    return value_noise(q, cell, seed)


def _rand(i: int, seed: int) -> float:
    """Deterministic uniform [0, 1) per line index."""
    one = np.array([i], np.int64)
    return float(lattice_hash(one, one * 0 + 7, one * 0 + 13, seed)[0])


# --- the layers: height fields over mirrored points q = (|x|, y, z) -------------------------


def forehead(p: Array, q: Array, a: Anchors) -> Array:
    """Horizontal lines over the whole forehead, arching over each brow (AU 1 + 2)."""
    x, y = q[:, 0], q[:, 1]
    base = a.brow_mid[1]
    h = np.zeros(len(p))
    for i, (rise, half, depth) in enumerate(
        ((0.009, 0.040, 0.85), (0.018, 0.046, 1.0), (0.028, 0.044, 0.9), (0.038, 0.036, 0.6))
    ):
        seed = SEED + 10 * i
        arch = 0.0022 * np.exp(-(((x - a.brow_mid[0]) / 0.017) ** 2)) - 0.005 * (x / 0.055) ** 2
        wander = 0.0011 * _noise1(p[:, 0], 0.011, seed) + 0.0002 * _noise1(p[:, 0], 0.005, seed + 1)
        centre = base + rise + arch + wander
        along = np.clip(0.62 + 0.55 * _noise1(p[:, 0], 0.009, seed + 2), 0.15, 1.0)
        # Each line's ends sit at a slightly different place on either side.
        end = half + 0.006 * _noise1(np.sign(p[:, 0]), 1.0, seed + 3)
        amp = 0.0005 * depth * along * smoothstep(end + 0.008, end - 0.004, x)
        h += amp * crease(y - centre, 0.0008 + 0.0001 * i)
    return h * smoothstep(base + 0.004, base + 0.008, y) * smoothstep(0.080, 0.070, y)


def forehead_medial(p: Array, q: Array, a: Anchors) -> Array:
    """The middle of the forehead lines: what the inner brow raiser (AU 1) folds."""
    return forehead(p, q, a) * smoothstep(0.030, 0.012, q[:, 0])


def forehead_lateral(p: Array, q: Array, a: Anchors) -> Array:
    """The outer forehead lines: what the outer brow raiser (AU 2) folds."""
    return forehead(p, q, a) * smoothstep(0.012, 0.030, q[:, 0])


def glabella(p: Array, q: Array, a: Anchors) -> Array:
    """Vertical lines between the brows, the skin bunched beside them and a faint
    horizontal line over the nasal root (AU 4: corrugator and procerus)."""
    x, y = q[:, 0], q[:, 1]
    low = a.brow_inner[1] - 0.004
    h = np.zeros(len(p))
    for i, (x0, y0, y1, depth) in enumerate(
        ((0.0042, low - 0.003, low + 0.013, 1.0), (0.0085, low, low + 0.009, 0.55))
    ):
        seed = SEED + 100 + 10 * i
        centre = (
            x0 + 0.16 * (y - low) + 0.0005 * _noise1(p[:, 1] + 0.3 * np.sign(p[:, 0]), 0.006, seed)
        )
        along = np.clip(0.75 + 0.4 * _noise1(p[:, 1] + np.sign(p[:, 0]), 0.007, seed + 1), 0.3, 1.0)
        amp = 0.0006 * depth * along * taper(y, y0, y1, 0.004)
        h += amp * crease(x - centre, 0.0008)
    bulge = np.exp(-(((x - 0.0115) / 0.0055) ** 2 + ((y - a.brow_inner[1]) / 0.0055) ** 2))
    h += 0.0007 * bulge
    root = a.nasion[1] + 0.003
    h += (
        0.00015
        * taper(x, -1.0, 0.005, 0.004)
        * crease(y - root - 0.0006 * _noise1(p[:, 0], 0.005, SEED + 120), 0.001)
    )
    return h * smoothstep(0.024, 0.018, x)


def crow_feet(p: Array, q: Array, a: Anchors) -> Array:
    """A fan of lines from the outer eye corner over the temple (AU 6, a broad AU 12)."""
    c = a.eye_outer
    lateral = np.hypot(q[:, 0] - c[0], q[:, 2] - c[2]) * np.sign(q[:, 0] - c[0])
    dy = q[:, 1] - c[1]
    r = np.hypot(lateral, dy)
    theta = np.arctan2(dy, lateral)
    h = np.zeros(len(p))
    side = np.sign(p[:, 0])
    for i, angle in enumerate((-40.0, -24.0, -9.0, 5.0, 19.0, 33.0)):
        seed = SEED + 200 + 10 * i
        jitter = np.radians(4.0) * (2 * _rand(i, seed) - 1)
        bend = np.radians(-6.0 - 8.0 * (angle < 0))  # lower lines curve down toward the cheek
        line = np.radians(angle) + jitter + bend * (r - 0.006) / 0.01
        line = line + 0.05 * _noise1(r + side, 0.004, seed + 1)
        r0 = 0.0045 + 0.002 * _rand(i, seed + 2)
        r1 = 0.012 + 0.006 * _rand(i, seed + 3) - 0.002 * abs(angle) / 40.0
        depth = 0.7 + 0.3 * _rand(i, seed + 4)
        amp = 0.00042 * depth * taper(r, r0, r1, 0.003)
        h += amp * crease(r * np.sin(theta - line), 0.0006)
    return h * smoothstep(0.0015, 0.004, lateral)


def _lid_curve(a: Anchors, x: Array) -> Array:
    """Height of the lower lid margin through the eye corners and the lower-lid landmark."""
    pts = np.array([a.eye_inner[:2], a.lower_lid[:2], a.eye_outer[:2]])
    coeff = np.polyfit(pts[:, 0], pts[:, 1], 2)
    return np.polyval(coeff, x)


def lower_lid(p: Array, q: Array, a: Anchors) -> Array:
    """The furrow under the lower lid with the lid's skin bunched above it, and a fainter
    second fold below (AU 6 pushes the cheek up; the cheek bulge itself is geometry)."""
    x, y = q[:, 0], q[:, 1]
    lid = _lid_curve(a, np.clip(x, a.eye_inner[0], a.eye_outer[0] + 0.004))
    mid_x = 0.5 * (a.eye_inner[0] + a.eye_outer[0])
    span = a.eye_outer[0] - a.eye_inner[0]
    sag = 0.0012 * ((x - mid_x) / (0.5 * span)) ** 2
    h = np.zeros(len(p))
    for i, (drop, x0, x1, depth, width) in enumerate(
        (
            (0.0047, a.eye_inner[0] + 0.003, a.eye_outer[0] + 0.004, 1.0, 0.0009),
            (0.0085, a.eye_inner[0] + 0.007, a.eye_outer[0] + 0.001, 0.5, 0.0011),
        )
    ):
        seed = SEED + 300 + 10 * i
        centre = lid - drop + sag + 0.0004 * _noise1(p[:, 0], 0.005, seed)
        along = np.clip(0.8 + 0.35 * _noise1(p[:, 0], 0.006, seed + 1), 0.35, 1.0)
        h += 0.00045 * depth * along * taper(x, x0, x1, 0.004) * crease(y - centre, width)
    roll = np.exp(-(((y - (lid - 0.0024)) / 0.0014) ** 2)) * taper(
        x, a.eye_inner[0] + 0.002, a.eye_outer[0], 0.004
    )
    h += 0.0003 * roll
    return h * smoothstep(lid - 0.0008, lid - 0.0018, y)


def nose(p: Array, q: Array, a: Anchors) -> Array:
    """Transverse lines over the nasal root that run obliquely down the nose's sides
    ("bunny lines"), the nose wrinkler's deepest folds (AU 9).

    0.8 mm deep over 1.0 mm (were 0.5 over 0.7): the seed gives disgust "the deepest
    wrinkling along the nose", and at 0.5 mm these were finer than the glabella's lines
    and hardly showed at 256 px. The wider crease keeps the normal map's largest offset
    at 0.63, under test_wrinkles' 0.7 (0.8 mm over 0.7 mm reached 0.86; nasolabial 0.55)."""
    x, y = q[:, 0], q[:, 1]
    h = np.zeros(len(p))
    top = a.nasion[1] + 0.0015
    for i in range(4):
        seed = SEED + 400 + 10 * i
        y0 = top - 0.0042 * i - 0.0008 * _rand(i, seed)
        centre = y0 - 0.0075 * (x / 0.013) ** 1.6 + 0.0005 * _noise1(p[:, 0], 0.004, seed + 1)
        along = np.clip(0.75 + 0.4 * _noise1(p[:, 0] + 0.1 * i, 0.005, seed + 2), 0.3, 1.0)
        sides = 0.45 + 0.55 * smoothstep(0.0015, 0.006, x)
        reach = 0.0135 - 0.0015 * i
        amp = 0.0008 * (1.0 - 0.12 * i) * along * sides * smoothstep(reach + 0.003, reach, x)
        h += amp * crease(y - centre, 0.0010)
    return h * smoothstep(a.eye_inner[0] - 0.001, a.eye_inner[0] - 0.004, x)


def _bezier(p0: Array, p1: Array, p2: Array, n: int = 64) -> Array:
    t = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - t) ** 2 * p0 + 2 * (1 - t) * t * p1 + t**2 * p2


def _curve_distance(xy: Array, curve: Array) -> tuple[Array, Array]:
    """Signed distance (m) of points ``(N, 2)`` to a polyline ``(M, 2)`` (positive to the
    curve's right, i.e. lateral for a curve running down the subject's left cheek) and
    the curve parameter in [0, 1] of the nearest point."""
    seg_a, seg_b = curve[:-1], curve[1:]
    ab = seg_b - seg_a
    best = np.full(len(xy), np.inf)
    signed = np.zeros(len(xy))
    param = np.zeros(len(xy))
    for start in range(0, len(ab), 50):
        a, d = seg_a[start : start + 50], ab[start : start + 50]
        rel = xy[:, None, :] - a[None]
        t = np.clip((rel * d[None]).sum(-1) / (d * d).sum(-1)[None], 0.0, 1.0)
        off = rel - t[..., None] * d[None]
        dist = np.hypot(off[..., 0], off[..., 1])
        k = dist.argmin(axis=1)
        rows = np.arange(len(xy))
        near = dist[rows, k]
        better = near < best
        cross = d[k, 0] * off[rows, k, 1] - d[k, 1] * off[rows, k, 0]
        best = np.where(better, near, best)
        signed = np.where(better, np.sign(cross) * near, signed)
        param = np.where(better, (start + k + t[rows, k]) / len(ab), param)
    return signed, param


def nasolabial(p: Array, q: Array, a: Anchors) -> Array:
    """The fold from the nose wing past the mouth corner, deepened, with the cheek bunched
    over it on the lateral side (AU 10, 11, 12)."""
    p0 = np.array([a.alar[0] + 0.0062, a.alar[1] + 0.0035])
    p1 = np.array([a.mouth_corner[0] + 0.0065, 0.5 * (a.alar[1] + a.mouth_corner[1])])
    p2 = np.array([a.mouth_corner[0] + 0.0085, a.mouth_corner[1] - 0.013])
    d, s = _curve_distance(q[:, :2], _bezier(p0, p1, p2))
    d = d + 0.0003 * value_noise(p, 0.005, SEED + 500)
    # Zero before the curve's ends, where the nearest point jumps and the side flips.
    along = taper(s, 0.12, 0.62, 0.1) * (0.85 + 0.15 * _noise1(s, 0.2, SEED + 501))
    valley = crease(d, 0.0019)
    cheek = 0.6 * np.exp(-(((d - 0.0042) / 0.0028) ** 2))
    return 0.0016 * along * (valley + cheek)


def chin(p: Array, q: Array, a: Anchors) -> Array:
    """Dimpled skin over the chin boss, the boss pushed up and the mentolabial sulcus
    under the lower lip deepened (AU 17)."""
    x, y = q[:, 0], q[:, 1]
    boss_y = 0.5 * (a.chin[1] + a.lip_bottom[1]) - 0.008
    region = np.exp(-((x / 0.0125) ** 2 + ((y - boss_y) / 0.0095) ** 4))
    pits = _dimples(p[:, :2], 0.0034, SEED + 600)
    h = -0.00045 * region * pits
    h += 0.0007 * np.exp(-((x / 0.012) ** 2 + ((y - boss_y) / 0.009) ** 2))
    sulcus = a.lip_bottom[1] - 0.0075 + 0.010 * (x / 0.02) ** 2
    sulcus = sulcus + 0.0004 * _noise1(p[:, 0], 0.006, SEED + 610)
    h += 0.0008 * taper(x, -1.0, 0.013, 0.006) * crease(y - sulcus, 0.0017)
    return h


def _dimples(xy: Array, cell: float, seed: int) -> Array:
    """Pits ``(N,)`` in [0, 1] at jittered points of a ``cell`` grid (Worley F1), each its
    own depth, so the surface looks like orange peel rather than a lattice."""
    g = xy / cell + 1000.0
    base = np.floor(g).astype(np.int64)
    out = np.zeros(len(xy))
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            ix, iy = base[:, 0] + dx, base[:, 1] + dy
            zero = np.zeros_like(ix)
            jx = lattice_hash(ix, iy, zero, seed).astype(np.float64)
            jy = lattice_hash(ix, iy, zero + 1, seed).astype(np.float64)
            depth = 0.5 + 0.5 * lattice_hash(ix, iy, zero + 2, seed).astype(np.float64)
            dist2 = (g[:, 0] - ix - jx) ** 2 + (g[:, 1] - iy - jy) ** 2
            out = np.maximum(out, depth * np.exp(-dist2 / 0.09))
    return out


def lips(p: Array, q: Array, a: Anchors) -> Array:
    """Fine vertical lines across the red of both lips, leaning outward toward the corners,
    and some longer ones running up from the upper lip's border into the skin (AU 18, 22,
    23, 24 purse or press the lips)."""
    x, y = p[:, 0], p[:, 1]
    rel = y - a.stomion[1]
    upper = rel >= 0
    ax = np.abs(x)
    top = np.interp(ax, a.lip_upper_line[:, 0], a.lip_upper_line[:, 1]) - a.stomion[1]
    bottom = a.stomion[1] - np.interp(ax, a.lip_lower_line[:, 0], a.lip_lower_line[:, 1])
    height = np.maximum(np.where(upper, top, bottom), 0.002)
    v = np.abs(rel) / height  # 0 at the lips' meeting line, 1 at the red's border
    lean = 1.0 + 0.5 * np.abs(rel) / 0.01
    x0 = x / lean
    spacing = 0.0017
    h = np.zeros(len(p))
    first = np.floor(x0 / spacing).astype(np.int64)
    for k in (0, 1):
        idx = first + k
        zero = np.zeros_like(idx)

        def rand(j: int, idx: Array = idx, zero: Array = zero) -> Array:
            return lattice_hash(idx, zero + j, zero, SEED + 700).astype(np.float64)

        d = (x0 - (idx + 0.7 * (rand(0) - 0.5)) * spacing) * lean
        red = taper(v, 0.1 + 0.35 * rand(1), 0.5 + 0.45 * rand(2), 0.12)
        red = red * (0.25 + 0.75 * rand(3)) ** 2
        # Every few lines carries on above the upper lip's border into the skin.
        skin = (rand(4) > 0.7) * upper * taper(v, 1.1, 1.25 + 0.35 * rand(5), 0.12)
        h += (0.00028 * red + 0.00016 * skin) * crease(d, 0.00042)
    reach = smoothstep(a.mouth_corner[0] * 0.92, a.mouth_corner[0] * 0.7, ax)
    return h * reach


LAYER_HEIGHTS: dict[str, Callable[[Array, Array, Anchors], Array]] = {
    "forehead_medial": forehead_medial,
    "forehead_lateral": forehead_lateral,
    "glabella": glabella,
    "crow_feet": crow_feet,
    "lower_lid": lower_lid,
    "nose": nose,
    "nasolabial": nasolabial,
    "chin": chin,
    "lips": lips,
}
assert tuple(LAYER_HEIGHTS) == LAYERS, "bake and blend must list the same layers"


def layer_boxes(a: Anchors) -> dict[str, tuple[tuple[float, float], tuple[float, float]]]:
    """``(|x| range, y range)`` outside which each layer's height is exactly zero."""
    forehead_y = (a.brow_mid[1] + 0.005, 0.082)
    return {
        "forehead_medial": ((0.0, 0.032), forehead_y),
        "forehead_lateral": ((0.010, 0.070), forehead_y),
        "glabella": ((0.0, 0.025), (a.nasion[1] - 0.005, a.brow_inner[1] + 0.026)),
        "crow_feet": (
            (a.eye_outer[0] - 0.002, a.eye_outer[0] + 0.030),
            (a.eye_outer[1] - 0.020, a.eye_outer[1] + 0.016),
        ),
        "lower_lid": (
            (a.eye_inner[0] - 0.004, a.eye_outer[0] + 0.010),
            (a.lower_lid[1] - 0.016, a.lower_lid[1] + 0.004),
        ),
        "nose": ((0.0, 0.020), (a.nasion[1] - 0.030, a.nasion[1] + 0.006)),
        "nasolabial": (
            (a.alar[0] - 0.004, a.mouth_corner[0] + 0.022),
            (a.mouth_corner[1] - 0.030, a.alar[1] + 0.014),
        ),
        "chin": ((0.0, 0.030), (a.chin[1] - 0.030, a.lip_bottom[1] + 0.002)),
        "lips": ((0.0, a.mouth_corner[0] * 2.4), (a.lip_bottom[1] - 0.012, a.lip_top[1] + 0.012)),
    }


def _front(normals: Array, positions: Array) -> Array:
    """The face's front (these patterns never reach the sides of the head or the neck)."""
    return (normals[:, 2] > 0.05) & (positions[:, 2] > 0.03)


def bake_layers(
    positions: Array, faces: Array, uvs: Array, landmarks: dict, size: int
) -> dict[str, Array]:
    """Every layer's sparse offsets, the arrays :data:`FILE` holds (see the module doc)."""
    # Imported here: .mesh pulls in scipy.sparse, and a render imports this module for
    # LAYERS alone (pipeline.render.wrinkles).
    from . import mesh

    normals = mesh.vertex_normals(positions, faces)
    ts = bake.rasterize(uvs, faces, size, uv.outer_priority(positions, faces))
    p_all = ts.interpolate(faces, positions).astype(np.float64)
    n_all = ts.interpolate(faces, normals).astype(np.float64)
    n_all /= np.maximum(np.linalg.norm(n_all, axis=1, keepdims=True), 1e-12)
    dpdu = bake.triangle_dpdu(positions, faces, uvs)[ts.tri]
    a = anchors(positions, landmarks)
    out: dict[str, Array] = {"size": np.array([size], np.int64)}
    front = _front(n_all, p_all)
    for name, (xr, yr) in layer_boxes(a).items():
        ax = np.abs(p_all[:, 0])
        sel = (
            front & (ax >= xr[0]) & (ax <= xr[1]) & (p_all[:, 1] >= yr[0]) & (p_all[:, 1] <= yr[1])
        )
        sel = np.flatnonzero(sel)
        p, n = p_all[sel], n_all[sel]
        height = LAYER_HEIGHTS[name]
        grad = np.empty_like(p)
        for axis in range(3):
            e = np.zeros(3)
            e[axis] = STEP
            hi, lo = p + e, p - e
            grad[:, axis] = (height(hi, mirror(hi), a) - height(lo, mirror(lo), a)) / (2 * STEP)
        grad -= n * np.einsum("ij,ij->i", grad, n)[:, None]
        s, t = bake.tangent_frames(n, dpdu[sel])
        # Tilted normal n - grad in the (s, t, n) frame; texture value = (n + 1) / 2.
        delta = -0.5 * np.stack([np.einsum("ij,ij->i", grad, s), np.einsum("ij,ij->i", grad, t)], 1)
        keep = np.abs(delta).max(axis=1) >= MIN_DELTA
        texel = ts.rows[sel] * size + ts.cols[sel]
        order = np.argsort(texel[keep], kind="stable")
        out[f"{name}.index"] = texel[keep][order].astype(np.uint32)
        out[f"{name}.delta"] = delta[keep][order].astype(np.float16)
        left = smoothstep(-MIDLINE, MIDLINE, p[:, 0])
        out[f"{name}.left"] = left[keep][order].astype(np.float16)
    return out


def bake_asset(folder: str | Path) -> Path:
    """Bake ``wrinkles.npz`` for the asset in ``folder`` from its files; returns its path."""
    import trimesh
    from PIL import Image

    folder = Path(folder)
    skin = trimesh.load(folder / "skin.obj", process=False, maintain_order=True, force="mesh")
    positions = np.asarray(skin.vertices, np.float32)
    faces = np.asarray(skin.faces, np.uint32)
    uvs = np.asarray(skin.visual.uv, np.float32)
    landmarks = json.loads((folder / "landmarks.json").read_text())
    with Image.open(folder / "skin_normal.png") as image:
        size = image.size[0]
    path = folder / FILE
    arrays = bake_layers(positions, faces, uvs, landmarks, size)
    arrays["source"] = np.frombuffer(source_digest(folder).encode(), np.uint8)
    save_npz(path, arrays)
    return path


SOURCES = ("skin.obj", "landmarks.json")
"""The files a bake depends on (plus the normal map's size, which is in ``size``)."""


def source_digest(folder: str | Path) -> str:
    """SHA-256 of :data:`SOURCES`; ``wrinkles.npz`` keeps it as ``source`` so a skin
    re-built without re-baking is caught."""
    digest = hashlib.sha256()
    for name in SOURCES:
        digest.update((Path(folder) / name).read_bytes())
    return digest.hexdigest()

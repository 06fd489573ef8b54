"""Strand hair: scalp grooms, eyebrows and beards grown on a rig's rest skin, and posed.

Takes a rig (its rest skin, landmarks and channel weights), the config's ``head.hair``,
``head.brows`` and ``head.beard`` (``pipeline.config.person.Grooming``) and the person's
``IdentityParams``; gives ``Groom`` records: B-spline control points ``(N, K, 3)`` and
radii ``(N, K)`` per groom part, which ``pipeline.render.scene`` turns into Mitsuba
``bsplinecurve`` shapes with the ``hair`` BSDF. Everything is deterministic by seed.

Growth. Guide strands start at roots drawn on the scalp (the painted hairline's region,
``pipeline.assets.textures.hairline_mask``), leave the skin at the style's ``lift``
toward its flow (away from the crown's whorl, the parting, back, or to a gathering
point), bend under gravity with the style's stiffness, and slide over the head: a step
that would come closer to the skin than the strand's clearance is pushed back out along
the skin's normal (``SkinDistance``). Children are placed at their own roots and follow
their nearest guide's shape, pulled onto it toward the tips (clumping); curl (a helix),
wave (a planar sine) and frizz are offsets on top, and a last push keeps every control
point out of the rest skin. Strands are resampled to evenly spaced control points
(Mitsuba's B-splines assume so).

Posing (``pose``). Scalp strands move rigidly with the skull: the rotation and shift that
fit the frame's skull vertices (``Groom.anchors``: skin no channel moves) to their rest
(Kabsch), plus the root triangle's own motion faded out over ``ROOT_FOLLOW`` (a hairline
root rides the forehead a little). Brow and beard strands are bound to the skin triangle
they grow from, as the lashes are (``pipeline.face.attach``).

Units: metres, head space (``pipeline.conventions``). Strand counts are render counts, not
real ones: a real scalp has ~100,000 hairs; a groom draws ``strands`` of them with radii
scaled so that the hair covers what the real count would (coverage goes with count x
diameter), up to ``MAX_RADIUS``. ``docs/hair.md`` gives the measurements behind the radii,
densities and the BSDF's roughness.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pipeline.assets import mesh, textures
from pipeline.config.person import Grooming, IdentityParams
from pipeline.face import attach
from pipeline.face.records import Groom, Rig, frozen

REAL_SCALP_HAIRS = 100_000
"""Hairs on an adult scalp (Robbins 2012: about 100,000, 175-300 per cm^2)."""
SCALP_RADIUS = 35e-6
"""Metres: half a typical scalp hair's 50-100 um diameter (Robbins 2012)."""
BROW_RADIUS = 40e-6
BEARD_RADIUS = 55e-6
"""Brow and beard hairs are coarser than scalp hair (beard 100-150 um thick)."""
MAX_RADIUS = 1.6e-4
"""Render radius cap: thicker strands read as spaghetti at 512^2."""
TIP_RADIUS = 0.35
"""Tip radius over root radius: hairs taper."""
ROOT_INSET = 4e-4
"""Metres the first control point sits under the skin: the root is hidden, not glued on."""
ROOT_FOLLOW = 0.02
"""Metres of a scalp strand, from its root, that follow the skin before moving rigidly."""
ANCHORS = 400
"""Skull vertices the rigid fit of scalp hair uses."""
CENTRE = np.array([0.0, 0.01, -0.005])
"""Head-space centre the scalp's regions (top, sides, front, back) are seen from."""
WHORL = np.array([0.012, 0.095, -0.065])
"""The crown's whorl: natural short hair flows away from it."""


@dataclass(frozen=True)
class Style:
    """How a scalp groom grows (lengths and radii in metres, angles in radians).

    ``lengths`` are (top, sides, front, back); ``flow`` is ``whorl`` (away from the
    crown), ``part`` (away from a parting at ``part_x``, behind the crown straight back),
    ``back``, ``quiff`` (front hair up and back), ``out`` (straight out: coils) or
    ``gather`` (to ``GATHER``, then down as one tail); brows and beards pass their own
    first directions, and their ``flow`` only names them. ``clearance`` is the range of
    a strand's distance from the skin (volume); ``cut_y`` ends strands below that height.
    """

    strands: int
    lengths: tuple[float, float, float, float]
    points: int
    flow: str = "whorl"
    lift: float = 0.35
    gravity: float = 1.0
    stiffness: float = 0.05
    clearance: tuple[float, float] = (0.0015, 0.004)
    part_x: float = 0.0
    curl: tuple[float, float] = (0.0, 0.0)
    """(radius, period) of the helix; (0, 0): none."""
    wave: tuple[float, float] = (0.0, 0.0)
    """(amplitude, period) of the sine; (0, 0): none."""
    clump: float = 0.3
    frizz: float = 0.0
    cut_y: float | None = None
    guides: int = 600
    sweep: float = 0.6
    """How far the front's hair sweeps forward over the hairline (long hair would fall
    over the face)."""
    step: float = 0.004
    """Metres per growth step of a guide strand."""


GATHER = np.array([0.0, 0.035, -0.115])
"""Where a ponytail is tied: the back of the head, above the occiput."""
UNGATHERED = 0.2
"""Metres a ponytail's strand may grow without reaching the tie (it is then cut)."""
TAIL = np.array([0.0, -0.92, -0.39])
"""Direction a ponytail hangs from its tie (unit after normalising)."""

STYLES: dict[str, Style] = {
    "buzz": Style(16000, (0.004, 0.003, 0.004, 0.003), 4, lift=0.15, clearance=(3e-4, 8e-4)),
    "crew_cut": Style(20000, (0.018, 0.008, 0.022, 0.009), 5, lift=0.3, clearance=(8e-4, 3e-3)),
    "side_part": Style(
        30000,
        (0.07, 0.03, 0.08, 0.035),
        7,
        flow="part",
        part_x=0.03,
        lift=0.25,
        stiffness=0.06,
        clearance=(1e-3, 6e-3),
    ),
    "quiff": Style(
        26000,
        (0.06, 0.015, 0.09, 0.02),
        7,
        flow="quiff",
        lift=0.6,
        stiffness=0.12,
        gravity=0.4,
        clearance=(1e-3, 5e-3),
    ),
    "curly_short": Style(
        26000,
        (0.05, 0.035, 0.05, 0.04),
        14,
        lift=0.5,
        curl=(0.0025, 0.009),
        clearance=(1.5e-3, 7e-3),
        clump=0.5,
    ),
    "bob": Style(
        36000,
        (0.23, 0.20, 0.16, 0.21),
        12,
        flow="part",
        part_x=0.0,
        stiffness=0.05,
        clearance=(1.5e-3, 8e-3),
        cut_y=-0.095,
        sweep=0.25,
    ),
    "shoulder_straight": Style(
        40000,
        (0.34, 0.30, 0.26, 0.32),
        14,
        flow="part",
        part_x=0.02,
        stiffness=0.05,
        clearance=(1.5e-3, 8e-3),
        cut_y=-0.24,
        sweep=0.25,
    ),
    "long_straight": Style(
        40000,
        (0.50, 0.45, 0.40, 0.48),
        16,
        flow="part",
        part_x=0.0,
        stiffness=0.05,
        clearance=(1.5e-3, 8e-3),
        cut_y=-0.34,
        sweep=0.25,
    ),
    "long_wavy": Style(
        40000,
        (0.48, 0.44, 0.38, 0.46),
        30,
        flow="part",
        part_x=0.025,
        stiffness=0.05,
        wave=(0.007, 0.05),
        clearance=(2e-3, 1.2e-2),
        clump=0.45,
        cut_y=-0.32,
        sweep=0.25,
    ),
    "curly_long": Style(
        36000,
        (0.34, 0.30, 0.26, 0.32),
        40,
        flow="part",
        part_x=0.0,
        stiffness=0.06,
        curl=(0.006, 0.028),
        clearance=(3e-3, 1.8e-2),
        clump=0.6,
        frizz=0.001,
        cut_y=-0.24,
        sweep=0.25,
    ),
    "afro": Style(
        36000,
        (0.07, 0.06, 0.055, 0.06),
        26,
        flow="out",
        lift=1.2,
        gravity=0.1,
        stiffness=0.2,
        curl=(0.004, 0.008),
        clearance=(1e-3, 4e-3),
        clump=0.1,
        frizz=0.003,
    ),
    "ponytail": Style(
        36000,
        (0.36, 0.36, 0.36, 0.36),
        18,
        flow="gather",
        lift=0.1,
        stiffness=0.04,
        clearance=(8e-4, 2.5e-3),
        clump=0.5,
    ),
}
"""The scalp styles ``head.hair.style`` names (``pipeline.config.person.SCALP_STYLES``)."""

BEARDS: dict[str, tuple[int, float, int]] = {
    "stubble": (14000, 0.0015, 4),
    "moustache": (2500, 0.011, 5),
    "goatee": (4500, 0.014, 6),
    "full_beard": (14000, 0.022, 7),
}
"""Beard style -> (strands, length, control points per strand)."""
BROW_STRANDS = 420
"""Strands of one full brow (``brow_density`` 1); real brows have a few hundred hairs."""
BROW_LENGTH = (0.005, 0.009)
"""Metres: brow hairs at the brow's ends and at its middle."""


FAR = 0.03
"""Metres beyond which ``SkinDistance`` does not look for the skin (the search's cost)."""


class SkinDistance:
    """Signed distance to a skin from its nearest vertex: ``(p - v) . n_v`` with ``n_v``
    the vertex normal (positive outside). Close to exact within a few millimetres of the
    surface, which is where hair is pushed."""

    def __init__(self, positions: np.ndarray, faces: np.ndarray):
        from scipy.spatial import cKDTree

        self.positions = positions.astype(np.float64)
        self.normals = mesh.vertex_normals(self.positions, faces)
        self.tree = cKDTree(self.positions)

    def __call__(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(distance (...,), normal (..., 3))`` at points ``(..., 3)``; points farther
        than ``FAR`` from every vertex get ``+inf`` and a zero normal (they are out in the
        air: a strand never ends up that deep inside a head)."""
        flat = p.reshape(-1, 3)
        _, nearest = self.tree.query(flat, distance_upper_bound=FAR, workers=-1)
        near = nearest < len(self.positions)
        safe = np.where(near, nearest, 0)
        n = np.where(near[:, None], self.normals[safe], 0.0)
        d = np.einsum("pk,pk->p", flat - self.positions[safe], n)
        d = np.where(near, d, np.inf)
        return d.reshape(p.shape[:-1]), n.reshape(p.shape)

    def push_out(self, p: np.ndarray, clearance: np.ndarray | float) -> np.ndarray:
        """``p`` moved out along the normal wherever it is closer than ``clearance``."""
        d, n = self(p)
        short = np.where(np.isfinite(d), np.maximum(np.asarray(clearance) - d, 0.0), 0.0)
        return p + short[..., None] * n


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _tangent(v: np.ndarray, n: np.ndarray) -> np.ndarray:
    """``v`` projected onto the planes of normals ``n``, unit length."""
    return _unit(v - np.einsum("pk,pk->p", v, n)[:, None] * n)


def sample_surface(
    rng: np.random.Generator, positions: np.ndarray, faces: np.ndarray, weights: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` points on the triangles, by area times ``weights (F,)``: ``(face (n,),
    barycentrics (n, 3), points (n, 3))``."""
    a, b, c = (positions[faces[:, k]].astype(np.float64) for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1) * weights
    face = rng.choice(len(faces), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    bary = np.column_stack([1.0 - s, s * (1.0 - r2), s * r2])
    points = np.einsum("pk,pkj->pj", bary, positions[faces[face]].astype(np.float64))
    return face, bary, points


def _lengths(style: Style, roots: np.ndarray, scale: float) -> np.ndarray:
    """Each root's strand length from the style's (top, sides, front, back) lengths."""
    u = _unit(roots - CENTRE)
    top = np.clip(u[:, 1], 0.0, 1.0) ** 1.5
    rest = 1.0 - top
    side, front, back = np.abs(u[:, 0]), np.clip(u[:, 2], 0.0, 1.0), np.clip(-u[:, 2], 0.0, 1.0)
    total = np.maximum(side + front + back, 1e-9)
    top_l, side_l, front_l, back_l = style.lengths
    horizontal = (side * side_l + front * front_l + back * back_l) / total
    return scale * (top * top_l + rest * horizontal)


def _flow(style: Style, roots: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Unit tangent direction each root's hair first lies toward."""
    x, z = roots[:, 0], roots[:, 2]
    if style.flow == "whorl":
        away = roots - WHORL
        away[:, 1] -= 0.02  # and a little down: hair lies, it does not stand
        return _tangent(away, normals)
    if style.flow == "out":
        return _tangent(roots - CENTRE + 1e-3, normals)
    if style.flow == "gather":
        return _tangent(GATHER - roots, normals)
    if style.flow == "back":
        return _tangent(np.tile([0.0, -0.4, -1.0], (len(roots), 1)), normals)
    side = np.where(x >= style.part_x, 1.0, -1.0)
    lateral = np.column_stack([side, -0.3 * np.ones_like(x), -0.35 * np.ones_like(x)])
    behind = np.column_stack([0.3 * np.sign(x), -0.5 * np.ones_like(x), -np.ones_like(x)])
    w = np.clip((-z - 0.02) / 0.04, 0.0, 1.0)[:, None]  # behind the crown: straight back
    flow = (1.0 - w) * lateral + w * behind
    # The front sweeps forward over the hairline as it goes sideways, covering it.
    flow[:, 2] += style.sweep * np.clip((z - 0.05) / 0.03, 0.0, 1.0)
    if style.flow == "quiff":
        front = np.clip((z - 0.04) / 0.04, 0.0, 1.0)[:, None]
        flow = (1.0 - front) * flow + front * np.array([0.0, 1.0, -0.6])
    return _tangent(flow, normals)


def grow(
    style: Style,
    roots: np.ndarray,
    normals: np.ndarray,
    flow: np.ndarray,
    lengths: np.ndarray,
    clearance: np.ndarray,
    distance: SkinDistance,
) -> np.ndarray:
    """Guide polylines ``(G, M, 3)`` at ``style.step`` spacing (points past a strand's
    length repeat its end). See the module docstring."""
    step_length = style.step
    n_steps = int(np.ceil(lengths.max() / step_length)) + 1
    d = _unit(np.cos(style.lift) * flow + np.sin(style.lift) * normals)
    p = roots.copy()
    out = np.empty((len(roots), n_steps, 3))
    out[:, 0] = p
    down = np.array([0.0, -1.0, 0.0])
    gathered = np.zeros(len(roots), bool)
    tail = _unit(TAIL)
    n = normals
    for i in range(1, n_steps):
        s = i * step_length
        alive = s <= lengths + 1e-9
        bend = step_length / style.stiffness
        pull = style.gravity * down
        if style.flow == "gather":
            to_tie = GATHER - p
            gathered |= np.linalg.norm(to_tie, axis=1) < 0.012
            steer = np.where(gathered[:, None], tail + 0.3 * _unit(GATHER + 0.05 * tail - p), 0.0)
            # Combed over the head to the tie, not through it: along the skin's tangent.
            combed = _tangent(to_tie, n) if n.any() else _unit(to_tie)
            d = _unit(np.where(gathered[:, None], d + 0.5 * (steer - d), d + 0.8 * bend * combed))
            pull = np.where(gathered[:, None], pull, 0.0)
        d = _unit(d + bend * pull)
        step = p + step_length * d
        dist, near_n = distance(step)
        n = np.where(np.isfinite(dist)[:, None], near_n, n)
        short = np.where(np.isfinite(dist), np.maximum(clearance - dist, 0.0), 0.0)
        step = step + short[:, None] * near_n
        # Slide, do not dig: a pushed strand loses the direction's inward part.
        inward = np.minimum(np.einsum("pk,pk->p", d, near_n), 0.0) * (short > 0)
        d = _unit(d - inward[:, None] * near_n)
        if style.cut_y is not None:
            alive &= step[:, 1] > style.cut_y
        if style.flow == "gather":  # a strand that misses the tie ends short of it
            alive &= gathered | (s < UNGATHERED)
        p = np.where(alive[:, None], step, p)
        out[:, i] = p
    return out


def _resample(polylines: np.ndarray, lengths: np.ndarray, points: int, step: float) -> np.ndarray:
    """``(N, points, 3)`` evenly spaced along each polyline's first ``lengths`` metres
    (its points ``step`` apart)."""
    t = np.linspace(0.0, 1.0, points)[None] * (lengths[:, None] / step)
    t = np.minimum(t, polylines.shape[1] - 1.0)
    lo = np.floor(t).astype(np.int64)
    hi = np.minimum(lo + 1, polylines.shape[1] - 1)
    f = (t - lo)[..., None]
    rows = np.arange(len(polylines))[:, None]
    return (1.0 - f) * polylines[rows, lo] + f * polylines[rows, hi]


def _frames(strands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors ``(N, K, 3)`` across each strand's tangent."""
    tangent = np.gradient(strands, axis=1)
    tangent = _unit(tangent)
    ref = np.where(np.abs(tangent[..., 1:2]) < 0.9, [0.0, 1.0, 0.0], [1.0, 0.0, 0.0])
    u = _unit(np.cross(tangent, ref))
    return u, np.cross(tangent, u)


def _strand_length(strands: np.ndarray) -> np.ndarray:
    """Arc length ``(N, K)`` from each strand's root."""
    seg = np.linalg.norm(np.diff(strands, axis=1), axis=2)
    return np.concatenate([np.zeros((len(strands), 1)), np.cumsum(seg, axis=1)], axis=1)


def _offsets(style: Style, strands: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Curl, wave and frizz offsets ``(N, K, 3)``, growing in from the root."""
    s = _strand_length(strands)
    u, v = _frames(strands)
    out = np.zeros_like(strands)
    n = len(strands)
    radius, period = style.curl
    if radius > 0:
        phase = rng.uniform(0, 2 * np.pi, n)[:, None]
        scale = rng.uniform(0.8, 1.2, n)[:, None]
        theta = 2 * np.pi * s / (period * scale) + phase
        grow_in = np.clip(s / period, 0.0, 1.0)[..., None]
        out += grow_in * radius * (np.cos(theta)[..., None] * u + np.sin(theta)[..., None] * v)
    amplitude, period = style.wave
    if amplitude > 0:
        phase = rng.uniform(0, 2 * np.pi, n)[:, None]
        grow_in = np.clip(s / period, 0.0, 1.0)[..., None]
        out += grow_in * amplitude * np.sin(2 * np.pi * s / period + phase)[..., None] * u
    if style.frizz > 0:
        tip = (s / np.maximum(s[:, -1:], 1e-9))[..., None]
        out += style.frizz * tip * rng.normal(size=strands.shape)
    return out


def _tapered(base: float, n: int, k: int) -> np.ndarray:
    """Radii ``(n, k)`` from ``base`` at the root to ``TIP_RADIUS * base`` at the tip."""
    t = np.linspace(0.0, 1.0, k)
    return np.tile(base * (1.0 - (1.0 - TIP_RADIUS) * t**2), (n, 1))


def scalp(
    the_rig: Rig, style_name: str, seed: int, length: float, density: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A scalp groom on the rig's rest skin: ``(strands (N, K, 3), radii (N, K), root
    faces (N,), root barycentrics (N, 3))``."""
    style = STYLES[style_name]
    n = max(int(round(style.strands * density)), 1)
    # Full density up to the painted hairline's middle: a hairline is a sharp edge.
    roots = np.clip(2.5 * scalp_weights(the_rig), 0.0, 1.0)
    grown = _strands(
        the_rig,
        style,
        np.random.default_rng(seed),
        roots,
        n,
        lambda roots: _lengths(style, roots, length),
        lambda roots, normals: _flow(style, roots, normals),
    )
    radius = min(SCALP_RADIUS * REAL_SCALP_HAIRS / n, MAX_RADIUS)
    return grown[0], _tapered(radius, n, style.points), grown[1], grown[2]


def _strands(
    the_rig: Rig,
    style: Style,
    rng: np.random.Generator,
    vertex_weights: np.ndarray,
    n: int,
    length_of,
    flow_of,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` strands of ``style`` rooted by area times ``vertex_weights (V,)`` (a face
    takes its corners' least): ``(strands (n, K, 3), root faces (n,), barycentrics
    (n, 3))``. ``length_of(roots)`` and ``flow_of(roots, normals)`` give each root's
    length and first direction (see ``grow``)."""
    from scipy.spatial import cKDTree

    skin = the_rig.skin
    positions, faces = skin.positions.astype(np.float64), skin.faces.astype(np.int64)
    distance = _distance(the_rig)
    face, bary, roots = sample_surface(rng, positions, faces, vertex_weights[faces].min(axis=1), n)
    normals = distance(roots)[1]
    lengths = length_of(roots) * rng.uniform(0.9, 1.1, n)
    lo, hi = style.clearance
    # The top's hair lies over the sides': clearance grows with height on the head.
    clearance = rng.uniform(lo, hi, n) * (0.7 + 0.6 * np.clip(_unit(roots - CENTRE)[:, 1], 0, 1))
    guide = np.sort(rng.choice(n, size=min(style.guides, n), replace=False))
    flow = flow_of(roots[guide], normals[guide])
    guides = grow(
        style, roots[guide], normals[guide], flow, lengths[guide] * 1.15, clearance[guide], distance
    )
    nearest = cKDTree(roots[guide]).query(roots)[1]
    k = style.points
    t = np.linspace(0.0, 1.0, k)[None, :, None]
    strands = _resample(guides[nearest], lengths, k, style.step)
    strands = strands + (roots - roots[guide[nearest]])[:, None] * (1.0 - style.clump * t**1.5)
    strands = strands + _offsets(style, strands, rng)
    # Only points whose guide passes near the skin can be in it: a child is its guide
    # shifted by less than the guides' spacing (plus curl), far less than ``FAR``.
    guide_gap = distance(_resample(guides, lengths[guide] * 1.15, k, style.step))[0]
    near = guide_gap[nearest] < FAR
    want = clearance[:, None] * np.clip(t[..., 0] * 8, 0.3, 1.0)
    strands[near] = distance.push_out(strands[near], want[near])
    strands[:, 0] = roots - ROOT_INSET * normals
    strands = _evened(strands)
    # Evening slides points toward the sunken root; the first ones may dip under again.
    strands[:, 1:][near[:, 1:]] = distance.push_out(strands[:, 1:][near[:, 1:]], min(lo, 2e-4))
    return strands, face, bary


_DISTANCES: dict[str, SkinDistance] = {}


def _distance(the_rig: Rig) -> SkinDistance:
    """The rig's rest skin's ``SkinDistance``, cached per rig (its asset hash)."""
    key = the_rig.asset_hash
    if key not in _DISTANCES:
        if len(_DISTANCES) > 4:
            _DISTANCES.pop(next(iter(_DISTANCES)))
        _DISTANCES[key] = SkinDistance(the_rig.skin.positions, the_rig.skin.faces)
    return _DISTANCES[key]


def _evened(strands: np.ndarray) -> np.ndarray:
    """Control points moved to even arc-length spacing along each strand."""
    s = _strand_length(strands)
    k = strands.shape[1]
    total = np.maximum(s[:, -1], 1e-12)
    targets = np.linspace(0.0, 1.0, k)[None] * total[:, None]
    out = np.empty_like(strands)
    for axis in range(3):
        out[..., axis] = [
            np.interp(tg, si, st) for tg, si, st in zip(targets, s, strands[..., axis], strict=True)
        ]
    return out


def scalp_weights(the_rig: Rig) -> np.ndarray:
    """``(V,)`` in [0, 1]: how much each rest skin vertex is scalp (the painted hairline)."""
    seed = int(the_rig.metadata.get("build", {}).get("seed", 0))
    return textures.hairline_mask(the_rig.skin.positions.astype(np.float32), seed)


BROW_STYLE = Style(
    BROW_STRANDS,
    (0.0, 0.0, 0.0, 0.0),
    5,
    flow="brow",
    lift=0.45,
    gravity=0.0,
    stiffness=0.012,
    clearance=(1.5e-4, 4e-4),
    clump=0.0,
    guides=100_000,
    step=0.0015,
)
"""Brow hairs: short, lifted off the skin, then lying onto it (stiffness bends them)."""


def _brow_lines(the_rig: Rig) -> list[tuple[int, np.ndarray]]:
    """Each brow's iBUG points (17-21 right, 22-26 left) ordered inner to outer, with
    its side (+1 the subject's left)."""
    p = the_rig.skin.positions.astype(np.float64)
    ibug = the_rig.landmarks["ibug68"]
    out = []
    for ids in (range(17, 22), range(22, 27)):
        line = p[[ibug[i] for i in ids]]
        line = line[np.argsort(np.abs(line[:, 0]))]
        out.append((1 if line[:, 0].mean() > 0 else -1, line))
    return out


def _along(points: np.ndarray, line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(s in [0, 1] along the polyline from its first point, height above it)`` of
    points, in the frontal (x, y) plane."""
    xs = np.abs(line[:, 0])
    s = np.clip((np.abs(points[:, 0]) - xs[0]) / (xs[-1] - xs[0]), -1.0, 2.0)
    height = points[:, 1] - np.interp(np.abs(points[:, 0]), xs, line[:, 1])
    return s, height


def brow_shape(s: np.ndarray, height: np.ndarray, density: float) -> np.ndarray:
    """Root density of a brow at ``s`` (inner 0 to outer 1) and ``height`` (m) above the
    iBUG line: a band thick at the head (8 mm), thin at the tail (3 mm), centred a little
    above the landmarks, narrower for ``density`` below 1."""
    thick = (0.0085 * (1.0 - s) + 0.0032 * s) * np.clip(0.55 + 0.45 * density, 0.4, 1.2)
    centre = 0.0012 - 0.001 * s
    band = np.exp(-(((height - centre) / (0.5 * thick)) ** 4))
    inside = np.clip((s + 0.04) / 0.08, 0, 1) * np.clip((1.04 - s) / 0.08, 0, 1)
    return band * inside


def brows(the_rig: Rig, seed: int, density: float) -> tuple[np.ndarray, ...]:
    """Both brows' strands: ``(strands, radii, root faces, barycentrics, sides)``."""
    rng = np.random.default_rng(seed + 101)
    positions = the_rig.skin.positions.astype(np.float64)
    distance = _distance(the_rig)
    front = distance.normals[:, 2] > 0.2
    out = []
    for side, line in _brow_lines(the_rig):
        s, height = _along(positions, line)
        weights = brow_shape(s, height, density) * front * (np.sign(positions[:, 0]) == side)
        n = max(int(round(BROW_STRANDS * density)), 8)

        def lengths(roots: np.ndarray, line=line) -> np.ndarray:
            t = np.clip(_along(roots, line)[0], 0.0, 1.0)
            return np.interp(t, [0.0, 0.35, 1.0], [BROW_LENGTH[0], BROW_LENGTH[1], BROW_LENGTH[0]])

        def flow(roots: np.ndarray, normals: np.ndarray, line=line, side=side) -> np.ndarray:
            t = np.clip(_along(roots, line)[0], 0.0, 1.0)
            angle = np.radians(np.interp(t, [0.0, 0.12, 0.35, 0.7, 1.0], [80, 62, 22, 2, -14]))
            angle = angle + rng.normal(0.0, np.radians(7), len(t))
            return _tangent(
                np.column_stack([side * np.cos(angle), np.sin(angle), np.zeros_like(t)]), normals
            )

        strands, face, bary = _strands(the_rig, BROW_STYLE, rng, weights, n, lengths, flow)
        out.append((strands, face, bary, np.full(n, side, np.int8)))
    strands = np.concatenate([o[0] for o in out])
    radius = BROW_RADIUS * (0.8 + 0.2 * min(density, 1.5))
    return (
        strands,
        _tapered(radius, len(strands), BROW_STYLE.points),
        np.concatenate([o[1] for o in out]),
        np.concatenate([o[2] for o in out]),
        np.concatenate([o[3] for o in out]),
    )


def beard_weights(the_rig: Rig, style_name: str) -> np.ndarray:
    """``(V,)`` in [0, 1]: where a beard style grows on the rest skin."""
    from pipeline.face import appearance

    p = the_rig.skin.positions.astype(np.float64)
    regions = appearance.regions(the_rig, p)
    beard = regions["beard"]
    if style_name in ("stubble", "full_beard"):
        return beard
    x, y = np.abs(p[:, 0]), p[:, 1]
    named = {k: p[v] for k, v in the_rig.landmarks["named"].items()}
    mouth_y = 0.5 * (named["mouth_corner_left"][1] + named["mouth_corner_right"][1])
    half = 0.5 * abs(named["mouth_corner_left"][0] - named["mouth_corner_right"][0])
    lip_top = named["lip_upper_centre"][1]
    moustache = (
        beard
        * np.clip((y - lip_top + 0.001) / 0.002, 0, 1)
        * np.clip((half + 0.008 - x) / 0.003, 0, 1)
    )
    moustache = np.maximum(
        moustache,
        beard
        * np.clip((y - mouth_y) / 0.002, 0, 1)
        * np.clip((half + 0.006 - x) / 0.002, 0, 1)
        * np.clip((x - half + 0.001) / 0.002, 0, 1),
    )
    if style_name == "moustache":
        return moustache
    chin = (
        beard
        * np.clip((named["lip_lower_centre"][1] - 0.006 - y) / 0.003, 0, 1)
        * np.clip((half + 0.004 - x) / 0.003, 0, 1)
    )
    return np.maximum(moustache, chin)


def beard(the_rig: Rig, style_name: str, seed: int, length: float, density: float):
    """A beard's strands: ``(strands, radii, root faces, barycentrics)``."""
    n_strands, beard_length, points = BEARDS[style_name]
    style = Style(
        n_strands,
        (beard_length,) * 4,
        points,
        flow="down",
        lift=0.5,
        gravity=1.0,
        stiffness=0.02 + 2.0 * beard_length,
        clearance=(3e-4, 1.5e-3 + 0.1 * beard_length),
        clump=0.35,
        frizz=0.0004 * (beard_length > 0.005),
        guides=800,
        step=min(0.002, beard_length / 3),
    )
    n = max(int(round(n_strands * density)), 8)

    def flow(roots: np.ndarray, normals: np.ndarray) -> np.ndarray:
        down = np.column_stack(
            [0.25 * np.sign(roots[:, 0]), -np.ones(len(roots)), np.zeros(len(roots))]
        )
        return _tangent(down, normals)

    strands, face, bary = _strands(
        the_rig,
        style,
        np.random.default_rng(seed + 202),
        beard_weights(the_rig, style_name),
        n,
        lambda roots: np.full(len(roots), beard_length * length),
        flow,
    )
    return strands, _tapered(BEARD_RADIUS, n, points), face, bary


def grooms(the_rig: Rig, grooming: Grooming, params: IdentityParams) -> tuple[Groom, ...]:
    """The rig's strand shapes for ``grooming`` and the person ``params``: scalp hair,
    brows and beard, each split into its pigmented strands and its grey ones
    (``params.hair_grey`` of them, drawn per strand)."""
    out: list[Groom] = []
    faces = the_rig.skin.faces.astype(np.int64)
    rng = np.random.default_rng(grooming.seed + 303)
    if grooming.hair != "none":
        strands, radii, face, bary = scalp(
            the_rig, grooming.hair, grooming.seed, grooming.length, grooming.density
        )
        out += _split(the_rig, "hair", "scalp", strands, radii, faces[face], bary, params, rng)
    if grooming.brows == "strands":
        density = params.brow_density * grooming.brow_density
        strands, radii, face, bary, _ = brows(the_rig, grooming.seed, density)
        out += _split(the_rig, "brows", "brows", strands, radii, faces[face], bary, params, rng)
    if grooming.beard != "none":
        strands, radii, face, bary = beard(
            the_rig, grooming.beard, grooming.seed, grooming.beard_length, grooming.beard_density
        )
        out += _split(the_rig, "beard", "beard", strands, radii, faces[face], bary, params, rng)
    return tuple(out)


def _split(
    the_rig: Rig,
    name: str,
    kind: str,
    strands: np.ndarray,
    radii: np.ndarray,
    root_vertices: np.ndarray,
    bary: np.ndarray,
    params: IdentityParams,
    rng: np.random.Generator,
) -> list[Groom]:
    """The pigmented and the grey strands as two grooms (a ``hair`` BSDF has one
    pigment), the empty one left out."""
    grey = rng.random(len(strands)) < params.hair_grey
    out = []
    for suffix, pick, (eu, pheo) in (
        ("", ~grey, (params.hair_eumelanin, params.hair_pheomelanin)),
        ("_grey", grey, GREY_MELANIN),
    ):
        if pick.any():
            out.append(
                _groom(
                    the_rig,
                    name + suffix,
                    kind,
                    strands[pick],
                    radii[pick],
                    root_vertices[pick],
                    bary[pick],
                    eu,
                    pheo,
                )
            )
    return out


GREY_MELANIN = (0.02, 0.01)
"""Eumelanin and pheomelanin of a white hair (a trace: keratin is faintly yellow)."""


def _groom(
    the_rig: Rig,
    name: str,
    kind: str,
    strands: np.ndarray,
    radii: np.ndarray,
    root_vertices: np.ndarray,
    bary: np.ndarray,
    eumelanin: float,
    pheomelanin: float,
) -> Groom:
    """A ``Groom`` whose rest points are exactly what ``pose`` gives on the rest skin."""
    skin = the_rig.skin.positions.astype(np.float64)
    corners = skin[root_vertices]
    bary = bary.astype(np.float32)  # as stored: the rest pose reproduces ``root`` exactly
    root = np.einsum("nk,nkj->nj", bary.astype(np.float64), corners)
    n, k = strands.shape[:2]
    if kind == "scalp":
        offsets = np.zeros((n, k, 3), np.float32)
        follow = np.clip(1.0 - _strand_length(strands).mean(0) / ROOT_FOLLOW, 0.0, 1.0)
        anchors = skull_anchors(the_rig)
    else:
        turn = attach.frames(corners[:, 0], corners[:, 1], corners[:, 2])  # (N, 3, 3)
        offsets = np.einsum("nji,nkj->nki", turn, strands - root[:, None])
        follow, anchors = np.zeros(k), np.zeros(0, np.int64)
    groom = Groom(
        name=name,
        kind=kind,
        points=frozen(strands.astype(np.float32)),
        radii=frozen(radii.astype(np.float32)),
        root_vertices=frozen(root_vertices.astype(np.int64)),
        root_bary=frozen(bary.astype(np.float32)),
        offsets=frozen(offsets.astype(np.float32)),
        follow=frozen(follow.astype(np.float32)),
        anchors=frozen(anchors),
        anchor_rest=frozen(skin[anchors]),
        root_rest=frozen(root),
        eumelanin=float(eumelanin),
        pheomelanin=float(pheomelanin),
        sides=frozen(np.where(root[:, 0] >= 0, 1, -1).astype(np.int8)),
    )
    if kind == "scalp":
        return groom
    rest = pose(groom, the_rig.skin.positions[None], the_rig.skin.faces, [_distance(the_rig)])[0]
    return dataclasses.replace(groom, points=frozen(rest.reshape(n, k, 3)))


def skull_anchors(the_rig: Rig) -> np.ndarray:
    """Up to ``ANCHORS`` scalp vertices that no channel moves: the skull's."""
    still = the_rig.channel_weights().sum(axis=0) == 0
    ids = np.flatnonzero(still & (scalp_weights(the_rig) > 0.5))
    if len(ids) < 3:
        ids = np.flatnonzero(still)
    step = max(len(ids) // ANCHORS, 1)
    return ids[::step][:ANCHORS].astype(np.int64)


def rigid_fit(rest: np.ndarray, posed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations ``(T, 3, 3)`` and shifts ``(T, 3)`` taking ``rest (A, 3)`` closest to
    ``posed (T, A, 3)`` (Kabsch); exactly the identity for a frame equal to ``rest``."""
    rest = rest.astype(np.float64)
    posed = posed.astype(np.float64)
    t_count = len(posed)
    rotations = np.tile(np.eye(3), (t_count, 1, 1))
    shifts = np.zeros((t_count, 3))
    centre = rest.mean(0)
    for t in range(t_count):
        if np.array_equal(posed[t], rest):
            continue
        moved = posed[t].mean(0)
        h = (rest - centre).T @ (posed[t] - moved)
        u, _, vt = np.linalg.svd(h)
        d = np.sign(np.linalg.det(vt.T @ u.T))
        r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
        rotations[t], shifts[t] = r, moved - r @ centre
    return rotations, shifts


def posed_distances(skin: np.ndarray, faces: np.ndarray) -> list[SkinDistance]:
    """A ``SkinDistance`` of each posed skin ``(T, V, 3)``."""
    return [SkinDistance(frame, faces) for frame in skin]


BOUND_CLEARANCE = 1.5e-4
"""Metres a posed brow or beard point keeps off the posed skin."""


def pose(
    groom: Groom,
    skin: np.ndarray,
    faces: np.ndarray,
    distances: Sequence[SkinDistance] | None = None,
) -> np.ndarray:
    """Posed control points ``(T, N * K, 3) float32`` on skin poses ``(T, V, 3)`` (the
    skin's ``faces`` give its normals). Bound grooms are kept out of each posed skin,
    by ``distances`` (one a frame; built here without them)."""
    n, k = groom.shape
    corners = skin.astype(np.float64)[:, groom.root_vertices]  # (T, N, 3, 3)
    root = np.einsum("nk,tnkj->tnj", groom.root_bary.astype(np.float64), corners)
    out = np.empty((len(skin), n * k, 3), np.float32)
    if groom.kind != "scalp":
        turn = attach.frames(corners[:, :, 0], corners[:, :, 1], corners[:, :, 2])
        if distances is None:
            distances = posed_distances(skin, faces)
        for t in range(len(skin)):
            placed = root[t][:, None] + np.einsum("nij,nkj->nki", turn[t], groom.offsets)
            # A strand turns with its root triangle; the skin it lies along may not (the
            # chin's triangles swing toward the neck as the jaw opens): keep it out.
            placed[:, 1:] = distances[t].push_out(placed[:, 1:], BOUND_CLEARANCE)
            out[t] = placed.reshape(-1, 3)
        return out
    rotations, shifts = rigid_fit(groom.anchor_rest, skin[:, groom.anchors])
    points = groom.points.astype(np.float64)
    rest_root = groom.root_rest
    follow = groom.follow.astype(np.float64)[None, :, None]
    for t in range(len(skin)):
        r, shift = rotations[t], shifts[t]
        moved = points @ r.T + shift
        lag = root[t] - (rest_root @ r.T + shift)
        out[t] = (moved + follow * lag[:, None]).reshape(-1, 3)
    return out


def penetration(groom: Groom, points: np.ndarray, skin: np.ndarray, faces: np.ndarray) -> dict:
    """How deep a posed groom's control points ``(N * K, 3)`` lie inside the posed skin
    ``(V, 3)``, its root points left out (they sit ``ROOT_INSET`` under it on purpose):
    ``{"points", "inside", "max_depth_mm"}``."""
    n, k = groom.shape
    tips = points.reshape(n, k, 3)[:, 1:].reshape(-1, 3).astype(np.float64)
    d = SkinDistance(skin, faces)(tips)[0]
    inside = d < 0
    depth = float(-d[inside].min()) * 1e3 if inside.any() else 0.0
    return {"points": int(len(tips)), "inside": int(inside.sum()), "max_depth_mm": depth}


def groomed(the_rig: Rig, grooming: Grooming, params: IdentityParams) -> Rig:
    """``the_rig`` with the strands of ``grooming`` on the person ``params`` (the rig
    itself for a bare groom); ``asset_hash`` gains the groom."""
    if grooming.is_bare:
        return the_rig
    digest = hashlib.sha256(f"{the_rig.asset_hash}|{grooming!r}".encode()).hexdigest()[:16]
    images = dict(the_rig.images)
    if grooming.hair != "none":
        images["skin_albedo"] = shaded_scalp(the_rig)
    return dataclasses.replace(
        the_rig, grooms=grooms(the_rig, grooming, params), asset_hash=digest, images=images
    )


SCALP_SHADE = 0.3
"""Albedo factor of the painted scalp under strand hair: seen between strands, a scalp
under hair is in their shadow, and the painted crop would show through as a cap."""


def shaded_scalp(the_rig: Rig) -> np.ndarray:
    """The rig's skin albedo ``(H, W, 3)`` with the scalp (``scalp_weights``' region)
    darkened to ``SCALP_SHADE``."""
    from pipeline.face import appearance, identity

    albedo = the_rig.images.get("skin_albedo")
    if albedo is None:
        albedo = identity.linear_image(the_rig.textures["skin_albedo"])
    points = appearance.texel_points(the_rig)
    covered = np.isfinite(points[..., 0])
    seed = int(the_rig.metadata.get("build", {}).get("seed", 0))
    flat = np.where(covered[..., None], points, 0.0).reshape(-1, 3).astype(np.float32)
    scalp_texels = np.where(covered, textures.hairline_mask(flat, seed).reshape(covered.shape), 0)
    # The texel-point map to the albedo's size (the mask is smooth: nearest texel).
    rows = np.arange(albedo.shape[0]) * scalp_texels.shape[0] // albedo.shape[0]
    cols = np.arange(albedo.shape[1]) * scalp_texels.shape[1] // albedo.shape[1]
    scalp_texels = scalp_texels[rows][:, cols][..., None]
    shaded = albedo * (1.0 - (1.0 - SCALP_SHADE) * scalp_texels)
    return frozen(shaded.astype(np.float32))


def apply(the_rig: Rig, poses):
    """``poses`` (a ``deform.Poses``) with every groom of the rig posed on its skin."""
    if not the_rig.grooms:
        return poses
    parts = dict(poses.parts)
    faces = the_rig.skin.faces
    # One search structure a frame, shared by every bound groom (brows, beard, greys).
    bound = any(g.kind != "scalp" for g in the_rig.grooms)
    distances = posed_distances(poses.skin, faces) if bound else None
    for groom in the_rig.grooms:
        parts[groom.name] = pose(groom, poses.skin, faces, distances)
    return dataclasses.replace(poses, parts=parts)

"""MakeHuman's identity space on the head: target weights of a person, and the skin
offsets they give (from the asset's ``people.npz``, ``pipeline.assets.people``).

Macro weights, as MakeHuman's macro modifiers blend them: with ``g_female = 1 - sex``,
``g_male = sex``; the age knots ``a_child, a_young, a_old`` linear in years between 11,
25 and 90 (``a_young = 1`` at 25); the ancestry weights ``r`` (sum 1); and muscle and
weight each over ``min, average, max`` (``m_min = max(0, 1 - 2 m)``, ``m_max = max(0,
2 m - 1)``, ``m_average = 1 - m_min - m_max``), target

    ``{race}-{gender}-{age}``                            weighs  r * g * a
    ``universal-{gender}-{age}-{m}muscle-{w}weight``     weighs  g * a * m * w

and a local target its own weight. The asset's head is the person :data:`REFERENCE`
describes (``IdentityParams``' defaults): a person's skin moves by
``sum_t (w_t(person) - w_t(reference)) D_t``, the targets' deltas ``D_t`` carried onto
the skin through the registration's barycentrics. From that, the rigid motion of the
skull (MakeHuman's heads also move as its bodies change height and posture) is removed
(Kabsch, weighted to the upper head), and the offset fades out down the neck.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.config.parse_head import people_targets
from pipeline.config.person import ANCESTRIES, BASE, IdentityParams
from pipeline.errors import AssetError

FILE = "people.npz"
REFERENCE = BASE
"""The asset's own head in MakeHuman's terms: a man of 25, caucasian, average build."""
AGE_KNOTS = (("child", 11.0), ("young", 25.0), ("old", 90.0))
"""MakeHuman's age knots we use, in years."""
SKULL_BAND = (-0.05, 0.0)
"""Head-space heights (metres) over which the rigid fit's weight rises from 0 to 1."""
NECK_BAND = (-0.13, -0.04)
"""Head-space heights (metres) over which the skull's turn is undone from none (the neck)
to fully (the head)."""
NECK_FADE = (-0.17, -0.09)
"""Head-space heights (metres) over which the offsets fade in from 0: the neck keeps the
asset's shape. Below the jaw the skin's match on hm08 drifts onto its shoulders'
trapezius, whose macros move centimetres."""
NAPE_RAISE = 0.03
"""Metres the fade band rises toward the back of the neck (the nape matches hm08's
trapezius up to the hairline)."""
SMOOTHING_ROUNDS = 80
"""Neighbour-averaging rounds of the carried offsets (about 8 mm on the skin): hm08's
triangles are 5-10 mm across, and the closest point on them of two neighbouring skin
vertices can lie on two different facets, a step the averaging removes. The skin's lips
and lids are separate surfaces, so nothing is averaged across a slit."""


@dataclass(frozen=True)
class People:
    """``people.npz`` loaded: the skin's match on hm08 and every target's deltas."""

    corner: np.ndarray  # (V, 3) int64 head-local hm08 vertices
    bary: np.ndarray  # (V, 3) float64
    head_vertices: int
    targets: dict[str, tuple[np.ndarray, np.ndarray]]  # name -> (index, delta float64)


@functools.lru_cache(maxsize=4)
def load(folder: str) -> People | None:
    """The ``people.npz`` of an asset folder (None: the asset has none)."""
    path = Path(folder) / FILE
    if not path.is_file():
        return None
    with np.load(path) as data:
        names = bytes(data["targets"]).decode().split("\n")
        corner = data["corr.vertex"].astype(np.int64)
        targets = {
            n: (data[f"{n}.index"].astype(np.int64), data[f"{n}.delta"].astype(np.float64))
            for n in names
        }
        bary = data["corr.bary"].astype(np.float64)
        head_vertices = int(data["head_vertices"].reshape(-1)[0])
    return People(corner, bary, head_vertices, targets)


def target_names(folder: str) -> frozenset[str] | None:
    """The local target names of an asset's ``people.npz`` (None: it has none), read
    as the config's checks read them, without loading the targets."""
    return people_targets(folder) or None


def _age_weights(years: float) -> dict[str, float]:
    (n0, y0), (n1, y1), (n2, y2) = AGE_KNOTS
    if years <= y1:
        t = float(np.clip((years - y0) / (y1 - y0), 0.0, 1.0))
        return {n0: 1.0 - t, n1: t, n2: 0.0}
    t = float(np.clip((years - y1) / (y2 - y1), 0.0, 1.0))
    return {n0: 0.0, n1: 1.0 - t, n2: t}


def _three(value: float) -> dict[str, float]:
    low, high = max(0.0, 1.0 - 2.0 * value), max(0.0, 2.0 * value - 1.0)
    return {"min": low, "average": 1.0 - low - high, "max": high}


def macro_weights(params: IdentityParams) -> dict[str, float]:
    """Weight of every macro target for ``params`` (module docstring), zeros left out."""
    genders = {"female": 1.0 - params.sex, "male": params.sex}
    ages = _age_weights(params.age)
    out: dict[str, float] = {}
    for gender, g in genders.items():
        for age, a in ages.items():
            for race in ANCESTRIES:
                out[f"{race}-{gender}-{age}"] = getattr(params, race) * g * a
            for m_name, m in _three(params.muscle).items():
                for w_name, w in _three(params.weight).items():
                    name = f"universal-{gender}-{age}-{m_name}muscle-{w_name}weight"
                    out[name] = g * a * m * w
    return {k: v for k, v in out.items() if v != 0.0}


def target_weights(params: IdentityParams) -> dict[str, float]:
    """Macro and local target weights of ``params``."""
    return {**macro_weights(params), **dict(params.targets)}


def uses_targets(params: IdentityParams) -> bool:
    """Whether ``params`` differs from :data:`REFERENCE` in anything ``people.npz`` gives."""
    return target_weights(params) != target_weights(REFERENCE)


def _kabsch(x: np.ndarray, y: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(R, t)`` minimising ``sum w |R x + t - y|^2``."""
    w = w / w.sum()
    mx, my = w @ x, w @ y
    h = ((x - mx) * w[:, None]).T @ (y - my)
    u, _, vt = np.linalg.svd(h)
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))])
    r = vt.T @ d @ u.T
    return r, my - r @ mx


def skin_offsets(
    people: People, positions: np.ndarray, faces: np.ndarray, params: IdentityParams
) -> np.ndarray:
    """Skin displacement ``(V, 3) float64`` of ``params`` against the asset's head.

    Parameters
    ----------
    people : the asset's ``people.npz``; positions, faces : its base skin.
    """
    reference = target_weights(REFERENCE)
    weights = target_weights(params)
    if weights == reference:
        return np.zeros((len(positions), 3))
    head = np.zeros((people.head_vertices, 3))
    for name in sorted(set(weights) | set(reference)):
        change = weights.get(name, 0.0) - reference.get(name, 0.0)
        if change == 0.0:
            continue
        if name not in people.targets:
            raise AssetError(f"identity: the asset's people.npz has no target {name!r}")
        index, delta = people.targets[name]
        np.add.at(head, index, change * delta)
    offsets = np.einsum("vk,vkj->vj", people.bary, head[people.corner]).astype(np.float32)
    step = averaging(positions, faces)
    for _ in range(SMOOTHING_ROUNDS):
        offsets = step @ offsets
    offsets = offsets.astype(np.float64)
    p = np.asarray(positions, np.float64)
    lo, hi = SKULL_BAND
    skull = np.clip((p[:, 1] - lo) / (hi - lo), 0.0, 1.0)
    rotation, shift = _kabsch(p, p + offsets, skull)
    centre = (skull / skull.sum()) @ p
    moved_centre = rotation @ centre + shift
    # The whole head shifts back by the skull's move; its turn is undone only on the head
    # (the neck below keeps MakeHuman's own, else the nape would swing by centimetres).
    lo, hi = NECK_BAND
    head = np.clip((p[:, 1] - lo) / (hi - lo), 0.0, 1.0)[:, None]
    q = p + offsets - (moved_centre - centre)
    turned_back = (q - centre) @ rotation + centre  # row vectors: R^T (q - c) + c
    unmoved = head * turned_back + (1.0 - head) * q
    lo, hi = NECK_FADE
    behind = np.clip(-p[:, 2] / 0.05, 0.0, 1.0)  # the nape: 0 at the ears' plane, 1 behind
    fade = np.clip((p[:, 1] - lo - NAPE_RAISE * behind) / (hi - lo), 0.0, 1.0)
    return (unmoved - p) * fade[:, None]


_AVERAGING: dict[str, object] = {}


def averaging(positions: np.ndarray, faces: np.ndarray):
    """The sparse ``(V, V)`` step that averages a vertex field over each vertex and its
    neighbours, coincident vertices (UV seam copies) welded; cached per mesh."""
    import hashlib

    from scipy import sparse

    from pipeline.assets.mesh import welded_averaging

    digest = hashlib.sha256(np.ascontiguousarray(faces).tobytes())
    digest.update(np.ascontiguousarray(positions, np.float32).tobytes())
    key = digest.hexdigest()
    if key not in _AVERAGING:
        step, weld = welded_averaging(positions, faces)
        count = len(weld)
        spread = sparse.csr_matrix(
            (np.ones(count), (np.arange(count), weld)), (count, step.shape[0])
        )
        gather = sparse.diags(1.0 / np.asarray(spread.sum(0)).ravel()) @ spread.T
        _AVERAGING[key] = (spread @ step @ gather).tocsr().astype(np.float32)
    return _AVERAGING[key]


FOLD_COS = 0.0
"""A triangle whose normal turns more than 90 degrees from its base is flipped."""


def folded(positions: np.ndarray, moved: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``(F,) bool``: triangles of at least 0.5 mm^2 (at rest) whose normal turns more
    than 90 degrees from their rest normal once moved, i.e. flips (the decimated mesh's
    small slivers may turn further without a visible fold)."""
    from pipeline.assets.mesh import face_normals

    p = np.asarray(positions, np.float64)
    f = np.asarray(faces, np.int64)
    cross = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    sized = 0.5 * np.linalg.norm(cross, axis=1) > 0.5e-6
    turn = np.einsum("ij,ij->i", face_normals(p, f), face_normals(np.asarray(moved, np.float64), f))
    return sized & (turn < FOLD_COS)


UNFOLD_PASSES, UNFOLD_RINGS, UNFOLD_ROUNDS = 8, 4, 10


def unfold(positions: np.ndarray, faces: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """``offsets`` with every fold (``folded``) smoothed out: per pass ``k`` (from 1), the
    offsets within ``k UNFOLD_RINGS`` rings of a folded triangle are averaged
    ``UNFOLD_ROUNDS`` more times (the rest stay), until no fold is left or
    ``UNFOLD_PASSES`` passes are done. Where MakeHuman's head and ours differ most (under
    the chin, behind the ears) a blend of targets can compress the skin into a crease;
    elsewhere nothing changes. A fold that
    averaging cannot undo is then faded toward the asset's own shape (halved under a
    smooth bump around it, pass after pass)."""
    step = averaging(positions, faces)
    f = np.asarray(faces, np.int64)
    out = np.asarray(offsets, np.float64)

    def around(bad: np.ndarray, rings: int) -> np.ndarray:
        """A smooth bump over the folded triangles' vertices, ``rings`` rings wide."""
        region = np.zeros(len(out), np.float32)
        region[f[bad].ravel()] = 1.0
        for _ in range(rings):
            region = step @ region
        return region

    for attempt in range(UNFOLD_PASSES):
        bad = folded(positions, positions + out, f)
        if not bad.any():
            break
        region = around(bad, UNFOLD_RINGS * (1 + attempt))  # a wider patch each pass
        smooth = out.astype(np.float32)
        for _ in range(UNFOLD_ROUNDS):
            smooth = step @ smooth
        out = np.where((region > 0.0)[:, None], smooth.astype(np.float64), out)
    for _ in range(UNFOLD_PASSES):  # what averaging cannot undo fades toward the asset's
        bad = folded(positions, positions + out, f)
        if not bad.any():
            break
        region = around(bad, UNFOLD_RINGS * 4)
        out *= 1.0 - 0.5 * (region / region.max()).astype(np.float64)[:, None]
    return out


_NEAR: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def field_at(points: np.ndarray, skin: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """The skin's offsets carried to other points ``(N, 3)`` (teeth, mouth, muscle
    points): a Gaussian average (sigma 8 mm) over each point's 32 nearest skin vertices,
    so the inside of the head moves as the skin around it does. The neighbours and
    weights depend only on the base geometry and are cached."""
    import hashlib

    from scipy.spatial import cKDTree

    points = np.ascontiguousarray(points, np.float64)
    skin = np.ascontiguousarray(skin, np.float64)
    key = hashlib.sha256(points.tobytes() + skin.tobytes()).hexdigest()
    if key not in _NEAR:
        dist, near = cKDTree(skin).query(points, k=32)
        w = np.exp(-0.5 * (dist / 0.008) ** 2) + 1e-12
        _NEAR[key] = (near, w / w.sum(axis=1, keepdims=True))
    near, w = _NEAR[key]
    return np.einsum("nk,nkj->nj", w, offsets[near])


def with_targets(params: IdentityParams, targets: dict[str, float]) -> IdentityParams:
    """``params`` with local target weights replaced by name (sorted, zeros dropped)."""
    merged = {**dict(params.targets), **targets}
    kept = tuple(sorted((k, float(v)) for k, v in merged.items() if v != 0.0))
    return dataclasses.replace(params, targets=kept)

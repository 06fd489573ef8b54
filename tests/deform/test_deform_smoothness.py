"""Smooth deformation of the real head: no flipped triangle, no fold or step, at every
emotion apex (both mappings) and every facial AU at E.

Per pose, against the rest pose: a triangle is *flipped* when its posed normal points
away from its rest normal (dot < 0); the *dihedral change* of an interior edge is
``|angle(n_a, n_b) - angle_rest(n_a, n_b)|`` for its two faces' normals (reported for
every pose, as the largest over the head).

The dihedral change alone cannot tell a fold from a smooth field on this head: where
the rest surface is curved sharply (brow ridge, lids, lip margins, nose wings) the
*stretch* of a smooth field turns neighbouring faces by different amounts, so a
Gaussian slide of expression size (8 mm sideways over sigma 10 mm at the inner brow)
changes single edges there by 39 deg, while a 0.5 mm step on the cheek changes them by
28. The verdict therefore uses the *fold angle*: the dihedral change beyond what the
deformation's local affine part explains. Each vertex gets the least-squares affine map of its
two-ring's rest offsets onto their posed offsets (plus its normal onto its posed
normal, which fixes the map where the two-ring is flat); an edge's faces are mapped by
the mean of its two vertices' maps, and the fold angle is how far the posed dihedral
differs from the dihedral of those mapped normals. A smooth field is affine to first
order over a two-ring (about 4 mm), so only its curvature remains; a fold, step or kink
is not, whatever the rest curvature. ``calibration_poses`` holds both kinds at nine
places of the face, and ``MAX_FOLD_DEG`` lies between them.

Run as a script to print the table of every pose (``--known-failures``: the
``KNOWN_FAILURES`` dict of the rig as it is, to paste)::

    .venv/bin/python tests/deform/test_deform_smoothness.py [--known-failures]
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy import sparse

from pipeline import jit

jit.prepare_llvm()  # as conftest.py does, for the script mode

from pipeline import config  # noqa: E402
from pipeline.assets import mesh  # noqa: E402
from pipeline.deform import deform  # noqa: E402
from pipeline.face import rig  # noqa: E402
from pipeline.jobs import runner  # noqa: E402
from pipeline.motion import facs  # noqa: E402

REPO = Path(__file__).resolve().parents[2]

RIG_CONFIG = REPO / "configs" / "happiness.yaml"
"""Every emotion config extends base.yaml: this one builds the rig they all share."""
APEX_TIME = 1.0
"""The emotion configs hold their apex from t = 1.0 s (frame 11)."""
FLIP_DOT = 0.0
"""A face whose posed normal has a negative dot product with its rest normal is flipped."""
MAX_FOLD_DEG = 22.0
"""Largest allowed fold angle (deg, module docstring): between the smooth fields of
``calibration_poses``, which reach 21.1 (a 4 mm slide back over sigma 6 mm at the inner
brow; 12-19 at the other places), and its folds, steps and kinks, the least of which
reach 27.7 (a 0.5 mm step out of the cheek) and 28.6 (the same on the forehead); at the
seven curved places every one reaches at least 31.9 (a C0 cone at the inner brow)."""
NORMAL_ARM = 0.002
"""Length (m) of the pseudo-offset ``normal -> posed normal`` that each vertex's affine
fit adds to its two-ring's offsets (about one edge): it pins the map's response along
the normal, which a flat two-ring leaves free."""
MIN_QUALITY = 0.1
"""Faces less regular than this (``4 sqrt(3) area / sum of squared edges``: 1 for an
equilateral triangle, 0 for a degenerate one) are left out of both measures: a sliver's
normal swings with sub-micrometre motion of its vertices, so a smooth bump already
turns it by 90 deg. About 0.05 % of the head's faces are such slivers (0.4 % are below
0.3)."""

FACE_AUS = tuple(
    facs.AUKey(n, "L" if facs.ACTION_UNITS[n].needs_side else None)
    for n in facs.AU_NUMBERS
    if facs.ACTION_UNITS[n].region not in ("head", "eyes")  # rigid: no skin deformation
)
CASES = tuple(str(k) for k in FACE_AUS) + tuple(
    f"{mapping}:{emotion}" for mapping in facs.MAPPINGS for emotion in facs.EMOTIONS
)

KNOWN_FAILURES: dict[str, str] = {}
"""Cases the rig fails by the fold angle, with what it measured then: strict xfails until
the rig is fixed, so that a fixed case shows as XPASS and its entry goes. Empty since the
rig of 2026-12-21 08:40 UTC (the last two were AU 27 and AU 6). ``python
tests/deform/test_deform_smoothness.py --known-failures`` prints this dict for the rig as it is."""


@dataclass(frozen=True)
class Smoothness:
    """How smoothly one pose deforms the skin, against the rest pose."""

    flipped: int
    max_fold_deg: float  # the verdict's figure (module docstring)
    worst_edge_mm: tuple[int, int, int]  # rest position of the worst fold's edge midpoint
    edges_over_limit: int
    max_dihedral_change_deg: float  # the plain figure, reported


def dihedral(normals: np.ndarray, face_pairs: np.ndarray) -> np.ndarray:
    """Angle (rad) between the normals of each face pair, ``(..., E)``."""
    dot = (normals[..., face_pairs[:, 0], :] * normals[..., face_pairs[:, 1], :]).sum(-1)
    return np.arccos(np.clip(dot, -1.0, 1.0))


def two_rings(faces: np.ndarray, n_vertices: int) -> sparse.csr_matrix:
    """``(V, V)`` 0/1 matrix: row v marks v's two-ring (v itself included)."""
    one = mesh.vertex_adjacency(faces, n_vertices) + sparse.identity(n_vertices, format="csr")
    ring = (one @ one).tocsr()
    ring.data[:] = 1.0
    return ring


class FoldMeasure:
    """The rest-pose parts of the measure, built once per head: the regular faces' interior
    edges, the rest normals and dihedrals, and each vertex's two-ring."""

    def __init__(self, rest: np.ndarray, faces: np.ndarray):
        self.rest = np.asarray(rest, np.float64)
        self.faces = np.asarray(faces, np.int64)
        self.regular = mesh.face_quality(self.rest, self.faces) >= MIN_QUALITY
        edges, pairs = mesh.interior_edges(self.faces)
        keep = self.regular[pairs].all(axis=1)
        self.edges, self.pairs = edges[keep], pairs[keep]
        self.normals = mesh.face_normals(self.rest, self.faces)
        self.rest_dihedral = dihedral(self.normals, self.pairs)
        # Each interior edge's two rest face normals, which every pose maps.
        self.pair_normals = tuple(self.normals[self.pairs[:, k]] for k in (0, 1))
        self.rings = two_rings(self.faces, len(self.rest))
        self.rest_normals = mesh.area_weighted_normals(self.rest, self.faces)
        gram = self._moments(self.rest, self.rest_normals)
        self.gram_inverse = np.linalg.inv(gram)

    def _moments(self, posed: np.ndarray, posed_normals: np.ndarray) -> np.ndarray:
        """``(V, 3, 3)`` sum over each two-ring of ``(q_j - q_i) (p_j - p_i)^T`` (q posed,
        p rest), plus ``NORMAL_ARM^2 n'_i n_i^T``; expanded into ring sums so that sparse
        products do the work."""
        p, q, ring = self.rest, posed, self.rings
        count = np.asarray(ring.sum(axis=1))[:, :, None]
        qp = (ring @ (q[:, :, None] * p[:, None, :]).reshape(-1, 9)).reshape(-1, 3, 3)
        sum_p, sum_q = ring @ p, ring @ q
        moments = (
            qp
            - q[:, :, None] * sum_p[:, None, :]
            - sum_q[:, :, None] * p[:, None, :]
            + count * q[:, :, None] * p[:, None, :]
        )
        return moments + NORMAL_ARM**2 * posed_normals[:, :, None] * self.rest_normals[:, None, :]

    def __call__(self, posed: np.ndarray) -> Smoothness:
        """``Smoothness`` of one ``(V, 3)`` pose."""
        posed = np.asarray(posed, np.float64)
        normals = mesh.area_weighted_normals(posed, self.faces)
        affine = self._moments(posed, normals) @ self.gram_inverse
        edge_map = 0.5 * (affine[self.edges[:, 0]] + affine[self.edges[:, 1]])
        # Normals map by the inverse transpose, which is the cofactor matrix over the
        # determinant: with columns c0, c1, c2, inv(M)^T n = (n0 c1 x c2 + n1 c2 x c0 +
        # n2 c0 x c1) / det M. Both mapped normals are normalised and then only their dot
        # product is used, so the determinant (a common scale and sign) drops out; the
        # cross products cost a fifth of np.linalg.inv over 120k edges.
        c0, c1, c2 = edge_map[:, :, 0], edge_map[:, :, 1], edge_map[:, :, 2]
        cofactors = (np.cross(c1, c2), np.cross(c2, c0), np.cross(c0, c1))
        mapped = []
        for n_k in self.pair_normals:
            m = sum(n_k[:, j, None] * cofactors[j] for j in range(3))
            mapped.append(m / np.linalg.norm(m, axis=1, keepdims=True))
        expected = np.arccos(np.clip((mapped[0] * mapped[1]).sum(1), -1.0, 1.0))
        n = mesh.face_normals(posed, self.faces)
        angle = dihedral(n, self.pairs)
        fold = np.degrees(np.abs(angle - expected))
        change = np.degrees(np.abs(angle - self.rest_dihedral))
        worst = int(fold.argmax())
        mid = 1000.0 * self.rest[self.edges[worst]].mean(0)
        return Smoothness(
            int((((n * self.normals).sum(-1) < FLIP_DOT) & self.regular).sum()),
            float(fold[worst]),
            tuple(int(round(c)) for c in mid),
            int((fold > MAX_FOLD_DEG).sum()),
            float(change.max()),
        )


def measure(rest: np.ndarray, posed: np.ndarray, faces: np.ndarray) -> list[Smoothness]:
    """``Smoothness`` of each pose in ``posed (T, V, 3)`` against ``rest (V, 3)``, over the
    faces of rest quality at least ``MIN_QUALITY``."""
    fold = FoldMeasure(rest, faces)
    return [fold(p) for p in posed]


def case_factors(the_rig: rig.Rig, work: Path) -> dict[str, np.ndarray]:
    """``(K,)`` factors of every case: AUs at E, and the emotion configs' frame at
    ``APEX_TIME`` under each mapping (a child config that ``extends`` the file swaps it)."""
    names = the_rig.channel_names
    out = {str(k): facs.channel_factors({k: 1.0}, names) for k in FACE_AUS}
    for mapping in facs.MAPPINGS:
        for emotion in facs.EMOTIONS:
            child = work / f"{emotion}_{mapping}.yaml"
            source = REPO / "configs" / f"{emotion}.yaml"
            child.write_text(f"extends: {source}\nexpression: {{mapping: {mapping}}}\n")
            cfg = config.load(child)
            expr = runner.job_expression(cfg, the_rig)
            out[f"{mapping}:{emotion}"] = expr.factors[round(APEX_TIME * cfg.fps)]
    return out


def nearest_landmark(the_rig: rig.Rig, point_mm) -> str:
    """``name (d mm)`` of the asset's named landmark nearest a head-space point in mm."""
    named = the_rig.landmarks.get("named", {})
    if not named:
        return "-"
    names = list(named)
    positions = 1000.0 * the_rig.skin.positions[[named[n] for n in names]]
    distance = np.linalg.norm(positions - np.asarray(point_mm, np.float64), axis=1)
    k = int(distance.argmin())
    return f"{names[k]} ({distance[k]:.0f} mm)"


def measure_all(the_rig: rig.Rig | None = None) -> dict[str, Smoothness]:
    """Pose every case in one deformation launch and measure each."""
    the_rig = the_rig or rig.build(config.load(RIG_CONFIG))
    with tempfile.TemporaryDirectory() as tmp:
        factors = case_factors(the_rig, Path(tmp))
    posed = deform.apply(the_rig, np.stack(list(factors.values()))).skin
    found = measure(the_rig.skin.positions, posed, the_rig.skin.faces.astype(np.int64))
    return dict(zip(factors, found, strict=True))


@pytest.fixture(scope="module")
def results(head) -> dict[str, Smoothness]:
    return measure_all(head)


CALIBRATION_PLACES: dict[str, tuple[int | None, tuple[float, float, float]]] = {
    "forehead": (None, (0.0, 0.05, 0.095)),
    "cheek": (None, (0.045, -0.03, 0.08)),
    "inner brow": (22, (0.0, 0.0, 0.0)),
    "upper lid": (43, (0.0, 0.0, 0.0)),
    "outer eye corner": (45, (0.0, 0.0, 0.0)),
    "nose wing": (35, (0.0, 0.0, 0.0)),
    "mouth corner": (54, (0.0, 0.0, 0.0)),
    "lower lip": (57, (0.0, 0.0, 0.0)),
    "chin": (8, (0.0, 0.01, 0.0)),
}
"""Where ``calibration_poses`` centres its fields: an iBUG-68 landmark plus an offset
(head space, m), or a fixed point; the flat and the sharply curved parts of the face."""
SMOOTH_FIELDS = ((0.004, 0.006), (0.006, 0.008), (0.008, 0.010), (0.010, 0.015))
"""(amplitude, sigma) in metres of the Gaussian slides: expression-sized moves."""


def calibration_poses(the_rig: rig.Rig) -> dict[str, tuple[np.ndarray, bool]]:
    """Known displacement fields on the head, each with whether it is smooth: at each of
    ``CALIBRATION_PLACES``, Gaussian slides up, down, sideways and back (``SMOOTH_FIELDS``),
    which the limit must let through, and a C0 cone up, a small cone out and a 0.5 mm
    step out, which it must catch; plus a bulge out of the forehead (smooth) and the nose
    tip pushed 5 mm in (a dent). Head-space metres; ``g(s) = exp(-r^2 / 2 s^2)``."""
    p = np.asarray(the_rig.skin.positions, np.float64)
    normals = mesh.area_weighted_normals(p, the_rig.skin.faces.astype(np.int64))
    ibug = the_rig.landmarks["ibug68"]
    directions = {"up": (0, 1, 0), "down": (0, -1, 0), "sideways": (1, 0, 0), "back": (0, 0, -1)}
    out = {}
    for name, (landmark, offset) in CALIBRATION_PLACES.items():
        point = np.asarray(offset) + (0.0 if landmark is None else p[ibug[landmark]])
        r = np.linalg.norm(p - p[np.argmin(np.linalg.norm(p - point, axis=1))], axis=1)[:, None]
        for amplitude, sigma in SMOOTH_FIELDS:
            g = np.exp(-(r**2) / (2 * sigma**2))
            for way, d in directions.items():
                out[f"{name}: slide {way} {amplitude * 1e3:g} mm g({sigma * 1e3:g} mm)"] = (
                    p + amplitude * g * np.asarray(d, np.float64),
                    True,
                )
        out[f"{name}: cone up 8 mm over 12 mm"] = (
            p + 0.008 * np.clip(1.0 - r / 0.012, 0.0, 1.0) * np.array([0.0, 1.0, 0.0]),
            False,
        )
        out[f"{name}: cone out 4 mm over 6 mm"] = (
            p + 0.004 * np.clip(1.0 - r / 0.006, 0.0, 1.0) * normals,
            False,
        )
        out[f"{name}: step 0.5 mm out"] = (p + 0.0005 * (r < 0.010) * normals, False)
        if name == "forehead":  # a bulge out of a flat patch
            out[f"{name}: bump 5 mm out g(10 mm)"] = (
                p + 0.005 * np.exp(-(r**2) / (2 * 0.010**2)) * normals,
                True,
            )
    dent = p.copy()
    dent[int(np.argmax(p[:, 2])), 2] -= 0.005  # the nose tip pushed 5 mm in
    out["nose tip dent 5 mm"] = (dent, False)
    return out


def test_measure_is_zero_at_rest_and_separates_smooth_from_folds(head):
    """The measure itself, and the justification of ``MAX_FOLD_DEG``: the rest pose scores
    0; every smooth field of ``calibration_poses`` passes and every fold, step, kink and
    dent there fails, at all nine places. (The plain dihedral change fails this: the
    smooth slides reach 39 deg at the inner brow, the cheek's 0.5 mm step 28.)"""
    fold = FoldMeasure(head.skin.positions, head.skin.faces.astype(np.int64))
    same = fold(head.skin.positions)
    assert same.flipped == 0 and same.max_dihedral_change_deg == 0.0
    assert same.max_fold_deg < 1e-4
    for name, (pose, smooth) in calibration_poses(head).items():
        r = fold(pose)
        bad = r.flipped > 0 or r.max_fold_deg > MAX_FOLD_DEG
        assert bad != smooth, f"{name}: {r}"


@pytest.mark.parametrize(
    "case",
    [
        pytest.param(
            c, marks=pytest.mark.xfail(strict=True, reason=f"rig folds: {KNOWN_FAILURES[c]}")
        )
        if c in KNOWN_FAILURES
        else c
        for c in CASES
    ],
)
def test_pose_deforms_smoothly(head, results, case):
    r = results[case]
    assert r.flipped == 0 and r.max_fold_deg <= MAX_FOLD_DEG, (
        f"{case}: {r.flipped} flipped triangle(s); largest fold angle "
        f"{r.max_fold_deg:.1f} deg (limit {MAX_FOLD_DEG:g}; plain dihedral change "
        f"{r.max_dihedral_change_deg:.1f}) at "
        f"{r.worst_edge_mm} mm, near {nearest_landmark(head, r.worst_edge_mm)}; "
        f"{r.edges_over_limit} edge(s) over the limit"
    )


def main() -> None:
    """Print every case's numbers (the baseline the rig is tuned against), or with
    ``--known-failures`` the ``KNOWN_FAILURES`` dict of the rig as it is."""
    import sys

    the_rig = rig.build(config.load(RIG_CONFIG))
    found = measure_all(the_rig)
    if "--known-failures" in sys.argv[1:]:
        print("KNOWN_FAILURES: dict[str, str] = {")
        for case, r in found.items():
            if r.flipped or r.max_fold_deg > MAX_FOLD_DEG:
                print(f'    "{case}": "{r.flipped} flipped, fold {r.max_fold_deg:.1f} deg",')
        print("}")
        return
    print(
        f"{'case':<20} {'flipped':>7} {'max fold':>8} {'edges>lim':>9} {'max ddihedral':>13}  "
        f"{'worst fold mm':<15} verdict  nearest named landmark"
    )
    for case, r in found.items():
        ok = r.flipped == 0 and r.max_fold_deg <= MAX_FOLD_DEG
        print(
            f"{case:<20} {r.flipped:>7} {r.max_fold_deg:>8.1f} {r.edges_over_limit:>9} "
            f"{r.max_dihedral_change_deg:>13.1f}  {str(r.worst_edge_mm):<15} "
            f"{'ok' if ok else 'FAIL':<4}  near {nearest_landmark(the_rig, r.worst_edge_mm)}"
        )


if __name__ == "__main__":
    main()

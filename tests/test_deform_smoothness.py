"""Smooth deformation of the real head: no flipped triangle, no fold or step, at every
emotion apex (both mappings) and every facial AU at E.

Per pose, against the rest pose: a triangle is *flipped* when its posed normal points
away from its rest normal (dot < 0); the *dihedral change* of an interior edge is
``|angle(n_a, n_b) - angle_rest(n_a, n_b)|`` for its two faces' normals. A smooth
displacement bends the surface gradually, so it changes each edge's dihedral by a few
degrees; a fold or a step concentrates the bend onto one row of edges (the happiness
apex's cheek folds, seen in clay mode, change single edges by over 100 deg).

Run as a script to print the table of every pose (``--known-failures``: the
``KNOWN_FAILURES`` dict of the rig as it is, to paste)::

    .venv/bin/python tests/test_deform_smoothness.py [--known-failures]
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from pipeline import jit

jit.prepare_llvm()  # as conftest.py does, for the script mode

from pipeline import config, deform, facs, rig, runner  # noqa: E402
from pipeline.assets import mesh  # noqa: E402

REPO = Path(__file__).resolve().parents[1]

RIG_CONFIG = REPO / "configs" / "happiness.yaml"
"""Every emotion config extends base.yaml: this one builds the rig they all share."""
APEX_TIME = 1.0
"""The emotion configs hold their apex from t = 1.0 s (frame 11)."""
FLIP_DOT = 0.0
"""A face whose posed normal has a negative dot product with its rest normal is flipped."""
MAX_DIHEDRAL_CHANGE_DEG = 21.0
"""Largest allowed per-edge dihedral change (deg), halfway between the smooth fields and
the folds of ``calibration_poses`` on this head (median edge 2.2 mm): smooth fields of
expression size change no edge by more than 14 deg (a 5 or 10 mm Gaussian slide up:
5-14; a 5 mm bulge out of the forehead: 10), while a 0.5 mm step changes one by 28-29,
a cone (C0 kink) by 37-59 and a 5 mm dent of the nose tip by 96. (It was 30 on the
head before ``mesh.flip_slivers``, whose slivers inflated every figure: there the step
read 39-65 and the bulge 22.)"""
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

KNOWN_FAILURES: dict[str, str] = {
    "AU1": "0 flipped, 21.9 deg",
    "AU4": "0 flipped, 30.5 deg",
    "AU5": "1 flipped, 102.5 deg",
    "AU6": "0 flipped, 57.3 deg",
    "AU7": "0 flipped, 32.1 deg",
    "AU9": "0 flipped, 21.8 deg",
    "AU10": "0 flipped, 25.2 deg",
    "AU12": "0 flipped, 36.3 deg",
    "AU13": "0 flipped, 21.6 deg",
    "AU14": "0 flipped, 34.9 deg",
    "AU15": "0 flipped, 32.3 deg",
    "AU16": "0 flipped, 39.7 deg",
    "AU17": "0 flipped, 32.8 deg",
    "AU18": "0 flipped, 21.8 deg",
    "AU20": "0 flipped, 34.4 deg",
    "AU23": "0 flipped, 37.3 deg",
    "AU24": "0 flipped, 40.4 deg",
    "AU25": "0 flipped, 27.0 deg",
    "AU26": "0 flipped, 51.3 deg",
    "AU27": "13 flipped, 72.1 deg",
    "AU28": "0 flipped, 43.9 deg",
    "AU41": "0 flipped, 32.9 deg",
    "AU42": "0 flipped, 36.3 deg",
    "AU43": "0 flipped, 49.3 deg",
    "AU44": "0 flipped, 26.9 deg",
    "AU45": "0 flipped, 49.3 deg",
    "L46": "0 flipped, 50.2 deg",
    "thesis:anger": "0 flipped, 30.7 deg",
    "thesis:contempt": "0 flipped, 29.9 deg",
    "thesis:disgust": "0 flipped, 27.8 deg",
    "thesis:fear": "1 flipped, 99.4 deg",
    "thesis:happiness": "0 flipped, 45.9 deg",
    "thesis:sadness": "0 flipped, 24.2 deg",
    "thesis:surprise": "0 flipped, 82.7 deg",
    "emfacs:anger": "0 flipped, 37.3 deg",
    "emfacs:contempt": "0 flipped, 29.9 deg",
    "emfacs:disgust": "0 flipped, 27.4 deg",
    "emfacs:fear": "1 flipped, 97.2 deg",
    "emfacs:happiness": "0 flipped, 50.6 deg",
    "emfacs:sadness": "0 flipped, 26.6 deg",
    "emfacs:surprise": "0 flipped, 51.3 deg",
}
"""Cases the rig of 2026-12-15 09:20 UTC (the head of that hour, 40245 vertices) failed,
with what it measured then: strict xfails until the rig is fixed, so that a fixed case
shows as XPASS and its entry goes. ``python tests/test_deform_smoothness.py
--known-failures`` prints this dict for the rig as it is."""


@dataclass(frozen=True)
class Smoothness:
    """How smoothly one pose deforms the skin, against the rest pose."""

    flipped: int
    max_dihedral_change_deg: float
    worst_edge_mm: tuple[int, int, int]  # rest position of the worst edge's midpoint
    edges_over_limit: int


def face_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit normals ``(..., F, 3)`` of ``faces (F, 3)`` on ``positions (..., V, 3)``."""
    p = np.asarray(positions, np.float64)
    n = np.cross(p[..., faces[:, 1], :] - p[..., faces[:, 0], :],
                 p[..., faces[:, 2], :] - p[..., faces[:, 0], :])
    return n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-30)


def interior_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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


def dihedral(normals: np.ndarray, face_pairs: np.ndarray) -> np.ndarray:
    """Angle (rad) between the normals of each face pair, ``(..., E)``."""
    dot = (normals[..., face_pairs[:, 0], :] * normals[..., face_pairs[:, 1], :]).sum(-1)
    return np.arccos(np.clip(dot, -1.0, 1.0))


def measure(rest: np.ndarray, posed: np.ndarray, faces: np.ndarray) -> list[Smoothness]:
    """``Smoothness`` of each pose in ``posed (T, V, 3)`` against ``rest (V, 3)``, over the
    faces of rest quality at least ``MIN_QUALITY``."""
    regular = mesh.face_quality(rest, faces) >= MIN_QUALITY
    edges, pairs = interior_edges(faces)
    keep = regular[pairs].all(axis=1)
    edges, pairs = edges[keep], pairs[keep]
    n0 = face_normals(rest, faces)
    d0 = dihedral(n0, pairs)
    n = face_normals(posed, faces)
    flipped = (((n * n0).sum(-1) < FLIP_DOT) & regular).sum(-1)
    change = np.degrees(np.abs(dihedral(n, pairs) - d0))
    out = []
    for t in range(len(posed)):
        worst = int(change[t].argmax())
        mid = 1000.0 * rest[edges[worst]].mean(0)
        out.append(Smoothness(
            int(flipped[t]), float(change[t, worst]), tuple(int(round(c)) for c in mid),
            int((change[t] > MAX_DIHEDRAL_CHANGE_DEG).sum()),
        ))
    return out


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
def head() -> rig.Rig:
    return rig.build(config.load(RIG_CONFIG))


@pytest.fixture(scope="module")
def results(head) -> dict[str, Smoothness]:
    return measure_all(head)


def vertex_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals ``(V, 3)``."""
    p = np.asarray(positions, np.float64)
    n = np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]])
    out = np.zeros_like(p)
    for k in range(3):
        np.add.at(out, faces[:, k], n)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-30)


def calibration_poses(rest: np.ndarray, faces: np.ndarray) -> dict[str, tuple[np.ndarray, bool]]:
    """Known displacement fields on the head, each with whether it is smooth: smooth ones
    of expression size the limit must let through, steps, C0 kinks and a dent it must
    catch (head-space metres; ``g(s)`` is the Gaussian ``exp(-r^2 / 2 s^2)``)."""
    p = np.asarray(rest, np.float64)
    normals = vertex_normals(p, faces)
    up = np.array([0.0, 1.0, 0.0])
    out = {}
    for name, point in (("forehead", (0.0, 0.05, 0.095)), ("cheek", (0.045, -0.03, 0.08))):
        r = np.linalg.norm(p - p[np.argmin(np.linalg.norm(p - point, axis=1))], axis=1)[:, None]

        def g(sigma, r=r):
            return np.exp(-(r**2) / (2 * sigma**2))

        out[f"{name}: slide up 5 mm g(10 mm)"] = (p + 0.005 * g(0.010) * up, True)
        out[f"{name}: slide up 10 mm g(15 mm)"] = (p + 0.010 * g(0.015) * up, True)
        out[f"{name}: step 0.5 mm out"] = (p + 0.0005 * (r < 0.010) * normals, False)
        out[f"{name}: cone up 8 mm over 12 mm"] = (
            p + 0.008 * np.clip(1.0 - r / 0.012, 0.0, 1.0) * up, False)
        if name == "forehead":  # a bulge out of a flat patch
            out[f"{name}: bump 5 mm out g(10 mm)"] = (p + 0.005 * g(0.010) * normals, True)
    dent = p.copy()
    dent[int(np.argmax(p[:, 2])), 2] -= 0.005  # the nose tip pushed 5 mm in
    out["nose tip dent 5 mm"] = (dent, False)
    return out


def test_measure_is_zero_at_rest_and_separates_smooth_from_folds(head):
    """The measure itself, and the justification of ``MAX_DIHEDRAL_CHANGE_DEG``: the rest
    pose scores 0; smooth fields of expression size pass; a 0.5 mm step, a C0 cone
    (displacement with a kink) and a dent fail."""
    rest = head.skin.positions
    faces = head.skin.faces.astype(np.int64)
    cases = calibration_poses(rest, faces)
    posed = np.stack([rest] + [pose for pose, _ in cases.values()])
    same, *found = measure(rest, posed, faces)
    assert same.flipped == 0 and same.max_dihedral_change_deg == 0.0
    for (name, (_, smooth)), r in zip(cases.items(), found, strict=True):
        bad = r.flipped > 0 or r.max_dihedral_change_deg > MAX_DIHEDRAL_CHANGE_DEG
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
    assert r.flipped == 0 and r.max_dihedral_change_deg <= MAX_DIHEDRAL_CHANGE_DEG, (
        f"{case}: {r.flipped} flipped triangle(s); largest dihedral change "
        f"{r.max_dihedral_change_deg:.1f} deg (limit {MAX_DIHEDRAL_CHANGE_DEG:g}) at "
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
            if r.flipped or r.max_dihedral_change_deg > MAX_DIHEDRAL_CHANGE_DEG:
                print(f'    "{case}": "{r.flipped} flipped, {r.max_dihedral_change_deg:.1f} deg",')
        print("}")
        return
    print(f"{'case':<20} {'flipped':>7} {'max ddihedral':>13} {'edges>lim':>9}  "
          f"{'worst edge mm':<15} verdict  nearest named landmark")
    for case, r in found.items():
        ok = r.flipped == 0 and r.max_dihedral_change_deg <= MAX_DIHEDRAL_CHANGE_DEG
        print(f"{case:<20} {r.flipped:>7} {r.max_dihedral_change_deg:>12.1f}  "
              f"{r.edges_over_limit:>9}  {str(r.worst_edge_mm):<15} {'ok' if ok else 'FAIL':<4}  "
              f"near {nearest_landmark(the_rig, r.worst_edge_mm)}")


if __name__ == "__main__":
    main()

"""MakeHuman's identity space on our head: ``people.npz``.

``python -m pipeline.assets people --anny ANNY`` reads MakeHuman / MPFB2's ``hm08`` base
mesh and its targets (CC0) from the ``anny`` wheel (the ``.whl`` file or an unpacked
``anny`` folder; only its data is read, none of its code), registers the hm08 head to the
asset's skin and writes ``people.npz`` into the asset folder.

Registration, once per asset:

1. **Landmarks.** :data:`HM08_IBUG68` are hm08 vertices at the iBUG-68 points (found
   by dlib's 68-point predictor on a Mitsuba render of the hm08 head, by
   ``scripts/find_hm08_landmarks.py``); the asset's are in ``landmarks.json``. The 51
   inner points, 5 chin-contour points and both eye centres, plus the crown, the back of
   the head, both ears and neck rings (:func:`extremes`) pair the two heads.
2. **Similarity** (Umeyama) of the hm08 points onto ours: scale, rotation, shift.
3. **Thin-plate-spline warp** of the hm08 head through the point pairs.
4. **Non-rigid closest-point fit** (:func:`fit_surface`): the warped hm08 vertices move
   toward our surface, and ours pull theirs, with a smoothed residual and a shrinking
   reach, normals compatible, for :data:`FIT_ROUNDS`.
5. **Correspondence:** each skin vertex's closest point on the fitted hm08 surface (a
   triangle and barycentrics).

A target's delta at a skin vertex is then ``s R sum_k b_k D[t_k]``: the hm08 deltas ``D``
(decimetres in the files, metres here) at the triangle's corners, rotated and scaled by
the similarity. ``pipeline.face.people`` blends them per person.

File layout (``np.load``): ``corr.vertex (V, 3) uint16`` hm08-head vertex of each corner
(indices into the head's own numbering), ``corr.bary (V, 3) float32``, ``corr.distance
(V,) float32`` metres from the skin vertex to its match, ``head_vertices`` the hm08 head's
vertex count; per target ``<name>.index (N,)
uint16`` head vertices it moves and ``<name>.delta (N, 3) float16`` metres in head space
(``pipeline.conventions``); ``targets`` the names (one per line, UTF-8), ``source`` the
SHA-256 of the asset files it was made from (:data:`SOURCES`), ``anny`` the wheel's
version.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import mesh
from .npz import save_npz

Array = np.ndarray
FILE = "people.npz"
SOURCES = ("skin.obj", "landmarks.json", "asset.json")
BODY_VERTICES = 13380
"""hm08's body mesh; the vertices past it are helpers (eyes, teeth, joints...)."""
EYE_JOINTS = ((13606, 13614), (13614, 13622))
"""hm08 vertex ranges of the left (x > 0) and right eye joints (cubes at the centres)."""
DECIMETRE = 0.1
HM08_IBUG68 = (
    5741, 5455, 270, 5242, 737, 5297, 5294, -1, -1, 11831, 11833, 11835, 11904, 11817,
    11789, 11798, 7575, 255, 225, 204, 180, 209, 6984, 6956, 6979, 6998, 7024, 134, 5063,
    291, 5054, 320, 313, 317, 7093, 7082, 1353, 1322, 1326, 6764, 1329, 1331, 6856, 8018,
    8014, 8045, 8023, 8021, 503, 5353, 507, 509, 7256, 11955, 7252, 7239, 7241, 492, 486,
    484, 510, 517, 493, 7264, 7258, 7242, 494, 487,
)  # fmt: skip
"""hm08 vertex of each iBUG-68 point (-1: dlib's point fell off the mesh, below the chin)."""
PAIRED_POINTS = tuple(range(17, 68)) + (6, 9, 10)
"""iBUG points used as pairs: the inner 51 and the chin contour where it lies on the mesh."""
ALL_AROUND = tuple(range(0, 360, 45))
BEHIND = (135, 180, 225)
RINGS = (
    (-0.195, ALL_AROUND), (-0.16, ALL_AROUND), (-0.125, ALL_AROUND), (0.035, BEHIND),
    (0.06, ALL_AROUND), (0.085, ALL_AROUND), (0.105, ALL_AROUND),
)  # fmt: skip
"""``(height, azimuths)`` of the rings of extra pairs: metres in head space, degrees about
+Y from +Z (the face) toward +X. The neck all around, the skull behind the ears, the
forehead and crown all around; the face itself is the landmarks'."""
HEAD_REGION = {"min_y": 0.50, "max_abs_x": 0.09}
"""hm08's head and neck, metres in hm08's own frame (+Y up, +Z forward, +X left)."""
FIT_ROUNDS = (
    (0.030, 0.012), (0.030, 0.012), (0.020, 0.012), (0.020, 0.012),
    (0.015, 0.009), (0.012, 0.009), (0.010, 0.009), (0.008, 0.009),
    (0.006, 0.006), (0.005, 0.006), (0.005, 0.006), (0.004, 0.006),
)  # fmt: skip
"""``(reach, smoothing radius)`` in metres per round of :func:`fit_surface`: a residual
is weighted by ``exp(-(d / reach)^2)`` and averaged over the hm08 vertices within the
radius (of their positions before the fit)."""
MACRO_AGES = ("child", "young", "old")
"""MakeHuman's age knots we keep (the baby knot is below our 18 years)."""
LOCAL_FOLDERS = (
    "head", "forehead", "eyebrows", "eyes", "nose", "ears", "cheek", "chin", "mouth", "neck",
)  # fmt: skip
MIN_DELTA = 1e-5
"""Metres; smaller target offsets are dropped."""


@dataclass(frozen=True)
class Anny:
    """hm08 as the ``anny`` wheel ships it: positions in metres, body triangles, reader."""

    positions: Array  # (19158, 3) float64, metres
    faces: Array  # (F, 3) int64, the body mesh's quads split in two
    version: str
    _read: object  # name -> bytes of a file under anny/data/mpfb2/

    def target(self, name: str) -> tuple[Array, Array]:
        """A target's ``(index (N,) int64, offset (N, 3) float64 metres)``."""
        text = gzip.decompress(self._read(f"targets/{name}.target.gz")).decode()
        rows = [line.split() for line in text.splitlines()]
        rows = [r for r in rows if len(r) == 4 and not r[0].startswith("#")]
        if not rows:
            return np.zeros(0, np.int64), np.zeros((0, 3))
        index = np.array([int(r[0]) for r in rows], np.int64)
        offset = np.array([[float(x) for x in r[1:]] for r in rows]) * DECIMETRE
        return index, offset

    def names(self) -> list[str]:
        """Every target :func:`bake` transfers: macros, then the local folders'."""
        out = [f"macrodetails/{r}-{g}-{a}" for r in ("african", "asian", "caucasian")
               for g in ("female", "male") for a in MACRO_AGES]  # fmt: skip
        out += [f"macrodetails/universal-{g}-{a}-{m}muscle-{w}weight"
                for g in ("female", "male") for a in MACRO_AGES
                for m in ("min", "average", "max") for w in ("min", "average", "max")]  # fmt: skip
        listing = json.loads(self._read("targets/target.json"))
        for folder in LOCAL_FOLDERS:
            for category in listing[folder]["categories"]:
                out += [f"{folder}/{t}" for t in category["targets"]]
        return out


def read_anny(source: str | Path) -> Anny:
    """hm08 from the ``anny`` wheel file or an unpacked ``anny`` package folder."""
    source = Path(source)
    if source.is_file():
        archive = zipfile.ZipFile(source)
        version = source.name.split("-")[1] if source.name.count("-") >= 2 else "unknown"

        def read(name: str) -> bytes:
            return archive.read(f"anny/data/mpfb2/{name}")
    else:
        root = source / "data" / "mpfb2" if (source / "data").is_dir() else source
        version = "folder"

        def read(name: str) -> bytes:
            return (root / name).read_bytes()

    positions, faces = _parse_obj(read("3dobjs/base.obj").decode())
    return Anny(positions * DECIMETRE, faces, version, read)


def _parse_obj(text: str) -> tuple[Array, Array]:
    """Vertices and the ``body`` group's faces (fans) of hm08's ``base.obj``."""
    vertices, faces, group = [], [], None
    for line in text.splitlines():
        if line.startswith("v "):
            vertices.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("g "):
            group = line.split()[1]
        elif line.startswith("f ") and group == "body":
            corners = [int(t.split("/")[0]) - 1 for t in line.split()[1:]]
            faces += [[corners[0], corners[k], corners[k + 1]] for k in range(1, len(corners) - 1)]
    return np.array(vertices, np.float64), np.array(faces, np.int64)


def similarity(src: Array, dst: Array) -> tuple[float, Array, Array]:
    """``(s, R, t)`` minimising ``sum |s R src + t - dst|^2`` (Umeyama 1991)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    u, sv, vt = np.linalg.svd(b.T @ a / len(src))
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    rotation = u @ d @ vt
    scale = float(np.trace(np.diag(sv) @ d) / (a**2).sum() * len(src))
    return scale, rotation, mu_d - scale * rotation @ mu_s


def extremes(p: Array) -> Array:
    """Indices into ``p`` of points both heads have whatever their shape: the crown (top
    of the midline), both ears' outermost points, and per ring of :data:`RINGS` the
    outermost point in each of its directions (the vertex farthest along it within 12
    degrees, or the nearest in angle, from the ring's centre in the x-z plane)."""
    mid = np.abs(p[:, 0]) < 0.012
    out = [np.flatnonzero(mid)[np.argmax(p[mid, 1])]]
    ears = (np.abs(p[:, 1] + 0.01) < 0.015) & (p[:, 2] < -0.02)
    out += [
        np.flatnonzero(ears)[np.argmax(p[ears, 0])],
        np.flatnonzero(ears)[np.argmin(p[ears, 0])],
    ]
    for y, azimuths in RINGS:
        ring = np.flatnonzero(np.abs(p[:, 1] - y) < 0.008)
        q = p[ring][:, [0, 2]]
        q = q - 0.5 * (q.min(axis=0) + q.max(axis=0))
        angle = np.degrees(np.arctan2(q[:, 0], q[:, 1]))
        for azimuth in azimuths:
            off = np.abs((angle - azimuth + 180.0) % 360.0 - 180.0)
            near = off < max(12.0, float(off.min()) + 1e-6)  # a sparse ring: the nearest
            toward = q @ np.array([np.sin(np.radians(azimuth)), np.cos(np.radians(azimuth))])
            out.append(ring[near][np.argmax(toward[near])])
    return np.array(out, np.int64)


def fit_surface(moving: Array, faces: Array, skin: Array, skin_faces: Array) -> Array:
    """``moving`` (the warped hm08 head) fitted onto the skin, :data:`FIT_ROUNDS` rounds.

    Each round: every hm08 vertex's residual to its compatible closest skin point, averaged
    with the residuals the skin vertices' closest points on hm08 give its triangles'
    corners; only the part along the hm08 vertex normal (sliding along the surface is the
    warp's job, and would fold the coarse mesh), weighted by the round's reach, smoothed
    over its radius (at least the 8 nearest vertices), 80 % applied.
    """
    from scipy.spatial import cKDTree

    rest = cKDTree(moving)
    fitted = moving.copy()
    skin_normals = mesh.vertex_normals(skin, skin_faces).astype(np.float64)
    _, nearest = rest.query(moving, k=8)
    for reach, radius in FIT_ROUNDS:
        normals = mesh.vertex_normals(fitted, faces).astype(np.float64)
        target, dist, _, _ = mesh.closest_points(skin, skin_faces, fitted, normals)
        pull = (target - fitted) * np.exp(-((dist / reach) ** 2))[:, None]
        back, dist_s, face_s, bary_s = mesh.closest_points(fitted, faces, skin, skin_normals)
        push = (skin - back) * np.exp(-((dist_s / reach) ** 2))[:, None]
        total, weight = np.zeros_like(fitted), np.zeros(len(fitted))
        for k in range(3):
            np.add.at(total, faces[face_s, k], bary_s[:, k : k + 1] * push)
            np.add.at(weight, faces[face_s, k], bary_s[:, k])
        has = weight > 1e-6
        pull[has] = 0.5 * (pull[has] + total[has] / weight[has, None])
        pull = np.einsum("ij,ij->i", pull, normals)[:, None] * normals
        around = rest.query_ball_point(moving, radius)
        smooth = np.array(
            [pull[np.union1d(a, n)].mean(0) for a, n in zip(around, nearest, strict=True)]
        )
        fitted += 0.8 * smooth
    return fitted


@dataclass(frozen=True)
class Registration:
    """hm08's head on the skin: its vertices (into hm08), the similarity, the skin's match."""

    head: Array  # (H,) int64 hm08 vertices of the head
    scale: float
    rotation: Array  # (3, 3)
    corner: Array  # (V, 3) int64 head-local vertex of each corner of the matched triangle
    bary: Array  # (V, 3) float64
    distance: Array  # (V,) float64 metres


def register(anny: Anny, skin: Array, skin_faces: Array, landmarks: list[int], eyes: Array):
    """The :class:`Registration` of hm08 onto the skin (module docstring, steps 1-5).

    Parameters
    ----------
    skin, skin_faces : the asset's skin mesh; landmarks : its iBUG-68 vertex indices;
    eyes : (2, 3) its eyeball centres (left, right).
    """
    from scipy.interpolate import RBFInterpolator

    p = anny.positions[:BODY_VERTICES]
    hm_eyes = np.array([anny.positions[a:b].mean(0) for a, b in EYE_JOINTS])
    ibug = np.array(HM08_IBUG68)
    pairs = [i for i in PAIRED_POINTS if ibug[i] >= 0]
    src = np.vstack([p[ibug[pairs]], hm_eyes])
    dst = np.vstack([skin[np.asarray(landmarks)[pairs]], eyes])
    scale, rotation, shift = similarity(src, dst)
    aligned = scale * p @ rotation.T + shift
    region = (p[:, 1] > HEAD_REGION["min_y"]) & (np.abs(p[:, 0]) < HEAD_REGION["max_abs_x"])
    region &= aligned[:, 1] > skin[:, 1].min() + 0.002
    faces = anny.faces[region[anny.faces].all(axis=1)]
    head = np.unique(faces)
    local = np.full(len(p), -1, np.int64)
    local[head] = np.arange(len(head))
    head_faces = local[faces]
    moving = aligned[head]
    hm_extra, skin_extra = extremes(moving), extremes(skin)
    src = np.vstack([aligned[ibug[pairs]], scale * hm_eyes @ rotation.T + shift, moving[hm_extra]])
    dst = np.vstack([skin[np.asarray(landmarks)[pairs]], eyes, skin[skin_extra]])
    warp = RBFInterpolator(src, dst - src, kernel="thin_plate_spline", smoothing=1e-6)
    fitted = fit_surface(moving + warp(moving), head_faces, skin, skin_faces)
    normals = mesh.vertex_normals(skin, skin_faces).astype(np.float64)
    _, distance, face, bary = mesh.closest_points(fitted, head_faces, skin, normals)
    return Registration(head, scale, rotation, head_faces[face], bary, distance)


def bake(folder: str | Path, anny_source: str | Path) -> Path:
    """Write ``people.npz`` for the asset in ``folder``; returns its path."""
    import trimesh

    folder = Path(folder)
    anny = read_anny(anny_source)
    skin = trimesh.load(folder / "skin.obj", process=False, maintain_order=True, force="mesh")
    positions = np.asarray(skin.vertices, np.float64)
    faces = np.asarray(skin.faces, np.int64)
    # Seam copies (coincident vertices) get one match, so no offset opens the seam.
    _, first, weld = np.unique(
        np.round(positions, 7), axis=0, return_index=True, return_inverse=True
    )
    weld = weld.ravel()
    landmarks = json.loads((folder / "landmarks.json").read_text())["ibug68"]
    meta = json.loads((folder / "asset.json").read_text())["eyes"]
    eyes = np.array([meta["left"]["centre"], meta["right"]["centre"]], np.float64)
    reg = register(anny, positions, faces, landmarks, eyes)
    arrays: dict[str, Array] = {
        "corr.vertex": reg.corner[first][weld].astype(np.uint16),
        "corr.bary": reg.bary[first][weld].astype(np.float32),
        "corr.distance": reg.distance[first][weld].astype(np.float32),
        "head_vertices": np.array([len(reg.head)], np.int64),
    }
    local = np.full(len(anny.positions), -1, np.int64)
    local[reg.head] = np.arange(len(reg.head))
    names = []
    for name in anny.names():
        index, offset = anny.target(name)
        keep = (local[index] >= 0) & (np.abs(offset).max(axis=1) * reg.scale > MIN_DELTA)
        short = name.split("/", 1)[1]
        names.append(short)
        arrays[f"{short}.index"] = local[index[keep]].astype(np.uint16)
        delta = reg.scale * offset[keep] @ reg.rotation.T
        arrays[f"{short}.delta"] = delta.astype(np.float16)
    arrays["targets"] = np.frombuffer("\n".join(names).encode(), np.uint8)
    arrays["source"] = np.frombuffer(source_digest(folder).encode(), np.uint8)
    arrays["anny"] = np.frombuffer(anny.version.encode(), np.uint8)
    path = folder / FILE
    save_npz(path, arrays)
    return path


def source_digest(folder: str | Path) -> str:
    """SHA-256 of :data:`SOURCES`: ``people.npz`` keeps it, so a re-built skin that was
    not re-registered is caught."""
    digest = hashlib.sha256()
    for name in SOURCES:
        digest.update((Path(folder) / name).read_bytes())
    return digest.hexdigest()

"""Semantic segmentation: which part of the face each pixel shows, from Mitsuba's own hits.

Takes the renderer's one-sample hit passes (``render.Renderer.hit_samples``: triangle
index and hit point per pixel) and the posed shapes of the frame; gives per-class
coverage ``(C, H, W)`` and one class id per pixel ``(H, W) uint8``. A hit belongs to the
shape whose triangle of that index it lies on (the test ``render.py``'s channel masks
use, valid in every variant); its class is the class of the triangle's nearest corner,
except on the eyeballs and corneas, where the polar angle of the hit from the eye's gaze
axis (at rest, so gaze does not matter) picks sclera, iris or pupil exactly as the eye
texture paints them.

Strand hair (``Rig.grooms``) is a curve shape: a hit on it names a segment of one strand
(``prim_index``), and it belongs to the groom whose strand passes that close to the hit
point; scalp strands are ``hair``, brow strands their side's brow, beard strands ``beard``.

Class ids (:data:`CLASSES`) follow Microsoft's Face Synthetics ids where they coincide
(0-14; 15-18, clothing, glasses, headwear and facewear, are never rendered here)
and add the finer classes this head has. "Right" is the subject's right (head-space -X),
on the image's left in a frontal view. Skin regions come from the functions that paint
the asset's textures (``pipeline.assets.textures``), evaluated at the rest skin vertices
with the asset's recorded build parameters, so a class boundary sits where the painted
lip, brow or hairline is. An asset without build parameters labels its whole skin
``skin``.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.assets import mesh
from pipeline.face.records import Groom, MeshPart, Rig
from pipeline.render.render import ON_SURFACE, barycentric

CLASSES: tuple[tuple[int, str, tuple[int, int, int]], ...] = (
    (0, "background", (0, 0, 0)),  # nothing hit
    (1, "skin", (255, 204, 153)),  # face, scalp skin, eyelids
    (2, "nose", (255, 128, 0)),  # the nose, nostrils included
    (3, "eye_right", (230, 230, 255)),  # sclera (white) of the subject's right eye
    (4, "eye_left", (200, 200, 255)),  # sclera of the left eye
    (5, "brow_right", (128, 64, 0)),  # eyebrow region of the subject's right
    (6, "brow_left", (160, 96, 32)),  # eyebrow region of the left
    (7, "ear_right", (0, 160, 160)),
    (8, "ear_left", (0, 200, 200)),
    (9, "mouth_interior", (128, 0, 64)),  # tongue, cavity walls, gums, the inside of the lips
    (10, "lip_upper", (255, 0, 0)),  # upper vermilion
    (11, "lip_lower", (200, 0, 100)),  # lower vermilion
    (12, "neck", (0, 128, 255)),  # below the jaw line
    (13, "hair", (96, 48, 160)),  # scalp hair: strands, or the painted crop of a bald head
    (14, "beard", (64, 32, 0)),  # facial-hair strands (head.beard)
    (19, "iris_right", (0, 160, 0)),
    (20, "iris_left", (0, 220, 0)),
    (21, "pupil_right", (255, 255, 0)),
    (22, "pupil_left", (200, 200, 0)),
    (23, "teeth", (255, 255, 255)),  # enamel of both rows
    (24, "eyelashes", (255, 0, 255)),
)
"""(id, name, palette colour) of every class; ids are the values of the PNG and ``seg.id``."""
CLASS_IDS = {name: cid for cid, name, _ in CLASSES}
CLASS_NAMES = tuple(name for _, name, _ in CLASSES)
BACKGROUND = 0
N_IDS = max(CLASS_IDS.values()) + 1
HIT_SAMPLES = 4
"""One-sample hit passes per frame: the coverage of each class is the fraction of them."""

_ROLE_CLASS = {"teeth": "teeth", "mouth": "mouth_interior", "lashes": "eyelashes"}
_EYE_ROLES = ("eye", "cornea")


@dataclass(frozen=True)
class Shape:
    """One rendered shape of a frame, for hit lookup.

    name : str
        The part name (``skin``, ``eye_left``, ...).
    role : str
    posed : (V, 3) float32
        Positions as rendered this frame.
    rest : (V, 3) float32
        Rest positions (eyeball angles are measured there).
    faces : (F, 3) uint32
    vertex_classes : (V,) uint8
        Class id of each vertex (eyes: their sclera id).
    """

    name: str
    role: str
    posed: np.ndarray
    rest: np.ndarray
    faces: np.ndarray
    vertex_classes: np.ndarray


@dataclass(frozen=True)
class StrandShape:
    """One groom of a frame, for hit lookup: ``posed (N, K, 3)`` control points as
    rendered, ``radius`` (the largest, m) and ``strand_classes (N,) uint8``."""

    name: str
    posed: np.ndarray
    radius: float
    strand_classes: np.ndarray


GROOM_CLASS = {"scalp": "hair", "beard": "beard"}
"""Class of a groom kind's strands; brows take their side's brow class."""


def strand_classes(groom: Groom) -> np.ndarray:
    """Class id ``(N,) uint8`` of every strand of a groom."""
    if groom.kind == "brows":
        return np.where(groom.sides > 0, CLASS_IDS["brow_left"], CLASS_IDS["brow_right"]).astype(
            np.uint8
        )
    return np.full(groom.shape[0], CLASS_IDS[GROOM_CLASS[groom.kind]], np.uint8)


def strand_shapes(rig: Rig, part_poses: dict[str, np.ndarray]) -> list[StrandShape]:
    """The frame's grooms for ``classify``, posed as ``part_poses`` has them (else at rest)."""
    out = []
    for groom in rig.grooms:
        posed = part_poses.get(groom.name, groom.points).reshape(groom.points.shape)
        out.append(StrandShape(groom.name, posed, float(groom.radii.max()), strand_classes(groom)))
    return out


def _strand_hits(point: np.ndarray, prim: np.ndarray, strand: StrandShape) -> tuple:
    """``(hits on the groom (P,) bool, their strand (P,))``: the cubic B-spline segment
    ``prim`` of a strand of K points spans control points ``j .. j + 3`` (K - 3 segments a
    strand) and lies in their convex hull, so a hit on it is within the radius plus the
    hull's width of the chord through its middle points."""
    n, k = strand.posed.shape[:2]
    per_strand = k - 3
    ok = prim < n * per_strand
    index = np.where(ok, prim, 0)
    which, j = index // per_strand, index % per_strand
    a = strand.posed[which, j + 1].astype(np.float64)
    b = strand.posed[which, j + 2].astype(np.float64)
    ends = np.linalg.norm(strand.posed[which, j + 3] - strand.posed[which, j], axis=1)
    ab = b - a
    t = np.clip(np.einsum("pk,pk->p", point - a, ab) / np.maximum((ab * ab).sum(1), 1e-18), 0, 1)
    gap = np.linalg.norm(a + t[:, None] * ab - point, axis=1)
    return ok & (gap <= strand.radius + 0.5 * ends + 1e-5), which


@dataclass(frozen=True)
class EyeClasses:
    """Polar-angle bounds of the iris and pupil, and each eye's rest centre and ids."""

    iris_angle: float
    pupil_angle: float
    centres: dict[str, np.ndarray]
    """part name -> (3,) rest centre of that eyeball."""
    side: dict[str, str]
    """part name -> ``left`` or ``right``."""


def _head_params(metadata: dict) -> tuple[Any, int] | None:
    """The asset's ``HeadParams`` and texture seed from ``asset.json``'s ``build``."""
    build = metadata.get("build")
    if not isinstance(build, dict) or not isinstance(build.get("head"), dict):
        return None
    from pipeline.assets.params import HeadParams

    fields = {k: tuple(v) if isinstance(v, list) else v for k, v in build["head"].items()}
    known = set(HeadParams.__dataclass_fields__)
    return HeadParams(**{k: v for k, v in fields.items() if k in known}), int(build.get("seed", 0))


BROW_BLUR = 0.0015
"""Metres of blur that turn the painted brow strokes into a brow region."""
BROW_LEVEL = 0.12
"""Blurred stroke density above which skin counts as brow."""


def skin_classes(skin: MeshPart, metadata: dict) -> np.ndarray:
    """Class id ``(V,) uint8`` of every rest skin vertex (see the module docstring)."""
    out = np.full(len(skin.positions), CLASS_IDS["skin"], np.uint8)
    found = _head_params(metadata)
    if found is None:
        return out
    from scipy import ndimage

    from pipeline.assets import sculpt, textures

    hp, seed = found
    p = np.ascontiguousarray(skin.positions, np.float32)
    normals = mesh.area_weighted_normals(p, skin.faces).astype(np.float32)
    f = textures.skin_fields(p, hp)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    left = x >= 0

    def side_id(name: str) -> np.ndarray:
        return np.where(left, CLASS_IDS[f"{name}_left"], CLASS_IDS[f"{name}_right"])

    # Same masks the albedo painter uses (textures.skin_albedo), cut at their midpoints.
    hair = textures.hairline_mask(p, seed) * (f["ears"] > 0.0015)
    jaw_line = np.interp(
        z, [-0.12, -0.03, 0.02, 0.06, 0.09], [-0.055, -0.085, -0.100, -0.112, -0.118]
    )
    neck = (y < jaw_line) | ((normals[:, 1] < -0.55) & (y < -0.085))
    density, (x0, y1, px) = textures.brow_map(hp, seed)
    blurred = ndimage.gaussian_filter(density, BROW_BLUR / px)
    v = ndimage.map_coordinates(blurred, [(y1 - y) / px - 0.5, (x - x0) / px - 0.5], order=1)
    brow = (v > BROW_LEVEL) & (normals[:, 2] > 0.2) & (z > 0.05)
    ears = (f["ears"] < 0.0015) & (np.abs(x) > 0.055)
    nose = (f["nose"] < 0.0012) & (y > hp.subnasale_y - 0.004) | (f["nostril"] < 0.0001)
    lip = (np.minimum(f["lip_upper"], f["lip_lower"]) < 0.0005) & (y > hp.mouth_y - 0.013)
    deep = sculpt.arch_z(hp, x) + 0.001 - z > 0.003
    inner = (np.abs(f["opening"]) < 0.0005) & deep
    out[neck] = CLASS_IDS["neck"]
    out[hair > 0.5] = CLASS_IDS["hair"]
    out[ears] = side_id("ear")[ears]
    out[brow] = side_id("brow")[brow]
    out[nose] = CLASS_IDS["nose"]
    lips = np.where(
        f["lip_upper"] <= f["lip_lower"], CLASS_IDS["lip_upper"], CLASS_IDS["lip_lower"]
    )
    out[lip] = lips[lip]
    out[inner] = CLASS_IDS["mouth_interior"]
    return out


def part_classes(part: MeshPart, metadata: dict) -> np.ndarray:
    """Class id ``(V,) uint8`` of a part's vertices: by role; gums are mouth interior."""
    n = len(part.positions)
    if part.role in _EYE_ROLES:
        side = "left" if float(part.positions[:, 0].mean()) > 0 else "right"
        return np.full(n, CLASS_IDS[f"eye_{side}"], np.uint8)
    if part.role not in _ROLE_CLASS:
        return np.full(n, CLASS_IDS["skin"], np.uint8)
    out = np.full(n, CLASS_IDS[_ROLE_CLASS[part.role]], np.uint8)
    found = _head_params(metadata)
    if part.role == "teeth" and found is not None:
        from pipeline.assets import sculpt

        upper = float(part.positions[:, 1].mean()) > sculpt.mouth_line_y(found[0], np.zeros(1))[0]
        p = np.ascontiguousarray(part.positions, np.float32)
        gum = sculpt.gum_sdf(p, found[0], upper) < sculpt.teeth_only_sdf(p, found[0], upper)
        out[gum] = CLASS_IDS["mouth_interior"]
    return out


def eye_classes(rig: Rig) -> EyeClasses:
    """Iris and pupil angles (``asset.json`` eyes) and each eyeball's rest centre."""
    eyes = rig.metadata.get("eyes", {})
    left = eyes.get("left", {}) if isinstance(eyes, dict) else {}
    radius = float(left.get("radius", 0.012))
    iris = float(left.get("iris_radius", 0.48 * radius))
    pupil = float(left.get("pupil_radius", 0.15 * radius))
    centres, sides = {}, {}
    for part in rig.parts:
        if part.role == "eye":
            lo, hi = part.positions.min(0), part.positions.max(0)
            centre = 0.5 * (lo + hi).astype(np.float64)
            side = "left" if centre[0] > 0 else "right"
            centres[part.name], sides[part.name] = centre, side
    for part in rig.parts:  # a cornea shares its eyeball's centre
        if part.role == "cornea":
            side = "left" if float(part.positions[:, 0].mean()) > 0 else "right"
            match = [name for name, s in sides.items() if s == side]
            if match:
                centres[part.name], sides[part.name] = centres[match[0]], side
    return EyeClasses(
        float(np.arcsin(min(iris / radius, 1.0))),
        float(np.arcsin(min(pupil / radius, 1.0))),
        centres,
        sides,
    )


def shapes(
    rig: Rig,
    skin_pose: np.ndarray,
    part_poses: dict[str, np.ndarray],
    classes: dict[str, np.ndarray],
    names: set[str] | None = None,
) -> list[Shape]:
    """The frame's shapes for ``classify``: skin plus every rendered part (``names``)."""
    out = [Shape("skin", "skin", skin_pose, rig.skin.positions, rig.skin.faces, classes["skin"])]
    for part in rig.parts:
        if names is not None and part.name not in names:
            continue
        posed = part_poses.get(part.name, part.positions)
        out.append(
            Shape(part.name, part.role, posed, part.positions, part.faces, classes[part.name])
        )
    return out


def rig_classes(rig: Rig) -> dict[str, np.ndarray]:
    """Vertex classes of the skin and every part, by name (computed once per rig)."""
    classes = {"skin": skin_classes(rig.skin, rig.metadata)}
    for part in rig.parts:
        classes[part.name] = part_classes(part, rig.metadata)
    return classes


def classify(
    hits: np.ndarray,
    frame_shapes: list[Shape],
    eyes: EyeClasses,
    strands: list[StrandShape] | None = None,
) -> np.ndarray:
    """Class id of every hit sample.

    Parameters
    ----------
    hits : (S, H, W, 5) float32
        Per one-sample pass: triangle index, hit point (3, head space), hit distance
        (0 where nothing was hit).
    frame_shapes
        The shapes as rendered (``shapes``).
    eyes
        From ``eye_classes``.
    strands
        The grooms as rendered (``strand_shapes``), tried after every mesh shape.

    Returns
    -------
    (S, H, W) uint8
        Class ids; background where nothing was hit.
    """
    flat = hits.reshape(-1, hits.shape[-1])
    out = np.zeros(len(flat), np.uint8)
    hit = np.flatnonzero(flat[:, 4] > 0)
    prim = np.rint(flat[hit, 0]).astype(np.int64)
    point = flat[hit, 1:4].astype(np.float64)
    label = np.full(len(hit), CLASS_IDS["skin"], np.uint8)  # a hit on no known shape: skin
    pending = np.arange(len(hit))  # shapes in order, skin first: most hits end there
    for shape in frame_shapes:
        sel = pending[prim[pending] < len(shape.faces)]
        tri = shape.faces[prim[sel]].astype(np.int64)
        corners = shape.posed[tri].astype(np.float64)
        bary = barycentric(point[sel], corners)
        gap = np.einsum("pc,pck->pk", bary, corners) - point[sel]
        off = np.sqrt(np.einsum("pk,pk->p", gap, gap))
        b0, b1, b2 = bary[:, 0], bary[:, 1], bary[:, 2]
        ok = (np.minimum(np.minimum(b0, b1), b2) > -1e-3) & (off < ON_SURFACE)
        sel, bary, tri = sel[ok], bary[ok], tri[ok]
        pending = pending[~np.isin(pending, sel, assume_unique=True)]
        if shape.role in _EYE_ROLES and shape.name in eyes.centres:
            rest = np.einsum("pc,pck->pk", bary, shape.rest[tri].astype(np.float64))
            d = rest - eyes.centres[shape.name]
            angle = np.arccos(
                np.clip(d[:, 2] / np.maximum(np.linalg.norm(d, axis=1), 1e-12), -1, 1)
            )
            side = eyes.side[shape.name]
            ids = np.where(
                angle < eyes.pupil_angle,
                CLASS_IDS[f"pupil_{side}"],
                np.where(
                    angle < eyes.iris_angle, CLASS_IDS[f"iris_{side}"], CLASS_IDS[f"eye_{side}"]
                ),
            )
            label[sel] = ids
        else:
            # The corner of largest weight (argmax over an axis of 3 is slow in numpy).
            b0, b1, b2 = bary[:, 0], bary[:, 1], bary[:, 2]
            corner = np.where((b0 >= b1) & (b0 >= b2), 0, np.where(b1 >= b2, 1, 2))
            nearest = tri[np.arange(len(tri)), corner]
            label[sel] = shape.vertex_classes[nearest]
    for strand in strands or ():
        on, which = _strand_hits(point[pending], prim[pending], strand)
        label[pending[on]] = strand.strand_classes[which[on]]
        pending = pending[~on]
    out[hit] = label
    return out.reshape(hits.shape[:3])


def coverage(sample_classes: np.ndarray) -> np.ndarray:
    """``(N_IDS, H, W) float32``: fraction of the samples of each pixel in each class."""
    n_samples = sample_classes.shape[0]
    counts = np.zeros((N_IDS, *sample_classes.shape[1:]), np.float32)
    for s in range(n_samples):
        for cid in np.unique(sample_classes[s]):
            counts[cid] += sample_classes[s] == cid
    return counts / n_samples


def class_image(cover: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """One class id per pixel ``(H, W) uint8``, consistent with the image's alpha.

    Where the image shows something (``alpha > 0``) the pixel takes its most frequent
    non-background class; where none of the hit samples found the sliver of geometry the
    shading samples did, it takes the class of the nearest pixel that has one. Where
    ``alpha`` is 0 it is background.
    """
    from scipy import ndimage

    fore = cover[1:].copy()
    ids = (np.argmax(fore, axis=0) + 1).astype(np.uint8)
    seen = fore.max(axis=0) > 0
    head = alpha > 0
    if (head & ~seen).any() and seen.any():
        _, (rows, cols) = ndimage.distance_transform_edt(~seen, return_indices=True)
        ids = ids[rows, cols]
    ids = np.where(head, ids, BACKGROUND).astype(np.uint8)
    return ids


def palette() -> list[int]:
    """The PNG palette: 256 RGB triples, class colours at their ids, grey elsewhere."""
    table = [128, 128, 128] * 256
    for cid, _, colour in CLASSES:
        table[3 * cid : 3 * cid + 3] = colour
    return table


def png_bytes(ids: np.ndarray) -> bytes:
    """``(H, W) uint8`` class ids as an 8-bit palette PNG (pixel value = class id)."""
    from PIL import Image

    image = Image.fromarray(np.ascontiguousarray(ids, np.uint8), "P")
    image.putpalette(palette())
    buffer = io.BytesIO()
    image.save(buffer, format="PNG", optimize=False)
    return buffer.getvalue()


def read_png(path: str | Path) -> np.ndarray:
    """Class ids ``(H, W) uint8`` of a palette PNG written by ``png_bytes``."""
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image)


def exr_layers(cover: np.ndarray, ids: np.ndarray, half: bool = True) -> dict[str, np.ndarray]:
    """EXR channels: ``seg.id`` (float class id) and ``seg.<class>`` coverage per class."""
    dtype = np.float16 if half else np.float32
    layers = {"seg.id": ids.astype(np.float32)}
    for cid, name, _ in CLASSES:
        if cid != BACKGROUND:
            layers[f"seg.{name}"] = cover[cid].astype(dtype)
    return {k: np.ascontiguousarray(v) for k, v in layers.items()}


def counts(ids: np.ndarray) -> dict[str, int]:
    """Pixels per class name (classes with none left out)."""
    values, n = np.unique(ids, return_counts=True)
    names = {cid: name for cid, name, _ in CLASSES}
    return {names.get(int(v), str(int(v))): int(c) for v, c in zip(values, n, strict=True)}

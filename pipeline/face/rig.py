"""Head asset + deformation zones as flat arrays in the rest pose.

Takes a ``JobConfig`` (asset folder, zone geometry) and gives a ``Rig``: the skin
mesh and the static parts in head space (``pipeline.conventions``), each zone's
vertex selection (seed 1.6, computed once here, never per frame) and each zone's
displacement basis, the per-vertex displacement at contraction factor 1 of the
zone's linear rule (seed eq. 1.12 and chapter 3's rectangle rule).

Mechanisms (``mechanisms:`` in the config, ``pipeline.config.mechanisms``) are resolved here
too: point references become head-space points, each muscle becomes a displacement
basis ``(V, 3)`` (``pipeline.face.muscles``), the jaw a hinge plus per-vertex weights (also
for the moving static parts: lower teeth, mouth floor) and the eyelids per-eye lid
weights, rotation angles and eyeball clearances. Channels are ordered zones (config
order), muscles, ``jaw_open``, then the eyelid channels.

The asset folder holds ``asset.json`` (parts, textures, metadata), one OBJ per part,
``groups.npz`` (named vertex groups of the skin) and ``landmarks.json``.

The parsed meshes and the derived arrays (``derive``) are kept in the disk cache
(``pipeline.face.cache``), keyed by the asset's bytes, the zones and mechanisms and the
code that derives them (``derivation_version``); a rebuild takes seconds, a cache hit
a few hundredths.
"""

from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.config import JobConfig, ZoneConfig
from pipeline.config.mechanisms import (
    EYELID_CHANNELS,
    JAW_CHANNEL,
    EyelidsConfig,
    JawConfig,
    MechanismsConfig,
    MuscleConfig,
    PointRef,
)
from pipeline.config.mechanisms import channel_names as mechanism_channels
from pipeline.config.person import IdentityParams
from pipeline.conventions import FACE_DTYPE, FORWARD_AXIS, POSITION_DTYPE, UP_AXIS
from pipeline.errors import AssetError
from pipeline.face import attach, cache, hair, identity, people, records
from pipeline.face import muscles as muscle_math
from pipeline.face.records import (
    EyelidArrays,
    JawArrays,
    MeshPart,
    MovingPart,
    MuscleArrays,
    Rig,
    eye_geometry,
    frozen,
)

RECT_DEPTH_PER_UP = 0.1
"""Seed chapter 3: a rectangle zone's vertex moves 0.1 into the depth per unit it rises
("pri posúvaní vertexov nahor ... sa vertex posúva do hĺbky"): depth points into the
head (-z here), so a rising brow slides back over the curving forehead."""


def load_mesh(path: Path, name: str, role: str) -> MeshPart:
    """Load one OBJ with trimesh, keeping its vertex order (zones index into it)."""
    import trimesh

    try:
        mesh = trimesh.load(str(path), process=False, maintain_order=True, force="mesh")
    except Exception as exc:  # trimesh raises many types for a bad file
        raise AssetError(f"{path}: cannot load mesh: {exc}") from None
    uv = getattr(mesh.visual, "uv", None)
    positions = np.ascontiguousarray(mesh.vertices, dtype=POSITION_DTYPE)
    faces = np.ascontiguousarray(mesh.faces, dtype=FACE_DTYPE)
    if len(faces) == 0:
        raise AssetError(f"{path}: mesh has no faces")
    uvs = None if uv is None or len(uv) != len(positions) else np.ascontiguousarray(uv, np.float32)
    return MeshPart(
        name, role, frozen(positions), frozen(faces), None if uvs is None else frozen(uvs)
    )


def read_metadata(folder: str | Path) -> dict:
    """``asset.json`` of an asset folder."""
    meta_path = Path(folder) / "asset.json"
    try:
        return json.loads(meta_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise AssetError(f"{meta_path}: cannot read asset metadata: {exc}") from None


def parse_parts(folder: str | Path, metadata: dict) -> tuple[MeshPart, tuple[MeshPart, ...]]:
    """(skin, other parts) parsed from the asset's OBJ files, in ``asset.json`` order."""
    folder = Path(folder)
    skin = None
    parts = []
    for entry in metadata.get("parts", []):
        part = load_mesh(folder / entry["file"], entry["name"], entry["role"])
        if entry["role"] == "skin":
            skin = part
        else:
            parts.append(part)
    if skin is None:
        raise AssetError(f"{folder / 'asset.json'}: no part with role 'skin'")
    return skin, tuple(parts)


def load_asset(
    folder: str | Path, key: str | None = None
) -> tuple[MeshPart, tuple[MeshPart, ...], dict, dict, dict]:
    """Read an asset folder: (skin, other parts, textures, landmarks, metadata).

    With ``key`` (``asset_digests``' folder digest) the parsed meshes come from the disk
    cache (``pipeline.face.cache``, entry ``meshes``) when it has them: an npz reads in a
    fraction of the OBJ parse and needs no trimesh.
    """
    folder = Path(folder)
    metadata = read_metadata(folder)
    if key is None:
        skin, parts = parse_parts(folder, metadata)
    else:
        mesh_key = cache.digest([derivation_version(), key])
        skin, parts = cache.cached("meshes", mesh_key, lambda: parse_parts(folder, metadata))
    meta_path = folder / "asset.json"
    textures = {role: folder / name for role, name in metadata.get("textures", {}).items()}
    for role, path in textures.items():
        if not path.is_file():
            raise AssetError(f"{meta_path}: texture '{role}' missing: {path}")
    landmarks_path = folder / "landmarks.json"
    landmarks = json.loads(landmarks_path.read_text()) if landmarks_path.is_file() else {}
    return skin, parts, textures, landmarks, metadata


def load_groups(folder: str | Path) -> dict[str, np.ndarray]:
    """Named vertex groups of the skin: name -> sorted ``(n,) uint32`` indices."""
    path = Path(folder) / "groups.npz"
    if not path.is_file():
        return {}
    with np.load(path) as data:
        return {k: data[k] for k in data.files if not k.endswith(".weights")}


def load_group_weights(folder: str | Path, n_vertices: int) -> dict[str, np.ndarray]:
    """Named vertex groups as dense weights: name -> ``(V,) float32`` in [0, 1].

    A group's ``<name>.weights`` array (one weight per listed vertex) is used when
    present, else its vertices get weight 1; vertices outside the group get 0.
    """
    path = Path(folder) / "groups.npz"
    if not path.is_file():
        return {}
    out = {}
    with np.load(path) as data:
        for name in data.files:
            if name.endswith(".weights"):
                continue
            index = data[name].astype(np.int64)
            dense = np.zeros(n_vertices, np.float32)
            weights_key = f"{name}.weights"
            dense[index] = data[weights_key] if weights_key in data.files else 1.0
            out[name] = np.clip(dense, 0.0, 1.0)
    return out


@dataclass(frozen=True)
class AssetPoints:
    """What point references resolve against: rest skin, landmarks, groups, eyes."""

    positions: np.ndarray
    landmarks: dict
    groups: dict[str, np.ndarray]
    eye_centres: np.ndarray | None
    eye_radii: np.ndarray | None
    faces: np.ndarray | None = None
    """Skin triangles: muscle bases slide along and diffuse over them (None: neither)."""


def resolve_point(ref: PointRef, points: AssetPoints, where: str) -> np.ndarray:
    """Head-space ``(3,) float64`` of a point reference (``pipeline.config.mechanisms``).

    Raises ``AssetError`` with ``where`` when the asset lacks a landmark or group.
    """
    found = []
    for item in ref.refs:
        if not isinstance(item, str):
            found.append(np.asarray(item, np.float64))
            continue
        kind, _, name = item.partition(":")
        if item in ("eye_left", "eye_right"):
            if points.eye_centres is None:
                raise AssetError(f"{where}: '{item}': the asset gives no eye centres")
            found.append(points.eye_centres[0 if item == "eye_left" else 1])
        elif kind == "ibug":
            ibug = points.landmarks.get("ibug68")
            if not ibug or len(ibug) <= int(name):
                raise AssetError(f"{where}: '{item}': the asset has no iBUG-68 landmarks")
            found.append(points.positions[int(ibug[int(name)])].astype(np.float64))
        elif kind == "landmark":
            named = points.landmarks.get("named", {})
            if name not in named:
                known = ", ".join(sorted(named)) or "none"
                raise AssetError(f"{where}: unknown landmark '{name}' (asset has: {known})")
            found.append(points.positions[int(named[name])].astype(np.float64))
        else:  # group: weighted centroid
            if name not in points.groups:
                raise AssetError(f"{where}: unknown vertex group '{name}'")
            w = points.groups[name].astype(np.float64)
            found.append((w[:, None] * points.positions).sum(0) / max(w.sum(), 1e-12))
    point = np.mean(found, axis=0) + np.asarray(ref.offset, np.float64)
    point[FORWARD_AXIS] -= ref.depth
    return point


def _restriction(
    muscle: MuscleConfig, positions: np.ndarray, groups: dict[str, np.ndarray], front_z: float
) -> np.ndarray:
    """Per-vertex ``(V,) float64`` factor: group, excluded groups, depth cut."""
    weight = np.ones(len(positions))
    for name in ((muscle.group,) if muscle.group else ()) + muscle.exclude:
        if name not in groups:
            known = ", ".join(sorted(groups)) or "none"
            raise AssetError(f"{muscle.where}: unknown vertex group '{name}' (asset has: {known})")
    if muscle.group:
        weight *= groups[muscle.group]
    for name in muscle.exclude:
        weight *= 1.0 - groups[name]
    z_min = front_z - muscle.depth
    return weight * muscle_math.depth_restriction(positions[:, FORWARD_AXIS], z_min, muscle.smooth)


SMOOTHING_GAIN_MAX = 3.0
"""Most a smoothed basis is scaled up to give back the raw basis's motion at its insertion."""


def _insertion_gain(
    positions: np.ndarray, raw: np.ndarray, smoothed: np.ndarray, insertion: np.ndarray
) -> float:
    """Factor that makes the smoothed basis move the insertion's nearest vertex as far as
    the raw one (smoothing averages the peak away: ``pull`` keeps its meaning)."""
    vertex = int(np.argmin(np.sum((positions - insertion) ** 2, axis=1)))
    raw_length = float(np.linalg.norm(raw[vertex]))
    smoothed_length = float(np.linalg.norm(smoothed[vertex]))
    if smoothed_length <= 0.0:
        return 1.0
    return float(np.clip(raw_length / smoothed_length, 1.0, SMOOTHING_GAIN_MAX))


def build_muscles(
    muscles: tuple[MuscleConfig, ...], points: AssetPoints, first_channel: int
) -> MuscleArrays:
    """Every muscle's basis at Cf = 1 (``pipeline.face.muscles``), once.

    A linear muscle's raw Waters basis slides along the skin and gains its bulge, and a
    ``smooth`` one is then smoothed before its restriction (``pipeline.face.muscles``).
    """
    # Here, not at the top: pipeline.assets.mesh pulls in scikit-image and scipy.sparse,
    # which a rig read from the cache (a dry run) never needs.
    from pipeline.assets.mesh import vertex_normals

    positions = points.positions
    normals = None if points.faces is None else vertex_normals(positions, points.faces)
    along = None if normals is None else muscle_math.slide_normals(positions, normals)
    bases, keeps, centres, insertions = [], [], [], []
    for muscle in muscles:
        if muscle.type == "linear":
            a = resolve_point(muscle.attachment, points, muscle.where)
            i = resolve_point(muscle.insertion, points, muscle.where)
            length = float(np.linalg.norm(i - a))
            if length < 1e-6:
                raise AssetError(f"{muscle.where}: attachment and insertion coincide")
            keep = _restriction(muscle, positions, points.groups, max(a[2], i[2]))
            shape = (np.radians(muscle.angle), muscle.start * length, muscle.end * length)
            try:
                basis = muscle_math.linear_basis(
                    positions, a, i, *shape, muscle.pull, None, muscle.smooth
                )
            except ValueError as exc:
                raise AssetError(f"{muscle.where}: muscle '{muscle.name}': {exc}") from None
            if normals is not None:
                if muscle.slide:
                    surface = along
                    if muscle.slide_smoothing:
                        moved = np.any(basis != 0.0, axis=1)
                        surface = muscle_math.smoothed_normals(
                            positions, along, moved, muscle.slide_smoothing
                        )
                    basis = muscle_math.slide(basis, surface)
                if muscle.bulge:
                    falloff = muscle_math.linear_falloff(positions, a, i, *shape, muscle.smooth)
                    at_insertion = muscle_math.linear_falloff(i[None], a, i, *shape, muscle.smooth)
                    basis = basis + muscle.bulge * (falloff / at_insertion[0])[:, None] * normals
        else:
            a = i = resolve_point(muscle.centre, points, muscle.where)
            keep = _restriction(muscle, positions, points.groups, a[2])
            basis = muscle_math.sphincter_basis(
                positions, a, muscle.semi_axes, muscle.squeeze, muscle.pucker, None, muscle.smooth
            )
        bases.append(np.asarray(basis, np.float64))
        keeps.append(keep)
        centres.append(a)
        insertions.append(i)
    n = len(muscles)
    smoothed = [k for k, m in enumerate(muscles) if m.smooth and m.type == "linear"]
    for sigma in sorted({muscles[k].smoothing for k in smoothed}):
        group = [k for k in smoothed if muscles[k].smoothing == sigma]
        fields = muscle_math.smooth_fields(positions, np.array([bases[k] for k in group]), sigma)
        for k, basis in zip(group, fields, strict=True):
            bases[k] = basis * _insertion_gain(positions, bases[k], basis, insertions[k])
    for k, muscle in enumerate(muscles):
        bases[k] = (bases[k] * keeps[k][:, None]).astype(np.float32)
        if not np.any(bases[k]):
            raise AssetError(f"{muscle.where}: muscle '{muscle.name}' moves no vertex of the skin")
    return MuscleArrays(
        names=tuple(m.name for m in muscles),
        kinds=tuple(m.type for m in muscles),
        channels=frozen(np.arange(first_channel, first_channel + n, dtype=np.int64)),
        basis=frozen(np.array(bases, np.float32).reshape(n, len(positions), 3)),
        centres=frozen(np.array(centres, np.float32).reshape(n, 3)),
        insertions=frozen(np.array(insertions, np.float32).reshape(n, 3)),
    )


MOUTH_FLOOR_BAND = 0.01
"""Metres over which the mouth cavity's weight goes from 0 (roof) to 1 (floor)."""

COMMISSURE_JAW_SHARE = 0.43
"""Fraction of the jaw's motion the commissures take (``commissure_jaw_weights``)."""
COMMISSURE_RADIUS = 0.035
"""Metres from each commissure's centre over which that share falls to 0."""
COMMISSURE_DEPTH = 0.010
"""Metres behind the commissure's surface point (iBUG 48/54) where the share's centre
lies, inside the corner's pocket, whose inner faces it also carries."""
COMMISSURE_MIDLINE = 0.016
"""Metres off the midline over which the share fades in: the upper lip there hangs from
the maxilla, and a share of 0.01 on the philtrum folded it at AU 27."""


def commissure_jaw_weights(weights: np.ndarray, points: AssetPoints) -> np.ndarray:
    """Jaw weights with a share of the jaw's motion added about each mouth corner.

    The corner, where the fixed upper lip meets the lower one's falling share, otherwise
    stays put while the lower lip right beside it drops: without the share the open jaw
    folds the lower lip's meeting faces by the corner (AU 27: 31.3 deg, 3 flipped faces;
    21.8 deg and none with it). The share ``COMMISSURE_JAW_SHARE * b`` joins the asset's
    weights as ``1 - (1 - w)(1 - s)``, which keeps them in [0, 1] and a weight of 1 at 1;
    ``b`` is ``1 - smoothstep(d / COMMISSURE_RADIUS)`` of the distance ``d`` to the nearer
    commissure's centre, times ``smoothstep(|x| / COMMISSURE_MIDLINE)``. Unchanged
    without iBUG-68.
    """
    ibug = points.landmarks.get("ibug68")
    if not ibug or len(ibug) < 68:
        return weights
    p = points.positions.astype(np.float64)
    bump = np.zeros(len(p))
    for corner in (48, 54):
        centre = p[int(ibug[corner])].copy()
        centre[FORWARD_AXIS] -= COMMISSURE_DEPTH
        distance = np.linalg.norm(p - centre, axis=1)
        bump = np.maximum(bump, 1.0 - muscle_math.smoothstep(distance / COMMISSURE_RADIUS))
    bump *= muscle_math.smoothstep(np.abs(p[:, 0]) / COMMISSURE_MIDLINE)
    share = COMMISSURE_JAW_SHARE * bump
    return (1.0 - (1.0 - weights) * (1.0 - share)).astype(np.float32)


def _jaw_hinge(metadata: dict) -> tuple[np.ndarray, np.ndarray] | None:
    """Hinge point and axis from ``asset.json``: ``jaw_hinge: {point: [x, y, z], axis: [...]}``."""
    hinge = metadata.get("jaw_hinge")
    if not isinstance(hinge, dict) or "point" not in hinge:
        return None
    point = np.asarray(hinge["point"], np.float64)
    return point, np.asarray(hinge.get("axis", (1, 0, 0)), np.float64)


def build_jaw(
    jaw: JawConfig,
    points: AssetPoints,
    parts: tuple[MeshPart, ...],
    metadata: dict,
    channel: int,
) -> JawArrays:
    """Hinge, skin weights (the asset's ``jaw`` group) and the parts that follow."""
    hinge = _jaw_hinge(metadata)
    pivot = resolve_point(jaw.hinge, points, jaw.where) if jaw.hinge is not None else None
    if pivot is None:
        if hinge is None:
            raise AssetError(f"{jaw.where}: jaw: asset.json gives no jaw hinge; set 'hinge'")
        pivot = hinge[0]
    axis = (
        np.asarray(jaw.axis, np.float64)
        if jaw.axis is not None
        else (hinge[1] if hinge is not None else np.array([1.0, 0.0, 0.0]))
    )
    axis = axis / np.linalg.norm(axis)
    # A positive angle must open the mouth: a point in front of and below the hinge
    # (the chin) goes down. Flip an axis given the other way round.
    chin = pivot + np.array([0.0, -0.08, 0.07])
    if np.cross(axis, chin - pivot)[UP_AXIS] > 0:
        axis = -axis
    if "jaw" not in points.groups:
        raise AssetError(f"{jaw.where}: jaw: the asset has no 'jaw' vertex group")
    weights = points.groups["jaw"].astype(np.float32)
    if "lip_upper" in points.groups:
        # The upper lip hangs from the maxilla: where the asset's jaw weights reach into
        # it along the closed-mouth line, the open jaw would drag it down past the lower lip.
        weights = weights * (1.0 - points.groups["lip_upper"].astype(np.float32))
    weights = commissure_jaw_weights(weights, points)
    moving = []
    stomion = _stomion_y(points)
    for part in parts:
        name = part.name.lower()
        if part.role in ("teeth", "tongue") and (
            "lower" in name or "bottom" in name or part.role == "tongue"
        ):
            moving.append(MovingPart(part.name, frozen(np.ones(len(part.positions), np.float32))))
        elif part.role == "mouth" and stomion is not None:
            # The cavity's floor goes with the mandible, its roof stays with the skull.
            y = part.positions[:, UP_AXIS].astype(np.float64)
            w = muscle_math.smoothstep((stomion + 0.5 * MOUTH_FLOOR_BAND - y) / MOUTH_FLOOR_BAND)
            moving.append(MovingPart(part.name, frozen(w.astype(np.float32))))
    return JawArrays(
        channel,
        frozen(pivot.astype(np.float64)),
        frozen(axis),
        float(np.radians(jaw.max_angle)),
        frozen(weights),
        tuple(moving),
    )


def _stomion_y(points: AssetPoints) -> float | None:
    ibug = points.landmarks.get("ibug68")
    if not ibug or len(ibug) < 68:
        return None
    return float(np.mean(points.positions[[int(ibug[62]), int(ibug[66])], UP_AXIS]))


IBUG_LIDS = {0: ((43, 44), (46, 47)), 1: ((37, 38), (40, 41))}
"""iBUG-68 upper- and lower-lid margin landmarks of the left (0) and right (1) eye."""
IBUG_CANTHI = {0: (42, 45), 1: (36, 39)}
"""iBUG-68 eye-corner landmarks of the left (0) and right (1) eye."""

CLOSE_CORNER_SOFTNESS = 0.15
"""Fraction of the fissure's height at the lid landmarks over which a closing lid's
weight (``closing_lid_weights``) bends from the fissure's height into 0 past each corner,
where the margins' parabolas meet at an angle: with exponent 1, AU 43's fold angle at
the lateral canthus was 24.8 deg at 0.05, 20.2 at 0.1 and 19.1 at 0.15."""
CLOSE_PROFILE_EXPONENT = 0.85
"""Exponent on that height ratio: the fissure is boxier than the parabolas through its
six landmarks (the asset's margins run as ``(1 - s^2)^0.6-0.8`` across the fissure), so
the ratio itself leaves the corners of the closed eye more open. At 0.7 AU 43 folded the
lateral canthus (23.1 deg). Even at 0.85 small wedges of sclera stay open at the corners:
the closed eye hides 82 % of the neutral sclera, where the whole-lid turn hid 94 %."""
CLOSE_MEDIAL_TAPER = 0.22
"""Fraction of the fissure's width over which the closing weight also fades to 0 at the
medial corner, whose caruncle pocket has a 64 deg crease at rest that the lid's last
0.4 mm of travel folded: AU 43 at 40 deg without the taper, 25.1 at 0.15, 23.6 at 0.18
and 19.2 at 0.22 (with exponent 0.75 the closed eye hid 87 % of the sclera at 0.1, 84 % at
0.22)."""

# Rising lid weights. A lid turns each skin vertex about the eye's x axis by angle * w:
# in the eye's polar coordinates (x, r, elevation) that maps elevation e to e + angle * w,
# which folds nothing as long as it increases with e (``1 + angle * dw/de > 0``; x and r
# only shear). A rising lid compresses the skin beyond its margin, so its weights are a
# profile in elevation whose slope the spans below bound, times a radial fade and a taper
# at the eye corners. The lid groups fall off over a few mm of height, which AU 5's turn
# overran: it turned the crease's faces over (fold angle 100 deg; 22 with these fields).
# A closing lid stretches that skin instead and keeps the groups: with such fields the
# closed lid dragged the brow's underside down over it.
LID_RISE = 0.3
"""Fraction of each half of the open fissure, at the margin's side, where a rising lid's
weight is already 1: it rises from 0 at the fissure's middle to 1 there (the fissure's
skin is only at the corners, where the taper holds it)."""
LID_PLATEAU_DEG = 4.0
"""Degrees of elevation past the margin (its thickness and lashes) that turn whole."""
LID_RAISE_SPANS_DEG = (100.0, 65.0)
"""Degrees of elevation (upper, lower lid) over which the rising weights fall from 1 to 0
past the plateau: at AU 5's 25 deg the steepest slope of a 100 deg smoothstep keeps 63 %
of the skin's extent (the radial fade ends the fall sooner on the socket's rim). The
lower lid's 50 deg (until 2026-12) creased the cheek below it at AU 7 (20.8 deg; 19.4 at
65) and at the happiness apex (23.0; 22 at 65)."""
LID_RADII = (0.018, 0.030)
"""Distances (m) from the eye centre over which the rising weights fade from 1 to 0: the
lids and the socket's rim turn, the brow and cheek beyond stay (over 18-24 mm the brow's
underside folded at AU 5)."""
LID_BACK = 0.006
"""Metres behind the eye centre over which the weights fade (the lining of the lids
reaching back into the socket)."""
RAISE_CANTHUS_TAPER = 0.45
"""Fraction of the fissure's width over which the rising upper lid's weights (AU 5) fade to 0
at each corner (``canthus_taper``); the rising lid need not reach
the corners: AU 5's largest fold angle at a 22 deg turn was 20 deg at 0.45, 23 at 0.5 and
29 at 0.4; at 25 deg, the lateral corner's taper at 0.3 gave 41."""
LOWER_RAISE_CANTHUS_TAPER = (0.45, 0.3)
"""(medial, lateral) taper of the rising lower lid (AU 6, 7): AU 7 straightens the lid,
so it rises nearly to the lateral corner. At 0.45 for both the lid rose as an arch and
MediaPipe read AU 6 and 7 at 44 % (53 % with the lid groups); at 0.3 for both AU 7 folded
at the medial end (32 deg, 21 now)."""


def canthus_taper(
    x: np.ndarray,
    corner_x: tuple[float, float],
    taper: float | tuple[float | None, float | None],
) -> np.ndarray:
    """``(V,)`` weight: smoothstep from 0 at either eye corner (head-space x, metres) to 1
    ``taper`` of the fissure's width inward (one fraction, or ``(medial, lateral)``, each
    at most 0.5); 0 beyond the corners. A side given as ``None`` is not faded at all."""
    medial, lateral = sorted(corner_x, key=abs)
    to_medial, to_lateral = (taper, taper) if np.isscalar(taper) else taper
    width = lateral - medial  # signed: the lateral corner is at larger |x|
    weight = np.ones(np.shape(x))
    if to_medial is not None:
        weight = weight * muscle_math.smoothstep((x - medial) / (to_medial * width))
    if to_lateral is not None:
        weight = weight * muscle_math.smoothstep((lateral - x) / (to_lateral * width))
    return weight


def closing_lid_weights(
    points: np.ndarray,
    centre: np.ndarray,
    corners: np.ndarray,
    upper_lid: np.ndarray,
    lower_lid: np.ndarray,
) -> np.ndarray:
    """``(P,)`` factor on both lid groups of a closing lid at ``points (P, 3)`` about one
    eye: the fissure's height at each x (upper minus lower ``margin_elevation``, degrees)
    over its height at the lids' landmark points, so that the turn that closes the eye at
    the landmarks closes it along its length and leaves the corners, tied to the bone, in
    place. Softly clipped to 0 past the corners (``CLOSE_CORNER_SOFTNESS``), raised to
    ``CLOSE_PROFILE_EXPONENT`` and tapered at the medial corner (``CLOSE_MEDIAL_TAPER``).
    A lid turned whole and tapered at the corners instead (until 2026-12) travelled 1.9 mm
    per mm of x there and folded the lateral canthus (AU 43: 47.9 deg fold angle)."""
    upper, lower = (
        margin_elevation(points, np.concatenate([corners, lid]), centre)
        for lid in (upper_lid, lower_lid)
    )
    height = eye_polar(upper_lid, centre)[0].mean() - eye_polar(lower_lid, centre)[0].mean()
    u = (upper - lower) / height
    d = CLOSE_CORNER_SOFTNESS
    # C1: 0 up to -d, (u + d)^2 / 4d to +d, u beyond.
    clipped = np.where(u <= -d, 0.0, np.where(u >= d, u, (u + d) ** 2 / (4.0 * d)))
    x = np.asarray(points, np.float64)[:, 0]
    corner_x = (float(corners[0, 0]), float(corners[1, 0]))
    return clipped**CLOSE_PROFILE_EXPONENT * canthus_taper(x, corner_x, (CLOSE_MEDIAL_TAPER, None))


def eye_polar(positions: np.ndarray, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(elevation, distance)`` of ``positions (V, 3)`` about an eye centre: degrees up
    from the forward axis, turning about the x axis (positive up), and metres."""
    q = np.asarray(positions, np.float64) - centre
    return np.degrees(np.arctan2(q[:, UP_AXIS], q[:, FORWARD_AXIS])), np.linalg.norm(q, axis=1)


def margin_elevation(
    positions: np.ndarray, landmarks: np.ndarray, centre: np.ndarray
) -> np.ndarray:
    """``(V,)`` elevation (degrees) of a lid margin at each vertex's x: the least-squares
    parabola in x through the margin's landmarks (both corners and the lid's points)."""
    e, _ = eye_polar(landmarks, centre)
    fit = np.polyfit(landmarks[:, 0].astype(np.float64), e, 2)
    return np.polyval(fit, np.asarray(positions, np.float64)[:, 0])


def lid_fields(
    positions: np.ndarray,
    centre: np.ndarray,
    upper_margin: np.ndarray,
    lower_margin: np.ndarray,
    spans_deg: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """``(upper, lower)`` rising lid weights ``(V,)`` in [0, 1] about one eye, before the
    corner taper: 1 from ``LID_RISE`` of the fissure's half next to each margin to
    ``LID_PLATEAU_DEG`` past it, falling to 0 over ``spans_deg`` degrees of elevation,
    times the radial fade ``LID_RADII`` and the fade ``LID_BACK`` behind the centre.
    ``upper_margin``, ``lower_margin``: ``margin_elevation`` of each margin."""
    smooth = muscle_math.smoothstep
    e, r = eye_polar(positions, centre)
    middle = 0.5 * (upper_margin + lower_margin)
    half = np.maximum(0.5 * (upper_margin - lower_margin), 1e-3)
    rise = (1.0 - LID_RISE) * half
    upper = smooth((e - middle) / rise) * (
        1.0 - smooth((e - upper_margin - LID_PLATEAU_DEG) / spans_deg[0])
    )
    lower = smooth((middle - e) / rise) * (
        1.0 - smooth((lower_margin - LID_PLATEAU_DEG - e) / spans_deg[1])
    )
    near = 1.0 - smooth((r - LID_RADII[0]) / (LID_RADII[1] - LID_RADII[0]))
    front = smooth(
        (np.asarray(positions, np.float64)[:, FORWARD_AXIS] - centre[FORWARD_AXIS] + LID_BACK)
        / LID_BACK
    )
    return upper * near * front, lower * near * front


def rising_lid_weights(
    points: np.ndarray,
    centre: np.ndarray,
    corners: np.ndarray,
    upper_lid: np.ndarray,
    lower_lid: np.ndarray,
    spans_deg: tuple[float, float] = LID_RAISE_SPANS_DEG,
) -> tuple[np.ndarray, np.ndarray]:
    """``(upper, lower)`` rising lid weights ``(P,)`` at ``points (P, 3)`` about one eye:
    ``lid_fields`` of the margins through ``corners (2, 3)`` and the lids' landmark points
    ``upper_lid``, ``lower_lid`` (head space, m), times ``RAISE_CANTHUS_TAPER`` and
    ``LOWER_RAISE_CANTHUS_TAPER``."""
    margins = [
        margin_elevation(points, np.concatenate([corners, lid]), centre)
        for lid in (upper_lid, lower_lid)
    ]
    upper, lower = lid_fields(points, centre, *margins, spans_deg)
    x, corner_x = points[:, 0], (float(corners[0, 0]), float(corners[1, 0]))
    return (
        upper * canthus_taper(x, corner_x, RAISE_CANTHUS_TAPER),
        lower * canthus_taper(x, corner_x, LOWER_RAISE_CANTHUS_TAPER),
    )


def _closing_angles(
    eyelids: EyelidsConfig,
    upper_lid: np.ndarray,
    lower_lid: np.ndarray,
    centre: np.ndarray,
    suffix: str,
) -> tuple[float, float]:
    """``(upper, lower)`` closing angles (radians) of one eye from its lid landmark points
    ``(P, 3)``, unless the config gives them."""
    # Elevation of each margin seen from the eye centre (up positive); the margins
    # meet at `meet` of the way up from the lower one.
    e_up = eye_polar(upper_lid, centre)[0].mean()
    e_low = eye_polar(lower_lid, centre)[0].mean()
    if e_up <= e_low:
        raise AssetError(
            f"{eyelids.where}: eyelids: the {suffix} upper-lid landmarks lie "
            "below the lower-lid ones"
        )
    e_meet = e_low + eyelids.meet * (e_up - e_low)
    close_upper = eyelids.closure * np.radians(e_up - e_meet)
    close_lower = eyelids.closure * np.radians(e_meet - e_low)
    if eyelids.upper_angle is not None:
        close_upper = np.radians(eyelids.upper_angle)
    if eyelids.lower_angle is not None:
        close_lower = np.radians(eyelids.lower_angle)
    return close_upper, close_lower


def build_eyelids(
    eyelids: EyelidsConfig,
    points: AssetPoints,
    close_channels: tuple[int, int],
    raise_channels: tuple[int, int],
    lower_raise_channels: tuple[int, int],
) -> EyelidArrays:
    """Lid weights, per-eye rotation angles and clearances: closing weights from the
    asset's lid groups, rising ones and the angles from the iBUG-68 lid landmarks (without
    them, the groups and the configured angles)."""
    if points.eye_centres is None:
        raise AssetError(f"{eyelids.where}: eyelids: the asset gives no eye centres")
    centres, radii = points.eye_centres, points.eye_radii
    positions = points.positions.astype(np.float64)
    n = len(positions)
    upper = np.zeros((2, n), np.float32)
    lower = np.zeros((2, n), np.float32)
    upper_raise = np.zeros((2, n), np.float32)
    lower_raise = np.zeros((2, n), np.float32)
    close_upper, close_lower = np.zeros(2), np.zeros(2)
    ibug = points.landmarks.get("ibug68")
    landmarked = bool(ibug) and len(ibug) >= 68
    for side, suffix in enumerate(("left", "right")):
        for store, name in ((upper, f"upper_lid_{suffix}"), (lower, f"lower_lid_{suffix}")):
            if name not in points.groups:
                raise AssetError(
                    f"{eyelids.where}: eyelids: the asset has no '{name}' vertex group"
                )
            store[side] = points.groups[name]
        if not landmarked:
            if eyelids.upper_angle is None or eyelids.lower_angle is None:
                raise AssetError(
                    f"{eyelids.where}: eyelids: no iBUG-68 lid landmarks; "
                    "set 'upper_angle' and 'lower_angle'"
                )
            upper_raise[side], lower_raise[side] = upper[side], lower[side]
            close_upper[side] = np.radians(eyelids.upper_angle)
            close_lower[side] = np.radians(eyelids.lower_angle)
            continue
        centre = centres[side]
        corners = [int(ibug[i]) for i in IBUG_CANTHI[side]]
        up_ids, low_ids = ([int(ibug[i]) for i in ids] for ids in IBUG_LIDS[side])
        closing = closing_lid_weights(
            positions, centre, positions[corners], positions[up_ids], positions[low_ids]
        )
        upper[side] *= closing
        lower[side] *= closing
        upper_raise[side], lower_raise[side] = rising_lid_weights(
            positions, centre, positions[corners], positions[up_ids], positions[low_ids]
        )
        close_upper[side], close_lower[side] = _closing_angles(
            eyelids, positions[up_ids], positions[low_ids], centre, suffix
        )
    distance = np.linalg.norm(positions[None] - centres[:, None], axis=2)
    # 1 um below the rest distance: float32 rounding never pushes a rest vertex.
    clearance = np.minimum(radii[:, None] + eyelids.gap, distance - 1e-6)
    return EyelidArrays(
        close_channels=frozen(np.array(close_channels, np.int64)),
        raise_channels=frozen(np.array(raise_channels, np.int64)),
        lower_raise_channels=frozen(np.array(lower_raise_channels, np.int64)),
        centres=frozen(np.asarray(centres, np.float64)),
        radii=frozen(np.asarray(radii, np.float64)),
        upper_weights=frozen(upper),
        lower_weights=frozen(lower),
        upper_raise_weights=frozen(upper_raise),
        lower_raise_weights=frozen(lower_raise),
        close_upper=frozen(close_upper),
        close_lower=frozen(close_lower),
        raise_upper=frozen(np.full(2, np.radians(eyelids.raise_angle))),
        raise_lower=frozen(np.full(2, np.radians(eyelids.lower_raise_angle))),
        clearance=frozen(np.maximum(clearance, 0.0).astype(np.float32)),
    )


def build_mechanisms(
    mechanisms: MechanismsConfig,
    points: AssetPoints,
    parts: tuple[MeshPart, ...],
    metadata: dict,
    first_channel: int,
) -> tuple[MuscleArrays | None, JawArrays | None, EyelidArrays | None]:
    """All mechanism arrays; channel columns start at ``first_channel`` (after the zones)
    in ``config_rig.channel_names`` order."""
    names = mechanism_channels(mechanisms)
    column = {name: first_channel + k for k, name in enumerate(names)}
    muscle_arrays = jaw_arrays = eyelid_arrays = None
    if mechanisms.muscles:
        muscle_arrays = build_muscles(mechanisms.muscles, points, first_channel)
    if mechanisms.jaw is not None:
        jaw_arrays = build_jaw(mechanisms.jaw, points, parts, metadata, column[JAW_CHANNEL])
    if mechanisms.eyelids is not None:
        c = [column[name] for name in EYELID_CHANNELS]
        eyelid_arrays = build_eyelids(
            mechanisms.eyelids, points, (c[0], c[1]), (c[2], c[3]), (c[4], c[5])
        )
    return muscle_arrays, jaw_arrays, eyelid_arrays


def select_rectangle(positions: np.ndarray, zone: ZoneConfig) -> np.ndarray:
    """Seed 1.6 rectangle selection: x and up inside the bounds, z inside the depth range.

    Parameters
    ----------
    positions : (V, 3) float32
        Rest positions, head space.

    Returns
    -------
    (V,) bool
    """
    x, up, z = positions[:, 0], positions[:, UP_AXIS], positions[:, FORWARD_AXIS]
    (x0, x1), (u0, u1) = zone.x, zone.up
    return (x >= x0) & (x <= x1) & (up >= u0) & (up <= u1) & _in_depth(z, zone)


def select_triangle(positions: np.ndarray, zone: ZoneConfig) -> np.ndarray:
    """Seed 1.6 triangle selection by the line-side test of each edge.

    For edge P->Q with direction (a, b), the normal is n = (-b, a) and
    c = -(n . P); a point is inside when n . p + c has one sign for all three edges.
    The z range then removes vertices behind or in front of the zone plane.
    """
    p = positions[:, [0, UP_AXIS]].astype(np.float64)
    corners = np.asarray(zone.points, dtype=np.float64)
    sides = []
    for i in range(3):
        start, end = corners[i], corners[(i + 1) % 3]
        a, b = end - start
        normal = np.array([-b, a])
        c = -normal @ start
        sides.append(p @ normal + c)
    sides = np.stack(sides)
    inside = np.all(sides >= 0, axis=0) | np.all(sides <= 0, axis=0)
    return inside & _in_depth(positions[:, FORWARD_AXIS], zone)


def _in_depth(z: np.ndarray, zone: ZoneConfig) -> np.ndarray:
    if zone.depth is None:
        return np.ones(z.shape, bool)
    return (z >= zone.depth[0]) & (z <= zone.depth[1])


def rectangle_basis(positions: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Seed chapter 3 rectangle rule at Cf = 1: ``d_up = up_root - up``, and the vertex
    moves ``RECT_DEPTH_PER_UP d_up`` into the head (-z).

    The root is the zone's highest vertex, so every vertex rises toward it.

    Returns
    -------
    (V, 3) float32
        Zero outside ``mask``.
    """
    basis = np.zeros(positions.shape, np.float32)
    if not mask.any():
        return basis
    up = positions[:, UP_AXIS]
    d_up = np.where(mask, up[mask].max() - up, 0.0)
    basis[:, UP_AXIS] = d_up
    basis[:, FORWARD_AXIS] = -RECT_DEPTH_PER_UP * d_up
    return basis


def triangle_basis(positions: np.ndarray, mask: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Seed eq. 1.12 at Cf = 1: ``V' = V + Cf1 (V - A)``, ``Cf1 = (|CS| - dist(V, AS)) / |CS|``.

    A is the zone vertex nearest to the root corner (the seed takes its root point
    from the zone's vertices), S the midpoint of BC; distances are measured in the
    zone's (x, up) plane, where the seed draws its triangles.

    Parameters
    ----------
    positions : (V, 3) float32
    mask : (V,) bool
    corners : (3, 2) float
        (x, up) of A (root), B, C.

    Returns
    -------
    (V, 3) float32
        Zero outside ``mask``.
    """
    basis = np.zeros(positions.shape, np.float32)
    if not mask.any():
        return basis
    a2, b2, c2 = (np.asarray(c, np.float64) for c in corners)
    s2 = 0.5 * (b2 + c2)
    cs = np.linalg.norm(c2 - s2)
    axis = (s2 - a2) / np.linalg.norm(s2 - a2)
    p2 = positions[:, [0, UP_AXIS]].astype(np.float64)
    rel = p2 - a2
    dist = np.abs(rel[:, 0] * axis[1] - rel[:, 1] * axis[0])
    weight = np.clip((cs - dist) / cs, 0.0, 1.0)
    idx = np.flatnonzero(mask)
    root = positions[idx[np.argmin(np.linalg.norm(p2[idx] - a2, axis=1))]].astype(np.float64)
    offset = positions.astype(np.float64) - root
    basis[mask] = (weight[mask, None] * offset[mask]).astype(np.float32)
    return basis


def build(config: JobConfig) -> Rig:
    """Load the asset, build every zone once and apply the config's identity and hair
    (``build_person`` then ``hair.groomed``)."""
    person, params = build_person(config)
    return hair.groomed(person, config.grooming, params)


def build_person(config: JobConfig) -> tuple[Rig, IdentityParams]:
    """The config's person without hair, and their parameters.

    The derived arrays (zones, muscles, jaw, eyelids) and the parsed meshes come from
    the disk cache (``pipeline.face.cache``) when an entry for exactly these inputs
    exists: the asset's bytes, the zones and mechanisms, and ``derivation_version``.
    A cache hit is the same arrays, bit for bit, as the build that wrote it.

    Raises ``AssetError`` (with the zone's config position) for a zone naming an
    unknown group or selecting no vertex.
    """
    folder_key, whole = asset_digests(config)
    skin, parts, textures, landmarks, metadata = load_asset(config.asset, folder_key)
    derived = cache.cached(
        "rig",
        cache.digest([derivation_version(), whole]),
        lambda: derive(config, skin, parts, landmarks, metadata),
    )
    zone_masks, zone_weights, zone_basis, muscle_arrays, jaw_arrays, eyelid_arrays = derived
    n_vertices = skin.positions.shape[0]
    base = Rig(
        skin=skin,
        parts=parts,
        channel_names=tuple(z.name for z in config.zones) + mechanism_channels(config.mechanisms),
        zone_masks=zone_masks,
        zone_weights=zone_weights,
        zone_basis=zone_basis,
        textures=textures,
        landmarks=landmarks,
        metadata=metadata,
        asset_hash=whole[:16],
        muscles=muscle_arrays,
        jaw=jaw_arrays,
        eyelids=eyelid_arrays,
        bindings=attach.load(config.asset, {p.name: len(p.positions) for p in parts}, n_vertices),
        asset=str(config.asset),
    )
    # The zones, muscles and bases are built on the base head; a person is offsets on it.
    names = people.target_names(str(config.asset))
    params = identity.resolve(config.identity, names or ())
    return identity.apply(base, params), params


Derived = tuple[
    np.ndarray, np.ndarray, np.ndarray, MuscleArrays | None, JawArrays | None, EyelidArrays | None
]
"""What ``derive`` computes: zone masks, weights and bases, muscles, jaw, eyelids."""


def derive(
    config: JobConfig,
    skin: MeshPart,
    parts: tuple[MeshPart, ...],
    landmarks: dict,
    metadata: dict,
) -> Derived:
    """The rig's derived arrays from the asset and the config (``Rig``'s fields of the
    same names): the expensive part of ``build``, which the disk cache keeps."""
    groups = load_groups(config.asset)
    positions = skin.positions
    n_vertices = positions.shape[0]
    masks, weights, bases = [], [], []
    for zone in config.zones:
        mask = _zone_mask(positions, zone, groups, n_vertices)
        if not mask.any():
            raise AssetError(f"{zone.where}: zone '{zone.name}' selects no vertex of the skin")
        if zone.shape == "rectangle":
            basis = rectangle_basis(positions, mask)
        else:
            basis = triangle_basis(positions, mask, np.asarray(zone.points))
        weight = zone_feather(positions, mask, zone)
        masks.append(mask)
        weights.append(weight)
        bases.append(basis * weight[:, None])
    zone_masks = np.array(masks, bool).reshape(len(masks), n_vertices)
    zone_weights = np.array(weights, np.float32).reshape(len(weights), n_vertices)
    zone_basis = np.array(bases, np.float32).reshape(len(bases), n_vertices, 3)
    eyes = eye_geometry(metadata, parts)
    points = AssetPoints(
        positions=positions.astype(np.float64),
        landmarks=landmarks,
        groups=load_group_weights(config.asset, n_vertices),
        eye_centres=None if eyes is None else eyes[0],
        eye_radii=None if eyes is None else eyes[1],
        faces=skin.faces,
    )
    muscle_arrays, jaw_arrays, eyelid_arrays = build_mechanisms(
        config.mechanisms, points, parts, metadata, len(config.zones)
    )
    return (
        frozen(zone_masks),
        frozen(zone_weights),
        frozen(zone_basis),
        muscle_arrays,
        jaw_arrays,
        eyelid_arrays,
    )


DERIVATION_SOURCES = (
    Path(__file__),
    Path(muscle_math.__file__),
    Path(records.__file__),
    Path(cache.__file__),
    Path(__file__).parents[1] / "assets" / "mesh.py",  # vertex_normals (not imported here)
)
"""Source files whose code computes what the cache keeps (a change to any of them is a
new code version)."""
DERIVATION_PACKAGES = ("numpy", "scipy", "trimesh")
"""Packages whose results the cache keeps (the parser, the KD-tree and sparse sums)."""


@functools.cache
def derivation_version() -> str:
    """``cache.source_digest`` of ``DERIVATION_SOURCES`` and ``DERIVATION_PACKAGES``."""
    return cache.source_digest(DERIVATION_SOURCES, DERIVATION_PACKAGES)


def _edge_distance(positions: np.ndarray, zone: ZoneConfig) -> np.ndarray:
    """``(V,)`` distance (metres) from each vertex inward to the zone's nearest edge: in
    the (x, up) plane to the rectangle's sides or the triangle's edges, and in z to the
    depth bounds. Negative or zero outside; +inf for a group zone without geometry."""
    p2 = positions[:, [0, UP_AXIS]].astype(np.float64)
    if zone.shape == "rectangle" and zone.x is not None and zone.up is not None:
        (x0, x1), (u0, u1) = zone.x, zone.up
        plane = np.minimum.reduce([p2[:, 0] - x0, x1 - p2[:, 0], p2[:, 1] - u0, u1 - p2[:, 1]])
    elif zone.shape == "triangle" and zone.points is not None:
        corners = np.asarray(zone.points, np.float64)
        ab, ac = corners[1] - corners[0], corners[2] - corners[0]
        sign = np.sign(ab[0] * ac[1] - ab[1] * ac[0])
        sides = []
        for i in range(3):
            a, b = corners[i], corners[(i + 1) % 3]
            edge = (b - a) / np.linalg.norm(b - a)
            sides.append(sign * (edge[0] * (p2[:, 1] - a[1]) - edge[1] * (p2[:, 0] - a[0])))
        plane = np.minimum.reduce(sides)
    else:
        plane = np.full(len(positions), np.inf)
    if zone.depth is not None:
        z = positions[:, FORWARD_AXIS].astype(np.float64)
        plane = np.minimum(plane, np.minimum(z - zone.depth[0], zone.depth[1] - z))
    return plane


def zone_feather(positions: np.ndarray, mask: np.ndarray, zone: ZoneConfig) -> np.ndarray:
    """``(V,) float32`` zone weight: 1 deep inside, smoothstep to 0 within ``feather`` of
    the edge, 0 outside; exactly ``mask`` when ``feather`` is 0 (the seed's rule) or for
    a group zone without geometry (its edge is the group's)."""
    distance = _edge_distance(positions, zone)
    if zone.feather <= 0 or not np.isfinite(distance).any():
        return mask.astype(np.float32)
    weight = muscle_math.smoothstep(distance / zone.feather)
    return np.where(mask, weight, 0.0).astype(np.float32)


def _zone_mask(
    positions: np.ndarray, zone: ZoneConfig, groups: dict[str, np.ndarray], n_vertices: int
) -> np.ndarray:
    if zone.group is not None:
        if zone.group not in groups:
            known = ", ".join(sorted(groups)) or "none"
            raise AssetError(
                f"{zone.where}: unknown vertex group '{zone.group}' (asset has: {known})"
            )
        mask = np.zeros(n_vertices, bool)
        mask[groups[zone.group]] = True
        if zone.depth is not None:
            mask &= _in_depth(positions[:, FORWARD_AXIS], zone)
        if zone.shape == "triangle":
            mask &= select_triangle(positions, zone)
        return mask
    if zone.shape == "rectangle":
        return select_rectangle(positions, zone)
    return select_triangle(positions, zone)


def asset_digests(config: JobConfig) -> tuple[str, str]:
    """``(folder, whole)`` hex SHA-256 digests: of every file of the asset folder (names
    and bytes), and of that plus the zone definitions and mechanisms. ``whole[:16]`` is
    ``asset_hash``; both key the disk cache."""
    digest = hashlib.sha256()
    try:
        listing = sorted(Path(config.asset).iterdir())
    except OSError:  # no folder: ``load_asset`` says so in its own words
        listing = []
    for path in listing:
        if path.is_file():
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    folder = digest.hexdigest()
    geometry = [
        (z.name, z.shape, z.x, z.up, z.depth, z.points, z.group, z.feather) for z in config.zones
    ]
    digest.update(repr(geometry).encode())
    digest.update(_without_where(config.mechanisms).encode())
    return folder, digest.hexdigest()


def asset_hash(config: JobConfig) -> str:
    """Content hash of every file of the asset folder plus the zone definitions."""
    return asset_digests(config)[1][:16]


def _without_where(mechanisms: MechanismsConfig) -> str:
    """``repr`` of the mechanisms minus config positions: moving a line is no change."""
    import dataclasses

    def strip(item):
        return None if item is None else dataclasses.replace(item, where="")

    return repr(
        (
            tuple(strip(m) for m in mechanisms.muscles),
            strip(mechanisms.jaw),
            strip(mechanisms.eyelids),
        )
    )

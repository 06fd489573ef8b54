"""Head asset + deformation zones as flat arrays in the rest pose.

Takes a ``JobConfig`` (asset folder, zone geometry) and gives a ``Rig``: the skin
mesh and the static parts in head space (``pipeline.conventions``), each zone's
vertex selection (seed 1.6, computed once here, never per frame) and each zone's
displacement basis, the per-vertex displacement at contraction factor 1 of the
zone's linear rule (seed eq. 1.12 and chapter 3's rectangle rule).

The asset folder holds ``asset.json`` (parts, textures, metadata), one OBJ per part,
``groups.npz`` (named vertex groups of the skin) and ``landmarks.json``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.config import JobConfig, ZoneConfig
from pipeline.conventions import FACE_DTYPE, FORWARD_AXIS, POSITION_DTYPE, UP_AXIS
from pipeline.errors import AssetError

RECT_DEPTH_PER_UP = -0.1
"""Seed chapter 3: a rectangle zone's vertex moves by -0.1 in depth per unit it rises.
Depth points into the head (-z here), so the vertex comes forward by 0.1 per unit up."""


@dataclass(frozen=True)
class MeshPart:
    """A mesh of the asset: ``positions (V, 3) float32`` head space, ``faces (F, 3)
    uint32`` counter-clockwise seen from outside, ``uvs (V, 2) float32`` or None."""

    name: str
    role: str
    positions: np.ndarray
    faces: np.ndarray
    uvs: np.ndarray | None


@dataclass(frozen=True)
class Rig:
    """The rest pose and everything deformation needs, as read-only arrays.

    Attributes
    ----------
    skin : MeshPart
        The deformable head surface; its vertex order is the asset's.
    parts : tuple of MeshPart
        Static shapes (eyes, teeth, mouth cavity), in asset order.
    channel_names : (K,) tuple of str
        Contraction channels, one per zone, in config order.
    zone_masks : (Z, V) bool
        Vertex ``v`` lies in zone ``z``.
    zone_basis : (Z, V, 3) float32
        Displacement of vertex ``v`` by zone ``z``'s rule at Cf = 1, metres;
        zero outside the zone. Both seed rules are linear in Cf.
    textures : dict of str to Path
        Texture role (``skin_albedo``, ``skin_normal``, ...) to file.
    landmarks : dict
        ``landmarks.json`` of the asset (vertex indices into the skin).
    metadata : dict
        ``asset.json`` of the asset.
    asset_hash : str
        Hash of the asset's bytes plus the zone section, for caches and the manifest.
    """

    skin: MeshPart
    parts: tuple[MeshPart, ...]
    channel_names: tuple[str, ...]
    zone_masks: np.ndarray
    zone_basis: np.ndarray
    textures: dict[str, Path]
    landmarks: dict
    metadata: dict = field(repr=False)
    asset_hash: str = ""

    @property
    def n_vertices(self) -> int:
        return int(self.skin.positions.shape[0])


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
    return MeshPart(name, role, _frozen(positions), _frozen(faces), None if uvs is None else _frozen(uvs))


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def load_asset(folder: str | Path) -> tuple[MeshPart, tuple[MeshPart, ...], dict, dict, dict]:
    """Read an asset folder: (skin, other parts, textures, landmarks, metadata)."""
    folder = Path(folder)
    meta_path = folder / "asset.json"
    try:
        metadata = json.loads(meta_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise AssetError(f"{meta_path}: cannot read asset metadata: {exc}") from None
    skin = None
    parts = []
    for entry in metadata.get("parts", []):
        part = load_mesh(folder / entry["file"], entry["name"], entry["role"])
        if entry["role"] == "skin":
            skin = part
        else:
            parts.append(part)
    if skin is None:
        raise AssetError(f"{meta_path}: no part with role 'skin'")
    textures = {role: folder / name for role, name in metadata.get("textures", {}).items()}
    for role, path in textures.items():
        if not path.is_file():
            raise AssetError(f"{meta_path}: texture '{role}' missing: {path}")
    landmarks_path = folder / "landmarks.json"
    landmarks = json.loads(landmarks_path.read_text()) if landmarks_path.is_file() else {}
    return skin, tuple(parts), textures, landmarks, metadata


def load_groups(folder: str | Path) -> dict[str, np.ndarray]:
    """Named vertex groups of the skin: name -> sorted ``(n,) uint32`` indices."""
    path = Path(folder) / "groups.npz"
    if not path.is_file():
        return {}
    with np.load(path) as data:
        return {k: data[k] for k in data.files if not k.endswith(".weights")}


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
    """Seed chapter 3 rectangle rule at Cf = 1: ``d_up = up_root - up``, depth ``-0.1 d_up``.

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
    """Load the asset and build every zone once.

    Raises ``AssetError`` (with the zone's config position) for a zone naming an
    unknown group or selecting no vertex.
    """
    skin, parts, textures, landmarks, metadata = load_asset(config.asset)
    groups = load_groups(config.asset)
    positions = skin.positions
    n_vertices = positions.shape[0]
    masks, bases = [], []
    for zone in config.zones:
        mask = _zone_mask(positions, zone, groups, n_vertices)
        if not mask.any():
            raise AssetError(f"{zone.where}: zone '{zone.name}' selects no vertex of the skin")
        if zone.shape == "rectangle":
            bases.append(rectangle_basis(positions, mask))
        else:
            bases.append(triangle_basis(positions, mask, np.asarray(zone.points)))
        masks.append(mask)
    zone_masks = np.array(masks, bool).reshape(len(masks), n_vertices)
    zone_basis = np.array(bases, np.float32).reshape(len(bases), n_vertices, 3)
    return Rig(
        skin=skin,
        parts=parts,
        channel_names=tuple(z.name for z in config.zones),
        zone_masks=_frozen(zone_masks),
        zone_basis=_frozen(zone_basis),
        textures=textures,
        landmarks=landmarks,
        metadata=metadata,
        asset_hash=asset_hash(config),
    )


def _zone_mask(
    positions: np.ndarray, zone: ZoneConfig, groups: dict[str, np.ndarray], n_vertices: int
) -> np.ndarray:
    if zone.group is not None:
        if zone.group not in groups:
            known = ", ".join(sorted(groups)) or "none"
            raise AssetError(f"{zone.where}: unknown vertex group '{zone.group}' (asset has: {known})")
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


def asset_hash(config: JobConfig) -> str:
    """Content hash of every file of the asset folder plus the zone definitions."""
    digest = hashlib.sha256()
    for path in sorted(Path(config.asset).iterdir()):
        if path.is_file():
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    geometry = [(z.name, z.shape, z.x, z.up, z.depth, z.points, z.group) for z in config.zones]
    digest.update(repr(geometry).encode())
    return digest.hexdigest()[:16]

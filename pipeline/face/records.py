"""The rig's records: meshes, muscle, jaw and eyelid arrays, and the ``Rig``, all read-only.

``pipeline.face.rig`` builds them from the asset and the config; ``pipeline.face.identity``
derives a person's rig from them; the deformation and the renderer read them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.conventions import UP_AXIS
from pipeline.face import attach
from pipeline.motion.channels import GAZE_CHANNELS, HEAD_CHANNELS


def frozen(array: np.ndarray) -> np.ndarray:
    """``array`` itself, made read-only, so no stage can change a shared rig."""
    array.setflags(write=False)
    return array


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
class MuscleArrays:
    """Linear and sphincter muscles as displacement bases (both linear in Cf).

    Attributes
    ----------
    names : (M,) tuple of str
        Muscle names (= their channel names).
    kinds : (M,) tuple of str
        ``linear`` or ``sphincter``.
    channels : (M,) int64
        Column of each muscle in the factors ``(T, K)``.
    basis : (M, V, 3) float32
        Skin displacement at Cf = 1, metres; a frame adds ``sum_m Cf_m basis_m``.
    centres : (M, 3) float32
        Attachment A (linear) or centre (sphincter), head space, metres.
    insertions : (M, 3) float32
        Insertion I (linear) or the centre again (sphincter).
    """

    names: tuple[str, ...]
    kinds: tuple[str, ...]
    channels: np.ndarray
    basis: np.ndarray
    centres: np.ndarray
    insertions: np.ndarray

    def __post_init__(self) -> None:
        m = len(self.names)
        _check(self.basis, (m, None, 3), np.float32, "muscle basis")
        _check(self.channels, (m,), np.int64, "muscle channels")
        _check(self.centres, (m, 3), np.float32, "muscle centres")


@dataclass(frozen=True)
class MovingPart:
    """A static part that follows the jaw: per-vertex jaw weight ``(Vp,) float32``."""

    name: str
    jaw_weights: np.ndarray


@dataclass(frozen=True)
class JawArrays:
    """Jaw rotation about a hinge: ``p' = p + w (R(theta) (p - P) + P - p)``,
    ``theta = Cf * max_angle``.

    Attributes
    ----------
    channel : int
        Column of ``jaw_open`` in the factors.
    pivot : (3,) float64
        Point P on the hinge axis, head space, metres.
    axis : (3,) float64
        Unit hinge axis; a positive angle opens the mouth.
    max_angle : float
        Radians at Cf = 1.
    skin_weights : (V,) float32
        Per-vertex weight w in [0, 1] (1 = rigid with the mandible).
    parts : tuple of MovingPart
        Static parts that move with the jaw (lower teeth w = 1, mouth floor).
    """

    channel: int
    pivot: np.ndarray
    axis: np.ndarray
    max_angle: float
    skin_weights: np.ndarray
    parts: tuple[MovingPart, ...] = ()


@dataclass(frozen=True)
class EyelidArrays:
    """Lids rotate about each eyeball centre's x axis, then stay outside the eyeball.

    Index 0 is the subject's left eye (x > 0), 1 the right. A vertex turns by
    ``w_up (Cf_close close_upper - Cf_raise raise_upper)
    - w_low (Cf_close close_lower + Cf_lower_raise raise_lower)``
    radians (positive = margin goes down), then is pushed out to ``clearance``.

    Attributes
    ----------
    close_channels, raise_channels, lower_raise_channels : (2,) int64
        Columns of ``eyelid_close_*``, ``eyelid_raise_*`` and ``eyelid_lower_raise_*``.
    centres : (2, 3) float64
        Eyeball centres, metres.
    radii : (2,) float64
        Eyeball radii, metres.
    upper_weights, lower_weights : (2, V) float32
        Closing lid weights ``w_up``, ``w_low`` of the skin (asset groups ``upper_lid_*``,
        ``lower_lid_*``, times ``closing_lid_weights``).
    upper_raise_weights, lower_raise_weights : (2, V) float32
        Rising lid weights ``r_up``, ``r_low``: ``lid_fields`` of the lid landmarks,
        tapered over ``RAISE_CANTHUS_TAPER`` and ``LOWER_RAISE_CANTHUS_TAPER`` (the lid
        groups without landmarks).
    close_upper, close_lower, raise_upper, raise_lower : (2,) float64
        Radians at Cf = 1.
    clearance : (2, V) float32
        Minimum distance of each skin vertex from each eye centre:
        ``min(radius + gap, rest distance)``, so the rest pose is never pushed.
    """

    close_channels: np.ndarray
    raise_channels: np.ndarray
    lower_raise_channels: np.ndarray
    centres: np.ndarray
    radii: np.ndarray
    upper_weights: np.ndarray
    lower_weights: np.ndarray
    upper_raise_weights: np.ndarray
    lower_raise_weights: np.ndarray
    close_upper: np.ndarray
    close_lower: np.ndarray
    raise_upper: np.ndarray
    raise_lower: np.ndarray
    clearance: np.ndarray


def _check(array: np.ndarray, shape: tuple, dtype: type, what: str) -> None:
    ok = array.dtype == dtype and array.ndim == len(shape)
    ok = ok and all(
        want is None or got == want for got, want in zip(array.shape, shape, strict=True)
    )
    if not ok:
        raise ValueError(
            f"{what}: expected {shape} {np.dtype(dtype)}, got {array.shape} {array.dtype}"
        )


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
        Contraction channels: zones (config order), muscles, ``jaw_open``, eyelids.
    zone_masks : (Z, V) bool
        Vertex ``v`` lies in zone ``z``.
    zone_weights : (Z, V) float32
        Membership faded to 0 over the zone's ``feather`` near its edges; the weight of
        the eq. 3.1 mean (equal to ``zone_masks`` when ``feather`` is 0).
    zone_basis : (Z, V, 3) float32
        Displacement of vertex ``v`` by zone ``z``'s rule at Cf = 1, times its zone
        weight, metres; zero outside the zone. Both seed rules are linear in Cf.
    textures : dict of str to Path
        Texture role (``skin_albedo``, ``skin_normal``, ...) to file.
    landmarks : dict
        ``landmarks.json`` of the asset (vertex indices into the skin).
    metadata : dict
        ``asset.json`` of the asset.
    asset_hash : str
        Hash of the asset's bytes plus the zone section, for caches and the manifest.
    muscles : MuscleArrays or None
    jaw : JawArrays or None
    eyelids : EyelidArrays or None
    bindings : tuple of attach.SkinBinding
        Parts posed on the skin's triangles (lashes; asset ``bindings.npz``).
    images : dict of str to (H, W, 3) float32
        In-memory linear textures (row 0 on top) that replace the file of the same role
        in ``textures``: an identity's albedos (``pipeline.face.identity``).
    colours : dict of str to (3,) float
        Linear RGB of untextured materials by part role (an identity's ``lashes``).
    asset : str
        The asset folder it was built from (its ``people.npz`` gives MakeHuman's targets).
    wrinkle_floor : (2, L) float32 or None
        Wrinkle layer weights (``pipeline.render.wrinkles``) an identity's age lines keep
        at rest, under every frame's own.
    grooms : tuple of Groom
        Strand hair, brows and beard (``pipeline.face.hair``); none for a bald head.
    """

    skin: MeshPart
    parts: tuple[MeshPart, ...]
    channel_names: tuple[str, ...]
    zone_masks: np.ndarray
    zone_weights: np.ndarray
    zone_basis: np.ndarray
    textures: dict[str, Path]
    landmarks: dict
    metadata: dict = field(repr=False)
    asset_hash: str = ""
    muscles: MuscleArrays | None = None
    jaw: JawArrays | None = None
    eyelids: EyelidArrays | None = None
    bindings: tuple[attach.SkinBinding, ...] = ()
    images: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    colours: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    asset: str = ""
    wrinkle_floor: np.ndarray | None = None
    grooms: tuple[Groom, ...] = ()

    @property
    def n_vertices(self) -> int:
        return int(self.skin.positions.shape[0])

    @property
    def n_zones(self) -> int:
        return int(self.zone_masks.shape[0])

    def channel_weights(self) -> np.ndarray:
        """How strongly each channel can move each skin vertex, ``(K, V) float32`` in
        [0, 1] (zone masks; muscle basis length over its maximum; jaw and lid weights).
        For masks and labels; not used by the deformation."""
        rows = [self.zone_weights.astype(np.float32)]
        if self.muscles is not None:
            length = np.linalg.norm(self.muscles.basis, axis=2)
            rows.append(length / np.maximum(length.max(axis=1, keepdims=True), 1e-12))
        if self.jaw is not None:
            rows.append(self.jaw.skin_weights[None])
        if self.eyelids is not None:
            e = self.eyelids
            rows += [
                np.maximum(e.upper_weights, e.lower_weights),
                e.upper_raise_weights,
                e.lower_raise_weights,
            ]
        # Head pose and gaze move everything rigidly or only the eyes: no skin influence.
        n_pose = len(HEAD_CHANNELS) + len(GAZE_CHANNELS)
        rows.append(np.zeros((n_pose, self.n_vertices), np.float32))
        return np.concatenate(rows, axis=0).astype(np.float32)


def eye_geometry(
    metadata: dict, parts: tuple[MeshPart, ...]
) -> tuple[np.ndarray, np.ndarray] | None:
    """Eyeball centres ``(2, 3)`` and radii ``(2,)`` (index 0 = left, x > 0).

    From ``asset.json`` (``eyes: {left: {centre, radius}, right: ...}``), else from the
    eye meshes (centre of the bounding box, half its height).
    """
    eyes = metadata.get("eyes")
    if isinstance(eyes, dict) and {"left", "right"} <= set(eyes):
        try:
            centres = [eyes[s].get("centre", eyes[s].get("center")) for s in ("left", "right")]
            radii = [eyes[s]["radius"] for s in ("left", "right")]
            return np.asarray(centres, np.float64), np.asarray(radii, np.float64)
        except (KeyError, TypeError, AttributeError):
            pass
    found = {}
    for part in parts:
        if part.role != "eye":
            continue
        lo, hi = part.positions.min(0).astype(np.float64), part.positions.max(0).astype(np.float64)
        centre = 0.5 * (lo + hi)
        found["left" if centre[0] > 0 else "right"] = (centre, 0.5 * (hi[UP_AXIS] - lo[UP_AXIS]))
    if set(found) != {"left", "right"}:
        return None
    return (
        np.array([found["left"][0], found["right"][0]]),
        np.array([found["left"][1], found["right"][1]]),
    )


@dataclass(frozen=True)
class Groom:
    """One strand shape (``pipeline.face.hair``): B-spline control points at rest.

    Attributes
    ----------
    name : str
        Shape name in the scene (``hair``, ``hair_grey``, ``brows``, ``beard``, ...).
    kind : str
        ``scalp`` (rigid with the skull), ``brows`` or ``beard`` (bound to the skin).
    points : (N, K, 3) float32
        Control points, head space, metres; point 0 is the root (just under the skin).
    radii : (N, K) float32
        Metres.
    root_vertices : (N, 3) int64
        Skin vertices of the triangle each strand grows from.
    root_bary : (N, 3) float32
        The root's barycentrics in it.
    offsets : (N, K, 3) float32
        Bound kinds: each control point in its root triangle's frame
        (``pipeline.face.attach.frames``) relative to the root. Scalp: unused (zeros).
    follow : (K,) float32
        Scalp: how much of the root's own motion each control point takes (1 at the
        root, 0 past ``hair.ROOT_FOLLOW``).
    anchors : (A,) int64
        Scalp: skull vertices whose rigid motion the strands take.
    anchor_rest : (A, 3) float64
        Their rest positions.
    root_rest : (N, 3) float64
        Each root's rest position on the skin.
    eumelanin, pheomelanin : float
        The ``hair`` BSDF's pigments (Mitsuba's units).
    sides : (N,) int8
        +1 where the root lies on the subject's left (x > 0), else -1.
    """

    name: str
    kind: str
    points: np.ndarray
    radii: np.ndarray
    root_vertices: np.ndarray
    root_bary: np.ndarray
    offsets: np.ndarray
    follow: np.ndarray
    anchors: np.ndarray
    anchor_rest: np.ndarray
    root_rest: np.ndarray
    eumelanin: float
    pheomelanin: float
    sides: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        """``(strands, control points per strand)``."""
        return int(self.points.shape[0]), int(self.points.shape[1])

"""Deformation: contraction factors per frame -> posed skin and moving parts, always from rest.

Takes a ``Rig`` (``pipeline.face.rig``: rest positions, zone and muscle bases, jaw and
eyelid arrays, all precomputed once) and per-frame factors ``(T, K)`` in the rig's channel
order; gives ``Poses``: skin ``(T, V, 3)`` and the static parts that move (lower teeth,
mouth floor) ``(T, Vp, 3)``. The stages, in order: zones (seed eq. 3.1), muscles and
sphincters, jaw, eyelids; their equations are in ``docs/deformation.md``. Every mechanism
at Cf = 0 is the identity, bit for bit.

All T x (V + Vp) evaluations run as one Dr.Jit launch whose factors are gathered from an
array, so a new frame or a new factor value never compiles a new kernel. Each
``*_reference`` function is a plain numpy (float64) twin of one stage, for the tests.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from pipeline import jit
from pipeline.face.records import EyelidArrays, JawArrays, Rig

X_AXIS = (1.0, 0.0, 0.0)
"""The eyelids turn about the eyeball centre's horizontal (head x) axis."""


@dataclass(frozen=True)
class Poses:
    """Posed vertices of one batch of frames.

    Attributes
    ----------
    skin : (T, V, 3) float32
        Skin positions, head space, metres, in the rig's vertex order.
    parts : dict of str to (T, Vp, 3) float32
        Posed positions of the static parts that move (``rig.jaw.parts``), by name.
    """

    skin: np.ndarray
    parts: dict[str, np.ndarray]


# --------------------------------------------------------------------------- numpy twins


def zones_reference(
    rest_positions: np.ndarray,
    zone_weights: np.ndarray,
    zone_basis: np.ndarray,
    factors: np.ndarray,
) -> np.ndarray:
    """Numpy twin of ``zones``: the eq. 3.1 blend of the zone rules, float64 inside.

    Parameters
    ----------
    rest_positions : (V, 3) float32
        Rest pose, head space, metres.
    zone_weights : (Z, V) float or bool
        Zone membership weights (``Rig.zone_weights``; a bool mask is the seed's rule).
    zone_basis : (Z, V, 3) float32
        Per-zone displacement at Cf = 1.
    factors : (T, K) float
        Contraction factors; the first Z columns are the zones', in [0, 1].

    Returns
    -------
    (T, V, 3) float32
        Posed positions.
    """
    rest = rest_positions.astype(np.float64)
    return (rest[None] + _zone_displacement(zone_weights, zone_basis, factors)).astype(np.float32)


def _zone_displacement(
    zone_weights: np.ndarray, zone_basis: np.ndarray, factors: np.ndarray
) -> np.ndarray:
    """``(T, V, 3) float64`` zone displacement of eq. 3.1."""
    n_zones, n_vertices = zone_weights.shape
    factors = np.asarray(factors, np.float64)[:, :n_zones]
    if n_zones == 0:
        return np.zeros((len(factors), n_vertices, 3))
    weights = factors[:, :, None] * zone_weights[None, :, :]  # (T, Z, V)
    numerator = np.einsum("tzv,tz,zvk->tvk", weights, factors, zone_basis.astype(np.float64))
    denominator = weights.sum(axis=1)[:, :, None]
    safe = np.where(denominator > 0, denominator, 1.0)
    return np.where(denominator > 0, numerator / safe, 0.0)


def muscles_reference(basis: np.ndarray, channels: np.ndarray, factors: np.ndarray) -> np.ndarray:
    """Summed muscle displacement ``sum_m Cf_m B_m``.

    Parameters
    ----------
    basis : (M, V, 3) float32
    channels : (M,) int
        Factor column of each muscle.
    factors : (T, K) float

    Returns
    -------
    (T, V, 3) float64
    """
    f = np.asarray(factors, np.float64)[:, channels]
    return np.einsum("tm,mvk->tvk", f, basis.astype(np.float64))


def rotation_offset_reference(
    positions: np.ndarray, pivot: np.ndarray, axis: np.ndarray, angles: np.ndarray
) -> np.ndarray:
    """``R(angle)(p - P) + P - p`` about the unit ``axis`` through ``pivot``.

    Parameters
    ----------
    positions : (..., 3) float
    pivot, axis : (3,) float
    angles : (...) float
        Radians, broadcast against ``positions[..., 0]``.

    Returns
    -------
    (..., 3) float64
        Exactly 0 where the angle is 0.
    """
    v = np.asarray(positions, np.float64) - pivot
    k = np.asarray(axis, np.float64)
    a = np.asarray(angles, np.float64)[..., None]
    along = k * (v @ k)[..., None]
    return np.sin(a) * np.cross(k, v) + 2.0 * np.sin(0.5 * a) ** 2 * (along - v)


def jaw_reference(
    positions: np.ndarray, weights: np.ndarray, jaw: JawArrays, factors: np.ndarray
) -> np.ndarray:
    """Stage 3 on already displaced positions.

    Parameters
    ----------
    positions : (T, N, 3) float
    weights : (N,) float
        Jaw weight of each vertex.
    jaw : JawArrays
    factors : (T, K) float

    Returns
    -------
    (T, N, 3) float64
    """
    angles = np.asarray(factors, np.float64)[:, jaw.channel] * jaw.max_angle  # (T,)
    offset = rotation_offset_reference(positions, jaw.pivot, jaw.axis, angles[:, None])
    return positions + weights[None, :, None] * offset


def eyelids_reference(positions: np.ndarray, lids: EyelidArrays, factors: np.ndarray) -> np.ndarray:
    """Stage 4 on the skin: lid rotation about each eye's x axis, then the clearance.

    Parameters
    ----------
    positions : (T, V, 3) float
    lids : EyelidArrays
    factors : (T, K) float

    Returns
    -------
    (T, V, 3) float64
    """
    f = np.asarray(factors, np.float64)
    p = np.asarray(positions, np.float64)
    for side in range(2):
        close = f[:, lids.close_channels[side], None]
        lift = f[:, lids.raise_channels[side], None]
        lift_lower = f[:, lids.lower_raise_channels[side], None]
        angle = (
            close
            * (
                lids.upper_weights[side][None] * lids.close_upper[side]
                - lids.lower_weights[side][None] * lids.close_lower[side]
            )
            - lift * lids.upper_raise_weights[side][None] * lids.raise_upper[side]
            - lift_lower * lids.lower_raise_weights[side][None] * lids.raise_lower[side]
        )
        centre = lids.centres[side]
        p = p + rotation_offset_reference(p, centre, np.array(X_AXIS), angle)
        d = p - centre
        n = np.linalg.norm(d, axis=2, keepdims=True)
        c = lids.clearance[side][None, :, None].astype(np.float64)
        h = np.maximum(c - lids.radii[side], 1e-6)
        eased = c - h + h * np.exp(np.minimum(n - c, 0.0) / h)
        p = np.where(n < c, centre + d * (eased / np.maximum(n, 1e-12)), p)
    return p


def apply_reference(rig: Rig, factors: np.ndarray) -> Poses:
    """Numpy twin of ``apply``: stages 1-4 in float64.

    Parameters
    ----------
    rig : Rig
    factors : (T, K) float

    Returns
    -------
    Poses
    """
    factors = np.asarray(factors, np.float64)
    rest = rig.skin.positions.astype(np.float64)
    p = rest[None] + _zone_displacement(rig.zone_weights, rig.zone_basis, factors)
    if rig.muscles is not None:
        p = p + muscles_reference(rig.muscles.basis, rig.muscles.channels, factors)
    parts: dict[str, np.ndarray] = {}
    if rig.jaw is not None:
        p = jaw_reference(p, rig.jaw.skin_weights.astype(np.float64), rig.jaw, factors)
        by_name = {part.name: part for part in rig.parts}
        for moving in rig.jaw.parts:
            rest_part = np.broadcast_to(
                by_name[moving.name].positions.astype(np.float64),
                (len(factors), len(moving.jaw_weights), 3),
            )
            parts[moving.name] = jaw_reference(
                rest_part, moving.jaw_weights.astype(np.float64), rig.jaw, factors
            ).astype(np.float32)
    if rig.eyelids is not None:
        p = eyelids_reference(p, rig.eyelids, factors)
    return Poses(p.astype(np.float32), parts)


# --------------------------------------------------------------------------- Dr.Jit


@dataclass(frozen=True)
class DeformArrays:
    """A rig packed for the kernel, uploaded once: skin and moving parts share one
    vertex range ``[0, V + sum Vp)`` (parts after the skin, with zero zone, muscle and
    lid weights), and muscle bases are stored sparsely per vertex.

    Attributes
    ----------
    n_skin : int
        V.
    part_ranges : tuple of (str, int, int)
        Name and ``[start, stop)`` of each moving part in the packed range.
    n_channels : int
        K.
    arrays : dict of str to Dr.Jit array
        Packed, flattened arrays (see ``pack``).
    jaw, eyelids
        The rig's mechanism records (scalars read from them become kernel constants:
        they are fixed per rig).
    n_influences : int
        J: most muscles acting on one vertex; the kernel sums J terms per vertex.
    """

    n_skin: int
    n_total: int
    part_ranges: tuple[tuple[str, int, int], ...]
    n_channels: int
    n_zones: int
    n_influences: int
    arrays: dict[str, Any]
    jaw: JawArrays | None
    eyelids: EyelidArrays | None
    backend: ModuleType


def pack(rig: Rig) -> dict[str, np.ndarray]:
    """The packed numpy arrays of ``DeformArrays`` (one range of V' = V + sum Vp vertices).

    Returns
    -------
    dict
        ``rest (V', 3)``, ``zone_weights (Z, V')``, ``zone_basis (Z, V', 3)``,
        ``influence_channels (V', J) uint32`` (factor column of each muscle touching a
        vertex, padded), ``influence_basis (V', J, 3)`` (its basis, 0 in padding),
        ``jaw_weights (V',)``, ``upper``, ``lower``, ``upper_raise``, ``lower_raise`` and
        ``clearance`` (each ``(2, V')``);
        all float32 unless noted.
    """
    n_skin = rig.n_vertices
    by_name = {part.name: part for part in rig.parts}
    moving = rig.jaw.parts if rig.jaw is not None else ()
    rest = np.concatenate([rig.skin.positions] + [by_name[m.name].positions for m in moving])
    n_total = len(rest)
    pad = n_total - n_skin

    def widen(array: np.ndarray) -> np.ndarray:  # zeros for the part vertices on axis 1
        shape = list(array.shape)
        shape[1] = pad
        return np.concatenate([array.astype(np.float32), np.zeros(shape, np.float32)], axis=1)

    out = {
        "rest": rest.astype(np.float32),
        "zone_weights": widen(rig.zone_weights),
        "zone_basis": widen(rig.zone_basis),
    }
    if rig.muscles is not None and len(rig.muscles.names):
        basis = rig.muscles.basis
        touches = np.any(basis != 0, axis=2).T  # (V, M)
        vertex, muscle = np.nonzero(touches)  # sorted by vertex
        counts = np.bincount(vertex, minlength=n_total)
        n_inf = max(int(counts.max()), 1)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        rank = np.arange(len(vertex)) - starts[vertex]
        channels = np.full((n_total, n_inf), rig.muscles.channels[0], np.uint32)
        inf_basis = np.zeros((n_total, n_inf, 3), np.float32)
        channels[vertex, rank] = rig.muscles.channels[muscle]
        inf_basis[vertex, rank] = basis[muscle, vertex]
        out["influence_channels"] = channels
        out["influence_basis"] = inf_basis
    if rig.jaw is not None:
        out["jaw_weights"] = np.concatenate(
            [rig.jaw.skin_weights] + [m.jaw_weights for m in moving]
        )
    if rig.eyelids is not None:
        out["upper"] = widen(rig.eyelids.upper_weights)
        out["lower"] = widen(rig.eyelids.lower_weights)
        out["upper_raise"] = widen(rig.eyelids.upper_raise_weights)
        out["lower_raise"] = widen(rig.eyelids.lower_raise_weights)
        out["clearance"] = widen(rig.eyelids.clearance)
    return out


def prepare(rig: Rig, backend: ModuleType | None = None) -> DeformArrays:
    """Pack the rig and upload it to the Dr.Jit backend once (see ``apply``)."""
    m = backend or jit.backend()
    packed = pack(rig)
    arrays: dict[str, Any] = {}
    for name, array in packed.items():
        flat = np.ascontiguousarray(array).ravel()
        arrays[name] = (
            m.UInt32(flat) if array.dtype == np.uint32 else m.Float(flat.astype(np.float32))
        )
    ranges, start = [], rig.n_vertices
    for moving in rig.jaw.parts if rig.jaw is not None else ():
        ranges.append((moving.name, start, start + len(moving.jaw_weights)))
        start += len(moving.jaw_weights)
    n_inf = packed["influence_channels"].shape[1] if "influence_channels" in packed else 0
    return DeformArrays(
        n_skin=rig.n_vertices,
        n_total=len(packed["rest"]),
        part_ranges=tuple(ranges),
        n_channels=len(rig.channel_names),
        n_zones=rig.n_zones,
        n_influences=n_inf,
        arrays=arrays,
        jaw=rig.jaw,
        eyelids=rig.eyelids,
        backend=m,
    )


_PREPARED: dict[tuple[int, str], tuple[weakref.ref, DeformArrays]] = {}
"""``apply(rig, ...)`` packs a rig once per backend: (id, backend) -> (weak rig, arrays)."""


def _prepared(rig: Rig, backend: ModuleType | None) -> DeformArrays:
    m = backend or jit.backend()
    key = (id(rig), m.__name__)
    hit = _PREPARED.get(key)
    if hit is not None and hit[0]() is rig:
        return hit[1]
    arrays = prepare(rig, m)
    _PREPARED[key] = (weakref.ref(rig, lambda _ref, key=key: _PREPARED.pop(key, None)), arrays)
    return arrays


def _rotation_offset(m: ModuleType, p: Any, pivot: Any, axis: tuple, angle: Any) -> Any:
    """Dr.Jit twin of ``rotation_offset_reference`` (one angle per lane)."""
    import drjit as dr

    k = m.Array3f(*(float(a) for a in axis))
    v = p - m.Array3f(*(float(c) for c in pivot))
    half = dr.sin(0.5 * angle)
    return dr.sin(angle) * dr.cross(k, v) + (2.0 * half * half) * (k * dr.dot(k, v) - v)


def apply(rig: Rig | DeformArrays, factors: np.ndarray, backend: ModuleType | None = None) -> Poses:
    """Pose T frames in one Dr.Jit launch; stages in ``docs/deformation.md``.

    Parameters
    ----------
    rig : Rig or DeformArrays
        A rig (packed and uploaded on first use, then cached) or ``prepare(rig)``.
    factors : (T, K) float
        Contraction factors in the rig's channel order, in [0, 1].
    backend : module, optional
        ``drjit.llvm`` or ``drjit.cuda`` (default ``pipeline.jit.backend()``).

    Returns
    -------
    Poses
        Same as ``apply_reference`` within float32 rounding.
    """
    import drjit as dr

    arrays = rig if isinstance(rig, DeformArrays) else _prepared(rig, backend)
    m = arrays.backend
    a = arrays.arrays
    factors = np.ascontiguousarray(factors, np.float32)
    n_frames, n_channels = factors.shape
    if n_channels != arrays.n_channels:
        raise ValueError(f"factors have {n_channels} channels, the rig has {arrays.n_channels}")
    n_total = arrays.n_total
    if n_frames == 0:
        return Poses(
            np.zeros((0, arrays.n_skin, 3), np.float32),
            {name: np.zeros((0, b - s, 3), np.float32) for name, s, b in arrays.part_ranges},
        )

    index = dr.arange(m.UInt32, n_frames * n_total)
    frame = index // n_total
    vertex = index - frame * n_total
    row = frame * n_channels  # start of this frame's factors
    table = m.Float(factors.ravel())
    p = dr.gather(m.Array3f, a["rest"], vertex)

    # 1. Zones, eq. 3.1.
    if arrays.n_zones:
        p += _zone_stage(
            m, a["zone_weights"], a["zone_basis"], table, row, vertex, arrays.n_zones, n_total
        )

    # 2. Muscles and sphincters: J sparse influences per vertex.
    for j in range(arrays.n_influences):
        slot = vertex * arrays.n_influences + j
        channel = dr.gather(m.UInt32, a["influence_channels"], slot)
        p += dr.gather(m.Float, table, row + channel) * dr.gather(
            m.Array3f, a["influence_basis"], slot
        )

    # 3. Jaw: a weighted rotation of the displaced skin and of the moving parts.
    jaw = arrays.jaw
    if jaw is not None:
        angle = dr.gather(m.Float, table, row + jaw.channel) * float(jaw.max_angle)
        weight = dr.gather(m.Float, a["jaw_weights"], vertex)
        p += weight * _rotation_offset(m, p, jaw.pivot, tuple(jaw.axis), angle)

    # 4. Eyelids: rotation about each eye's x axis, then out of the eyeball.
    if arrays.eyelids is not None:
        for side in range(2):
            p = _eyelid_stage(arrays, side, p, table, row, vertex)

    out = np.asarray(p, dtype=np.float32).T.reshape(n_frames, n_total, 3)  # Dr.Jit is SoA
    skin = np.ascontiguousarray(out[:, : arrays.n_skin])
    parts = {name: np.ascontiguousarray(out[:, s:b]) for name, s, b in arrays.part_ranges}
    return Poses(skin, parts)


def _eyelid_stage(
    arrays: DeformArrays, side: int, p: Any, table: Any, row: Any, vertex: Any
) -> Any:
    """Stage 4 for one eye as a JIT expression: ``p`` turned about the eye centre's x axis
    by the lid angle, then eased out of the eyeball (``docs/deformation.md``)."""
    import drjit as dr

    m, a, lids, n_total = arrays.backend, arrays.arrays, arrays.eyelids, arrays.n_total
    close = dr.gather(m.Float, table, row + int(lids.close_channels[side]))
    lift = dr.gather(m.Float, table, row + int(lids.raise_channels[side]))
    lift_lower = dr.gather(m.Float, table, row + int(lids.lower_raise_channels[side]))
    at = side * n_total + vertex
    upper = dr.gather(m.Float, a["upper"], at)
    lower = dr.gather(m.Float, a["lower"], at)
    upper_raise = dr.gather(m.Float, a["upper_raise"], at)
    lower_raise = dr.gather(m.Float, a["lower_raise"], at)
    angle = (
        close * (upper * float(lids.close_upper[side]) - lower * float(lids.close_lower[side]))
        - lift * upper_raise * float(lids.raise_upper[side])
        - lift_lower * lower_raise * float(lids.raise_lower[side])
    )
    centre = m.Array3f(*(float(c) for c in lids.centres[side]))
    p += _rotation_offset(m, p, lids.centres[side], X_AXIS, angle)
    d = p - centre
    n = dr.norm(d)
    c = dr.gather(m.Float, a["clearance"], side * n_total + vertex)
    h = dr.maximum(c - float(lids.radii[side]), 1e-6)
    eased = c - h + h * dr.exp(dr.minimum(n - c, 0.0) / h)
    return dr.select(n < c, centre + d * (eased / dr.maximum(n, 1e-12)), p)


def _zone_stage(
    m: ModuleType,
    weights: Any,
    basis: Any,
    table: Any,
    row: Any,
    vertex: Any,
    n_zones: int,
    n_vertices: int,
) -> Any:
    """Eq. 3.1 zone displacement as a JIT expression: ``weights`` and ``basis`` are flat
    ``(Z, V)`` and ``(Z, V, 3)`` arrays, ``table`` the flat factors with this lane's
    frame starting at ``row``. Z is small and fixed per rig, so the loop unrolls."""
    import drjit as dr

    numerator = dr.zeros(m.Array3f, dr.width(vertex))
    denominator = dr.zeros(m.Float, dr.width(vertex))
    for z in range(n_zones):
        factor = dr.gather(m.Float, table, row + z)
        weight = factor * dr.gather(m.Float, weights, z * n_vertices + vertex)
        numerator += weight * factor * dr.gather(m.Array3f, basis, z * n_vertices + vertex)
        denominator += weight
    return dr.select(denominator > 0, numerator / dr.maximum(denominator, 1e-30), 0)


def zones(
    rest_positions: np.ndarray,
    zone_weights: np.ndarray,
    zone_basis: np.ndarray,
    factors: np.ndarray,
    backend: ModuleType | None = None,
) -> np.ndarray:
    """Zones only (stage 1) in one Dr.Jit launch; same arguments and result as
    ``zones_reference``. ``backend`` is ``drjit.llvm`` or ``drjit.cuda`` (default:
    ``pipeline.jit.backend()``)."""
    import drjit as dr

    m = backend or jit.backend()
    factors = np.ascontiguousarray(factors, np.float32)
    n_frames, n_channels = factors.shape
    n_zones, n_vertices = zone_weights.shape
    if n_frames == 0:
        return np.zeros((0, n_vertices, 3), np.float32)

    index = dr.arange(m.UInt32, n_frames * n_vertices)
    frame = index // n_vertices
    vertex = index - frame * n_vertices
    rest = m.Float(np.ascontiguousarray(rest_positions, np.float32).ravel())
    displacement = _zone_stage(
        m,
        m.Float(np.ascontiguousarray(zone_weights, np.float32).ravel()),
        m.Float(np.ascontiguousarray(zone_basis, np.float32).ravel()),
        m.Float(factors.ravel()),
        frame * n_channels,
        vertex,
        n_zones,
        n_vertices,
    )
    posed = dr.gather(m.Array3f, rest, vertex) + displacement
    out = np.asarray(posed, dtype=np.float32)  # (3, T*V): Dr.Jit arrays are SoA
    return np.ascontiguousarray(out.T.reshape(n_frames, n_vertices, 3))

"""Deformation: contraction factors per frame -> posed skin vertices, always from rest.

Takes the rig's rest positions, zone masks and zone displacement bases
(``pipeline.rig``) and per-frame factors ``(T, K)``; gives poses ``(T, V, 3)``.
All T x V evaluations run as one Dr.Jit launch; ``*_reference`` functions are
plain numpy twins of the same equations, used by the tests only.

Zones combine by the seed's eq. 3.1, the Cf-weighted mean of the per-zone results:
``v = sum_z Cf_z v_z / sum_z Cf_z`` over the zones that contain the vertex, where
``v_z = rest + Cf_z basis_z`` (both seed rules are linear in Cf). A vertex in no
active zone stays at rest.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

from pipeline import jit


def zones_reference(
    rest_positions: np.ndarray,
    zone_masks: np.ndarray,
    zone_basis: np.ndarray,
    factors: np.ndarray,
) -> np.ndarray:
    """Numpy twin of ``zones``: the eq. 3.1 blend of the zone rules, float64 inside.

    Parameters
    ----------
    rest_positions : (V, 3) float32
        Rest pose, head space, metres.
    zone_masks : (Z, V) bool
        Zone membership.
    zone_basis : (Z, V, 3) float32
        Per-zone displacement at Cf = 1.
    factors : (T, Z) float
        Contraction factor of each zone in each frame, in [0, 1].

    Returns
    -------
    (T, V, 3) float32
        Posed positions.
    """
    factors = np.asarray(factors, np.float64)
    weights = factors[:, :, None] * zone_masks[None, :, :]  # (T, Z, V)
    numerator = np.einsum("tzv,tz,zvk->tvk", weights, factors, zone_basis.astype(np.float64))
    denominator = weights.sum(axis=1)[:, :, None]
    safe = np.where(denominator > 0, denominator, 1.0)
    displacement = np.where(denominator > 0, numerator / safe, 0.0)
    return (rest_positions[None].astype(np.float64) + displacement).astype(np.float32)


def zones(
    rest_positions: np.ndarray,
    zone_masks: np.ndarray,
    zone_basis: np.ndarray,
    factors: np.ndarray,
    backend: ModuleType | None = None,
) -> np.ndarray:
    """Pose every frame in one Dr.Jit launch; same arguments and result as
    ``zones_reference``. ``backend`` is ``drjit.llvm`` or ``drjit.cuda`` (default:
    ``pipeline.jit.backend()``)."""
    import drjit as dr

    m = backend or jit.backend()
    factors = np.ascontiguousarray(factors, np.float32)
    n_frames, n_zones = factors.shape
    n_vertices = rest_positions.shape[0]
    if n_frames == 0:
        return np.zeros((0, n_vertices, 3), np.float32)

    index = dr.arange(m.UInt32, n_frames * n_vertices)
    frame = index // n_vertices
    vertex = index - frame * n_vertices
    rest = m.Float(np.ascontiguousarray(rest_positions, np.float32).ravel())
    factor_table = m.Float(factors.ravel())
    masks = m.Float(np.ascontiguousarray(zone_masks, np.float32).ravel())
    basis = m.Float(np.ascontiguousarray(zone_basis, np.float32).ravel())

    numerator = dr.zeros(m.Array3f, n_frames * n_vertices)
    denominator = dr.zeros(m.Float, n_frames * n_vertices)
    # Z is small and fixed per rig, so the zone loop unrolls into one kernel.
    for z in range(n_zones):
        factor = dr.gather(m.Float, factor_table, frame * n_zones + z)
        weight = factor * dr.gather(m.Float, masks, z * n_vertices + vertex)
        offset = dr.gather(m.Array3f, basis, z * n_vertices + vertex)
        numerator += weight * factor * offset
        denominator += weight
    displacement = dr.select(denominator > 0, numerator / dr.maximum(denominator, 1e-30), 0)
    posed = dr.gather(m.Array3f, rest, vertex) + displacement
    out = np.asarray(posed, dtype=np.float32)  # (3, T*V): Dr.Jit arrays are SoA
    return np.ascontiguousarray(out.T.reshape(n_frames, n_vertices, 3))

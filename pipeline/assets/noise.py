"""Deterministic 3D value noise (integer hashing, no global RNG state).

``value_noise(p, cell, seed)`` returns ``(N,) float32`` in about [-1, 1] for points
``p : (N, 3)``; features have size ``cell`` metres. Results depend only on the inputs,
so a texel gets the same value whichever chunk or process computes it.
"""

from __future__ import annotations

import numpy as np

Array = np.ndarray
_M = np.uint64(0xFFFFFFFF)


def lattice_hash(ix: Array, iy: Array, iz: Array, seed: int) -> Array:
    """``(N,) float32`` in [0, 1] per integer lattice point ``(ix, iy, iz)`` and ``seed``."""
    h = (
        ix.astype(np.uint64) * np.uint64(0x8DA6B343)
        ^ iy.astype(np.uint64) * np.uint64(0xD8163841)
        ^ iz.astype(np.uint64) * np.uint64(0xCB1AB31F)
        ^ np.uint64(seed * 0x9E3779B1 & 0xFFFFFFFF)
    ) & _M
    h ^= h >> np.uint64(15)
    h = (h * np.uint64(0x2C1B3C6D)) & _M
    h ^= h >> np.uint64(12)
    h = (h * np.uint64(0x297A2D39)) & _M
    h ^= h >> np.uint64(15)
    return (h.astype(np.float64) / 4294967295.0).astype(np.float32)


def value_noise(p: Array, cell: float, seed: int) -> Array:
    """Trilinear value noise with quintic fade, ``(N,) float32`` in [-1, 1]."""
    q = p.astype(np.float64) / cell + 1000.0  # keep lattice indices positive
    i = np.floor(q).astype(np.int64)
    f = (q - i).astype(np.float32)
    w = f * f * f * (f * (f * 6.0 - 15.0) + 10.0)
    out = np.zeros(len(p), np.float32)
    for dx in (0, 1):
        wx = w[:, 0] if dx else 1.0 - w[:, 0]
        for dy in (0, 1):
            wy = w[:, 1] if dy else 1.0 - w[:, 1]
            for dz in (0, 1):
                wz = w[:, 2] if dz else 1.0 - w[:, 2]
                out += wx * wy * wz * lattice_hash(i[:, 0] + dx, i[:, 1] + dy, i[:, 2] + dz, seed)
    return out * 2.0 - 1.0


def fbm(p: Array, cell: float, octaves: int, seed: int, gain: float = 0.5) -> Array:
    """Sum of ``octaves`` noise layers halving in size, normalised to about [-1, 1]."""
    out = np.zeros(len(p), np.float32)
    amp, norm = 1.0, 0.0
    for o in range(octaves):
        out += amp * value_noise(p, cell / (2**o), seed + 101 * o)
        norm += amp
        amp *= gain
    return out / norm

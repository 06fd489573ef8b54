"""Parts bound to the skin (eyelashes): they follow the posed skin's triangles.

Takes the asset's ``bindings.npz`` and the posed skin; gives the bound parts' posed
vertices. A bound vertex has a skin triangle ``(a, b, c)``, barycentric coordinates
``w`` of its root in that triangle and an offset ``o`` in the triangle's frame
``R = [e1, e2, n]`` (``e1`` along ``ab``, ``n`` the face normal, ``e2 = n x e1``):
``p = w . (a, b, c) + R o``. At the rest pose that gives the asset's positions; posed,
it follows the triangle's motion, rotation included (a closing lid turns its lashes),
and the head pose, since it reads the skin after ``pipeline.deform.headpose``.

``bindings.npz`` layout, per bound part ``<name>``: ``<name>.skin_vertices (Vp, 3)
uint32``, ``<name>.bary (Vp, 3) float32``, ``<name>.offset (Vp, 3) float32``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import AssetError

FILE = "bindings.npz"


@dataclass(frozen=True)
class SkinBinding:
    """One bound part: ``skin_vertices (Vp, 3) int64``, ``bary (Vp, 3)`` and
    ``offset (Vp, 3)`` float32 (see the module docstring)."""

    name: str
    skin_vertices: np.ndarray
    bary: np.ndarray
    offset: np.ndarray


def load(folder: str | Path, part_sizes: dict[str, int], n_skin: int) -> tuple[SkinBinding, ...]:
    """The bindings of an asset folder (none without ``bindings.npz``).

    ``part_sizes`` maps part names to vertex counts; a binding for a missing part,
    of the wrong length or naming a skin vertex past ``n_skin`` is an ``AssetError``.
    """
    path = Path(folder) / FILE
    if not path.is_file():
        return ()
    out = []
    with np.load(path) as data:
        names = sorted({key.rsplit(".", 1)[0] for key in data.files})
        for name in names:
            try:
                tri = data[f"{name}.skin_vertices"].astype(np.int64)
                bary = data[f"{name}.bary"].astype(np.float32)
                offset = data[f"{name}.offset"].astype(np.float32)
            except KeyError as exc:
                raise AssetError(f"{path}: binding '{name}' lacks {exc}") from None
            n = part_sizes.get(name)
            if n is None:
                raise AssetError(f"{path}: binding for unknown part '{name}'")
            if not (tri.shape == bary.shape == offset.shape == (n, 3)):
                raise AssetError(f"{path}: binding '{name}' does not have ({n}, 3) arrays")
            if len(tri) and (tri.min() < 0 or tri.max() >= n_skin):
                raise AssetError(f"{path}: binding '{name}' names a skin vertex out of range")
            for array in (tri, bary, offset):
                array.setflags(write=False)
            out.append(SkinBinding(name, tri, bary, offset))
    return tuple(out)


def frames(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Triangle frames ``(..., 3, 3)``, columns ``e1, e2, n`` (as the asset build's)."""
    e1 = b - a
    e1 = e1 / np.maximum(np.linalg.norm(e1, axis=-1, keepdims=True), 1e-20)
    n = np.cross(b - a, c - a)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-20)
    return np.stack([e1, np.cross(n, e1), n], axis=-1)


def pose(binding: SkinBinding, skin: np.ndarray) -> np.ndarray:
    """Posed vertices ``(T, Vp, 3) float32`` of a bound part on skin poses ``(T, V, 3)``."""
    corners = skin.astype(np.float64)[:, binding.skin_vertices]  # (T, Vp, 3, 3)
    a, b, c = corners[:, :, 0], corners[:, :, 1], corners[:, :, 2]
    root = np.einsum("vk,tvkj->tvj", binding.bary.astype(np.float64), corners)
    turn = frames(a, b, c)
    return (root + np.einsum("tvij,vj->tvi", turn, binding.offset)).astype(np.float32)


def apply(bindings: tuple[SkinBinding, ...], poses: Any) -> Any:
    """``poses`` (a ``deform.Poses``) with every bound part posed on its skin."""
    if not bindings:
        return poses
    parts = dict(poses.parts)
    for binding in bindings:
        parts[binding.name] = pose(binding, poses.skin)
    return dataclasses.replace(poses, parts=parts)

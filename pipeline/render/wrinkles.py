"""Expression wrinkles: per-frame blend of the baked wrinkle layers into the skin's normal map.

Takes the asset's ``wrinkles.npz`` (baked by :mod:`pipeline.assets.wrinkles`) and a frame's
AU intensities; writes the normal-map texture of the loaded scene in place. Each layer is a
region's crease pattern as an offset to the normal map's red and green channels (texture
values, ``n = 2 v - 1``; Mitsuba's ``normalmap`` normalises, so offsets add linearly):

    texture = base + sum_k (w_k,left * left_k + w_k,right * (1 - left_k)) * delta_k

``left_k`` is each texel's share of the subject's left side, so ``L12`` creases only the left
half of the face and a bilateral AU both. The layer weights come from :data:`LAYER_AUS`:
``w = clip(sum coeff * ramp(lo, hi, intensity))`` per side, where a side's intensity
of an AU is its bilateral value plus its ``L``/``R`` value. All weights 0 gives the base map
bit for bit.

The blend touches only the texels some layer covers (their union, packed once): one fused
Dr.Jit kernel per frame whose weights are opaque scalars, so it compiles once, then a
scatter into the texture's own array. The scalar variants run the same arithmetic in numpy.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.assets.wrinkles import LAYERS
from pipeline.errors import AssetError

Term = tuple[int, float, float, float]
"""``(AU number, coefficient, lo, hi)``: adds ``coefficient`` times the intensity ramped
linearly from 0 at ``lo`` to 1 at ``hi`` (so ``0, 1`` is the intensity itself)."""

LAYER_AUS: dict[str, tuple[Term, ...]] = {
    "forehead_medial": ((1, 1.0, 0.0, 1.0),),
    "forehead_lateral": ((2, 1.0, 0.0, 1.0),),
    "glabella": ((4, 1.0, 0.0, 1.0),),
    # A broad smile (AU12 past C) folds the eye corners even without AU6.
    "crow_feet": ((6, 1.0, 0.0, 1.0), (12, 0.6, 0.5, 1.0)),
    "lower_lid": ((6, 1.0, 0.0, 1.0), (12, 0.5, 0.5, 1.0)),
    "nose": ((9, 1.0, 0.0, 1.0),),
    "nasolabial": (
        (10, 0.7, 0.0, 1.0),
        (11, 1.0, 0.0, 1.0),
        (12, 0.8, 0.0, 1.0),
        (9, 0.3, 0.0, 1.0),
    ),
    "chin": ((17, 1.0, 0.0, 1.0),),
    "lips": ((18, 1.0, 0.0, 1.0), (22, 0.8, 0.0, 1.0), (23, 0.9, 0.0, 1.0), (24, 0.8, 0.0, 1.0)),
}
"""Wrinkle layer -> the AUs that crease it (FACS manual's appearance changes per AU)."""
assert tuple(LAYER_AUS) == LAYERS, "bake and blend must list the same layers"
TEXTURE_KEY = "skin.bsdf.normalmap.data"
"""``mi.traverse`` key of the skin's normal-map texels when the asset has wrinkles."""
MODES = ("textured", "clay")
"""Render modes that show wrinkles (clay gets a flat normal map carrying only them)."""


def _ramp(lo: float, hi: float, x: float) -> float:
    return min(max((x - lo) / (hi - lo), 0.0), 1.0)


def layer_weights(aus: Mapping[str, float]) -> np.ndarray:
    """Per-layer weights of one frame's AUs.

    Parameters
    ----------
    aus : dict of str to float
        AU key (``AU12``, ``L12``, ``R12``, as in ``Expression.au_keys``) to intensity.

    Returns
    -------
    (2, len(LAYERS)) float32
        Row 0 the subject's left side, row 1 the right, each in [0, 1].
    """
    from pipeline.motion import facs

    per_side = {"L": {}, "R": {}}
    for key, value in aus.items():
        parsed = facs.parse_au(key)
        for side in ("L", "R") if parsed.side is None else (parsed.side,):
            per_side[side][parsed.number] = per_side[side].get(parsed.number, 0.0) + float(value)
    out = np.zeros((2, len(LAYERS)), np.float32)
    for row, side in enumerate(("L", "R")):
        values = per_side[side]
        for k, name in enumerate(LAYERS):
            total = sum(
                coeff * _ramp(lo, hi, min(values.get(au, 0.0), 1.0))
                for au, coeff, lo, hi in LAYER_AUS[name]
            )
            out[row, k] = min(max(total, 0.0), 1.0)
    return out


@dataclass(frozen=True)
class WrinkleMaps:
    """The baked layers of one asset.

    Attributes
    ----------
    size : int
        Side ``S`` of the normal map they belong to.
    index : dict of str to (N,) int64
        Flat texel index ``row * S + col`` (row 0 = top of the PNG) of the layer's texels.
    delta : dict of str to (N, 2) float32
        Offset to the red and green texture values at full strength.
    left : dict of str to (N,) float32
        Share of the subject's left side at each texel, in [0, 1].
    """

    size: int
    index: dict[str, np.ndarray]
    delta: dict[str, np.ndarray]
    left: dict[str, np.ndarray]


def load_maps(path: str | Path) -> WrinkleMaps:
    """Read ``wrinkles.npz``; raises ``AssetError`` for a layer this code does not know."""
    path = Path(path)
    try:
        data = np.load(path)
    except (OSError, ValueError) as exc:
        raise AssetError(f"{path}: cannot read wrinkle maps: {exc}") from None
    with data:
        size = int(data["size"].reshape(-1)[0])
        names = sorted({name.split(".")[0] for name in data.files if "." in name})
        # (``source``, the digest of the files the bake read, is for the asset's tests.)
        unknown = sorted(set(names) - set(LAYERS))
        if unknown:
            raise AssetError(f"{path}: unknown wrinkle layer(s) {', '.join(unknown)}")
        return WrinkleMaps(
            size=size,
            index={n: data[f"{n}.index"].astype(np.int64) for n in names},
            delta={n: data[f"{n}.delta"].astype(np.float32) for n in names},
            left={n: data[f"{n}.left"].astype(np.float32) for n in names},
        )


def base_texture(textures: Mapping[str, Path], mode: str, size: int) -> np.ndarray:
    """The normal-map texels the wrinkles are added to, ``(S, S, 3) float32`` in [0, 1].

    ``textured`` mode: the asset's normal map as Mitsuba reads an 8-bit PNG (value / 255).
    ``clay``: a flat map (0.5, 0.5, 1), i.e. the mesh's own normal, so clay stays geometry
    only until a wrinkle shows.
    """
    if mode == "clay" or "skin_normal" not in textures:
        flat = np.empty((size, size, 3), np.float32)
        flat[...] = (0.5, 0.5, 1.0)
        return flat
    from PIL import Image

    with Image.open(textures["skin_normal"]) as image:
        texels = np.asarray(image.convert("RGB"), np.float32) / np.float32(255.0)
    if texels.shape[:2] != (size, size):
        raise AssetError(
            f"{textures['skin_normal']}: normal map is {texels.shape[1]}x{texels.shape[0]}, "
            f"the wrinkle maps were baked for {size}x{size}"
        )
    return texels


def enabled(textures: Mapping[str, Path], mode: str) -> bool:
    """Whether a scene in ``mode`` of an asset with these textures carries wrinkles."""
    return "skin_wrinkles" in textures and mode in MODES


@dataclass(frozen=True)
class Packed:
    """The layers laid over the union of their texels, two channels each (numpy).

    index : (2U,) uint32
        Flat element index (texel * 3 + channel) into the ``(S, S, 3)`` texture.
    base : (2U,) float32
    left, right : (len(LAYERS), 2U) float32
        ``delta * left_share`` and ``delta * (1 - left_share)`` per layer; zero where the
        layer does not reach.
    """

    index: np.ndarray
    base: np.ndarray
    left: np.ndarray
    right: np.ndarray


def pack(maps: WrinkleMaps, base: np.ndarray) -> Packed:
    """Gather every layer onto the union of covered texels (done once per scene)."""
    covered = np.unique(np.concatenate([maps.index[n] for n in maps.index] or [np.zeros(0, int)]))
    n = len(covered)
    left = np.zeros((len(LAYERS), n, 2), np.float32)
    right = np.zeros((len(LAYERS), n, 2), np.float32)
    for k, name in enumerate(LAYERS):
        if name not in maps.index:
            continue
        where = np.searchsorted(covered, maps.index[name])
        share = maps.left[name][:, None]
        left[k, where] = maps.delta[name] * share
        right[k, where] = maps.delta[name] * (1.0 - share)
    element = (covered[:, None] * 3 + np.arange(2)[None]).ravel()
    flat = base.reshape(-1)
    return Packed(
        index=element.astype(np.uint32),
        base=np.ascontiguousarray(flat[element], np.float32),
        left=left.reshape(len(LAYERS), -1),
        right=right.reshape(len(LAYERS), -1),
    )


class Blender:
    """Writes ``base + weighted layers`` into a scene's normal-map texture each frame.

    Parameters
    ----------
    params
        ``mi.traverse(scene)`` of a scene whose skin normal map holds ``base``.
    packed
        From :func:`pack`.
    key
        The texture's parameter key.
    """

    def __init__(self, params: Any, packed: Packed, key: str = TEXTURE_KEY):
        import drjit as dr

        self.params = params
        self.key = key
        tensor = params[key]
        self._tensor_type = type(tensor)
        self._shape = tuple(tensor.shape)
        array = tensor.array
        self._jit = dr.is_jit_v(array)
        if self._jit:
            float_type = type(array)
            index_type = dr.uint32_array_t(float_type)
            self._index = index_type(packed.index)
            self._base = float_type(packed.base)
            self._left = [float_type(row) for row in packed.left]
            self._right = [float_type(row) for row in packed.right]
            self._float = float_type
            # The texels as last written. The texture shares this array, so a scatter
            # into it copies first (Dr.Jit's copy-on-write) and Mitsuba sees a new array.
            self._texels = float_type(np.asarray(base_of(params, key), np.float32).ravel())
            dr.eval(self._index, self._base, self._left, self._right, self._texels)
        else:
            self._index = packed.index.astype(np.int64)
            self._base, self._left, self._right = packed.base, packed.left, packed.right
        self.weights = np.zeros((2, len(LAYERS)), np.float32)

    def set(self, weights: np.ndarray) -> None:
        """Write the texture for ``(2, len(LAYERS))`` weights (:func:`layer_weights`); the
        caller's ``params.update()`` then hands it to Mitsuba."""
        import drjit as dr

        weights = np.asarray(weights, np.float32).reshape(2, len(LAYERS))
        if np.array_equal(weights, self.weights):
            return  # the texture already holds these (all zeros: the base map)
        self.weights = weights.copy()
        if self._jit:
            values = self._base
            for k in range(len(LAYERS)):
                # Opaque weights: the traced kernel is the same every frame, so it is cached.
                wl = dr.opaque(self._float, float(weights[0, k]))
                wr = dr.opaque(self._float, float(weights[1, k]))
                values = dr.fma(self._left[k], wl, dr.fma(self._right[k], wr, values))
            dr.scatter(self._texels, values, self._index)
            self.params[self.key] = self._tensor_type(self._texels, self._shape)
            return
        values = self._base + weights[0] @ self._left + weights[1] @ self._right
        flat = np.array(self.params[self.key], np.float32).reshape(-1)
        flat[self._index] = values
        self.params[self.key] = self._tensor_type(flat.reshape(self._shape))


def blender(params: Any, textures: Mapping[str, Path], mode: str) -> Blender | None:
    """The wrinkle blend of a loaded scene (``mi.traverse`` parameters), or None where the
    asset has no wrinkle maps or the mode shows none. Starts from the texture as loaded."""
    if not enabled(textures, mode):
        return None
    return Blender(params, pack(load_maps(textures["skin_wrinkles"]), base_of(params)))


def base_of(params: Any, key: str = TEXTURE_KEY) -> np.ndarray:
    """The normal-map texels a scene holds now, ``(S, S, 3) float32``."""
    return np.array(params[key], np.float32)

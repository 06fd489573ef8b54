"""A person's skin by sex and age, painted over the base albedo in its UV space: brows
thinned or thickened, a beard shadow, tinted lips, and the static age lines (a floor
under the expression wrinkles' layer weights, ``pipeline.render.wrinkles``).

Regions are placed by head-space points (``pipeline.conventions``): every texel's point on
the base skin (``texel_points``, the UV layout rasterised once per asset) against the
asset's landmarks. Weights are smooth (C1 smoothsteps), so the painted changes have no
edge. Colours are linear RGB factors on the albedo.
"""

from __future__ import annotations

import numpy as np

from pipeline.assets.sdf import smoothstep
from pipeline.config.person import IdentityParams
from pipeline.face.records import Rig

TEXEL_SIDE = 512
"""Side of the texel-point map (the masks are smooth; the albedo's 1024 repeats each)."""
BEARD_TINT = np.array([0.70, 0.74, 0.82])
"""Albedo factor of a full, dark beard shadow: stubble under the skin greys and cools it."""
LIP_TINT = np.array([1.10, 0.86, 0.92])
"""Albedo factor of fully tinted lips (redder, less green)."""
BROW_HALF = 0.005
"""Metres: half the height of a full brow about its centre line."""
AGE_LINES = {
    "forehead_medial": (30.0, 75.0, 0.55),
    "forehead_lateral": (32.0, 75.0, 0.50),
    "glabella": (40.0, 80.0, 0.35),
    "crow_feet": (35.0, 75.0, 0.60),
    "lower_lid": (40.0, 80.0, 0.45),
    "nasolabial": (30.0, 75.0, 0.55),
    "lips": (50.0, 85.0, 0.45),
    "chin": (55.0, 90.0, 0.25),
}
"""Wrinkle layer -> ``(age at which it starts, age at which it is full, full weight)``:
lines that stay at rest grow with the years (forehead and nasolabial first, perioral
lines late)."""

_POINTS: dict[str, np.ndarray] = {}
_MASKS: dict[tuple[str, int], dict[str, np.ndarray]] = {}


def texel_points(the_rig: Rig) -> np.ndarray:
    """``(S, S, 3) float32`` base-skin point under each texel (row 0 on top; NaN where
    no triangle covers it), cached per asset. Overlapping charts (the mouth's and
    sockets' insides) give the outer skin, as the asset's own bakes do."""
    from pipeline.assets import bake, uv

    key = the_rig.asset_hash
    if key not in _POINTS:
        skin = the_rig.skin
        faces = skin.faces.astype(np.uint32)
        positions = skin.positions.astype(np.float64)
        texels = bake.rasterize(skin.uvs, faces, TEXEL_SIDE, uv.outer_priority(positions, faces))
        points = np.full((TEXEL_SIDE, TEXEL_SIDE, 3), np.nan, np.float32)
        points[texels.rows, texels.cols] = texels.interpolate(faces, positions)
        points.setflags(write=False)
        _POINTS[key] = points
    return _POINTS[key]


def _brow_line(the_rig: Rig, x: np.ndarray) -> np.ndarray:
    """Height of the brow's centre line over each ``x`` (iBUG 17-26, interpolated)."""
    p = the_rig.skin.positions.astype(np.float64)
    ibug = the_rig.landmarks["ibug68"]
    brow = p[[ibug[i] for i in range(17, 27)]]
    order = np.argsort(brow[:, 0])
    return np.interp(x, brow[order, 0], brow[order, 1])


def masks(the_rig: Rig, side: int) -> dict[str, np.ndarray]:
    """``name -> (side, side) float32`` weights in [0, 1] of the painted regions
    (``regions``) for an albedo of ``side`` texels, cached per asset."""
    key = (the_rig.asset_hash, side)
    if key in _MASKS:
        return _MASKS[key]
    p = texel_points(the_rig).astype(np.float64)
    covered = np.isfinite(p[..., 0])
    out = regions(the_rig, np.where(covered[..., None], p, 0.0))
    repeat = max(side // TEXEL_SIDE, 1)  # the map's texels repeated to the albedo's side
    _MASKS[key] = {
        k: np.repeat(np.repeat(np.where(covered, v, 0.0), repeat, 0), repeat, 1).astype(np.float32)
        for k, v in out.items()
    }
    return _MASKS[key]


def regions(the_rig: Rig, p: np.ndarray) -> dict[str, np.ndarray]:
    """``name -> (...)`` weights in [0, 1] at base-skin points ``p (..., 3)``: ``brow``
    (the brows' footprint, 2 cm above the eyes), ``below`` (how far under the brow's
    centre line, in ``BROW_HALF``; 0 above it), ``beard`` (upper lip, cheeks below the
    cheekbones, jaw and chin, fading onto the neck) and ``lips`` (the lips' footprint)."""
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    skin = the_rig.skin.positions.astype(np.float64)
    named = {k: skin[v] for k, v in the_rig.landmarks["named"].items()}
    eye_y = 0.5 * (named["eye_inner_left"][1] + named["eye_inner_right"][1])
    front = smoothstep(0.0, 0.03, z)
    line = _brow_line(the_rig, x)
    ax = np.abs(x)
    brow = smoothstep(eye_y + 0.002, eye_y + 0.006, y) * smoothstep(eye_y + 0.04, eye_y + 0.028, y)
    brow *= smoothstep(0.068, 0.055, ax) * front
    below = np.clip((line - y) / BROW_HALF, 0.0, None)
    nose_y, mouth_y = (
        named["subnasale"][1],
        0.5 * (named["mouth_corner_left"][1] + named["mouth_corner_right"][1]),
    )
    chin_y = named["menton"][1]
    half_mouth = 0.5 * abs(named["mouth_corner_left"][0] - named["mouth_corner_right"][0])
    beard = smoothstep(nose_y + 0.001, nose_y - 0.004, y) * smoothstep(0.0, 0.02, z + 0.045)
    cheek = smoothstep(eye_y - 0.045, eye_y - 0.060, y)  # below the cheekbones
    beard *= np.where(ax > half_mouth + 0.004, cheek, 1.0)
    beard *= smoothstep(chin_y - 0.035, chin_y - 0.01, y)  # onto the neck, then gone
    lips = np.hypot(x / (half_mouth + 0.001), (y - mouth_y) / 0.011)
    lips = smoothstep(1.1, 0.8, lips) * front
    beard *= 1.0 - lips
    return {"brow": brow, "below": below, "beard": beard, "lips": lips}


def paint(
    albedo: np.ndarray,
    hair: np.ndarray,
    skin: np.ndarray,
    hair_colour: np.ndarray,
    params: IdentityParams,
    regions: dict[str, np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """``(albedo, hair)`` of the base texture with this person's brows: below
    ``brow_density`` of a full brow's lower half the brow hair turns to plain ``skin``
    (plucked, thinner brows), above 1 the brow hair thickens (up to 1.5x). The returned
    ``hair`` is the new hair fraction, for the recolouring that follows.

    Parameters
    ----------
    albedo : (H, W, 3) linear base albedo; hair : (H, W, 1) its hair fraction; skin,
    hair_colour : (3,) its plain skin and the base hair colours; regions : ``masks``.
    """
    brow, below = regions["brow"], regions["below"]
    density = params.brow_density
    kept = smoothstep(density + 0.15, density - 0.15, below) if density < 1.0 else 1.0
    removed = (brow * (1.0 - kept))[..., None] * hair
    albedo = albedo + removed * (skin - hair_colour).astype(np.float32)
    thick = 1.0 + brow[..., None] * max(density - 1.0, 0.0)
    new_hair = np.clip((hair - removed) * thick, 0.0, 1.0)
    return albedo.astype(np.float32), new_hair.astype(np.float32)


def tint(albedo: np.ndarray, params: IdentityParams, hair_rgb: np.ndarray, regions) -> np.ndarray:
    """The albedo with the beard shadow (as dark as the beard's hair: none for white or
    very fair hair) and the lip tint of ``params``."""
    darkness = float(np.clip(1.0 - 4.0 * np.mean(hair_rgb), 0.0, 1.0))
    beard = regions["beard"][..., None] * np.float32(params.beard_shadow * darkness)
    lips = regions["lips"][..., None] * np.float32(params.lip_tint)
    factor = (1.0 + beard * (BEARD_TINT - 1.0).astype(np.float32)) * (
        1.0 + lips * (LIP_TINT - 1.0).astype(np.float32)
    )
    return np.clip(albedo * factor, 0.0, 1.0).astype(np.float32)


def wrinkle_floor(params: IdentityParams, layers: tuple[str, ...]) -> np.ndarray | None:
    """``(2, len(layers)) float32`` weights the person's lines keep at rest (both sides;
    ``AGE_LINES`` over ``params.age``), None where there are none."""
    row = np.zeros(len(layers), np.float32)
    for k, name in enumerate(layers):
        if name in AGE_LINES:
            start, full, weight = AGE_LINES[name]
            row[k] = weight * float(np.clip((params.age - start) / (full - start), 0.0, 1.0))
    if not row.any():
        return None
    return np.stack([row, row])

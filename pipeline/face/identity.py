"""Identities: one built head asset, many faces (shape offsets plus colouring).

Takes a built ``Rig`` and the config's ``head.identity`` (``resolve`` turns a seed plus
explicit fields into ``IdentityParams``); gives a new ``Rig`` whose rest positions (skin
and every part) and albedo colours are those of another person. The topology never
changes, so zones, muscles, landmarks, UVs and bindings stay valid: the identity is a
smooth displacement field evaluated at the base vertices, not a rebuild.

Shape fields are head-space offsets (``pipeline.conventions``) in [-1, 1] (``age`` in
[0, 1]), 0 the base head; colours come from pigment models (skin: two-layer
Kubelka-Munk; iris: stroma backscatter through melanins; hair: eumelanin and
pheomelanin absorption), applied as the ratio to the model's colour for ``BASE`` so the
painted detail is kept. ``docs/identities.md`` gives each field's effect and the
models' sources.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.assets.sdf import mirror, smoothstep
from pipeline.config.person import (
    ANCESTRIES,
    BASE,
    PEOPLE,
    SHAPE_FIELDS,
    Identity,
    IdentityParams,
    PeopleDistribution,
)
from pipeline.config.types import default_head
from pipeline.errors import AssetError
from pipeline.face import appearance, attach, people
from pipeline.face.records import Rig, eye_geometry, frozen


def from_seed(
    seed: int,
    target_names: Iterable[str] | None = None,
    population: PeopleDistribution = PEOPLE,
) -> IdentityParams:
    """A person sampled from ``seed`` (the same seed and population give the same person).

    By ``population`` (default: ``PEOPLE``): a woman (sex 0-0.15) or a man (0.85-1) at
    its odds, an age in years from its range or histogram, and one dominant ancestry
    (0.6-1) by its odds, the other two sharing the rest; muscle and weight normal about
    average (sd 0.15 and 0.18). Local targets (``sample_targets``) come from
    ``target_names``, the packaged head's without them.
    The fine shape amounts are normal with sd 0.3, and a woman's brow ridge sits 0.3
    lower, a man's 0.3 higher; sag grows with age past 35. Women get thinner brows
    (``brow_density`` 0.5-0.9: thinner ones hide the brows' actions of sadness
    and anger) and tinted lips, men fuller brows and a beard shadow of 0-0.9.

    Pigments follow ancestry: melanin is log-uniform within the ancestry's span
    (:data:`MELANIN_SPAN`), mixed by its weights in log space. Hair and iris pigment
    follow the skin's: darker skin gets dark hair and brown eyes, light skin any hair from
    blond to black, red now and then, and blue to brown eyes; hair greys past 45 years.
    """
    rng = np.random.default_rng([int(seed), 0x1DE47, 2])
    woman = rng.random() < population.female
    sex = float(rng.uniform(0.0, 0.15) if woman else rng.uniform(0.85, 1.0))
    age = _draw_age(rng, population)
    ancestry = np.zeros(3)
    odds = np.asarray(population.ancestry, np.float64)
    dominant = int(rng.choice(3, p=odds / odds.sum()))
    ancestry[dominant] = rng.uniform(0.6, 1.0)
    share = rng.dirichlet([1.0, 1.0]) * (1.0 - ancestry[dominant])
    ancestry[[k for k in range(3) if k != dominant]] = share
    ancestry /= ancestry.sum()
    shape = {name: float(np.clip(rng.normal(0.0, 0.3), -1.0, 1.0)) for name in SHAPE_FIELDS}
    shape["brow_ridge"] = float(np.clip(shape["brow_ridge"] + (-0.3 if woman else 0.3), -1, 1))
    shape["sag"] = float(np.clip((age - 35.0) / 45.0 + rng.normal(0.0, 0.1), 0.0, 1.0))
    spans = np.log(np.array(list(MELANIN_SPAN.values())))
    log_melanin = ancestry @ (spans[:, 0] + (spans[:, 1] - spans[:, 0]) * rng.uniform())
    melanin = float(np.clip(np.exp(log_melanin), 0.012, 0.43))
    dark = float(np.clip((np.log(melanin) - np.log(0.05)) / (np.log(0.25) - np.log(0.05)), 0, 1))
    hair_eu = float(np.exp(rng.uniform(np.log(0.25 + 3.5 * dark), np.log(8.0))))
    hair_ph = float(rng.uniform(0.0, 0.6) + (rng.uniform(1.0, 3.0) if rng.random() < 0.1 else 0.0))
    iris_eu = float(rng.uniform(0.02 + 1.2 * dark, 0.4 + 2.6 * dark + 0.6 * rng.random()))
    blood, iris_ph = float(rng.uniform(0.008, 0.045)), float(rng.uniform(0.0, 0.6))
    grey = float(np.clip((age - 45.0) / 35.0, 0.0, 1.0) * rng.uniform(0.1, 0.9))
    if woman:
        looks = {"brow_density": rng.uniform(0.5, 0.9), "beard_shadow": 0.0}
        looks["lip_tint"] = rng.uniform(0.3, 0.9)
    else:  # some men shave closely, most show a shadow
        looks = {"brow_density": rng.uniform(0.9, 1.4), "beard_shadow": rng.uniform(0.0, 0.9)}
        looks["lip_tint"] = rng.uniform(0.0, 0.15)
    names = target_names if target_names is not None else people.target_names(str(default_head()))
    return IdentityParams(
        sex=sex,
        age=age,
        **{name: float(w) for name, w in zip(ANCESTRIES, ancestry, strict=True)},
        muscle=float(np.clip(rng.normal(0.5, 0.15), 0.0, 1.0)),
        weight=float(np.clip(rng.normal(0.5, 0.18), 0.0, 1.0)),
        **shape,
        melanin=melanin,
        haemoglobin=blood,
        iris_eumelanin=min(iris_eu, 4.0),
        iris_pheomelanin=iris_ph,
        hair_eumelanin=min(hair_eu, 10.0),
        hair_pheomelanin=min(hair_ph, 4.0),
        hair_grey=grey,
        **{k: float(v) for k, v in looks.items()},
        targets=sample_targets(rng, names or ()),
    )


def _draw_age(rng: np.random.Generator, population: PeopleDistribution) -> float:
    if not population.age_bins:
        return float(rng.uniform(*population.age))
    weights = np.array([w for _, _, w in population.age_bins], np.float64)
    lo, hi, _ = population.age_bins[int(rng.choice(len(weights), p=weights / weights.sum()))]
    return float(rng.uniform(lo, hi))


MELANIN_SPAN = {"african": (0.15, 0.43), "asian": (0.035, 0.13), "caucasian": (0.012, 0.07)}
"""Epidermal melanin fraction, lightest to darkest, by ancestry (in ``ANCESTRIES`` order)."""
TARGET_SD = 0.3
"""Standard deviation of a sampled local target pair's amount (MakeHuman's slider units)."""
UNSAMPLED = (
    "head-trans-", "neck-trans-", "forehead-trans-", "head-age-", "head-angle-", "measure-",
    "mouth-angles-", "eyebrows-angle-", "eyebrows-trans-", "mouth-laugh-lines-",
    "mouth-dimples-", "forehead-nubian-", "ear-trans-",
)  # fmt: skip
"""Local targets ``from_seed`` leaves alone: moves of the whole head or neck, MakeHuman's
own age and tilt (the macros and the head pose say those), body measures, shapes an
expression makes (mouth corners up or down, raised or lowered brows, laugh lines: a
person's rest face must not carry an Action Unit's look), and the two whose transfer
creases the skin (the forehead's bulge, which hm08 places under our hairline, and ears
moved along the head)."""


def sample_targets(rng: np.random.Generator, names: Iterable[str]) -> tuple[tuple[str, float], ...]:
    """Local target weights: per feature (a name less its ``l-``/``r-`` side and its last
    word), one amount ``x ~ N(0, TARGET_SD)`` that weighs the feature's second target by
    ``x`` if positive, its first by ``-x`` if not; a feature of more than two targets
    (head shapes) gets one of them at 0-0.5. Both sides share the amount, each within 10 %
    of it."""
    features: dict[str, list[str]] = {}
    for name in sorted(set(names)):
        if any(part in name for part in UNSAMPLED):
            continue
        bare = name[2:] if name.startswith(("l-", "r-")) else name
        features.setdefault(bare.rsplit("-", 1)[0], []).append(bare)
    out: dict[str, float] = {}
    sides = set(names)
    for members in features.values():
        members = sorted(set(members))
        if len(members) > 2:
            pick, amount = members[int(rng.integers(len(members)))], float(rng.uniform(0.0, 0.5))
        elif len(members) == 2:
            x = float(np.clip(rng.normal(0.0, TARGET_SD), -1.0, 1.0))
            pick, amount = (members[1], x) if x > 0 else (members[0], -x)
        else:
            pick, amount = members[0], float(np.clip(abs(rng.normal(0.0, TARGET_SD)), 0, 1))
        for side in ("", "l-", "r-"):
            if side + pick in sides:
                jitter = 1.0 if not side else float(rng.uniform(0.9, 1.1))
                out[side + pick] = min(amount * jitter, 1.0)
    return tuple(sorted((k, v) for k, v in out.items() if v > 0.0))


def resolve(choice: Identity, target_names: Iterable[str] | None = None) -> IdentityParams:
    """The parameters of the config's ``head.identity``: ``from_seed(choice.seed)`` (or
    ``BASE``) with the explicitly written fields and targets replaced."""
    person = from_seed(choice.seed, target_names) if choice.seed is not None else BASE
    return people.with_targets(
        dataclasses.replace(person, **dict(choice.fields)), dict(choice.targets)
    )


# --------------------------------------------------------------------------- colour

WAVELENGTHS = np.arange(400.0, 701.0, 10.0)
"""Nanometres at which spectra are evaluated."""
HB_NM = np.arange(400.0, 741.0, 20.0)
HBO2_EXTINCTION = np.array(
    [266232, 480360, 102580, 44480, 26629.2, 20932.8, 24202.4, 53236, 32613.2, 50104, 3200,
     942, 442, 319.6, 277.6, 290, 348, 446]
)  # fmt: skip
"""Molar extinction of oxy-haemoglobin, cm^-1/M, at ``HB_NM`` (S. Prahl, omlc.org)."""
HB_EXTINCTION = np.array(
    [223296, 407560, 413280, 23388.8, 14550, 20862, 31589.6, 46592, 53788, 37020, 14677.2,
     6509.6, 4345.2, 3226.56, 2407.92, 1794.28, 1325.88, 1115.88]
)  # fmt: skip
"""Molar extinction of deoxy-haemoglobin, cm^-1/M, at ``HB_NM`` (S. Prahl, omlc.org)."""
EPIDERMIS_CM = 0.008
"""Epidermis thickness, cm (80 um)."""
OXYGEN_SATURATION = 0.75
HAEMOGLOBIN_G_PER_L = 150.0
XYZ_TO_LINEAR_SRGB = np.array(
    [[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]]
)
HAIR_EUMELANIN_SIGMA = np.array([0.419, 0.697, 1.37])
HAIR_PHEOMELANIN_SIGMA = np.array([0.187, 0.4, 1.05])
HAIR_ALBEDO_K = 2.5
"""``albedo = floor + (1 - floor) exp(-K sqrt(sigma_a))``: Chiang et al. 2016's colour
mapping, K chosen so that eumelanin 0.25 is light blond (~0.4) and 8 black (~0.02)."""
HAIR_FLOOR = 0.012
"""Grey that even black hair reflects (its cuticle), as in the painted brows."""
WHITE_HAIR = np.array([0.55, 0.53, 0.49])
"""Albedo of a hair without melanin (its keratin is faintly yellow)."""


def _lobe(lam: np.ndarray, mu: float, s1: float, s2: float) -> np.ndarray:
    s = np.where(lam < mu, s1, s2)
    return np.exp(-0.5 * ((lam - mu) / s) ** 2)


def matching_functions(lam: np.ndarray) -> np.ndarray:
    """CIE 1931 2-degree x, y, z matching functions ``(L, 3)`` (Wyman et al. 2013 fit)."""
    x = (
        1.056 * _lobe(lam, 599.8, 37.9, 31.0)
        + 0.362 * _lobe(lam, 442.0, 16.0, 26.7)
        - 0.065 * _lobe(lam, 501.1, 20.4, 26.2)
    )
    y = 0.821 * _lobe(lam, 568.8, 46.9, 40.5) + 0.286 * _lobe(lam, 530.9, 16.3, 31.1)
    z = 1.217 * _lobe(lam, 437.0, 11.8, 36.0) + 0.681 * _lobe(lam, 459.0, 26.0, 13.8)
    return np.stack([x, y, z], axis=1)


def spectrum_to_rgb(reflectance: np.ndarray) -> np.ndarray:
    """Linear sRGB ``(..., 3)`` of reflectance spectra ``(..., L)`` at ``WAVELENGTHS``
    (equal-energy light; a perfect white reflector gives 1, 1, 1)."""
    cmf = matching_functions(WAVELENGTHS)
    white = np.ones(len(WAVELENGTHS)) @ cmf @ XYZ_TO_LINEAR_SRGB.T
    return np.maximum(reflectance @ cmf @ XYZ_TO_LINEAR_SRGB.T / white, 0.0)


def skin_reflectance(melanin: float, haemoglobin: float) -> np.ndarray:
    """Diffuse reflectance spectrum ``(L,)`` of the two-layer skin model (module docstring).

    Kubelka-Munk with ``K = 2 mu_a`` and ``S = mu_s'``: the epidermis is a finite layer
    (reflectance ``R_e``, transmittance ``T_e``), the dermis semi-infinite (``R_d``), and
    ``R = R_e + T_e^2 R_d / (1 - R_e R_d)``.
    """
    lam = WAVELENGTHS
    mu_melanin = 519.0 * (lam / 500.0) ** -3.5
    mu_baseline = 0.244 + 85.3 * np.exp(-(lam - 154.0) / 66.2)
    extinction = OXYGEN_SATURATION * np.interp(lam, HB_NM, HBO2_EXTINCTION) + (
        1.0 - OXYGEN_SATURATION
    ) * np.interp(lam, HB_NM, HB_EXTINCTION)
    mu_blood = np.log(10.0) * extinction * HAEMOGLOBIN_G_PER_L / 64500.0
    scatter = 46.0 * (lam / 500.0) ** -1.421
    k_epi = 2.0 * (melanin * mu_melanin + (1.0 - melanin) * mu_baseline)
    k_derm = 2.0 * (haemoglobin * mu_blood + (1.0 - haemoglobin) * mu_baseline)
    a = 1.0 + k_epi / scatter
    b = np.sqrt(a * a - 1.0)
    x = b * scatter * EPIDERMIS_CM
    den = a * np.sinh(x) + b * np.cosh(x)
    r_epi, t_epi = np.sinh(x) / den, b / den
    ratio = k_derm / scatter
    r_derm = 1.0 + ratio - np.sqrt(ratio * ratio + 2.0 * ratio)
    return r_epi + t_epi**2 * r_derm / (1.0 - r_epi * r_derm)


def skin_rgb(melanin: float, haemoglobin: float) -> np.ndarray:
    """Linear sRGB ``(3,)`` of the skin model."""
    return spectrum_to_rgb(skin_reflectance(melanin, haemoglobin))


def iris_rgb(eumelanin: float, pheomelanin: float) -> np.ndarray:
    """Linear sRGB ``(3,)`` of the iris model: stroma backscatter ``0.2 + min(0.75, 0.2
    (l / 450 nm)^-4)`` (a flat collagen part plus Rayleigh-like scattering) seen twice
    through the pigmented anterior layer."""
    lam = WAVELENGTHS
    absorb = eumelanin * (lam / 500.0) ** -3.5 + pheomelanin * (lam / 500.0) ** -6.0
    stroma = 0.2 + np.minimum(0.75, 0.2 * (lam / 450.0) ** -4.0)
    return spectrum_to_rgb(stroma * np.exp(-2.0 * absorb))


def hair_rgb(eumelanin: float, pheomelanin: float, grey: float = 0.0) -> np.ndarray:
    """Linear sRGB albedo ``(3,)`` of hair with these melanin concentrations, a share
    ``grey`` of its hairs unpigmented (``WHITE_HAIR``)."""
    sigma = eumelanin * HAIR_EUMELANIN_SIGMA + pheomelanin * HAIR_PHEOMELANIN_SIGMA
    pigmented = HAIR_FLOOR + (1.0 - HAIR_FLOOR) * np.exp(-HAIR_ALBEDO_K * np.sqrt(sigma))
    return (1.0 - grey) * pigmented + grey * WHITE_HAIR


def _hair_of_params(params: IdentityParams) -> np.ndarray:
    return hair_rgb(params.hair_eumelanin, params.hair_pheomelanin, params.hair_grey)


LASH_BASE_RGB = (0.018, 0.012, 0.009)
"""Linear lash colour of the base head (``pipeline.render.scene``); an identity scales it as
its hair colour changes."""


def hair_fraction(albedo: np.ndarray, skin: np.ndarray) -> np.ndarray:
    """How much of each texel is painted hair, ``(H, W) float32`` in [0, 1].

    Hair is much darker than skin at about the same chromaticity; lips, mouth, nostrils
    and the caruncle are dark too, but red (a small green share), so they are left out.

    Parameters
    ----------
    albedo : (H, W, 3) float32
        Linear skin albedo.
    skin : (3,) float
        Linear colour of the plain skin of that texture.
    """
    luminance = albedo @ np.float32([0.2126, 0.7152, 0.0722])
    skin_luminance = float(np.dot(skin, [0.2126, 0.7152, 0.0722]))
    green = albedo[..., 1] / np.maximum(albedo.sum(-1), 1e-6)
    skin_green = float(skin[1] / np.sum(skin))
    dark = smoothstep(0.80, 0.15, luminance / skin_luminance)
    not_red = smoothstep(skin_green - 0.08, skin_green - 0.03, green)
    return (dark * not_red).astype(np.float32)


@functools.lru_cache(maxsize=4)
def linear_image(path: Path) -> np.ndarray:
    """A texture PNG as linear float32 ``(H, W, 3)`` (row 0 on top), read-only, cached."""
    from PIL import Image

    with Image.open(path) as image:
        texels = np.asarray(image.convert("RGB"), np.float32) / np.float32(255.0)
    linear = np.where(texels <= 0.04045, texels / 12.92, ((texels + 0.055) / 1.055) ** 2.4)
    linear = np.ascontiguousarray(linear, np.float32)
    linear.setflags(write=False)
    return linear


@functools.lru_cache(maxsize=4)
def _hair_of(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(hair fraction (H, W, 1), plain-skin colour (3,))`` of a skin albedo, cached."""
    albedo = linear_image(path)
    # Plain skin: the median of the brightest half of the texels (no hair, lips, creases).
    luminance = albedo @ np.float32([0.2126, 0.7152, 0.0722])
    bright = albedo[luminance >= np.median(luminance)]
    skin = np.median(bright, axis=0)
    hair = hair_fraction(albedo, skin)[..., None]
    hair.setflags(write=False)
    return hair, skin


def skin_albedo(
    path: Path, params: IdentityParams, regions: dict[str, np.ndarray] | None = None
) -> np.ndarray:
    """The skin albedo of ``params`` from the base texture, ``(H, W, 3) float32`` linear.

    ``new = ratio base + h (hair_new - ratio hair_base)``, with ``ratio`` the skin model's
    colour for ``params`` over its colour for ``BASE`` and ``h`` the hair fraction: skin
    texels keep their painted variation, hair texels take the new hair colour. With
    ``regions`` (``appearance.masks``) the brows are first thinned or thickened, and the
    beard shadow and lip tint applied last (``appearance.paint``, ``appearance.tint``).
    """
    base = linear_image(path)
    hair, skin = _hair_of(path)
    hair_new, hair_base = _hair_of_params(params), _hair_of_params(BASE)
    if regions is not None:
        base, hair = appearance.paint(base, hair, skin, hair_base, params, regions)
    ratio = skin_rgb(params.melanin, params.haemoglobin) / skin_rgb(BASE.melanin, BASE.haemoglobin)
    ratio32 = ratio.astype(np.float32)
    out = base * ratio32 + hair * (hair_new - ratio * hair_base).astype(np.float32)
    out = np.clip(out, 0.0, 1.0).astype(np.float32)
    return out if regions is None else appearance.tint(out, params, hair_new, regions)


def eye_albedo(
    path: Path, params: IdentityParams, iris_angle: float, pupil_angle: float
) -> np.ndarray:
    """The eyeball texture with the iris recoloured, ``(H, W, 3) float32`` linear.

    The texture is lat-long about the gaze axis (``pipeline.assets.textures.eye_albedo``):
    row ``r`` is the polar angle ``pi (r + 0.5) / H``; the iris lies between
    ``pupil_angle`` and ``iris_angle`` radians. Its texels are scaled by the iris model's
    colour ratio; pupil and sclera are kept.
    """
    base = linear_image(path)
    rows = base.shape[0]
    theta = np.pi * (np.arange(rows) + 0.5) / rows
    mask = smoothstep(1.04 * iris_angle, 0.98 * iris_angle, theta) * smoothstep(
        0.95 * pupil_angle, 1.08 * pupil_angle, theta
    )
    mask = mask.astype(np.float32)
    ratio = iris_rgb(params.iris_eumelanin, params.iris_pheomelanin) / iris_rgb(
        BASE.iris_eumelanin, BASE.iris_pheomelanin
    )
    scale = 1.0 + mask[:, None, None] * (ratio.astype(np.float32) - 1.0)
    return np.clip(base * scale, 0.0, 1.0).astype(np.float32)


# --------------------------------------------------------------------------- shape

EYE_RIGID = (0.014, 0.034)
"""Metres from an eyeball centre: space warps are its centre's displacement inside the
first, the warp itself beyond the second, smoothly blended between."""
EYE_NORMAL_FREE = (0.0155, 0.024)
"""Metres from an eyeball centre within which offsets along normals are off (lids and
the socket stay on the eyeball), fading in up to the second."""


@dataclass(frozen=True)
class Anchors:
    """Head-space points the shape fields are placed at (from the asset, metres)."""

    eyes: np.ndarray  # (2, 3): left (x > 0), right
    nose_tip: np.ndarray
    alae: np.ndarray  # (3,): the subject's left ala (x > 0); the right is mirrored
    chin: np.ndarray
    mouth: np.ndarray  # stomion, midline
    mouth_half_width: float
    brow: np.ndarray  # left mid-brow
    gonion: np.ndarray  # left jaw angle


def anchors(the_rig: Rig) -> Anchors:
    """The ``Anchors`` of a rig: eye centres and iBUG-68 landmarks of its skin
    (``AssetError`` without them)."""
    p = the_rig.skin.positions.astype(np.float64)
    ibug = [int(i) for i in the_rig.landmarks.get("ibug68", [])]
    if len(ibug) < 68:
        raise AssetError("identity: the asset has no iBUG-68 landmarks to place its fields at")
    if the_rig.eyelids is not None:
        eyes = np.asarray(the_rig.eyelids.centres, np.float64)
    else:
        found = eye_geometry(the_rig.metadata, the_rig.parts)
        if found is None:
            raise AssetError("identity: the asset gives no eye centres")
        eyes = found[0]

    def mid(*ids: int) -> np.ndarray:
        return p[[ibug[i] for i in ids]].mean(0)

    def left(point: np.ndarray) -> np.ndarray:
        return point * np.array([np.sign(point[0]) or 1.0, 1.0, 1.0])

    corners = p[[ibug[48], ibug[54]]]
    return Anchors(
        eyes=eyes,
        nose_tip=p[ibug[30]],
        alae=0.5 * (left(p[ibug[35]]) + left(p[ibug[31]])),
        chin=mid(7, 8, 9),
        mouth=mid(62, 66),
        mouth_half_width=float(0.5 * abs(corners[0, 0] - corners[1, 0])),
        brow=0.5 * (left(mid(23, 24, 25)) + left(mid(18, 19, 20))),
        gonion=0.5 * (left(mid(3, 4)) + left(mid(12, 13))),
    )


def _gauss(p: np.ndarray, centre: np.ndarray, radii: tuple[float, float, float]) -> np.ndarray:
    q = (p - centre) / np.asarray(radii)
    return np.exp(-np.einsum("ij,ij->i", q, q))


def _soft_clamp(t: np.ndarray, lo: float, hi: float, width: float) -> np.ndarray:
    """About ``clip(t, lo, hi)``, corners rounded over ``width`` (softplus; C-infinity).
    Exactly ``hi`` far above, ``lo - width ln 2`` far below."""
    top = hi - width * np.logaddexp(0.0, (hi - t) / width) + width * np.log(2.0)
    return lo + width * np.logaddexp(0.0, (top - lo) / width) - width * np.log(2.0)


def _eye_weights(p: np.ndarray, eyes: np.ndarray, band: tuple[float, float]) -> np.ndarray:
    """``(2, N)``: 1 within ``band[0]`` of each eye centre, 0 beyond ``band[1]``."""
    dist = np.linalg.norm(p[None] - eyes[:, None], axis=2)
    return 1.0 - smoothstep(band[0], band[1], dist)


def space_offsets(p: np.ndarray, params: IdentityParams, a: Anchors) -> np.ndarray:
    """Displacement ``(N, 3) float64`` of the space warps at points ``p`` (before the
    eyes' rigidity): face and jaw width, chin, nose, eye spacing and the sagging."""
    p = np.asarray(p, np.float64)
    q = mirror(p)
    side = np.tanh(p[:, 0] / 0.006)  # odd in x: the midline stays on the midline
    d = np.zeros_like(p)
    cheekbone = np.exp(-(((p[:, 1] - a.eyes[0, 1] + 0.015) / 0.04) ** 2))
    d[:, 0] += params.face_width * p[:, 0] * (0.05 + 0.04 * cheekbone)
    # Below the eye line y is scaled, smoothly clamped at the chin: the neck only shifts.
    below = _soft_clamp(p[:, 1] - a.eyes[0, 1], a.chin[1] - 0.01 - a.eyes[0, 1], 0.0, 0.008)
    d[:, 1] += params.face_length * 0.07 * below
    jaw = _gauss(q, a.gonion + np.array([0.0, -0.01, 0.0]), (0.035, 0.03, 0.045))
    d[:, 0] += params.jaw_width * 0.008 * side * jaw
    chin = _gauss(p, a.chin + np.array([0.0, -0.004, -0.006]), (0.026, 0.020, 0.030))
    d += params.chin * chin[:, None] * np.array([0.0, -0.005, 0.004])
    tip = _gauss(p, a.nose_tip + np.array([0.0, 0.002, -0.004]), (0.012, 0.016, 0.022))
    d += params.nose_length * tip[:, None] * np.array([0.0, -0.002, 0.0045])
    ala = _gauss(q, a.alae, (0.012, 0.010, 0.016))
    d[:, 0] += params.nose_width * 0.003 * side * ala
    eyes = _eye_weights(p, a.eyes, EYE_RIGID)
    d[:, 0] += params.eye_spacing * 0.003 * (eyes[0] - eyes[1])
    # Sagging: jowls over the jaw line, cheeks, lateral brows, the nose tip.
    jowl = _gauss(q, np.array([a.gonion[0] * 0.75, a.chin[1] + 0.02, a.chin[2] - 0.02]),
                  (0.022, 0.022, 0.035))  # fmt: skip
    malar = _gauss(q, np.array([a.eyes[0, 0] + 0.008, a.eyes[0, 1] - 0.03, a.eyes[0, 2]]),
                   (0.022, 0.02, 0.03))  # fmt: skip
    lateral_brow = _gauss(q, a.brow + np.array([0.012, 0.0, -0.01]), (0.014, 0.012, 0.03))
    sag = 0.004 * jowl + 0.002 * malar + 0.002 * lateral_brow + 0.0015 * tip
    d[:, 1] -= params.sag * sag
    return d


def rigid_eyes(p: np.ndarray, params: IdentityParams, a: Anchors) -> np.ndarray:
    """``space_offsets`` with each eye's surroundings moved as its centre moves."""
    p = np.asarray(p, np.float64)
    eyes = _eye_weights(p, a.eyes, EYE_RIGID)
    free = 1.0 - eyes.sum(0)
    at_centres = space_offsets(a.eyes, params, a)
    return space_offsets(p, params, a) * free[:, None] + eyes.T @ at_centres


def lip_direction(p: np.ndarray, a: Anchors) -> np.ndarray:
    """Unit ``(N, 3)``: forward, and away from the mouth line (upper lip up, lower down)
    past 1.5 mm from it, so the lips never move into each other."""
    dy = p[:, 1] - a.mouth[1]
    away = np.sign(dy) * 0.6 * smoothstep(0.0015, 0.005, np.abs(dy))
    v = np.stack([np.zeros(len(p)), away, np.ones(len(p))], axis=1)
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def lip_weights(p: np.ndarray, a: Anchors) -> np.ndarray:
    """``(V,)`` in [0, 1]: 1 over the lips' footprint in the (x, up) plane, fading out
    past the mouth corners, 1.1-1.7 cm above and below the mouth line and 2-3.5 cm behind
    the lip front. The same at every depth of the footprint, so the lips' inner walls move
    with their fronts and never fold."""
    ellipse = np.hypot(p[:, 0] / (a.mouth_half_width + 0.001), (p[:, 1] - a.mouth[1]) / 0.013)
    front = smoothstep(a.mouth[2] - 0.035, a.mouth[2] - 0.02, p[:, 2])
    return smoothstep(1.3, 0.85, ellipse) * front


def skin_offsets(
    p: np.ndarray, normals: np.ndarray, params: IdentityParams, a: Anchors
) -> np.ndarray:
    """Skin displacement ``(V, 3) float64``: the rigid-eyed space warp plus the offsets
    along the normals (brow ridge, cheek fat, under-eye bags) and the lips' (``lip_weights``
    along ``lip_direction``).

    Parameters
    ----------
    p, normals : (V, 3)
        Base skin positions and unit (smoothed) vertex normals.
    """
    p = np.asarray(p, np.float64)
    q = mirror(p)
    brow = _gauss(q, a.brow + np.array([-0.004, 0.0, 0.004]), (0.024, 0.010, 0.03))
    glabella = _gauss(p, np.array([0.0, a.brow[1] - 0.004, a.brow[2] + 0.01]), (0.012, 0.009, 0.02))
    malar = _gauss(q, np.array([a.eyes[0, 0] + 0.008, a.eyes[0, 1] - 0.038, a.eyes[0, 2]]),
                   (0.022, 0.022, 0.03))  # fmt: skip
    buccal = _gauss(q, np.array([a.eyes[0, 0] + 0.008, a.mouth[1] + 0.005, a.mouth[2] - 0.045]),
                    (0.018, 0.02, 0.025))  # fmt: skip
    bags = _gauss(q, a.eyes[0] + np.array([0.0, -0.016, 0.012]), (0.012, 0.005, 0.015))
    # A flatter brow has less room to go than a stronger one has to grow.
    ridge = params.brow_ridge * (0.003 if params.brow_ridge > 0 else 0.0018)
    normal = (
        ridge * np.maximum(brow, glabella)
        + params.cheek_fat * (0.0045 * malar + 0.003 * buccal)
        + params.sag * 0.0025 * bags
    )
    # Not on the lids and socket, nor in the mouth's corners, where the skin folds inward.
    normal *= 1.0 - _eye_weights(p, a.eyes, EYE_NORMAL_FREE).sum(0)
    mouth = np.hypot(p[:, 0] / (a.mouth_half_width + 0.002), (p[:, 1] - a.mouth[1]) / 0.008)
    normal *= smoothstep(1.0, 1.8, mouth)
    fullness = 0.0016 * params.lip_fullness - 0.0008 * params.sag
    d = rigid_eyes(p, params, a) + normal[:, None] * normals
    return d + (fullness * lip_weights(p, a))[:, None] * lip_direction(p, a)


NORMAL_SMOOTHING = 40
"""Neighbour-averaging rounds of the normals that offsets go along (about 5 mm): raw
vertex normals of the decimated skin turn 10-20 degrees between neighbours, and millimetres
along them fold small triangles over."""
_NORMALS: dict[str, np.ndarray] = {}
"""Smoothed base skin normals by ``asset_hash`` (one entry per asset a process uses)."""


def smooth_normals(positions: np.ndarray, faces: np.ndarray, rounds: int) -> np.ndarray:
    """Unit ``(V, 3) float64`` vertex normals averaged ``rounds`` times over each vertex's
    neighbours, with coincident vertices (UV seam copies) welded: both sides of a seam get
    one normal, so an offset along it opens no crack."""
    from pipeline.assets.mesh import vertex_normals, welded_averaging

    p = np.asarray(positions, np.float64)
    step, weld = welded_averaging(p, faces)
    raw = np.asarray(vertex_normals(p, faces), np.float64)
    n = np.zeros((step.shape[0], 3))
    np.add.at(n, weld, raw)
    for _ in range(rounds):
        n = step @ n
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    return n[weld]


def _skin_normals(the_rig: Rig) -> np.ndarray:
    """``smooth_normals`` of the base skin, cached per asset."""
    key = the_rig.asset_hash
    if key not in _NORMALS:
        skin = the_rig.skin
        _NORMALS[key] = frozen(smooth_normals(skin.positions, skin.faces, NORMAL_SMOOTHING))
    return _NORMALS[key]


def wrinkle_layers() -> tuple[str, ...]:
    """``pipeline.assets.wrinkles.LAYERS``, imported on first use: the wrinkle bake's module
    pulls in scipy.ndimage, which building a base rig (a dry run) never needs."""
    from pipeline.assets.wrinkles import LAYERS

    return LAYERS


def apply(the_rig: Rig, params: IdentityParams) -> Rig:
    """A new rig with this identity's rest positions and colours.

    The skin gets MakeHuman's offsets (``pipeline.face.people``; each eye's surroundings
    moved as the eye does, by the mean offset of its lids) plus ``skin_offsets``;
    eyeballs and corneas the displacement of their centre; teeth and mouth the skin's
    offsets carried inside (``people.field_at``) plus the rigid-eyed warp; lashes are
    re-posed on the new skin. Eyelid centres and clearances, the jaw hinge and the
    muscles' points move likewise; the zone selection, muscle and zone bases are the base
    head's (they are offsets on the fixed topology). Skin and eye albedos are recoloured
    in memory (``Rig.images``) and the lashes take the hair colour (``Rig.colours``).
    ``asset_hash`` gains the identity. ``apply(rig, BASE)`` is ``rig`` itself.
    """
    if params.is_base:
        return the_rig
    a = anchors(the_rig)
    skin = the_rig.skin
    base = skin.positions.astype(np.float64)
    targeted = people.uses_targets(params)
    if targeted:
        made, eye_made = _people_offsets(the_rig, params, base, a)
    else:
        made, eye_made = np.zeros_like(base), np.zeros((2, 3))

    def inside(p: np.ndarray) -> np.ndarray:  # both warps at points inside the head
        p = np.asarray(p, np.float64)
        return rigid_eyes(p, params, a) + people.field_at(p, base, made)

    offsets = made + skin_offsets(base, _skin_normals(the_rig), params, a)
    if targeted:
        offsets = people.unfold(base, skin.faces, offsets)
    moved = base + offsets
    new_skin = dataclasses.replace(skin, positions=frozen(moved.astype(np.float32)))
    eye_moves = rigid_eyes(a.eyes, params, a) + eye_made
    bound = {b.name: b for b in the_rig.bindings}
    parts = []
    for part in the_rig.parts:
        if part.name in bound:
            new = attach.pose(bound[part.name], new_skin.positions[None])[0]
        elif part.role in ("eye", "cornea"):
            centre = part.positions.astype(np.float64).mean(0)
            side = 0 if centre[0] > 0 else 1
            new = part.positions + eye_moves[side].astype(np.float32)
        else:
            new = (part.positions.astype(np.float64) + inside(part.positions)).astype(np.float32)
        parts.append(dataclasses.replace(part, positions=frozen(np.asarray(new, np.float32))))
    changes: dict = {
        "skin": new_skin,
        "parts": tuple(parts),
        "asset_hash": identity_hash(the_rig.asset_hash, params),
        "images": {**the_rig.images, **_images(the_rig, params)},
        "colours": {**the_rig.colours, "lashes": _lash_colour(params)},
        "metadata": _moved_metadata(the_rig.metadata, eye_moves),
        "wrinkle_floor": appearance.wrinkle_floor(params, wrinkle_layers()),
    }
    if the_rig.eyelids is not None:
        changes["eyelids"] = _moved_eyelids(the_rig.eyelids, new_skin.positions, eye_moves)
    if the_rig.jaw is not None:
        pivot = the_rig.jaw.pivot + inside(the_rig.jaw.pivot[None])[0]
        changes["jaw"] = dataclasses.replace(the_rig.jaw, pivot=frozen(pivot))
    if the_rig.muscles is not None:
        m = the_rig.muscles
        centres = m.centres + inside(m.centres).astype(np.float32)
        insertions = m.insertions + inside(m.insertions).astype(np.float32)
        changes["muscles"] = dataclasses.replace(
            m, centres=frozen(centres.astype(np.float32)), insertions=frozen(insertions)
        )
    return dataclasses.replace(the_rig, **changes)


EYE_LIDS = 0.018
"""Metres from an eyeball centre: the skin whose mean MakeHuman offset moves the eye."""
PEOPLE_EYE_RIGID = (0.0155, 0.024)
"""Metres from an eyeball centre: MakeHuman's offsets are the eye's own move inside the
first (the lids stay on the eyeball), their own beyond the second. Tighter than
``EYE_RIGID``: the targets shape the brows, cheekbones and nose bridge around the eye."""


def _people_offsets(
    the_rig: Rig, params: IdentityParams, base: np.ndarray, a: Anchors
) -> tuple[np.ndarray, np.ndarray]:
    """MakeHuman's skin offsets ``(V, 3)``, rigid around each eye, and the eyes' moves
    ``(2, 3)``."""
    data = people.load(the_rig.asset) if the_rig.asset else None
    if data is None:
        raise AssetError(
            f"identity: sex, age, ancestry, muscle, weight and targets need the asset's "
            f"{people.FILE} (python -m pipeline.assets people --anny ANNY_WHEEL)"
        )
    if len(data.corner) != len(base):
        raise AssetError(f"identity: {people.FILE} was made for another skin; re-bake it")
    offsets = people.skin_offsets(data, base, the_rig.skin.faces, params)
    dist = np.linalg.norm(base[None] - a.eyes[:, None], axis=2)
    eye_moves = np.array([offsets[d < EYE_LIDS].mean(0) for d in dist])
    eyes = _eye_weights(base, a.eyes, PEOPLE_EYE_RIGID)
    return offsets * (1.0 - eyes.sum(0))[:, None] + eyes.T @ eye_moves, eye_moves


def identity_hash(asset_hash: str, params: IdentityParams) -> str:
    """The rig's content hash with the identity folded in (frame caches, manifest)."""
    digest = hashlib.sha256(asset_hash.encode())
    digest.update(repr(dataclasses.astuple(params)).encode())
    return digest.hexdigest()[:16]


def _images(the_rig: Rig, params: IdentityParams) -> dict[str, np.ndarray]:
    images = {}
    tex = the_rig.textures
    if "skin_albedo" in tex:
        looks = ("brow_density", "beard_shadow", "lip_tint")
        painted = any(getattr(params, k) != getattr(BASE, k) for k in looks)
        side = linear_image(tex["skin_albedo"]).shape[0]
        with_uvs = painted and the_rig.skin.uvs is not None
        regions = appearance.masks(the_rig, side) if with_uvs else None
        images["skin_albedo"] = frozen(skin_albedo(tex["skin_albedo"], params, regions))
    if "eye_albedo" in tex:
        eyes = the_rig.metadata.get("eyes", {}).get("left", {})
        radius = float(eyes.get("radius", 0.012))
        iris, pupil = (float(eyes.get(k, d)) for k, d in IRIS_DEFAULTS.items())
        angles = (float(np.arcsin(min(r / radius, 1.0))) for r in (iris, pupil))
        images["eye_albedo"] = frozen(eye_albedo(tex["eye_albedo"], params, *angles))
    return images


IRIS_DEFAULTS = {"iris_radius": 0.00575, "pupil_radius": 0.0018}
"""Metres, where ``asset.json``'s ``eyes`` gives none (``pipeline.assets.params``)."""


def _lash_colour(params: IdentityParams) -> tuple[float, float, float]:
    scale = _hair_of_params(params) / _hair_of_params(BASE)
    return tuple(float(min(c * s, 1.0)) for c, s in zip(LASH_BASE_RGB, scale, strict=True))


def _moved_eyelids(lids, skin: np.ndarray, eye_moves: np.ndarray):
    """Eyelid arrays with moved centres and clearances recomputed on the new skin
    (capped at each eye's old cap, ``radius + gap``: the largest clearance)."""
    centres = np.asarray(lids.centres, np.float64) + eye_moves
    distance = np.linalg.norm(skin.astype(np.float64)[None] - centres[:, None], axis=2)
    cap = np.asarray(lids.clearance, np.float64).max(axis=1, keepdims=True)
    clearance = np.maximum(np.minimum(cap, distance - 1e-6), 0.0).astype(np.float32)
    return dataclasses.replace(lids, centres=frozen(centres), clearance=frozen(clearance))


def _moved_metadata(metadata: dict, eye_moves: np.ndarray) -> dict:
    eyes = metadata.get("eyes")
    if not isinstance(eyes, dict):
        return metadata
    moved = dict(eyes)
    for k, name in enumerate(("left", "right")):
        if isinstance(eyes.get(name), dict) and "centre" in eyes[name]:
            centre = np.asarray(eyes[name]["centre"], np.float64) + eye_moves[k]
            moved[name] = {**eyes[name], "centre": [float(c) for c in centre]}
    return {**metadata, "eyes": moved}

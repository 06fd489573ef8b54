"""FACS Action Units, emotion presets and the AU -> contraction-channel matrix.

``ACTION_UNITS`` is the catalogue (number, side, name, region, channel weights;
``catalogue_text`` prints it), ``PRESETS`` the emotions' AUs in the ``thesis`` and
``emfacs`` mappings. AU keys are ``12``, ``"AU12"``, ``"L12"`` or ``"R12"`` (``L``: the
subject's left, +X), intensities numbers in [0, 1] or FACS letters A-E (A 0.1 ... E
1.0). Channel factors are ``clip(intensities (T, A) @ au_matrix (A, K), 0, 1)``, ``(K,)``
for one pose. Pure data and numpy; ``docs/facs.md`` explains the keys, the weights and
the emotion tables.
"""

from __future__ import annotations

import math
import numbers
import re
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from pipeline.motion.channels import GAZE_CHANNELS, HEAD_CHANNELS, JAW_CHANNEL, PAIRED_MUSCLES

REGIONS = ("brow", "lids", "cheek", "nose", "mouth", "jaw", "head", "eyes")
"""Anatomical regions an AU belongs to (FACS upper face, lower face, head and eyes)."""

SIDES = ("L", "R")
"""``L``: subject's left (+X, channels ``*_left``); ``R``: subject's right."""

SIDE_SUFFIX = {"L": "_left", "R": "_right"}

PAIRED_CHANNELS = PAIRED_MUSCLES + (
    "orbicularis_oculi",
    "eyelid_close",
    "eyelid_raise",
    "eyelid_lower_raise",
    "brow",
    "mouth_corner",
)
"""Channels that come as ``<name>_left`` and ``<name>_right``: the rig's paired linear
muscles (``channels.PAIRED_MUSCLES``, the one list of them), the orbicularis oculi
sphincters, the eyelids, and the seed's brow and mouth-corner zones."""

MIDLINE_CHANNELS = (
    "mentalis",
    "orbicularis_oris",
    "orbicularis_oris_marginal",
    JAW_CHANNEL,
    "brow_inner",
    *HEAD_CHANNELS,
    *GAZE_CHANNELS,
)
"""Channels without a side: midline muscles, the jaw, the inner-brow zone, head and gaze."""

ZONE_CHANNELS = ("brow", "brow_inner", "mouth_corner")
"""Base names of the seed's zone channels, which stand in for an AU's muscles."""

CHANNEL_NAMES = (
    tuple(f"{base}{suffix}" for base in PAIRED_CHANNELS for suffix in ("_left", "_right"))
    + MIDLINE_CHANNELS
)
"""Every rig channel some AU drives, as the rig names it."""


@dataclass(frozen=True)
class ActionUnit:
    """One FACS Action Unit and the rig channels it drives.

    Attributes
    ----------
    number : int
        FACS number.
    name : str
        FACS name, e.g. ``"Lip Corner Puller"``.
    region : str
        One of ``REGIONS``.
    is_lateral : bool
        Whether a key may carry a side (``L12``).
    needs_side : bool
        Whether a key must carry one (AU 46, Wink).
    channels : tuple of (str, float)
        ``(channel, weight)``; a channel is a base name of ``PAIRED_CHANNELS`` (both
        sides) or a name of ``MIDLINE_CHANNELS``; weight in (0, 1].
    basis : str
        FACS muscular basis, for the reader.
    """

    number: int
    name: str
    region: str
    is_lateral: bool
    channels: tuple[tuple[str, float], ...]
    basis: str
    needs_side: bool = False

    def __post_init__(self) -> None:
        """Check region, channel names, weights and the side flags."""
        if self.region not in REGIONS:
            raise ValueError(f"AU {self.number}: region {self.region!r} not in {REGIONS}")
        for channel, weight in self.channels:
            if channel not in PAIRED_CHANNELS and channel not in MIDLINE_CHANNELS:
                raise ValueError(f"AU {self.number}: unknown channel {channel!r}")
            if not 0.0 < weight <= 1.0:
                raise ValueError(f"AU {self.number}: weight {weight} not in (0, 1]")
        has_paired = any(c in PAIRED_CHANNELS for c, _ in self.channels)
        if self.is_lateral and not has_paired:
            raise ValueError(f"AU {self.number}: lateral but drives no paired channel")
        if self.needs_side and not self.is_lateral:
            raise ValueError(f"AU {self.number}: needs a side but is not lateral")


def _au(
    number: int,
    name: str,
    region: str,
    lateral: bool,
    channels: dict[str, float],
    basis: str,
    needs_side: bool = False,
) -> ActionUnit:
    return ActionUnit(number, name, region, lateral, tuple(channels.items()), basis, needs_side)


_CATALOGUE = (
    # Upper face: brows.
    _au(
        1,
        "Inner Brow Raiser",
        "brow",
        True,
        {"frontalis_inner": 1.0, "secondary_frontalis": 0.4, "brow_inner": 0.3},
        "frontalis, pars medialis",
    ),
    # frontalis_major 0.7 (was 0.5): at 0.5 the outer brow rose 4.9 % IOD on the
    # rebuilt skin, under the 5 % target; a stronger frontalis_outer folds the temple.
    _au(
        2,
        "Outer Brow Raiser",
        "brow",
        True,
        {"frontalis_outer": 1.0, "frontalis_major": 0.7, "brow": 0.3},
        "frontalis, pars lateralis",
    ),
    _au(
        4,
        "Brow Lowerer",
        "brow",
        True,
        {"corrugator": 1.0, "lateral_corrugator": 0.6, "depressor_supercilii": 1.0},
        "depressor glabellae, depressor supercilii, corrugator supercilii",
    ),
    # Upper face: lids and cheeks.
    _au(5, "Upper Lid Raiser", "lids", True, {"eyelid_raise": 1.0}, "levator palpebrae superioris"),
    _au(
        6,
        "Cheek Raiser",
        "cheek",
        True,
        {"orbicularis_oculi_orbital": 1.0, "eyelid_lower_raise": 1.0, "eyelid_close": 0.15},
        "orbicularis oculi, pars orbitalis",
    ),
    _au(
        7,
        "Lid Tightener",
        "lids",
        True,
        {"eyelid_lower_raise": 1.0, "orbicularis_oculi_palpebral": 0.35, "orbicularis_oculi": 0.15},
        "orbicularis oculi, pars palpebralis",
    ),
    # Nose and lower face. AU 9 also pushes the infraorbital triangle up, which narrows
    # the eye from below (FACS): without it the nose wrinkled under staring eyes.
    _au(
        9,
        "Nose Wrinkler",
        "nose",
        True,
        {
            "nasalis": 1.0,
            "inner_labii_nasi": 1.0,
            "levator_labii": 0.35,
            "depressor_supercilii": 0.4,
            "eyelid_lower_raise": 0.5,
        },
        "levator labii superioris alaeque nasi",
    ),
    _au(
        10,
        "Upper Lip Raiser",
        "mouth",
        True,
        {"levator_labii": 1.0, "labii_nasi": 0.4},
        "levator labii superioris, caput infraorbitalis",
    ),
    _au(
        11,
        "Nasolabial Deepener",
        "mouth",
        True,
        {"labii_nasi": 0.5, "zygomatic_major": 0.25},
        "zygomaticus minor",
    ),
    _au(
        12,
        "Lip Corner Puller",
        "mouth",
        True,
        {"zygomatic_major": 1.0, "orbicularis_oris_marginal": 0.25, "mouth_corner": 0.15},
        "zygomaticus major",
    ),
    _au(
        13,
        "Sharp Lip Puller",
        "mouth",
        True,
        {"zygomatic_major": 0.5, "levator_labii": 0.4},
        "levator anguli oris (caninus)",
    ),
    _au(14, "Dimpler", "mouth", True, {"buccinator": 1.0}, "buccinator"),
    _au(
        15,
        "Lip Corner Depressor",
        "mouth",
        True,
        {"angular_depressor": 1.0},
        "depressor anguli oris (triangularis)",
    ),
    _au(
        16,
        "Lower Lip Depressor",
        "mouth",
        True,
        {"depressor_labii": 1.0},
        "depressor labii inferioris",
    ),
    _au(
        17,
        "Chin Raiser",
        "mouth",
        False,
        {"mentalis": 1.0, "orbicularis_oris_marginal": 0.2},
        "mentalis",
    ),
    _au(
        18,
        "Lip Pucker",
        "mouth",
        False,
        {"orbicularis_oris": 0.9, "mentalis": 0.2},
        "incisivii labii superioris and inferioris",
    ),
    _au(20, "Lip Stretcher", "mouth", True, {"risorius": 1.0}, "risorius with platysma"),
    _au(
        22,
        "Lip Funneler",
        "mouth",
        False,
        {"orbicularis_oris": 0.5, "depressor_labii": 0.3, "levator_labii": 0.2},
        "orbicularis oris",
    ),
    _au(
        23,
        "Lip Tightener",
        "mouth",
        False,
        {"orbicularis_oris_marginal": 1.0, "orbicularis_oris": 0.1},
        "orbicularis oris",
    ),
    _au(
        24,
        "Lip Presser",
        "mouth",
        False,
        {"orbicularis_oris_marginal": 0.8, "mentalis": 0.5},
        "orbicularis oris",
    ),
    _au(
        25,
        "Lips Part",
        "jaw",
        False,
        {"jaw_open": 0.15, "depressor_labii": 0.8},
        "depressor labii inferioris, or relaxed mentalis / orbicularis oris",
    ),
    _au(
        26,
        "Jaw Drop",
        "jaw",
        False,
        {"jaw_open": 0.5},
        "masseter relaxed; temporalis and internal pterygoid relaxed",
    ),
    _au(27, "Mouth Stretch", "jaw", False, {"jaw_open": 1.0}, "pterygoids, digastric"),
    _au(
        28,
        "Lip Suck",
        "mouth",
        False,
        {"orbicularis_oris_marginal": 1.0, "orbicularis_oris": 0.3, "buccinator": 0.3},
        "orbicularis oris",
    ),
    # Nostrils.
    _au(
        38,
        "Nostril Dilator",
        "nose",
        True,
        {"dilator_naris": 1.0},
        "nasalis, pars alaris (dilator naris)",
    ),
    # Eyelids (FACS 2002 codes these with AU 43 and timing; kept separate here).
    _au(41, "Lid Droop", "lids", True, {"eyelid_close": 0.6}, "relaxed levator palpebrae"),
    _au(42, "Slit", "lids", True, {"eyelid_close": 0.7}, "orbicularis oculi"),
    _au(43, "Eyes Closed", "lids", True, {"eyelid_close": 1.0}, "relaxed levator palpebrae"),
    _au(
        44,
        "Squint",
        "lids",
        True,
        {"eyelid_close": 0.35, "eyelid_lower_raise": 0.6, "orbicularis_oculi_palpebral": 0.6},
        "orbicularis oculi, pars palpebralis",
    ),
    _au(
        45,
        "Blink",
        "lids",
        False,
        {"eyelid_close": 1.0},
        "relaxed levator palpebrae, orbicularis oculi pars palpebralis",
    ),
    _au(
        46,
        "Wink",
        "lids",
        True,
        {"eyelid_close": 1.0, "orbicularis_oculi_palpebral": 0.5},
        "orbicularis oculi, one side",
        needs_side=True,
    ),
    # Head pose (rigid; the renderer turns the head) and gaze.
    _au(51, "Head Turn Left", "head", False, {"head_turn_left": 1.0}, "head position"),
    _au(52, "Head Turn Right", "head", False, {"head_turn_right": 1.0}, "head position"),
    _au(53, "Head Up", "head", False, {"head_up": 1.0}, "head position"),
    _au(54, "Head Down", "head", False, {"head_down": 1.0}, "head position"),
    _au(55, "Head Tilt Left", "head", False, {"head_tilt_left": 1.0}, "head position"),
    _au(56, "Head Tilt Right", "head", False, {"head_tilt_right": 1.0}, "head position"),
    _au(57, "Head Forward", "head", False, {"head_forward": 1.0}, "head position"),
    _au(58, "Head Back", "head", False, {"head_back": 1.0}, "head position"),
    _au(61, "Eyes Turn Left", "eyes", False, {"eyes_left": 1.0}, "eye position"),
    _au(62, "Eyes Turn Right", "eyes", False, {"eyes_right": 1.0}, "eye position"),
    _au(63, "Eyes Up", "eyes", False, {"eyes_up": 1.0}, "eye position"),
    _au(64, "Eyes Down", "eyes", False, {"eyes_down": 1.0}, "eye position"),
)

ACTION_UNITS: dict[int, ActionUnit] = {au.number: au for au in _CATALOGUE}
"""The catalogue, by FACS number, in ascending order."""

AU_NUMBERS: tuple[int, ...] = tuple(ACTION_UNITS)
LATERAL_AU_NUMBERS: tuple[int, ...] = tuple(n for n, au in ACTION_UNITS.items() if au.is_lateral)

INTENSITY_LETTERS: dict[str, float] = {"A": 0.1, "B": 0.25, "C": 0.5, "D": 0.75, "E": 1.0}
"""FACS intensity letters: A trace, B slight, C marked, D severe, E maximum."""


def _numbers(numbers_: Sequence[int]) -> str:
    return ", ".join(str(n) for n in numbers_)


# --------------------------------------------------------------------------- keys


@dataclass(frozen=True)
class AUKey:
    """One Action Unit, bilateral (``side=None``) or on one side of the face.

    Attributes
    ----------
    number : int
        FACS number, one of ``AU_NUMBERS``.
    side : str or None
        ``"L"`` (subject's left, +X), ``"R"``, or ``None`` for both sides.

    Raises
    ------
    ValueError
        For an unknown number, a side on a non-lateral AU, or no side on AU 46.
    """

    number: int
    side: str | None = None

    def __post_init__(self) -> None:
        """Check the number and the side against the catalogue."""
        if isinstance(self.number, bool) or not isinstance(self.number, int):
            raise ValueError(f"AU number must be an int, got {self.number!r}")
        au = ACTION_UNITS.get(self.number)
        if au is None:
            raise ValueError(f"unknown AU {self.number}; valid AUs: {_numbers(AU_NUMBERS)}")
        if self.side is not None and self.side not in SIDES:
            raise ValueError(f"AU side must be 'L' or 'R' (or none), got {self.side!r}")
        if self.side is not None and not au.is_lateral:
            raise ValueError(
                f"AU {self.number} ({au.name}) takes no L/R side; "
                f"AUs with a side: {_numbers(LATERAL_AU_NUMBERS)}"
            )
        if self.side is None and au.needs_side:
            raise ValueError(
                f"AU {self.number} ({au.name}) acts on one side: write L{self.number} "
                f"or R{self.number}"
            )

    @property
    def unit(self) -> ActionUnit:
        """The catalogue entry of this key's AU."""
        return ACTION_UNITS[self.number]

    def __str__(self) -> str:
        """FACS notation that ``parse_au`` reads back: ``AU12``, ``L12``, ``R12``."""
        return f"{self.side}{self.number}" if self.side else f"AU{self.number}"


_KEY_RE = re.compile(r"^(?:(?P<side>[LR])|AU)?(?P<number>\d+)$", re.IGNORECASE)


def parse_au(key: str | int | AUKey) -> AUKey:
    """Parse an AU key.

    Parameters
    ----------
    key : str or int or AUKey
        ``12``, ``"12"``, ``"AU12"``, ``"L12"`` or ``"R12"`` (case-insensitive,
        surrounding spaces ignored); an ``AUKey`` is returned as is.

    Returns
    -------
    key : AUKey
        The parsed key.

    Raises
    ------
    ValueError
        If the text is not of these forms, the number is unknown or the side is not
        allowed; the message lists the valid AU numbers.
    """
    if isinstance(key, AUKey):
        return key
    if isinstance(key, int) and not isinstance(key, bool):
        return AUKey(key)
    if not isinstance(key, str):
        raise ValueError(
            f"an AU key is a number or text like 12, AU12, L12, R12, got {key!r}; "
            f"valid AUs: {_numbers(AU_NUMBERS)}"
        )
    match = _KEY_RE.match(key.strip())
    if match is None:
        raise ValueError(
            f"{key!r} is not an AU key: write 12, AU12, L12 or R12; "
            f"valid AUs: {_numbers(AU_NUMBERS)}"
        )
    side = match["side"].upper() if match["side"] else None
    return AUKey(int(match["number"]), side)


def intensity(value: float | str) -> float:
    """Return an AU intensity as a number in [0, 1].

    Parameters
    ----------
    value : float or str
        A finite number in [0, 1], or a FACS letter ``A``-``E`` (either case):
        A 0.1 trace, B 0.25 slight, C 0.5 marked, D 0.75 severe, E 1.0 maximum.

    Returns
    -------
    intensity : float
        In [0, 1].

    Raises
    ------
    ValueError
        For anything else.
    """
    if isinstance(value, str):
        letter = value.strip().upper()
        if letter in INTENSITY_LETTERS:
            return INTENSITY_LETTERS[letter]
    elif isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_):
        number = float(value)
        if math.isfinite(number) and 0.0 <= number <= 1.0:
            return number
    letters = ", ".join(f"{k} {v:g}" for k, v in INTENSITY_LETTERS.items())
    raise ValueError(
        f"an AU intensity is a number in [0, 1] or a FACS letter ({letters}), got {value!r}"
    )


_to_intensity = intensity  # ``emotion_aus`` has a parameter of that name


# --------------------------------------------------------------------------- channels


def au_channels(key: AUKey) -> dict[str, float]:
    """Return the rig channels one key drives, with their weights.

    A bilateral key drives both sides of a paired channel; ``L``/``R`` only the
    ``_left``/``_right`` one, and half the weight of a midline channel.

    Parameters
    ----------
    key : AUKey
        The key.

    Returns
    -------
    weights : dict of str to float
        Channel name (as in ``CHANNEL_NAMES``) to weight in (0, 1].
    """
    out: dict[str, float] = {}
    for base, weight in key.unit.channels:
        if base in PAIRED_CHANNELS:
            sides = (key.side,) if key.side else SIDES
            for side in sides:
                out[base + SIDE_SUFFIX[side]] = weight
        else:
            out[base] = weight / 2 if key.side else weight
    return out


def au_matrix(au_keys: Sequence[AUKey], channel_names: Sequence[str]) -> np.ndarray:
    """Build the AU -> channel weight matrix.

    Factors of T frames are ``clip(intensities @ au_matrix(...), 0, 1)``.

    Parameters
    ----------
    au_keys : (A,) sequence of AUKey
        Row order.
    channel_names : (K,) sequence of str
        The rig's channels, column order; names no AU drives get a zero column.

    Returns
    -------
    matrix : (A, K) float32
        ``matrix[a, k]``: weight of channel k per unit intensity of key a.
    """
    column = {name: k for k, name in enumerate(channel_names)}
    matrix = np.zeros((len(au_keys), len(channel_names)), dtype=np.float32)
    for a, key in enumerate(au_keys):
        channels = au_channels(parse_au(key))
        if any(name in column and not _is_zone(name) for name in channels):
            channels = {name: w for name, w in channels.items() if not _is_zone(name)}
        for name, weight in channels.items():
            if name in column:
                matrix[a, column[name]] = weight
    return matrix


def _is_zone(channel: str) -> bool:
    return channel.removesuffix("_left").removesuffix("_right") in ZONE_CHANNELS


def channel_factors(au_values: Mapping[AUKey, float], channel_names: Sequence[str]) -> np.ndarray:
    """Contraction factors of the rig's channels for one set of AU intensities.

    Parameters
    ----------
    au_values : mapping of AUKey to float
        Intensities in [0, 1] (letters A-E are accepted too); both ``AU12`` and
        ``L12`` may appear, their contributions add.
    channel_names : (K,) sequence of str
        The rig's channels; channels no AU drives stay 0, AU channels the rig lacks
        are dropped.

    Returns
    -------
    factors : (K,) float32
        Sum of intensity x weight per channel, clipped to [0, 1].
    """
    keys = [parse_au(key) for key in au_values]
    values = np.array([intensity(v) for v in au_values.values()], dtype=np.float32)
    matrix = au_matrix(keys, channel_names)
    return np.clip(values @ matrix, 0.0, 1.0).astype(np.float32)


# --------------------------------------------------------------------------- emotions

EMOTIONS = ("anger", "contempt", "disgust", "fear", "happiness", "sadness", "surprise")
MAPPINGS = ("thesis", "emfacs")
DEFAULT_MAPPING = "thesis"

PRESETS: dict[str, dict[str, dict[str, float | str]]] = {
    # The seed's table 1.2, disgust from its section 1.2.1; contempt is EMFACS's.
    "thesis": {
        # Brows straight up to the maximum, lids wide, a loose oval mouth (15, 16, 20 low:
        # "without muscular tension"), the jaw dropped the whole of AU 26. 15 and 20 at
        # 0.05 (were 0.15): their sideways pull widened the oval toward fear's stretched
        # mouth. AU 5 stays at 0.8: at 1.0, under AU 1 + 2, the upper lid folds (24 deg,
        # 4 flipped faces). AU 16 at 0.5:
        # since the mouth corners follow the open jaw part-way (rig.commissure_jaw_weights),
        # at 0.3 the opening narrowed to a thin lens toward them.
        "surprise": {"1": 1.0, "2": 1.0, "5": 0.8, "15": 0.05, "16": 0.5, "20": 0.05, "26": 1.0},
        # Inner brows up and drawn together (1 > 2, with 4), wide lids, mouth slightly
        # open and stretched sideways. AU 5 at 0.9 (a 22.5 deg lid turn, the sclera still
        # bared above the iris): at E, stacked under AU 1's pull on the lid, it creased the
        # skin under the brow (fold angle 23.9 deg, 20.9 at 0.9).
        "fear": {"1": 1.0, "2": 0.6, "4": 0.5, "5": 0.9, "15": 0.3, "20": 0.7, "26": 0.6},
        # Brows down and together, lids tight from below; AU 2 only at a trace (raised
        # outer brows read as surprise). AU 7 at 0.35: the seed's angry eye is "wide open"
        # under the lowered brow, and at 0.7 it narrowed to a squint. The mouth is the
        # seed's shouting variant, "open, the upper lip curled, the lower lip straight",
        # which is what the table's 10 + 20 + 26 make (its plain anger's closed, pressed
        # mouth needs 23 or 24, which the table lacks). With 26 at a trace (it was 0.05,
        # 10 0.45, 20 0.3) the lips only bared the teeth in a half-closed grimace. 20
        # stays at 0.5: at 0.6 the stretched corners read as a grin.
        "anger": {"2": 0.05, "4": 1.0, "7": 0.35, "9": 0.2, "10": 0.6, "20": 0.5, "26": 0.5},
        # Corners up toward the ears, cheeks push the lower lids up; brows inactive (1 trace).
        # AU 6 at 0.7: at E its lower lid rises 20 degrees and leaves a slit.
        # Table 1.2 has no lips-part AU for the prose's open smile: configs/happiness.yaml
        # adds 25 and 26 to its pose.
        "happiness": {"1": 0.05, "6": 0.7, "12": 1.0, "14": 0.25},
        # Inner brow corners up, corners down, lips tight. Table 1.2 has no AU for the
        # prose's "eyes slightly closed": configs/sadness.yaml adds 41 to its pose.
        "sadness": {"1": 1.0, "4": 0.6, "15": 0.8, "23": 0.35},
        # Inner brows down, squint, nose wrinkle, upper lip up to one side, chin up. AU 44
        # at 0.35 (was 0.7): on top of AU 9's lower-lid raise, 0.7 shut the eyes, where the
        # seed's eyes keep a "squinting gaze". AU 4 at 0.5 and 17 at 0.3 (were 0.7, 0.6):
        # the seed lowers the brows "mainly at the inner corners" and pushes the lower lip
        # up "slightly"; at 0.7 the brow gave anger's glare.
        "disgust": {"4": 0.5, "44": 0.35, "9": 1.0, "R10": 1.0, "L10": 0.6, "17": 0.3},
    },
    "emfacs": {
        "happiness": {"6": 0.7, "12": 1.0},
        "sadness": {"1": 1.0, "4": 0.6, "15": 0.8},
        "surprise": {"1": 1.0, "2": 1.0, "5": "B", "26": 1.0},
        # EMFACS's 1+2+4+5+20+25 (with 7's tense lower lid): the lips part and stretch
        # back over the teeth while the jaw drops only a little (26 at 0.3). With 20 at
        # 0.8 and the jaw at 0.6 and no 25 the mouth was surprise's open oval.
        "fear": {"1": 1.0, "2": 0.6, "4": 0.6, "5": 0.9, "7": 0.3, "20": 1.0, "25": 1.0, "26": 0.3},
        # A glare (5 with 4) and lips pressed together: anger needs the mouth. EMFACS's
        # 4+5+7+17+24 (the seed's "slightly pressed lips with a bulging chin"): 24 presses the
        # lips and, with 17, turns them down over a raised chin, where 23 only thinned
        # them and the face read as stern or calm. 17 at 0.4 and 24 at 0.8: at 0.5 + 1.0
        # the skin under the lower lip creases (32 deg, 10 mm below it; adding 23 does the
        # same). AU 5 at 0.5 and 7 at 1.0 (were 0.7, 0.8): the seed's angry eye is wide
        # but "the lowered lid keeps the sclera from showing above the iris"; at 0.7 the
        # sclera showed there, which is fear's cue.
        "anger": {"4": 1.0, "5": 0.5, "7": 1.0, "17": 0.4, "24": 0.8},
        "disgust": {"9": 1.0, "15": 0.5, "16": 0.4},
        # EMFACS: R12A + R14A; raised so that it shows (see the module docstring). R14 at
        # 1.0 folds the cheek 17 mm beside the corner (6 flipped faces); with R14 at 0.7,
        # R12 at 1.0 (was 0.9, while the skin folded at it) peaks at 17.8 deg and lifts
        # the corner a little more, which is what is left of the smirk at +30 deg yaw.
        "contempt": {"R12": 1.0, "R14": 0.7},
    },
}
"""Emotion presets as written: mapping -> emotion -> AU key -> intensity (number or letter)."""
# EMFACS's smirk with the eyes of the seed's contempt (section 1.2.1: "the lids can be partly
# closed, the eyes looking down"): 41 at 0.35 narrows the eye to 81 % of its neutral
# aperture (bench_expressions, yaw 0; the smirk alone 93 %), 64 at 0.3 turns the eyes 6 deg
# down. The smirk alone, under open lids, read as a friendly half-smile.
PRESETS["thesis"]["contempt"] = {**PRESETS["emfacs"]["contempt"], "41": 0.35, "64": 0.3}

_EMOTION_AUS: dict[str, dict[str, dict[AUKey, float]]] = {
    mapping: {
        emotion: {parse_au(k): intensity(v) for k, v in table.items()}
        for emotion, table in emotions.items()
    }
    for mapping, emotions in PRESETS.items()
}
if any(set(table) != set(EMOTIONS) for table in _EMOTION_AUS.values()):
    raise RuntimeError("every mapping must define every emotion in EMOTIONS")


def emotion_aus(
    name: str, mapping: str = DEFAULT_MAPPING, intensity: float | str = 1.0
) -> dict[AUKey, float]:
    """Return the AU intensities of an emotion's apex.

    Parameters
    ----------
    name : str
        One of ``EMOTIONS`` (case-insensitive).
    mapping : str
        One of ``MAPPINGS``: ``thesis`` (the seed's table) or ``emfacs``.
    intensity : float or str
        Scale of the whole expression, in [0, 1] or a letter A-E.

    Returns
    -------
    aus : dict of AUKey to float
        Each preset intensity times ``intensity``.

    Raises
    ------
    ValueError
        For an unknown emotion or mapping (the message lists the valid ones) or a
        bad intensity.
    """
    scale = _to_intensity(intensity)
    if mapping not in _EMOTION_AUS:
        raise ValueError(f"unknown emotion mapping {mapping!r}; valid: {', '.join(MAPPINGS)}")
    table = _EMOTION_AUS[mapping]
    key = name.strip().lower() if isinstance(name, str) else name
    if key not in table:
        raise ValueError(f"unknown emotion {name!r}; valid: {', '.join(EMOTIONS)}")
    return {au: value * scale for au, value in table[key].items()}


def blend(a: Mapping[AUKey, float], b: Mapping[AUKey, float], w: float) -> dict[AUKey, float]:
    """Mix two sets of AU intensities linearly (seed eq. 1.1): ``(1 - w)·a + w·b``.

    Parameters
    ----------
    a, b : mapping of AUKey to float
        Intensities in [0, 1]; an AU missing from one counts as 0 there.
    w : float
        Weight of ``b`` in [0, 1].

    Returns
    -------
    aus : dict of AUKey to float
        Over the union of keys, in the order of ``a`` then ``b``'s new keys.
    """
    w = intensity(w)
    keys = list(dict.fromkeys([*a, *b]))
    return {k: (1.0 - w) * intensity(a.get(k, 0.0)) + w * intensity(b.get(k, 0.0)) for k in keys}


# --------------------------------------------------------------------------- listing


def _channel_text(channels: tuple[tuple[str, float], ...]) -> str:
    return ", ".join(
        f"{base}_* {w:g}" if base in PAIRED_CHANNELS else f"{base} {w:g}" for base, w in channels
    )


def catalogue_text() -> str:
    """Format the AU catalogue as a table, for ``run-pipeline --list-aus``.

    Returns
    -------
    text : str
        One header line and one row per AU: number, side (``L/R`` bilateral or one
        side, ``L|R`` one side only, ``-`` none), FACS name, region, channels with
        weights (``name_*`` is the ``_left``/``_right`` pair). A row longer than
        ``CATALOGUE_WIDTH`` goes on in the channel column of the next line.
    """
    lines = [f"{'AU':<2} {'side':<4} {'name':<20} {'region':<6} channels (weight)"]
    for au in ACTION_UNITS.values():
        side = "L|R" if au.needs_side else ("L/R" if au.is_lateral else "-")
        head = f"{au.number:>2} {side:<4} {au.name:<20} {au.region:<6} "
        lines += textwrap.wrap(
            _channel_text(au.channels),
            CATALOGUE_WIDTH,
            initial_indent=head,
            subsequent_indent=" " * len(head),
            break_on_hyphens=False,
        )
    return "\n".join(lines)


CATALOGUE_WIDTH = 120
"""Characters per line of ``catalogue_text``."""

"""FACS catalogue, AU keys, intensity letters, emotion tables and the AU -> channel map."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.motion import facs
from pipeline.motion.facs import AUKey

# The rig's channel names, as fixed with the rig engineer (subject's left = +X = _left).
PAIRED = [
    "zygomatic_major",
    "angular_depressor",
    "frontalis_inner",
    "frontalis_major",
    "frontalis_outer",
    "labii_nasi",
    "inner_labii_nasi",
    "lateral_corrugator",
    "secondary_frontalis",
    "levator_labii",
    "depressor_labii",
    "risorius",
    "buccinator",
    "nasalis",
    "corrugator",
    "depressor_supercilii",
    "orbicularis_oculi_orbital",
    "orbicularis_oculi_palpebral",
    "orbicularis_oculi",
    "eyelid_close",
    "eyelid_raise",
    "eyelid_lower_raise",
    "dilator_naris",
    "brow",
    "mouth_corner",  # seed zones brow_left/right, mouth_corner_left/right
]
MIDLINE = [
    "mentalis",
    "orbicularis_oris",
    "orbicularis_oris_marginal",
    "jaw_open",
    "brow_inner",
    "head_turn_left",
    "head_turn_right",
    "head_up",
    "head_down",
    "head_tilt_left",
    "head_tilt_right",
    "head_forward",
    "head_back",
    "eyes_left",
    "eyes_right",
    "eyes_up",
    "eyes_down",
]
RIG_CHANNELS = [f"{b}_{s}" for b in PAIRED for s in ("left", "right")] + MIDLINE
ZONES = ["brow_left", "brow_right", "brow_inner", "mouth_corner_left", "mouth_corner_right"]

# Anatomical region of each channel (by its name without the side).
CHANNEL_REGION = {
    **dict.fromkeys(
        [
            "frontalis_inner",
            "frontalis_major",
            "frontalis_outer",
            "secondary_frontalis",
            "corrugator",
            "lateral_corrugator",
            "depressor_supercilii",
            "brow",
            "brow_inner",
        ],
        "brow",
    ),
    **dict.fromkeys(
        [
            "orbicularis_oculi",
            "orbicularis_oculi_palpebral",
            "eyelid_close",
            "eyelid_raise",
            "eyelid_lower_raise",
        ],
        "lids",
    ),
    "orbicularis_oculi_orbital": "cheek",
    **dict.fromkeys(["nasalis", "inner_labii_nasi", "dilator_naris"], "nose"),
    **dict.fromkeys(
        [
            "zygomatic_major",
            "angular_depressor",
            "labii_nasi",
            "levator_labii",
            "depressor_labii",
            "risorius",
            "buccinator",
            "mentalis",
            "orbicularis_oris",
            "orbicularis_oris_marginal",
            "mouth_corner",
        ],
        "mouth",
    ),
    "jaw_open": "jaw",
}
# An AU may drive channels of these regions: the jaw AUs (25-27) also part the lips, the
# cheek raiser (6) pushes the lower lid up, and the nose wrinkler (9) also raises the
# upper lip, lowers the inner brows and narrows the eye (FACS 2002, AU 9 appearance).
ALLOWED_REGIONS = {r: {r} for r in facs.REGIONS} | {
    "jaw": {"jaw", "mouth"},
    "cheek": {"cheek", "lids"},
    "nose": {"nose", "mouth", "brow", "lids"},
}


def channel_region(name: str) -> str:
    if name.startswith("head_"):
        return "head"
    if name.startswith("eyes_"):
        return "eyes"
    base = name.removesuffix("_left").removesuffix("_right")
    return CHANNEL_REGION[base]


def swap_side(name: str) -> str:
    if name.endswith("_left"):
        return name.removesuffix("_left") + "_right"
    if name.endswith("_right"):
        return name.removesuffix("_right") + "_left"
    return name


def all_keys() -> list[AUKey]:
    keys = []
    for n, au in facs.ACTION_UNITS.items():
        if not au.needs_side:
            keys.append(AUKey(n))
        if au.is_lateral:
            keys += [AUKey(n, "L"), AUKey(n, "R")]
    return keys


# --------------------------------------------------------------------------- catalogue


def test_catalogue_has_the_requested_aus():
    facial = {
        1,
        2,
        4,
        5,
        6,
        7,
        9,
        10,
        11,
        12,
        13,
        14,
        15,
        16,
        17,
        18,
        20,
        22,
        23,
        24,
        25,
        26,
        27,
        28,
        38,
    }
    lids = {41, 42, 43, 44, 45, 46}
    head = set(range(51, 59))
    gaze = set(range(61, 65))
    assert set(facs.AU_NUMBERS) == facial | lids | head | gaze
    assert len(facs.AU_NUMBERS) >= 40
    assert facs.ACTION_UNITS[12].name == "Lip Corner Puller"
    assert facs.ACTION_UNITS[5].name == "Upper Lid Raiser"
    assert facs.ACTION_UNITS[38].name == "Nostril Dilator"
    assert facs.ACTION_UNITS[38].region == "nose" and facs.ACTION_UNITS[38].is_lateral


def test_channel_names_are_the_fixed_rig_names():
    assert sorted(facs.CHANNEL_NAMES) == sorted(RIG_CHANNELS)
    driven = {name for key in all_keys() for name in facs.au_channels(key)}
    assert driven == set(RIG_CHANNELS), "every rig channel is driven by some AU"


@pytest.mark.parametrize("key", all_keys(), ids=str)
def test_au_drives_only_channels_of_its_region(key):
    allowed = ALLOWED_REGIONS[key.unit.region]
    channels = facs.au_channels(key)
    assert channels
    for name, weight in channels.items():
        assert channel_region(name) in allowed, f"{key} drives {name}"
        assert 0.0 < weight <= 1.0


def test_au_region_examples():
    for key in (AUKey(12), AUKey(12, "L"), AUKey(15), AUKey(26), AUKey(27)):
        assert not any(channel_region(c) == "brow" for c in facs.au_channels(key))
    for key in (AUKey(1), AUKey(2), AUKey(4), AUKey(1, "R")):
        assert not any(channel_region(c) in ("jaw", "mouth") for c in facs.au_channels(key))
    assert facs.au_channels(AUKey(12))["zygomatic_major_left"] == 1.0
    assert facs.au_channels(AUKey(6))["orbicularis_oculi_orbital_right"] == 1.0
    assert facs.au_channels(AUKey(27))["jaw_open"] > facs.au_channels(AUKey(26))["jaw_open"]


@pytest.mark.parametrize("number", facs.LATERAL_AU_NUMBERS)
def test_lateral_keys_are_mirror_images(number):
    left = facs.au_channels(AUKey(number, "L"))
    right = facs.au_channels(AUKey(number, "R"))
    assert {swap_side(name): w for name, w in left.items()} == right
    assert all(not name.endswith("_right") for name in left)
    assert any(name.endswith("_left") for name in left)


@pytest.mark.parametrize(
    "number", [n for n in facs.LATERAL_AU_NUMBERS if not facs.ACTION_UNITS[n].needs_side]
)
def test_left_plus_right_is_bilateral(number):
    both = facs.au_matrix([AUKey(number)], RIG_CHANNELS)
    sides = facs.au_matrix([AUKey(number, "L"), AUKey(number, "R")], RIG_CHANNELS).sum(0)
    np.testing.assert_allclose(both[0], sides, atol=1e-7)


def test_left_side_is_positive_x_channels():
    factors = facs.channel_factors({AUKey(12, "L"): 1.0}, RIG_CHANNELS)
    on = {name for name, f in zip(RIG_CHANNELS, factors, strict=True) if f > 0}
    assert on == {"zygomatic_major_left", "orbicularis_oris_marginal"}


def test_zones_stand_in_only_for_missing_muscles():
    # A zones-only head (the seed's) answers AU 1, 2 and 12 through its zones ...
    factors = facs.channel_factors({"L12": 1.0, "1": 1.0, "2": 1.0}, ZONES)
    on = {name for name, f in zip(ZONES, factors, strict=True) if f > 0}
    assert on == {"mouth_corner_left", "brow_inner", "brow_left", "brow_right"}
    # ... and a head with the muscles leaves its zones still.
    factors = facs.channel_factors({"12": 1.0, "1": 1.0, "2": 1.0}, RIG_CHANNELS)
    assert not any(f > 0 for name, f in zip(RIG_CHANNELS, factors, strict=True) if name in ZONES)


def test_catalogue_text_lists_every_au_and_is_the_docs_table():
    text = facs.catalogue_text()
    lines = text.splitlines()
    rows = [line for line in lines[1:] if line[:2].strip()]  # not a row's continuation
    assert len(rows) == len(facs.AU_NUMBERS)
    for line, number in zip(rows, facs.AU_NUMBERS, strict=True):
        assert line.split()[0] == str(number)
        assert facs.ACTION_UNITS[number].name in line
    assert all(len(line) <= facs.CATALOGUE_WIDTH for line in lines)
    # docs/facs.md's table holds the same rows, one line each (continuations joined).
    printed: list[list[str]] = []
    for line in lines[1:]:
        if line[:2].strip():
            printed.append([line[:2], line[3:7], line[8:28], line[29:35], line[36:]])
        else:
            printed[-1][4] += " " + line.strip()
    printed = [[cell.strip() for cell in row] for row in printed]
    page = (Path(__file__).resolve().parents[2] / "docs" / "facs.md").read_text()
    section = page.split("## The catalogue\n")[1].split("\n#")[0]
    table = [
        [cell.strip().replace("\\|", "|").replace("`", "") for cell in line.split(" | ")]
        for line in (line.strip("| ") for line in section.splitlines() if line.startswith("| "))
    ]
    assert table[0] == ["AU", "side", "name", "region", "channels (weight)"]
    assert table[1:] == printed, "docs/facs.md's catalogue table is stale"


# --------------------------------------------------------------------------- keys


@pytest.mark.parametrize(
    "text, key",
    [
        (12, AUKey(12)),
        ("12", AUKey(12)),
        ("AU12", AUKey(12)),
        ("au12", AUKey(12)),
        (" AU12 ", AUKey(12)),
        ("L12", AUKey(12, "L")),
        ("r12", AUKey(12, "R")),
        ("R46", AUKey(46, "R")),
        ("51", AUKey(51)),
        (AUKey(4, "L"), AUKey(4, "L")),
    ],
)
def test_parse_au_accepted_forms(text, key):
    assert facs.parse_au(text) == key


@pytest.mark.parametrize("key", all_keys(), ids=str)
def test_au_key_str_round_trips(key):
    assert facs.parse_au(str(key)) == key


@pytest.mark.parametrize("bad", [3, "3", "AU99", 0, "X12", "12L", "AU", "", "LAU12x", 12.0, True])
def test_parse_au_rejects_unknown_and_malformed_listing_valid_numbers(bad):
    with pytest.raises(ValueError) as info:
        facs.parse_au(bad)
    assert "1, 2, 4, 5, 6, 7, 9" in str(info.value) and "64" in str(info.value)


@pytest.mark.parametrize("bad", ["L26", "R17", "L51", "R45"])
def test_side_on_non_lateral_au_names_the_lateral_ones(bad):
    with pytest.raises(ValueError, match="takes no L/R side") as info:
        facs.parse_au(bad)
    assert "12" in str(info.value) and "46" in str(info.value)


def test_wink_needs_a_side():
    with pytest.raises(ValueError, match="L46 or R46"):
        facs.parse_au("46")
    with pytest.raises(ValueError):
        AUKey(12, "X")


# --------------------------------------------------------------------------- intensities


@pytest.mark.parametrize(
    "letter, value", [("A", 0.1), ("B", 0.25), ("C", 0.5), ("D", 0.75), ("E", 1.0), ("c", 0.5)]
)
def test_intensity_letters(letter, value):
    assert facs.intensity(letter) == value


@pytest.mark.parametrize("value", [0, 0.0, 0.3, 1, 1.0, np.float32(0.5)])
def test_intensity_numbers_pass_through(value):
    assert facs.intensity(value) == pytest.approx(float(value))


@pytest.mark.parametrize("bad", ["F", "", "0.5", "AB", 1.5, -0.1, math.nan, math.inf, True, None])
def test_intensity_rejects_anything_else_naming_the_letters(bad):
    with pytest.raises(ValueError, match="A 0.1, B 0.25, C 0.5, D 0.75, E 1"):
        facs.intensity(bad)


# --------------------------------------------------------------------------- channels


def test_channel_factors_clip_and_drop_unknown_channels():
    names = ["jaw_open", "not_a_channel", "zygomatic_major_right", "mouth_corner_left"]
    factors = facs.channel_factors({AUKey(26): 1.0, AUKey(27): 1.0, AUKey(12, "R"): 0.4}, names)
    assert factors.dtype == np.float32 and factors.shape == (4,)
    np.testing.assert_allclose(factors, [1.0, 0.0, 0.4, 0.0], atol=1e-7)
    assert facs.channel_factors({}, names).tolist() == [0.0] * 4
    with pytest.raises(ValueError):
        facs.channel_factors({AUKey(12): 1.5}, names)


def test_zones_only_rig_responds_to_au_1_2_12():
    f = dict(
        zip(
            ZONES,
            facs.channel_factors({AUKey(1): 1.0, AUKey(2): 1.0, AUKey(12): 1.0}, ZONES),
            strict=True,
        )
    )
    assert all(v > 0 for v in f.values())
    smile = facs.channel_factors(facs.emotion_aus("happiness"), ZONES)
    assert smile[ZONES.index("mouth_corner_left")] > 0
    assert smile[ZONES.index("mouth_corner_right")] > 0


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(0, 1), min_size=3, max_size=3), st.sampled_from(facs.EMOTIONS))
def test_matrix_product_equals_channel_factors(values, emotion):
    keys = list(facs.emotion_aus(emotion, "emfacs"))[:3]
    values = values[: len(keys)]
    matrix = facs.au_matrix(keys, RIG_CHANNELS)
    assert matrix.dtype == np.float32 and matrix.shape == (len(keys), len(RIG_CHANNELS))
    expected = np.clip(np.array(values, np.float32) @ matrix, 0, 1)
    got = facs.channel_factors(dict(zip(keys, values, strict=True)), RIG_CHANNELS)
    np.testing.assert_allclose(got, expected, atol=1e-6)


# --------------------------------------------------------------------------- emotions

# The seed's table 1.2 (disgust: its section 1.2.1) and the EMFACS prototypes.
THESIS = {
    "surprise": {1, 2, 5, 15, 16, 20, 26},
    "fear": {1, 2, 4, 5, 15, 20, 26},
    "anger": {2, 4, 7, 9, 10, 20, 26},
    "happiness": {1, 6, 12, 14},
    "sadness": {1, 4, 15, 23},
}
EMFACS = {
    "happiness": {6, 12},
    "sadness": {1, 4, 15},
    "surprise": {1, 2, 5, 26},
    "fear": {1, 2, 4, 5, 7, 20, 25, 26},
    "anger": {4, 5, 7, 17, 24},  # one of EMFACS's anger prototypes (4+5+7+17+24)
    "disgust": {9, 15, 16},
}


@pytest.mark.parametrize("emotion", sorted(THESIS))
def test_thesis_preset_is_table_1_2(emotion):
    aus = facs.emotion_aus(emotion)
    assert set(aus) == {AUKey(n) for n in THESIS[emotion]}
    assert all(0 < v <= 1 for v in aus.values())


def test_thesis_disgust_follows_the_prose():
    aus = facs.emotion_aus("disgust", "thesis")
    numbers = {k.number for k in aus}
    assert {4, 9, 10, 17} <= numbers and numbers - {4, 9, 10, 17} in ({44}, {7})
    assert aus[AUKey(10, "R")] > aus[AUKey(10, "L")] > 0
    assert AUKey(10) not in aus


@pytest.mark.parametrize("emotion", sorted(EMFACS))
def test_emfacs_preset_is_the_prototype(emotion):
    aus = facs.emotion_aus(emotion, "emfacs")
    assert set(aus) == {AUKey(n) for n in EMFACS[emotion]}


def test_emfacs_surprise_has_5b_and_contempt_is_one_sided():
    assert facs.emotion_aus("surprise", "emfacs")[AUKey(5)] == facs.INTENSITY_LETTERS["B"]
    contempt = facs.emotion_aus("contempt", "emfacs")
    assert set(contempt) == {AUKey(12, "R"), AUKey(14, "R")}
    # The thesis adds its contempt's eyes (lids partly closed, looking down) to the smirk.
    thesis = facs.emotion_aus("contempt", "thesis")
    assert set(thesis) == set(contempt) | {AUKey(41), AUKey(64)}
    assert all(thesis[key] == contempt[key] for key in contempt)


def test_presets_show_the_cues_that_make_them_read():
    def f(emotion, mapping):
        values = facs.channel_factors(facs.emotion_aus(emotion, mapping), RIG_CHANNELS)
        return dict(zip(RIG_CHANNELS, values.tolist(), strict=True))

    for mapping in facs.MAPPINGS:
        fear = f("fear", mapping)
        assert fear["frontalis_inner_left"] >= fear["frontalis_outer_left"]
        assert fear["corrugator_left"] > 0 and fear["eyelid_raise_left"] >= 0.75
        anger = f("anger", mapping)
        assert anger["corrugator_right"] == 1.0
        # An open jaw under the lowered brows reads as surprise unless the upper lip
        # curls over the teeth (the seed's shouting anger).
        assert anger["jaw_open"] <= 0.1 or anger["levator_labii_right"] >= 0.5
        mouth = [v for k, v in anger.items() if channel_region(k) == "mouth"]
        assert max(mouth) >= 0.5, "anger needs the mouth as well as the brows"
        happy = f("happiness", mapping)
        assert happy["zygomatic_major_left"] == 1.0 and happy["orbicularis_oculi_orbital_left"] > 0
        surprise = f("surprise", mapping)
        assert surprise["frontalis_inner_left"] == surprise["frontalis_outer_left"] == 1.0
        assert surprise["jaw_open"] > 0.2


def test_emotion_aus_scales_and_names_accepted_values():
    full = facs.emotion_aus("happiness", "emfacs")
    half = facs.emotion_aus("Happiness", "emfacs", intensity="C")
    assert {k: v * 0.5 for k, v in full.items()} == half
    with pytest.raises(ValueError, match="anger, contempt, disgust, fear, happiness"):
        facs.emotion_aus("joy")
    with pytest.raises(ValueError, match="thesis, emfacs"):
        facs.emotion_aus("anger", "facsgen")
    with pytest.raises(ValueError):
        facs.emotion_aus("anger", intensity=2.0)
    assert set(facs.EMOTIONS) == set(facs.PRESETS["thesis"]) == set(facs.PRESETS["emfacs"])


def test_blend_is_linear_over_the_union():
    a = facs.emotion_aus("happiness", "emfacs")
    b = facs.emotion_aus("surprise", "emfacs")
    assert facs.blend(a, b, 0.0) == {**a, **dict.fromkeys(b.keys() - a.keys(), 0.0)}
    assert facs.blend(a, b, 1.0) == {**dict.fromkeys(a.keys() - b.keys(), 0.0), **b}
    mid = facs.blend(a, b, 0.5)
    assert mid[AUKey(12)] == pytest.approx(0.5 * a[AUKey(12)])
    assert mid[AUKey(26)] == pytest.approx(0.5 * b[AUKey(26)])
    with pytest.raises(ValueError):
        facs.blend(a, b, 1.5)

"""The ``mechanisms:`` section of a job config: muscles, jaw and eyelids.

Parsed with the same checker as the rest of the config (positions in every
message); no numpy here either. Each mechanism contributes contraction channels
(``channel_names``) that poses and keyframes may set, next to the zones.

The default set (``defaults: true``)::

    mechanisms:
      defaults: true                 # DEFAULT_CHANNELS: 43 muscles, jaw, eyelids
      smooth: true                   # C1 falloffs at every muscle boundary (default)
      muscles:
        zygomatic_major_left: {pull: 0.015}          # override one parameter of a default
        risorius_right: false                         # drop a default muscle
        my_levator:                                   # a new muscle
          type: linear
          attachment: {at: ibug:41, offset: [0, -0.012, 0], depth: 0.004}
          insertion: ibug:50
          angle: 30                  # zone half-angle beta, degrees
          start: 0.7                 # arc S, fraction of |AI| from A
          end: 1.15                  # arc E, fraction of |AI| from A
          pull: 0.004                # metres the insertion moves at Cf = 1
          exclude: [lip_lower]       # vertex groups it never moves
        lips:
          type: sphincter
          centre: {at: [ibug:62, ibug:66]}
          semi_axes: [0.035, 0.022]  # metres, ellipse in the x-up plane
          squeeze: [0.25, 0.2]       # fraction of the offset from the centre at Cf = 1
          pucker: 0.004              # metres forward at the centre at Cf = 1
      jaw: {max_angle: 22}           # degrees at jaw_open = 1; hinge/axis from asset.json
      eyelids: {closure: 1.0, raise_angle: 22}

Point references (resolved against the asset at rig build, ``pipeline.face.rig``):
``[x, y, z]`` head-space metres; ``ibug:N`` iBUG-68 landmark N (0-based; the
subject's left side is 8-16, 22-26, 42-47, 52-56 ...); ``landmark:NAME`` a named
landmark; ``group:NAME`` the centroid of a vertex group; ``eye_left`` /
``eye_right`` the eyeball centres of ``asset.json``. A mapping
``{at: REF or [REF, ...], offset: [dx, dy, dz], depth: d}`` averages the
references, adds ``offset`` (metres) and then moves ``d`` metres into the head
(-z), which is where a bone attachment lies under the skin.

A default pair is written once for the subject's left (``_left``, x > 0) and
mirrored for the right: ``ibug`` indices through the iBUG mirror table, ``_left``
group names to ``_right``, x of coordinates and offsets negated.
"""

from __future__ import annotations

import copy
from collections.abc import Collection
from dataclasses import dataclass
from typing import Any

from pipeline.config.messages import hint
from pipeline.config.messages import kind as kind_of
from pipeline.errors import excerpt
from pipeline.motion.channels import (
    EYELID_CHANNELS,
    GAZE_CHANNELS,
    HEAD_CHANNELS,
    JAW_CHANNEL,
    PAIRED_MUSCLES,
)

MUSCLE_TYPES = ("linear", "sphincter")
N_IBUG = 68


IBUG_MIRROR = (
    tuple(range(16, -1, -1))  # jaw line 0..16
    + (26, 25, 24, 23, 22, 21, 20, 19, 18, 17)  # brows 17..26
    + (27, 28, 29, 30)  # nose bridge
    + (35, 34, 33, 32, 31)  # nostrils 31..35
    + (45, 44, 43, 42, 47, 46, 39, 38, 37, 36, 41, 40)  # eyes 36..47
    + (54, 53, 52, 51, 50, 49, 48, 59, 58, 57, 56, 55)  # outer lips 48..59
    + (64, 63, 62, 61, 60, 67, 66, 65)  # inner lips 60..67
)
"""iBUG-68 index of each landmark's mirror image across the mid-sagittal plane."""


# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True)
class PointRef:
    """A point of the head named through the asset (see the module docstring).

    ``refs`` are averaged: each a reference string or an ``(x, y, z)`` in metres;
    then ``offset`` (metres) is added and the point moved ``depth`` metres along -z.
    """

    refs: tuple[str | tuple[float, float, float], ...]
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    depth: float = 0.0


SMOOTHING_SIGMA = 0.004
"""Metres: the Gaussian a smooth linear basis is spread over (``muscles.smooth_fields``).
Waters' angular falloff shears the skin hardest near the cone's apex, where a kink would
show. 4 mm on the 2.2 mm mesh (2.5 until the slivers were flipped) lowered the largest
dihedral change of AU 4 from 56 to 30 deg, AU 9 from 36 to 26, AU 16 from 46 to 34 and
the anger apex from 56 to 41. The muscles that meet at the mouth corner use
:data:`CORNER_SMOOTHING_SIGMA`, three with a thin feature near the insertion
:data:`FINE_SMOOTHING_SIGMA`, two that still creased flat skin
:data:`BROAD_SMOOTHING_SIGMA`, two more :data:`WIDE_SMOOTHING_SIGMA` and the orbital
orbicularis oculi :data:`ORBITAL_SMOOTHING_SIGMA`."""
FINE_SMOOTHING_SIGMA = 0.0025
"""Metres: the Gaussian of the muscles whose fields cross a thin feature close to their
insertion (mentalis under the lower lip, levator labii at the upper lip's red,
frontalis inner at the brow's head): at 4 mm AU 17's largest dihedral change rose from 28
to 54 deg, AU 10's from 27 to 32 and AU 1's from 22 to 26."""
CORNER_SMOOTHING_SIGMA = 0.006
"""Metres: the mouth-corner muscles' Gaussian. Their fields pull the commissure 7-12 mm
while the lips' inner walls there lie 1-2 mm apart; at 2.5 mm the walls folded over
(23 flipped faces at AU 12), at 6 mm none do."""
BROAD_SMOOTHING_SIGMA = 0.006
"""Metres: the Gaussian of the muscles whose 4 mm fields still creased flat skin, by the
fold angle of ``tests/deform/test_deform_smoothness.py`` (the dihedral change their local
affine part does not explain): the corrugator between the brows (AU 4: 28 deg at 4 mm,
20 at 6) and the nasalis on the nose's side (AU 9: 23 -> under 20). The insertion gain
keeps each one's pull."""
WIDE_SMOOTHING_SIGMA = 0.008
"""Metres: the Gaussian of two muscles that still creased the skin at 6 mm.
The buccinator: its dimple beside the mouth corner creased one row of edges (AU 14: fold
angle 30 deg; the contempt apex 27); at 8 mm it is a rounded hollow (9 deg; contempt
11) and the corner moves as far. The depressor labii: at 4 mm it creased the lower lip
(AU 16: 23 deg), at 6 mm the lip's lower border under the open smile (the happiness
apex, 22.8 deg: AU 12 stretches the lip sideways while it pulls it down; 20.9 at 8 mm)."""
ORBITAL_SMOOTHING_SIGMA = 0.016
"""Metres: the orbital orbicularis oculi's Gaussian. Its lift of the cheek meets the rising
lower lid's under the eye (AU 6), and the two creased the skin there: beside the nose
where the lid's rise fades toward the medial corner, and below the lid where it fades
with elevation. AU 6's fold angle: 34 deg at 4 mm (the rig of 2026-11), 26.0 at 8,
23.5 at 12, 21.7 at 16; MediaPipe's eye-aperture change 43.8 % at 8 mm, 41.4 at 12 and
41.0 at 16 (the benchmark's target is 40). Over 16 mm the cheek rises as one rounded
mass, without the ridge that ran down from the inner corner at 8 mm. Its 48 mm reach
would pair 28 million vertices (7 million at 8 mm), so ``smooth_fields`` pools them
(``muscles.POOLED_SIGMA_MIN``): the rig build takes 6.1 s, not 12.3 (4.8 at 8 mm), and
MediaPipe's aperture change reads 40.0 %. These figures are for AU 6 with the whole
orbicularis ring at 0.4; with ``eyelid_close`` at 0.15 instead (``facs``), 19.1 deg and
51.8 %, and 54.7 % on the skin without fold-overs (``mesh.unfold_faces``)."""

FOREHEAD_SLIDE_SIGMA = 0.012
"""Metres: frontalis inner and outer slide along the forehead's normals averaged over
this Gaussian, not each vertex's own. The brows are a raised relief on the brow ridge,
whose normals turn 30 deg from one 2 mm edge to the next; sliding 9 mm (AU 1 + 2) along
them sent the relief's upper face back and its lower face forward, and folded it (40 deg
at the surprise apex, 20 now; the sadness apex 21 -> 10). Frontalis major and the
secondary frontalis keep their own normals: averaged too, they folded the temple (the
surprise apex 24 deg, AU 2 21)."""


@dataclass(frozen=True)
class MuscleConfig:
    """One muscle. Linear (Waters, seed eqs. 1.8-1.11) or sphincter (elliptic squeeze).

    Linear: ``attachment`` A (bone, fixed) and ``insertion`` I (skin); ``angle`` the
    zone half-angle beta (degrees); ``start``/``end`` the arcs S and E as fractions
    of |AI|; ``pull`` metres the insertion moves toward A at Cf = 1.
    Sphincter: ``centre``; ``semi_axes`` (x, up) metres; ``squeeze`` (x, up) fraction
    of the offset from the centre removed at the centre's weight 1; ``pucker``
    metres forward (+z) at the centre.
    Linear only: ``slide`` (the skin slides along its surface: the basis loses its
    component along the rest normal), ``slide_smoothing`` (metres, the sigma of the
    Gaussian the rest normals are averaged over for the slide; 0: each vertex's own),
    ``bulge`` (metres the skin at the insertion moves
    outward along its normal at Cf = 1, fading with the falloff: gathered tissue).
    Linear and ``smooth`` only: ``smoothing`` (metres, the sigma of the Gaussian that
    spreads the basis; the smoothed basis is rescaled so the insertion still moves as
    much as the raw one).
    Both: ``smooth`` (C1 falloffs and a diffusion of the basis over the skin),
    ``group`` (only these vertices), ``exclude`` (never these groups), ``depth``
    (metres behind the muscle's front that still move).
    """

    name: str
    type: str
    attachment: PointRef | None = None
    insertion: PointRef | None = None
    angle: float = 30.0
    start: float = 0.6
    end: float = 1.3
    pull: float = 0.006
    slide: bool = True
    slide_smoothing: float = 0.0
    bulge: float = 0.0
    centre: PointRef | None = None
    semi_axes: tuple[float, float] = (0.03, 0.02)
    squeeze: tuple[float, float] = (0.2, 0.2)
    pucker: float = 0.0
    smooth: bool = True
    smoothing: float = SMOOTHING_SIGMA
    group: str | None = None
    exclude: tuple[str, ...] = ()
    depth: float = 0.03
    where: str = ""


@dataclass(frozen=True)
class JawConfig:
    """Jaw rotation: ``max_angle`` degrees at ``jaw_open`` = 1 about the hinge.

    ``hinge`` (a point) and ``axis`` override ``asset.json``; the axis is normalised
    and points so that a positive angle opens the mouth (the chin goes down).
    """

    max_angle: float = 22.0
    hinge: PointRef | None = None
    axis: tuple[float, float, float] | None = None
    where: str = ""


@dataclass(frozen=True)
class EyelidsConfig:
    """Eyelid closure and raise about each eyeball centre's x axis.

    ``closure`` scales the rotation that makes the margins meet (1 = just closed);
    ``meet`` is where they meet, as a fraction of the fissure from the lower lid
    (the upper lid does most of the travel); ``raise_angle`` degrees the upper lid
    opens at ``eyelid_raise_*`` = 1 (AU5); ``lower_raise_angle`` degrees the lower lid
    rises at ``eyelid_lower_raise_*`` = 1 (AU 7 straightens and raises it, and AU 6's
    cheek pushes it); ``gap`` metres kept between lid skin and
    eyeball; ``upper_angle``/``lower_angle`` (degrees) override the rotations that
    the asset's lid landmarks give.
    """

    closure: float = 1.0
    meet: float = 0.3
    # FACS E: AU 5 bares the sclera above the iris, AU 7 leaves a slit. With the lid
    # resting 1.6 mm over the iris, MediaPipe read 28-35 % aperture change at 9-19
    # degrees and no more beyond (23: 37 %, 27: 32 %: the lashes roll into the lid
    # fold). Resting 1.9 mm over it (``HeadParams.fissure_up``), 22 degrees read
    # 43 % (MediaPipe) and 42 % (dlib), median over yaws -30..+30, with the lid groups'
    # weights. The rising lid fields (``pipeline.face.rig.lid_fields``) spare more of the
    # corners: 22 degrees read 37 %, 25 read 40.5 % (MediaPipe) and 44 % (dlib).
    raise_angle: float = 25.0
    lower_raise_angle: float = 20.0
    gap: float = 0.0004
    upper_angle: float | None = None
    lower_angle: float | None = None
    where: str = ""


@dataclass(frozen=True)
class MechanismsConfig:
    """Validated ``mechanisms:`` section (empty: zones only)."""

    muscles: tuple[MuscleConfig, ...] = ()
    jaw: JawConfig | None = None
    eyelids: EyelidsConfig | None = None
    defaults: bool = False


# --------------------------------------------------------------------------- default set


def _ref(at: Any, offset: tuple[float, float, float] = (0.0, 0.0, 0.0), depth: float = 0.0) -> dict:
    return {"at": at, "offset": list(offset), "depth": depth}


def _linear(attachment: dict, insertion: Any, **params: Any) -> dict:
    return {"type": "linear", "attachment": attachment, "insertion": insertion, **params}


# Written for the subject's left; offsets are metres, chosen on the project head
# (HEAD_HEIGHT 0.23 m) so that each muscle's insertion moves a visible few mm.
_LEFT_MUSCLES: dict[str, dict] = {
    "zygomatic_major": _linear(
        _ref("ibug:45", (0.012, -0.014, 0.0), depth=0.012),
        "ibug:54",
        angle=22,
        start=0.95,
        end=1.25,
        pull=0.017,
        exclude=["nose"],
        smoothing=CORNER_SMOOTHING_SIGMA,
    ),
    "angular_depressor": _linear(
        _ref("ibug:54", (0.01, -0.034, 0.0), depth=0.008),
        "ibug:54",
        angle=30,
        start=0.95,
        end=1.5,  # 1.37 ended its falloff in a crease below the corner (AU 15: 22.5 deg)
        pull=0.012,
        smoothing=CORNER_SMOOTHING_SIGMA,
    ),
    # Inserted 4 mm below the brow's upper edge (ibug 22), so the whole thickness of the
    # brow's head rises: inserted above it, the hair's lower edge stayed and the brow
    # peaked in its middle instead of slanting up to the inner end. Pull 7 mm (was
    # 10): dlib and MediaPipe lost a brow raised 10 mm and placed it on the lid's shadow.
    "frontalis_inner": _linear(
        _ref("ibug:22", (0.0, 0.06, 0.0), depth=0.012),
        _ref("ibug:22", (0.0, -0.004, 0.0)),
        angle=24,
        start=0.95,
        end=1.4,
        pull=0.007,
        smoothing=FINE_SMOOTHING_SIGMA,
        slide_smoothing=FOREHEAD_SLIDE_SIGMA,
    ),
    "frontalis_major": _linear(
        _ref("ibug:24", (0.0, 0.06, 0.0), depth=0.012),
        _ref("ibug:24", (0.0, 0.004, 0.0)),
        angle=14,
        start=0.95,
        end=1.4,
        pull=0.011,
    ),
    "frontalis_outer": _linear(
        _ref("ibug:26", (-0.008, 0.055, 0.0), depth=0.012),
        _ref("ibug:26", (0.0, 0.004, 0.0)),
        angle=14,
        start=0.95,
        end=1.4,
        pull=0.012,
        slide_smoothing=FOREHEAD_SLIDE_SIGMA,
    ),
    "secondary_frontalis": _linear(
        _ref(["ibug:23", "ibug:24"], (0.0, 0.06, 0.0), depth=0.012),
        _ref(["ibug:23", "ibug:24"], (0.0, 0.004, 0.0)),
        angle=20,
        start=0.95,
        end=1.4,
        pull=0.005,
    ),
    "labii_nasi": _linear(
        _ref(["ibug:42", "ibug:47"], (0.004, -0.012, 0.0), depth=0.006),
        _ref("ibug:52", (0.002, 0.003, 0.0)),
        angle=22,
        start=0.95,
        end=1.26,
        pull=0.004,
        exclude=["lip_lower", "chin", "jaw"],
    ),
    "inner_labii_nasi": _linear(
        _ref("ibug:42", (-0.005, -0.006, 0.0), depth=0.006),
        "ibug:35",
        angle=20,
        start=0.95,
        end=1.37,
        pull=0.005,
        slide=False,
        exclude=["lip_lower", "chin", "jaw"],
    ),
    "lateral_corrugator": _linear(
        _ref("ibug:22", (-0.004, -0.014, 0.0), depth=0.006),
        "ibug:24",
        angle=24,
        start=0.95,
        end=1.48,
        pull=0.007,
    ),
    "levator_labii": _linear(
        _ref(["ibug:46", "ibug:47"], (0.0, -0.012, 0.012), depth=0.006),
        # Mid-height of the upper lip's red, so its border and its edge rise together.
        _ref(["ibug:52", "ibug:63"]),
        angle=26,
        start=1.15,
        end=1.6,
        pull=0.0045,
        slide=False,
        # "jaw" too: its falloff reaches 24 mm past the upper lip, and the mentolabial
        # sulcus lies between the lower lip's group and the chin's (AU 10 raised it 3.2 mm).
        exclude=["lip_lower", "chin", "jaw"],
        smoothing=FINE_SMOOTHING_SIGMA,
    ),
    "depressor_labii": _linear(
        _ref("ibug:56", (0.006, -0.03, 0.012), depth=0.008),
        "ibug:56",
        angle=26,
        start=0.95,
        end=1.3,
        pull=0.009,
        slide=False,
        exclude=["lip_upper"],
        smoothing=WIDE_SMOOTHING_SIGMA,
    ),
    "risorius": _linear(
        _ref("ibug:54", (0.045, 0.002, -0.03), depth=0.004),
        "ibug:54",
        angle=18,
        start=0.95,
        end=1.3,
        pull=0.016,
        smoothing=CORNER_SMOOTHING_SIGMA,
    ),
    "buccinator": _linear(
        _ref("ibug:54", (0.02, 0.0, -0.02), depth=0.008),
        "ibug:54",
        angle=28,
        start=0.95,
        end=1.3,
        pull=0.010,
        bulge=-0.0015,
        smoothing=WIDE_SMOOTHING_SIGMA,
    ),
    "nasalis": _linear(
        _ref(["ibug:28", "ibug:42"], (0.0, 0.0, 0.006), depth=0.004),
        "ibug:35",
        angle=24,
        start=0.95,
        end=1.37,
        pull=0.005,
        slide=False,
        bulge=0.001,
        exclude=["lip_upper", "lip_lower"],
        smoothing=BROAD_SMOOTHING_SIGMA,
    ),
    "corrugator": _linear(
        _ref(["ibug:21", "ibug:22"], (0.0, -0.010, 0.0), depth=0.008),
        _ref("ibug:23", (0.0, 0.003, 0.0)),
        angle=30,
        start=0.95,
        end=1.48,
        pull=0.007,
        bulge=0.0015,
        smoothing=BROAD_SMOOTHING_SIGMA,
    ),
    "depressor_supercilii": _linear(
        _ref(["ibug:27", "ibug:42"], (0.0, -0.002, 0.0), depth=0.006),
        _ref("ibug:22", (0.0, 0.004, 0.0)),
        angle=35,
        start=0.95,
        end=1.44,
        pull=0.009,
    ),
    "orbicularis_oculi_orbital": _linear(
        _ref(["ibug:46", "ibug:47"], (0.0, 0.0, 0.0), depth=0.006),
        _ref(["ibug:46", "ibug:47"], (0.006, -0.02, 0.0)),
        angle=40,
        start=0.95,
        end=1.58,
        pull=0.010,
        bulge=0.0035,
        smoothing=ORBITAL_SMOOTHING_SIGMA,
    ),
    # Nasalis pars alaris: from the maxilla beside the ala to the alar wing, which it
    # pulls out and back (the nostril flares, AU 38).
    "dilator_naris": _linear(
        _ref("ibug:35", (0.010, 0.002, -0.003), depth=0.003),
        _ref("ibug:35", (0.0, 0.002, 0.0)),
        angle=50,
        start=0.95,
        end=1.6,
        pull=0.002,
        exclude=["lip_upper", "lip_lower"],
    ),
    "orbicularis_oculi_palpebral": {
        "type": "sphincter",
        "centre": _ref("eye_left"),
        "semi_axes": [0.02, 0.014],
        "squeeze": [0.08, 0.4],
        "pucker": 0.0,
        "depth": 0.02,
    },
}

_SINGLE_MUSCLES: dict[str, dict] = {
    "mentalis": _linear(
        _ref("ibug:33", (0.0, 0.0, 0.0), depth=0.012),
        # The insertion sits on the chin's front surface (ibug 8 is its underside), so
        # the chin skin lies inside the cone rather than on its edge.
        _ref("ibug:8", (0.0, 0.014, 0.012)),
        angle=45,
        start=1.0,
        end=1.6,
        pull=0.012,
        slide=False,
        bulge=0.002,
        exclude=["lip_upper"],
        # 40 mm: the 30 mm default cut the field off under the chin, where the skin turns
        # back, and creased it there (AU 17: fold angle 29 deg; 21 now).
        depth=0.04,
        smoothing=FINE_SMOOTHING_SIGMA,
    ),
    # 50 mm wide: the raised-cosine weight at the mouth corners (25 mm out) is then 0.58,
    # not 0.22 as with 36 mm, so AU 18 narrows the mouth (3-4 % IOD, was 0.7-1.2).
    "orbicularis_oris": {
        "type": "sphincter",
        "centre": _ref(["ibug:62", "ibug:66"]),
        "semi_axes": [0.05, 0.026],
        "squeeze": [0.35, 0.28],
        "pucker": 0.007,
        "depth": 0.03,
    },
    # Pars marginalis: the red of the lips thins and the lips press together, with no
    # pucker; a flat ellipse that holds the vermilion only.
    "orbicularis_oris_marginal": {
        "type": "sphincter",
        "centre": _ref(["ibug:62", "ibug:66"]),
        "semi_axes": [0.034, 0.018],
        "squeeze": [0.08, 0.7],
        "pucker": -0.0015,
        "depth": 0.03,
    },
}

_LEFT_SPHINCTERS: dict[str, dict] = {
    "orbicularis_oculi": {
        "type": "sphincter",
        "centre": _ref("eye_left"),
        "semi_axes": [0.03, 0.024],
        "squeeze": [0.15, 0.3],
        "pucker": 0.0,
        "depth": 0.025,
    },
}


def _mirror_value(value: Any, key: str = "") -> Any:
    """The right-side twin of a left-side spec: references, names and x mirrored."""
    if isinstance(value, dict):
        return {k: _mirror_value(v, k) for k, v in value.items()}
    if isinstance(value, list):
        is_xyz = len(value) == 3 and all(isinstance(v, int | float) for v in value)
        if key == "offset" or (key == "at" and is_xyz):
            return [-value[0], *value[1:]]
        return [_mirror_value(v, key) for v in value]
    if isinstance(value, str):
        if value.startswith("ibug:"):
            return f"ibug:{IBUG_MIRROR[int(value[5:])]}"
        if value.endswith("_left"):
            return value[: -len("_left")] + "_right"
        if value.endswith("_right"):
            return value[: -len("_right")] + "_left"
    return value


def default_muscle_specs() -> dict[str, dict]:
    """Name -> YAML-like spec of every default muscle, in ``DEFAULT_CHANNELS`` order."""
    specs: dict[str, dict] = {}
    for base in PAIRED_MUSCLES:
        left = _LEFT_MUSCLES[base]
        specs[f"{base}_left"] = copy.deepcopy(left)
        specs[f"{base}_right"] = _mirror_value(copy.deepcopy(left))
    specs.update(copy.deepcopy(_SINGLE_MUSCLES))
    for base, left in _LEFT_SPHINCTERS.items():
        specs[f"{base}_left"] = copy.deepcopy(left)
        specs[f"{base}_right"] = _mirror_value(copy.deepcopy(left))
    return specs


# --------------------------------------------------------------------------- parsing

MECHANISM_KEYS = ("defaults", "preset", "smooth", "muscles", "jaw", "eyelids")
LINEAR_KEYS = (
    "type",
    "attachment",
    "insertion",
    "angle",
    "start",
    "end",
    "pull",
    "slide",
    "slide_smoothing",
    "bulge",
    "smooth",
    "smoothing",
    "group",
    "exclude",
    "depth",
)
SPHINCTER_KEYS = (
    "type",
    "centre",
    "semi_axes",
    "squeeze",
    "pucker",
    "smooth",
    "group",
    "exclude",
    "depth",
)
PRESETS = ("default", "none")


def parse(
    ck: Any, value: Any, path: tuple, landmarks: Collection[str] | None = None
) -> MechanismsConfig:
    """Validate the section at ``path`` with checker ``ck`` (a ``checker.Checker``).

    Every problem is reported through ``ck.fail`` with its position; the returned
    config leaves out the parts that failed. ``landmarks`` are the asset's named
    landmarks that ``landmark:NAME`` may name (None: not known, checked at rig build).
    """
    spec = ck.mapping(value, path, MECHANISM_KEYS)
    defaults = False
    if "defaults" in spec:
        if not isinstance(spec["defaults"], bool):
            ck.fail(path + ("defaults",), "expected true (the default set) or false")
        else:
            defaults = spec["defaults"]
    if "preset" in spec:
        preset = ck.choice(spec["preset"], path + ("preset",), PRESETS)
        if "defaults" in spec and preset is not None and (preset == "default") != defaults:
            ck.fail(path + ("preset",), "contradicts 'defaults'")
        defaults = defaults or preset == "default"
    smooth = True
    if "smooth" in spec:
        if not isinstance(spec["smooth"], bool):
            ck.fail(path + ("smooth",), "expected true or false")
        else:
            smooth = spec["smooth"]

    muscles = _muscles(ck, spec.get("muscles"), path + ("muscles",), defaults, smooth, landmarks)
    jaw = JawConfig(where=ck.where(path)) if defaults else None
    if "jaw" in spec:
        jaw = _jaw(ck, spec["jaw"], path + ("jaw",), landmarks)
    eyelids = EyelidsConfig(where=ck.where(path)) if defaults else None
    if "eyelids" in spec:
        eyelids = _eyelids(ck, spec["eyelids"], path + ("eyelids",))
    return MechanismsConfig(muscles=muscles, jaw=jaw, eyelids=eyelids, defaults=defaults)


def _muscles(
    ck: Any,
    value: Any,
    path: tuple,
    defaults: bool,
    smooth: bool,
    landmarks: Collection[str] | None,
) -> tuple[MuscleConfig, ...]:
    specs: dict[str, Any] = default_muscle_specs() if defaults else {}
    given = ck.mapping(value, path) if value is not None else {}
    origin: dict[str, tuple] = {name: path for name in specs}
    for name, spec in given.items():
        if ck.name(name, path + (name,)) is None:
            continue
        if name == JAW_CHANNEL or name in EYELID_CHANNELS:
            ck.fail(path + (name,), f"'{name}' is a jaw/eyelid channel, not a muscle")
            continue
        if spec is False:
            if name not in specs:
                ck.fail(path + (name,), f"'{name}' is not a default muscle, nothing to drop")
            specs.pop(name, None)
            continue
        if not isinstance(spec, dict):
            ck.fail(path + (name,), "expected a mapping of muscle parameters (or false to drop it)")
            continue
        merged = dict(specs.get(name, {}))
        if "type" in spec and spec.get("type") != merged.get("type"):
            merged = {}  # a new type replaces the default rather than mixing parameters
        merged.update(spec)
        specs[name] = merged
        origin[name] = path + (name,)
    out = []
    for name, spec in specs.items():
        muscle = _muscle(ck, name, spec, origin[name], smooth, landmarks)
        if muscle is not None:
            out.append(muscle)
    return tuple(out)


def _muscle(
    ck: Any, name: str, spec: dict, path: tuple, smooth: bool, landmarks: Collection[str] | None
) -> MuscleConfig | None:
    kind = ck.choice(spec.get("type"), path + ("type",), MUSCLE_TYPES)
    if kind is None:
        return None
    ck.mapping(spec, path, LINEAR_KEYS if kind == "linear" else SPHINCTER_KEYS)
    n_problems = len(ck.problems)
    common = _common(ck, spec, path, smooth)
    if kind == "linear":
        params = _linear(ck, MuscleConfig(name, kind), spec, path, landmarks)
    else:
        params = _sphincter(ck, MuscleConfig(name, kind), spec, path, landmarks)
    if len(ck.problems) > n_problems or any(v is None for v in params.values()):
        return None
    return MuscleConfig(name, kind, where=ck.where(path), **params, **common)


def _common(ck: Any, spec: dict, path: tuple, smooth: bool) -> dict[str, Any]:
    """The parameters both kinds of muscle take: smooth, group, exclude, depth."""
    common: dict[str, Any] = {"smooth": smooth}
    if "smooth" in spec:
        if isinstance(spec["smooth"], bool):
            common["smooth"] = spec["smooth"]
        else:
            ck.fail(path + ("smooth",), "expected true or false")
    if "group" in spec:
        common["group"] = ck.name(spec["group"], path + ("group",))
    if "exclude" in spec:
        raw = spec["exclude"]
        if not isinstance(raw, list):
            ck.fail(path + ("exclude",), "expected a list of vertex group names")
        else:
            names = [ck.name(g, path + ("exclude", i)) for i, g in enumerate(raw)]
            common["exclude"] = tuple(n for n in names if n)
    if "depth" in spec:
        common["depth"] = _float(ck, spec["depth"], path + ("depth",), 0.0, 0.3)
    return common


def _linear(
    ck: Any, d: MuscleConfig, spec: dict, path: tuple, landmarks: Collection[str] | None
) -> dict[str, Any]:
    """A linear muscle's own parameters (None where one failed); ``d`` holds the defaults."""
    for key in ("attachment", "insertion"):
        if spec.get(key) is None:  # a null would otherwise drop the muscle silently
            ck.fail(path, f"a linear muscle needs '{key}'")
    params: dict[str, Any] = {
        key: _point(ck, spec.get(key), path + (key,), landmarks)
        for key in ("attachment", "insertion")
    }
    ranges = {
        "angle": (1.0, 89.0),
        "start": (0.0, 10.0),
        "end": (0.01, 10.0),
        "pull": (0.0, 0.1),
        "bulge": (-0.02, 0.02),
        "smoothing": (0.0005, 0.02),
        "slide_smoothing": (0.0, 0.05),
    }
    for key, (lo, hi) in ranges.items():
        params[key] = _float(ck, spec.get(key, getattr(d, key)), path + (key,), lo, hi)
    params["slide"] = spec.get("slide", d.slide)
    if not isinstance(params["slide"], bool):
        ck.fail(path + ("slide",), "expected true or false")
        params["slide"] = None
    if params["start"] is not None and params["end"] is not None:
        if params["start"] >= params["end"]:
            ck.fail(path + ("end",), f"end {params['end']} must exceed start {params['start']}")
    return params


def _sphincter(
    ck: Any, d: MuscleConfig, spec: dict, path: tuple, landmarks: Collection[str] | None
) -> dict[str, Any]:
    """A sphincter's own parameters (None where one failed); ``d`` holds the defaults."""
    if spec.get("centre") is None:
        ck.fail(path, "a sphincter needs 'centre'")
    return {
        "centre": _point(ck, spec.get("centre"), path + ("centre",), landmarks),
        "semi_axes": _positive_pair(
            ck, spec.get("semi_axes", list(d.semi_axes)), path + ("semi_axes",), 1.0
        ),
        "squeeze": _positive_pair(
            ck, spec.get("squeeze", list(d.squeeze)), path + ("squeeze",), 0.9
        ),
        "pucker": _float(ck, spec.get("pucker", d.pucker), path + ("pucker",), -0.05, 0.05),
    }


def _float(ck: Any, value: Any, path: tuple, lo: float, hi: float) -> float | None:
    number = ck.number(value, path, lo=lo, hi=hi)
    return None if number is None else float(number)


def _positive_pair(ck: Any, value: Any, path: tuple, hi: float) -> tuple[float, float] | None:
    if not isinstance(value, list) or len(value) != 2:
        ck.fail(path, "expected [x, up]")
        return None
    nums = [ck.number(v, path + (i,), lo=0.0, hi=hi) for i, v in enumerate(value)]
    if any(n is None for n in nums):
        return None
    return (float(nums[0]), float(nums[1]))  # type: ignore[arg-type]


def _triple(ck: Any, value: Any, path: tuple) -> tuple[float, float, float] | None:
    if not isinstance(value, list) or len(value) != 3:
        ck.fail(path, "expected [x, y, z] in metres")
        return None
    nums = [ck.number(v, path + (i,), lo=-10.0, hi=10.0) for i, v in enumerate(value)]
    if any(n is None for n in nums):
        return None
    return (float(nums[0]), float(nums[1]), float(nums[2]))  # type: ignore[arg-type]


def _ref_string(ck: Any, value: Any, path: tuple, landmarks: Collection[str] | None) -> str | None:
    if not isinstance(value, str):
        ck.fail(path, f"expected a point reference, got {kind_of(value)}")
        return None
    if value in ("eye_left", "eye_right"):
        return value
    kind, _, rest = value.partition(":")
    if kind == "ibug":
        # Two digits at most: int() of thousands of digits raises (and would be slow).
        if not (rest.isascii() and rest.isdigit() and len(rest) <= 2) or int(rest) >= N_IBUG:
            ck.fail(path, f"{excerpt(value)}: an iBUG landmark is ibug:0 .. ibug:{N_IBUG - 1}")
            return None
        return value
    if kind == "landmark" and rest and landmarks is not None and rest not in landmarks:
        names = sorted(landmarks)
        listed = ", ".join(names[:8]) + (", ..." if len(names) > 8 else "") or "none"
        close = hint(rest, names)
        ck.fail(path, f"the asset has no landmark {excerpt(rest)}{close} (it has: {listed})")
        return None
    if kind in ("landmark", "group") and rest:
        return value
    ck.fail(
        path,
        f"{excerpt(value)} is not a point reference (ibug:N, landmark:NAME, group:NAME, "
        "eye_left, eye_right, or [x, y, z])",
    )
    return None


def _point(ck: Any, value: Any, path: tuple, landmarks: Collection[str] | None) -> PointRef | None:
    """Parse a point reference (see the module docstring)."""
    if value is None:
        return None
    offset, depth = (0.0, 0.0, 0.0), 0.0
    at = value
    if isinstance(value, dict):
        ck.mapping(value, path, ("at", "offset", "depth"))
        if "at" not in value:
            ck.fail(path, "a point needs 'at'")
            return None
        at = value["at"]
        if "offset" in value:
            offset = _triple(ck, value["offset"], path + ("offset",))  # type: ignore[assignment]
        if "depth" in value:
            depth = _float(ck, value["depth"], path + ("depth",), -0.1, 0.1)  # type: ignore[assignment]
        path = path + ("at",)
    refs: list[str | tuple[float, float, float] | None]
    if isinstance(at, list) and len(at) == 3 and all(isinstance(v, int | float) for v in at):
        refs = [_triple(ck, at, path)]
    elif isinstance(at, list) and at:
        refs = [
            _triple(ck, r, path + (i,))
            if isinstance(r, list)
            else _ref_string(ck, r, path + (i,), landmarks)
            for i, r in enumerate(at)
        ]
    else:
        refs = [_ref_string(ck, at, path, landmarks)]
    if offset is None or depth is None or any(r is None for r in refs):
        return None
    return PointRef(tuple(refs), offset, float(depth))  # type: ignore[arg-type]


def _jaw(ck: Any, value: Any, path: tuple, landmarks: Collection[str] | None) -> JawConfig | None:
    if value is False:
        return None
    spec = ck.mapping(value, path, ("max_angle", "hinge", "axis"))
    d = JawConfig()
    max_angle = _float(ck, spec.get("max_angle", d.max_angle), path + ("max_angle",), 0.0, 45.0)
    hinge = _point(ck, spec["hinge"], path + ("hinge",), landmarks) if "hinge" in spec else None
    axis = _triple(ck, spec["axis"], path + ("axis",)) if "axis" in spec else None
    if axis is not None and sum(a * a for a in axis) < 1e-12:
        ck.fail(path + ("axis",), "the hinge axis must not be zero")
    return JawConfig(
        max_angle if max_angle is not None else d.max_angle, hinge, axis, ck.where(path)
    )


def _eyelids(ck: Any, value: Any, path: tuple) -> EyelidsConfig | None:
    if value is False:
        return None
    spec = ck.mapping(
        value,
        path,
        (
            "closure",
            "meet",
            "raise_angle",
            "lower_raise_angle",
            "gap",
            "upper_angle",
            "lower_angle",
        ),
    )
    d = EyelidsConfig()
    closure = _float(ck, spec.get("closure", d.closure), path + ("closure",), 0.0, 1.2)
    meet = _float(ck, spec.get("meet", d.meet), path + ("meet",), 0.0, 1.0)
    raise_angle = _float(
        ck, spec.get("raise_angle", d.raise_angle), path + ("raise_angle",), 0.0, 30.0
    )
    lower_raise = _float(
        ck,
        spec.get("lower_raise_angle", d.lower_raise_angle),
        path + ("lower_raise_angle",),
        0.0,
        30.0,
    )
    gap = _float(ck, spec.get("gap", d.gap), path + ("gap",), 0.0, 0.005)
    upper = (
        _float(ck, spec["upper_angle"], path + ("upper_angle",), 0.0, 90.0)
        if "upper_angle" in spec
        else None
    )
    lower = (
        _float(ck, spec["lower_angle"], path + ("lower_angle",), 0.0, 90.0)
        if "lower_angle" in spec
        else None
    )
    return EyelidsConfig(
        closure=d.closure if closure is None else closure,
        meet=d.meet if meet is None else meet,
        raise_angle=d.raise_angle if raise_angle is None else raise_angle,
        lower_raise_angle=d.lower_raise_angle if lower_raise is None else lower_raise,
        gap=d.gap if gap is None else gap,
        upper_angle=upper,
        lower_angle=lower,
        where=ck.where(path),
    )


def channel_names(mechanisms: MechanismsConfig) -> tuple[str, ...]:
    """Contraction channels the mechanisms add, in a fixed order: muscles (defaults in
    ``DEFAULT_CHANNELS`` order, then new ones in YAML order), ``jaw_open``, eyelids, and
    always the head-pose and gaze channels last."""
    names = tuple(m.name for m in mechanisms.muscles)
    if mechanisms.jaw is not None:
        names += (JAW_CHANNEL,)
    if mechanisms.eyelids is not None:
        names += EYELID_CHANNELS
    return names + HEAD_CHANNELS + GAZE_CHANNELS

"""The whole config declared once: every key's kind, range, doc and default. The
checker enforces these specs, ``json_schema`` writes them for editors, and a key that
fills a record field takes that field's default (``spec.record``)."""

from __future__ import annotations

import dataclasses

from pipeline.config import mechanisms
from pipeline.config.person import (
    ANCESTRIES,
    BEARD_STYLES,
    BROW_STYLES,
    SCALP_STYLES,
    PeopleDistribution,
    ranges,
)
from pipeline.config.spec import (
    NAME_PATTERN,
    Spec,
    any_of,
    choice,
    entries,
    flag,
    integer,
    keys_of,
    listed,
    number,
    record,
    section,
)
from pipeline.config.types import (
    CURVES,
    DATASET_EMOTIONS,
    DATASET_GAZE_LIMITS,
    DATASET_HEAD_LIMITS,
    LIGHTING,
    MODES,
    OUTPUT_KINDS,
    QUALITY_PRESETS,
    VARIANTS,
    ZONE_SHAPES,
    CameraConfig,
    DatasetConfig,
    OutputConfig,
    RenderConfig,
    ZoneConfig,
)
from pipeline.motion import facs
from pipeline.motion.records import Envelope, Keyframe, LifeConfig

MAX_FRAMES = 50_000
"""Most frames one job may have (35 minutes at 24 fps); split longer jobs. A dry run
plans every frame (factors, input hash, state file) at about 0.2 ms each: this bounds
it to about 10 s and 250 MB (a million frames took 46 s and 1.45 GB)."""
MAX_SECONDS = 86_400.0
"""Latest time any key, envelope or clip may name (a day)."""
MAX_COORD = 10.0
"""Head-space coordinates are metres: anything beyond 10 m is a typo."""
MAX_SAMPLES = 1_000_000
"""Most samples one data set may have; shard larger ones into several jobs."""
MAX_SEED = 2**31 - 1
"""Largest seed of any random stream (a signed 32-bit integer)."""

NAME = Spec("name", "letters, digits, '_', '-', '.' (not first); it becomes a file name")
PATH = Spec("text", "a path, relative to the file that writes it")
ANY = Spec("anything")
COORD = number(-MAX_COORD, MAX_COORD)
SECONDS = number(0.0, MAX_SECONDS, doc="seconds")
UNIT = number(0.0, 1.0)
PAIR = "expected [min, max], got {got}"
AU_KEY = any_of(
    integer(1, max(facs.AU_NUMBERS)),
    Spec("text", pattern=r"^ *([LlRr]|[Aa][Uu])?[0-9]+ *$"),
    doc="an Action Unit: 12, AU12, L12 (subject's left) or R12",
)
AU_AMOUNT = any_of(
    UNIT,
    Spec("text", pattern=r"^\s*[A-Ea-e]\s*$"),
    doc="intensity in [0, 1] or a FACS letter A-E",
)
AUS = entries(
    AU_AMOUNT, "Action Unit intensities, e.g. {12: D, L6: 0.5}", AU_KEY.options[1].pattern
)
BLEND = section(
    "mix in a second emotion", **{"with": choice(facs.EMOTIONS), "weight": number(0.0, 1.0, 0.5)}
)
POSE_FIELDS = {
    "emotion": choice(facs.EMOTIONS, doc="emotion preset from the mapping's table"),
    "intensity": number(0.0, 1.0, 1.0, "scales the emotion preset"),
    "blend": BLEND,
    "aus": AUS,
    "channels": entries(UNIT, "contraction factor per zone or mechanism channel"),
}
POSE = section("an emotion preset plus AU overrides plus channels", **POSE_FIELDS)
POSE_KEYS = keys_of(POSE)
ZONE = record(
    ZoneConfig,
    "a seed deformation zone (section 1.6), head space, metres",
    shape=choice(ZONE_SHAPES),
    x=listed(COORD, 2, "[min, max]", message=PAIR, order="strict"),
    up=listed(COORD, 2, "[min, max]", message=PAIR, order="strict"),
    depth=listed(COORD, 2, "[z_min, z_max]", message=PAIR, order="strict"),
    points=listed(
        listed(COORD, 2, message=PAIR),
        3,
        "triangle corners [x, up], root first",
        message="a triangle zone needs 'points': three [x, up] corners, root first",
    ),
    group=NAME,
    feather=number(0.0, 0.05, doc="metres over which the zone fades out"),
)
POINT = any_of(
    Spec("text"),
    listed(ANY),
    section(at=ANY, offset=listed(COORD, 3), depth=number(-0.1, 0.1)),
    doc="ibug:N, landmark:NAME, group:NAME, eye_left, eye_right, [x, y, z] or {at, offset, depth}",
)
MUSCLE = section(
    "a linear (Waters) or sphincter muscle",
    **{k: ANY for k in mechanisms.LINEAR_KEYS + mechanisms.SPHINCTER_KEYS}
    | {"type": choice(mechanisms.MUSCLE_TYPES), "attachment": POINT, "insertion": POINT}
    | {"centre": POINT},
)


def _unchecked(cls: type, **fields: Spec) -> Spec:
    """A section of ``pipeline.config.mechanisms``, which checks its values itself: the
    fields of ``cls`` (less ``where``), ``fields`` declared for the schema."""
    names = [f.name for f in dataclasses.fields(cls) if f.name != "where"]
    return section(**({name: ANY for name in names} | fields))


OFF = Spec("const", default=False)
MECHANISMS = section(
    "muscles, jaw and eyelids (pipeline.config.mechanisms)",
    defaults=flag(doc="the default set of muscles, jaw and eyelids"),
    preset=choice(mechanisms.PRESETS),
    smooth=flag(),
    muscles=entries(any_of(OFF, MUSCLE), pattern=NAME_PATTERN),
    jaw=any_of(OFF, _unchecked(mechanisms.JawConfig, hinge=POINT)),
    eyelids=any_of(OFF, _unchecked(mechanisms.EyelidsConfig)),
)
KEYFRAME = section(
    "a key: time, pose (a name or inline keys), curve of the segment leaving it",
    time=SECONDS,
    pose=Spec("text", "a pose name (neutral is built in)"),
    curve=choice(CURVES, Keyframe.curve),
    **POSE_FIELDS,
)
ENVELOPE = section(
    "an onset-apex-offset AU event",
    au=AU_KEY,
    onset=SECONDS,
    apex_start=SECONDS,
    apex_end=SECONDS,
    offset=SECONDS,
    peak=dataclasses.replace(AU_AMOUNT, default=Envelope.peak),
    curve=choice(("linear", "smoothstep"), Envelope.curve),
)
ENVELOPE_KEYS = keys_of(ENVELOPE)
SOURCE_FIELDS = {
    "clip_seconds": number(0.01, MAX_SECONDS, doc="clip length (.fani)"),
    "scale": choice(("auto", "0-5", "0-1"), "auto"),
    "min_confidence": number(0.0, 1.0, 0.8),
    "head_pose": flag(False),
    "full_angle_deg": number(1.0, 90.0, 30.0),
    "full_gaze_deg": number(1.0, 90.0, 25.0),
    "source_fps": number(
        1.0, 1000.0, doc="frame rate of the file's frame numbers (Live Link Face timecode: 60)"
    ),
}
SOURCE_OPTIONS = {
    ".facs": (),
    ".fani": ("clip_seconds",),
    # OpenFace's, Live Link Face's or MediaPipe's options (importers.load_csv picks by header)
    ".csv": (
        "scale",
        "min_confidence",
        "head_pose",
        "full_angle_deg",
        "full_gaze_deg",
        "source_fps",
    ),
    ".json": ("source_fps",),  # MediaPipe FaceLandmarker results
}
"""The importer options each kind of ``expression.from`` file takes."""
LIFE = record(
    LifeConfig,
    "natural motion on top of the expression (pipeline.motion.life); each part can be switched off",
    blink=flag(doc="spontaneous blinks, ~17 a minute, 100-400 ms each"),
    gaze=flag(doc="gaze shifts and micro-saccades"),
    sway=flag(doc="small head sway"),
    breathing=flag(doc="a breathing rhythm (~15 a minute) in the jaw"),
    seed=integer(0, MAX_SEED),
)
ATLAS = section(
    aus=listed(AU_KEY, lo=1, message="expected a list of AU keys such as [1, 2, L12]"),
    intensity=number(0.0, 1.0, 1.0),
)
EXPRESSION = section(
    "what the face does over time",
    mapping=choice(facs.MAPPINGS, facs.DEFAULT_MAPPING),
    poses=entries(POSE, "named poses", NAME_PATTERN),
    keyframes=listed(
        KEYFRAME, lo=1, message="expected a non-empty list of keyframes (or 'from: <file>')"
    ),
    envelopes=listed(
        ENVELOPE,
        lo=1,
        message="expected a list of {au, onset, apex_start, apex_end, offset, peak}",
    ),
    **{"from": PATH},
    options=section("importer options", **SOURCE_FIELDS),
    atlas=any_of(Spec("const", default=True), ATLAS, doc="one frame per Action Unit"),
    life=any_of(Spec("const", default=True), LIFE, doc="true, or which parts of life"),
)
TIMELINE = section(
    fps=number(0.1, 1000.0, 24),
    frames=integer(1, MAX_FRAMES),
    duration=SECONDS,
)
CAMERA = record(
    CameraConfig,
    fov=number(1.0, 170.0),
    distance=number(0.05, 100.0),
    yaw=number(-180.0, 180.0),
    pitch=number(-89.0, 89.0),
    target=listed(COORD, 3, "[x, y, z] metres", message="expected [x, y, z] in metres"),
    turntable=number(-3600.0, 3600.0),
    fit_face=number(0.05, 1.0),
)
RENDER = record(
    RenderConfig,
    quality=choice(tuple(QUALITY_PRESETS)),
    resolution=listed(
        integer(8, 16384), 2, "[width, height] pixels", message="expected [width, height] in pixels"
    ),
    spp=integer(1, 65536),
    variant=choice(VARIANTS),
    seed=integer(0, MAX_SEED),
    max_depth=integer(1, 64),
    lighting=choice(LIGHTING),
    background=listed(UNIT, 3, "linear [r, g, b]", message="expected linear [r, g, b] in [0, 1]"),
    mode=choice(MODES),
    denoise=flag(),
)
OUTPUTS = record(
    OutputConfig,
    root=PATH,
    kinds=listed(
        choice(OUTPUT_KINDS),
        lo=1,
        message=f"expected a list of writers from {', '.join(OUTPUT_KINDS)}",
    ),
    jpg_quality=integer(1, 100),
    exr_half=flag(message="expected true (half float) or false (float)"),
    export_meshes=flag(),
)


def _range(lo: float, hi: float, doc: str = "[lo, hi]: every sample lies in it") -> Spec:
    return listed(number(lo, hi), 2, doc, message="expected [lo, hi], got {got}", order="loose")


def _choices(options: tuple[str, ...], doc: str) -> Spec:
    message = f"expected a non-empty list of {', '.join(options)}"
    return listed(choice(options), lo=1, doc=doc, message=message)


def _one_of(names: tuple[str, ...]) -> str:
    """The schema pattern of a name that is one of ``names``."""
    return "^(" + "|".join(names) + ")$"


DATASET_PRESET = section(
    "this emotion's preset: the mapping it comes from, plus AUs at full intensity",
    mapping=choice(facs.MAPPINGS, doc="default: dataset.mapping"),
    aus=AUS,
)
HAIR_NAMES = ("none", *SCALP_STYLES)
BEARD_NAMES = ("none", *BEARD_STYLES)
MAX_AGE = ranges()["age"][:2]
"""Youngest and oldest age in years a person may have (``IdentityParams.age``)."""
AGES = "expected [lo, hi] in years or {{bins: [[lo, hi, weight], ...]}}, got {got}"
DATASET_PEOPLE = record(
    PeopleDistribution,
    "who the identities are: identity.from_seed draws each identity seed's person from this",
    female=number(0.0, 1.0, doc="share of women"),
    age=any_of(
        listed(number(*MAX_AGE), 2, "[lo, hi] years, drawn uniformly", message=AGES, order="loose"),
        section(
            "a histogram of ages: a bin by weight, then uniform in it",
            bins=listed(
                listed(number(0.0, None), 3, message="expected a bin [lo, hi, weight], got {got}"),
                lo=1,
                doc=f"[lo, hi, weight]: years lo < hi in [{MAX_AGE[0]:g}, {MAX_AGE[1]:g}], "
                "weight >= 0",
                message="expected a non-empty list of [lo, hi, weight] bins, got {got}",
            ),
        ),
        doc="years: [lo, hi] drawn uniformly, or {bins: [[lo, hi, weight], ...]}",
    ),
    ancestry=section(
        "odds that each ancestry is a person's dominant one (keys left out are 0; "
        "without 'ancestry' all three are even)",
        **{name: number(0.0, None, doc=f"odds of {name}") for name in ANCESTRIES},
    ),
    hair=section(
        "scalp styles by sex: style -> weight (none: bald); left out, everyone is bald",
        female=entries(number(0.0, None), "a woman's style odds", _one_of(HAIR_NAMES)),
        male=entries(number(0.0, None), "a man's style odds", _one_of(HAIR_NAMES)),
    ),
    beard=entries(number(0.0, None), "a man's facial-hair odds", _one_of(BEARD_NAMES)),
    brows=choice(BROW_STYLES, doc="everyone's brows"),
)
DATASET = record(
    DatasetConfig,
    "sample N labelled faces from a seed (pipeline/jobs/dataset.py)",
    samples=integer(1, MAX_SAMPLES, doc="images in the data set"),
    seed=integer(0, MAX_SEED),
    identities=integer(0, 1_000_000, doc="distinct identities; 0: the base head only"),
    people=DATASET_PEOPLE,
    mapping=choice(facs.MAPPINGS),
    emotions=entries(
        number(0.0, 1e6),
        "sampling weight per emotion (neutral included)",
        _one_of(DATASET_EMOTIONS),
    ),
    presets=entries(
        DATASET_PRESET,
        "per emotion, another preset than the mapping's (as the emotion configs' poses)",
        _one_of(facs.EMOTIONS),
    ),
    intensity=_range(0.0, 1.0),
    au_jitter=number(0.0, 1.0, doc="AU scale spread around the preset"),
    au_dropout=number(0.0, 1.0, doc="chance an AU of the preset is left out"),
    head=record(
        DatasetConfig,
        "head pose ranges, degrees",
        names={k: f"head_{k}" for k in DATASET_HEAD_LIMITS},
        **{k: _range(-v, v) for k, v in DATASET_HEAD_LIMITS.items()},
    ),
    gaze=record(
        DatasetConfig,
        "gaze ranges, degrees",
        names={k: f"gaze_{k}" for k in DATASET_GAZE_LIMITS},
        **{k: _range(-v, v) for k, v in DATASET_GAZE_LIMITS.items()},
    ),
    camera=record(
        DatasetConfig,
        "camera ranges (fov and target come from camera:)",
        names={k: f"camera_{k}" for k in ("distance", "yaw", "pitch")},
        distance=_range(0.05, 100.0),
        yaw=_range(-180.0, 180.0),
        pitch=_range(-89.0, 89.0),
    ),
    lighting=record(
        DatasetConfig,
        names={"presets": "lighting", "rotation": "light_rotation"},
        presets=_choices(LIGHTING, "presets drawn uniformly"),
        rotation=_range(-180.0, 180.0),
    ),
    modes=_choices(MODES, "render modes drawn uniformly"),
    val_fraction=number(0.0, 1.0),
    segmentation=flag(),
)
IDENTITY = section(
    "a person on the head asset (pipeline/face/identity.py): a seed samples every field, "
    "explicit fields override it; without it, the asset's own head",
    seed=integer(0, MAX_SEED, doc="samples a person (identity.from_seed)"),
    ancestry=section(
        "MakeHuman's ancestry weights, scaled to sum 1 (keys left out are 0)",
        **{name: number(0.0, None, doc=f"{name} weight") for name in ANCESTRIES},
    ),
    targets=entries(
        number(0.0, 1.0),
        "MakeHuman local targets by name (nose-scale-horiz-incr: 0.4), weights in [0, 1]; "
        "the names are the asset's people.npz targets",
        pattern="^[a-z0-9][a-z0-9-]*$",
    ),
    **{
        name: number(lo, hi, doc=doc)
        for name, (lo, hi, doc) in ranges().items()
        if name not in ANCESTRIES
    },
)
HAIR = any_of(
    choice(("none", *SCALP_STYLES), doc="a style with its defaults; none: bald"),
    section(
        "strand scalp hair (pipeline/face/hair.py), grown deterministically from seed",
        style=choice(("none", *SCALP_STYLES), doc="none: bald"),
        seed=integer(0, MAX_SEED, doc="which strands: the same seed grows the same groom"),
        length=number(0.2, 2.0, doc="times the style's lengths"),
        density=number(0.1, 2.0, doc="times the style's strand count"),
    ),
    doc="a scalp style name, or {style, seed, length, density}",
)
BROWS = any_of(
    choice(BROW_STYLES, doc="painted: the skin's own brows; strands: hairs over them"),
    section(
        "eyebrows",
        style=choice(BROW_STYLES),
        density=number(0.2, 2.0, doc="times the identity's brow_density"),
    ),
    doc="painted or strands, or {style, density}",
)
BEARD = any_of(
    choice(("none", *BEARD_STYLES), doc="a facial-hair style; none: clean-shaven"),
    section(
        "facial hair",
        style=choice(("none", *BEARD_STYLES)),
        length=number(0.2, 3.0, doc="times the style's length"),
        density=number(0.1, 2.0, doc="times the style's strand count"),
    ),
    doc="a facial-hair style name, or {style, length, density}",
)
CONFIG = section(
    "a Mimika job (pipeline/config/__init__.py)",
    extends=PATH,
    job=NAME,
    head=section(asset=PATH, identity=IDENTITY, hair=HAIR, brows=BROWS, beard=BEARD),
    zones=entries(ZONE, "named deformation zones", NAME_PATTERN),
    mechanisms=MECHANISMS,
    expression=EXPRESSION,
    timeline=TIMELINE,
    camera=CAMERA,
    render=RENDER,
    outputs=OUTPUTS,
    dataset=DATASET,
)
"""The whole config: ``validate`` checks values through these specs and
``json_schema`` turns them into the schema editors use."""
REQUIRED = ("job", "expression")
"""Keys a merged config must have (without ``head.asset`` the packaged head is used)."""
TOP_KEYS = tuple(k for k in keys_of(CONFIG) if k != "extends")
"""Keys of a config once its ``extends`` chain is merged."""

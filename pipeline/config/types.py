"""The records a validated config is made of (``JobConfig`` and its sections), and the
words and limits they are checked against. Frozen dataclasses, standard library only;
the motion stage's records are ``pipeline.motion.records``."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pipeline.config.mechanisms import MechanismsConfig
from pipeline.config.messages import KeyPath, Mark, where
from pipeline.config.person import PEOPLE, Grooming, Identity, PeopleDistribution
from pipeline.motion import facs
from pipeline.motion.records import Envelope, Keyframe, LifeConfig, Pose

if TYPE_CHECKING:
    from pipeline.motion.importers import AUTrack

CURVES = ("linear", "quadratic", "smoothstep", "cubic", "step")
VARIANTS = ("auto", "cuda", "llvm", "scalar")
LIGHTING = ("three-point", "studio", "environment")
MODES = ("textured", "clay", "wireframe", "zones")
OUTPUT_KINDS = ("jpg", "exr", "mp4", "sheet")
ZONE_SHAPES = ("rectangle", "triangle")
NEUTRAL_POSE = "neutral"
ZONE_FEATHER = 0.008
"""Default zone ``feather``, metres: on the project head, the seed's hard-edged rule
(feather 0) flips 44 skin triangles with the three brow zones at Cf 0.3, 5 mm flips 12,
8 mm flips 5."""


def default_head() -> Path:
    """The head used when a config has no ``head.asset``: inside an installed wheel it
    ships as ``pipeline/_head`` (pyproject.toml maps it from ``assets/head``); in a
    source checkout it is ``assets/head`` itself."""
    packaged = Path(__file__).resolve().parents[1] / "_head"
    if (packaged / "asset.json").is_file():
        return packaged
    return Path(__file__).resolve().parents[2] / "assets" / "head"


@dataclass(frozen=True)
class ZoneConfig:
    """A seed deformation zone (section 1.6): which vertices, and which rule moves them.

    Coordinates are head space (``pipeline.conventions``): ``x`` and ``up`` in metres,
    ``depth`` as a range of head-space z (metres, +z out of the face).
    ``points`` are the triangle's (x, up) corners, root A first.
    """

    name: str
    shape: str
    x: tuple[float, float] | None = None
    up: tuple[float, float] | None = None
    depth: tuple[float, float] | None = None
    points: tuple[tuple[float, float], ...] | None = None
    group: str | None = None
    feather: float = ZONE_FEATHER
    """Metres inside the zone's edges over which its effect fades to 0 (smoothstep), so
    displacement is continuous across the boundary; 0 is the seed's exact, hard-edged
    rule."""
    where: str = ""


@dataclass(frozen=True)
class CameraConfig:
    """Pinhole camera looking at ``target`` (head space, metres) from ``distance``."""

    fov: float = 24.0
    distance: float = 0.75
    yaw: float = 0.0
    pitch: float = 0.0
    target: tuple[float, float, float] = (0.0, -0.02, 0.03)
    turntable: float = 0.0
    """Degrees of yaw swept linearly from the first frame to the last (0: still)."""
    fit_face: float | None = None
    """Crop to the face: aim at the landmarks' centre from the distance at which they
    span this fraction of the image height (``target`` and ``distance`` are ignored)."""


QUALITY_PRESETS = {
    "preview": {"spp": 9, "denoise": True},
    "final": {"spp": 36, "denoise": True},
}
"""``render.quality``: named settings defined by the error they reach. Targets, as RMSE
of linear RGB over head pixels against a 1024-spp reference (its own noise removed), on
the demo's apex frame (``benchmarks/bench_render.py``, which checks them at 512x512):
preview <= 0.02, final <= 0.01. Each preset is the fewest samples (a multijitter square)
that meets its target at 512x512 and at 256x256, where the error per pixel is higher:
with the all-lights integrator, preview reads 0.0099 / 0.0138 and final 0.0060 / 0.0083
(2026-12-20; 4 spp gave 0.0200 at 256x256, 16 and 25 spp 0.0113 and 0.0091). Explicit
``spp``/``denoise`` keys (or CLI flags) override the preset's."""
QUALITY_TARGETS = {"preview": 0.02, "final": 0.01}


@dataclass(frozen=True)
class RenderConfig:
    """Film, sampler and integrator settings (docs/usage.md, "Quality presets")."""

    resolution: tuple[int, int] = (512, 512)
    spp: int = 16
    variant: str = "auto"
    seed: int = 0
    max_depth: int = 3
    lighting: str = "three-point"
    background: tuple[float, float, float] = (0.03, 0.03, 0.03)
    mode: str = "textured"
    denoise: bool = False


@dataclass(frozen=True)
class OutputConfig:
    """Which writers run and how; paths are under ``root/<job>/``."""

    root: str
    kinds: tuple[str, ...] = OUTPUT_KINDS
    jpg_quality: int = 95
    exr_half: bool = True
    export_meshes: bool = False


DATASET_HEAD_LIMITS = {"yaw": 30.0, "pitch": 25.0, "roll": 20.0}
"""Degrees a sampled head pose may reach: the head channels' angles at factor 1
(``pipeline.deform.headpose``: AU 51/52 turn, 53/54 nod, 55/56 tilt)."""
DATASET_GAZE_LIMITS = {"yaw": 25.0, "pitch": 20.0}
"""Degrees a sampled gaze may reach (``pipeline.deform.headpose``: AU 61/62, 63/64)."""
DATASET_NEUTRAL = "neutral"
"""The emotion label of a sample with no expression AUs."""
DATASET_EMOTIONS = (DATASET_NEUTRAL, *facs.EMOTIONS)


@dataclass(frozen=True)
class DatasetConfig:
    """``dataset:``: how ``pipeline.jobs.dataset`` samples N labelled faces from a seed.

    Ranges are ``(lo, hi)`` and every sample lies inside them (lo == hi fixes a value);
    angles are degrees. ``emotions`` are sampling weights (neutral included).
    """

    samples: int
    seed: int = 0
    identities: int = 16
    """Distinct identities (identity seeds 0 .. identities-1); 0 renders the base head."""
    people: PeopleDistribution = PEOPLE
    """Who the identities are: each identity seed's person is drawn from this
    (``pipeline.face.identity.from_seed``)."""
    mapping: str = facs.DEFAULT_MAPPING
    emotions: tuple[tuple[str, float], ...] = tuple((e, 1.0) for e in DATASET_EMOTIONS)
    presets: tuple[tuple[str, str, tuple[tuple[str, float], ...]], ...] = ()
    """``dataset.presets``: (emotion, its mapping, the AUs added at full intensity) for the
    emotions whose preset is not ``mapping``'s own."""
    intensity: tuple[float, float] = (0.3, 1.0)
    au_jitter: float = 0.15
    """Each preset AU is scaled by a uniform factor in [1 - au_jitter, 1 + au_jitter]."""
    au_dropout: float = 0.1
    """Chance that one AU of the preset is left out (a partial expression)."""
    head_yaw: tuple[float, float] = (-20.0, 20.0)
    head_pitch: tuple[float, float] = (-10.0, 10.0)
    head_roll: tuple[float, float] = (-8.0, 8.0)
    gaze_yaw: tuple[float, float] = (-15.0, 15.0)
    gaze_pitch: tuple[float, float] = (-10.0, 10.0)
    camera_distance: tuple[float, float] = (0.55, 0.8)
    camera_yaw: tuple[float, float] = (-25.0, 25.0)
    camera_pitch: tuple[float, float] = (-10.0, 10.0)
    lighting: tuple[str, ...] = LIGHTING
    light_rotation: tuple[float, float] = (-60.0, 60.0)
    """Degrees the lighting preset turns about the vertical axis."""
    modes: tuple[str, ...] = ("textured",)
    val_fraction: float = 0.1
    """Share of identities (of samples when identities < 2) in the validation split."""
    segmentation: bool = True

    def emotion_preset(self, emotion: str) -> tuple[str, dict[str, float]]:
        """The mapping and the AU table at full intensity (canonical keys) that samples of
        ``emotion`` scale: its ``presets`` entry, else ``mapping``'s preset (none for
        neutral)."""
        mapping, added = self.mapping, {}
        for name, own, aus in self.presets:
            if name == emotion:
                mapping, added = own, dict(aus)
        if emotion == DATASET_NEUTRAL:
            return mapping, {}
        table = {str(k): v for k, v in facs.emotion_aus(emotion, mapping).items()}
        return mapping, {**table, **added}


@dataclass(frozen=True)
class ExpressionSource:
    """An expression read from another tool's file (``pipeline.motion.importers``):
    ``track`` is the file as read while the config was checked, so it is parsed once."""

    path: str
    options: dict[str, Any]
    where: str = ""
    track: AUTrack | None = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class JobConfig:
    """A validated job. ``source`` is the YAML path; ``config_hash`` is over its
    normalised content (not its formatting)."""

    source: str
    job: str
    asset: str
    zones: tuple[ZoneConfig, ...]
    mechanisms: MechanismsConfig
    mapping: str
    poses: dict[str, Pose]
    keyframes: tuple[Keyframe, ...]
    envelopes: tuple[Envelope, ...]
    expression_source: ExpressionSource | None
    fps: float
    n_frames: int
    frame_indices: tuple[int, ...]
    camera: CameraConfig
    render: RenderConfig
    output: OutputConfig
    config_hash: str
    identity: Identity = Identity()
    grooming: Grooming = Grooming()
    is_atlas: bool = False
    dataset: DatasetConfig | None = None
    life: LifeConfig | None = None
    marks: dict[KeyPath, Mark] = field(default_factory=dict, repr=False, compare=False)

    def where(self, *path: str | int) -> str:
        """``file:line:col: key.path`` for a config key, for errors raised downstream."""
        return where(self.source, self.marks, tuple(path))

    @property
    def files(self) -> tuple[str, ...]:
        """The config files this job was read from (itself and what it extends)."""
        return tuple(sorted({mark[0] for mark in self.marks.values()} | {self.source}))

"""Load a job's YAML, validate all of it in one pass, and return a frozen ``JobConfig``.

Every value keeps the place it came from, so that any later stage can report
``file:line:col: key.path: message`` (see ``JobConfig.where``). Unknown keys are
errors with a close-match hint. Nothing here imports Dr.Jit or Mitsuba: a config
is checked completely before any work starts.

Hostile input is refused before it costs anything: files over 2 MiB, non-UTF-8 or
NUL bytes, tags other than the safe loader's plain ones, nesting over 64 levels,
more than 20000 values (also once aliases are expanded, so a YAML bomb stops early),
numbers beyond 1e15, paths with NUL bytes, symlink loops or over-long names. Error
lines quote at most 60 characters of a value.

``CONFIG`` declares every key once (``Spec``): the validator checks values through
it and ``json_schema`` (``run-pipeline --print-schema``) turns it into the JSON
Schema that editors read (``configs/mimika.schema.json``).

Minimal config::

    job: happiness
    head: {asset: ../assets/head}
    zones:                              # the seed's zones (section 1.6), head space, metres
      brow_left: {shape: rectangle, x: [0.012, 0.055], up: [0.022, 0.05], depth: [0.06, 0.14]}
    mechanisms: {preset: default}       # muscles, jaw, eyelids (mechanisms.py)
    expression:
      mapping: thesis                   # emotion table: thesis (seed table 1.2) or emfacs
      poses:                            # a pose = emotion preset + AU overrides + channels
        apex: {emotion: happiness, intensity: 0.9, aus: {R12: D}, channels: {brow_left: 0.2}}
      keyframes:                        # curve = the segment leaving this key
        - {time: 0.0, pose: neutral, curve: quadratic}
        - {time: 1.0, pose: apex}
        - {time: 2.0, pose: neutral}
    timeline: {fps: 12, frames: 24}
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from pipeline.config import mechanisms
from pipeline.errors import EXCERPT_CHARS, ConfigError, excerpt
from pipeline.face import identity
from pipeline.motion import facs

Path_ = tuple[str | int, ...]
Mark = tuple[str, int, int]
"""Where a value was written: (file, line, column), 1-based."""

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


# --------------------------------------------------------------------------- dataclasses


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
class Keyframe:
    """One key of the expression timeline: a time, the whole pose there and the curve
    of the segment that leaves this key."""

    time: float
    pose: Pose
    pose_name: str | None
    curve: str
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
class LifeConfig:
    """``expression.life``: which parts of ``pipeline.motion.life`` run, and its seed."""

    blink: bool = True
    gaze: bool = True
    sway: bool = True
    breathing: bool = True
    seed: int = 0


@dataclass(frozen=True)
class JobConfig:
    """A validated job. ``source`` is the YAML path; ``config_hash`` is over its
    normalised content (not its formatting)."""

    source: str
    job: str
    asset: str
    zones: tuple[ZoneConfig, ...]
    mechanisms: mechanisms.MechanismsConfig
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
    identity: identity.IdentityParams = identity.BASE
    is_atlas: bool = False
    dataset: DatasetConfig | None = None
    life: LifeConfig | None = None
    marks: dict[Path_, Mark] = field(default_factory=dict, repr=False, compare=False)

    def where(self, *path: str | int) -> str:
        """``file:line:col: key.path`` for a config key, for errors raised downstream."""
        return _where(self.source, self.marks, tuple(path))

    @property
    def files(self) -> tuple[str, ...]:
        """The config files this job was read from (itself and what it extends)."""
        return tuple(sorted({mark[0] for mark in self.marks.values()} | {self.source}))


# --------------------------------------------------------------------------- YAML with marks

MAX_CONFIG_BYTES = 2 << 20
"""A config file is at most 2 MiB; the shipped ones are a few kB."""
MAX_DEPTH = 64
"""Deepest nesting of mappings and lists, counted after aliases are followed."""
MAX_VALUES = 20_000
"""Most values one file may hold, also once its aliases are expanded: a YAML alias
bomb (a kB of nested ``&a``/``*a``) expands to billions and is refused at this count.
The shipped configs hold a few hundred; 20000 parse in about 0.2 s."""
MAX_PROBLEM_CHARS = 400

_PLAIN_TAGS = {"tag:yaml.org,2002:" + name for name in ("str", "int", "float", "bool", "null")}
_TIMESTAMP_TAG = "tag:yaml.org,2002:timestamp"
_CONTAINER_TAGS = {
    yaml.MappingNode: "tag:yaml.org,2002:map",
    yaml.SequenceNode: "tag:yaml.org,2002:seq",
}


if yaml.__with_libyaml__:  # libyaml's parser makes the events about 7 times faster
    from yaml._yaml import CParser

    _PARSER: tuple[type, ...] = (CParser,)
else:
    _PARSER = (yaml.reader.Reader, yaml.scanner.Scanner, yaml.parser.Parser)


class _Refused(yaml.composer.ComposerError):
    """Well-formed YAML that exceeds a limit."""


class _Loader(yaml.composer.Composer, *_PARSER, yaml.resolver.Resolver):  # type: ignore[misc]
    """Safe YAML to nodes, with PyYAML's composer (Python, so that it can be limited):
    it refuses nesting deeper than ``MAX_DEPTH`` (it recurses, so deep input would end
    in a RecursionError) and more than ``MAX_VALUES`` nodes (a long flat list would
    take seconds)."""

    def __init__(self, stream: str):
        if _PARSER[0] is yaml.reader.Reader:
            yaml.reader.Reader.__init__(self, stream)
            yaml.scanner.Scanner.__init__(self)
            yaml.parser.Parser.__init__(self)
        else:
            _PARSER[0].__init__(self, stream)
        yaml.composer.Composer.__init__(self)
        yaml.resolver.Resolver.__init__(self)
        self._depth = 0
        self._nodes = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        self._nodes += 1
        try:
            if self._depth > MAX_DEPTH or self._nodes > MAX_VALUES:
                problem = (
                    f"nested deeper than {MAX_DEPTH} levels"
                    if self._depth > MAX_DEPTH
                    else f"more than {MAX_VALUES} values"
                )
                raise _Refused(None, None, problem, self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _line_col(text: str, index: int) -> tuple[int, int]:
    line = text.count("\n", 0, index) + 1
    return line, index - (text.rfind("\n", 0, index) + 1) + 1


def _read_config(path: Path, where: str) -> str:
    """The text of one config file, refused with a position if it is not small UTF-8 text."""
    try:
        if not stat.S_ISREG(path.stat().st_mode):  # a FIFO or a device would block or never end
            raise OSError(0, "not a regular file")
        with path.open("rb") as stream:
            raw = stream.read(MAX_CONFIG_BYTES + 1)
    except FileNotFoundError:
        raise ConfigError([f"{where}: config file not found: {excerpt(str(path))}"]) from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path
        reason = getattr(exc, "strerror", None) or str(exc)
        raise ConfigError([f"{where}: cannot read config {excerpt(str(path))}: {reason}"]) from None
    source = str(path)
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(
            [f"{source}:1:1: <root>: file is larger than {MAX_CONFIG_BYTES >> 20} MiB"]
        )
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line, col = _line_col(raw.decode("latin-1"), exc.start)
        byte = raw[exc.start]
        raise ConfigError(
            [f"{source}:{line}:{col}: <root>: not UTF-8 text (byte 0x{byte:02x})"]
        ) from None
    if "\0" in text:
        line, col = _line_col(text, text.index("\0"))
        raise ConfigError([f"{source}:{line}:{col}: <root>: NUL byte in the file"])
    return text


def _yaml_problem(exc: yaml.YAMLError, text: str, source: str) -> str:
    """One ``file:line:col: ...`` line for a parser error (PyYAML's or libyaml's)."""
    if isinstance(exc, yaml.reader.ReaderError):  # a control character: an index, no mark
        line, col = _line_col(text, exc.position)
        char = exc.character if isinstance(exc.character, str) else chr(exc.character)
        return f"{source}:{line}:{col}: malformed YAML: {exc.reason} ({char!r})"
    mark = getattr(exc, "problem_mark", None)
    line, col = (mark.line + 1, mark.column + 1) if mark is not None else (1, 1)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    if isinstance(exc, _Refused):
        return f"{source}:{line}:{col}: {problem}"
    context = getattr(exc, "context", None)
    if context and "document" in context:
        problem = f"{context}, {problem}"
    lines = text.splitlines()
    if line <= len(lines) and lines[line - 1][col - 1 : col] == "\t":
        problem += " (indent with spaces, not tabs)"
    return f"{source}:{line}:{col}: malformed YAML: {problem}"


def _load_with_marks(text: str, source: str) -> tuple[Any, dict[Path_, Mark]]:
    """Parse YAML, returning plain data and a map key path -> (line, col), 1-based.

    Only the safe loader's plain scalars (str, int, float, bool, null), mappings and
    lists are accepted; aliases are followed, but never in a cycle, never deeper than
    ``MAX_DEPTH`` and never to more than ``MAX_VALUES`` values.
    """
    loader = _Loader(text)
    try:
        root = loader.get_single_node()
    except yaml.YAMLError as exc:
        raise ConfigError([_yaml_problem(exc, text, source)]) from None
    finally:
        loader.dispose()
    marks: dict[Path_, Mark] = {}
    problems: list[str] = []
    constructor = yaml.SafeLoader("")
    count = 0
    open_nodes: set[int] = set()

    def at(node: yaml.Node, path: Path_) -> str:
        return f"{source}:{node.start_mark.line + 1}:{node.start_mark.column + 1}: {_dotted(path)}"

    def build(node: yaml.Node, path: Path_) -> Any:
        nonlocal count
        count += 1
        if count > MAX_VALUES:
            raise ConfigError(
                [f"{at(node, path)}: more than {MAX_VALUES} values once aliases are expanded"]
            )
        if len(path) > MAX_DEPTH:
            raise ConfigError([f"{at(node, path)}: nested deeper than {MAX_DEPTH} levels"])
        marks[path] = (source, node.start_mark.line + 1, node.start_mark.column + 1)
        if isinstance(node, yaml.ScalarNode):
            return _scalar(node, path)
        if node.tag != _CONTAINER_TAGS[type(node)]:
            problems.append(f"{at(node, path)}: unsupported tag {excerpt(node.tag)}")
            return None
        if id(node) in open_nodes:
            raise ConfigError([f"{at(node, path)}: an alias refers to a value that contains it"])
        open_nodes.add(id(node))
        try:
            if isinstance(node, yaml.SequenceNode):
                return [build(child, path + (i,)) for i, child in enumerate(node.value)]
            out: dict[Any, Any] = {}
            for key_node, value_node in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    problems.append(f"{at(key_node, path)}: a key must be plain text")
                    continue
                key = key_node.value
                if key in out:
                    problems.append(f"{at(key_node, path + (key,))}: duplicate key")
                out[key] = build(value_node, path + (key,))
            return out
        finally:
            open_nodes.discard(id(node))

    def _scalar(node: yaml.ScalarNode, path: Path_) -> Any:
        if node.tag == _TIMESTAMP_TAG:  # a date is text here, never a datetime
            return node.value
        if node.tag not in _PLAIN_TAGS:
            problems.append(f"{at(node, path)}: unsupported tag {excerpt(node.tag)}")
            return None
        try:
            return constructor.construct_object(node, deep=True)
        except (yaml.YAMLError, ValueError, OverflowError, KeyError):  # KeyError: !!bool 'maybe'
            tag = node.tag.rsplit(":", 1)[-1]
            problems.append(f"{at(node, path)}: {excerpt(node.value)} is not a valid {tag}")
            return None

    try:
        data = build(root, ()) if root is not None else None
    finally:
        constructor.dispose()
    if problems:
        raise ConfigError(problems)
    return data, marks


def _dotted(path: Path_) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "<root>"


def _where(source: str, marks: dict[Path_, Mark], path: Path_) -> str:
    """``file:line:col: key.path`` of the nearest written ancestor of ``path``."""
    probe = path
    while probe not in marks and probe:
        probe = probe[:-1]
    file, line, col = marks.get(probe, (source, 1, 1))
    return f"{file}:{line}:{col}: {_dotted(path)}"


MAX_EXTENDS = 8
MAX_MAGNITUDE = 10**15
"""Largest magnitude any number field takes, checked before its range: a float keeps
such an integer exactly, and a 400-digit integer never reaches ``float()``."""
MAX_NAME_CHARS = 64
"""Names become file names (at most 255 bytes) together with frame numbers."""
_NAME_PATTERN = f"^[A-Za-z0-9_-][A-Za-z0-9_.-]{{0,{MAX_NAME_CHARS - 1}}}$"
"""``_Checker.name`` as a regular expression, for the schema."""


def _load_file(
    path: Path, chain: tuple[Path, ...] = (), where: str | None = None
) -> tuple[Any, dict[Path_, Mark]]:
    """Parse one config file and, through ``extends: other.yaml``, the files it builds on.

    The child's mappings merge into the parent's key by key; a list or a scalar
    replaces the parent's whole. Every value keeps the file it came from, so errors
    and relative paths refer to the file that wrote them. ``where`` is the position
    of the ``extends`` that named this file.
    """
    source = str(path)
    data, marks = _load_with_marks(_read_config(path, where or source), source)
    if not isinstance(data, dict) or "extends" not in data:
        return data, marks
    parent_ref = data.pop("extends")
    line = marks[("extends",)]
    at = f"{source}:{line[1]}:{line[2]}: extends"
    if not isinstance(parent_ref, str) or not parent_ref:
        raise ConfigError([f"{at}: expected a file path, got {_kind(parent_ref)}"])
    try:
        parent = (path.parent / parent_ref).resolve()
        here = path.resolve()
    except (OSError, ValueError, RuntimeError) as exc:  # NUL byte, symlink loop
        raise ConfigError([f"{at}: cannot resolve {excerpt(parent_ref)}: {exc}"]) from None
    if parent in chain or parent == here or len(chain) >= MAX_EXTENDS:
        raise ConfigError([f"{at}: cycle or chain too long"])
    base, base_marks = _load_file(parent, chain + (here,), at)
    if not isinstance(base, dict):
        raise ConfigError([f"{parent}:1:1: <root>: an extended config must be a mapping"])
    return _merge(base, data), {
        **base_marks,
        **{k: v for k, v in marks.items() if k != ("extends",)},
    }


def _merge(base: dict[str, Any], child: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in child.items():
        out[key] = (
            _merge(out[key], value)
            if isinstance(value, dict) and isinstance(out.get(key), dict)
            else value
        )
    return out


# --------------------------------------------------------------------------- declaration

MAX_FRAMES = 50_000
"""Most frames one job may have (35 minutes at 24 fps); split longer jobs. A dry run
plans every frame (factors, input hash, state file) at about 0.2 ms each: this bounds
it to about 10 s and 250 MB (a million frames took 46 s and 1.45 GB)."""
MAX_SECONDS = 86_400.0
"""Latest time any key, envelope or clip may name (a day)."""
MAX_COORD = 10.0
"""Head-space coordinates are metres: anything beyond 10 m is a typo."""


@dataclass(frozen=True)
class Spec:
    """One node of the config's declaration: what the validator checks and what
    ``json_schema`` writes for editors. ``kind`` is one of number, integer, choice,
    bool, name, text, list, section (fixed keys), entries (named entries, any key),
    any_of, const, anything."""

    kind: str
    doc: str = ""
    lo: float | None = None
    hi: float | None = None
    default: Any = None
    options: tuple[Any, ...] = ()
    item: Spec | None = None
    length: int | None = None
    fields: dict[str, Spec] | None = None
    pattern: str | None = None
    message: str = ""


def _num(lo: float | None, hi: float | None, default: Any = None, doc: str = "") -> Spec:
    return Spec("number", doc, lo, hi, default)


def _int(lo: int, hi: int, default: Any = None, doc: str = "") -> Spec:
    return Spec("integer", doc, lo, hi, default)


def _choice(options: tuple[str, ...], default: Any = None, doc: str = "") -> Spec:
    return Spec("choice", doc, default=default, options=tuple(options))


def _flag(default: Any = None, doc: str = "", message: str = "expected true or false") -> Spec:
    return Spec("bool", doc, default=default, message=message)


def _list(item: Spec, length: int | None = None, doc: str = "", lo: int | None = None) -> Spec:
    return Spec("list", doc, item=item, length=length, lo=lo)


def _section(doc: str = "", **fields: Spec) -> Spec:
    return Spec("section", doc, fields=fields)


def _entries(item: Spec, doc: str = "", pattern: str | None = None) -> Spec:
    return Spec("entries", doc, item=item, pattern=pattern)


def _any_of(*options: Spec, doc: str = "") -> Spec:
    return Spec("any_of", doc, options=options)


def _fields_of(cls: type) -> dict[str, Spec]:
    """Unchecked fields named after a dataclass's (less ``where``), for sections that
    ``pipeline.config.mechanisms`` validates itself."""
    return {f.name: _ANY for f in dataclasses.fields(cls) if f.name != "where"}


_NAME = Spec("name", "letters, digits, '_', '-', '.' (not first); it becomes a file name")
_PATH = Spec("text", "a path, relative to the file that writes it")
_ANY = Spec("anything")
_COORD = _num(-MAX_COORD, MAX_COORD)
_SECONDS = _num(0.0, MAX_SECONDS, doc="seconds")
_UNIT = _num(0.0, 1.0)
_AU_KEY = _any_of(
    _int(1, max(facs.AU_NUMBERS)),
    Spec("text", pattern=r"^\s*([LlRr]|[Aa][Uu])?[0-9]+\s*$"),
    doc="an Action Unit: 12, AU12, L12 (subject's left) or R12",
)
_AU_AMOUNT = _any_of(
    _UNIT,
    Spec("text", pattern=r"^\s*[A-Ea-e]\s*$"),
    doc="intensity in [0, 1] or a FACS letter A-E",
)
_POSE_FIELDS = {
    "emotion": _choice(facs.EMOTIONS, doc="emotion preset from the mapping's table"),
    "intensity": _num(0.0, 1.0, 1.0, "scales the emotion preset"),
    "blend": _section(
        "mix in a second emotion",
        **{"with": _choice(facs.EMOTIONS), "weight": _num(0.0, 1.0, 0.5)},
    ),
    "aus": _entries(
        _AU_AMOUNT, "Action Unit intensities, e.g. {12: D, L6: 0.5}", _AU_KEY.options[1].pattern
    ),
    "channels": _entries(_UNIT, "contraction factor per zone or mechanism channel"),
}
POSE = _section("an emotion preset plus AU overrides plus channels", **_POSE_FIELDS)
ZONE = _section(
    "a seed deformation zone (section 1.6), head space, metres",
    shape=_choice(ZONE_SHAPES),
    x=_list(_COORD, 2, "[min, max]"),
    up=_list(_COORD, 2, "[min, max]"),
    depth=_list(_COORD, 2, "[z_min, z_max]"),
    points=_list(_list(_COORD, 2), 3, "triangle corners [x, up], root first"),
    group=_NAME,
    feather=_num(0.0, 0.05, ZONE_FEATHER, "metres over which the zone fades out"),
)
_POINT = _any_of(
    Spec("text"),
    _list(_ANY),
    _section(at=_ANY, offset=_list(_COORD, 3), depth=_num(-0.1, 0.1)),
    doc="ibug:N, landmark:NAME, group:NAME, eye_left, eye_right, [x, y, z] or {at, offset, depth}",
)
_MUSCLE = _section(
    "a linear (Waters) or sphincter muscle",
    **{k: _ANY for k in mechanisms.LINEAR_KEYS + mechanisms.SPHINCTER_KEYS},
)
_MUSCLE.fields.update(  # type: ignore[union-attr]
    type=_choice(mechanisms.MUSCLE_TYPES), attachment=_POINT, insertion=_POINT, centre=_POINT
)
_JAW = _section(**_fields_of(mechanisms.JawConfig))
_JAW.fields["hinge"] = _POINT  # type: ignore[index]
MECHANISMS = _section(
    "muscles, jaw and eyelids (pipeline.config.mechanisms)",
    defaults=_flag(doc="the default set of muscles, jaw and eyelids"),
    preset=_choice(mechanisms.PRESETS),
    smooth=_flag(),
    muscles=_entries(_any_of(Spec("const", default=False), _MUSCLE), pattern=_NAME_PATTERN),
    jaw=_any_of(Spec("const", default=False), _JAW),
    eyelids=_any_of(Spec("const", default=False), _section(**_fields_of(mechanisms.EyelidsConfig))),
)
KEYFRAME = _section(
    "a key: time, pose (a name or inline keys), curve of the segment leaving it",
    time=_SECONDS,
    pose=Spec("text", "a pose name (neutral is built in)"),
    curve=_choice(CURVES, "linear"),
    **_POSE_FIELDS,
)
ENVELOPE = _section(
    "an onset-apex-offset AU event",
    au=_AU_KEY,
    onset=_SECONDS,
    apex_start=_SECONDS,
    apex_end=_SECONDS,
    offset=_SECONDS,
    peak=_AU_AMOUNT,
    curve=_choice(("linear", "smoothstep"), "linear"),
)
SOURCE_FIELDS = {
    "clip_seconds": _num(0.01, MAX_SECONDS, doc="clip length (.fani)"),
    "scale": _choice(("auto", "0-5", "0-1"), "auto"),
    "min_confidence": _num(0.0, 1.0, 0.8),
    "head_pose": _flag(False),
    "full_angle_deg": _num(1.0, 90.0, 30.0),
    "full_gaze_deg": _num(1.0, 90.0, 25.0),
    "source_fps": _num(
        1.0, 1000.0, doc="frame rate of the file's frame numbers (Live Link Face timecode: 60)"
    ),
}
LIFE = _section(
    "natural motion on top of the expression (pipeline.motion.life); each part can be switched off",
    blink=_flag(True, doc="spontaneous blinks, ~17 a minute, 100-400 ms each"),
    gaze=_flag(True, doc="gaze shifts and micro-saccades"),
    sway=_flag(True, doc="small head sway"),
    breathing=_flag(True, doc="a breathing rhythm (~15 a minute) in the jaw"),
    seed=_int(0, 2**31 - 1, 0),
)
EXPRESSION = _section(
    "what the face does over time",
    mapping=_choice(facs.MAPPINGS, facs.DEFAULT_MAPPING),
    poses=_entries(POSE, "named poses", _NAME_PATTERN),
    keyframes=_list(KEYFRAME, lo=1),
    envelopes=_list(ENVELOPE, lo=1),
    **{"from": _PATH},
    options=_section("importer options", **SOURCE_FIELDS),
    atlas=_any_of(
        Spec("const", default=True),
        _section(aus=_list(_AU_KEY, lo=1), intensity=_num(0.0, 1.0, 1.0)),
        doc="one frame per Action Unit",
    ),
    life=_any_of(Spec("const", default=True), LIFE, doc="true, or which parts of life"),
)
TIMELINE = _section(
    fps=_num(0.1, 1000.0, 24),
    frames=_int(1, MAX_FRAMES),
    duration=_SECONDS,
)
CAMERA = _section(
    fov=_num(1.0, 170.0, CameraConfig.fov),
    distance=_num(0.05, 100.0, CameraConfig.distance),
    yaw=_num(-180.0, 180.0, CameraConfig.yaw),
    pitch=_num(-89.0, 89.0, CameraConfig.pitch),
    target=_list(_COORD, 3, "[x, y, z] metres"),
    turntable=_num(-3600.0, 3600.0, CameraConfig.turntable),
    fit_face=_num(0.05, 1.0),
)
RENDER = _section(
    quality=_choice(tuple(QUALITY_PRESETS)),
    resolution=_list(_int(8, 16384), 2, "[width, height] pixels"),
    spp=_int(1, 65536, RenderConfig.spp),
    variant=_choice(VARIANTS, RenderConfig.variant),
    seed=_int(0, 2**31 - 1, RenderConfig.seed),
    max_depth=_int(1, 64, RenderConfig.max_depth),
    lighting=_choice(LIGHTING, RenderConfig.lighting),
    background=_list(_UNIT, 3, "linear [r, g, b]"),
    mode=_choice(MODES, RenderConfig.mode),
    denoise=_flag(RenderConfig.denoise),
)
OUTPUTS = _section(
    root=_PATH,
    kinds=_list(_choice(OUTPUT_KINDS), lo=1),
    jpg_quality=_int(1, 100, OutputConfig.jpg_quality),
    exr_half=_flag(OutputConfig.exr_half, message="expected true (half float) or false (float)"),
    export_meshes=_flag(OutputConfig.export_meshes),
)
MAX_SAMPLES = 1_000_000
"""Most samples one data set may have; shard larger ones into several jobs."""
_RANGE_DOC = "[lo, hi]: every sample lies in it"


def _range(lo: float, hi: float, default: tuple[float, float], doc: str = _RANGE_DOC) -> Spec:
    return Spec("list", doc, default=list(default), item=_num(lo, hi), length=2)


_D = DatasetConfig(samples=1)
DATASET = _section(
    "sample N labelled faces from a seed (pipeline/jobs/dataset.py)",
    samples=_int(1, MAX_SAMPLES, doc="images in the data set"),
    seed=_int(0, 2**31 - 1, _D.seed),
    identities=_int(0, 1_000_000, _D.identities, "distinct identities; 0: the base head only"),
    mapping=_choice(facs.MAPPINGS, _D.mapping),
    emotions=_entries(
        _num(0.0, 1e6),
        "sampling weight per emotion (neutral included)",
        "^(" + "|".join(DATASET_EMOTIONS) + ")$",
    ),
    presets=_entries(
        _section(
            "this emotion's preset: the mapping it comes from, plus AUs at full intensity",
            mapping=_choice(facs.MAPPINGS, doc="default: dataset.mapping"),
            aus=_POSE_FIELDS["aus"],
        ),
        "per emotion, another preset than the mapping's (as the emotion configs' poses)",
        "^(" + "|".join(facs.EMOTIONS) + ")$",
    ),
    intensity=_range(0.0, 1.0, _D.intensity),
    au_jitter=_num(0.0, 1.0, _D.au_jitter, "AU scale spread around the preset"),
    au_dropout=_num(0.0, 1.0, _D.au_dropout, "chance an AU of the preset is left out"),
    head=_section(
        "head pose ranges, degrees",
        **{k: _range(-v, v, getattr(_D, f"head_{k}")) for k, v in DATASET_HEAD_LIMITS.items()},
    ),
    gaze=_section(
        "gaze ranges, degrees",
        **{k: _range(-v, v, getattr(_D, f"gaze_{k}")) for k, v in DATASET_GAZE_LIMITS.items()},
    ),
    camera=_section(
        "camera ranges (fov and target come from camera:)",
        distance=_range(0.05, 100.0, _D.camera_distance),
        yaw=_range(-180.0, 180.0, _D.camera_yaw),
        pitch=_range(-89.0, 89.0, _D.camera_pitch),
    ),
    lighting=_section(
        presets=_list(_choice(LIGHTING), lo=1, doc="presets drawn uniformly"),
        rotation=_range(-180.0, 180.0, _D.light_rotation),
    ),
    modes=_list(_choice(MODES), lo=1, doc="render modes drawn uniformly"),
    val_fraction=_num(0.0, 1.0, _D.val_fraction),
    segmentation=_flag(_D.segmentation),
)
IDENTITY = _section(
    "a person on the head asset (pipeline/face/identity.py): a seed samples every field, "
    "explicit fields override it; without it, the asset's own head",
    seed=_int(0, 2**31 - 1, doc="samples a person (identity.from_seed)"),
    **{name: _num(lo, hi, doc=doc) for name, (lo, hi, doc) in identity.ranges().items()},
)
CONFIG = _section(
    "a Mimika job (pipeline/config/__init__.py)",
    extends=_PATH,
    job=_NAME,
    head=_section(asset=_PATH, identity=IDENTITY),
    zones=_entries(ZONE, "named deformation zones", _NAME_PATTERN),
    mechanisms=MECHANISMS,
    expression=EXPRESSION,
    timeline=TIMELINE,
    camera=CAMERA,
    render=RENDER,
    outputs=OUTPUTS,
    dataset=DATASET,
)
"""The whole config. ``validate`` checks values through these specs (``_Checker.get``)
and ``json_schema`` turns them into the schema editors use: one declaration."""
REQUIRED = ("job", "expression")
"""Keys a merged config must have (without ``head.asset`` the packaged head is used)."""


def keys_of(spec: Spec) -> tuple[str, ...]:
    """The keys a ``section`` spec allows."""
    return tuple(spec.fields or ())


# --------------------------------------------------------------------------- validation


class _Checker:
    """Collects every problem of one config, each with its position."""

    def __init__(self, source: str, marks: dict[Path_, Mark]):
        self.source = source
        self.marks = marks
        self.problems: list[str] = []

    def fail(self, path: Path_, message: str) -> None:
        if len(message) > MAX_PROBLEM_CHARS:
            message = message[: MAX_PROBLEM_CHARS - 3] + "..."
        self.problems.append(f"{_where(self.source, self.marks, path)}: {message}")

    def where(self, path: Path_) -> str:
        return _where(self.source, self.marks, path)

    def folder(self, path: Path_, default: Path) -> Path:
        """Folder of the file that wrote ``path``: relative paths there are relative to it."""
        mark = self.marks.get(path)
        return Path(mark[0]).resolve().parent if mark else default

    def mapping(
        self, value: Any, path: Path_, allowed: tuple[str, ...] | None = None
    ) -> dict[str, Any]:
        """``value`` if it is a mapping (None: empty) whose keys are all ``allowed``
        (None: any key, for named entries such as zones), else ``{}`` and a problem."""
        if value is None:
            return {}
        if not isinstance(value, dict):
            self.fail(path, f"expected a mapping, got {_kind(value)}")
            return {}
        if allowed is None:
            return value
        for key in value:
            if key not in allowed:
                listed = ", ".join(allowed[:12]) + (", ..." if len(allowed) > 12 else "")
                extra = _hint(key, allowed) or f" (allowed: {listed})"
                self.fail(path + (key,), f"unknown key {excerpt(key)}{extra}")
        return value

    def get(self, section: Spec, values: dict[str, Any], key: str, path: Path_) -> Any:
        """``values[key]``, or the declared default, checked against ``section``'s field."""
        spec = (section.fields or {})[key]
        return self.check(spec, values.get(key, spec.default), path + (key,))

    def check(self, spec: Spec, value: Any, path: Path_) -> Any:
        """``value`` if it satisfies a leaf ``spec`` (number, integer, choice, bool, name),
        else None and a problem. Other kinds are checked by their section's code."""
        if spec.kind in ("number", "integer"):
            return self.number(value, path, spec.lo, spec.hi, integer=spec.kind == "integer")
        if spec.kind == "choice":
            return self.choice(value, path, spec.options)
        if spec.kind == "name":
            return self.name(value, path)
        if spec.kind == "bool":
            if isinstance(value, bool):
                return value
            self.fail(path, spec.message)
            return None
        raise ValueError(f"a '{spec.kind}' spec is checked by its section's code")

    def number(
        self,
        value: Any,
        path: Path_,
        lo: float | None = None,
        hi: float | None = None,
        integer: bool = False,
    ) -> float | int | None:
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(
                path, f"expected {'an integer' if integer else 'a number'}, got {_kind(value)}"
            )
            return None
        if integer and not isinstance(value, int):
            self.fail(path, f"expected an integer, got {excerpt(value)}")
            return None
        # abs() first: math.isfinite() would overflow on a 400-digit integer.
        if not abs(value) <= MAX_MAGNITUDE:  # also false for NaN
            self.fail(path, f"expected a finite number within +-1e15, got {excerpt(value)}")
            return None
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            self.fail(path, f"{excerpt(value)} is out of range [{lo}, {hi}]")
            return None
        return value

    def choice(self, value: Any, path: Path_, options: tuple[str, ...]) -> str | None:
        if not isinstance(value, str) or value not in options:
            hint = _hint(value, options)
            self.fail(path, f"{excerpt(value)} is not one of {', '.join(options)}{hint}")
            return None
        return value

    def pair(self, value: Any, path: Path_, ordered: bool = True) -> tuple[float, float] | None:
        if not isinstance(value, list) or len(value) != 2:
            self.fail(path, f"expected [min, max], got {_kind(value)}")
            return None
        lo, hi = (self.check(_COORD, v, path + (i,)) for i, v in enumerate(value))
        if lo is None or hi is None:
            return None
        if ordered and lo >= hi:
            self.fail(path, f"min {lo} must be below max {hi}")
            return None
        return (float(lo), float(hi))

    def name(self, value: Any, path: Path_) -> str | None:
        # Names become file and folder names: no separators, and no leading dot (".." or
        # a hidden file).
        ok = (
            isinstance(value, str)
            and 0 < len(value) <= MAX_NAME_CHARS
            and not value.startswith(".")
            and all(c.isascii() and (c.isalnum() or c in "_-.") for c in value)
        )
        if not ok:
            self.fail(
                path,
                f"expected a name of at most {MAX_NAME_CHARS} letters, digits, '_', '-', '.' "
                f"(not first), got {excerpt(value)}",
            )
            return None
        return value


def _kind(value: Any) -> str:
    return {dict: "a mapping", list: "a list", str: "a string", type(None): "nothing"}.get(
        type(value), f"{type(value).__name__} {excerpt(value)}"
    )


def _hint(value: Any, options: Any) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``options``, or ``""``."""
    text = str(value)[:EXCERPT_CHARS] if isinstance(value, str | int | float) else ""
    hint = difflib.get_close_matches(text, [str(o) for o in options], n=1) if text else []
    return f" (did you mean '{hint[0]}'?)" if hint else ""


TOP_KEYS = tuple(k for k in keys_of(CONFIG) if k != "extends")
"""Keys of a config once its ``extends`` chain is merged."""


def load(
    path: str | os.PathLike[str],
    overrides: dict[str, Any] | None = None,
) -> JobConfig:
    """Read and validate a job config.

    Parameters
    ----------
    path
        The YAML file. Relative paths inside it are relative to its folder.
    overrides
        CLI values that replace config values after parsing: ``resolution``
        ``(W, H)``, ``spp``, ``variant``, ``frames`` (a frame spec string such as
        ``"1-24"`` or ``"1,5,9"``, 1-based), ``output`` (output root),
        ``export_meshes``.

    Returns
    -------
    JobConfig
        Frozen, fully checked; raises ``ConfigError`` listing every problem.
    """
    data, marks = _load_file(Path(path))
    return validate(data, marks, str(path), Path(path).resolve().parent, overrides or {})


def validate(
    data: Any,
    marks: dict[Path_, Mark],
    source: str,
    base_dir: Path,
    overrides: dict[str, Any],
) -> JobConfig:
    """Check parsed YAML data; see ``load``."""
    ck = _Checker(source, marks)
    top = ck.mapping(data, (), TOP_KEYS)
    if data is None or not isinstance(data, dict):
        if not ck.problems:
            ck.fail((), "the config is empty")
        raise ConfigError(ck.problems)

    for required in REQUIRED:
        # A data set samples its own expressions (pipeline.jobs.dataset).
        if required not in top and not (required == "expression" and "dataset" in top):
            ck.fail((), f"missing required key '{required}'")

    job = ck.name(top.get("job", "job"), ("job",)) or "job"

    head = ck.mapping(top.get("head"), ("head",), keys_of((CONFIG.fields or {})["head"]))
    asset = ""
    if "asset" in head:
        apath: Path_ = ("head", "asset")
        resolved = _path(ck, head["asset"], apath, ck.folder(apath, base_dir))
        if resolved is not None:
            if not _is_file(resolved / "asset.json"):
                ck.fail(apath, f"no head asset at {excerpt(str(resolved))} (asset.json missing)")
            asset = str(resolved)
    else:
        asset = str(default_head())
    person = _identity(ck, head.get("identity"), ("head", "identity"))

    zones = _zones(ck, top.get("zones"))
    mechanism_config = mechanisms.parse(ck, top.get("mechanisms"), ("mechanisms",))
    channels = tuple(z.name for z in zones) + mechanisms.channel_names(mechanism_config)
    dataset = _dataset(ck, top["dataset"]) if "dataset" in top else None
    if dataset is not None and "expression" not in top:
        mapping, poses = dataset.mapping, {NEUTRAL_POSE: Pose()}
        keyframes: tuple[Keyframe, ...] = (Keyframe(0.0, Pose(), NEUTRAL_POSE, "linear"),)
    else:
        mapping, poses, keyframes = _expression(ck, top.get("expression"), channels)
    envelopes = _envelopes(ck, top.get("expression"))
    expression_source = _source(ck, top.get("expression"), base_dir)
    life = _life(ck, top.get("expression"))
    fps, n_frames = _timeline(ck, top.get("timeline"), keyframes, expression_source)
    is_atlas = isinstance(top.get("expression"), dict) and "atlas" in top["expression"]
    if is_atlas:  # one frame per key, keys one second apart
        fps, n_frames = 1.0, len(keyframes)
    if dataset is not None:  # one "frame" per sample
        fps, n_frames = 1.0, dataset.samples
    camera = _camera(ck, top.get("camera"))
    render = _render(ck, top.get("render"), overrides)
    output = _outputs(ck, top.get("outputs"), base_dir, overrides)
    frame_indices = _frame_selection(ck, overrides.get("frames"), n_frames)

    if ck.problems:
        raise ConfigError(ck.problems)

    canonical = json.dumps(data, sort_keys=True, default=str)
    config_hash = hashlib.sha256(canonical.encode()).hexdigest()[:16]
    return JobConfig(
        source=source,
        job=job,
        asset=asset,
        zones=zones,
        mechanisms=mechanism_config,
        mapping=mapping,
        poses=poses,
        keyframes=keyframes,
        envelopes=envelopes,
        expression_source=expression_source,
        fps=fps,
        n_frames=n_frames,
        frame_indices=frame_indices,
        camera=camera,
        render=render,
        output=output,
        config_hash=config_hash,
        identity=person,
        life=life,
        is_atlas=is_atlas,
        dataset=dataset,
        marks=marks,
    )


def _identity(ck: _Checker, value: Any, path: Path_) -> identity.IdentityParams:
    """``head.identity``: ``identity.from_seed(seed)`` (or the base head) with the
    explicit fields replaced."""
    spec = ck.mapping(value, path, keys_of(IDENTITY))
    seed = ck.get(IDENTITY, spec, "seed", path) if "seed" in spec else None
    fields = {}
    for key in spec:
        if key != "seed" and key in (IDENTITY.fields or {}):
            number = ck.get(IDENTITY, spec, key, path)
            if number is not None:
                fields[key] = float(number)
    person = identity.from_seed(seed) if seed is not None else identity.BASE
    return dataclasses.replace(person, **fields)


def _zones(ck: _Checker, value: Any) -> tuple[ZoneConfig, ...]:
    zones = []
    for name, spec in ck.mapping(value, ("zones",)).items():
        path: Path_ = ("zones", name)
        if ck.name(name, path) is None:
            continue
        spec = ck.mapping(spec, path, keys_of(ZONE))
        feather = ck.get(ZONE, spec, "feather", path)
        shape = ck.get(ZONE, spec, "shape", path)
        group = spec.get("group")
        if group is not None and ck.name(group, path + ("group",)) is None:
            group = None
        x = up = depth = points = None
        if shape == "rectangle" and group is None:
            for key in ("x", "up", "depth"):
                if key not in spec:
                    ck.fail(path, f"a rectangle zone needs '{key}' (or a 'group')")
            x = ck.pair(spec["x"], path + ("x",)) if "x" in spec else None
            up = ck.pair(spec["up"], path + ("up",)) if "up" in spec else None
        if shape == "triangle":
            raw = spec.get("points")
            if not isinstance(raw, list) or len(raw) != 3:
                ck.fail(
                    path + ("points",),
                    "a triangle zone needs 'points': three [x, up] corners, root first",
                )
            else:
                corners = [
                    ck.pair(p, path + ("points", i), ordered=False) for i, p in enumerate(raw)
                ]
                if all(c is not None for c in corners):
                    (ax, ay), (bx, by), (cx, cy) = corners  # type: ignore[misc]
                    if abs((bx - ax) * (cy - ay) - (by - ay) * (cx - ax)) < 1e-12:
                        ck.fail(path + ("points",), "the triangle's corners are collinear")
                    else:
                        points = tuple(corners)  # type: ignore[arg-type]
        if "depth" in spec:
            depth = ck.pair(spec["depth"], path + ("depth",))
        elif group is None and shape is not None:
            ck.fail(path, "a zone needs a 'depth' range [z_min, z_max] (or a 'group')")
        if shape is not None:
            zones.append(
                ZoneConfig(
                    name,
                    shape,
                    x,
                    up,
                    depth,
                    points,
                    group,
                    feather=ZONE_FEATHER if feather is None else float(feather),
                    where=ck.where(path),
                )
            )
    return tuple(zones)


POSE_KEYS = keys_of(POSE)


@dataclass(frozen=True)
class Pose:
    """A whole face state: Action Unit intensities plus direct channel factors.

    ``aus`` keys are canonical AU keys (``AU12``, ``L12``, ``R12``, see ``pipeline.motion.facs``);
    an emotion preset is expanded into them here, AU overrides replace preset values.
    ``emotion`` is the label for the labels file (``happiness``, ``happiness+surprise``).
    """

    aus: dict[str, float] = field(default_factory=dict)
    channels: dict[str, float] = field(default_factory=dict)
    emotion: str | None = None


def _expression(
    ck: _Checker, value: Any, channels: tuple[str, ...]
) -> tuple[str, dict[str, Pose], tuple[Keyframe, ...]]:
    expr = ck.mapping(value, ("expression",), keys_of(EXPRESSION))
    mapping = ck.get(EXPRESSION, expr, "mapping", ("expression",)) or facs.DEFAULT_MAPPING
    poses: dict[str, Pose] = {NEUTRAL_POSE: Pose()}
    raw_poses = ck.mapping(expr.get("poses"), ("expression", "poses"))
    for pose_name, pose in raw_poses.items():
        path: Path_ = ("expression", "poses", pose_name)
        if ck.name(pose_name, path) is None:
            continue
        if pose_name == NEUTRAL_POSE:
            ck.fail(path, f"'{NEUTRAL_POSE}' is built in (every channel at 0)")
            continue
        poses[pose_name] = _pose(ck, ck.mapping(pose, path, keys_of(POSE)), path, channels, mapping)

    keyframes: list[Keyframe] = []
    raw_keys = expr.get("keyframes")
    kpath: Path_ = ("expression", "keyframes")
    if "atlas" in expr:
        if raw_keys is not None or "from" in expr or "envelopes" in expr:
            ck.fail(("expression", "atlas"), "'atlas' replaces 'keyframes', 'envelopes' and 'from'")
        return mapping, poses, _atlas(ck, expr["atlas"], ("expression", "atlas"))
    if "from" in expr and raw_keys is None:
        return mapping, poses, ()
    if ("envelopes" in expr or "life" in expr) and raw_keys is None:  # over a neutral face
        return mapping, poses, (Keyframe(0.0, Pose(), NEUTRAL_POSE, "linear"),)
    if "from" in expr:
        ck.fail(kpath, "give 'keyframes' or 'from', not both")
    if not isinstance(raw_keys, list) or not raw_keys:
        ck.fail(kpath, "expected a non-empty list of keyframes (or 'from: <file>')")
        return mapping, poses, ()
    for i, key in enumerate(raw_keys):
        path = kpath + (i,)
        key = ck.mapping(key, path, keys_of(KEYFRAME))
        time = ck.get(KEYFRAME, key, "time", path) if "time" in key else None
        if "time" not in key:
            ck.fail(path, "missing required key 'time' (seconds)")
        curve = ck.get(KEYFRAME, key, "curve", path) or "linear"
        pose_name = key.get("pose")
        if pose_name is not None and not isinstance(pose_name, str):
            ck.fail(path + ("pose",), f"expected a pose name, got {_kind(pose_name)}")
            pose_name = None
        inline = {k: v for k, v in key.items() if k in POSE_KEYS}
        pose = _pose(ck, inline, path, channels, mapping)
        if pose_name is not None:
            if pose_name not in poses:
                ck.fail(
                    path + ("pose",),
                    f"unknown pose {excerpt(pose_name)}{_hint(pose_name, poses)}; "
                    f"defined: {', '.join(poses)}",
                )
            else:
                base = poses[pose_name]
                pose = Pose(
                    {**base.aus, **pose.aus},
                    {**base.channels, **pose.channels},
                    pose.emotion
                    or base.emotion
                    or (None if pose_name == NEUTRAL_POSE else pose_name),
                )
        elif not inline:
            ck.fail(path, "a keyframe needs a 'pose' or pose keys (emotion, aus, channels)")
        if time is not None:
            if keyframes and time <= keyframes[-1].time:
                ck.fail(
                    path + ("time",), f"times must increase (previous key at {keyframes[-1].time})"
                )
            keyframes.append(Keyframe(float(time), pose, pose_name, curve, where=ck.where(path)))
    return mapping, poses, tuple(keyframes)


ENVELOPE_KEYS = keys_of(ENVELOPE)


@dataclass(frozen=True)
class Envelope:
    """A FACS-style AU event (as FACSHuman's .fani holds): 0 until ``onset``, rising to
    ``peak`` at ``apex_start``, held until ``apex_end``, back to 0 at ``offset``.
    Times in seconds; ``curve`` shapes both ramps (``linear`` or ``smoothstep``)."""

    au: str
    onset: float
    apex_start: float
    apex_end: float
    offset: float
    peak: float
    curve: str = "linear"
    where: str = ""


def _envelopes(ck: _Checker, value: Any) -> tuple[Envelope, ...]:
    expr = value if isinstance(value, dict) else {}
    path: Path_ = ("expression", "envelopes")
    raw = expr.get("envelopes")
    if raw is None:
        return ()
    if not isinstance(raw, list) or not raw:
        ck.fail(path, "expected a list of {au, onset, apex_start, apex_end, offset, peak}")
        return ()
    out = []
    for i, item in enumerate(raw):
        epath = path + (i,)
        spec = ck.mapping(item, epath, keys_of(ENVELOPE))
        missing = [k for k in ENVELOPE_KEYS[:5] if k not in spec]
        if missing:
            ck.fail(epath, f"missing {', '.join(missing)}")
            continue
        key, peak = _au_key(ck, spec["au"], epath), _amount(ck, spec.get("peak", 1.0), epath)
        if key is None or peak is None:
            continue
        au = str(key)
        times = [ck.get(ENVELOPE, spec, k, epath) for k in ENVELOPE_KEYS[1:5]]
        if any(t is None for t in times):
            continue
        if any(b < a for a, b in zip(times, times[1:], strict=False)):
            ck.fail(epath, "need onset <= apex_start <= apex_end <= offset")
            continue
        curve = ck.get(ENVELOPE, spec, "curve", epath)
        out.append(
            Envelope(
                au,
                *map(float, times),
                float(peak),
                curve or "linear",  # type: ignore[arg-type]
                where=ck.where(epath),
            )
        )
    return tuple(out)


def _atlas(ck: _Checker, value: Any, path: Path_) -> tuple[Keyframe, ...]:
    """An AU atlas: frame 1 neutral, then one frame per Action Unit at ``intensity``.

    ``aus`` (default: the whole catalogue) lists AU keys; an AU that needs a side
    (Wink) is shown on the subject's left. Keys sit one second apart with ``step``
    curves and the job runs at 1 fps with one frame per key, whatever ``timeline`` says.
    """
    table = (EXPRESSION.fields or {})["atlas"].options[1]
    spec = ck.mapping(value if value is not True else {}, path, keys_of(table))
    amount = ck.get(table, spec, "intensity", path) or 0.0
    raw = spec.get("aus")
    if raw is None:
        raw = [f"L{n}" if facs.ACTION_UNITS[n].needs_side else str(n) for n in facs.AU_NUMBERS]
    elif not isinstance(raw, list) or not raw:
        ck.fail(path + ("aus",), "expected a list of AU keys such as [1, 2, L12]")
        return ()
    keys = [Keyframe(0.0, Pose(emotion="neutral"), NEUTRAL_POSE, "step")]
    for i, item in enumerate(raw):
        key = _au_key(ck, item, path + ("aus", i))
        if key is None:
            continue
        label = f"{key} {key.unit.name}"
        keys.append(
            Keyframe(
                float(len(keys)),
                Pose(aus={str(key): float(amount)}, emotion=label),
                None,
                "step",
                where=ck.where(path + ("aus", i)),
            )
        )
    return tuple(keys)


def _life(ck: _Checker, value: Any) -> LifeConfig | None:
    """``expression.life``: ``true`` (every part) or a mapping of parts and a seed."""
    expr = value if isinstance(value, dict) else {}
    if "life" not in expr:
        return None
    path: Path_ = ("expression", "life")
    if "atlas" in expr:
        ck.fail(path, "'life' does not go with 'atlas' (one still frame per AU)")
        return None
    raw = expr["life"]
    if raw is True:
        return LifeConfig()
    spec = ck.mapping(raw, path, keys_of(LIFE))
    parts = {key: ck.get(LIFE, spec, key, path) for key in keys_of(LIFE)}
    if any(v is None for v in parts.values()):
        return None
    return LifeConfig(**parts)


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


@dataclass(frozen=True)
class ExpressionSource:
    """An expression read from another tool's file (``pipeline.motion.importers``)."""

    path: str
    options: dict[str, Any]
    where: str = ""


def _source(ck: _Checker, value: Any, base_dir: Path) -> ExpressionSource | None:
    """``expression.from``: the file is read here, so that a bad one is a config error
    found before any work (the runner reads it again when it plans the frames)."""
    expr = value if isinstance(value, dict) else {}
    if "from" not in expr:
        if "options" in expr:
            ck.fail(("expression", "options"), "'options' goes with 'from'")
        return None
    path: Path_ = ("expression", "from")
    resolved = _path(ck, expr["from"], path, ck.folder(path, base_dir))
    if resolved is None:
        return None
    suffix = resolved.suffix.lower()
    if suffix not in SOURCE_OPTIONS:
        ck.fail(
            path,
            f"unknown expression source {excerpt(suffix)} (known: {', '.join(SOURCE_OPTIONS)})",
        )
        return None
    if not _is_file(resolved):
        missing = "not a regular file" if _exists(resolved) else "no such file"
        ck.fail(path, f"{missing}: {excerpt(str(resolved))}")
        return None
    opath: Path_ = ("expression", "options")
    options = dict(ck.mapping(expr.get("options"), opath, SOURCE_OPTIONS[suffix]))
    n_problems = len(ck.problems)
    if suffix == ".fani" and "clip_seconds" not in options:
        ck.fail(opath, "a .fani source needs 'clip_seconds' (the clip length)")
    table = (EXPRESSION.fields or {})["options"]
    for key in options:
        ck.get(table, options, key, opath)
    if len(ck.problems) == n_problems:
        from pipeline.motion import importers

        try:
            importers.load_track(resolved, modelled=facs.AU_NUMBERS, **options)
        except (importers.TrackFileError, ValueError) as exc:
            ck.fail(path, str(exc))
    return ExpressionSource(str(resolved), options, where=ck.where(path))


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except (OSError, ValueError):
        return False


def _is_file(path: Path) -> bool:
    """``path.is_file()``, false instead of an error for a name the system refuses."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


def _au_key(ck: _Checker, value: Any, path: Path_) -> facs.AUKey | None:
    try:
        return facs.parse_au(value)
    except (ValueError, OverflowError) as exc:
        ck.fail(path, str(exc))
        return None


def _amount(ck: _Checker, value: Any, path: Path_) -> float | None:
    """An AU intensity: a number in [0, 1] or a FACS letter."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        number = ck.number(value, path, 0.0, 1.0)
        return None if number is None else float(number)
    try:
        return facs.intensity(value)
    except ValueError as exc:
        ck.fail(path, str(exc))
        return None


def _emotion_name(ck: _Checker, value: Any, path: Path_) -> str | None:
    if not isinstance(value, str) or value not in facs.EMOTIONS:
        hint = _hint(value.lower() if isinstance(value, str) else value, facs.EMOTIONS)
        ck.fail(path, f"unknown emotion {excerpt(value)}{hint}; valid: {', '.join(facs.EMOTIONS)}")
        return None
    return value


def _au_amounts(ck: _Checker, value: Any, path: Path_) -> dict[str, float]:
    """An ``aus:`` mapping checked: canonical AU key -> intensity; bad entries are problems."""
    out: dict[str, float] = {}
    for raw_key, amount in ck.mapping(value, path).items():
        key = _au_key(ck, raw_key, path + (raw_key,))
        number = _amount(ck, amount, path + (raw_key,)) if key is not None else None
        if key is not None and number is not None:
            out[str(key)] = number
    return out


def _pose(
    ck: _Checker, spec: dict[str, Any], path: Path_, channels: tuple[str, ...], mapping: str
) -> Pose:
    """Validate one pose's keys: emotion (+ intensity, blend), aus, channels."""
    aus: dict[str, float] = {}
    label = None
    if "emotion" in spec:
        emotion = _emotion_name(ck, spec["emotion"], path + ("emotion",))
        scale = ck.get(POSE, spec, "intensity", path)
        if emotion is not None and scale is not None:
            preset = facs.emotion_aus(emotion, mapping, float(scale))
            label = emotion
            if "blend" in spec:
                table = _POSE_FIELDS["blend"]
                blend = ck.mapping(spec["blend"], path + ("blend",), keys_of(table))
                other = _emotion_name(ck, blend.get("with"), path + ("blend", "with"))
                weight = ck.get(table, blend, "weight", path + ("blend",))
                if other is not None and weight is not None:
                    preset = facs.blend(
                        preset, facs.emotion_aus(other, mapping, float(scale)), float(weight)
                    )
                    label = f"{emotion}+{other}"
            aus.update({str(k): float(v) for k, v in preset.items()})
    else:
        for key in ("intensity", "blend"):
            if key in spec:
                ck.fail(path + (key,), f"'{key}' goes with 'emotion'")
    aus.update(_au_amounts(ck, spec.get("aus"), path + ("aus",)))
    values: dict[str, float] = {}
    for channel, amount in ck.mapping(spec.get("channels"), path + ("channels",), channels).items():
        number = ck.check(_UNIT, amount, path + ("channels", channel))
        if channel in channels and number is not None:
            values[channel] = float(number)
    return Pose(aus, values, label)


def _timeline(
    ck: _Checker, value: Any, keyframes: tuple[Keyframe, ...], source: ExpressionSource | None
) -> tuple[float, int]:
    path: Path_ = ("timeline",)
    spec = ck.mapping(value, path, keys_of(TIMELINE))
    fps = ck.get(TIMELINE, spec, "fps", path) or 24.0
    if "frames" in spec and "duration" in spec:
        ck.fail(path, "give 'frames' or 'duration', not both")
    if source is not None and "frames" not in spec and "duration" not in spec:
        seconds = source.options.get("clip_seconds")
        if isinstance(seconds, int | float) and not isinstance(seconds, bool):
            return float(fps), _frame_count(ck, seconds, fps, path)
        ck.fail(path, "an imported expression needs 'frames' or 'duration'")
        return float(fps), 1
    if "frames" in spec:
        n_frames = ck.get(TIMELINE, spec, "frames", path)
    else:
        end = keyframes[-1].time if keyframes else 0.0
        duration = ck.get(TIMELINE, {"duration": end, **spec}, "duration", path)
        n_frames = None if duration is None else _frame_count(ck, duration, fps, path)
    return float(fps), int(n_frames or 1)


def _frame_count(ck: _Checker, seconds: float, fps: float, path: Path_) -> int:
    """Frames of ``seconds`` at ``fps``, both ends included; at most ``MAX_FRAMES``."""
    n_frames = int(round(min(seconds * fps, MAX_FRAMES))) + 1
    if n_frames > MAX_FRAMES:
        ck.fail(
            path,
            f"{seconds:g} s at {fps:g} fps is more than {MAX_FRAMES} frames; split the job",
        )
        return 1
    return n_frames


def _camera(ck: _Checker, value: Any) -> CameraConfig:
    path: Path_ = ("camera",)
    spec = ck.mapping(value, path, keys_of(CAMERA))
    d = CameraConfig()
    fit_face = ck.get(CAMERA, spec, "fit_face", path) if "fit_face" in spec else None
    target = d.target
    if "target" in spec:
        raw = spec["target"]
        if not isinstance(raw, list) or len(raw) != 3:
            ck.fail(path + ("target",), "expected [x, y, z] in metres")
        else:
            nums = [ck.check(_COORD, v, path + ("target", i)) for i, v in enumerate(raw)]
            if all(n is not None for n in nums):
                target = tuple(float(n) for n in nums)  # type: ignore[assignment]

    def number(key: str) -> float:
        found = ck.get(CAMERA, spec, key, path)
        return float(getattr(d, key) if found is None else found)

    return CameraConfig(
        fov=number("fov"),
        distance=number("distance"),
        yaw=number("yaw"),
        pitch=number("pitch"),
        target=target,
        turntable=number("turntable"),
        fit_face=None if fit_face is None else float(fit_face),
    )


def _render(ck: _Checker, value: Any, overrides: dict[str, Any]) -> RenderConfig:
    path: Path_ = ("render",)
    spec = dict(ck.mapping(value, path, keys_of(RENDER)))
    d = RenderConfig()
    if "quality" in spec or "quality" in overrides:
        quality = ck.check(
            (RENDER.fields or {})["quality"],
            overrides.get("quality", spec.get("quality")),
            path + ("quality",),
        )
        preset = QUALITY_PRESETS.get(quality or "", {})
        # A preset named on the command line beats the file's keys; one named in the file
        # is a default that the file's own keys refine. CLI flags beat both.
        spec = {**spec, **preset} if "quality" in overrides else {**preset, **spec}
    # CLI flags replace the file's values before the checks.
    spec.update({k: v for k, v in overrides.items() if k in RENDER.fields and k != "quality"})  # type: ignore[operator]
    resolution = d.resolution
    raw = spec.get("resolution", list(d.resolution))
    if not isinstance(raw, list | tuple) or len(raw) != 2:
        ck.fail(path + ("resolution",), "expected [width, height] in pixels")
    else:
        item = (RENDER.fields or {})["resolution"].item
        wh = [ck.check(item, v, path + ("resolution", i)) for i, v in enumerate(raw)]  # type: ignore[arg-type]
        if all(v is not None for v in wh):
            resolution = (int(wh[0]), int(wh[1]))  # type: ignore[arg-type]
    background = d.background
    if "background" in spec:
        raw = spec["background"]
        if not isinstance(raw, list) or len(raw) != 3:
            ck.fail(path + ("background",), "expected linear [r, g, b] in [0, 1]")
        else:
            rgb = [ck.check(_UNIT, v, path + ("background", i)) for i, v in enumerate(raw)]
            if all(v is not None for v in rgb):
                background = tuple(float(v) for v in rgb)  # type: ignore[assignment]

    def field(key: str) -> Any:
        found = ck.get(RENDER, spec, key, path)
        return getattr(d, key) if found is None else found

    return RenderConfig(
        resolution=resolution,
        spp=int(field("spp")),
        variant=field("variant"),
        seed=int(field("seed")),
        max_depth=int(field("max_depth")),
        lighting=field("lighting"),
        background=background,
        mode=field("mode"),
        denoise=bool(field("denoise")),
    )


def _outputs(ck: _Checker, value: Any, base_dir: Path, overrides: dict[str, Any]) -> OutputConfig:
    path: Path_ = ("outputs",)
    spec = ck.mapping(value, path, keys_of(OUTPUTS))
    if overrides.get("output"):
        root = str(_path(ck, overrides["output"], path + ("root",), Path.cwd(), folder=True) or "")
    elif "root" in spec:
        folder = ck.folder(path + ("root",), base_dir)
        root = str(_path(ck, spec["root"], path + ("root",), folder, folder=True) or "")
    else:
        root = str((Path.cwd() / "outputs").resolve())
    kinds = spec.get("kinds", list(OUTPUT_KINDS))
    if not isinstance(kinds, list) or not kinds:
        ck.fail(path + ("kinds",), f"expected a list of writers from {', '.join(OUTPUT_KINDS)}")
        kinds = list(OUTPUT_KINDS)
    kind = (OUTPUTS.fields or {})["kinds"].item
    kinds = [k for i, k in enumerate(kinds) if ck.check(kind, k, path + ("kinds", i))]  # type: ignore[arg-type]
    spec = {**spec, **({"export_meshes": True} if overrides.get("export_meshes") else {})}

    def field(key: str) -> Any:
        found = ck.get(OUTPUTS, spec, key, path)
        return getattr(OutputConfig, key) if found is None else found

    return OutputConfig(
        root=root,
        kinds=tuple(dict.fromkeys(kinds)),
        jpg_quality=int(field("jpg_quality")),
        exr_half=bool(field("exr_half")),
        export_meshes=bool(field("export_meshes")),
    )


def _dataset(ck: _Checker, value: Any) -> DatasetConfig | None:
    path: Path_ = ("dataset",)
    spec = ck.mapping(value, path, keys_of(DATASET))
    if "samples" not in spec:
        ck.fail(path, "a data set needs 'samples': how many images")
    fields = DATASET.fields or {}

    def ranged(section: dict[str, Any], sub: Spec, key: str, where: Path_) -> tuple[float, float]:
        item = (sub.fields or {})[key]
        raw = section.get(key, item.default)
        if not isinstance(raw, list) or len(raw) != 2:
            ck.fail(where + (key,), f"expected [lo, hi], got {_kind(raw)}")
            return (0.0, 0.0)
        lo, hi = (ck.check(item.item, v, where + (key, i)) for i, v in enumerate(raw))  # type: ignore[arg-type]
        if lo is None or hi is None:
            return (0.0, 0.0)
        if lo > hi:
            ck.fail(where + (key,), f"lo {lo} must not exceed hi {hi}")
        return (float(lo), float(hi))

    def sub(key: str) -> tuple[dict[str, Any], Spec, Path_]:
        return (
            ck.mapping(spec.get(key), path + (key,), keys_of(fields[key])),
            fields[key],
            path + (key,),
        )

    top_ranges = _section(intensity=fields["intensity"])
    head, head_spec, head_path = sub("head")
    gaze, gaze_spec, gaze_path = sub("gaze")
    cam, cam_spec, cam_path = sub("camera")
    light, light_spec, light_path = sub("lighting")

    emotions = _D.emotions
    if "emotions" in spec:
        raw = ck.mapping(spec["emotions"], path + ("emotions",))
        picked = []
        for name, weight in raw.items():
            epath = path + ("emotions", name)
            if ck.choice(name, epath, DATASET_EMOTIONS) is not None:
                w = ck.check(fields["emotions"].item, weight, epath)  # type: ignore[arg-type]
                if w is not None:
                    picked.append((name, float(w)))
        if raw and not any(w > 0 for _, w in picked) and len(picked) == len(raw):
            ck.fail(path + ("emotions",), "at least one emotion needs a weight above 0")
        emotions = tuple(picked) or emotions

    mapping = ck.get(DATASET, spec, "mapping", path) or _D.mapping
    presets = []
    preset_fields = fields["presets"].item
    for name, entry in ck.mapping(spec.get("presets"), path + ("presets",)).items():
        epath = path + ("presets", name)
        entry = ck.mapping(entry, epath, keys_of(preset_fields))  # type: ignore[arg-type]
        if ck.choice(name, epath, facs.EMOTIONS) is None:
            continue
        own = mapping
        if "mapping" in entry:
            own = ck.get(preset_fields, entry, "mapping", epath) or mapping  # type: ignore[arg-type]
        added = _au_amounts(ck, entry.get("aus"), epath + ("aus",))
        presets.append((name, own, tuple(added.items())))

    def choices(raw: Any, item: Spec, where: Path_, default: tuple[str, ...]) -> tuple[str, ...]:
        if raw is None:
            return default
        if not isinstance(raw, list) or not raw:
            ck.fail(where, f"expected a non-empty list of {', '.join(item.options)}")
            return default
        got = [ck.check(item, v, where + (i,)) for i, v in enumerate(raw)]
        return tuple(dict.fromkeys(g for g in got if g is not None)) or default

    def value(key: str) -> Any:
        found = ck.get(DATASET, spec, key, path)
        return getattr(_D, key) if found is None else found

    samples = ck.get(DATASET, spec, "samples", path) if "samples" in spec else None
    return DatasetConfig(
        samples=int(samples or 1),
        seed=int(value("seed")),
        identities=int(value("identities")),
        mapping=mapping,
        emotions=emotions,
        presets=tuple(presets),
        intensity=ranged(spec, top_ranges, "intensity", path),
        au_jitter=float(value("au_jitter")),
        au_dropout=float(value("au_dropout")),
        head_yaw=ranged(head, head_spec, "yaw", head_path),
        head_pitch=ranged(head, head_spec, "pitch", head_path),
        head_roll=ranged(head, head_spec, "roll", head_path),
        gaze_yaw=ranged(gaze, gaze_spec, "yaw", gaze_path),
        gaze_pitch=ranged(gaze, gaze_spec, "pitch", gaze_path),
        camera_distance=ranged(cam, cam_spec, "distance", cam_path),
        camera_yaw=ranged(cam, cam_spec, "yaw", cam_path),
        camera_pitch=ranged(cam, cam_spec, "pitch", cam_path),
        lighting=choices(
            light.get("presets"),
            (light_spec.fields or {})["presets"].item,  # type: ignore[arg-type]
            light_path + ("presets",),
            _D.lighting,
        ),
        light_rotation=ranged(light, light_spec, "rotation", light_path),
        modes=choices(spec.get("modes"), fields["modes"].item, path + ("modes",), _D.modes),  # type: ignore[arg-type]
        val_fraction=float(value("val_fraction")),
        segmentation=bool(value("segmentation")),
    )


def _path(ck: _Checker, value: Any, path: Path_, base: Path, folder: bool = False) -> Path | None:
    """``value`` as an absolute path (a relative one starts at ``base``), or
    None and a problem: not text, a NUL byte, a symlink loop, a name longer than the
    file system takes, or (``folder=True``) an existing file where a folder belongs."""
    if not isinstance(value, str) or not value:
        ck.fail(path, f"expected a path, got {_kind(value)}")
        return None
    try:
        if "\0" in value:
            raise ValueError("a NUL byte in the path")
        resolved = (base / value).resolve()
        too_long = [p for p in resolved.parts if len(os.fsencode(p)) > 255]
        if too_long or len(os.fsencode(str(resolved))) > 4095:
            raise ValueError("a file or folder name is longer than 255 bytes")
        if folder and resolved.exists() and not resolved.is_dir():
            raise ValueError(f"{excerpt(str(resolved))} is a file, not a folder")
    except (OSError, ValueError, RuntimeError) as exc:  # RuntimeError: a symlink loop
        ck.fail(path, f"cannot use {excerpt(value)} as a path: {exc}")
        return None
    return resolved


def parse_frame_spec(spec: str, n_frames: int) -> tuple[int, ...]:
    """Turn a 1-based frame spec (``"1-24"``, ``"1,5,9"``, ``"3-"``) into sorted 0-based indices.

    Raises ``ValueError`` with a short reason for a malformed or out-of-range spec.
    """
    picked: set[int] = set()
    for part in spec.split(","):
        part = part.strip()
        if not part:
            raise ValueError("empty item")
        if "-" in part:
            lo_text, hi_text = part.split("-", 1)
            lo = int(lo_text) if lo_text else 1
            hi = int(hi_text) if hi_text else n_frames
        else:
            lo = hi = int(part)
        if lo < 1 or hi > n_frames or lo > hi:
            raise ValueError(f"'{part}' is outside 1-{n_frames}")
        picked.update(range(lo - 1, hi))
    return tuple(sorted(picked))


def _frame_selection(ck: _Checker, spec: Any, n_frames: int) -> tuple[int, ...]:
    if spec is None:
        return tuple(range(n_frames))
    try:
        return parse_frame_spec(str(spec), n_frames)
    except ValueError as exc:
        ck.problems.append(f"--frames {spec!r}: {exc}")
        return ()


# --------------------------------------------------------------------------- JSON Schema

SCHEMA_FILE = Path(__file__).resolve().parents[2] / "configs" / "mimika.schema.json"
"""The schema as committed for editors (``run-pipeline --print-schema`` writes it)."""
SCHEMA_HEADER = "# yaml-language-server: $schema="
"""First line of every shipped config, followed by the schema file's relative path."""


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a config file, made from ``CONFIG``.

    It requires no key: a file may be a base that others ``extends`` (``REQUIRED``
    holds once the chain is merged). The schema accepts every config the validator
    accepts; rules across keys (a rectangle's ranges, increasing key times, known
    channel names, files on disk) stay with the validator.
    """
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "Mimika job config",
        **_schema(CONFIG),
        "type": "object",
    }


def _schema(spec: Spec) -> dict[str, Any]:
    out: dict[str, Any] = {"description": spec.doc} if spec.doc else {}
    kind = spec.kind
    if kind in ("number", "integer"):
        out["type"] = kind
        if spec.lo is not None:
            out["minimum"] = spec.lo
        if spec.hi is not None:
            out["maximum"] = spec.hi
    elif kind == "choice":
        out["enum"] = list(spec.options)
    elif kind == "bool":
        out["type"] = "boolean"
    elif kind == "name":
        out.update(type="string", pattern=_NAME_PATTERN)
    elif kind == "text":
        out["type"] = "string"
        if spec.pattern:
            out["pattern"] = spec.pattern
    elif kind == "list":
        out.update(type="array", items=_schema(spec.item))  # type: ignore[arg-type]
        if spec.length is not None:
            out.update(minItems=spec.length, maxItems=spec.length)
        elif spec.lo is not None:
            out["minItems"] = int(spec.lo)
    elif kind == "section":
        out.update(
            type=["object", "null"],
            properties={k: _schema(v) for k, v in (spec.fields or {}).items()},
            additionalProperties=False,
        )
    elif kind == "entries":
        out.update(type=["object", "null"], additionalProperties=_schema(spec.item))  # type: ignore[arg-type]
        if spec.pattern:
            out["propertyNames"] = {"pattern": spec.pattern}
    elif kind == "any_of":
        out["anyOf"] = [_schema(o) for o in spec.options]
    elif kind == "const":
        out["const"] = spec.default
    elif kind != "anything":
        raise ValueError(f"no schema for spec kind {kind!r}")
    if spec.default is not None and kind != "const":
        out["default"] = spec.default
    return out

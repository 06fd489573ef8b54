"""Load a job's YAML, validate all of it in one pass, and return a frozen ``JobConfig``.

Every value keeps the place it came from, so that any later stage can report
``file:line:col: key.path: message`` (see ``JobConfig.where``). Unknown keys are
errors with a close-match hint. Nothing here imports Dr.Jit or Mitsuba: a config
is checked completely before any work starts.

Minimal config::

    job: happiness
    head: {asset: ../assets/head}
    zones:                              # the seed's zones (section 1.6), head space, metres
      brow_left: {shape: rectangle, x: [0.012, 0.055], up: [0.022, 0.05], depth: [0.06, 0.14]}
    mechanisms: {preset: default}       # muscles, jaw, eyelids (config_rig.py)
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

import difflib
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from pipeline import config_rig, facs
from pipeline.errors import ConfigError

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
    packaged = Path(__file__).resolve().parent / "_head"
    if (packaged / "asset.json").is_file():
        return packaged
    return Path(__file__).resolve().parents[1] / "assets" / "head"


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
    "preview": {"spp": 16, "denoise": True},
    "final": {"spp": 64, "denoise": True},
}
"""``render.quality``: named settings defined by the error they reach. Targets, as RMSE
of linear RGB over head pixels against a 512-spp reference at 512x512 (measured by
``benchmarks/bench_render.py``, which checks them): preview <= 0.02, final <= 0.01.
Explicit ``spp``/``denoise`` keys (or CLI flags) override the preset's."""
QUALITY_TARGETS = {"preview": 0.02, "final": 0.01}


@dataclass(frozen=True)
class RenderConfig:
    """Film, sampler and integrator settings; see DESIGN.md "Sampling efficiency"."""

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


@dataclass(frozen=True)
class JobConfig:
    """A validated job. ``source`` is the YAML path; ``config_hash`` is over its
    normalised content (not its formatting)."""

    source: str
    job: str
    asset: str
    zones: tuple[ZoneConfig, ...]
    mechanisms: config_rig.MechanismsConfig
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
    is_atlas: bool = False
    marks: dict[Path_, Mark] = field(default_factory=dict, repr=False, compare=False)

    def where(self, *path: str | int) -> str:
        """``file:line:col: key.path`` for a config key, for errors raised downstream."""
        return _where(self.source, self.marks, tuple(path))


# --------------------------------------------------------------------------- YAML with marks


class _Loader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys (a silent overwrite hides typos)."""


def _load_with_marks(text: str, source: str) -> tuple[Any, dict[Path_, Mark]]:
    """Parse YAML, returning plain data and a map key path -> (line, col), 1-based."""
    try:
        root = yaml.compose(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        if mark is not None:
            raise ConfigError(
                [f"{source}:{mark.line + 1}:{mark.column + 1}: malformed YAML: {problem}"]
            ) from None
        raise ConfigError([f"{source}: malformed YAML: {problem}"]) from None
    marks: dict[Path_, Mark] = {}
    problems: list[str] = []

    def build(node: yaml.Node, path: Path_) -> Any:
        marks[path] = (source, node.start_mark.line + 1, node.start_mark.column + 1)
        if isinstance(node, yaml.MappingNode):
            out: dict[Any, Any] = {}
            for key_node, value_node in node.value:
                key = key_node.value if isinstance(key_node, yaml.ScalarNode) else str(key_node)
                if key in out:
                    line, col = key_node.start_mark.line + 1, key_node.start_mark.column + 1
                    dotted = _dotted(path + (key,))
                    problems.append(f"{source}:{line}:{col}: {dotted}: duplicate key")
                out[key] = build(value_node, path + (key,))
            return out
        if isinstance(node, yaml.SequenceNode):
            return [build(child, path + (i,)) for i, child in enumerate(node.value)]
        return _scalar(node)

    data = build(root, ()) if root is not None else None
    if problems:
        raise ConfigError(problems)
    return data, marks


def _scalar(node: yaml.ScalarNode) -> Any:
    """Resolve one scalar with SafeLoader's implicit tags (int, float, bool, null, str)."""
    loader = _Loader("")
    try:
        return loader.construct_object(node, deep=True)
    finally:
        loader.dispose()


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


def _load_file(path: Path, chain: tuple[Path, ...] = ()) -> tuple[Any, dict[Path_, Mark]]:
    """Parse one config file and, through ``extends: other.yaml``, the files it builds on.

    The child's mappings merge into the parent's key by key; a list or a scalar
    replaces the parent's whole. Every value keeps the file it came from, so errors
    and relative paths refer to the file that wrote them.
    """
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        where = f"{chain[-1]}: extends" if chain else source
        raise ConfigError([f"{where}: config file not found: {source}"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError([f"{source}: cannot read config: {exc}"]) from None
    data, marks = _load_with_marks(text, source)
    if not isinstance(data, dict) or "extends" not in data:
        return data, marks
    parent_ref = data.pop("extends")
    line = marks[("extends",)]
    if not isinstance(parent_ref, str):
        raise ConfigError([f"{source}:{line[1]}:{line[2]}: extends: expected a file path"])
    parent = (path.parent / parent_ref).resolve()
    if parent in chain or parent == path.resolve() or len(chain) >= MAX_EXTENDS:
        raise ConfigError([f"{source}:{line[1]}:{line[2]}: extends: cycle or chain too long"])
    base, base_marks = _load_file(parent, chain + (path.resolve(),))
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


# --------------------------------------------------------------------------- validation


class _Checker:
    """Collects every problem of one config, each with its position."""

    def __init__(self, source: str, marks: dict[Path_, Mark]):
        self.source = source
        self.marks = marks
        self.problems: list[str] = []

    def fail(self, path: Path_, message: str) -> None:
        self.problems.append(f"{_where(self.source, self.marks, path)}: {message}")

    def where(self, path: Path_) -> str:
        return _where(self.source, self.marks, path)

    def folder(self, path: Path_, default: Path) -> Path:
        """Folder of the file that wrote ``path``: relative paths there are relative to it."""
        mark = self.marks.get(path)
        return Path(mark[0]).resolve().parent if mark else default

    def mapping(self, value: Any, path: Path_, allowed: tuple[str, ...]) -> dict[str, Any]:
        if value is None:
            return {}
        if not isinstance(value, dict):
            self.fail(path, f"expected a mapping, got {_kind(value)}")
            return {}
        for key in value:
            if key not in allowed:
                hint = difflib.get_close_matches(str(key), allowed, n=1)
                extra = (
                    f" (did you mean '{hint[0]}'?)" if hint else f" (allowed: {', '.join(allowed)})"
                )
                self.fail(path + (key,), f"unknown key '{key}'{extra}")
        return value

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
            self.fail(path, f"expected an integer, got {value!r}")
            return None
        if value != value or value in (float("inf"), float("-inf")):
            self.fail(path, f"expected a finite number, got {value!r}")
            return None
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            self.fail(path, f"{value!r} is out of range [{lo}, {hi}]")
            return None
        return value

    def choice(self, value: Any, path: Path_, options: tuple[str, ...]) -> str | None:
        if not isinstance(value, str) or value not in options:
            hint = difflib.get_close_matches(str(value), options, n=1)
            extra = f" (did you mean '{hint[0]}'?)" if hint else ""
            self.fail(path, f"{value!r} is not one of {', '.join(options)}{extra}")
            return None
        return value

    def pair(self, value: Any, path: Path_, ordered: bool = True) -> tuple[float, float] | None:
        if not isinstance(value, list) or len(value) != 2:
            self.fail(path, f"expected [min, max], got {_kind(value)}")
            return None
        lo, hi = (self.number(v, path + (i,)) for i, v in enumerate(value))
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
            and value
            and not value.startswith(".")
            and all(c.isascii() and (c.isalnum() or c in "_-.") for c in value)
        )
        if not ok:
            self.fail(
                path,
                f"expected a name of letters, digits, '_', '-', '.' (not first), got {value!r}",
            )
            return None
        return value


def _kind(value: Any) -> str:
    return {dict: "a mapping", list: "a list", str: "a string", type(None): "nothing"}.get(
        type(value), f"{type(value).__name__} {value!r}"
    )


TOP_KEYS = (
    "job",
    "head",
    "zones",
    "mechanisms",
    "expression",
    "timeline",
    "camera",
    "render",
    "outputs",
)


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

    for required in ("job", "expression"):  # no head.asset: default_head()
        if required not in top:
            ck.fail((), f"missing required key '{required}'")

    job = ck.name(top.get("job", "job"), ("job",)) or "job"

    head = ck.mapping(top.get("head"), ("head",), ("asset",))
    asset = ""
    if "asset" in head:
        if not isinstance(head["asset"], str):
            ck.fail(("head", "asset"), f"expected a path, got {_kind(head['asset'])}")
        else:
            resolved = (ck.folder(("head", "asset"), base_dir) / head["asset"]).resolve()
            if not (resolved / "asset.json").is_file():
                ck.fail(("head", "asset"), f"no head asset at {resolved} (asset.json missing)")
            asset = str(resolved)
    else:
        asset = str(default_head())

    zones = _zones(ck, top.get("zones"))
    mechanisms = config_rig.parse(ck, top.get("mechanisms"), ("mechanisms",))
    channels = tuple(z.name for z in zones) + config_rig.channel_names(mechanisms)
    mapping, poses, keyframes = _expression(ck, top.get("expression"), channels)
    envelopes = _envelopes(ck, top.get("expression"))
    expression_source = _source(ck, top.get("expression"), base_dir)
    fps, n_frames = _timeline(ck, top.get("timeline"), keyframes, expression_source)
    is_atlas = isinstance(top.get("expression"), dict) and "atlas" in top["expression"]
    if is_atlas:  # one frame per key, keys one second apart
        fps, n_frames = 1.0, len(keyframes)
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
        mechanisms=mechanisms,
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
        is_atlas=is_atlas,
        marks=marks,
    )


def _zones(ck: _Checker, value: Any) -> tuple[ZoneConfig, ...]:
    zones = []
    for name, spec in ck.mapping(value, ("zones",), tuple(value or ())).items():
        path: Path_ = ("zones", name)
        if ck.name(name, path) is None:
            continue
        spec = ck.mapping(spec, path, ("shape", "x", "up", "depth", "points", "group", "feather"))
        feather = ck.number(spec.get("feather", ZONE_FEATHER), path + ("feather",), lo=0.0, hi=0.05)
        shape = ck.choice(spec.get("shape"), path + ("shape",), ZONE_SHAPES)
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


POSE_KEYS = ("emotion", "intensity", "blend", "aus", "channels")


@dataclass(frozen=True)
class Pose:
    """A whole face state: Action Unit intensities plus direct channel factors.

    ``aus`` keys are canonical AU keys (``AU12``, ``L12``, ``R12``, see ``pipeline.facs``);
    an emotion preset is expanded into them here, AU overrides replace preset values.
    ``emotion`` is the label for the labels file (``happiness``, ``happiness+surprise``).
    """

    aus: dict[str, float] = field(default_factory=dict)
    channels: dict[str, float] = field(default_factory=dict)
    emotion: str | None = None


def _expression(
    ck: _Checker, value: Any, channels: tuple[str, ...]
) -> tuple[str, dict[str, Pose], tuple[Keyframe, ...]]:
    expr = ck.mapping(
        value,
        ("expression",),
        ("mapping", "poses", "keyframes", "envelopes", "from", "options", "atlas"),
    )
    mapping = (
        ck.choice(
            expr.get("mapping", facs.DEFAULT_MAPPING), ("expression", "mapping"), facs.MAPPINGS
        )
        or facs.DEFAULT_MAPPING
    )
    poses: dict[str, Pose] = {NEUTRAL_POSE: Pose()}
    raw_poses = ck.mapping(
        expr.get("poses"), ("expression", "poses"), tuple(expr.get("poses") or ())
    )
    for pose_name, pose in raw_poses.items():
        path: Path_ = ("expression", "poses", pose_name)
        if ck.name(pose_name, path) is None:
            continue
        if pose_name == NEUTRAL_POSE:
            ck.fail(path, f"'{NEUTRAL_POSE}' is built in (every channel at 0)")
            continue
        poses[pose_name] = _pose(ck, ck.mapping(pose, path, POSE_KEYS), path, channels, mapping)

    keyframes: list[Keyframe] = []
    raw_keys = expr.get("keyframes")
    kpath: Path_ = ("expression", "keyframes")
    if "from" in expr and raw_keys is None:
        return mapping, poses, ()
    if "envelopes" in expr and raw_keys is None:  # envelopes over a neutral face
        return mapping, poses, (Keyframe(0.0, Pose(), NEUTRAL_POSE, "linear"),)
    if "atlas" in expr:
        if raw_keys is not None or "from" in expr:
            ck.fail(("expression", "atlas"), "'atlas' replaces 'keyframes' and 'from'")
        return mapping, poses, _atlas(ck, expr["atlas"], ("expression", "atlas"))
    if "from" in expr:
        ck.fail(kpath, "give 'keyframes' or 'from', not both")
    if not isinstance(raw_keys, list) or not raw_keys:
        ck.fail(kpath, "expected a non-empty list of keyframes (or 'from: <file>')")
        return mapping, poses, ()
    for i, key in enumerate(raw_keys):
        path = kpath + (i,)
        key = ck.mapping(key, path, ("time", "pose", "curve") + POSE_KEYS)
        time = ck.number(key.get("time"), path + ("time",), lo=0.0) if "time" in key else None
        if "time" not in key:
            ck.fail(path, "missing required key 'time' (seconds)")
        curve = ck.choice(key.get("curve", "linear"), path + ("curve",), CURVES) or "linear"
        pose_name = key.get("pose")
        inline = {k: v for k, v in key.items() if k in POSE_KEYS}
        pose = _pose(ck, inline, path, channels, mapping)
        if pose_name is not None:
            if pose_name not in poses:
                hint = difflib.get_close_matches(str(pose_name), list(poses), n=1)
                extra = f" (did you mean '{hint[0]}'?)" if hint else ""
                ck.fail(
                    path + ("pose",),
                    f"unknown pose {pose_name!r}{extra}; defined: {', '.join(poses)}",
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


ENVELOPE_KEYS = ("au", "onset", "apex_start", "apex_end", "offset", "peak", "curve")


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
        spec = ck.mapping(item, epath, ENVELOPE_KEYS)
        missing = [k for k in ENVELOPE_KEYS[:5] if k not in spec]
        if missing:
            ck.fail(epath, f"missing {', '.join(missing)}")
            continue
        try:
            au = str(facs.parse_au(spec["au"]))
            peak = facs.intensity(spec.get("peak", 1.0))
        except ValueError as exc:
            ck.fail(epath, str(exc))
            continue
        times = [ck.number(spec[k], epath + (k,), lo=0.0) for k in ENVELOPE_KEYS[1:5]]
        if any(t is None for t in times):
            continue
        if any(b < a for a, b in zip(times, times[1:], strict=False)):
            ck.fail(epath, "need onset <= apex_start <= apex_end <= offset")
            continue
        curve = ck.choice(spec.get("curve", "linear"), epath + ("curve",), ("linear", "smoothstep"))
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
    spec = ck.mapping(value if value is not True else {}, path, ("aus", "intensity"))
    amount = ck.number(spec.get("intensity", 1.0), path + ("intensity",), lo=0.0, hi=1.0) or 0.0
    raw = spec.get("aus")
    if raw is None:
        raw = [f"L{n}" if facs.ACTION_UNITS[n].needs_side else str(n) for n in facs.AU_NUMBERS]
    elif not isinstance(raw, list) or not raw:
        ck.fail(path + ("aus",), "expected a list of AU keys such as [1, 2, L12]")
        return ()
    keys = [Keyframe(0.0, Pose(emotion="neutral"), NEUTRAL_POSE, "step")]
    for i, item in enumerate(raw):
        try:
            key = facs.parse_au(item)
        except ValueError as exc:
            ck.fail(path + ("aus", i), str(exc))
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


SOURCE_OPTIONS = {
    ".facs": (),
    ".fani": ("clip_seconds",),
    ".csv": ("scale", "min_confidence", "head_pose", "full_angle_deg", "full_gaze_deg"),
}


@dataclass(frozen=True)
class ExpressionSource:
    """An expression read from another tool's file (``pipeline.importers``)."""

    path: str
    options: dict[str, Any]
    where: str = ""


def _source(ck: _Checker, value: Any, base_dir: Path) -> ExpressionSource | None:
    expr = value if isinstance(value, dict) else {}
    if "from" not in expr:
        if "options" in expr:
            ck.fail(("expression", "options"), "'options' goes with 'from'")
        return None
    path: Path_ = ("expression", "from")
    raw = expr["from"]
    if not isinstance(raw, str):
        ck.fail(path, f"expected a file path, got {_kind(raw)}")
        return None
    resolved = (ck.folder(path, base_dir) / raw).resolve()
    suffix = resolved.suffix.lower()
    if suffix not in SOURCE_OPTIONS:
        ck.fail(path, f"unknown expression source '{suffix}' (known: {', '.join(SOURCE_OPTIONS)})")
        return None
    if not resolved.is_file():
        ck.fail(path, f"no such file: {resolved}")
        return None
    opath: Path_ = ("expression", "options")
    options = dict(ck.mapping(expr.get("options"), opath, SOURCE_OPTIONS[suffix]))
    if suffix == ".fani":
        if "clip_seconds" not in options:
            ck.fail(opath, "a .fani source needs 'clip_seconds' (the clip length)")
        else:
            ck.number(options["clip_seconds"], opath + ("clip_seconds",), lo=0.01)
    if "min_confidence" in options:
        ck.number(options["min_confidence"], opath + ("min_confidence",), lo=0.0, hi=1.0)
    for key in ("full_angle_deg", "full_gaze_deg"):
        if key in options:
            ck.number(options[key], opath + (key,), lo=1.0, hi=90.0)
    if "scale" in options:
        ck.choice(options["scale"], opath + ("scale",), ("auto", "0-5", "0-1"))
    if "head_pose" in options and not isinstance(options["head_pose"], bool):
        ck.fail(opath + ("head_pose",), "expected true or false")
    return ExpressionSource(str(resolved), options, where=ck.where(path))


def _emotion_name(ck: _Checker, value: Any, path: Path_) -> str | None:
    if not isinstance(value, str) or value.lower() not in facs.EMOTIONS:
        hint = difflib.get_close_matches(str(value).lower(), facs.EMOTIONS, n=1)
        extra = f" (did you mean '{hint[0]}'?)" if hint else ""
        ck.fail(path, f"unknown emotion {value!r}{extra}; valid: {', '.join(facs.EMOTIONS)}")
        return None
    return value.lower()


def _pose(
    ck: _Checker, spec: dict[str, Any], path: Path_, channels: tuple[str, ...], mapping: str
) -> Pose:
    """Validate one pose's keys: emotion (+ intensity, blend), aus, channels."""
    aus: dict[str, float] = {}
    label = None
    if "emotion" in spec:
        emotion = _emotion_name(ck, spec["emotion"], path + ("emotion",))
        scale = ck.number(spec.get("intensity", 1.0), path + ("intensity",), lo=0.0, hi=1.0)
        if emotion is not None and scale is not None:
            preset = facs.emotion_aus(emotion, mapping, float(scale))
            label = emotion
            if "blend" in spec:
                blend = ck.mapping(spec["blend"], path + ("blend",), ("with", "weight"))
                other = _emotion_name(ck, blend.get("with"), path + ("blend", "with"))
                weight = ck.number(
                    blend.get("weight", 0.5), path + ("blend", "weight"), lo=0.0, hi=1.0
                )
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
    for raw_key, amount in ck.mapping(
        spec.get("aus"), path + ("aus",), tuple(spec.get("aus") or ())
    ).items():
        try:
            au = str(facs.parse_au(raw_key))
            aus[au] = facs.intensity(amount)
        except ValueError as exc:
            ck.fail(path + ("aus", raw_key), str(exc))
    values: dict[str, float] = {}
    for channel, amount in ck.mapping(spec.get("channels"), path + ("channels",), channels).items():
        number = ck.number(amount, path + ("channels", channel), lo=0.0, hi=1.0)
        if channel in channels and number is not None:
            values[channel] = float(number)
    return Pose(aus, values, label)


def _timeline(
    ck: _Checker, value: Any, keyframes: tuple[Keyframe, ...], source: ExpressionSource | None
) -> tuple[float, int]:
    spec = ck.mapping(value, ("timeline",), ("fps", "frames", "duration"))
    fps = ck.number(spec.get("fps", 24), ("timeline", "fps"), lo=0.1, hi=1000.0) or 24.0
    if "frames" in spec and "duration" in spec:
        ck.fail(("timeline",), "give 'frames' or 'duration', not both")
    if source is not None and "frames" not in spec and "duration" not in spec:
        seconds = source.options.get("clip_seconds")
        if isinstance(seconds, int | float) and not isinstance(seconds, bool):
            return float(fps), int(round(seconds * fps)) + 1
        ck.fail(("timeline",), "an imported expression needs 'frames' or 'duration'")
        return float(fps), 1
    if "frames" in spec:
        n_frames = ck.number(
            spec["frames"], ("timeline", "frames"), lo=1, hi=1_000_000, integer=True
        )
    else:
        end = keyframes[-1].time if keyframes else 0.0
        duration = ck.number(spec.get("duration", end), ("timeline", "duration"), lo=0.0)
        n_frames = int(round((duration or 0.0) * fps)) + 1 if duration is not None else None
    return float(fps), int(n_frames or 1)


def _camera(ck: _Checker, value: Any) -> CameraConfig:
    spec = ck.mapping(
        value, ("camera",), ("fov", "distance", "yaw", "pitch", "target", "turntable", "fit_face")
    )
    d = CameraConfig()
    fit_face = None
    if "fit_face" in spec:
        fit_face = ck.number(spec["fit_face"], ("camera", "fit_face"), lo=0.05, hi=1.0)
    target = d.target
    if "target" in spec:
        raw = spec["target"]
        if not isinstance(raw, list) or len(raw) != 3:
            ck.fail(("camera", "target"), "expected [x, y, z] in metres")
        else:
            nums = [ck.number(v, ("camera", "target", i)) for i, v in enumerate(raw)]
            if all(n is not None for n in nums):
                target = tuple(float(n) for n in nums)  # type: ignore[assignment]
    return CameraConfig(
        fov=float(ck.number(spec.get("fov", d.fov), ("camera", "fov"), lo=1.0, hi=170.0) or d.fov),
        distance=float(
            ck.number(spec.get("distance", d.distance), ("camera", "distance"), lo=0.05, hi=100.0)
            or d.distance
        ),
        yaw=float(ck.number(spec.get("yaw", d.yaw), ("camera", "yaw"), lo=-180.0, hi=180.0) or 0.0),
        pitch=float(
            ck.number(spec.get("pitch", d.pitch), ("camera", "pitch"), lo=-89.0, hi=89.0) or 0.0
        ),
        target=target,
        turntable=float(
            ck.number(spec.get("turntable", 0.0), ("camera", "turntable"), lo=-3600.0, hi=3600.0)
            or 0.0
        ),
        fit_face=None if fit_face is None else float(fit_face),
    )


def _render(ck: _Checker, value: Any, overrides: dict[str, Any]) -> RenderConfig:
    keys = (
        "quality",
        "resolution",
        "spp",
        "variant",
        "seed",
        "max_depth",
        "lighting",
        "background",
        "mode",
        "denoise",
    )
    spec = dict(ck.mapping(value, ("render",), keys))
    d = RenderConfig()
    if "quality" in spec or "quality" in overrides:
        quality = ck.choice(
            overrides.get("quality", spec.get("quality")),
            ("render", "quality"),
            tuple(QUALITY_PRESETS),
        )
        preset = QUALITY_PRESETS.get(quality or "", {})
        # A preset named on the command line beats the file's keys; one named in the file
        # is a default that the file's own keys refine. CLI flags beat both.
        spec = {**spec, **preset} if "quality" in overrides else {**preset, **spec}
    resolution = d.resolution
    raw = overrides.get("resolution", spec.get("resolution", list(d.resolution)))
    if not isinstance(raw, list | tuple) or len(raw) != 2:
        ck.fail(("render", "resolution"), "expected [width, height] in pixels")
    else:
        wh = [
            ck.number(v, ("render", "resolution", i), lo=8, hi=16384, integer=True)
            for i, v in enumerate(raw)
        ]
        if all(v is not None for v in wh):
            resolution = (int(wh[0]), int(wh[1]))  # type: ignore[arg-type]
    spp = ck.number(
        overrides.get("spp", spec.get("spp", d.spp)),
        ("render", "spp"),
        lo=1,
        hi=65536,
        integer=True,
    )
    variant = ck.choice(
        overrides.get("variant", spec.get("variant", d.variant)), ("render", "variant"), VARIANTS
    )
    seed = ck.number(
        overrides.get("seed", spec.get("seed", d.seed)),
        ("render", "seed"),
        lo=0,
        hi=2**31 - 1,
        integer=True,
    )
    max_depth = ck.number(
        spec.get("max_depth", d.max_depth), ("render", "max_depth"), lo=1, hi=64, integer=True
    )
    lighting = ck.choice(spec.get("lighting", d.lighting), ("render", "lighting"), LIGHTING)
    mode = ck.choice(overrides.get("mode", spec.get("mode", d.mode)), ("render", "mode"), MODES)
    denoise = overrides.get("denoise", spec.get("denoise", d.denoise))
    if not isinstance(denoise, bool):
        ck.fail(("render", "denoise"), "expected true or false")
    background = d.background
    if "background" in spec:
        raw = spec["background"]
        if not isinstance(raw, list) or len(raw) != 3:
            ck.fail(("render", "background"), "expected linear [r, g, b] in [0, 1]")
        else:
            rgb = [
                ck.number(v, ("render", "background", i), lo=0.0, hi=1.0) for i, v in enumerate(raw)
            ]
            if all(v is not None for v in rgb):
                background = tuple(float(v) for v in rgb)  # type: ignore[assignment]
    return RenderConfig(
        resolution=resolution,
        spp=int(spp or d.spp),
        variant=variant or d.variant,
        seed=int(seed or 0),
        max_depth=int(max_depth or d.max_depth),
        lighting=lighting or d.lighting,
        background=background,
        mode=mode or d.mode,
        denoise=bool(denoise),
    )


def _outputs(ck: _Checker, value: Any, base_dir: Path, overrides: dict[str, Any]) -> OutputConfig:
    spec = ck.mapping(
        value, ("outputs",), ("root", "kinds", "jpg_quality", "exr_half", "export_meshes")
    )
    root_value = overrides.get("output") or spec.get("root")
    if root_value is None:
        root = str((Path.cwd() / "outputs").resolve())
    elif not isinstance(root_value, str):
        ck.fail(("outputs", "root"), f"expected a folder path, got {_kind(root_value)}")
        root = ""
    else:
        root = str(
            Path(root_value).resolve()
            if "output" in overrides
            else (ck.folder(("outputs", "root"), base_dir) / root_value).resolve()
        )
    kinds = spec.get("kinds", list(OUTPUT_KINDS))
    if not isinstance(kinds, list) or not kinds:
        ck.fail(("outputs", "kinds"), f"expected a list of writers from {', '.join(OUTPUT_KINDS)}")
        kinds = list(OUTPUT_KINDS)
    kinds = [k for i, k in enumerate(kinds) if ck.choice(k, ("outputs", "kinds", i), OUTPUT_KINDS)]
    quality = ck.number(
        spec.get("jpg_quality", 95), ("outputs", "jpg_quality"), lo=1, hi=100, integer=True
    )
    exr_half = spec.get("exr_half", True)
    if not isinstance(exr_half, bool):
        ck.fail(("outputs", "exr_half"), "expected true (half float) or false (float)")
    export = overrides.get("export_meshes") or spec.get("export_meshes", False)
    if not isinstance(export, bool):
        ck.fail(("outputs", "export_meshes"), "expected true or false")
    return OutputConfig(
        root=root,
        kinds=tuple(dict.fromkeys(kinds)),
        jpg_quality=int(quality or 95),
        exr_half=bool(exr_half),
        export_meshes=bool(export),
    )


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

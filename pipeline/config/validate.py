"""``load`` and ``validate``: a job's YAML checked completely, in one pass, into a
frozen ``JobConfig``; every problem found is reported at once (``ConfigError``)."""

from __future__ import annotations

import copy
import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pipeline.config import mechanisms, parse_expression, parse_head, parse_render
from pipeline.config.checker import Checker
from pipeline.config.loader import Shadowed, extend, load_chain, resolve
from pipeline.config.messages import KeyPath, Mark, key_paths
from pipeline.config.parse_dataset import dataset
from pipeline.config.sections import CONFIG, REQUIRED, TOP_KEYS
from pipeline.config.spec import spec_at
from pipeline.config.types import NEUTRAL_POSE, JobConfig
from pipeline.errors import ConfigError
from pipeline.motion.records import Pose


def load(path: str | os.PathLike[str], overrides: dict[str, Any] | None = None) -> JobConfig:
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
    loaded = load_chain(Path(path))
    base_dir = resolve(Path(path)).parent
    return validate(
        loaded.data, loaded.marks, str(path), base_dir, overrides or {}, loaded.shadowed
    )


def load_mapping(
    data: Mapping[str, Any],
    base_dir: str | os.PathLike[str] = ".",
    overrides: dict[str, Any] | None = None,
    source: str = "<dict>",
) -> JobConfig:
    """Validate a config given as a mapping, as ``load`` validates a file: the same
    checks and one-line messages, ``source`` in place of the file name (no line
    numbers: ``<dict>:1:1: render.spp: ...``). ``extends`` and relative paths start
    from ``base_dir``."""
    folder = resolve(Path(base_dir))
    data = copy.deepcopy(dict(data))
    # Every value the mapping gives is marked as its own, so that a message about it
    # names the mapping, not the extended file whose value it replaced.
    marks = {path: (source, 1, 1) for path in key_paths(data)}
    loaded = extend(data, marks, folder / source, source)
    return validate(loaded.data, loaded.marks, source, folder, overrides or {}, loaded.shadowed)


def validate(
    data: Any,
    marks: dict[KeyPath, Mark],
    source: str,
    base_dir: Path,
    overrides: dict[str, Any],
    shadowed: tuple[Shadowed, ...] = (),
) -> JobConfig:
    """Check parsed YAML data; see ``load``. ``shadowed`` are the values of ``extends``
    bases that the merge replaced: each must still satisfy its declaration."""
    ck = Checker(source, marks)
    top = ck.mapping(data, (), TOP_KEYS)
    if data is None or not isinstance(data, dict):
        if not ck.problems:
            ck.fail((), "the config is empty")
        raise ConfigError(ck.problems)
    for required in REQUIRED:
        # A data set samples its own expressions (pipeline.jobs.dataset).
        if required not in top and not (required == "expression" and "dataset" in top):
            ck.fail((), f"missing required key '{required}'")
    fields = _sections(ck, top, base_dir, overrides)
    _shadowed(ck, shadowed)
    if ck.problems:
        raise ConfigError(ck.problems)
    canonical = json.dumps(data, sort_keys=True, default=str)
    config_hash = hashlib.sha256(canonical.encode()).hexdigest()[:16]
    return JobConfig(source=source, config_hash=config_hash, marks=marks, **fields)


def _shadowed(ck: Checker, shadowed: tuple[Shadowed, ...]) -> None:
    """Each base value the merge replaced, checked against its declaration: a base
    that is wrong in itself is wrong also where one job overrides it."""
    for value in shadowed:
        spec = spec_at(CONFIG, value.path)
        if spec is not None:  # an undeclared key is reported where the child wrote it
            base = Checker(ck.source, value.marks)
            base.declared(spec, value.value, value.path)
            ck.problems.extend(base.problems)


def _sections(
    ck: Checker, top: dict[str, Any], base_dir: Path, overrides: dict[str, Any]
) -> dict[str, Any]:
    """Every section checked, as ``JobConfig``'s fields (less source, hash and marks)."""
    job = ck.name(top.get("job", "job"), ("job",)) or "job"
    asset, person, groom = parse_head.head(ck, top.get("head", {}), base_dir)
    zones = parse_head.zones(ck, top.get("zones"))
    landmarks = parse_head.landmark_names(asset)
    mechanism_config = mechanisms.parse(ck, top.get("mechanisms"), ("mechanisms",), landmarks)
    zone_names = tuple(z.name for z in zones)
    channels = zone_names + mechanisms.channel_names(mechanism_config)
    samples = dataset(ck, top["dataset"]) if "dataset" in top else None
    expr = top.get("expression")
    if samples is not None and "expression" not in top:
        mapping, poses = samples.mapping, {NEUTRAL_POSE: Pose()}
        keyframes = parse_expression.still()
    else:
        mapping, poses, keyframes = parse_expression.expression(ck, expr, channels)
        parse_expression.one_sided_zones(ck, poses, keyframes, zone_names, channels)
    envelopes = parse_expression.envelopes(ck, expr)
    source = parse_expression.source(ck, expr, base_dir)
    life = parse_expression.life(ck, expr)
    fps, n_frames = parse_expression.timeline(ck, top.get("timeline"), keyframes, source)
    is_atlas = isinstance(expr, dict) and "atlas" in expr
    if is_atlas:  # one frame per key, keys one second apart
        fps, n_frames = 1.0, len(keyframes)
    if samples is not None:  # one "frame" per sample
        fps, n_frames = 1.0, samples.samples
    return dict(
        job=job,
        asset=asset,
        identity=person,
        grooming=groom,
        zones=zones,
        mechanisms=mechanism_config,
        mapping=mapping,
        poses=poses,
        keyframes=keyframes,
        envelopes=envelopes,
        expression_source=source,
        life=life,
        fps=fps,
        n_frames=n_frames,
        is_atlas=is_atlas,
        dataset=samples,
        camera=parse_render.camera(ck, top.get("camera")),
        render=parse_render.render(ck, top.get("render"), overrides),
        output=parse_render.outputs(ck, top.get("outputs"), base_dir, overrides),
        frame_indices=_frame_selection(ck, overrides.get("frames"), n_frames),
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


def _frame_selection(ck: Checker, spec: Any, n_frames: int) -> tuple[int, ...]:
    if spec is None:
        return tuple(range(n_frames))
    try:
        return parse_frame_spec(str(spec), n_frames)
    except ValueError as exc:
        ck.problems.append(f"--frames {spec!r}: {exc}")
        return ()

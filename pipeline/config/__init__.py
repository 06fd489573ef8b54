"""Load a job's YAML, validate all of it in one pass, and return a frozen ``JobConfig``.

Every value keeps the place it came from, so that any later stage can report
``file:line:col: key.path: message`` (see ``JobConfig.where``). Unknown keys are
errors with a close-match hint. Nothing here imports Dr.Jit or Mitsuba: a config
is checked completely before any work starts.

Hostile input is refused before it costs anything (``loader``): files over 2 MiB,
non-UTF-8 or NUL bytes, tags other than the safe loader's plain ones, nesting over 64
levels, more than 20000 values (also once aliases are expanded, so a YAML bomb stops
early), numbers beyond 1e15, paths with NUL bytes, symlink loops or over-long names.
Error lines quote at most 60 characters of a value.

``sections.CONFIG`` declares every key once (``spec.Spec``): its kind, range, doc and
default (a record field's own). The checker checks values through it and
``json_schema`` (``run-pipeline --print-schema``) turns it into the JSON Schema that
editors read (``configs/mimika.schema.json``).

The modules: ``types`` (the records), ``messages``, ``loader`` (YAML with marks),
``spec`` and ``checker``, ``sections`` (the declaration), ``parse_head``,
``parse_expression``, ``parse_render``, ``parse_dataset`` and ``mechanisms`` (each
section's rules across keys), ``validate`` (``load``), ``schema``; ``person`` is
``head.identity``'s parameters.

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

from pipeline.config import mechanisms
from pipeline.config.loader import load_file, load_with_marks
from pipeline.config.schema import SCHEMA_FILE, SCHEMA_HEADER, json_schema
from pipeline.config.sections import CAMERA, CONFIG, POSE_KEYS
from pipeline.config.spec import MAX_NAME_CHARS, Spec
from pipeline.config.types import (
    CURVES,
    DATASET_EMOTIONS,
    DATASET_GAZE_LIMITS,
    DATASET_HEAD_LIMITS,
    DATASET_NEUTRAL,
    LIGHTING,
    MODES,
    OUTPUT_KINDS,
    QUALITY_PRESETS,
    QUALITY_TARGETS,
    VARIANTS,
    CameraConfig,
    DatasetConfig,
    ExpressionSource,
    JobConfig,
    OutputConfig,
    RenderConfig,
    ZoneConfig,
    default_head,
)
from pipeline.config.validate import load, load_mapping, parse_frame_spec, validate
from pipeline.errors import ConfigError
from pipeline.motion.records import Envelope, Keyframe, LifeConfig, Pose

__all__ = [
    "CAMERA",
    "CONFIG",
    "CURVES",
    "DATASET_EMOTIONS",
    "DATASET_GAZE_LIMITS",
    "DATASET_HEAD_LIMITS",
    "DATASET_NEUTRAL",
    "LIGHTING",
    "MAX_NAME_CHARS",
    "MODES",
    "OUTPUT_KINDS",
    "POSE_KEYS",
    "QUALITY_PRESETS",
    "QUALITY_TARGETS",
    "SCHEMA_FILE",
    "SCHEMA_HEADER",
    "VARIANTS",
    "CameraConfig",
    "ConfigError",
    "DatasetConfig",
    "Envelope",
    "ExpressionSource",
    "JobConfig",
    "Keyframe",
    "LifeConfig",
    "OutputConfig",
    "Pose",
    "RenderConfig",
    "Spec",
    "ZoneConfig",
    "default_head",
    "json_schema",
    "load",
    "load_file",
    "load_mapping",
    "load_with_marks",
    "mechanisms",
    "parse_frame_spec",
    "validate",
]

"""The picture's sections: ``camera``, ``render`` (with its quality presets and the
CLI's flags) and ``outputs``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipeline.config.checker import Checker
from pipeline.config.messages import KeyPath
from pipeline.config.sections import CAMERA, OUTPUTS, RENDER
from pipeline.config.spec import keys_of
from pipeline.config.types import QUALITY_PRESETS, CameraConfig, OutputConfig, RenderConfig


def camera(ck: Checker, value: Any) -> CameraConfig:
    """``camera``: the pinhole camera (every key has a default)."""
    path: KeyPath = ("camera",)
    return CameraConfig(**ck.attrs(CAMERA, ck.section(CAMERA, value, path), path))


def render(ck: Checker, value: Any, overrides: dict[str, Any]) -> RenderConfig:
    """``render``, with a ``quality`` preset and the CLI's flags applied."""
    path: KeyPath = ("render",)
    spec = dict(ck.section(RENDER, value, path))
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
    spec.update({k: v for k, v in overrides.items() if k in keys_of(RENDER) and k != "quality"})
    return RenderConfig(**ck.attrs(RENDER, spec, path))


def outputs(ck: Checker, value: Any, base_dir: Path, overrides: dict[str, Any]) -> OutputConfig:
    """``outputs``: the output root (``--output`` beats the file's) and the writers."""
    path: KeyPath = ("outputs",)
    spec = ck.section(OUTPUTS, value, path)
    if overrides.get("output"):
        root = str(ck.path(overrides["output"], path + ("root",), Path.cwd(), folder=True) or "")
    elif "root" in spec:
        folder = ck.folder(path + ("root",), base_dir)
        root = str(ck.path(spec["root"], path + ("root",), folder, folder=True) or "")
    else:
        root = str((Path.cwd() / "outputs").resolve())
    spec = {**spec, **({"export_meshes": True} if overrides.get("export_meshes") else {})}
    fields = ck.attrs(OUTPUTS, spec, path)
    if "kinds" in fields:
        fields["kinds"] = tuple(dict.fromkeys(fields["kinds"]))
    return OutputConfig(root=root, **fields)

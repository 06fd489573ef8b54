"""Golden-image support: the case list, rendering a case, and the image metrics.

A case is a config, a 1-based frame and render overrides. References live in
``tests/golden/<case>.png`` (8-bit sRGB) with ``tests/golden/meta.json`` recording
the versions, variant and settings that made them, and the thresholds. Geometry
references (posed skin per emotion apex) are ``tests/golden/geometry.npz``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np
from helpers import REPO

from pipeline import config
from pipeline.face import rig
from pipeline.jobs import runner
from pipeline.outputs import writers
from pipeline.render import render

GOLDEN = REPO / "tests" / "golden"
FAILURES = REPO / "outputs" / "test-failures"
RESOLUTION = (128, 128)
SPP = 64
THRESHOLDS = {"psnr_min": 60.0, "flip_max": 5e-4, "tile_max": 1.0}
"""From ``benchmarks/golden_variation.py`` (LLVM, 2 cores, 128x128, 64 spp): the same case
rendered again in-process, in a fresh process and with 1 instead of 2 Dr.Jit threads was
bit-identical (PSNR inf, FLIP 0, tile 0); another sampler seed, the size of a legitimate
noise change such as a new Mitsuba sampling pattern, gave 34-37 dB / FLIP 0.022-0.026 /
tile 6.0-6.5; the smallest deliberate regression (one contraction factor +10 %) gave
54.4 dB / 0.0011 / 2.2 and the key light +10 % 36.5 dB / 0.079 / 6.0. Same-version runs
are therefore held to within about one 8-bit level (a margin for rounding on other CPUs),
and other versions are skipped rather than compared against a noise-sized tolerance."""
EMOTIONS = ("happiness", "sadness", "anger", "fear", "surprise", "disgust", "contempt")


@dataclass(frozen=True)
class Case:
    name: str
    config: str
    frame: int | None = None
    """1-based frame; None = the frame where the expression peaks (apex)."""
    overrides: dict = field(default_factory=dict)


CASES = (
    Case("neutral", "configs/happiness.yaml", frame=1),
    *(Case(f"{e}_apex", f"configs/{e}.yaml") for e in EMOTIONS),
    *(
        Case(f"mode_{m}", "configs/happiness.yaml", overrides={"mode": m})
        for m in ("clay", "wireframe", "zones")
    ),
    Case("sequence_start", "configs/happiness.yaml", frame=1),
    Case("sequence_ease", "configs/happiness.yaml", frame=4),
    Case("sequence_end", "configs/happiness.yaml", frame=24),
    Case("unilateral_au", "configs/examples/unilateral.yaml"),
)


@dataclass
class Perturbation:
    """Deliberate regressions the golden comparison must catch."""

    factor_scale: dict[str, float] = field(default_factory=dict)
    light_scale: dict[str, float] = field(default_factory=dict)


def load_case(case: Case):
    cfg = config.load(REPO / case.config, {"resolution": RESOLUTION, "spp": SPP, **case.overrides})
    return cfg, rig.build(cfg)


def case_frame(cfg, built, case: Case) -> tuple[np.ndarray, dict[str, float]]:
    """The case frame's factors ``(K,)`` and AU intensities (for the wrinkle maps)."""
    expr = runner.job_expression(cfg, built)
    index = case.frame - 1 if case.frame is not None else expr.apex_frame
    aus = dict(zip(expr.au_keys, map(float, expr.au_values[index]), strict=True))
    return expr.factors[index], aus


def pose_of(built, factors: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Posed skin ``(V, 3)`` and moving parts of one frame."""
    poses = runner.pose_frames(built, factors[None])
    return poses.skin[0], {name: part[0] for name, part in poses.parts.items()}


def render_case(case: Case, perturbation: Perturbation | None = None) -> np.ndarray:
    """The case's frame as ``(H, W, 3) uint8`` display sRGB, as the JPG writer encodes it."""
    cfg, built = load_case(case)
    perturbation = perturbation or Perturbation()
    factors, aus = case_frame(cfg, built, case)
    factors = factors.copy()
    for name, scale in perturbation.factor_scale.items():
        factors[built.channel_names.index(name)] *= scale
    renderer = render.Renderer(built, cfg.camera, cfg.render, render.select_variant("llvm"))
    for light, scale in perturbation.light_scale.items():
        key = f"{light}.emitter.radiance.value"
        renderer.params[key] = renderer.params[key] * scale
        renderer.params.update()
    skin, parts = pose_of(built, factors)
    frame = renderer.frame(skin, parts=parts, aus=aus)
    return writers.display_from_linear(frame.composited(cfg.render.background))


def versions() -> dict[str, str]:
    return {name: metadata.version(name) for name in ("mitsuba", "drjit")}


def load_meta() -> dict:
    path = GOLDEN / "meta.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


def worst_tile(a: np.ndarray, b: np.ndarray, tile: int = 16) -> float:
    """Largest mean absolute difference (0..255) over ``tile`` x ``tile`` blocks: a local
    regression (one muscle) that a whole-image mean would dilute still shows here."""
    diff = np.abs(a.astype(np.float64) - b.astype(np.float64)).mean(-1)
    h, w = diff.shape
    blocks = diff[: h - h % tile, : w - w % tile].reshape(h // tile, tile, w // tile, tile)
    return float(blocks.mean((1, 3)).max())


def flip(a: np.ndarray, b: np.ndarray) -> tuple[float, np.ndarray]:
    """Mean FLIP error of test ``a`` against reference ``b`` and the magma error map."""
    import flip_evaluator

    error_map, mean, _ = flip_evaluator.evaluate(
        b.astype(np.float32) / 255.0, a.astype(np.float32) / 255.0, "LDR"
    )
    return float(mean), (np.clip(error_map, 0, 1) * 255).astype(np.uint8)


def metrics(test: np.ndarray, golden: np.ndarray) -> dict[str, float]:
    mean_flip, _ = flip(test, golden)
    return {"psnr": psnr(test, golden), "flip": mean_flip, "tile": worst_tile(test, golden)}


def write_failure(name: str, test: np.ndarray, golden: np.ndarray) -> Path:
    from PIL import Image

    FAILURES.mkdir(parents=True, exist_ok=True)
    _, error_map = flip(test, golden)
    Image.fromarray(test).save(FAILURES / f"{name}.test.png")
    Image.fromarray(golden).save(FAILURES / f"{name}.golden.png")
    Image.fromarray(error_map[..., :3] if error_map.ndim == 3 else error_map).save(
        FAILURES / f"{name}.diff.png"
    )
    return FAILURES / f"{name}.diff.png"

"""Strand hair: what a groom costs a frame, and how far its strands stay out of the skin.

Plain script, one process, prints ratios against the bald head measured in the same run:

    .venv/bin/python benchmarks/bench_hair.py [--size 512] [--spp 16] [--style long_wavy]
        [--beard full_beard] [--json PATH]

- **cost of a groom:** the happiness config's apex frame (``Renderer.frame``: update,
  shading and AOV passes) with the groom (``--style`` scalp hair, strand brows,
  ``--beard``) over the same frame bald; the median of ``--repeats`` after a warm-up.
  Target: at most 1.6x. Also the strand and B-spline segment counts, the seconds to grow
  the groom and to pose it per frame;
- **penetration:** control points (roots left out) inside the posed skin at the
  happiness, surprise and disgust apexes and at the head turned 30 degrees and pitched
  down, and their deepest point.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline import config, jit  # noqa: E402
from pipeline.config.person import BASE, Grooming  # noqa: E402
from pipeline.face import hair, rig  # noqa: E402
from pipeline.jobs import runner  # noqa: E402
from pipeline.render import render  # noqa: E402

jit.prepare_llvm()

COST_TARGET = 1.6


def apex(cfg, built):
    """The job's apex factors ``(1, K)`` and AUs."""
    expr = runner.job_expression(cfg, built)
    index = expr.apex_frame
    return expr.factors[[index]], dict(
        zip(expr.au_keys, map(float, expr.au_values[index]), strict=True)
    )


def frame_seconds(cfg, built, repeats: int, variant: str) -> tuple[float, dict]:
    """Median seconds of the apex frame (after one warm-up) and its last timings."""
    factors, aus = apex(cfg, built)
    poses = runner.pose_frames(built, factors)
    parts = {name: part[0] for name, part in poses.parts.items()}
    renderer = render.Renderer(built, cfg.camera, cfg.render, variant)
    renderer.frame(poses.skin[0], None, parts, aus=aus)
    times, timings = [], {}
    for _ in range(repeats):
        start = time.perf_counter()
        timings = renderer.frame(poses.skin[0], None, parts, aus=aus).timings
        times.append(time.perf_counter() - start)
    return statistics.median(times), timings


def penetration(grooming: Grooming) -> dict:
    """Points inside the posed skin, per case and groom."""
    out = {}
    cases = {name: config.load(ROOT / "configs" / f"{name}.yaml") for name in
             ("happiness", "surprise", "disgust")}  # fmt: skip
    for name, cfg in cases.items():
        built = hair.groomed(rig.build(cfg), grooming, BASE)
        factors = apex(cfg, built)[0]
        posed = runner.pose_frames(built, factors)
        out[f"{name} apex"] = _inside(built, posed)
        if name == "happiness":
            turned = factors.copy()
            for k, channel in enumerate(built.channel_names):
                if channel in ("head_turn_left", "head_down"):
                    turned[0, k] = 1.0
            out["happiness, head turned and down"] = _inside(
                built, runner.pose_frames(built, turned)
            )
    return out


def _inside(built, posed) -> dict:
    return {
        g.name: hair.penetration(g, posed.parts[g.name][0], posed.skin[0], built.skin.faces)
        for g in built.grooms
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--style", default="long_wavy")
    p.add_argument("--beard", default="full_beard")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", type=Path, help="also write the results here")
    args = p.parse_args()
    overrides = {"resolution": (args.size, args.size), "spp": args.spp}
    cfg = config.load(ROOT / "configs" / "happiness.yaml", overrides)
    variant = render.select_variant("auto")
    bald = rig.build(cfg)
    grooming = Grooming(hair=args.style, brows="strands", beard=args.beard, seed=1)
    start = time.perf_counter()
    groomed = hair.groomed(bald, grooming, BASE)
    grow_s = time.perf_counter() - start
    factors = apex(cfg, groomed)[0]
    posed = runner.pose_frames(groomed, factors)
    start = time.perf_counter()
    hair.apply(groomed, posed)
    pose_s = time.perf_counter() - start
    bald_s, bald_timings = frame_seconds(cfg, bald, args.repeats, variant)
    groomed_s, groomed_timings = frame_seconds(cfg, groomed, args.repeats, variant)
    counts = {
        g.name: {"strands": g.shape[0], "segments": g.shape[0] * (g.shape[1] - 3)}
        for g in groomed.grooms
    }
    results = {
        "size": args.size,
        "spp": args.spp,
        "groom": dataclasses.asdict(grooming),
        "counts": counts,
        "grow seconds": grow_s,
        "pose seconds per frame": pose_s,
        "bald frame seconds": bald_s,
        "groomed frame seconds": groomed_s,
        "bald timings": bald_timings,
        "groomed timings": groomed_timings,
        "cost ratio (groomed / bald)": groomed_s / bald_s,
        "cost target": COST_TARGET,
        "penetration": penetration(grooming),
    }
    for key in ("counts", "grow seconds", "pose seconds per frame", "bald frame seconds"):
        print(f"{key}: {results[key]}")
    print(f"groomed frame seconds: {groomed_s:.2f}")
    ratio = results["cost ratio (groomed / bald)"]
    verdict = "meets" if ratio <= COST_TARGET else "misses"
    print(f"cost ratio: {ratio:.2f} ({verdict} the target {COST_TARGET})")
    for case, grooms in results["penetration"].items():
        print(f"penetration, {case}: {grooms}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, default=float) + "\n")


if __name__ == "__main__":
    main()

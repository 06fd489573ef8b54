"""Identities: how different people are to a face-recognition network, how one person
stays the same across expressions and views, and what an identity costs.

Plain script, one process, prints ratios against baselines measured in the same run:

    .venv/bin/python benchmarks/bench_identity.py [--people 40] [--seed-offset 5000]
        [--size 320] [--spp 16] [--hair] [--same-people N] [--cost-only] [--json PATH]

``--hair`` gives every person strand hair, brows and a man's facial hair, drawn by sex
with the odds of ``configs/examples/dataset_hair.yaml`` (``sampling.draw_grooming``);
``--same-people N`` measures the same-person views on the first N people only.

People (needs the ``bench`` extra: dlib's ResNet face descriptor from
``face_recognition_models``, 99.38 % on LFW; two faces under 0.6 apart are one person):

- **different people:** ``--people`` identities ``from_seed(offset + k)``, neutral, yaw 0;
  the share of pairs more than 0.6 apart (target: at least 95 %);
- **the same person:** each identity at the happiness and surprise apexes (yaw 0) and
  neutral at yaw -20 and +20, against its own neutral; the share under 0.6 (target:
  at least 90 %);
- **baseline:** the same two numbers for the asset's own head at those views, and the
  separation ratio ``median different / median same``.

Cost (the baseline is ``rig.build`` with the rig cache off): ``identity.apply`` for the
first identity of the process (it also caches textures, normals and the smoothing
operator) and the median after it, and ``identity.from_seed``. Target: an identity
costs at most 5 % of a build.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from pipeline import config, jit  # noqa: E402
from pipeline.config.person import Grooming  # noqa: E402
from pipeline.face import cache, hair, identity, rig  # noqa: E402
from pipeline.jobs import runner, sampling  # noqa: E402
from pipeline.outputs import writers  # noqa: E402
from pipeline.render import render  # noqa: E402

SAME_PERSON = 0.6
"""dlib's published threshold: descriptors closer than this are one person."""
VIEWS = ("happiness apex", "surprise apex", "yaw -20", "yaw +20")


def seconds(function, *args):
    start = time.perf_counter()
    result = function(*args)
    return time.perf_counter() - start, result


class Descriptor:
    """dlib's HOG detector, 68-point predictor and ResNet face descriptor."""

    def __init__(self) -> None:
        import dlib
        from bench_expressions import face_models

        models = face_models()
        self.detect = dlib.get_frontal_face_detector()
        self.shape = dlib.shape_predictor(str(models / "shape_predictor_68_face_landmarks.dat"))
        self.net = dlib.face_recognition_model_v1(
            str(models / "dlib_face_recognition_resnet_model_v1.dat")
        )

    def __call__(self, image: np.ndarray) -> np.ndarray | None:
        """The 128-D descriptor of the largest face in an sRGB uint8 image (None: none)."""
        image = np.ascontiguousarray(image)
        for upsample in (0, 1):
            found = list(self.detect(image, upsample))
            if found:
                box = max(found, key=lambda r: r.area())
                shape = self.shape(image, box)
                return np.array(self.net.compute_face_descriptor(image, shape))
        return None


class Views:
    """Renders one rig's neutral, apexes and turned views (sRGB uint8)."""

    def __init__(self, size: int, spp: int) -> None:
        overrides = {"resolution": (size, size), "spp": spp}
        self.cfgs = {
            name: config.load(ROOT / "configs" / f"{name}.yaml", overrides)
            for name in ("happiness", "surprise")
        }
        self.bases = {name: rig.build(cfg) for name, cfg in self.cfgs.items()}
        self.variant = render.select_variant("auto")

    def image(self, built, job: str, frame: str, yaw: float = 0.0) -> np.ndarray:
        cfg = self.cfgs[job]
        expr = runner.job_expression(cfg, built)
        index = 0 if frame == "neutral" else expr.apex_frame
        poses = runner.pose_frames(built, expr.factors[[index]])
        renderer = render.Renderer(built, cfg.camera, cfg.render, self.variant)
        camera = dataclasses.replace(cfg.camera, yaw=float(yaw))
        parts = {name: part[0] for name, part in poses.parts.items()}
        aus = dict(zip(expr.au_keys, map(float, expr.au_values[index]), strict=True))
        frame_ = renderer.frame(poses.skin[0], camera, parts, aus=aus)
        linear = frame_.composited(cfg.render.background)
        return writers.display_from_linear(linear)

    def person(self, params, grooming=None, views: bool = True) -> dict[str, np.ndarray]:
        """Neutral and (``views``) the four ``VIEWS`` of one person, with ``grooming``."""
        groom = grooming or Grooming()
        happy = hair.groomed(identity.apply(self.bases["happiness"], params), groom, params)
        if not views:
            return {"neutral": self.image(happy, "happiness", "neutral")}
        surprised = hair.groomed(identity.apply(self.bases["surprise"], params), groom, params)
        return {
            "neutral": self.image(happy, "happiness", "neutral"),
            "happiness apex": self.image(happy, "happiness", "apex"),
            "surprise apex": self.image(surprised, "surprise", "apex"),
            "yaw -20": self.image(happy, "happiness", "neutral", -20.0),
            "yaw +20": self.image(happy, "happiness", "neutral", 20.0),
        }


def people(args) -> dict:
    """The different-people and same-person measures (module docstring)."""
    describe = Descriptor()
    views = Views(args.size, args.spp)
    seeds = [args.seed_offset + k for k in range(args.people)]
    neutral, same, missed = {}, [], []
    odds = config.load(ROOT / "configs" / "examples" / "dataset_hair.yaml").dataset.people
    for k, seed in enumerate(seeds):
        params = identity.from_seed(seed)
        groom = sampling.draw_grooming(odds, seed, params) if args.hair else None
        shots = views.person(params, groom, views=k < (args.same_people or len(seeds)))
        found = {name: describe(image) for name, image in shots.items()}
        if found["neutral"] is None:
            missed.append(f"seed {seed} neutral")
            continue
        neutral[seed] = found["neutral"]
        for name in VIEWS:
            if name not in found:
                continue
            if found[name] is None:
                missed.append(f"seed {seed} {name}")
            else:
                same.append(float(np.linalg.norm(found[name] - found["neutral"])))
    different = [
        float(np.linalg.norm(neutral[a] - neutral[b]))
        for a, b in itertools.combinations(sorted(neutral), 2)
    ]
    base = {name: describe(image) for name, image in views.person(identity.BASE).items()}
    base_same = [
        float(np.linalg.norm(base[n] - base["neutral"]))
        for n in VIEWS
        if base[n] is not None and base["neutral"] is not None
    ]
    return {
        "hair": bool(args.hair),
        "people": len(seeds),
        "faces found": len(neutral),
        "missed": missed,
        "different pairs": len(different),
        "different > 0.6": float(np.mean(np.array(different) > SAME_PERSON)),
        "different median": statistics.median(different),
        "same pairs": len(same),
        "same < 0.6": float(np.mean(np.array(same) < SAME_PERSON)),
        "same median": statistics.median(same),
        "separation (median different / median same)": (
            statistics.median(different) / statistics.median(same)
        ),
        "base head same median": statistics.median(base_same) if base_same else None,
    }


def cost(args) -> dict:
    cfg = config.load(ROOT / "configs" / "happiness.yaml")
    # The baseline is a whole build, as before the rig cache: a cached one only reads it.
    os.environ[cache.SWITCH_VARIABLE] = "0"
    try:
        build, base = seconds(rig.build, cfg)
    finally:
        del os.environ[cache.SWITCH_VARIABLE]
    first, _ = seconds(identity.apply, base, identity.from_seed(0))
    applies = [
        seconds(identity.apply, base, identity.from_seed(seed))[0]
        for seed in range(1, args.identities + 1)
    ]
    samples = [seconds(identity.from_seed, seed)[0] for seed in range(100)]
    times = {
        "rig.build": build,
        "identity.apply (first)": first,
        "identity.apply": statistics.median(applies),
        "identity.from_seed": statistics.median(samples),
    }
    return {"vertices": base.n_vertices, "seconds": times}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--people", type=int, default=40)
    p.add_argument("--seed-offset", type=int, default=5000, help="first from_seed seed")
    p.add_argument("--size", type=int, default=320, help="render side, pixels")
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--identities", type=int, default=16, help="identities timed for cost")
    p.add_argument("--hair", action="store_true", help="strand hair drawn by sex")
    p.add_argument("--same-people", type=int, default=0, help="people with same-person views")
    p.add_argument("--cost-only", action="store_true")
    p.add_argument("--json", type=Path, help="also write the results here")
    args = p.parse_args()
    jit.prepare_llvm()
    results = {"cost": cost(args)}
    times = results["cost"]["seconds"]
    for name, value in times.items():
        print(
            f"{name:24s} {value * 1000:8.1f} ms  {name}/rig.build {value / times['rig.build']:.3f}"
        )
    if not args.cost_only:
        results["people"] = people(args)
        for name, value in results["people"].items():
            shown = f"{value:.3f}" if isinstance(value, float) else value
            print(f"{name:44s} {shown}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()

"""Two per-frame levers that did not pay, measured so that they need not be tried again.

Plain script, one process, ratios against a baseline timed alternately in the same run::

    .venv/bin/python benchmarks/bench_passes.py [--config configs/happiness.yaml]
        [--resolution 512] [--repeats 8] [--json]

- ``instancing``: the head's parts (eyes, teeth, mouth, lashes) in Mitsuba
  ``shapegroup``s, each placed by an ``instance``, against plain meshes. Timed: the
  ``params.update()`` after a frame's skin and moving parts change, and a 16-spp render.
  Mitsuba 3.9 gains no refit from this: ``EmbreeAccel::rebuild`` (scene_embree.inl)
  releases and rebuilds every group's Embree scene whenever any shape is dirty, and an
  instance's ``to_world`` (exposed by ``mi.traverse``) marks it dirty too. What is left
  is that a group's scene is built at Embree's default (medium) quality, the top-level
  one at high quality, and the render pays for the extra level and the looser BVH.
- ``aov_wrapper``: one ``mi.render`` with the ``aov`` integrator around ``path`` (RGBA and
  albedo/normal/position from every sample) against the shading render plus the
  separate AOV pass at ``Renderer.aov_spp()`` samples, at 16 and 64 spp.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pipeline import config, jit  # noqa: E402
from pipeline.face import rig  # noqa: E402
from pipeline.jobs import runner  # noqa: E402
from pipeline.render import render, scene  # noqa: E402

jit.prepare_llvm()

LAYOUTS = ("meshes", "one_group", "group_each")


def scene_with_layout(mi: Any, built: rig.Rig, cfg: config.JobConfig, layout: str) -> Any:
    """``scene.scene_dict`` with the parts as plain meshes, all in one shapegroup, or each
    in its own; emitters stay last and in order (their order picks the light samples)."""
    d = scene.scene_dict(mi, built, cfg.camera, cfg.render)
    names = [p.name for p in scene.rendered_parts(built, cfg.render)]
    lights = {
        k: d.pop(k)
        for k in list(d)
        if k not in ("type", "integrator", "sensor", "skin") and k not in names
    }
    if layout == "one_group":
        d["parts"] = {"type": "shapegroup", **{n: d.pop(n) for n in names}}
        d["parts_instance"] = {"type": "instance", "shapegroup": {"type": "ref", "id": "parts"}}
    elif layout == "group_each":
        for n in names:
            d[f"group_{n}"] = {"type": "shapegroup", n: d.pop(n)}
            d[f"instance_{n}"] = {
                "type": "instance",
                "shapegroup": {"type": "ref", "id": f"group_{n}"},
            }
    d.update(lights)
    return mi.load_dict(d)


def instancing(cfg: config.JobConfig, built: rig.Rig, posed: Any, repeats: int) -> dict:
    """Median per-repeat ratios of update and render time, each layout over ``meshes``."""
    import drjit as dr
    import mitsuba as mi

    scenes = {name: scene_with_layout(mi, built, cfg, name) for name in LAYOUTS}
    params = {name: mi.traverse(s) for name, s in scenes.items()}
    update: dict[str, list[float]] = {name: [] for name in LAYOUTS}
    shade: dict[str, list[float]] = {name: [] for name in LAYOUTS}
    for rep in range(repeats):
        t = rep % len(posed.skin)
        for name in LAYOUTS:
            p = params[name]
            buffers = {"skin": posed.skin[t], **{k: v[t] for k, v in posed.parts.items()}}
            for key in p.keys():
                shape = key.rpartition(".vertex_positions")[0].rpartition(".")[2]
                if key.endswith(".vertex_positions") and shape in buffers:
                    scene.set_buffer(p, key, buffers[shape])
            dr.sync_thread()
            start = time.perf_counter()
            render._update_on_one_thread(p)
            dr.sync_thread()
            update[name].append(time.perf_counter() - start)
            start = time.perf_counter()
            mi.render(scenes[name], p, spp=16, seed=cfg.render.seed).numpy()
            shade[name].append(time.perf_counter() - start)

    def ratio(times: dict[str, list[float]], name: str) -> float:
        return statistics.median(np.array(times[name]) / np.array(times["meshes"]))

    return {
        "update_s_meshes": statistics.median(update["meshes"]),
        **{f"update_{n}_vs_meshes": ratio(update, n) for n in LAYOUTS[1:]},
        **{f"render16_{n}_vs_meshes": ratio(shade, n) for n in LAYOUTS[1:]},
    }


def aov_wrapper(
    config_path: str, cfg: config.JobConfig, built: rig.Rig, posed: Any, repeats: int
) -> dict:
    """Median per-repeat ratio, wrapped render over shading render + AOV pass."""
    import mitsuba as mi

    out = {}
    for spp in (16, 64):
        cfg_spp = config.load(config_path, {"spp": spp, "resolution": list(cfg.render.resolution)})
        renderer = render.Renderer(built, cfg_spp.camera, cfg_spp.render, "llvm_ad_rgb")
        renderer.frame(posed.skin[-1], parts={k: v[-1] for k, v in posed.parts.items()})
        wrapped = mi.load_dict(
            {
                "type": "aov",
                "aovs": "albedo:albedo,normal:sh_normal,position:position",
                "integrator": {
                    "type": "path",
                    "max_depth": cfg_spp.render.max_depth,
                    "hide_emitters": True,
                },
            }
        )
        ratios = []
        for _ in range(repeats):
            start = time.perf_counter()
            mi.render(renderer.scene, renderer.params, spp=renderer.spp, seed=0).numpy()
            mi.render(
                renderer.scene, integrator=renderer.aov_integrator, spp=renderer.aov_spp(), seed=0
            ).numpy()
            separate = time.perf_counter() - start
            start = time.perf_counter()
            mi.render(renderer.scene, integrator=wrapped, spp=renderer.spp, seed=0).numpy()
            ratios.append((time.perf_counter() - start) / separate)
        out[f"wrapped_vs_separate_{spp}spp"] = statistics.median(ratios)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(REPO / "configs" / "happiness.yaml"))
    parser.add_argument("--resolution", type=int, default=512)
    parser.add_argument("--repeats", type=int, default=8)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    cfg = config.load(args.config, {"resolution": [args.resolution, args.resolution]})
    render.select_variant("llvm")
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    built = rig.build(cfg)
    expr = runner.job_expression(cfg, built)
    # Frames on the way to the apex: skin, lower teeth and mouth all move.
    posed = runner.pose_frames(built, expr.factors[4 : 4 + max(2, args.repeats)])
    result = {
        "instancing": instancing(cfg, built, posed, args.repeats),
        "aov_wrapper": aov_wrapper(args.config, cfg, built, posed, args.repeats),
    }
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for group, figures in result.items():
            print(group + ": " + ", ".join(f"{k} {v:.3f}" for k, v in figures.items()))


if __name__ == "__main__":
    main()

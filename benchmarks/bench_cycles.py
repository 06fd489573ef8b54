"""Mimika against Blender Cycles at equal error, on the project's own posed head.

Needs the ``cycles`` extra (``pip install -e '.[cycles]'``, i.e. ``bpy==4.5.*``); without
it the script says so and exits 0. Plain script, ratios measured in one run::

    .venv/bin/python benchmarks/bench_cycles.py [--config configs/happiness.yaml]
        [--resolution 512] [--reference-spp 1024] [--quick] [--json]

Both renderers get the same posed mesh (the config's apex frame), camera, the
``three-point`` lights as one-sided rectangular area lights of the same size and
radiance, the same path length (Mitsuba ``max_depth`` 3 = Cycles 1 bounce), a box
pixel filter, a black transparent background and 2 threads. Two scenes:

``full``
    What a job renders: principled skin with the albedo, roughness and normal maps,
    eyes (principled, clear coat), teeth, mouth cavity.
``lambert``
    The skin only, Lambertian with the albedo texture.

Where the materials differ: Mitsuba's ``principled`` (Disney 2015) and Blender 4.5's
Principled BSDF (OpenPBR-like) share base colour, roughness and normal maps, but their
sheen models differ, Mitsuba's ``specular`` 0.45 becomes IOR 1.47 and the eye's clear
coat gloss 0.97 becomes coat roughness 0.03. Each renderer is therefore compared with
a high-spp reference of its own, never with the other's image.

Error = RMSE of linear RGB over head pixels (reference alpha > 0.99), corrected for
the reference's own noise (estimated from the undenoised sweep, removed from every
error, denoised ones included), and mean FLIP (LDR, sRGB over black) over the same pixels.
Times are CPU seconds of the process (both threads), which a busy machine disturbs
far less than wall time; wall seconds are reported beside them. The three error
levels are Cycles's own error at 16, 64 and 256 spp; Mimika's time to reach each is
interpolated (log-log) on its own spp sweep. Ratios are Cycles time / Mimika time
(> 1: Mimika is faster), render only and whole frame (render + AOVs + denoise + the
frame's JPG and EXR files on both sides; Mimika's EXR also holds the channel masks,
which Cycles does not make).

Cycles runs in a child process (Blender and Mitsuba each bundle Embree, TBB and OIDN);
``--avx2`` limits Dr.Jit's LLVM backend to 8-wide AVX2 code (Embree inside Mitsuba
still picks its own ISA, and Cycles is AVX2 already).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

INSTALL_HINT = "pip install -e '.[cycles]'  (Blender as a Python module: bpy 4.5, ~400 MB)"
CYCLES_LEVELS = (16, 64, 256)
"""Cycles spp whose errors define the three equal-error levels."""
CYCLES_SPP = (4, 16, 64, 256)
MIMIKA_SPP = (1, 4, 16, 36, 64, 144, 256, 576)
EXTRAPOLATE = 1.5
"""How far below a sweep's lowest error a target may lie and still be extrapolated."""
MITSUBA_DEPTH = 3
"""Mitsuba ``max_depth`` (camera ray + 2 segments) = Cycles ``max_bounces`` 1."""


def have_bpy() -> bool:
    """Whether ``bpy`` is importable (checked without importing it here)."""
    import importlib.util

    return importlib.util.find_spec("bpy") is not None


# --------------------------------------------------------------------------- inputs


def scene_inputs(config_path: str, resolution: int) -> dict:
    """Posed meshes, camera, lights and texture paths of the config's apex frame."""
    from pipeline import config
    from pipeline.face import rig
    from pipeline.jobs import runner
    from pipeline.render import camera, scene

    cfg = config.load(config_path, {"resolution": [resolution, resolution]})
    cfg = dataclasses.replace(cfg, render=dataclasses.replace(cfg.render, max_depth=MITSUBA_DEPTH))
    built = rig.build(cfg)
    expr = runner.job_expression(cfg, built)
    frame = int(expr.apex_frame)
    posed = runner.pose_frames(built, expr.factors[[frame]])
    cam = camera.build(camera.at_frame(cfg.camera, frame, cfg.n_frames), cfg.render.resolution)
    parts = []
    for part in scene.rendered_parts(built, cfg.render):
        positions = posed.parts[part.name][0] if part.name in posed.parts else part.positions
        parts.append((part, np.asarray(positions, np.float32)))
    return {
        "cfg": cfg,
        "rig": built,
        "frame": frame,
        "skin": np.asarray(posed.skin[0], np.float32),
        "parts": parts,
        "posed": posed,
        "camera": cam,
        "lights": scene.LIGHTING[cfg.render.lighting],
    }


def write_spec(inputs: dict, path: Path) -> None:
    """Everything the Cycles child needs, as one npz (meshes) + json (the rest)."""
    built, cfg = inputs["rig"], inputs["cfg"]
    arrays = {
        "skin_positions": inputs["skin"],
        "skin_faces": built.skin.faces,
        "skin_uvs": built.skin.uvs,
    }
    parts = []
    for part, positions in inputs["parts"]:
        if part.role == "cornea":
            continue
        arrays[f"{part.name}_positions"] = positions
        arrays[f"{part.name}_faces"] = part.faces
        if part.uvs is not None:
            arrays[f"{part.name}_uvs"] = part.uvs
        parts.append({"name": part.name, "role": part.role, "uvs": part.uvs is not None})
    np.savez(path.with_suffix(".npz"), **arrays)
    cam = inputs["camera"]
    spec = {
        "resolution": list(cfg.render.resolution),
        "fov": cfg.camera.fov,
        "world_from_camera": cam.world_from_camera.tolist(),
        "lights": [dataclasses.asdict(light) for light in inputs["lights"]],
        "textures": {k: str(v) for k, v in built.textures.items()},
        "parts": parts,
        "bounces": MITSUBA_DEPTH - 2,
    }
    path.with_suffix(".json").write_text(json.dumps(spec))


# --------------------------------------------------------------------------- errors


def head_mask(reference: np.ndarray) -> np.ndarray:
    """Pixels fully covered by the head in a reference RGBA image."""
    return reference[..., 3] > 0.99


def rmse(image: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """RMSE of linear RGB over ``mask``."""
    return float(np.sqrt(np.mean((image[..., :3][mask] - reference[..., :3][mask]) ** 2)))


def mean_flip(image: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """Mean LDR FLIP over ``mask`` of the images as sRGB over black."""
    import flip_evaluator

    from pipeline.outputs.writers import srgb_from_linear

    def ldr(rgba: np.ndarray) -> np.ndarray:
        return srgb_from_linear(rgba[..., :3]).astype(np.float32) / 255.0

    error_map, _, _ = flip_evaluator.evaluate(
        ldr(reference), ldr(image), "LDR", applyMagma=False, computeMeanError=False
    )
    return float(
        np.asarray(error_map)[..., 0][mask].mean()
        if np.asarray(error_map).ndim == 3
        else np.asarray(error_map)[mask].mean()
    )


def reference_noise(errors: dict[int, float], reference_spp: int) -> float:
    """Variance of the reference's own noise, from an undenoised sweep: between its
    highest point n and the reference, noise variance is taken to fall as 1/spp, so
    e_n^2 = v_n + v_ref with v_ref = v_n n / n_ref."""
    n = max(k for k in errors if k < reference_spp)
    ratio = n / reference_spp
    return errors[n] ** 2 * ratio / (1.0 + ratio)


def corrected(errors: dict[int, float], v_ref: float) -> dict[int, float]:
    """RMSE with the reference's noise removed: sqrt(e^2 - v_ref). Valid for denoised
    images too, since the reference's noise is independent of the image's own error."""
    return {k: math.sqrt(max(e**2 - v_ref, 1e-12)) for k, e in errors.items()}


def time_to_error(sweep: list[tuple[float, float]], target: float) -> tuple[float, bool]:
    """Seconds to reach ``target`` error on a (seconds, error) sweep, log-log interpolated;
    the flag says the target lay outside the sweep (then the end segment is extended,
    down to ``EXTRAPOLATE`` times below the sweep's lowest error; below that: inf)."""
    points = sorted(sweep)
    logs = [(math.log(t), math.log(max(e, 1e-9))) for t, e in points]
    for (t0, e0), (t1, e1) in zip(logs, logs[1:], strict=False):
        if e1 <= math.log(target) <= e0 and e0 != e1:
            f = (math.log(target) - e0) / (e1 - e0)
            return math.exp(t0 + f * (t1 - t0)), False
    (t0, e0), (t1, e1) = logs[:2] if math.log(target) > logs[0][1] else logs[-2:]
    if math.log(target) < min(e for _, e in logs) - math.log(EXTRAPOLATE):
        return math.inf, True  # far below anything the sweep reached: not reached
    slope = (t1 - t0) / (e1 - e0) if e1 != e0 else 0.0
    return math.exp(t0 + slope * (math.log(target) - e0)), True


# --------------------------------------------------------------------------- Mimika


def set_avx2() -> str:
    """Make Dr.Jit's LLVM backend emit 8-wide AVX2 code (``jit_llvm_set_target``, which
    Dr.Jit 1.5 exports from libdrjit-core but not to Python); returns the target."""
    import ctypes

    import drjit as dr

    core = ctypes.CDLL(str(Path(dr.__file__).parent / "libdrjit-core.so"))
    set_target = core._Z19jit_llvm_set_targetPKcS0_j
    set_target.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_uint32]
    set_target(b"haswell", b"+avx,+avx2,+fma,+f16c,+sse4.2,-avx512f", 8)
    width = core._Z21jit_llvm_vector_widthv
    width.restype = ctypes.c_uint32
    return f"haswell, {width()} lanes"


class Mimika:
    """One scene (full or lambert) of Mimika's renderer, timed by spp."""

    def __init__(self, inputs: dict, full: bool):
        from pipeline.render import render

        cfg = inputs["cfg"]
        self.inputs, self.full = inputs, full
        self.variant = render.select_variant("llvm")
        self.renderer = render.Renderer(
            inputs["rig"], cfg.camera, cfg.render, self.variant, with_masks=True
        )
        self.mask_names = self.renderer.mask_names
        if not full:
            import mitsuba as mi

            from pipeline.render import scene

            d = scene.scene_dict(mi, inputs["rig"], cfg.camera, cfg.render)
            for part in scene.rendered_parts(inputs["rig"], cfg.render):
                del d[part.name]
            d["skin"] = scene.mesh(
                mi,
                inputs["rig"].skin,
                {
                    "type": "diffuse",
                    "reflectance": {
                        "type": "bitmap",
                        "filename": str(inputs["rig"].textures["skin_albedo"]),
                    },
                },
            )
            self.renderer.scene = mi.load_dict(d)
            self.renderer.params = mi.traverse(self.renderer.scene)
            self.renderer.part_names = set()
        self.parts = {p.name: pos for p, pos in inputs["parts"]} if full else {}
        self.skin = inputs["skin"]
        # The posed parts (lower teeth and mouth with the jaw, lashes with the lids) go
        # into the scene here, once: ``render_passes`` uploads them, but a render-only
        # frame does not, so the reference and the undenoised sweep used to show them at
        # rest while every denoised frame showed them posed (RMSE 0.067 between the two
        # at 256^2), an error floor under every denoised frame.
        self.renderer.set_pose(self.skin, self.parts)
        self.renderer.params.update()
        from pipeline.jobs import runner

        self.expr = runner.job_expression(cfg, inputs["rig"])

    def frame(self, spp: int, denoise: bool, files: Path | None = None, moved: bool = False):
        """(cpu s, wall s, rgba) of a frame at ``spp``: the render only, or with ``files``
        the whole frame (AOVs, denoising, masks and the JPG + EXR written there); with
        ``moved`` the skin was moved and its upload and BVH rebuild count too."""
        import mitsuba as mi

        from pipeline.jobs import frame
        from pipeline.render import scene

        r = self.renderer
        r.spp, r.denoise = spp, denoise
        r.mask_names = self.mask_names if files is not None else ()
        skin = self.skin
        if not moved:
            scene.set_buffer(r.params, scene.SKIN_POSITIONS, skin)
            r.params.update()
            r._uploaded.clear()
        c0, w0 = time.process_time(), time.perf_counter()
        if files is None and not denoise:
            if moved:
                scene.set_buffer(r.params, scene.SKIN_POSITIONS, skin)
                r.params.update()
            rgba = np.array(mi.render(r.scene, r.params, spp=spp, seed=0), np.float32)
        else:
            passes = r.render_passes(skin, parts=self.parts)
            if files is None:
                rgba = passes.finish().rgba
            else:
                cfg = self.inputs["cfg"]
                cfg = dataclasses.replace(
                    cfg, output=dataclasses.replace(cfg.output, kinds=("jpg", "exr"))
                )
                frame.write_frame(
                    frame.FrameRecord(
                        config=cfg, rig=self.inputs["rig"], job_dir=files,
                        index=self.inputs["frame"], camera=cfg.camera, passes=passes,
                        expr=self.expr, input_hash="bench", deform_s=0.0,
                    )
                )  # fmt: skip
                rgba = passes.rgba
        return time.process_time() - c0, time.perf_counter() - w0, rgba


def speed_child(config_path: str, resolution: str, mode: str) -> None:
    """Child process: CPU seconds of a 64-spp full-scene render, native or AVX2."""
    from pipeline import jit

    jit.prepare_llvm()
    import drjit as dr

    dr.set_thread_count(2)
    target = set_avx2() if mode == "avx2" else "native"
    mim = Mimika(scene_inputs(config_path, int(resolution)), True)
    mim.frame(4, False)
    cpu = sorted(mim.frame(64, False)[0] for _ in range(3))[1]
    print(json.dumps({"mode": mode, "target": target, "cpu_s": cpu}))


def avx2_slowdown(config_path: str, resolution: int, rounds: int = 2) -> dict:
    """Mimika's CPU time per 64-spp frame with Dr.Jit held to AVX2 over its native
    (AVX-512 here) code, each in a fresh process with its own kernel cache."""
    times: dict[str, list[float]] = {"native": [], "avx2": []}
    target = ""
    for _ in range(rounds):
        for mode in ("native", "avx2"):
            with tempfile.TemporaryDirectory() as cache:
                env = dict(os.environ, DRJIT_CACHE_DIR=cache, PYTHONPATH=str(REPO))
                out = subprocess.run(
                    [sys.executable, __file__, "--speed-child", config_path, str(resolution), mode],
                    check=True, capture_output=True, text=True, env=env, cwd=REPO, timeout=1800,
                )  # fmt: skip
            row = json.loads(out.stdout.strip().splitlines()[-1])
            times[mode].append(row["cpu_s"])
            target = row["target"] if mode == "avx2" else target
    native, avx2 = min(times["native"]), min(times["avx2"])
    return {"native_cpu_s": native, "avx2_cpu_s": avx2, "avx2_over_native": avx2 / native,
            "avx2_target": target}  # fmt: skip


# --------------------------------------------------------------------------- Cycles


def run_cycles(spec: Path, runs: list[dict], out: Path, timeout: float) -> list[dict]:
    """Render ``runs`` ({spp, denoise, full, whole}) in a Cycles child; returns them
    with cpu/wall seconds and the image (loaded from the child's npz)."""
    job = out / "runs.json"
    job.write_text(json.dumps(runs))
    env = dict(os.environ, PYTHONPATH=str(REPO))
    subprocess.run(
        [sys.executable, __file__, "--cycles-child", str(spec), str(job), str(out)],
        check=True, timeout=timeout, env=env, cwd=REPO,
    )  # fmt: skip
    results = json.loads((out / "results.json").read_text())
    for k, result in enumerate(results):
        result["rgba"] = np.load(out / f"cycles_{k}.npy")
    return results


def cycles_child(spec_path: str, runs_path: str, out_dir: str) -> None:
    """The child process: build the Cycles scene once per material set, render runs."""
    import bpy
    from mathutils import Matrix

    from pipeline.outputs import writers

    spec = json.loads(Path(spec_path).with_suffix(".json").read_text())
    arrays = np.load(Path(spec_path).with_suffix(".npz"))
    out = Path(out_dir)
    runs = json.loads(Path(runs_path).read_text())

    def image(path: str, colour: bool):
        img = bpy.data.images.load(path, check_existing=True)
        img.colorspace_settings.name = "sRGB" if colour else "Non-Color"
        return img

    def material(name: str, kind: str, full: bool):
        mat = bpy.data.materials.new(name)
        mat.use_nodes = True
        nodes, links = mat.node_tree.nodes, mat.node_tree.links
        nodes.clear()
        output = nodes.new("ShaderNodeOutputMaterial")
        tex = spec["textures"]

        def texture(key: str, colour: bool):
            node = nodes.new("ShaderNodeTexImage")
            node.image = image(tex[key], colour)
            node.interpolation = "Linear"
            return node

        if kind == "mouth" or (kind == "skin" and not full):
            bsdf = nodes.new("ShaderNodeBsdfDiffuse")
            if kind == "skin":
                links.new(texture("skin_albedo", True).outputs["Color"], bsdf.inputs["Color"])
            else:
                bsdf.inputs["Color"].default_value = (0.20, 0.05, 0.05, 1.0)
            links.new(bsdf.outputs["BSDF"], output.inputs["Surface"])
            return mat
        bsdf = nodes.new("ShaderNodeBsdfPrincipled")
        ins = bsdf.inputs
        ins["Metallic"].default_value = 0.0
        if kind == "skin":
            links.new(texture("skin_albedo", True).outputs["Color"], ins["Base Color"])
            if "skin_roughness" in tex:
                links.new(texture("skin_roughness", False).outputs["Color"], ins["Roughness"])
            else:
                ins["Roughness"].default_value = 0.52
            ins["IOR"].default_value = 1.47  # Mitsuba specular 0.45
            ins["Sheen Weight"].default_value = 0.2
            if "skin_normal" in tex:
                normal_map = nodes.new("ShaderNodeNormalMap")
                links.new(
                    texture("skin_normal", False).outputs["Color"], normal_map.inputs["Color"]
                )
                links.new(normal_map.outputs["Normal"], ins["Normal"])
        elif kind == "eye":
            links.new(texture("eye_albedo", True).outputs["Color"], ins["Base Color"])
            ins["Roughness"].default_value = 0.25
            ins["IOR"].default_value = 1.5
            ins["Coat Weight"].default_value = 1.0
            ins["Coat Roughness"].default_value = 0.03
        else:  # teeth
            ins["Base Color"].default_value = (0.80, 0.76, 0.66, 1.0)
            ins["Roughness"].default_value = 0.3
            ins["IOR"].default_value = 1.5
        links.new(bsdf.outputs["BSDF"], output.inputs["Surface"])
        return mat

    def mesh_object(name: str, kind: str, full: bool):
        positions = arrays[f"{name}_positions"]
        faces = arrays[f"{name}_faces"].astype(np.int32)
        me = bpy.data.meshes.new(name)
        me.vertices.add(len(positions))
        me.vertices.foreach_set("co", positions.ravel())
        me.loops.add(faces.size)
        me.loops.foreach_set("vertex_index", faces.ravel())
        me.polygons.add(len(faces))
        me.polygons.foreach_set("loop_start", np.arange(0, faces.size, 3, dtype=np.int32))
        if f"{name}_uvs" in arrays:
            layer = me.uv_layers.new(name="uv")
            layer.data.foreach_set("uv", arrays[f"{name}_uvs"][faces].ravel())
        me.update()
        me.polygons.foreach_set("use_smooth", np.ones(len(faces), bool))
        me.materials.append(material(f"{name}_mat", kind, full))
        obj = bpy.data.objects.new(name, me)
        bpy.context.scene.collection.objects.link(obj)
        return obj

    def build(full: bool):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = bpy.context.scene
        scene.render.engine = "CYCLES"
        c = scene.cycles
        c.device = "CPU"
        c.use_adaptive_sampling = False
        c.max_bounces = c.diffuse_bounces = c.glossy_bounces = spec["bounces"]
        c.transmission_bounces = spec["bounces"]
        c.volume_bounces = 0
        c.transparent_max_bounces = 0
        c.sample_clamp_direct = c.sample_clamp_indirect = 0.0  # Mitsuba does not clamp
        c.blur_glossy = 0.0
        c.caustics_reflective = c.caustics_refractive = True
        c.pixel_filter_type = "BOX"
        c.filter_width = 1.0
        c.seed = 0
        c.use_animated_seed = False
        scene.render.threads_mode = "FIXED"
        scene.render.threads = 2
        scene.render.use_persistent_data = True  # an animation re-syncs only what moved
        scene.render.film_transparent = True
        scene.render.resolution_x, scene.render.resolution_y = spec["resolution"]
        scene.render.resolution_percentage = 100
        scene.view_settings.view_transform = "Standard"
        scene.world = bpy.data.worlds.new("black")
        scene.world.color = (0.0, 0.0, 0.0)
        settings = scene.render.image_settings
        settings.file_format, settings.color_mode, settings.color_depth = "OPEN_EXR", "RGBA", "32"
        skin = mesh_object("skin", "skin", full)
        if full:
            for part in spec["parts"]:
                mesh_object(part["name"], part["role"], full)
        cam = bpy.data.cameras.new("camera")
        cam.sensor_fit = "HORIZONTAL"
        cam.angle = math.radians(spec["fov"])
        cam.clip_start, cam.clip_end = 0.01, 100.0
        cam_obj = bpy.data.objects.new("camera", cam)
        m = np.asarray(spec["world_from_camera"])
        m[:3, 2] *= -1.0  # Blender cameras look down -Z
        cam_obj.matrix_world = Matrix(m.tolist())
        scene.collection.objects.link(cam_obj)
        scene.camera = cam_obj
        for light in spec["lights"]:
            data = bpy.data.lights.new(light["name"], "AREA")
            data.shape = "RECTANGLE"
            data.size, data.size_y = light["size"]
            radiance = np.asarray(light["radiance"])
            area = light["size"][0] * light["size"][1]
            # Cycles: a W-watt area light of area A emits radiance W / (pi A) per colour unit.
            data.energy = float(radiance.max() * math.pi * area)
            data.color = tuple(radiance / radiance.max())
            obj = bpy.data.objects.new(light["name"], data)
            position = np.asarray(light["position"])
            forward = -position / np.linalg.norm(position)  # toward the head centre
            right = np.cross(forward, [0.0, 1.0, 0.0])
            right /= np.linalg.norm(right)
            up = np.cross(right, forward)
            # The rectangle's axes as Mitsuba's look_at puts them (x sign aside: a rectangle
            # is symmetric), right-handed, emitting along Blender's local -Z.
            frame = np.eye(4)
            frame[:3, 0], frame[:3, 1], frame[:3, 2] = right, up, -forward
            frame[:3, 3] = position
            obj.matrix_world = Matrix(frame.tolist())
            obj.visible_camera = False
            scene.collection.objects.link(obj)
        return scene, skin

    results, built_for = [], None
    scene = skin = None
    for k, run in enumerate(runs):
        if built_for != run["full"]:
            scene, skin = build(run["full"])
            built_for = run["full"]
            layer = scene.view_layers[0]
        c = scene.cycles
        c.samples = run["spp"]
        c.use_denoising = run["denoise"]
        c.denoiser = "OPENIMAGEDENOISE"
        c.denoising_input_passes = "RGB_ALBEDO_NORMAL"
        c.denoising_use_gpu = False
        whole = run.get("whole", False)
        layer.use_pass_z = layer.use_pass_normal = layer.use_pass_diffuse_color = whole
        settings = scene.render.image_settings
        settings.file_format = "OPEN_EXR_MULTILAYER" if whole else "OPEN_EXR"
        settings.color_mode, settings.color_depth = "RGBA", "32"
        target = out / f"cycles_{k}.exr"
        scene.render.filepath = str(target)
        if run.get("move"):
            # An animation frame: new skin positions, as a rig would write them.
            co = arrays["skin_positions"] + np.float32(run["move"])
            skin.data.vertices.foreach_set("co", co.ravel())
            skin.data.update()
        c0, w0 = time.process_time(), time.perf_counter()
        bpy.ops.render.render(write_still=True)
        if whole:
            settings.file_format = "JPEG"
            settings.color_mode = "RGB"
            bpy.data.images["Render Result"].save_render(str(out / f"cycles_{k}.jpg"))
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        channels = writers.read_exr(target)
        if whole:  # multilayer: pick the combined pass
            names = {n.rsplit(".", 1)[-1]: n for n in channels if ".Combined." in n}
            rgba = np.stack([channels[names[c]] for c in "RGBA"], -1)
        else:
            rgba = np.stack([channels[c] for c in "RGBA"], -1)
        np.save(out / f"cycles_{k}.npy", rgba.astype(np.float32))
        results.append(dict(run, cpu=cpu, wall=wall))
    (out / "results.json").write_text(json.dumps(results))


# --------------------------------------------------------------------------- race


def race(config_path: str, resolution: int, reference_spp: int, quick: bool, avx2: bool,
         log=print) -> dict:  # fmt: skip
    """The whole comparison; returns the result dict (see ``main`` for its keys)."""
    from pipeline import jit

    jit.prepare_llvm()
    import drjit as dr

    dr.set_thread_count(2)
    target = set_avx2() if avx2 else "native"
    inputs = scene_inputs(config_path, resolution)
    work = Path(tempfile.mkdtemp(prefix="bench_cycles_"))
    spec = work / "spec"
    write_spec(inputs, spec)
    cycles_spp = CYCLES_SPP[:3] if quick else CYCLES_SPP
    levels = CYCLES_LEVELS[:2] if quick else CYCLES_LEVELS
    mimika_spp = MIMIKA_SPP[:6] if quick else MIMIKA_SPP
    result: dict = {"resolution": resolution, "reference_spp": reference_spp,
                    "llvm_target": target, "scenes": {}}  # fmt: skip
    for scene_name, full in (("full", True), ("lambert", False)):
        runs = [{"spp": reference_spp, "denoise": False, "full": full}]
        runs += [{"spp": s, "denoise": d, "full": full} for d in (False, True) for s in cycles_spp]
        if full:
            middle = levels[len(levels) // 2]
            runs += [
                {"spp": middle, "denoise": d, "full": full, "whole": True} for d in (False, True)
            ]
            runs += [{"spp": middle, "denoise": False, "full": full, "move": 1e-4 * k}
                     for k in (1, 2)]  # fmt: skip
        log(f"cycles {scene_name}: {len(runs)} renders (reference {reference_spp} spp) ...")
        cyc = run_cycles(spec, runs, work, timeout=3600)
        mim = Mimika(inputs, full)
        log(f"mimika {scene_name}: sweep ...")
        mim.frame(4, False)  # warm-up: kernels compile here
        _, _, m_ref = mim.frame(reference_spp, False)
        c_ref = cyc[0]["rgba"]
        from pipeline.outputs.writers import write_jpg

        for who, ref in (("cycles", c_ref), ("mimika", m_ref)):
            write_jpg(work / f"reference_{scene_name}_{who}.jpg", ref[..., :3])
        log(f"references: {work}/reference_{scene_name}_{{cycles,mimika}}.jpg")
        scene_result = {"brightness_cycles_over_mimika":
                        float(c_ref[..., :3][head_mask(c_ref)].mean()
                              / m_ref[..., :3][head_mask(m_ref)].mean())}  # fmt: skip
        for denoise in (False, True):
            key = "denoised" if denoise else "undenoised"
            c_rows = [r for r in cyc if r["denoise"] == denoise and r["spp"] in cycles_spp
                      and not r.get("whole") and not r.get("move")][: len(cycles_spp)]  # fmt: skip
            c_mask, m_mask = head_mask(c_ref), head_mask(m_ref)
            c_err = {r["spp"]: rmse(r["rgba"], c_ref, c_mask) for r in c_rows}
            m_rows = {}
            for s in mimika_spp:
                cpu, wall, rgba = mim.frame(s, denoise)
                m_rows[s] = (cpu, wall, rmse(rgba, m_ref, m_mask), mean_flip(rgba, m_ref, m_mask))
            m_err = {s: v[2] for s, v in m_rows.items()}
            if not denoise:  # estimated where noise falls as 1/spp, then used for both
                v_ref = {"c": reference_noise(c_err, reference_spp),
                         "m": reference_noise(m_err, reference_spp)}  # fmt: skip
                scene_result["reference_rmse"] = {
                    "cycles": math.sqrt(v_ref["c"]), "mimika": math.sqrt(v_ref["m"])}  # fmt: skip
            c_err, m_err = corrected(c_err, v_ref["c"]), corrected(m_err, v_ref["m"])
            c_flip = {r["spp"]: mean_flip(r["rgba"], c_ref, c_mask) for r in c_rows}
            rows = []
            for level in levels:
                row = {"cycles_spp": level, "rmse": c_err[level], "flip": c_flip[level]}
                c_cpu = next(r["cpu"] for r in c_rows if r["spp"] == level)
                for metric, c_value, m_values in (
                    ("rmse", c_err[level], m_err),
                    ("flip", c_flip[level], {s: v[3] for s, v in m_rows.items()}),
                ):
                    sweep = [(m_rows[s][0], m_values[s]) for s in m_rows]
                    m_cpu, outside = time_to_error(sweep, c_value)
                    row[f"{metric}_cycles_cpu_s"] = c_cpu
                    row[f"{metric}_mimika_cpu_s"] = m_cpu
                    row[f"{metric}_ratio"] = c_cpu / m_cpu
                    row[f"{metric}_extrapolated"] = outside
                rows.append(row)
            scene_result[key] = {
                "levels": rows,
                "cycles_sweep": {s: {"cpu_s": next(r["cpu"] for r in c_rows if r["spp"] == s),
                                     "wall_s": next(r["wall"] for r in c_rows if r["spp"] == s),
                                     "rmse": c_err[s], "flip": c_flip[s]} for s in c_err},
                "mimika_sweep": {s: {"cpu_s": v[0], "wall_s": v[1], "rmse": m_err[s],
                                     "flip": v[3]} for s, v in m_rows.items()},
            }  # fmt: skip
        if full:
            # Whole frame at the middle level: each side's fixed cost of AOVs, denoising and
            # files (whole-frame cpu minus render-only cpu at the same spp), added to its
            # render time at equal error.
            files = work / "mimika_out"
            for denoise in (False, True):
                key = "denoised" if denoise else "undenoised"
                mim.frame(middle, denoise, files)  # warm-up
                m_whole, _, _ = mim.frame(middle, denoise, files)
                m_render = scene_result[key]["mimika_sweep"].get(middle, {}).get("cpu_s")
                if m_render is None:
                    m_render, _, _ = mim.frame(middle, denoise)
                c_whole = next(r["cpu"] for r in cyc if r.get("whole") and r["denoise"] == denoise)
                c_render = scene_result[key]["cycles_sweep"][middle]["cpu_s"]
                m_fixed, c_fixed = max(m_whole - m_render, 0.0), max(c_whole - c_render, 0.0)
                row = next(r for r in scene_result[key]["levels"] if r["cycles_spp"] == middle)
                whole_ratio = (c_render + c_fixed) / (row["rmse_mimika_cpu_s"] + m_fixed)
                scene_result[key]["whole_frame"] = {
                    "cycles_fixed_cpu_s": c_fixed, "mimika_fixed_cpu_s": m_fixed,
                    "ratio_at_equal_rmse": whole_ratio}  # fmt: skip
            moves = [r for r in cyc if r.get("move")]
            m_moves = []
            for k in (1, 2):
                mim.skin = inputs["skin"] + np.float32(1e-4 * k)
                cpu, _, _ = mim.frame(middle, False, moved=True)
                m_moves.append(cpu)
            mim.skin = inputs["skin"]
            scene_result["animation_frame"] = {
                "spp": middle,
                "cycles_cpu_s": float(np.median([r["cpu"] for r in moves])),
                "mimika_cpu_s": float(np.median(m_moves)),
            }
            scene_result["animation_frame"]["ratio"] = (
                scene_result["animation_frame"]["cycles_cpu_s"]
                / scene_result["animation_frame"]["mimika_cpu_s"]
            )
        result["scenes"][scene_name] = scene_result
    full = result["scenes"]["full"]
    result["cycles_undenoised"] = full["undenoised"]["whole_frame"]["ratio_at_equal_rmse"]
    result["cycles_denoised"] = full["denoised"]["whole_frame"]["ratio_at_equal_rmse"]
    return result


def summary_lines(result: dict) -> list[str]:
    """Printable lines of a ``race`` result."""
    lines = [f"cycles race {result['resolution']}^2, references {result['reference_spp']} spp, "
             f"Dr.Jit LLVM target {result['llvm_target']}  (ratios: Cycles CPU s / Mimika CPU s "
             "at equal error, > 1 = Mimika faster)"]  # fmt: skip
    for name, scene in result["scenes"].items():
        lines.append(
            f"  {name}: brightness Cycles/Mimika {scene['brightness_cycles_over_mimika']:.3f}"
        )
        for key in ("undenoised", "denoised"):
            for row in scene[key]["levels"]:
                flags = "*" if row["rmse_extrapolated"] or row["flip_extrapolated"] else ""
                lines.append(
                    f"    {key:10s} at Cycles {row['cycles_spp']:3d} spp: rmse {row['rmse']:.4f} "
                    f"ratio {row['rmse_ratio']:.2f} | flip {row['flip']:.4f} ratio "
                    f"{row['flip_ratio']:.2f}{flags}"
                )
            if "whole_frame" in scene[key]:
                w = scene[key]["whole_frame"]
                lines.append(
                    f"    {key:10s} whole frame ratio {w['ratio_at_equal_rmse']:.2f} (fixed cost "
                    f"Cycles {w['cycles_fixed_cpu_s']:.2f} cpu-s, "
                    f"Mimika {w['mimika_fixed_cpu_s']:.2f})"
                )
        if "animation_frame" in scene:
            a = scene["animation_frame"]
            lines.append(
                f"    animation frame (mesh update + render, {a['spp']} spp): Cycles "
                f"{a['cycles_cpu_s']:.2f} cpu-s, Mimika {a['mimika_cpu_s']:.2f}, "
                f"ratio {a['ratio']:.2f}"
            )
    lines.append("  (* = outside Mimika's sweep, extrapolated)")
    if "avx2" in result:
        a = result["avx2"]
        lines.append(
            f"  Dr.Jit held to AVX2 ({a['avx2_target']}): Mimika render CPU "
            f"x{a['avx2_over_native']:.2f} of native (the render-time ratios shrink by it)"
        )
    return lines


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--cycles-child":
        cycles_child(*sys.argv[2:5])
        return
    if len(sys.argv) > 1 and sys.argv[1] == "--speed-child":
        speed_child(*sys.argv[2:5])
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(REPO / "configs" / "happiness.yaml"))
    parser.add_argument("--resolution", type=int, default=512)
    parser.add_argument("--reference-spp", type=int, default=1024)
    parser.add_argument("--quick", action="store_true", help="fewer spp, two error levels")
    parser.add_argument("--avx2", action="store_true", help="Dr.Jit emits AVX2 (8-wide) code")
    parser.add_argument(
        "--no-avx2-check", action="store_true", help="skip the AVX2-vs-native render timing"
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if not have_bpy():
        print(f"bench_cycles: skipped, bpy (Blender) is not installed: {INSTALL_HINT}")
        return
    result = race(args.config, args.resolution, args.reference_spp, args.quick, args.avx2)
    if not args.no_avx2_check:
        result["avx2"] = avx2_slowdown(args.config, args.resolution)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print("\n".join(summary_lines(result)))


if __name__ == "__main__":
    main()

"""Frame loop side of Mitsuba: variant choice, one scene built once, poses in, pixels out.

Takes a rig, the camera/render config and per-frame poses ``(V, 3)``; gives a
``Frame`` of numpy arrays. The scene is loaded once; each frame only writes the
mesh buffers that changed and calls ``params.update()``: Mitsuba 3.9 then recomputes
the skin's vertex normals (one Dr.Jit kernel) and rebuilds Embree's BVH of the whole
scene (no refit; one dirty part costs as much as the skin), which is most of that
call. ``render_passes`` does the work that needs the scene (update, shading, AOV and
mask passes); ``Passes.finish`` the numpy rest, so that it can run on another thread
while the next frame renders. Sampler seed and the box filter are fixed, so a config
renders the same pixels on every run on one machine.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.config import CameraConfig, RenderConfig
from pipeline.errors import RenderError
from pipeline.face.records import Rig
from pipeline.render import camera as pipeline_camera
from pipeline.render import scene, wrinkles
from pipeline.render.variant import VARIANTS, select_variant  # noqa: F401 (callers' names)

LOG = logging.getLogger(__name__)

ON_SURFACE = 2e-5
"""Metres a mask-pass hit may lie off the skin triangle it names (float32 rounding)."""
AOV_SPP = 4
"""Samples for the albedo/normal/depth pass: these converge far faster than shading."""
GUIDE_SHARE = 4
"""With denoising, the AOV pass takes ``spp // GUIDE_SHARE`` samples (at least ``AOV_SPP``):
OIDN's result is only as clean as its albedo and normal guides (one demo frame at 256^2,
64 spp: 16-spp guides cut the denoised error by ~13 % for ~5 % more time; 5 % more shading
samples would cut it by ~3 %)."""


@dataclass(frozen=True)
class Frame:
    """One rendered frame, linear float32, ``(H, W, C)`` with row 0 on top.

    rgba : (H, W, 4)
        Premultiplied radiance and coverage (no background).
    albedo : (H, W, 3)
    normal : (H, W, 3)
        World-space (= head-space) shading normal, zero where nothing was hit.
    depth : (H, W)
        Camera-space depth (along the view axis) in metres, of the mean hit point
        in the pixel; +inf where nothing was hit.
    masks : dict of str to (H, W)
        Per channel, its influence on the skin seen through each pixel (0 off the
        skin), from one sample per pixel: exact on the surface, aliased at edges.
    timings : dict
        Seconds spent in ``update`` (vertex upload + BVH), ``render``, ``aov``.
    """

    rgba: np.ndarray
    albedo: np.ndarray
    normal: np.ndarray
    depth: np.ndarray
    masks: dict[str, np.ndarray] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)

    def composited(self, background: tuple[float, float, float]) -> np.ndarray:
        """``(H, W, 3)`` colour over a constant linear background."""
        alpha = self.rgba[..., 3:4]
        return self.rgba[..., :3] + (1.0 - alpha) * np.asarray(background, np.float32)


class Renderer:
    """Holds the loaded scene and renders poses of the skin into ``Frame`` objects."""

    def __init__(
        self,
        rig: Rig,
        camera: CameraConfig,
        render: RenderConfig,
        variant: str,
        with_masks: bool = False,
    ):
        import mitsuba as mi

        self.variant = variant
        try:
            mi.set_variant(variant)
            self._mi = mi
            with _one_thread():
                self.scene = mi.load_dict(scene.scene_dict(mi, rig, camera, render))
        except Exception as exc:  # Mitsuba reports plugin/file problems as RuntimeError
            raise RenderError(f"building the Mitsuba scene failed: {exc}") from None
        self.params = mi.traverse(self.scene)
        self.part_names = {part.name for part in scene.rendered_parts(rig, render)}
        self.strand_radii = {g.name: g.radii for g in rig.grooms}
        """Strand shapes (``bsplinecurve``) by name, with their radii."""
        # The multijitter sampler renders the next rows x columns count; render with that
        # count (Mitsuba would otherwise warn on every frame) and say so once.
        self.spp = self.scene.sensors()[0].sampler().sample_count()
        if self.spp != render.spp:
            LOG.info(
                f"spp {render.spp} rounded up to {self.spp} (multijitter needs rows x columns)"
            )
        self.seed = render.seed
        self.aov_integrator = mi.load_dict(
            {"type": "aov", "aovs": "albedo:albedo,normal:sh_normal,position:position"}
        )
        self.camera = pipeline_camera.build(camera, render.resolution)
        self.camera_config = camera
        self.resolution = render.resolution
        self.denoise = render.denoise
        self.faces = rig.skin.faces
        # Channels that move no skin vertex (head pose, gaze) would give empty masks.
        weights = rig.channel_weights() if with_masks else np.zeros((0, rig.n_vertices))
        keep = [k for k in range(len(weights)) if weights[k].any()]
        self.mask_names = tuple(rig.channel_names[k] for k in keep)
        self.influence_by_channel = np.ascontiguousarray(weights[keep], np.float32)  # (K, V)
        self.channel_faces = (self.influence_by_channel[:, self.faces] > 0).any(-1)  # (K, F)
        self._uploaded: dict[str, np.ndarray] = {}  # mesh buffers as last written
        self.mask_integrator = mi.load_dict(
            {
                "type": "aov",
                "aovs": "prim:prim_index,position:position,distance:depth",
            }
        )
        self.wrinkles = wrinkles.blender(self.params, rig.textures, render.mode)
        self.wrinkle_floor = getattr(rig, "wrinkle_floor", None)
        if self.wrinkles is not None:
            self._warm_up_wrinkles()

    def _warm_up_wrinkles(self) -> None:
        """Crease the normal map and smooth it again, each followed by an update with no
        change, so that the kernels of the blend, of Mitsuba's texture refresh and of its
        read-back are compiled here, not in the first frames that crease the skin or hold
        still. The scene's own blender, not a copy: a kernel's hash depends on its
        buffers' alignment. Leaves the base map bit for bit (zero weights add zeros)."""
        shape = self.wrinkles.weights.shape
        for weights in (np.full(shape, 0.5, np.float32), np.zeros(shape, np.float32)):
            self.wrinkles.set(weights)
            _update_on_one_thread(self.params)
            _update_on_one_thread(self.params)

    def aov_spp(self) -> int:
        """Samples of the AOV pass: ``AOV_SPP``, or ``spp // GUIDE_SHARE`` when denoising."""
        return max(AOV_SPP, self.spp // GUIDE_SHARE) if self.denoise else AOV_SPP

    def frame(
        self,
        pose: np.ndarray,
        camera: CameraConfig | None = None,
        parts: dict[str, np.ndarray] | None = None,
        updates: dict[str, Any] | None = None,
        aus: Mapping[str, float] | None = None,
    ) -> Frame:
        """Render one pose of the skin: ``render_passes`` then ``Passes.finish``.

        Parameters
        ----------
        pose : (V, 3) float32
            Skin vertex positions, head space, in the rig's vertex order.
        camera
            This frame's camera (a turntable moves it); None keeps the current one.
        parts : dict of str to (Vp, 3) float32
            Posed positions of parts that move with the face (lower teeth with the
            jaw, eyes with the head), by part name.
        updates : dict of str to value
            Further ``mi.traverse`` parameters to set for this frame (a texture's
            data, say), applied before the scene is updated.
        aus : dict of str to float
            This frame's AU intensities (``AU12``, ``L12``, ...), which crease the skin's
            normal map (``pipeline.render.wrinkles``); None renders no wrinkles.
        """
        return self.render_passes(pose, camera, parts, updates, aus).finish()

    def render_passes(
        self,
        pose: np.ndarray,
        camera: CameraConfig | None = None,
        parts: dict[str, np.ndarray] | None = None,
        updates: dict[str, Any] | None = None,
        aus: Mapping[str, float] | None = None,
    ) -> Passes:
        """Everything of a frame that needs the scene (arguments as ``frame``): update it
        and run the shading, AOV and mask passes. The rest (depth, denoising, masks) is
        numpy on the result and may run on another thread while the next frame renders."""
        mi = self._mi
        start = time.perf_counter()
        if camera is not None and camera != self.camera_config:
            self.camera_config = camera
            self.camera = pipeline_camera.build(camera, self.resolution)
            self.params["sensor.to_world"] = mi.Transform4f(
                scene.sensor_to_world(mi, camera).matrix
            )
        pose = self.set_pose(pose, parts)
        if self.wrinkles is not None:
            weights = wrinkles.layer_weights(aus or {})
            if self.wrinkle_floor is not None:
                weights = np.maximum(weights, self.wrinkle_floor)
            self.wrinkles.set(weights)
        for key, value in (updates or {}).items():
            self.params[key] = value
        _update_on_one_thread(self.params)
        updated = time.perf_counter()
        rgba = np.array(
            mi.render(self.scene, self.params, spp=self.spp, seed=self.seed), np.float32
        )
        rendered = time.perf_counter()
        aov = np.array(
            mi.render(
                self.scene, integrator=self.aov_integrator, spp=self.aov_spp(), seed=self.seed
            ),
            np.float32,
        )
        finished = time.perf_counter()
        timings = {
            "update": updated - start,
            "render": rendered - updated,
            "aov": finished - rendered,
        }
        mask_aov = None
        if self.mask_names:
            mask_aov = np.array(
                mi.render(self.scene, integrator=self.mask_integrator, spp=1, seed=self.seed),
                np.float32,
            )
            timings["masks"] = time.perf_counter() - finished
        return Passes(self, pose, rgba, aov, mask_aov, self.camera, timings)

    def set_pose(
        self, pose: np.ndarray, parts: Mapping[str, np.ndarray] | None = None
    ) -> np.ndarray:
        """Write the skin ``pose`` and the ``parts`` (arguments as ``frame``) into the
        scene's mesh buffers, for the next ``params.update()``; returns the pose as
        float32. Parts this scene leaves out (a cornea) are skipped."""
        pose = np.asarray(pose, np.float32)
        buffers = {scene.SKIN_POSITIONS: pose}
        for name, positions in (parts or {}).items():
            if name in self.part_names:
                buffers[f"{name}.vertex_positions"] = np.asarray(positions, np.float32)
            elif name in self.strand_radii:
                rows = scene.control_points(positions, self.strand_radii[name])
                buffers[f"{name}.control_points"] = rows
        for key, values in buffers.items():
            # An unchanged buffer is not rewritten: a dirty shape costs its share of the
            # BVH rebuild in params.update(), and most parts hold still most frames.
            if not np.array_equal(self._uploaded.get(key), values):
                scene.set_buffer(self.params, key, values)
                self._uploaded[key] = values.copy()
        return pose

    def hit_samples(self, count: int) -> np.ndarray:
        """``(count, H, W, 5) float32``: ``count`` one-sample passes of the scene as last
        updated (seeds ``seed + 1 ...``), each: triangle index, hit point (3), hit
        distance (0: nothing hit). For ``pipeline.render.segmentation``; one sample per pass, so
        the values are one hit's, never an average."""
        passes = [
            np.array(
                self._mi.render(
                    self.scene, integrator=self.mask_integrator, spp=1, seed=self.seed + 1 + k
                ),
                np.float32,
            )
            for k in range(count)
        ]
        return np.stack(passes)

    def set_light_rotation(self, lighting: str, degrees: float) -> None:
        """Turn the lights of this scene's preset ``lighting`` (or its environment map)
        about head-space +Y through the head centre by ``degrees`` from where
        ``scene.py`` puts them; the next frame's update applies it."""
        mi = self._mi
        turn = mi.ScalarTransform4f().rotate([0, 1, 0], degrees)
        if lighting == "environment":
            placed = {"environment": turn}
        else:
            placed = {
                light.name: turn @ scene.light_dict(mi, light)["to_world"]
                for light in scene.LIGHTING[lighting]
            }
        for name, to_world in placed.items():
            self.params[f"{name}.to_world"] = mi.Transform4f(to_world.matrix)

    def set_identity(self, rig: Rig) -> None:
        """Give the scene ``rig``'s in-memory albedo images (``Rig.images``: an identity's)
        and lash colour, in place of those of the rig it was built with (same topology and
        texture sizes). A texture the scene read from a file (8-bit) is left as it is."""
        roles = {"skin": "skin_albedo"}
        roles.update({p.name: f"{p.role}_albedo" for p in rig.parts if p.role == "eye"})
        images = getattr(rig, "images", {})
        lashes = getattr(rig, "colours", {}).get("lashes")
        self.wrinkle_floor = getattr(rig, "wrinkle_floor", None)
        for key in list(self.params.keys()):
            shape = key.partition(".")[0]
            current = self.params[key]
            if key.endswith("base_color.data") and roles.get(shape) in images:
                if "u8" not in type(current).__name__.lower():
                    image = np.ascontiguousarray(images[roles[shape]], np.float32)
                    self.params[key] = type(current)(image)
            elif key.endswith("base_color.value") and shape.startswith("lashes") and lashes:
                self.params[key] = type(current)(*map(float, lashes))
        self.set_grooms(rig)

    def set_grooms(self, rig: Rig) -> None:
        """Give the scene ``rig``'s strands at rest and their pigments, in place of those
        it holds; each groom must have the shape (strands, points) of the one it
        replaces, since a curve shape's size is fixed once loaded."""
        held = {name: radii.shape for name, radii in self.strand_radii.items()}
        wanted = {g.name: g.shape for g in rig.grooms}
        if held != wanted:
            raise RenderError(f"the scene holds grooms {held}, not {wanted}")
        for groom in rig.grooms:
            self.strand_radii[groom.name] = groom.radii
            key = f"{groom.name}.control_points"
            rows = scene.control_points(groom.points, groom.radii)
            scene.set_buffer(self.params, key, rows)
            self._uploaded[key] = rows
            name = f"{groom.name}.bsdf.sigma_a.value"
            if name in self.params:
                self.params[name] = type(self.params[name])(
                    *map(float, scene.hair_absorption(groom))
                )

    def _masks(self, pose: np.ndarray, aov: np.ndarray) -> dict[str, np.ndarray]:
        """Channel influence per pixel from the 1-spp mask pass: the hit triangle and
        point, and barycentric interpolation of the per-vertex influence (averaging
        triangle ids over several samples would be meaningless)."""
        # A hit is on the skin when it lies on the skin triangle its prim_index names: a
        # test that works in every variant (the shape_index AOV holds a JIT registry id,
        # which the scalar variants lack) and that an eye or tooth hit never passes.
        hit = aov[..., 4].ravel() > 0
        pixels = np.flatnonzero(hit)
        prim = np.rint(aov[..., 0].ravel()[pixels]).astype(np.int64)
        point = aov[..., 1:4].reshape(-1, 3)[pixels].astype(np.float64)
        valid = prim < len(self.faces)
        corners = pose[self.faces[np.where(valid, prim, 0)]].astype(np.float64)
        bary = barycentric(point, corners)
        off_surface = np.linalg.norm(np.einsum("pc,pck->pk", bary, corners) - point, axis=1)
        on_triangle = valid & (bary.min(axis=1) > -1e-3) & (off_surface < ON_SURFACE)
        pixels, prim = pixels[on_triangle], prim[on_triangle]
        bary = bary[on_triangle].astype(np.float32)
        triangles = self.faces[prim]  # (P, 3)
        # Channel by channel over only the pixels whose triangle it touches: a channel
        # covers ~10 % of the skin, so this does a tenth of the gathers of all-at-once.
        images = np.zeros((len(self.mask_names), hit.size), np.float32)
        for k, influence in enumerate(self.influence_by_channel):
            sel = np.flatnonzero(self.channel_faces[k][prim])
            corner = triangles[sel]
            b = bary[sel]
            values = b[:, 0] * influence[corner[:, 0]]
            values += b[:, 1] * influence[corner[:, 1]]
            values += b[:, 2] * influence[corner[:, 2]]
            images[k, pixels[sel]] = np.clip(values, 0.0, 1.0)
        images = images.reshape(len(self.mask_names), *aov.shape[:2])
        return dict(zip(self.mask_names, images, strict=True))


@dataclass
class Passes:
    """A frame's raw pass results (numpy, copied out of Mitsuba) before post-processing.

    ``finish`` touches no Mitsuba state, so it may run on a worker thread while the
    renderer goes on to the next frame.
    """

    renderer: Renderer
    pose: np.ndarray
    rgba: np.ndarray
    aov: np.ndarray
    mask_aov: np.ndarray | None
    camera: pipeline_camera.Camera
    timings: dict[str, float]

    def finish(self) -> Frame:
        """Depth from the AOV positions, optional OIDN denoising, channel masks."""
        start = time.perf_counter()
        rgba, aov, timings = self.rgba, self.aov, dict(self.timings)
        # Mitsuba's depth AOV counts from the near-clip plane, so depth comes from the hit
        # position instead; AOVs average misses in as zeros, so divide by coverage.
        coverage = rgba[..., 3:4]
        hit = coverage[..., 0] > 1e-4
        position = aov[..., 6:9] / np.maximum(coverage, 1e-4)
        forward = self.camera.world_from_camera[:3, 2]
        z = (position - self.camera.origin) @ forward
        depth = np.where(hit, z, np.inf).astype(np.float32)
        albedo, normal = aov[..., 0:3], aov[..., 3:6]
        if self.renderer.denoise:
            import pyoidn

            rgba[..., :3] = pyoidn.denoise(
                np.ascontiguousarray(rgba[..., :3]),
                np.ascontiguousarray(albedo),
                np.ascontiguousarray(normal),
                hdr=True,
                # Measured: OIDN's error is lower when told the guides are clean, even
                # those of the 4-spp pass (-4 % at 16 and 64 spp).
                clean_aux=True,
            )
            timings["denoise"] = time.perf_counter() - start
        masks = {}
        if self.mask_aov is not None:
            masks_start = time.perf_counter()
            masks = self.renderer._masks(self.pose, self.mask_aov)
            timings["masks"] += time.perf_counter() - masks_start
        return Frame(
            rgba=rgba, albedo=albedo, normal=normal, depth=depth, masks=masks, timings=timings
        )


@contextlib.contextmanager
def _one_thread() -> Iterator[None]:
    """Dr.Jit's pool (which runs Embree's BVH builds) at one thread for the duration.

    Embree's BVH build on several threads is not repeatable: hit points moved in their
    last bits, and an EXR's bytes changed, between two identical runs on 2 cores. Every
    build runs on one thread: the scene's first (``load_dict``), whose tree the updates
    keep, and each update's. The build took no longer on one thread here."""
    import drjit as dr

    threads = dr.thread_count()
    dr.set_thread_count(1)
    try:
        yield
    finally:
        dr.set_thread_count(threads)


def _update_on_one_thread(params: Any) -> None:
    """``params.update()`` under ``_one_thread``."""
    with _one_thread():
        params.update()


def barycentric(point: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """``(P, 3)`` barycentric coordinates of points ``(P, 3)`` in triangles ``(P, 3, 3)``."""
    e0, e1 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    d = point - corners[:, 0]
    d00, d01, d11 = (e0 * e0).sum(1), (e0 * e1).sum(1), (e1 * e1).sum(1)
    d20, d21 = (d * e0).sum(1), (d * e1).sum(1)
    denom = np.where(np.abs(d00 * d11 - d01 * d01) > 0, d00 * d11 - d01 * d01, 1.0)
    v = (d11 * d20 - d01 * d21) / denom
    w = (d00 * d21 - d01 * d20) / denom
    return np.column_stack([1.0 - v - w, v, w])

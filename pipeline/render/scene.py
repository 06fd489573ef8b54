"""The Mitsuba scene as a plain dict: head parts, materials, lights, camera.

Takes the rig (meshes, textures) and the camera/render config; gives the dict
for ``mi.load_dict``. The skin is a ``mi.Mesh`` filled from numpy, so its vertex
order is the rig's and ``render.py`` can replace ``skin.vertex_positions`` per
frame without reloading anything.

World space is head space (``pipeline.conventions``): the head is not moved,
the camera orbits it. Texture coordinates: the asset stores OBJ-convention UVs
(v = 0 at the bottom of the image); Mitsuba's bitmap puts row 0 (the top of a
PNG) at v = 0, so v is flipped here, once. Mitsuba's ``normalmap`` takes its
bitangent as n x dp/du, which is image-up for these UVs: OpenGL (Y+) normal maps.

Lighting presets (positions in head space, metres; radiance linear RGB):

=============  =================================================================
three-point    key: 0.45 m^2 soft box above-front, to the subject's right;
               fill: weak, low front-left; rim: behind the subject's left side
studio         one large soft box straight ahead-above plus a weak wrap from below
environment    a procedural equirectangular sky (``environment_map``): warm key
               region above-front-right, cool fill, dark floor
=============  =================================================================

Render modes (``render.mode``): ``textured`` (albedo, roughness and normal maps),
``clay`` (one grey material: geometry and the expression wrinkles only), ``wireframe``
(the mesh's edges drawn into a UV-space texture over clay, so the lines deform with
the surface for free and cost nothing per frame), ``zones`` (each zone/muscle
channel's influence as a colour, stored as a per-vertex ``vertex_color`` attribute).
Where the asset has ``wrinkles.npz``, the textured and clay skins get a float normal
map that ``pipeline.render.wrinkles`` rewrites per frame (flat in clay until a wrinkle shows).

The integrator is ``pipeline.render.integrator``'s, which samples every emitter at each path
vertex (Mitsuba's ``path``, the fallback for long paths and the scalar variants, picks
one). Emitters get ``sampling_weight`` proportional to power (radiance x area), which
only ``path`` uses; there is no background emitter, the film is RGBA and the background
colour is composited through alpha by ``render.py``.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.config import CameraConfig, RenderConfig
from pipeline.face import identity
from pipeline.face.records import Groom, MeshPart, Rig
from pipeline.render import integrator, wrinkles
from pipeline.render.camera import camera_origin


@dataclass(frozen=True)
class Light:
    """A rectangular area light: centre (head space, m), size (m), RGB radiance."""

    name: str
    position: tuple[float, float, float]
    size: tuple[float, float]
    radiance: tuple[float, float, float]

    @property
    def power(self) -> float:
        return float(np.mean(self.radiance)) * self.size[0] * self.size[1]


LIGHTING: dict[str, tuple[Light, ...]] = {
    "three-point": (
        Light("key", (-0.40, 0.42, 0.85), (0.60, 0.60), (16.0, 15.2, 14.4)),
        Light("fill", (0.55, -0.20, 0.80), (0.60, 0.60), (3.0, 3.1, 3.3)),
        Light("rim", (0.70, 0.30, -0.55), (0.30, 0.50), (14.0, 14.0, 14.5)),
    ),
    "studio": (
        Light("softbox", (0.0, 0.35, 0.95), (1.20, 1.00), (7.0, 7.0, 7.0)),
        Light("wrap", (0.0, -0.60, 0.60), (1.00, 0.50), (1.2, 1.2, 1.25)),
    ),
}

HEAD_CENTRE = (0.0, 0.0, 0.0)


CLAY = {
    "type": "principled",
    "base_color": {"type": "rgb", "value": [0.22, 0.22, 0.22]},
    "roughness": 0.6,
    "specular": 0.3,
}
ZONE_COLOURS = np.array(
    [
        [0.90, 0.20, 0.15],
        [0.15, 0.55, 0.95],
        [0.20, 0.80, 0.25],
        [0.95, 0.75, 0.10],
        [0.70, 0.25, 0.85],
        [0.10, 0.80, 0.80],
        [0.95, 0.45, 0.65],
        [0.55, 0.40, 0.20],
    ],
    np.float32,
)
"""Colour of channel k in ``zones`` mode is ``ZONE_COLOURS[k % 8]``."""
WIREFRAME_TEXELS = 4096


def skin_bsdf(rig: Rig, mode: str = "textured") -> dict[str, Any]:
    """The skin's material for a render mode (see the module docstring)."""
    if mode == "clay":
        return _wrinkled(rig, mode, CLAY) if wrinkles.enabled(rig.textures, mode) else CLAY
    if mode == "zones":
        return {
            "type": "diffuse",
            "reflectance": {"type": "mesh_attribute", "name": "vertex_color"},
        }
    if mode == "wireframe":
        return {
            "type": "principled",
            "roughness": 0.6,
            "specular": 0.3,
            "base_color": {
                "type": "bitmap",
                "filter_type": "bilinear",
                "bitmap": _wireframe_bitmap(rig),
            },
        }
    tex = rig.textures
    principled: dict[str, Any] = {
        "type": "principled",
        "base_color": albedo_texture(rig, "skin_albedo"),
        "roughness": 0.52,
        "specular": 0.45,
        "sheen": 0.2,
    }
    if "skin_roughness" in tex:
        principled["roughness"] = {
            "type": "bitmap",
            "filename": str(tex["skin_roughness"]),
            "raw": True,
        }
    if wrinkles.enabled(tex, mode):
        return _wrinkled(rig, mode, principled)
    if "skin_normal" not in tex:
        return principled
    return {
        "type": "normalmap",
        "normalmap": {"type": "bitmap", "filename": str(tex["skin_normal"]), "raw": True},
        "bsdf": principled,
    }


def _wrinkled(rig: Rig, mode: str, bsdf: dict[str, Any]) -> dict[str, Any]:
    """``bsdf`` under a float normal map that ``pipeline.render.wrinkles`` rewrites per frame."""
    import mitsuba as mi

    size = wrinkles.load_maps(rig.textures["skin_wrinkles"]).size
    texels = wrinkles.base_texture(rig.textures, mode, size)
    return {
        "type": "normalmap",
        "normalmap": {"type": "bitmap", "bitmap": mi.Bitmap(texels), "raw": True},
        "bsdf": bsdf,
    }


CORNEA_MIN_DEPTH = 5
"""A refracting cornea needs camera -> cornea -> iris -> light and more: below this
``max_depth`` the iris behind it would render black (a dielectric also blocks shadow
rays), so the cornea is left out and the eyeball gets a wet clear coat instead."""


def rendered_parts(rig: Rig, render: RenderConfig) -> tuple[MeshPart, ...]:
    """The parts that go into the scene (see ``CORNEA_MIN_DEPTH``)."""
    keep_cornea = render.max_depth >= CORNEA_MIN_DEPTH
    return tuple(p for p in rig.parts if p.role != "cornea" or keep_cornea)


def part_bsdf(part: MeshPart, rig: Rig, mode: str = "textured") -> dict[str, Any]:
    """Material of a part by its role (eye, cornea, teeth, mouth, lashes); teeth and
    mouth use the asset's ``teeth_albedo``/``mouth_albedo`` textures where it has them."""
    if mode != "textured" and part.role != "cornea":
        return CLAY
    if part.role == "eye" and "eye_albedo" in rig.textures:
        return {
            "type": "principled",
            "base_color": albedo_texture(rig, "eye_albedo"),
            "roughness": 0.25,
            "specular": 0.5,
            "clearcoat": 1.0,
            "clearcoat_gloss": 0.97,
        }
    if part.role == "cornea":
        return {"type": "dielectric", "int_ior": 1.376, "ext_ior": 1.0}
    if part.role == "teeth":
        return {
            "type": "principled",
            "base_color": _part_albedo(rig, part, "teeth_albedo", [0.80, 0.76, 0.66]),
            "roughness": 0.22,
            "specular": 0.5,
        }
    if part.role == "mouth":
        # Wet tongue and cavity walls; dark red, not black (little light gets in).
        return {
            "type": "principled",
            "base_color": _part_albedo(rig, part, "mouth_albedo", [0.30, 0.08, 0.08]),
            "roughness": 0.35,
            "specular": 0.4,
        }
    if part.role == "lashes":
        # Thin hair strands, seen from both sides; an identity gives its hair's colour.
        lashes = list(rig.colours.get("lashes", identity.LASH_BASE_RGB))
        return {
            "type": "twosided",
            "bsdf": {
                "type": "principled",
                "base_color": {"type": "rgb", "value": lashes},
                "roughness": 0.45,
                "specular": 0.4,
            },
        }
    return {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.5, 0.5, 0.5]}}


HAIR_ROUGHNESS = (0.3, 0.3)
"""Longitudinal and azimuthal roughness of the ``hair`` BSDF (Chiang et al. 2016's
values for human hair, which fit Marschner et al. 2003's measured lobe widths)."""
HAIR_TILT = 2.0
"""Degrees the cuticle scales tilt the highlights (Marschner et al. 2003: 2-4)."""


def hair_bsdf(groom: Groom, mode: str = "textured") -> dict[str, Any]:
    """Mitsuba's ``hair`` BSDF with the groom's melanins; clay grey in the other modes."""
    if mode != "textured":
        return CLAY
    longitudinal, azimuthal = HAIR_ROUGHNESS
    # The absorption is given as sigma_a, not as melanins: with melanins Mitsuba 3.9's
    # traverse holds a None sigma_a, which mi.render(scene, params) cannot take.
    return {
        "type": "hair",
        "sigma_a": {"type": "rgb", "value": hair_absorption(groom).tolist()},
        "longitudinal_roughness": longitudinal,
        "azimuthal_roughness": azimuthal,
        "scale_tilt": HAIR_TILT,
    }  # and Mitsuba's default refractive index, 1.55: keratin's (Marschner et al. 2003)


def hair_absorption(groom: Groom) -> np.ndarray:
    """``(3,)`` absorption coefficient of the groom's fibres per unit radius (Chiang et
    al. 2016's melanin model, the one Mitsuba's ``hair`` uses for its melanins)."""
    return (
        groom.eumelanin * identity.HAIR_EUMELANIN_SIGMA
        + groom.pheomelanin * identity.HAIR_PHEOMELANIN_SIGMA
    )


def control_points(points: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """``(P, 4) float32`` rows ``x y z radius``: a curve shape's ``control_points``."""
    return np.column_stack([points.reshape(-1, 3), radii.reshape(-1)]).astype(np.float32)


def strands(mi: Any, groom: Groom, bsdf: dict[str, Any]) -> Any:
    """A ``bsplinecurve`` holding every strand of the groom, one curve each. Mitsuba reads
    curves from a file only: it is written to a temporary folder and removed once
    loaded, and the control points are then set from the arrays, so that the scene
    holds exactly the float32 values (not their text)."""
    n, k = groom.shape
    rows = control_points(groom.points, groom.radii)
    text = (("%.7g %.7g %.7g %.7g\n" * k + "\n") * n) % tuple(rows.ravel().tolist())
    with tempfile.TemporaryDirectory(prefix="mimika-hair-") as folder:
        path = Path(folder) / f"{groom.name}.txt"
        path.write_text(text)
        shape = mi.load_dict({"type": "bsplinecurve", "filename": str(path), "bsdf": bsdf})
    params = mi.traverse(shape)
    set_buffer(params, "control_points", rows)
    params.update()
    return shape


def albedo_texture(rig: Rig, role: str) -> dict[str, Any]:
    """A bitmap of texture ``role``: the rig's in-memory image (an identity's, linear)
    where it has one, else the asset's file."""
    if role not in rig.images:
        return {"type": "bitmap", "filename": str(rig.textures[role])}
    import mitsuba as mi

    # A copy: Mitsuba takes writable arrays only, and the rig's are read-only.
    return {"type": "bitmap", "bitmap": mi.Bitmap(np.array(rig.images[role]))}


def _part_albedo(rig: Rig, part: MeshPart, texture: str, rgb: list[float]) -> dict[str, Any]:
    """The part's albedo bitmap when the asset has one and the part has UVs, else ``rgb``."""
    if texture in rig.textures and part.uvs is not None:
        return {"type": "bitmap", "filename": str(rig.textures[texture])}
    return {"type": "rgb", "value": rgb}


def wireframe_texture(
    faces: np.ndarray, uvs: np.ndarray, size: int = WIREFRAME_TEXELS
) -> np.ndarray:
    """Clay grey with every mesh edge drawn as a dark line in UV space.

    Parameters
    ----------
    faces : (F, 3) uint32
    uvs : (V, 2) float32
        OBJ convention (v up).

    Returns
    -------
    (size, size, 3) float32
        Linear colour, row 0 = top of the image (v = 1).
    """
    from PIL import Image, ImageDraw

    image = Image.new("L", (size, size), 140)
    draw = ImageDraw.Draw(image)
    pixels = np.column_stack([uvs[:, 0] * size, (1.0 - uvs[:, 1]) * size])
    edges = np.unique(
        np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), 1), axis=0
    )
    for a, b in edges:
        draw.line([tuple(pixels[a]), tuple(pixels[b])], fill=20, width=2)
    grey = np.asarray(image, np.float32) / 255.0
    linear = np.where(grey <= 0.04045, grey / 12.92, ((grey + 0.055) / 1.055) ** 2.4)
    return np.repeat(linear[..., None], 3, axis=2).astype(np.float32)


def _wireframe_bitmap(rig: Rig) -> Any:
    import mitsuba as mi

    # Row 0 on top, as in the albedo images: ``mesh`` hands Mitsuba v' = 1 - v, and
    # Mitsuba's bitmap samples row 0 at v' = 0. (Flipping the rows here, as before, put
    # the mouth slit's empty UV patch on the forehead.)
    return mi.Bitmap(wireframe_texture(rig.skin.faces, rig.skin.uvs))


def zone_colours(influence: np.ndarray) -> np.ndarray:
    """Per-vertex colour for ``zones`` mode.

    Parameters
    ----------
    influence : (K, V) float
        How strongly channel k moves vertex v, in [0, 1].

    Returns
    -------
    (V, 3) float32
        Light grey where no channel acts, the channel colours blended by influence.
    """
    n_channels, n_vertices = influence.shape
    base = np.full((n_vertices, 3), 0.6, np.float32)
    if n_channels == 0:
        return base
    colours = ZONE_COLOURS[np.arange(n_channels) % len(ZONE_COLOURS)]
    weight = np.clip(influence, 0.0, 1.0).astype(np.float32)
    total = weight.sum(0)
    tinted = (weight.T @ colours) / np.maximum(total, 1e-6)[:, None]
    strength = np.clip(total, 0.0, 1.0)[:, None]
    return (1.0 - strength) * base + strength * tinted


def environment_map(width: int = 256) -> np.ndarray:
    """A procedural HDR sky in Mitsuba's equirectangular layout, linear RGB.

    Mitsuba's ``envmap`` looks a direction d up at row ``acos(d.y) / pi`` and
    column ``atan2(d.x, -d.z) / (2 pi)`` (wrapped to [0, 1)): row 0 is +Y and the
    centre column is +Z, toward the camera. The key lobe sits at about 45 degrees
    elevation toward the subject's right (-X), like the three-point key.

    Returns
    -------
    (width // 2, width, 3) float32
    """
    height = width // 2
    theta = (np.arange(height) + 0.5) / height * np.pi
    phi = (np.arange(width) + 0.5) / width * 2 * np.pi
    t, p = np.meshgrid(theta, phi, indexing="ij")
    up = np.cos(t)
    sky = np.where(up > 0, 0.25 + 0.35 * up, 0.04 + 0.02 * (1 + up))[..., None] * np.float32(
        [0.85, 0.92, 1.0]
    )
    lobe = np.exp(-(((t - 0.75) / 0.35) ** 2 + ((p - 1.2 * np.pi) / 0.5) ** 2))[..., None]
    return (sky + 9.0 * lobe * np.float32([1.0, 0.93, 0.85])).astype(np.float32)


def set_buffer(params: Any, key: str, values: np.ndarray) -> None:
    """Write a flat mesh buffer in the array type the variant uses for it (a JIT array,
    or a host array in the scalar variants, where ``mi.Float`` is a Python float)."""
    params[key] = type(params[key])(np.ascontiguousarray(values).ravel())


def mesh(mi: Any, part: MeshPart, bsdf: dict[str, Any]) -> Any:
    """A ``mi.Mesh`` holding the part's arrays in their own order (no merging)."""
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(bsdf)
    has_uv = part.uvs is not None
    # Vertex normals, which Mitsuba recomputes from the positions on every update: the
    # skin's normal map is baked against these smooth normals (flat faces show facets).
    shape = mi.Mesh(
        part.name,
        len(part.positions),
        len(part.faces),
        props,
        has_vertex_normals=True,
        has_vertex_texcoords=has_uv,
    )
    params = mi.traverse(shape)
    set_buffer(params, "vertex_positions", part.positions)
    set_buffer(params, "faces", part.faces)
    if has_uv:
        flipped = part.uvs.copy()
        flipped[:, 1] = 1.0 - flipped[:, 1]
        set_buffer(params, "vertex_texcoords", flipped)
    params.update()
    return shape


def sensor_to_world(mi: Any, camera: CameraConfig) -> Any:
    """Mitsuba's camera transform (its look_at: +X left, +Y up, +Z toward the target)."""
    return mi.ScalarTransform4f().look_at(
        origin=camera_origin(camera).tolist(), target=list(camera.target), up=[0, 1, 0]
    )


def sensor(mi: Any, camera: CameraConfig, render: RenderConfig) -> dict[str, Any]:
    """Perspective camera (horizontal ``fov``), RGBA box-filtered film, multijitter sampler."""
    width, height = render.resolution
    return {
        "type": "perspective",
        "fov": camera.fov,
        "fov_axis": "x",
        "near_clip": 0.01,
        "far_clip": 100.0,
        "to_world": sensor_to_world(mi, camera),
        "film": {
            "type": "hdrfilm",
            "width": width,
            "height": height,
            "pixel_format": "rgba",
            "rfilter": {"type": "box"},
        },
        "sampler": {"type": "multijitter", "sample_count": render.spp, "seed": render.seed},
    }


def light_dict(mi: Any, light: Light) -> dict[str, Any]:
    """One rectangle emitter facing the head centre, weighted by its power."""
    to_world = mi.ScalarTransform4f().look_at(
        origin=list(light.position), target=list(HEAD_CENTRE), up=[0, 1, 0]
    ) @ mi.ScalarTransform4f().scale([light.size[0] / 2, light.size[1] / 2, 1.0])
    return {
        "type": "rectangle",
        "to_world": to_world,
        "emitter": {
            "type": "area",
            "radiance": {"type": "rgb", "value": list(light.radiance)},
            "sampling_weight": light.power,
        },
    }


def scene_dict(mi: Any, rig: Rig, camera: CameraConfig, render: RenderConfig) -> dict[str, Any]:
    """The whole scene; the skin's id is ``skin`` (see ``SKIN_POSITIONS``)."""
    scene: dict[str, Any] = {
        "type": "scene",
        "integrator": integrator.integrator_dict(mi, render.max_depth),
        "sensor": sensor(mi, camera, render),
        "skin": mesh(mi, rig.skin, skin_bsdf(rig, render.mode)),
    }
    if render.mode == "zones":
        colours = zone_colours(rig.channel_weights())
        attribute = type(mi.traverse(scene["skin"])["vertex_positions"])(colours.ravel())
        scene["skin"].add_attribute("vertex_color", 3, attribute)
    for part in rendered_parts(rig, render):
        scene[part.name] = mesh(mi, part, part_bsdf(part, rig, render.mode))
    for groom in rig.grooms:
        scene[groom.name] = strands(mi, groom, hair_bsdf(groom, render.mode))
    # Emitters are instantiated here, not left as nested dicts: the scene keeps
    # instances in dict order, while nested dicts come out in an allocation-dependent
    # order now and then, and emitter order decides which light each sample picks.
    if render.lighting == "environment":
        scene["environment"] = mi.load_dict(
            {"type": "envmap", "bitmap": mi.Bitmap(environment_map())}
        )
    else:
        for light in LIGHTING[render.lighting]:
            scene[light.name] = mi.load_dict(light_dict(mi, light))
    return scene


SKIN_POSITIONS = "skin.vertex_positions"
"""``mi.traverse`` key of the skin's vertex buffer."""

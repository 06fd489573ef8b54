"""Self-check renders of the head asset with Mitsuba 3 (not the production renderer).

The pipeline's own scene module builds its scene; this one exists so the asset can be
judged (and face-detected) on its own: neutral pose, three-point light, yaw sweep.
Meshes are built from numpy exactly as the pipeline does, so the renders also check the
UV orientation and winding the pipeline will see.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

Array = np.ndarray

YAWS = (-30.0, -15.0, 0.0, 15.0, 30.0)
CAMERA_TARGET = (0.0, -0.012, 0.030)
CAMERA_DISTANCE = 0.80
CAMERA_FOV = 24.0


def read_obj(path: Path) -> tuple[Array, Array, Array | None]:
    """Minimal reader for the OBJs this package writes (one ``vt`` per ``v``).

    Returns
    -------
    positions : (V, 3) float32, faces : (F, 3) uint32, uv : (V, 2) float32 or None
    """
    v, vt, f = [], [], []
    for line in Path(path).read_text().splitlines():
        if line.startswith("v "):
            v.append(line[2:])
        elif line.startswith("vt "):
            vt.append(line[3:])
        elif line.startswith("f "):
            f.append(line[2:].replace("/", " "))
    pos = np.loadtxt(v, dtype=np.float32).reshape(-1, 3)
    fa = np.loadtxt(f, dtype=np.int64)
    if vt:
        fa = fa[:, ::2]
    faces = (fa.reshape(-1, 3) - 1).astype(np.uint32)
    uv = np.loadtxt(vt, dtype=np.float32).reshape(-1, 2) if vt else None
    return pos, faces, uv


def _mesh(mi, name: str, pos: Array, faces: Array, uv: Array | None, bsdf):
    props = mi.Properties()
    props["bsdf"] = bsdf
    m = mi.Mesh(
        name,
        len(pos),
        len(faces),
        props,
        has_vertex_normals=True,
        has_vertex_texcoords=uv is not None,
    )
    p = mi.traverse(m)
    p["vertex_positions"] = mi.Float(np.ascontiguousarray(pos, np.float32).ravel())
    p["faces"] = mi.UInt32(np.ascontiguousarray(faces, np.uint32).ravel())
    if uv is not None:
        # Asset UVs follow the OBJ convention (v = 0 at the image's bottom row); a Mitsuba
        # bitmap's first row (the PNG's top row) is v = 0, hence the flip.
        flipped = np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1).astype(np.float32)
        p["vertex_texcoords"] = mi.Float(flipped.ravel())
    p.update()
    return m


def _rot_y(deg: float) -> Array:
    a = np.radians(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def three_point_lights(mi, yaw: float) -> dict:
    """Key above-front, weak fill from below, rim/side light toward the turned side.

    Positions are fixed relative to the camera, so every yaw is lit the same way.
    """
    r = _rot_y(yaw)
    t = np.array(CAMERA_TARGET)
    side = 1.0 if yaw >= 0 else -1.0
    spec = {
        "key": ((0.22, 0.42, 0.80), 0.34, 30.0),
        "fill": ((-0.18, -0.40, 0.70), 0.40, 4.0),
        "rim": ((side * 0.75, 0.20, -0.25), 0.22, 22.0),
    }
    out = {}
    for name, (pos, size, radiance) in spec.items():
        o = t + r @ np.array(pos)
        out[name] = {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f()
            .look_at(origin=o.tolist(), target=t.tolist(), up=[0, 1, 0])
            .scale([size / 2, size / 2, 1.0]),
            "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [radiance] * 3}},
        }
    return out


def load_asset_meshes(asset_dir: Path) -> tuple[dict, dict]:
    """Read ``asset.json`` and every part's OBJ.

    Returns
    -------
    meta : dict
        The parsed ``asset.json``.
    meshes : dict
        ``{file name: (positions, faces, uv)}``.
    """
    asset_dir = Path(asset_dir)
    meta = json.loads((asset_dir / "asset.json").read_text())
    meshes = {p["file"]: read_obj(asset_dir / p["file"]) for p in meta["parts"]}
    return meta, meshes


def materials(mi, asset_dir: Path, meta: dict, mode: str = "textured") -> dict:
    """One BSDF per material role."""
    tex = meta["textures"]

    def bitmap(name, raw=False):
        return {"type": "bitmap", "filename": str(Path(asset_dir) / tex[name]), "raw": raw}

    if mode == "clay":
        skin = {"type": "principled", "base_color": {"type": "rgb", "value": [0.55, 0.45, 0.40]}}
    else:
        skin = {
            "type": "normalmap",
            "normalmap": bitmap("skin_normal", raw=True),
            "bsdf": {
                "type": "principled",
                "base_color": bitmap("skin_albedo"),
                "roughness": bitmap("skin_roughness", raw=True),
                "specular": 0.45,
            },
        }
    return {
        "skin": mi.load_dict(skin),
        "eye": mi.load_dict(
            {
                "type": "principled",
                "base_color": bitmap("eye_albedo"),
                "roughness": 0.06,
                "specular": 0.6,
            }
        ),
        "cornea": mi.load_dict({"type": "dielectric", "int_ior": 1.376, "ext_ior": 1.0}),
        "teeth": mi.load_dict(
            {"type": "principled", "base_color": bitmap("teeth_albedo"), "roughness": 0.22}
        ),
        "mouth": mi.load_dict(
            {
                "type": "principled",
                "base_color": bitmap("mouth_albedo"),
                "roughness": 0.35,
            }
        ),
        "lashes": mi.load_dict(
            {
                "type": "twosided",
                "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.02}},
            }
        ),
    }


def build_scene(
    mi, meta, meshes, bsdfs, yaw: float, size: int, spp: int, with_cornea: bool = False
):
    r = _rot_y(yaw)
    t = np.array(CAMERA_TARGET)
    origin = t + r @ np.array([0.0, 0.0, CAMERA_DISTANCE])
    scene = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 3},
        "sensor": {
            "type": "perspective",
            "fov": CAMERA_FOV,
            "to_world": mi.ScalarTransform4f().look_at(
                origin=origin.tolist(), target=t.tolist(), up=[0, 1, 0]
            ),
            "film": {
                "type": "hdrfilm",
                "width": size,
                "height": size,
                "rfilter": {"type": "box"},
                "pixel_format": "rgb",
            },
            "sampler": {"type": "multijitter", "sample_count": spp, "seed": 0},
        },
        "background": {"type": "constant", "radiance": {"type": "rgb", "value": [0.03] * 3}},
    }
    scene.update(three_point_lights(mi, yaw))
    for part in meta["parts"]:
        if part["role"] == "cornea" and not with_cornea:
            # A dielectric cornea blocks next-event estimation: at max_depth 3 the iris
            # behind it renders black. The eyeball's own glossy coat gives the catchlight.
            continue
        pos, faces, uv = meshes[part["file"]]
        name = Path(part["file"]).stem
        scene[name] = _mesh(mi, name, pos, faces, uv, bsdfs[part["role"]])
    return mi.load_dict(scene)


def camera_projection(yaw: float, size: int) -> Array:
    """3x4 matrix taking head-space points to pixel coordinates of :func:`build_scene`.

    Returns
    -------
    p : (3, 4) float64
        ``[u*w, v*w, w] = p @ [x, y, z, 1]``; pixel (0, 0) is the top-left corner.
    """
    r = _rot_y(yaw)
    t = np.array(CAMERA_TARGET)
    origin = t + r @ np.array([0.0, 0.0, CAMERA_DISTANCE])
    fwd = (t - origin) / np.linalg.norm(t - origin)
    right = np.cross(fwd, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    f = 0.5 * size / np.tan(np.radians(CAMERA_FOV) / 2)
    # Image x grows along the camera's right (fwd x up), image y downward.
    rot = np.stack([right, -up, fwd])
    k = np.array([[f, 0, size / 2], [0, f, size / 2], [0, 0, 1]])
    ext = np.concatenate([rot, (-rot @ origin)[:, None]], axis=1)
    return k @ ext


def project(points: Array, yaw: float, size: int) -> Array:
    """Pixel coordinates ``(N, 2)`` of head-space points in the preview camera."""
    p = camera_projection(yaw, size)
    h = np.concatenate([points, np.ones((len(points), 1))], axis=1) @ p.T
    return h[:, :2] / h[:, 2:3]


def render_views(
    asset_dir: Path,
    yaws=YAWS,
    size: int = 256,
    spp: int = 64,
    mode: str = "textured",
    variant: str = "llvm_ad_rgb",
) -> list[Array]:
    """Render the neutral head; returns linear ``(H, W, 3) float32`` images, one per yaw."""
    import mitsuba as mi

    mi.set_variant(variant)
    meta, meshes = load_asset_meshes(asset_dir)
    bsdfs = materials(mi, asset_dir, meta, mode)
    out = []
    for yaw in yaws:
        scene = build_scene(mi, meta, meshes, bsdfs, yaw, size, spp)
        out.append(np.array(mi.render(scene, seed=0), dtype=np.float32))
    return out


def to_srgb8(img: Array) -> Array:
    x = np.clip(img, 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (s * 255.0 + 0.5).astype(np.uint8)


def write_previews(
    asset_dir: Path, out_dir: Path, sizes=(256, 512), spp: int = 64, mode="textured"
):
    """Render every yaw at every size and write PNGs plus a contact sheet per size."""
    from PIL import Image

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for size in sizes:
        imgs = render_views(asset_dir, YAWS, size, spp, mode)
        row = []
        for yaw, img in zip(YAWS, imgs, strict=True):
            im8 = to_srgb8(img)
            path = out_dir / f"head_{mode}_{size}_yaw{int(yaw):+03d}.png"
            Image.fromarray(im8).save(path)
            written.append(path)
            row.append(im8)
        sheet = out_dir / f"sheet_{mode}_{size}.png"
        Image.fromarray(np.concatenate(row, axis=1)).save(sheet)
        written.append(sheet)
    return written

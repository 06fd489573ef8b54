"""Build the head asset: sculpt → meshes → UVs → textures → groups → files.

``build_asset(out_dir)`` writes every file of ``assets/head/`` (see :data:`FILES`).
Everything is a pure function of :class:`BuildParams` (fixed seeds, no time stamps,
fixed float formatting, zip entries with a fixed date), so a rebuild gives the same
bytes on the same platform and library versions.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image

from . import bake, groups, lashes, mesh, sculpt, textures, uv, wrinkles
from .npz import save_npz
from .params import FORMAT_VERSION, BuildParams, HeadParams

Array = np.ndarray

SKIN_BOX = ((-0.092, -0.215, -0.118), (0.092, 0.126, 0.130))
"""Marching-cubes box of the skin (head space, metres)."""

FILES = (
    "skin.obj",
    "eye_left.obj",
    "eye_right.obj",
    "cornea_left.obj",
    "cornea_right.obj",
    "teeth_upper.obj",
    "teeth_lower.obj",
    "mouth_cavity.obj",
    "lashes_left.obj",
    "lashes_right.obj",
    "skin_albedo.png",
    "skin_normal.png",
    "skin_roughness.png",
    "eye_albedo.png",
    "teeth_albedo.png",
    "mouth_albedo.png",
    "groups.npz",
    "part_weights.npz",
    "bindings.npz",
    "landmarks.json",
    "asset.json",
    "wrinkles.npz",
)


def _log(msg: str, t0: float, verbose: bool) -> None:
    if verbose:
        print(f"[{time.perf_counter() - t0:6.1f}s] {msg}", flush=True)


def detail_centres(hp: HeadParams) -> list[tuple[tuple[float, float, float], float]]:
    """Regions that keep a denser mesh when decimating: ``(centre, sigma)`` pairs."""
    return [
        ((hp.eye_x, hp.eye_y, hp.eye_z + 0.008), 0.016),
        ((-hp.eye_x, hp.eye_y, hp.eye_z + 0.008), 0.016),
        ((0.0, hp.mouth_y, hp.mouth_z - 0.004), 0.020),
        (tuple(hp.nose_tip), 0.014),
    ]


def decimate_with_detail(v: Array, f: Array, bp: BuildParams) -> tuple[Array, Array]:
    """Decimate with a larger share of vertices around eyes, mouth and nose.

    Quadric decimation alone spreads vertices almost evenly here, so the surface is
    split into a detail region (faces near :func:`detail_centres`) and the rest, each
    decimated with its border kept, welded back, and given a final global pass that
    mostly removes the dense ring along the split.
    """
    hp = bp.head
    c = v[f].mean(axis=1).astype(np.float64)
    w = np.zeros(len(c))
    for centre, sigma in detail_centres(hp):
        q = c - np.asarray(centre)
        w = np.maximum(w, np.exp(-np.einsum("ij,ij->i", q, q) / (1.4 * sigma) ** 2))
    detail = w > 0.35
    pieces = []
    for sel, target in (
        (detail, bp.detail_vertices),
        (~detail, bp.target_vertices - bp.detail_vertices + 2000),
    ):
        pv, pf, _ = mesh.remove_unreferenced(v, f[sel])
        pieces.append(mesh.decimate(pv, pf, target, preserve_border=True))
    allv = np.concatenate([pieces[0][0], pieces[1][0]]).astype(np.float64)
    allf = np.concatenate([pieces[0][1], pieces[1][1] + len(pieces[0][0])])
    # Kept borders are bit-identical on both sides, so an exact weld joins them.
    uniq, inv = np.unique(allv, axis=0, return_inverse=True)
    allf = inv.ravel()[allf].astype(np.uint32)
    return mesh.decimate(uniq, allf, bp.target_vertices, preserve_border=True)


def build_skin(bp: BuildParams, t0: float, verbose: bool):
    """High-res sculpt → opened, decimated render mesh.

    Returns
    -------
    positions : (V, 3) float32, faces : (F, 3) uint32, stats : dict
    """
    hp = bp.head

    def fn(p):
        return sculpt.head_sdf(p, hp)

    hi_v, hi_f = mesh.sdf_to_mesh(fn, *SKIN_BOX, bp.grid_step)
    hi_v, hi_f = mesh.largest_component(hi_v, hi_f)
    _log(f"marching cubes: {len(hi_v)} vertices", t0, verbose)
    # Open the mouth: drop the pocket's deep walls (the mouth cavity part sits there).
    cut = sculpt.pocket_cut_mask(hi_v[hi_f].mean(axis=1), hp)
    hi_v, hi_f, _ = mesh.remove_unreferenced(hi_v, hi_f[~cut])
    hi_v, hi_f = mesh.largest_component(hi_v, hi_f)
    lo_v, lo_f = decimate_with_detail(hi_v, hi_f, bp)
    lo_v, lo_f = mesh.largest_component(lo_v, lo_f)
    lo_v = mesh.project_to_surface(fn, lo_v)
    # Before clean(), which rounds to the micrometre the OBJ keeps (the lash bindings are
    # computed from these positions and must match the file).
    lo_v = mesh.relax_slivers(fn, lo_v, lo_f)
    lo_f = mesh.flip_slivers(lo_v, lo_f)
    lo_v, lo_f = mesh.clean(lo_v, lo_f)
    lo_v, lo_f = _fix_nonmanifold(lo_v, lo_f)
    # Last: the steps above leave a few faces folded onto the far side of their
    # neighbours, each a dark speck in the shading (one beside the right nostril).
    lo_v, lo_f = mesh.unfold_faces(lo_v, lo_f)
    _log(f"decimated: {len(lo_v)} vertices, {len(lo_f)} faces", t0, verbose)
    stats = {"highres_vertices": int(len(hi_v)), "highres_faces": int(len(hi_f))}
    return lo_v, lo_f, stats


def _fix_nonmanifold(v: Array, f: Array, rounds: int = 4) -> tuple[Array, Array]:
    """Drop the faces around edges used by more than two faces and refill the holes.

    The decimator leaves a handful of such edges (folded fins); the holes left by
    removing their faces are a few triangles in size and get a triangle fan.
    """
    for _ in range(rounds):
        bad = mesh.nonmanifold_edges(f)
        if len(bad) == 0:
            break
        bad_v = np.unique(bad)
        f = f[~np.isin(f, bad_v).any(axis=1)]
        v, f = mesh.clean(v, f)
        v, f = mesh.largest_component(v, f)
        f = mesh.fill_small_holes(f)
    return v, f


def _part_mesh(fn, lo, hi, step: float, target: int) -> tuple[Array, Array]:
    v, f = mesh.sdf_to_mesh(fn, lo, hi, step, narrow=False)
    v, f = mesh.largest_component(v, f)
    if target and len(v) > target:
        v, f = mesh.decimate(v, f, target)
        v = mesh.project_to_surface(fn, v)
    v, f = mesh.clean(v, f)
    return v.astype(np.float32), f.astype(np.uint32)


def build_parts(bp: BuildParams) -> dict[str, tuple[Array, Array, Array | None]]:
    """Eyes (UV spheres), corneas, teeth rows and the mouth cavity."""
    hp = bp.head
    parts: dict[str, tuple[Array, Array, Array | None]] = {}
    for side, tag in ((1, "left"), (-1, "right")):
        c = np.array(hp.eye_centre(side), np.float32)
        parts[f"eye_{tag}"] = uv.uv_sphere(c, hp.eye_radius)
        lo = c - np.float32(hp.eye_radius + 0.002)
        hi = c + np.float32(hp.eye_radius + 0.004)

        def cornea(p, side=side):
            return sculpt.cornea_sdf(p, hp, side)

        v, f = _part_mesh(cornea, lo, hi, 0.00025, 2500)
        parts[f"cornea_{tag}"] = (v, f, None)
    mz, my = hp.mouth_z, hp.mouth_y
    for upper, tag in ((True, "upper"), (False, "lower")):

        def teeth(p, upper=upper):
            return sculpt.teeth_sdf(p, hp, upper)

        v, f = _part_mesh(
            teeth, (-0.035, my - 0.016, mz - 0.045), (0.035, my + 0.016, mz), 0.00025, 9000
        )
        parts[f"teeth_{tag}"] = _with_uv(v, f, teeth_uv_frame(hp))

    def cavity(p):
        return sculpt.mouth_cavity_sdf(p, hp)

    v, f = _part_mesh(
        cavity, (-0.036, my - 0.03, mz - 0.075), (0.036, my + 0.026, mz), 0.0005, 5000
    )
    parts["mouth_cavity"] = _with_uv(v, f, cavity_uv_frame(hp))
    return parts


def teeth_uv_frame(hp: HeadParams) -> tuple[float, float, float]:
    """``uv.cylinder_uv`` axis depth, base height and height span of both tooth rows."""
    return float(sculpt.teeth_front_z(hp, np.float32(0.0))) - 0.025, hp.mouth_y - 0.016, 0.032


def cavity_uv_frame(hp: HeadParams) -> tuple[float, float, float]:
    """``uv.cylinder_uv`` frame of the mouth cavity."""
    return hp.mouth_z - 0.037, hp.mouth_y - 0.030, 0.056


def _with_uv(v: Array, f: Array, frame: tuple[float, float, float]):
    uvs = uv.cylinder_uv(v, *frame)
    v, f, uvs, _ = uv.split_seam(v, f, uvs)
    return v, f, uvs


def bake_part_albedo(
    meshes: list[tuple[Array, Array, Array]],
    frame: tuple[float, float, float],
    size: int,
    paint: Callable[[Array], Array],
) -> Array:
    """One sRGB albedo image for parts sharing a UV frame; where their charts overlap,
    the surface farthest from the frame's axis (the outward face) wins."""
    v = np.concatenate([m[0] for m in meshes])
    uvs = np.concatenate([m[2] for m in meshes])
    offsets = np.cumsum([0] + [len(m[0]) for m in meshes[:-1]])
    f = np.concatenate([m[1].astype(np.int64) + o for m, o in zip(meshes, offsets, strict=True)])
    c = v[f].mean(axis=1)
    prio = np.hypot(c[:, 0], c[:, 2] - frame[0])
    ts = bake.rasterize(uvs, f.astype(np.uint32), size, prio)
    p = ts.interpolate(f, v).astype(np.float32)
    img = ts.to_image(paint(p), fill=np.float32(0.1), dilate=16)
    return textures.linear_to_srgb8(img)


def bake_skin_textures(
    positions: Array, faces: Array, uvs: Array, normals: Array, bp: BuildParams
) -> dict[str, Array]:
    """Albedo (sRGB 8-bit), roughness (linear 8-bit) and tangent normal map (8-bit)."""
    hp = bp.head
    prio = uv.outer_priority(positions, faces)
    bmap = textures.brow_map(hp, bp.seed)
    out = {}

    def sample(size):
        ts = bake.rasterize(uvs, faces, size, prio)
        p = ts.interpolate(faces, positions)
        nrm = ts.interpolate(faces, normals)
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
        return ts, p.astype(np.float32), nrm.astype(np.float32)

    ts, p, nrm = sample(bp.texture_size)
    f = textures.skin_fields(p, hp)
    alb = textures.skin_albedo(p, nrm, f, hp, bp.seed, bmap)
    img = ts.to_image(alb, fill=textures.SKIN)
    out["skin_albedo"] = textures.linear_to_srgb8(img)

    ts, p, nrm = sample(bp.roughness_size)
    f = textures.skin_fields(p, hp)
    rough = textures.skin_roughness(p, f, hp, bp.seed)[:, None]
    out["skin_roughness"] = np.round(ts.to_image(rough, fill=0.55)[..., 0] * 255).astype(np.uint8)

    ts, p, nrm = sample(bp.normal_size)
    out["skin_normal"] = bake_normal_map(ts, p, nrm, positions, faces, uvs, bp)
    return out


def bake_normal_map(ts, p, nrm, positions, faces, uvs, bp: BuildParams) -> Array:
    """Tangent-space normals of sculpt + micro-relief relative to the render mesh.

    The sculpt normal is the SDF gradient at the texel's point (the SDF is the high-res
    surface); micro-relief is a height field whose 3D gradient, projected to the tangent
    plane, tilts that normal. Both are expressed in Mitsuba's frame (``s`` along
    ``dp/du``, ``t = n x s``) so green is +v (OpenGL convention).
    """
    hp = bp.head

    def fn(q):
        return sculpt.head_sdf(q, hp)

    g = mesh.sdf_gradient(fn, p, h=1.5e-4).astype(np.float64)
    n_hi = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12)
    f = textures.skin_fields(p, hp)

    def height(q):
        return textures.skin_height(q, nrm, f, hp, bp.seed).astype(np.float64)

    hstep = 5e-5
    gh = np.empty_like(n_hi)
    for a in range(3):
        e = np.zeros(3, np.float32)
        e[a] = hstep
        gh[:, a] = (height(p + e) - height(p - e)) / (2 * hstep)
    gh -= n_hi * np.einsum("ij,ij->i", gh, n_hi)[:, None]
    n_det = n_hi - gh
    n_det /= np.linalg.norm(n_det, axis=1, keepdims=True)
    dpdu = bake.triangle_dpdu(positions, faces, uvs)[ts.tri]
    n_lo = nrm.astype(np.float64)
    s, t = bake.tangent_frames(n_lo, dpdu)
    ts_n = np.stack(
        [
            np.einsum("ij,ij->i", n_det, s),
            np.einsum("ij,ij->i", n_det, t),
            np.einsum("ij,ij->i", n_det, n_lo),
        ],
        axis=1,
    )
    # Ears overlap themselves in the spherical UV and the poles have no usable frame:
    # leave those flat, as well as any texel whose bake disagrees wildly with the mesh.
    flat = (f["ears"] < 0.002) | (np.linalg.norm(dpdu, axis=1) < 1e-6) | (ts_n[:, 2] < 0.35)
    ts_n[flat] = (0.0, 0.0, 1.0)
    ts_n /= np.linalg.norm(ts_n, axis=1, keepdims=True)
    img = ts.to_image(ts_n.astype(np.float32), fill=np.array([0.0, 0.0, 1.0], np.float32))
    img /= np.maximum(np.linalg.norm(img, axis=2, keepdims=True), 1e-12)
    return textures.encode_normals(img)


def _png(path: Path, img: Array) -> None:
    Image.fromarray(img).save(path, optimize=True)


def _r(x) -> list:
    return [round(float(v), 6) for v in np.asarray(x).ravel()]


def build_asset(out_dir: str | Path = "assets/head", bp: BuildParams | None = None, verbose=True):
    """Generate every file of the head asset into ``out_dir``.

    Returns
    -------
    meta : dict
        The content of ``asset.json``.
    """
    bp = bp or BuildParams()
    hp = bp.head
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    v, f, stats = build_skin(bp, t0, verbose)
    uvs = uv.skin_uv(uv.unfolded(v, f))
    v, f, uvs, _ = uv.split_seam(v, f, uvs)
    nrm = mesh.vertex_normals(v, f)
    _log(f"uv + seam split: {len(v)} vertices", t0, verbose)
    tex = bake_skin_textures(v, f, uvs, nrm, bp)
    _log("skin textures baked", t0, verbose)
    parts = build_parts(bp)
    bindings = {}
    for side, tag in ((1, "left"), (-1, "right")):
        lv, lf, tri, bary, offset = lashes.build_lashes(v, f, nrm, hp, side, bp.seed)
        parts[f"lashes_{tag}"] = (lv, lf, None)
        bindings[f"lashes_{tag}.skin_vertices"] = tri
        bindings[f"lashes_{tag}.bary"] = bary
        bindings[f"lashes_{tag}.offset"] = offset
    _log("parts meshed", t0, verbose)
    eye_tex = textures.linear_to_srgb8(textures.eye_albedo(bp.eye_texture_size, hp, bp.seed))
    teeth_tex = bake_part_albedo(
        [parts["teeth_upper"], parts["teeth_lower"]],
        teeth_uv_frame(hp),
        bp.teeth_texture_size,
        lambda p: textures.teeth_albedo(p, hp, bp.seed),
    )
    mouth_tex = bake_part_albedo(
        [parts["mouth_cavity"]],
        cavity_uv_frame(hp),
        bp.mouth_texture_size,
        lambda p: textures.mouth_albedo(p, hp, bp.seed),
    )

    weights = groups.vertex_weights(v, nrm, hp)
    weights["jaw"] = groups.relax_jaw(v, f, weights["jaw"], hp)
    lms = groups.landmarks(v, nrm, hp)

    mesh.write_obj(out / "skin.obj", v, f, uvs, "mimika head skin (generated; see asset.json)")
    for name, (pv, pf, puv) in parts.items():
        mesh.write_obj(out / f"{name}.obj", pv, pf, puv, f"mimika head part {name}")
    _png(out / "skin_albedo.png", tex["skin_albedo"])
    _png(out / "skin_normal.png", tex["skin_normal"])
    _png(out / "skin_roughness.png", tex["skin_roughness"])
    _png(out / "eye_albedo.png", eye_tex)
    _png(out / "teeth_albedo.png", teeth_tex)
    _png(out / "mouth_albedo.png", mouth_tex)
    save_npz(out / "groups.npz", groups.groups_from_weights(weights))
    cav_v = parts["mouth_cavity"][0]
    save_npz(
        out / "part_weights.npz",
        {
            "mouth_cavity.jaw": _cavity_jaw(cav_v, hp),
            "teeth_lower.jaw": np.ones(len(parts["teeth_lower"][0]), np.float32),
            "teeth_upper.jaw": np.zeros(len(parts["teeth_upper"][0]), np.float32),
        },
    )
    save_npz(out / "bindings.npz", bindings)
    (out / "landmarks.json").write_text(json.dumps(lms, indent=1) + "\n")
    meta = _metadata(bp, v, f, parts, lms, stats)
    (out / "asset.json").write_text(json.dumps(meta, indent=2) + "\n")
    # From the files just written, so `python -m pipeline.assets wrinkles` gives the same bytes.
    wrinkles.bake_asset(out)
    _log(f"wrinkles baked; written to {out}", t0, verbose)
    return meta


def _cavity_jaw(v: Array, hp: HeadParams) -> Array:
    """Jaw weight of the mouth-cavity vertices: floor and tongue follow the jaw."""
    from .sdf import smoothstep

    return smoothstep(hp.mouth_y + 0.004, hp.mouth_y - 0.004, v[:, 1]).astype(np.float32)


TEXTURES = {
    "skin_albedo": "skin_albedo.png",
    "skin_normal": "skin_normal.png",
    "skin_roughness": "skin_roughness.png",
    "eye_albedo": "eye_albedo.png",
    "teeth_albedo": "teeth_albedo.png",
    "mouth_albedo": "mouth_albedo.png",
    "skin_wrinkles": wrinkles.FILE,
}
"""``asset.json``'s ``textures``: texture name -> file."""

TEXTURE_ENCODING = {
    "skin_albedo.png": "sRGB 8-bit",
    "skin_roughness.png": "linear 8-bit grayscale, roughness = value / 255",
    "skin_normal.png": (
        "tangent space, linear 8-bit, n = 2 * rgb / 255 - 1; s = dp/du (Mitsuba's "
        "frame), t = n x s = +v (OpenGL, green up); load with raw: true"
    ),
    wrinkles.FILE: (
        "expression wrinkle layers, offsets to skin_normal's red/green per texel "
        "(pipeline/assets/wrinkles.py; blended per frame by pipeline/render/wrinkles.py)"
    ),
    "eye_albedo.png": (
        "sRGB lat-long: rows = polar angle from the eye's +Z gaze axis (top row = "
        "pupil), columns = azimuth atan2(y, x)"
    ),
    "teeth_albedo.png": (
        "sRGB, enamel and gums of both tooth rows; the parts' UVs are a cylinder "
        "projection about a vertical axis behind the incisors (u = azimuth, v = height)"
    ),
    "mouth_albedo.png": "sRGB, tongue and cavity walls; UVs as for the teeth",
}
"""``asset.json``'s ``texture_encoding``: how each texture file encodes its values."""

NOTES = {
    "cornea": (
        "closed lens over the iris for a dielectric (ior 1.376); with path max_depth 3 "
        "a dielectric blocks direct light to the iris behind it, so leave it out or "
        "raise max_depth (the preview leaves it out and uses a glossy eyeball)"
    ),
    "lips": "separate surfaces meeting at the closed-mouth line (a ~1.6 mm slit)",
    "jaw": "skin group 'jaw' + part_weights.npz; teeth_lower moves rigidly with it",
}
"""``asset.json``'s ``notes`` on the parts."""


def _part_entries(v: Array, f: Array, parts: dict) -> list[dict]:
    """``asset.json``'s ``parts``: the skin, then every other part with its role and sizes."""
    roles = {r: r for r in ("eye", "cornea", "teeth", "mouth", "lashes")}
    plist = [
        {
            "name": "skin",
            "file": "skin.obj",
            "role": "skin",
            "vertices": int(len(v)),
            "faces": int(len(f)),
            "textures": {
                "albedo": "skin_albedo.png",
                "normal": "skin_normal.png",
                "roughness": "skin_roughness.png",
            },
        }
    ]
    for name, (pv, pf, _) in parts.items():
        role = roles[name.split("_")[0]]
        entry = {
            "name": name,
            "file": f"{name}.obj",
            "role": role,
            "vertices": int(len(pv)),
            "faces": int(len(pf)),
        }
        if role in ("eye", "teeth", "mouth"):
            entry["textures"] = {"albedo": f"{role}_albedo.png"}
        plist.append(entry)
    return plist


def _geometry(hp: HeadParams, v: Array, named: dict) -> dict:
    """``asset.json``'s eyes, jaw hinge, mouth and eye corners and head height."""
    return {
        "eyes": {
            tag: {
                "centre": _r(hp.eye_centre(side)),
                "radius": hp.eye_radius,
                "iris_radius": hp.iris_radius,
                "pupil_radius": hp.pupil_radius,
                "gaze": [0.0, 0.0, 1.0],
            }
            for side, tag in ((1, "left"), (-1, "right"))
        },
        "jaw_hinge": {
            "point": _r(hp.jaw_hinge),
            "axis": [1.0, 0.0, 0.0],
            "note": "right-hand rotation about +axis by a positive angle opens the mouth",
            "condyles": [
                _r((-0.050, hp.jaw_hinge[1], hp.jaw_hinge[2])),
                _r((0.050, hp.jaw_hinge[1], hp.jaw_hinge[2])),
            ],
        },
        "mouth_corners": {
            "left": _r(v[named["mouth_corner_left"]]),
            "right": _r(v[named["mouth_corner_right"]]),
        },
        "eye_corners": {
            k: _r(v[named[f"eye_{k}"]])
            for k in ("inner_left", "outer_left", "inner_right", "outer_right")
        },
        "head_height": round(float(v[:, 1].max() - v[named["menton"], 1]), 6),
    }


def _metadata(bp: BuildParams, v, f, parts, lms, stats) -> dict:
    """The content of ``asset.json``."""
    return {
        "format_version": FORMAT_VERSION,
        "generator": "python -m pipeline.assets build",
        "units": "metres",
        "axes": "head space: +Y up, +Z out of the face, +X subject's left (pipeline.conventions)",
        "uv_convention": (
            "OBJ: v = 0 is the image's bottom row. Mitsuba bitmaps put the PNG's top row at "
            "v = 0, so meshes built from numpy need v' = 1 - v (Mitsuba's OBJ loader flips "
            "itself)."
        ),
        "parts": _part_entries(v, f, parts),
        "textures": dict(TEXTURES),
        "texture_encoding": dict(TEXTURE_ENCODING),
        **_geometry(bp.head, v, lms["named"]),
        "nominal_head_height": 0.23,
        "skin_openings": "one boundary loop: the mouth, behind the lips (cavity part covers it)",
        "notes": dict(NOTES),
        "groups": {
            "file": "groups.npz",
            "layout": "name -> uint32 sorted vertex indices; name.weights -> float32 in [0, 1]",
            "min_weight": groups.MIN_WEIGHT,
            "uncut": list(groups.UNCUT_GROUPS),
            "names": sorted(groups.REQUIRED),
        },
        "part_weights": "part_weights.npz: <part>.jaw -> float32 per part vertex",
        "bindings": (
            "bindings.npz: parts posed on the skin (lashes, pipeline.face.attach): "
            "<part>.skin_vertices (Vp, 3) uint32 skin triangle, <part>.bary (Vp, 3) float32 "
            "root barycentrics, <part>.offset (Vp, 3) float32 offset in the triangle frame "
            "(e1 along the first edge, e2 = n x e1, n the face normal)"
        ),
        "landmarks": "landmarks.json: ibug68 (iBUG 300-W order, 'right' = subject's right) + named",
        "build": {**_plain(bp.as_dict()), **stats},
    }


def _plain(d):
    if isinstance(d, dict):
        return {k: _plain(x) for k, x in d.items()}
    if isinstance(d, (list, tuple)):
        return [_plain(x) for x in d]
    return d

"""Procedural skin and eye textures, painted as functions of 3D position.

The skin painter receives the surface point under each texel (``P : (T, 3) float32``) and
evaluates colour, roughness and a micro-height field there; :mod:`bake` turns the result
into images. Painting in 3D (not in UV space) keeps features the right size regardless
of how the spherical UV stretches, and is seam-free. Colours are linear RGB.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw
from scipy import ndimage

from . import sculpt
from .noise import fbm, value_noise
from .params import HeadParams
from .sdf import mirror, smoothstep

Array = np.ndarray


def srgb_to_linear(c) -> Array:
    c = np.asarray(c, np.float32) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb8(x: Array) -> Array:
    x = np.clip(x, 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (s * 255.0 + 0.5).astype(np.uint8)


SKIN = srgb_to_linear((212, 160, 134))
BLUSH = srgb_to_linear((206, 128, 112))
LIP = srgb_to_linear((176, 98, 92))
LIP_INNER = srgb_to_linear((150, 62, 64))
MOUTH = srgb_to_linear((96, 34, 36))
BROW_HAIR = srgb_to_linear((52, 38, 30))
SCALP_HAIR = srgb_to_linear((46, 34, 27))
CARUNCLE = srgb_to_linear((190, 110, 104))
NOSTRIL = srgb_to_linear((70, 36, 32))
ENAMEL = srgb_to_linear((238, 232, 214))
ENAMEL_NECK = srgb_to_linear((224, 206, 168))
ENAMEL_EDGE = srgb_to_linear((204, 208, 206))
GUM = srgb_to_linear((206, 112, 118))
TONGUE = srgb_to_linear((212, 122, 122))
MOUTH_WALL = srgb_to_linear((205, 96, 98))


def _gauss(p: Array, centre, radii) -> Array:
    q = (p - np.asarray(centre, np.float32)) / np.asarray(radii, np.float32)
    return np.exp(-np.einsum("ij,ij->i", q, q)).astype(np.float32)


def skin_fields(p: Array, hp: HeadParams) -> dict[str, Array]:
    """Distances to sculpt components at surface points, for region masks.

    Returns
    -------
    fields : dict of (T,) float32
        ``lip_upper``, ``lip_lower``, ``ears``, ``nose``, ``brow`` (component SDFs), and
        ``opening`` (mouth slit/pocket), ``nostril``, ``socket`` (distance to the eye
        socket wall), ``caruncle`` (its SDF), ``crease`` (upper-lid fold, 0..1).
    """
    parts: dict[str, Array] = {}
    sculpt.head_sdf(p, hp, parts)
    parts["opening"] = sculpt.mouth_opening(p, hp)
    parts["nostril"] = sculpt.nostrils(p)
    sock = np.minimum(sculpt.eye_shape(p, hp, 1), sculpt.eye_shape(p, hp, -1))
    parts["socket"] = (sock - hp.socket_gap).astype(np.float32)
    parts["caruncle"] = np.minimum(sculpt.caruncle_sdf(p, hp, 1), sculpt.caruncle_sdf(p, hp, -1))
    parts["crease"] = (sculpt.lid_crease(p, hp, 1) + sculpt.lid_crease(p, hp, -1)) / 0.0004
    return parts


def _eye_local(p: Array, hp: HeadParams) -> tuple[Array, Array, Array]:
    """Offsets from the nearer eyeball centre: lateral ``dx``, ``dy``, ``dz``."""
    side = np.where(p[:, 0] >= 0, 1.0, -1.0).astype(np.float32)
    c = np.stack([side * hp.eye_x, np.full_like(side, hp.eye_y), np.full_like(side, hp.eye_z)], 1)
    q = p - c
    return q[:, 0] * side, q[:, 1], q[:, 2]


def lid_margin_masks(p: Array, hp: HeadParams) -> tuple[Array, Array]:
    """Soft masks of the upper and lower lid margins (lash lines), ``(T,)`` each."""
    dx, dy, dz = _eye_local(p, hp)
    near = smoothstep(0.022, 0.016, np.sqrt(dx * dx + dy * dy + dz * dz)) * (dz > -0.001)
    up = sculpt.lid_margin(hp, dx, True)
    lo = sculpt.lid_margin(hp, dx, False)
    within = smoothstep(-hp.fissure_medial - 0.001, -hp.fissure_medial + 0.002, dx) * smoothstep(
        hp.fissure_lateral + 0.0025, hp.fissure_lateral - 0.001, dx
    )
    m_up = np.exp(-(((dy - up - 0.0004) / 0.0008) ** 2)) * near * within
    m_lo = np.exp(-(((dy - lo + 0.0002) / 0.0006) ** 2)) * near * within
    return m_up.astype(np.float32), m_lo.astype(np.float32)


def hairline_mask(p: Array, seed: int) -> Array:
    """Short-cropped scalp hair: 1 on the scalp, 0 on face, ears and neck."""
    q = p.astype(np.float64) - np.array([0.0, -0.005, -0.005])
    az = np.degrees(np.abs(np.arctan2(q[:, 0], q[:, 2])))
    el = np.degrees(np.arctan2(q[:, 1], np.hypot(q[:, 0], q[:, 2])))
    # Hairline elevation by azimuth: forehead, temples, above the ears, nape.
    el_line = np.interp(
        az, [0, 22, 42, 60, 72, 84, 100, 125, 180], [41, 39, 33, 30, 24, 4, 8, -14, -30]
    )
    jitter = 1.6 * fbm(p, 0.004, 3, seed + 7)
    return smoothstep(-1.2, 1.2, el - el_line + jitter).astype(np.float32)


def brow_map(hp: HeadParams, seed: int, px: float = 0.00005) -> tuple[Array, tuple]:
    """Eyebrow hair density painted as strokes in the frontal (x, y) plane.

    Returns
    -------
    density : (H, W) float32
        0 = bare skin, 1 = opaque hair; row 0 at the top (largest y).
    frame : (x0, y1, pixel size)
        ``col = (x - x0) / px``, ``row = (y1 - y) / px`` after the 3x box downsampling.
    """
    x0, x1, y0, y1 = -0.066, 0.066, 0.004, 0.034
    w, h = int(round((x1 - x0) / px)), int(round((y1 - y0) / px))
    img = Image.new("L", (w, h), 0)
    draw = ImageDraw.Draw(img)
    for k, side in enumerate((1, -1)):
        rng = np.random.default_rng(seed + 31 * k)
        n = 1300
        s = rng.beta(1.3, 1.6, n)
        x = 0.0125 + 0.0445 * s
        yc = 0.0153 + 0.0058 * (1.0 - ((s - 0.60) / 0.60) ** 2) - 0.0012 * s**3
        thick = 0.0082 * (1.0 - s) + 0.0030 * s
        y = yc + (rng.random(n) - 0.45) * thick
        ang = np.radians(np.interp(s, [0.0, 0.12, 0.35, 0.7, 1.0], [80, 62, 22, 2, -14]))
        ang += rng.normal(0, np.radians(7), n)
        ln = rng.uniform(0.0045, 0.0080, n) * (1.0 - 0.35 * s)
        curl = rng.normal(0.0, 0.25, n)
        dark = rng.uniform(0.55, 1.0, n) * (1.0 - 0.35 * smoothstep(0.75, 1.0, s))
        for i in range(n):
            pts = []
            for t in np.linspace(0.0, 1.0, 5):
                a = ang[i] + curl[i] * t - 0.35 * t * t * np.sign(np.cos(ang[i]))
                xx = x[i] + ln[i] * t * np.cos(a)
                yy = y[i] + ln[i] * t * np.sin(a)
                pts.append(((side * xx - x0) / px, (y1 - yy) / px))
            draw.line(pts, fill=int(255 * dark[i]), width=3)
    img = img.resize((w // 3, h // 3), Image.BOX)
    return np.asarray(img, np.float32) / 255.0, (x0, y1, px * 3)


def sample_brow(p: Array, normals: Array, bmap: tuple) -> Array:
    density, (x0, y1, px) = bmap
    rows = (y1 - p[:, 1]) / px - 0.5
    cols = (p[:, 0] - x0) / px - 0.5
    v = ndimage.map_coordinates(density, [rows, cols], order=1, mode="constant", cval=0.0)
    front = smoothstep(0.2, 0.5, normals[:, 2]) * (p[:, 2] > 0.05)
    return (np.clip(2.0 * v, 0.0, 1.0) * front).astype(np.float32)


def skin_albedo(p: Array, normals: Array, f: dict, hp: HeadParams, seed: int, bmap: tuple) -> Array:
    """Linear albedo ``(T, 3) float32`` at skin points ``p`` with outward ``normals``."""
    q = mirror(p)
    col = np.tile(SKIN, (len(p), 1))
    # Low-frequency variation: a little lighter on the forehead, warmer at the extremities.
    lf = fbm(p, 0.022, 3, seed + 1)
    col *= (1.0 + 0.055 * lf)[:, None]
    col *= (1.0 + 0.03 * fbm(p, 0.0035, 2, seed + 2))[:, None]
    warm = np.clip(
        0.55 * _gauss(q, (0.040, -0.028, 0.072), (0.020, 0.016, 0.020))
        + 0.50 * _gauss(p, (0.0, -0.028, 0.112), (0.010, 0.010, 0.010))
        + 0.25 * _gauss(p, (0.0, -0.005, 0.098), (0.006, 0.020, 0.010))
        + 0.30 * _gauss(p, (0.0, -0.100, 0.085), (0.016, 0.012, 0.014))
        + 0.40 * smoothstep(0.0025, 0.0, f["ears"]) * (np.abs(p[:, 0]) > 0.06)
        + 0.15 * (1.0 + lf) * 0.5,
        0.0,
        1.0,
    )
    col = col * (1.0 - 0.45 * warm[:, None]) + BLUSH * (0.45 * warm[:, None])
    # Slight darkening of the eyelid crease and below the eyes, lighter T-zone.
    dx, dy, dz = _eye_local(p, hp)
    crease = 0.5 * np.exp(-(((dy - 0.0088) / 0.0030) ** 2)) * np.exp(-(((dx - 0.001) / 0.011) ** 2))
    crease = np.maximum(crease * (dz > 0), f["crease"])
    under = np.exp(-(((dy + 0.0085) / 0.0035) ** 2)) * np.exp(-(((dx + 0.002) / 0.011) ** 2))
    under *= dz > 0
    col *= (1.0 - 0.16 * crease - 0.05 * under)[:, None]
    col *= (1.0 + 0.03 * _gauss(p, (0.0, 0.05, 0.09), (0.02, 0.03, 0.03)))[:, None]
    # Lips: vermilion where the surface belongs to a lip tube, darker toward the inside.
    d_lip = np.minimum(f["lip_upper"], f["lip_lower"])
    lip = smoothstep(0.0009, 0.0001, d_lip) * (p[:, 1] > hp.mouth_y - 0.013)
    lipcol = LIP * (1.0 + 0.05 * fbm(p, 0.0015, 2, seed + 3))[:, None]
    col = col * (1.0 - lip[:, None]) + lipcol * lip[:, None]
    inner = smoothstep(0.0008, 0.0002, np.abs(f["opening"]))
    deep = smoothstep(0.0, 0.006, sculpt.arch_z(hp, p[:, 0]) + 0.001 - p[:, 2])
    innercol = LIP_INNER * (1.0 - deep[:, None]) + MOUTH * deep[:, None]
    col = col * (1.0 - inner[:, None]) + innercol * inner[:, None]
    # Sockets (visible in the corners of the eyes): conjunctiva / caruncle pink.
    sock = smoothstep(0.0009, 0.0002, np.abs(f["socket"]))
    sock = np.maximum(sock, smoothstep(0.0004, 0.0, f["caruncle"]))
    col = col * (1.0 - sock[:, None]) + CARUNCLE * sock[:, None]
    nost = smoothstep(0.0006, -0.0004, f["nostril"])
    col = col * (1.0 - 0.85 * nost[:, None]) + NOSTRIL * (0.85 * nost[:, None])
    # Hair: brows, lash lines, cropped scalp.
    brow = sample_brow(p, normals, bmap)
    col = col * (1.0 - 0.92 * brow[:, None]) + BROW_HAIR * (0.92 * brow[:, None])
    m_up, m_lo = lid_margin_masks(p, hp)
    col *= (1.0 - 0.88 * m_up - 0.35 * m_lo)[:, None]
    hair = hairline_mask(p, seed) * smoothstep(0.0, 0.003, f["ears"])
    streak = 1.0 + 0.25 * value_noise(p * np.array([1.0, 0.3, 1.0], np.float32), 0.0008, seed + 9)
    col = col * (1.0 - 0.93 * hair[:, None]) + (SCALP_HAIR * streak[:, None]) * (
        0.93 * hair[:, None]
    )
    return np.clip(col, 0.0, 1.0).astype(np.float32)


def skin_roughness(p: Array, f: dict, hp: HeadParams, seed: int) -> Array:
    """Roughness ``(T,) float32`` for the principled BSDF: oily T-zone, glossy lips."""
    q = mirror(p)
    r = np.full(len(p), 0.56, np.float32)
    tzone = np.clip(
        _gauss(p, (0.0, 0.048, 0.088), (0.028, 0.025, 0.03))
        + _gauss(p, (0.0, -0.015, 0.105), (0.012, 0.030, 0.03))
        + 0.5 * _gauss(p, (0.0, -0.095, 0.09), (0.015, 0.012, 0.02)),
        0.0,
        1.0,
    )
    r -= 0.15 * tzone
    r -= 0.05 * _gauss(q, (0.040, -0.028, 0.072), (0.02, 0.016, 0.02))
    d_lip = np.minimum(f["lip_upper"], f["lip_lower"])
    lip = smoothstep(0.0009, 0.0001, d_lip)
    r = r * (1.0 - lip) + 0.33 * lip
    inner = smoothstep(0.0008, 0.0002, np.abs(f["opening"]))
    r = r * (1.0 - inner) + 0.22 * inner
    hair = hairline_mask(p, seed) * smoothstep(0.0, 0.003, f["ears"])
    r = r * (1.0 - hair) + 0.75 * hair
    # Tear film: the caruncle and the lid margins' inner edge (waterline) are wet.
    wet = np.maximum(
        smoothstep(0.0012, 0.0003, np.abs(f["socket"])), smoothstep(0.0005, 0.0, f["caruncle"])
    )
    r = r * (1.0 - wet) + 0.10 * wet
    r += 0.04 * fbm(p, 0.006, 2, seed + 5)
    return np.clip(r, 0.05, 0.95).astype(np.float32)


def skin_height(p: Array, normals: Array, f: dict, hp: HeadParams, seed: int) -> Array:
    """Micro-relief ``(T,) float32`` in metres (positive = outward) for the normal map.

    Pores (denser on nose and cheeks), faint forehead lines, crow's feet and vertical
    lip lines. Amplitudes are tens of micrometres: they read as surface texture in
    highlights, not as geometry.
    """
    q = mirror(p)
    pore_n = value_noise(p, 0.00055, seed + 11)
    pores = -smoothstep(0.25, 0.85, pore_n)
    density = 0.6 + 0.9 * np.clip(
        _gauss(p, (0.0, -0.022, 0.11), (0.012, 0.016, 0.02))
        + _gauss(q, (0.038, -0.030, 0.075), (0.018, 0.016, 0.02)),
        0.0,
        1.0,
    )
    h = 0.000010 * pores * density
    h += 0.000005 * fbm(p, 0.0015, 2, seed + 12)
    # Forehead: three wavy horizontal lines.
    fh = _gauss(p, (0.0, 0.052, 0.085), (0.040, 0.022, 0.04)) * (p[:, 2] > 0.05)
    for k, y0 in enumerate((0.043, 0.054, 0.066)):
        wob = 0.0012 * value_noise(p * np.array([1, 0, 0], np.float32), 0.012, seed + 20 + k)
        yl = y0 + 0.004 * (p[:, 0] / 0.04) ** 2 + wob
        h -= 0.000035 * fh * np.exp(-(((p[:, 1] - yl) / 0.00055) ** 2))
    # Crow's feet: fan of lines from the lateral canthus.
    dx, dy, dz = _eye_local(p, hp)
    cx, cy = dx - (hp.fissure_lateral + 0.002), dy - hp.canthus_lateral_y
    r = np.hypot(cx, cy)
    ang = np.arctan2(cy, cx)
    fan = smoothstep(0.0, 0.003, cx) * smoothstep(0.016, 0.006, r) * smoothstep(0.003, 0.006, r)
    wav = np.cos(ang * 9.0 + 0.6 * value_noise(p, 0.004, seed + 30))
    h -= 0.000020 * fan * smoothstep(0.6, 1.0, wav)
    # Lip lines: fine vertical grooves on the vermilion.
    d_lip = np.minimum(f["lip_upper"], f["lip_lower"])
    lip = smoothstep(0.0009, 0.0001, d_lip)
    grooves = np.cos(p[:, 0] / 0.0011 * np.pi + 1.5 * value_noise(p, 0.002, seed + 40))
    h = h * (1.0 - lip) - 0.000012 * lip * smoothstep(0.5, 1.0, grooves)
    return h.astype(np.float32)


def eye_albedo(size: int, hp: HeadParams, seed: int) -> Array:
    """Lat-long eyeball texture ``(size // 2, size, 3)`` linear RGB.

    Row ``r`` holds polar angle ``theta = pi * (r + 0.5) / H`` from the +Z gaze axis
    (pupil at the top rows), column ``c`` the azimuth ``phi = 2 pi (c + 0.5) / W - pi``.
    """
    h, w = size // 2, size
    theta = np.pi * (np.arange(h) + 0.5) / h
    phi = 2 * np.pi * (np.arange(w) + 0.5) / w - np.pi
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    t_iris = np.arcsin(hp.iris_radius / hp.eye_radius)
    t_pupil = np.arcsin(hp.pupil_radius / hp.eye_radius)
    rng = np.random.default_rng(seed)
    sclera = np.array(srgb_to_linear((226, 219, 208)))
    pink = np.array(srgb_to_linear((226, 196, 188)))
    img = (
        sclera * (1 - smoothstep(0.9, 1.9, th))[..., None]
        + pink * smoothstep(0.9, 1.9, th)[..., None]
    )
    # Veins: random walks from the equator toward the limbus.
    canvas = Image.new("L", (w, h), 0)
    draw = ImageDraw.Draw(canvas)
    for _ in range(70):
        x = rng.uniform(0, w)
        y = h * rng.uniform(0.42, 0.55)
        pts = [(x, y)]
        ang = -np.pi / 2 + rng.normal(0, 0.5)
        for _ in range(int(rng.integers(10, 22))):
            ang += rng.normal(0, 0.45)
            x += 3.0 * np.cos(ang)
            y += 3.0 * np.sin(ang) - 1.2
            pts.append((x, y))
            if y < h * (t_iris / np.pi) * 1.15:
                break
        draw.line(pts, fill=int(rng.uniform(60, 150)), width=1)
    veins = np.asarray(canvas, np.float32) / 255.0
    veins = ndimage.gaussian_filter(veins, 0.6)
    vein_col = np.array(srgb_to_linear((170, 60, 60)))
    img = img * (1 - 0.6 * veins[..., None]) + vein_col * (0.6 * veins[..., None])
    # Iris: brown-hazel with radial fibres, a lighter collarette and a dark limbal ring.
    rr = th / t_iris  # 0 at centre, 1 at the limbus
    fib = np.sin(ph * 90 + 3.0 * np.sin(ph * 7 + rr * 6)) * 0.5 + 0.5
    fib2 = np.asarray(
        ndimage.gaussian_filter(rng.random((h, w)).astype(np.float32), (2.0, 0.6)), np.float32
    )
    iris_a = np.array(srgb_to_linear((92, 66, 40)))
    iris_b = np.array(srgb_to_linear((150, 118, 70)))
    mix = np.clip(
        0.35 * fib + 0.9 * (fib2 - 0.5) + 0.5 * np.exp(-(((rr - 0.45) / 0.12) ** 2)), 0, 1
    )
    iris = iris_a * (1 - mix[..., None]) + iris_b * mix[..., None]
    iris *= (1.0 - 0.55 * smoothstep(0.78, 1.0, rr))[..., None]
    m_iris = smoothstep(1.03, 0.97, rr)
    img = img * (1 - m_iris[..., None]) + iris * m_iris[..., None]
    m_pupil = smoothstep(t_pupil * 1.06, t_pupil * 0.94, th)
    img = img * (1 - m_pupil[..., None]) + 0.008 * m_pupil[..., None]
    return np.clip(img, 0, 1).astype(np.float32)


def teeth_albedo(p: Array, hp: HeadParams, seed: int) -> Array:
    """Linear albedo ``(T, 3)`` of both tooth rows at points ``p``: enamel (yellower at the
    neck, greyer and translucent-looking at the incisal edge) or gum, whichever of the
    two surfaces ``p`` lies on."""
    teeth = np.minimum(sculpt.teeth_only_sdf(p, hp, True), sculpt.teeth_only_sdf(p, hp, False))
    gums = np.minimum(sculpt.gum_sdf(p, hp, True), sculpt.gum_sdf(p, hp, False))
    gum = smoothstep(0.00015, -0.00015, gums - teeth)
    upper = p[:, 1] > hp.mouth_y - 0.0003
    y_edge = np.where(upper, hp.mouth_y - 0.0010, hp.mouth_y + 0.0004)
    from_edge = np.abs(p[:, 1] - y_edge)
    # Past the gum margin it is gum, also where a root shows through it.
    line = np.where(upper, sculpt.gum_line(p[:, 0], hp, True), sculpt.gum_line(p[:, 0], hp, False))
    gum = np.maximum(gum, smoothstep(line + 0.0002, line + 0.0008, from_edge))
    neck = smoothstep(0.004, 0.009, from_edge)[:, None]
    edge = smoothstep(0.0014, 0.0003, from_edge)[:, None]
    col = ENAMEL * (1.0 - neck) + ENAMEL_NECK * neck
    col = col * (1.0 - 0.6 * edge) + ENAMEL_EDGE * (0.6 * edge)
    col *= (1.0 + 0.04 * fbm(p, 0.002, 2, seed + 50))[:, None]
    gcol = GUM * (1.0 + 0.06 * fbm(p, 0.0015, 2, seed + 51))[:, None]
    out = col * (1.0 - gum[:, None]) + gcol * gum[:, None]
    return np.clip(out, 0.0, 1.0).astype(np.float32)


def mouth_albedo(p: Array, hp: HeadParams, seed: int) -> Array:
    """Linear albedo ``(T, 3)`` of the mouth cavity: tongue, and the walls darker red
    toward the throat (dark, not black: the cavity gets little light anyway)."""
    tongue = smoothstep(0.0006, -0.0002, sculpt.tongue_sdf(p, hp))[:, None]
    papillae = 1.0 + 0.08 * value_noise(p, 0.0007, seed + 60)
    tcol = TONGUE * papillae[:, None]
    back = smoothstep(hp.mouth_z - 0.035, hp.mouth_z - 0.065, p[:, 2])[:, None]
    wall = MOUTH_WALL * (1.0 - 0.30 * back)
    return np.clip(wall * (1.0 - tongue) + tcol * tongue, 0.0, 1.0).astype(np.float32)


def encode_normals(n: Array) -> Array:
    """Unit tangent-space normals ``(..., 3)`` → 8-bit ``(n * 0.5 + 0.5) * 255``."""
    return np.clip(np.round((n * 0.5 + 0.5) * 255.0), 0, 255).astype(np.uint8)

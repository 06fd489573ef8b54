"""The head as one signed-distance function, plus the separate parts' SDFs.

``head_sdf`` composes smooth unions/subtractions of simple primitives. It is evaluated
three times in a build: on the narrow band of the marching-cubes grid, at the render
mesh's vertices (to pull decimated vertices back onto the sculpt) and at texel positions
(to bake the normal map), so it must stay a pure function of ``(p, HeadParams)``.

The mouth is carved as a thin slit between two lip tubes that opens into a pocket; the
build later cuts the pocket's deep end away so the skin has one opening, behind which the
mouth-cavity part sits. Eye sockets are carved with a clearance around eyeball + cornea,
and the lids are the flesh left between the socket and a larger hollow, opened by the
palpebral fissure.
"""

from __future__ import annotations

import numpy as np

from .params import HeadParams
from .sdf import (
    capsule,
    ellipsoid,
    length,
    mirror,
    rotation,
    round_cone,
    smax,
    smin,
    smoothstep,
    sphere,
    subtract,
    torus,
)

Array = np.ndarray
F32 = np.float32


def _mirror_soft(p: Array, k: float) -> Array:
    """:func:`.sdf.mirror`, rounded over ``|x| < k``: no crease where a shape crosses x = 0."""
    q = p.copy()
    q[:, 0] = np.sqrt(q[:, 0] ** 2 + k * k) - k
    return q


def arch_z(hp: HeadParams, x: Array) -> Array:
    """Depth of the lip front line at lateral offset ``x`` (the dental arch)."""
    return hp.mouth_z - hp.arch_k * x * x


def mouth_line_y(hp: HeadParams, x: Array) -> Array:
    """Height of the closed-mouth line; corners sit a little lower than the midline."""
    s = np.clip(np.abs(x) / hp.mouth_half_width, 0.0, 1.0)
    return hp.mouth_y - 0.0010 * s**2


def lip_tube(
    p: Array,
    hp: HeadParams,
    dy: float,
    dz: float,
    half_width: float,
    ry_out: float,
    ry_in: float,
    rz: float,
    upper: bool,
) -> Array:
    """A lip: a tube with elliptic cross-section swept along the mouth arch.

    ``ry_out`` is the radius away from the mouth line (up for the upper lip), ``ry_in``
    toward it; both taper to the corners. The upper lip's outer radius carries the
    cupid's bow.
    """
    x = p[:, 0]
    t = np.clip(x, -half_width, half_width)
    s = t / half_width
    taper = np.sqrt(np.maximum(1.0 - s * s, 0.0))
    fall = 0.40 + 0.60 * taper**0.8
    yc = mouth_line_y(hp, t) + dy
    zc = arch_z(hp, t) + dz - 0.0020 * s * s
    ro = ry_out * fall
    if upper:
        bow = 0.0011 * np.exp(-(((np.abs(t) - 0.0058) / 0.0035) ** 2)) - 0.0007 * np.exp(
            -((t / 0.0022) ** 2)
        )
        ro = ro + bow * taper
    ri = ry_in * fall
    rzz = rz * (0.45 + 0.55 * taper)
    qy = p[:, 1] - yc
    away = qy > 0 if upper else qy < 0
    ry = np.where(away, ro, ri)
    qz = p[:, 2] - zc
    qx = x - t
    rmin = np.minimum(ry, rzz)
    k = np.sqrt((qy / ry) ** 2 + (qz / rzz) ** 2 + (qx / rmin) ** 2)
    return ((k - 1.0) * rmin).astype(F32)


def fissure_sdf2(hp: HeadParams, dx: Array, dy: Array) -> Array:
    """2D pseudo-distance to the palpebral fissure (almond) in the eye's frontal plane.

    ``dx`` is the lateral offset from the eyeball centre (positive away from the nose),
    ``dy`` the vertical one; negative inside the opening.
    """
    wm, wl = hp.fissure_medial, hp.fissure_lateral
    xm = 0.5 * (wl - wm)
    w = 0.5 * (wl + wm)
    up = lid_margin(hp, dx, upper=True)
    lo = lid_margin(hp, dx, upper=False)
    return np.maximum(np.maximum(dy - up, lo - dy), np.abs(dx - xm) - w).astype(F32)


def lid_margin(hp: HeadParams, dx: Array, upper: bool) -> Array:
    """Height of the upper/lower lid margin above the eye centre at lateral offset ``dx``."""
    wm, wl = hp.fissure_medial, hp.fissure_lateral
    xm = 0.5 * (wl - wm)
    w = 0.5 * (wl + wm)
    s = np.clip((dx - xm) / w, -1.0, 1.0)
    yc = hp.canthus_medial_y + (hp.canthus_lateral_y - hp.canthus_medial_y) * (s + 1.0) * 0.5
    a = np.maximum(1.0 - s * s, 0.0)
    if upper:
        return yc + hp.fissure_up * a**0.62 * (1.0 - 0.18 * s)
    return yc - hp.fissure_down * a**0.80 * (1.0 + 0.12 * s)


def eye_shape(p: Array, hp: HeadParams, side: int) -> Array:
    """Eyeball sphere smoothly joined with the corneal bulge (for ``side`` = +1 or -1)."""
    c = np.array(hp.eye_centre(side), dtype=F32)
    cc = c + np.array([0.0, 0.0, hp.cornea_offset], dtype=F32)
    return smin(sphere(p, c, hp.eye_radius), sphere(p, cc, hp.cornea_radius), 0.002)


def cornea_sdf(p: Array, hp: HeadParams, side: int) -> Array:
    """Closed lens: the corneal bulge outside the eyeball, closed 0.6 mm inside the eyeball."""
    c = np.array(hp.eye_centre(side), dtype=F32)
    cc = c + np.array([0.0, 0.0, hp.cornea_offset], dtype=F32)
    outer = sphere(p, cc, hp.cornea_radius + 0.0001)
    return np.maximum(outer, -sphere(p, c, hp.eye_radius - 0.0006))


def _eye_region(p: Array, hp: HeadParams, d: Array) -> Array:
    """Carve hollows, lids, sockets and fissures for both eyes into ``d``."""
    for side in (1, -1):
        c = np.array(hp.eye_centre(side), dtype=F32)
        shape = eye_shape(p, hp, side)
        # Orbit: take the face down to the lids so the fissure opens over its full width
        # (the face slopes back from the nose bridge to the medial canthus).
        orbit = ellipsoid(
            p, c + np.array([side * 0.0005, 0.0008, 0.0040], F32), (0.0205, 0.0135, 0.0245)
        )
        # Never deeper than a plane just in front of the eye centre: no pits at the corners.
        orbit = smax(orbit, (c[2] + F32(0.0045)) - p[:, 2], 0.004)
        d = smax(d, -orbit, 0.0160)
        lids_outer = shape - F32(hp.socket_gap + hp.lid_thickness)
        lids = np.maximum(lids_outer, -(shape - F32(hp.socket_gap)))
        lids = np.maximum(lids, -(p[:, 2] - c[2]) - F32(0.004))
        d = smin(d, lids, 0.0070)
        q = p - c
        dx = q[:, 0] * side
        fiss = fissure_sdf2(hp, dx, q[:, 1])
        front = -q[:, 2] - F32(0.002)
        near = length(q) - F32(hp.eye_radius + 0.0065)
        tunnel = np.maximum(np.maximum(fiss, front), near)
        d = smax(d, -tunnel, 0.0009)
        d = d + lid_crease(p, hp, side, shape)
        d = smin(d, caruncle_sdf(p, hp, side), 0.0008)
        d = subtract(d, shape - F32(hp.socket_gap), 0.0004)
    return d


def lid_crease(p: Array, hp: HeadParams, side: int, shape: Array | None = None) -> Array:
    """Depth (metres, >= 0, added to the SDF) of the upper-lid crease groove.

    The groove follows the margin's curve ``crease_height`` above it, fades toward the
    canthi and acts only on the lid's outer surface (not the socket side of the lid).
    """
    c = np.array(hp.eye_centre(side), dtype=F32)
    q = p - c
    dx = q[:, 0] * side
    wm, wl = hp.fissure_medial, hp.fissure_lateral
    s = np.clip((dx - 0.5 * (wl - wm)) / (0.5 * (wl + wm) + 0.003), -1.0, 1.0)
    a = np.maximum(1.0 - s * s, 0.0)
    yc = lid_margin(hp, np.clip(dx, -wm, wl), upper=True) + hp.crease_height * a**0.35
    if shape is None:
        shape = eye_shape(p, hp, side)
    outer = smoothstep(hp.socket_gap + 0.0008, hp.socket_gap + 0.0016, shape)
    front = smoothstep(-0.002, 0.003, q[:, 2])
    groove = np.exp(-(((q[:, 1] - yc) / 0.0008) ** 2))
    return (0.00040 * a**0.7 * groove * outer * front).astype(F32)


def caruncle_sdf(p: Array, hp: HeadParams, side: int) -> Array:
    """The caruncle: a small mound in the medial canthus, on the socket wall."""
    c = np.array(hp.eye_centre(side), dtype=F32)
    dx = -(hp.fissure_medial - 0.0016)
    r = hp.eye_radius + hp.socket_gap
    centre = c + np.array(
        [side * dx, hp.canthus_medial_y - 0.0002, np.sqrt(r * r - dx * dx)], dtype=F32
    )
    return ellipsoid(p, centre, (0.0015, 0.0011, 0.0011), rotation(ry=side * -40.0))


def _nose(p: Array, hp: HeadParams) -> Array:
    tip = np.array(hp.nose_tip, dtype=F32)
    nasion = np.array(hp.nasion, dtype=F32)
    q = mirror(p)
    bridge = round_cone(
        p,
        nasion + np.array([0, 0, -0.004], F32),
        tip + np.array([0, 0.004, -0.006], F32),
        0.0062,
        0.0075,
    )
    # Flatten the bridge's sides: a wedge keeps it narrow at the top and wide at the base.
    side_plane = q[:, 0] - (0.0045 + 0.30 * (nasion[1] - p[:, 1]))
    bridge = smax(bridge, side_plane.astype(F32), 0.004)
    tipball = ellipsoid(p, tip + np.array([0, -0.0005, -0.0088], F32), (0.0098, 0.0090, 0.0088))
    ala = ellipsoid(q, (0.0112, -0.0340, 0.0985), (0.0060, 0.0060, 0.0088), rotation(ry=30.0))
    columella = capsule(p, (0, -0.0350, 0.1075), (0, -0.0405, 0.0990), 0.0030)
    # Fill between the bridge and the face: without it the nose is hollow underneath
    # (a void behind the dorsum, open to the nostrils).
    body = ellipsoid(p, (0.0, -0.0205, 0.0925), (0.0105, 0.0145, 0.0115))
    body = smin(body, ellipsoid(q, (0.0145, -0.0325, 0.0915), (0.0055, 0.0050, 0.0068)), 0.003)
    nose = smin(smin(bridge, tipball, 0.008), ala, 0.0085)
    nose = smin(smin(nose, columella, 0.004), body, 0.006)
    return nose


def nasolabial_groove(q: Array, hp: HeadParams) -> Array:
    """Depth (metres, added to the SDF) of the fold from beside the ala past the mouth
    corner; ``q`` is mirrored. It fades out at both ends: a groove that stops at full
    depth leaves a pit where it meets the ala's crease."""
    a = np.array([0.0215, -0.0390, 0.0915], F32)
    b = np.array([0.0290, hp.mouth_y + 0.0020, 0.0860], F32)
    ba = b - a
    h = np.clip((q - a) @ ba / np.dot(ba, ba), 0.0, 1.0)
    dist = length(q - a - h[:, None] * ba)
    taper = smoothstep(0.0, 0.35, h) * smoothstep(1.0, 0.75, h)
    return (0.0011 * taper * np.exp(-((dist / 0.0030) ** 2))).astype(F32)


def nostrils(p: Array) -> Array:
    """Signed distance to the two nostril openings (carved out of the nose)."""
    q = mirror(p)
    return ellipsoid(
        q, (0.0058, -0.0403, 0.0985), (0.0026, 0.0015, 0.0046), rotation(rx=-32.0, ry=18.0)
    )


def _ears(p: Array, hp: HeadParams) -> Array:
    q = mirror(p)
    c = np.array([hp.ear_x, hp.ear_y, hp.ear_z], dtype=F32)
    # Local frame: x' out of the head (flared back by 20 deg), y' up (tilted back 15 deg).
    r = rotation(rx=15.0, ry=-20.0)
    base = ellipsoid(q, c, (0.0055, 0.0300, 0.0165), r)
    rim = torus(
        q * np.array([1.0, 0.56, 1.0], F32),
        c * np.array([1.0, 0.56, 1.0], F32) + np.array([0.0025, -0.0010 * 0.56, -0.0010], F32),
        0.0138,
        0.0032,
        rotation(rx=15.0 * 0.56, ry=-20.0 - 90.0),
    )
    ear = smin(base, rim, 0.003)
    lobe = ellipsoid(q, c + np.array([0.0010, -0.0235, 0.0040], F32), (0.0048, 0.0085, 0.0075), r)
    ear = smin(ear, lobe, 0.004)
    concha = ellipsoid(q, c + np.array([0.0075, -0.0040, 0.0035], F32), (0.0050, 0.0115, 0.0085), r)
    ear = smax(ear, -concha, 0.0025)
    scapha = ellipsoid(q, c + np.array([0.0065, 0.0105, -0.0010], F32), (0.0030, 0.0080, 0.0090), r)
    ear = smax(ear, -scapha, 0.002)
    tragus = ellipsoid(q, c + np.array([0.0030, -0.0060, 0.0125], F32), (0.0030, 0.0045, 0.0030), r)
    ear = smin(ear, tragus, 0.002)
    return ear


def _head_masses(p: Array, q: Array, hp: HeadParams) -> tuple[Array, Array]:
    """The skull, cheeks, jaw, chin and neck blended into one head, with the submental
    hollow and the temples carved: ``(d, chin)`` (``q`` is ``p`` mirrored)."""
    cranium = ellipsoid(p, (0.0, 0.0280, -0.0090), (0.0740, 0.0895, 0.0985))
    forehead = ellipsoid(p, (0.0, 0.0330, 0.0200), (0.0640, 0.0600, 0.0690))
    midface = ellipsoid(p, (0.0, -0.0150, 0.0260), (0.0630, 0.0560, 0.0590))
    malar = ellipsoid(q, (0.0410, -0.0240, 0.0560), (0.0260, 0.0230, 0.0240), rotation(ry=18.0))
    buccal = ellipsoid(q, (0.0400, -0.0520, 0.0520), (0.0200, 0.0220, 0.0220))
    zyg = capsule(q, (0.0520, -0.0120, 0.0420), (0.0650, -0.0150, 0.0020), 0.0085)
    my = hp.mouth_y
    lowerface = ellipsoid(p, (0.0, -0.0640, 0.0340), (0.0530, 0.0440, 0.0520))
    muzzle = ellipsoid(p, (0.0, my - 0.0040, 0.0600), (0.0460, 0.0360, 0.0385))
    upper_lip_mass = ellipsoid(p, (0.0, my + 0.0100, 0.0870), (0.0250, 0.0140, 0.0160))
    mandible = capsule(q, (0.0515, -0.0800, -0.0030), (0.0190, -0.0990, 0.0640), 0.0120)
    ramus = capsule(q, (0.0515, -0.0800, -0.0030), (0.0545, -0.0300, 0.0040), 0.0110)
    chin = ellipsoid(p, (0.0, -0.0965, 0.0800), (0.0185, 0.0155, 0.0150))
    neck = round_cone(p, (0.0, -0.0600, -0.0200), (0.0, -0.1600, -0.0300), 0.0500, 0.0540)

    d = smin(cranium, forehead, 0.020)
    d = smin(d, midface, 0.022)
    d = smin(d, malar, 0.014)
    d = smin(d, buccal, 0.024)
    d = smin(d, zyg, 0.010)
    d = smin(d, lowerface, 0.020)
    d = smin(d, muzzle, 0.022)
    d = smin(d, upper_lip_mass, 0.010)
    d = smin(d, mandible, 0.020)
    d = smin(d, ramus, 0.016)
    d = smin(d, chin, 0.016)
    d = smin(d, neck, 0.022)
    # Submental hollow between chin and neck and the temples' flattening.
    d = smax(d, -ellipsoid(p, (0.0, -0.132, 0.060), (0.040, 0.018, 0.030)), 0.012)
    d = smax(d, -ellipsoid(q, (0.0800, 0.0300, 0.0400), (0.0120, 0.0250, 0.0220)), 0.012)
    return d, chin


def _mouth_region(p: Array, q: Array, hp: HeadParams, d: Array) -> tuple[Array, Array, Array]:
    """``d`` with the nasolabial folds, the philtrum, both lips and the mentolabial sulcus:
    ``(d, lip_upper, lip_lower)``."""
    my = hp.mouth_y
    # Nasolabial fold: a shallow groove from the ala past the mouth corner, with the cheek
    # fat pad bulging lateral to it.
    pad = ellipsoid(q, (0.0340, -0.0430, 0.0720), (0.0140, 0.0160, 0.0080), rotation(ry=30.0))
    d = smin(d, pad, 0.018)
    d = d + nasolabial_groove(q, hp)

    # Philtrum: two columns from the lip's bow peaks to the columella.
    pcol = capsule(q, (0.0048, my + 0.0060, 0.1025), (0.0032, -0.0415, 0.0990), 0.0011)
    d = smin(d, pcol, 0.0030)

    lip_u = lip_tube(p, hp, 0.0030, -0.0058, hp.mouth_half_width, 0.0060, 0.0034, 0.0080, True)
    lip_l = lip_tube(
        p, hp, -0.0044, -0.0072, hp.mouth_half_width - 0.001, 0.0062, 0.0048, 0.0088, False
    )
    d = smin(d, lip_u, 0.0016)
    d = smin(d, lip_l, 0.0020)
    # Mentolabial sulcus under the lower lip.
    sulcus = capsule(p, (-0.012, my - 0.0190, 0.0955), (0.012, my - 0.0190, 0.0955), 0.0026)
    d = smax(d, -sulcus, 0.009)
    return d, lip_u, lip_l


def head_sdf(p: Array, hp: HeadParams, parts: dict | None = None, mouth_open: bool = True) -> Array:
    """Signed distance to the skin surface.

    Parameters
    ----------
    p : (N, 3) float32
        Points in head space, metres.
    hp : HeadParams
    parts : dict, optional
        If given, filled with component distances ``(N,) float32`` the texture painter uses
        to find regions (``lip_upper``, ``lip_lower``, ``nose``, ``ears``, ``brow``).
    mouth_open : bool
        Carve the slit between the lips and the pocket behind it (``mouth_opening``);
        False gives the closed head, whose inside is flesh.

    Returns
    -------
    d : (N,) float32
    """
    p = np.ascontiguousarray(p, dtype=F32)
    q = mirror(p)
    d, chin = _head_masses(p, q, hp)

    brow = ellipsoid(
        _mirror_soft(p, 0.006),
        (0.0270, 0.0195, 0.0775),
        (0.0250, 0.0080, 0.0110),
        rotation(rx=8.0, ry=22.0, rz=-7.0),
    )
    glabella = ellipsoid(p, (0.0, 0.0140, 0.0800), (0.0140, 0.0090, 0.0100))
    d = smin(d, brow, 0.018)
    d = smin(d, glabella, 0.016)

    d = _eye_region(p, hp, d)

    nose = _nose(p, hp)
    d = smin(d, nose, 0.0065)
    d, lip_u, lip_l = _mouth_region(p, q, hp, d)

    if mouth_open:
        d = smax(d, -mouth_opening(p, hp), 0.0006)
    d = smax(d, -nostrils(p), 0.0018)

    ears = _ears(p, hp)
    d = smin(d, ears, 0.005)

    if parts is not None:
        parts.update(lip_upper=lip_u, lip_lower=lip_l, nose=nose, ears=ears, brow=brow, chin=chin)
    return d.astype(F32)


def teeth_front_z(hp: HeadParams, x: Array, upper: bool = True) -> Array:
    """Depth of the labial face of the upper (or lower) incisors along the dental arch."""
    z0 = hp.mouth_z - hp.lip_depth - (0.0008 if upper else 0.0030)
    return z0 - hp.teeth_arch_k * x * x


def mouth_opening(p: Array, hp: HeadParams) -> Array:
    """The slit between the lips plus the pocket behind it (subtracted from the head)."""
    x = p[:, 0]
    t = np.clip(x, -hp.mouth_half_width, hp.mouth_half_width)
    s = np.abs(t) / hp.mouth_half_width
    half = hp.slit_half * np.sqrt(np.maximum(1.0 - s**4, 0.0)) + 0.0002
    dy = np.abs(p[:, 1] - mouth_line_y(hp, t)) - half
    dx = np.abs(x) - hp.mouth_half_width
    slit = np.maximum(dy, dx).astype(F32)
    slit = np.maximum(slit, teeth_front_z(hp, t) - 0.002 - p[:, 2])
    return np.minimum(slit, mouth_pocket(p, hp))


POCKET_HALF_WIDTH = 0.0200
POCKET_HALF_HEIGHT = 0.0115


def mouth_pocket(p: Array, hp: HeadParams) -> Array:
    """Space behind the lips that holds the teeth; its deep walls are cut from the skin."""
    x = p[:, 0]
    front = teeth_front_z(hp, np.clip(x, -0.03, 0.03)) + F32(0.0008)
    r = 0.0025
    qx = np.abs(x) - (POCKET_HALF_WIDTH - r)
    qy = np.abs(p[:, 1] - (hp.mouth_y - 0.0005)) - (POCKET_HALF_HEIGHT - r)
    qz = np.abs(p[:, 2] - (front - 0.015)) - (0.015 - r)
    q = np.stack([qx, qy, qz], axis=1)
    out = length(np.maximum(q, 0.0)) + np.minimum(q.max(axis=1), 0.0) - r
    return out.astype(F32)


def pocket_cut_mask(p: Array, hp: HeadParams) -> Array:
    """True for skin points on the pocket's deep walls: removed to open the skin mesh."""
    front = teeth_front_z(hp, np.clip(p[:, 0], -0.03, 0.03)) + F32(0.0008)
    return (p[:, 2] < front - 0.0025) & (mouth_pocket(p, hp) < 0.0010)


def mouth_cavity_sdf(p: Array, hp: HeadParams) -> Array:
    """Closed cup behind the lips (inner wall faces the viewer) with a tongue on its floor.

    Its front rim lies in the flesh around the pocket, a little in front of where the
    skin is cut, so no line of sight through the lips reaches the head's inside.
    """
    x = p[:, 0]
    c = np.array([0.0, hp.mouth_y - 0.0030, hp.mouth_z - 0.0370], dtype=F32)
    outer = ellipsoid(p, c, (0.0310, 0.0215, 0.0320))
    inner = ellipsoid(p, c, (0.0288, 0.0195, 0.0298))
    cup = np.maximum(outer, -inner)
    front = p[:, 2] - (teeth_front_z(hp, np.clip(x, -0.03, 0.03)) + F32(0.0008 - 0.0015))
    cup = np.maximum(cup, front)
    # Under the lower lip the skin of the mentolabial sulcus curves back to the rim's
    # depth (0.03 mm under it): a lip raiser that drew that skin back showed the
    # red wall through it. Keep the cup CAVITY_CLEARANCE inside the closed head.
    cup = np.maximum(cup, head_sdf(p, hp, mouth_open=False) + F32(CAVITY_CLEARANCE))
    return smin(cup, tongue_sdf(p, hp), 0.004).astype(F32)


CAVITY_CLEARANCE = 0.0025
"""Least depth of the mouth cavity's walls under the closed head's skin, metres."""


def tongue_sdf(p: Array, hp: HeadParams) -> Array:
    """The tongue on the cavity floor: its tip just behind the lower gums, its top below
    the lower incisal edge, with a shallow median groove."""
    tip = float(teeth_front_z(hp, np.float32(0.0), upper=False)) - 0.0075
    top = hp.mouth_y - 0.0040
    centre = np.array([0.0, top - 0.0075, tip - 0.0215], F32)
    body = ellipsoid(p, centre, (0.0190, 0.0075, 0.0215))
    groove = capsule(p, (0.0, top + 0.0006, tip - 0.005), (0.0, top + 0.0010, tip - 0.030), 0.0011)
    return smax(body, -groove, 0.0025)


TOOTH_WIDTHS = (0.0086, 0.0068, 0.0078, 0.0070, 0.0068, 0.0100)
"""Mesio-distal widths, central incisor to first molar (upper jaw), metres."""
TOOTH_HEIGHTS = (0.0105, 0.0090, 0.0100, 0.0082, 0.0076, 0.0070)
"""Crown heights (incisal edge to gum line), upper jaw."""
TOOTH_THICKNESS = (
    (0.0007, 0.0030),
    (0.0007, 0.0028),
    (0.0012, 0.0034),
    (0.0030, 0.0040),
    (0.0030, 0.0040),
    (0.0042, 0.0050),
)
"""Half labio-lingual thickness at the incisal edge and at the neck, per tooth."""
LOWER_SCALE = 0.80
"""Lower teeth are this much narrower and (x 1.1) shorter than the upper ones."""


def _tooth_layout(hp: HeadParams, upper: bool) -> list[tuple[int, float, float, float, float]]:
    """``(kind, x_centre, half_width, crown_height, incisal_y)`` per tooth of one row."""
    scale = 1.0 if upper else LOWER_SCALE
    y_edge = hp.mouth_y + (-0.0010 if upper else 0.0004)
    # Teeth follow each other along the arch: x of the tooth's middle from arc length.
    xg = np.linspace(0.0, 0.04, 4001)
    arc = np.r_[0.0, np.cumsum(np.hypot(np.diff(xg), np.diff(hp.teeth_arch_k * xg * xg)))]
    out, s0 = [], 0.0
    for i, w in enumerate(TOOTH_WIDTHS):
        w = w * scale
        h = TOOTH_HEIGHTS[i] * (1.0 if upper else 0.88)
        y = y_edge + (0.0 if i < 3 else (0.0008 if upper else -0.0008) * (i - 2))
        xc = float(np.interp(s0 + 0.5 * w, arc, xg))
        for side in (1, -1):
            out.append((i, side * xc, 0.5 * w, h, y))
        s0 += w
    return out


def _tooth(
    p: Array, hp: HeadParams, upper: bool, kind: int, xc: float, hw: float, h: float, y0: float
) -> Array:
    """One crown plus root: tapered to the neck, curved labial face, shaped incisal edge."""
    zf = float(teeth_front_z(hp, np.float32(xc), upper))
    ang = np.arctan(2 * hp.teeth_arch_k * xc)
    t0, t1 = TOOTH_THICKNESS[kind]
    if not upper:
        t0, t1 = t0 * LOWER_SCALE, t1 * LOWER_SCALE
    # Local frame: x along the arch, y from the incisal edge toward the root, z labial.
    ca, sa = np.cos(ang), np.sin(ang)
    q = p - np.array([xc, y0, zf - t1], F32)
    lx = q[:, 0] * ca - q[:, 2] * sa
    lz = q[:, 0] * sa + q[:, 2] * ca
    ly = q[:, 1] if upper else -q[:, 1]
    t = np.clip(ly / h, 0.0, 1.0)
    # Incisal outline: incisors nearly straight with rounded corners, the canine a cusp,
    # premolars and molars two low cusps.
    u = np.clip(np.abs(lx) / hw, 0.0, 1.0)
    if kind < 2:
        edge = 0.0009 * u**4
    elif kind == 2:
        edge = 0.0024 * u**1.4
    else:
        edge = 0.0008 * np.cos(np.pi * u) ** 2 + 0.0012 * u**4
    half_x = hw * (0.985 - 0.16 * t**2) - 0.0001
    half_z = t0 + (t1 - t0) * np.sqrt(t)
    # The labial face stays on the arch (the lingual side tapers) and curves back sideways.
    zc = (t1 - half_z) - 14.0 * lx * lx
    ox = np.abs(lx) - half_x
    oz = np.abs(lz - zc) - half_z
    oy = np.maximum(edge - ly, ly - (h + 0.006))
    r = 0.0006
    o = np.stack([ox + r, oy + r, oz + r], axis=1)
    return (length(np.maximum(o, 0.0)) + np.minimum(o.max(axis=1), 0.0) - r).astype(F32)


def teeth_only_sdf(p: Array, hp: HeadParams, upper: bool) -> Array:
    """The crowns (and roots) of one row, without gums."""
    d = np.full(len(p), np.inf, dtype=F32)
    for kind, xc, hw, h, y0 in _tooth_layout(hp, upper):
        d = np.minimum(d, _tooth(p, hp, upper, kind, xc, hw, h, y0))
    return d


def gum_line(x: Array, hp: HeadParams, upper: bool) -> Array:
    """Height of the gum margin above (upper) or below (lower) the row's incisal edge at
    lateral offset ``x``: a tooth's crown height at its middle, less at its sides (the
    papillae between two teeth)."""
    ax = np.abs(x)
    layout = [t for t in _tooth_layout(hp, upper) if t[1] > 0]
    sign = 1.0 if upper else -1.0
    y_edge = layout[0][4]
    line = np.full(len(x), np.inf, np.float32)
    k = hp.teeth_arch_k
    for _, xc, hw, h, y0 in layout:
        # Distance along the arch from the tooth's middle, roughly: x over the slope.
        along = (ax - xc) * np.hypot(1.0, 2 * k * 0.5 * (ax + xc))
        u = np.clip(along / hw, -1.2, 1.2)
        reach = sign * (y0 - y_edge) + h * (1.0 - 0.22 * u * u)
        line = np.minimum(line, np.where(np.abs(along) <= 1.2 * hw, reach, np.inf))
    return np.where(np.isfinite(line), line, layout[-1][3])


def gum_sdf(p: Array, hp: HeadParams, upper: bool) -> Array:
    """Gingiva: a band along the dental arch over the teeth's necks, scalloped between
    them (the papillae reach down past the neck between two teeth)."""
    x = p[:, 0]
    ax = np.abs(x)
    layout = [t for t in _tooth_layout(hp, upper) if t[1] > 0]
    sign = 1.0 if upper else -1.0
    y_edge = layout[0][4]
    line = gum_line(x, hp, upper)
    k = hp.teeth_arch_k
    ly = sign * (p[:, 1] - y_edge)
    zf = teeth_front_z(hp, np.clip(x, -0.04, 0.04), upper)
    # Depth across the arch, along its normal in the horizontal plane.
    normal = (p[:, 2] - zf) / np.hypot(1.0, 2 * k * np.clip(ax, 0.0, 0.04))
    back = 0.0110 if upper else 0.0095
    depth = np.maximum(normal - 0.0010, -back - normal)
    oy = np.maximum(line - 0.0003 - ly, ly - (line + 0.0075))
    last = layout[-1]
    width = ax - (last[1] + last[2] / np.hypot(1.0, 2 * k * last[1]) + 0.001)
    return np.maximum(np.maximum(depth, oy), width).astype(F32)


def teeth_sdf(p: Array, hp: HeadParams, upper: bool) -> Array:
    """Teeth of one row joined with their gums (one mesh; textures tell them apart)."""
    return smin(teeth_only_sdf(p, hp, upper), gum_sdf(p, hp, upper), 0.0008)

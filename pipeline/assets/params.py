"""Dimensions of the procedural head and the knobs of the asset build.

All lengths are metres in head space (see :mod:`pipeline.conventions`). The numbers are
adult averages rounded to what reads well in a render, not anthropometric ground truth.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

FORMAT_VERSION = 1


@dataclass(frozen=True)
class HeadParams:
    """Facial proportions the sculpt, the zone painter and the landmarks all share."""

    eye_x: float = 0.0320
    """Half the interpupillary distance."""
    eye_y: float = 0.0
    eye_z: float = 0.0630
    eye_radius: float = 0.0120
    cornea_radius: float = 0.0078
    cornea_offset: float = 0.0064
    """Distance from eyeball centre to cornea sphere centre along +Z."""
    iris_radius: float = 0.00575
    pupil_radius: float = 0.0018
    socket_gap: float = 0.0009
    """Clearance between eyeball/cornea and the skin of the socket and lids."""
    lid_thickness: float = 0.0021
    fissure_medial: float = 0.0130
    """Palpebral fissure half-extents in the eye's frontal plane (medial / lateral)."""
    fissure_lateral: float = 0.0125
    fissure_up: float = 0.0035
    """Upper margin's rise above the canthal line: the relaxed lid covers ~2 mm of iris
    (the iris top is 5.75 mm above the eye centre, the margin 3.75 mm), so that AU 5's
    raise uncovers the whole iris and a strip of sclera (FACS: aperture +40 % at E)."""
    fissure_down: float = 0.0052
    """Lower margin's drop below it: the lid meets the iris' lower edge."""
    crease_height: float = 0.0056
    """Upper-lid crease (supratarsal fold) above the lid margin at mid-lid."""
    canthus_medial_y: float = -0.0006
    canthus_lateral_y: float = 0.0011

    mouth_y: float = -0.0620
    """Height of the closed-mouth line (stomion) at the midline."""
    mouth_z: float = 0.1050
    """Depth of the lips' front at the midline."""
    mouth_half_width: float = 0.0245
    arch_k: float = 16.0
    """Dental/lip arch curvature: the lip line recedes by ``arch_k * x**2`` metres."""
    lip_depth: float = 0.0100
    """Front-to-back thickness of the lips at the midline (lip front to incisors)."""
    teeth_arch_k: float = 26.0
    slit_half: float = 0.00062
    """Half-thickness of the carved gap between the lips (must exceed a grid step)."""

    nose_tip: tuple[float, float, float] = (0.0, -0.0300, 0.1170)
    nasion: tuple[float, float, float] = (0.0, 0.0045, 0.0870)
    subnasale_y: float = -0.0405

    chin: tuple[float, float, float] = (0.0, -0.1125, 0.0720)
    crown_y: float = 0.1175
    jaw_hinge: tuple[float, float, float] = (0.0, -0.0235, 0.0060)
    """Point on the jaw's rotation axis (between the two condyles) and its direction is +X."""
    ear_x: float = 0.0715
    ear_y: float = -0.0075
    ear_z: float = -0.0080

    def eye_centre(self, side: int) -> tuple[float, float, float]:
        """Eyeball centre for ``side`` = +1 (subject's left, x > 0) or -1 (right)."""
        return (side * self.eye_x, self.eye_y, self.eye_z)


@dataclass(frozen=True)
class BuildParams:
    """Resolution and size knobs of :func:`pipeline.assets.build.build_asset`."""

    grid_step: float = 0.0008
    """Marching-cubes grid step of the high-res sculpt (0.35 % of head height)."""
    target_vertices: int = 40000
    detail_vertices: int = 9000
    """Share of ``target_vertices`` spent near eyes, mouth and nose (~2x the density)."""
    texture_size: int = 1024
    normal_size: int = 1024
    roughness_size: int = 512
    eye_texture_size: int = 512
    teeth_texture_size: int = 512
    mouth_texture_size: int = 256
    part_grid_step: float = 0.0004
    seed: int = 20090601
    head: HeadParams = field(default_factory=HeadParams)

    def as_dict(self) -> dict:
        return asdict(self)

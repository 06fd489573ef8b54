"""``head.identity``: a person's parameters, their ranges and defaults (the base head),
and the config's choice of person (a seed plus explicit fields). Sampling a person
from a seed and applying it to the head is ``pipeline.face.identity``'s."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field


def _param(default: float, lo: float, hi: float, doc: str) -> float:
    return field(default=default, metadata={"range": (lo, hi), "doc": doc})


@dataclass(frozen=True)
class IdentityParams:
    """One person: shape amounts (0 = base head) and pigment concentrations (the
    defaults reproduce the asset's own colours). Units: ``pipeline.face.identity``."""

    face_width: float = _param(0.0, -1.0, 1.0, "wider (+) or narrower (-) face")
    face_length: float = _param(0.0, -1.0, 1.0, "longer (+) or shorter (-) lower face")
    jaw_width: float = _param(0.0, -1.0, 1.0, "wider (+) or narrower (-) gonial angles")
    chin: float = _param(0.0, -1.0, 1.0, "longer, more forward (+) or receding (-) chin")
    nose_length: float = _param(0.0, -1.0, 1.0, "longer, more projecting (+) nose")
    nose_width: float = _param(0.0, -1.0, 1.0, "wider (+) or narrower (-) alae")
    brow_ridge: float = _param(0.0, -1.0, 1.0, "stronger (+) or flatter (-) brow ridge")
    lip_fullness: float = _param(0.0, -1.0, 1.0, "fuller (+) or thinner (-) lips")
    eye_spacing: float = _param(0.0, -1.0, 1.0, "wider-set (+) or closer (-) eyes")
    cheek_fat: float = _param(0.0, -1.0, 1.0, "fuller (+) or hollower (-) cheeks")
    age: float = _param(0.0, 0.0, 1.0, "age-related sag, 0 none to 1 strong")
    melanin: float = _param(0.046, 0.005, 0.5, "epidermal melanin volume fraction")
    haemoglobin: float = _param(0.020, 0.002, 0.1, "dermal blood volume fraction")
    iris_eumelanin: float = _param(0.55, 0.0, 4.0, "iris eumelanin: 0 blue, 0.5 and up brown")
    iris_pheomelanin: float = _param(0.19, 0.0, 1.0, "iris pheomelanin: green, hazel, amber")
    hair_eumelanin: float = _param(5.4, 0.0, 10.0, "hair eumelanin: 0.25 blond, 8 black")
    hair_pheomelanin: float = _param(0.22, 0.0, 4.0, "hair pheomelanin: red, auburn")
    hair_grey: float = _param(0.0, 0.0, 1.0, "share of unpigmented (white) hairs")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            lo, hi = f.metadata["range"]
            value = getattr(self, f.name)
            if not lo <= value <= hi:
                raise ValueError(f"identity.{f.name}: {value} is out of range [{lo}, {hi}]")

    @property
    def is_base(self) -> bool:
        """Whether this is the asset's own head (no shape offset, base colours)."""
        return self == BASE


BASE = IdentityParams()
"""The asset's own head: ``identity.apply(rig, BASE)`` returns the rig unchanged."""

SHAPE_FIELDS = (
    "face_width",
    "face_length",
    "jaw_width",
    "chin",
    "nose_length",
    "nose_width",
    "brow_ridge",
    "lip_fullness",
    "eye_spacing",
    "cheek_fat",
    "age",
)


def ranges() -> dict[str, tuple[float, float, str]]:
    """``field -> (lo, hi, doc)`` of every ``IdentityParams`` field."""
    fields = dataclasses.fields(IdentityParams)
    return {f.name: (*f.metadata["range"], f.metadata["doc"]) for f in fields}


@dataclass(frozen=True)
class Identity:
    """The person a job renders: sampled from ``seed`` (None: the base head), then the
    ``fields`` written explicitly replace the sampled values
    (``pipeline.face.identity.resolve`` makes the ``IdentityParams``)."""

    seed: int | None = None
    fields: tuple[tuple[str, float], ...] = ()

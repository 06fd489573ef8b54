"""``head.identity``: a person's parameters, their ranges and defaults (the base head),
and the config's choice of person (a seed plus explicit fields). Sampling a person
from a seed and applying it to the head is ``pipeline.face.identity``'s; the MakeHuman
macros and targets are blended by ``pipeline.face.people``."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field


def _param(default: float, lo: float, hi: float, doc: str) -> float:
    return field(default=default, metadata={"range": (lo, hi), "doc": doc})


ANCESTRIES = ("african", "asian", "caucasian")
"""MakeHuman's ancestry macros; a person's weights of them sum to 1."""


def is_macro_target(name: str) -> bool:
    """Whether a ``people.npz`` target is a macro (``universal-...``, ``{ancestry}-...``),
    which sex, age, ancestry, muscle and weight set, rather than a local target."""
    return name.startswith(("universal-", *(f"{r}-" for r in ANCESTRIES)))


@dataclass(frozen=True)
class IdentityParams:
    """One person: MakeHuman macros (sex, age, ancestry, muscle, weight) and local
    targets, today's fine shape amounts on top (0 = base head), and pigment
    concentrations (the defaults reproduce the asset's own head and colours). Units:
    ``pipeline.face.identity`` and ``pipeline.face.people``."""

    sex: float = _param(1.0, 0.0, 1.0, "0 female to 1 male (MakeHuman's gender macro)")
    age: float = _param(25.0, 18.0, 90.0, "years (MakeHuman's age knots 25 and 90; 11 below)")
    african: float = _param(0.0, 0.0, 1.0, "ancestry weight (the three sum to 1)")
    asian: float = _param(0.0, 0.0, 1.0, "ancestry weight (the three sum to 1)")
    caucasian: float = _param(1.0, 0.0, 1.0, "ancestry weight (the three sum to 1)")
    muscle: float = _param(0.5, 0.0, 1.0, "0 slight, 0.5 average, 1 muscular")
    weight: float = _param(0.5, 0.0, 1.0, "0 thin, 0.5 average, 1 heavy")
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
    sag: float = _param(0.0, 0.0, 1.0, "age-related sag, 0 none to 1 strong")
    brow_density: float = _param(1.0, 0.2, 1.5, "brows: below 1 thinner (plucked), above 1 fuller")
    beard_shadow: float = _param(0.0, 0.0, 1.0, "stubble shadow on upper lip, cheeks, jaw, chin")
    lip_tint: float = _param(0.0, 0.0, 1.0, "redder lips (0: the base head's)")
    melanin: float = _param(0.046, 0.005, 0.5, "epidermal melanin volume fraction")
    haemoglobin: float = _param(0.020, 0.002, 0.1, "dermal blood volume fraction")
    iris_eumelanin: float = _param(0.55, 0.0, 4.0, "iris eumelanin: 0 blue, 0.5 and up brown")
    iris_pheomelanin: float = _param(0.19, 0.0, 1.0, "iris pheomelanin: green, hazel, amber")
    hair_eumelanin: float = _param(5.4, 0.0, 10.0, "hair eumelanin: 0.25 blond, 8 black")
    hair_pheomelanin: float = _param(0.22, 0.0, 4.0, "hair pheomelanin: red, auburn")
    hair_grey: float = _param(0.0, 0.0, 1.0, "share of unpigmented (white) hairs")
    targets: tuple[tuple[str, float], ...] = ()
    """MakeHuman local targets by name (``nose-scale-horiz-incr``), each weight in [0, 1],
    sorted by name; the names are the asset's ``people.npz`` ``targets``."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if "range" not in f.metadata:
                continue
            lo, hi = f.metadata["range"]
            value = getattr(self, f.name)
            if not lo <= value <= hi:
                raise ValueError(f"identity.{f.name}: {value} is out of range [{lo}, {hi}]")
        total = sum(getattr(self, name) for name in ANCESTRIES)
        if abs(total - 1.0) > 1e-6:
            raise ValueError(f"identity.ancestry: the weights sum to {total:g}, not 1")
        for name, value in self.targets:
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"identity.targets.{name}: {value} is out of range [0, 1]")
        if list(self.targets) != sorted(dict(self.targets).items()):
            raise ValueError("identity.targets: expected unique names in sorted order")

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
    "sag",
)


MACRO_FIELDS = ("sex", "age", *ANCESTRIES, "muscle", "weight")
"""The fields ``pipeline.face.people`` blends MakeHuman's macro targets by."""


def ranges() -> dict[str, tuple[float, float, str]]:
    """``field -> (lo, hi, doc)`` of every numeric ``IdentityParams`` field."""
    fields = dataclasses.fields(IdentityParams)
    return {f.name: (*f.metadata["range"], f.metadata["doc"]) for f in fields if f.metadata}


@dataclass(frozen=True)
class PeopleDistribution:
    """How ``pipeline.face.identity.from_seed`` draws a person (``dataset.people``)."""

    female: float = 0.5
    """Share of women."""
    age: tuple[float, float] = (18.0, 80.0)
    """Years, drawn uniformly (unless ``age_bins``)."""
    age_bins: tuple[tuple[float, float, float], ...] = ()
    """``(lo, hi, weight)`` histogram of ages in years: a bin by weight, then uniform in it."""
    ancestry: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Odds (``ANCESTRIES`` order) that each ancestry is the person's dominant one."""
    hair_female: tuple[tuple[str, float], ...] = ()
    """``(style, weight)`` a woman's scalp style is drawn by (``none`` among them: bald);
    empty: every woman bald."""
    hair_male: tuple[tuple[str, float], ...] = ()
    """The same for men."""
    beard: tuple[tuple[str, float], ...] = ()
    """``(style, weight)`` a man's facial hair is drawn by; women have none."""
    brows: str = "painted"
    """Everyone's brows (``BROW_STYLES``)."""


PEOPLE = PeopleDistribution()
"""The default: women and men at even odds, 18-80 years, three ancestries evenly."""


@dataclass(frozen=True)
class Identity:
    """The person a job renders: sampled from ``seed`` (None: the base head), then the
    ``fields`` written explicitly replace the sampled values and ``targets`` the sampled
    targets of those names (``pipeline.face.identity.resolve`` makes the
    ``IdentityParams``)."""

    seed: int | None = None
    fields: tuple[tuple[str, float], ...] = ()
    targets: tuple[tuple[str, float], ...] = ()


SCALP_STYLES = (
    "buzz",
    "crew_cut",
    "side_part",
    "quiff",
    "curly_short",
    "bob",
    "shoulder_straight",
    "long_straight",
    "long_wavy",
    "curly_long",
    "afro",
    "ponytail",
)
"""Strand scalp styles (``pipeline.face.hair.STYLES``); ``none`` is bald."""
BEARD_STYLES = ("stubble", "moustache", "goatee", "full_beard")
"""Strand facial hair (``pipeline.face.hair.BEARDS``); ``none`` is clean-shaven."""
BROW_STYLES = ("painted", "strands")
"""``painted``: the brows of the skin's albedo only; ``strands``: hairs over them."""


@dataclass(frozen=True)
class Grooming:
    """The person's hair (``head.hair``, ``head.brows``, ``head.beard``): strand styles
    grown by ``pipeline.face.hair``, deterministic by ``seed``. ``length`` and ``density``
    scale a style's lengths and strand counts; the colour is the identity's hair
    melanin."""

    hair: str = "none"
    seed: int = 0
    length: float = 1.0
    density: float = 1.0
    brows: str = "painted"
    brow_density: float = 1.0
    """Times the identity's ``brow_density``."""
    beard: str = "none"
    beard_length: float = 1.0
    beard_density: float = 1.0

    @property
    def is_bare(self) -> bool:
        """Whether no strand is grown (bald, painted brows, clean-shaven)."""
        return self.hair == "none" and self.brows == "painted" and self.beard == "none"

    def label(self) -> dict[str, object]:
        """The groom as a label names it."""
        return {"hair": self.hair, "brows": self.brows, "beard": self.beard, "seed": self.seed}

"""What a data set draws: one ``Sample`` per index, from the seed alone.

A sample is drawn from its own generators, seeded by ``(dataset.seed, index, 0)`` and
``(..., 1)`` for its AUs, with a fixed order of draws, so sample i is the same in any
subset, order or process: shards and workers split the indices freely (``plan``,
``samples_at``). For each sample, in order: the split (when splitting by sample),
identity, emotion (by weight), intensity, head yaw/pitch/roll, gaze yaw/pitch, camera
distance/yaw/pitch, lighting preset, its rotation about the vertical axis and the
render mode; and from the AU stream, per preset AU a scale in
[1 - au_jitter, 1 + au_jitter] and whether it drops out. Expression AUs come from the
mapping's emotion presets (``facs.PRESETS``), or from ``dataset.presets`` where it gives
an emotion another mapping or adds AUs, so AUs co-occur as the emotion's do; head pose
and gaze become AUs 51-56 and 61-64 at the angles ``pipeline.deform.headpose`` gives a full
contraction.

Each identity seed is a person (``person``): ``pipeline.face.identity.from_seed`` draws
them from ``dataset.people`` (share of women, ages, ancestry odds), with the head
asset's own local targets; the labels carry every parameter of the person.

With two or more identities the split is by identity (validation faces are never seen
in training): ``round(identities * val_fraction)`` of them, at least one when
``val_fraction > 0``, picked from the seed. With fewer, each sample is drawn into the
validation split with probability ``val_fraction``.

Example::

    dataset:
      samples: 200
      seed: 1
      identities: 40
      people: {female: 0.5, age: {bins: [[18, 30, 1], [30, 60, 2]]}, ancestry: {asian: 1}}
      emotions: {neutral: 1, happiness: 2, surprise: 1}
      head: {yaw: [-20, 20]}
      lighting: {presets: [three-point, studio], rotation: [-45, 45]}
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline.config import (
    DATASET_GAZE_LIMITS,
    DATASET_HEAD_LIMITS,
    DATASET_NEUTRAL,
    CameraConfig,
    DatasetConfig,
    JobConfig,
)
from pipeline.config.person import Grooming, IdentityParams, PeopleDistribution
from pipeline.face import identity as identities
from pipeline.face import people
from pipeline.motion import facs

HEAD_AUS = {"yaw": ("AU51", "AU52"), "pitch": ("AU53", "AU54"), "roll": ("AU55", "AU56")}
"""Head angle -> (AU for a positive angle, AU for a negative one); see ``headpose``."""
GAZE_AUS = {"yaw": ("AU61", "AU62"), "pitch": ("AU63", "AU64")}


@dataclass(frozen=True)
class Sample:
    """One sampled face: everything that decides its image and label.

    Angles are degrees; ``aus`` are the expression's AUs (canonical keys, in [0, 1]);
    head pose and gaze add their own AUs in ``all_aus``. ``identity`` is the identity
    seed (``pipeline.face.identity.from_seed``), None for the base head.
    """

    index: int
    split: str
    identity: int | None
    emotion: str
    intensity: float
    aus: tuple[tuple[str, float], ...]
    head: tuple[float, float, float]
    """yaw (toward the subject's left), pitch (up), roll (crown toward the left)."""
    gaze: tuple[float, float]
    """yaw (toward the subject's left), pitch (up)."""
    camera: tuple[float, float, float]
    """distance (m), yaw, pitch."""
    lighting: str
    light_rotation: float
    mode: str

    def all_aus(self) -> dict[str, float]:
        """Expression AUs plus the head-pose and gaze AUs, by canonical key."""
        out = dict(self.aus)
        for angles, limits, aus in (
            (self.head, DATASET_HEAD_LIMITS, HEAD_AUS),
            (self.gaze, DATASET_GAZE_LIMITS, GAZE_AUS),
        ):
            for angle, (name, limit) in zip(angles, limits.items(), strict=True):
                if angle != 0:
                    out[aus[name][0 if angle > 0 else 1]] = min(abs(angle) / limit, 1.0)
        return out

    def camera_config(self, base: CameraConfig) -> CameraConfig:
        """``base`` (fov, target) at this sample's distance, yaw and pitch, held still."""
        distance, yaw, pitch = self.camera
        return dataclasses.replace(
            base, distance=distance, yaw=yaw, pitch=pitch, turntable=0.0, fit_face=None
        )

    def to_json(self) -> dict[str, Any]:
        """The sampled parameters as label fields."""
        return {
            "sample": self.index + 1,
            "split": self.split,
            "identity": self.identity,
            "emotion": self.emotion,
            "intensity": round(self.intensity, 6),
            "head_pose": dict(zip(("yaw", "pitch", "roll"), map(_r, self.head), strict=True)),
            "gaze": dict(zip(("yaw", "pitch"), map(_r, self.gaze), strict=True)),
            "camera_sampled": dict(
                zip(("distance", "yaw", "pitch"), map(_r, self.camera), strict=True)
            ),
            "lighting": {"preset": self.lighting, "rotation": _r(self.light_rotation)},
            "mode": self.mode,
        }


def _r(value: float) -> float:
    return round(float(value), 6)


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    lo, hi = bounds
    return float(lo + (hi - lo) * rng.random())  # exactly lo when lo == hi


def val_identities(ds: DatasetConfig) -> frozenset[int]:
    """Identity seeds in the validation split (empty when splitting by sample)."""
    if ds.identities < 2 or ds.val_fraction <= 0:
        return frozenset()
    n_val = min(max(int(round(ds.identities * ds.val_fraction)), 1), ds.identities - 1)
    order = np.random.default_rng([ds.seed, 2**32 - 1]).permutation(ds.identities)
    return frozenset(int(i) for i in order[:n_val])


def draw(ds: DatasetConfig, index: int, val: frozenset[int] = frozenset()) -> Sample:
    """Sample ``index`` of the data set (see the module docstring for the draw order);
    ``val`` is ``val_identities(ds)``, passed in so that it is computed once."""
    rng = np.random.default_rng([ds.seed, index, 0])
    # The AU draws have their own stream: a preset with more or fewer AUs (another
    # mapping, a retuned table) changes those, not the pose, camera or lighting.
    au_rng = np.random.default_rng([ds.seed, index, 1])
    by_sample_val = rng.random() < ds.val_fraction
    identity = int(rng.integers(ds.identities)) if ds.identities > 0 else None
    if ds.identities >= 2:
        split = "val" if identity in val else "train"
    else:
        split = "val" if by_sample_val else "train"
    names = [name for name, _ in ds.emotions]
    weights = np.array([w for _, w in ds.emotions], np.float64)
    emotion = names[int(rng.choice(len(names), p=weights / weights.sum()))]
    intensity = _uniform(rng, ds.intensity)
    aus: dict[str, float] = {}
    if emotion != DATASET_NEUTRAL:
        _, table = ds.emotion_preset(emotion)
        preset = {key: value * intensity for key, value in table.items()}
        for key, value in preset.items():
            scale = 1.0 + ds.au_jitter * (2.0 * au_rng.random() - 1.0)
            dropped = au_rng.random() < ds.au_dropout
            if not dropped:
                aus[key] = float(np.clip(value * scale, 0.0, 1.0))
        if not aus and preset:  # never an emotion label on a neutral face
            key, value = max(preset.items(), key=lambda kv: kv[1])
            aus[key] = float(np.clip(value, 0.0, 1.0))
    else:
        intensity = 0.0
    head = (_uniform(rng, ds.head_yaw), _uniform(rng, ds.head_pitch), _uniform(rng, ds.head_roll))
    gaze = (_uniform(rng, ds.gaze_yaw), _uniform(rng, ds.gaze_pitch))
    cam = (
        _uniform(rng, ds.camera_distance),
        _uniform(rng, ds.camera_yaw),
        _uniform(rng, ds.camera_pitch),
    )
    lighting = ds.lighting[int(rng.integers(len(ds.lighting)))]
    rotation = _uniform(rng, ds.light_rotation)
    mode = ds.modes[int(rng.integers(len(ds.modes)))]
    return Sample(
        index=index,
        split=split,
        identity=identity,
        emotion=emotion,
        intensity=intensity,
        aus=tuple(sorted(aus.items(), key=lambda kv: au_order(kv[0]))),
        head=head,
        gaze=gaze,
        camera=cam,
        lighting=lighting,
        light_rotation=rotation,
        mode=mode,
    )


def au_order(key: str) -> tuple[int, str]:
    parsed = facs.parse_au(key)
    return parsed.number, parsed.side or ""


def plan(config: JobConfig) -> list[Sample]:
    """Every sample of the job's data set, index order (``len == dataset.samples``)."""
    ds = dataset_config(config)
    val = val_identities(ds)
    return [draw(ds, i, val) for i in range(ds.samples)]


def samples_at(config: JobConfig, indices: Iterable[int]) -> list[Sample]:
    """The samples at ``indices`` (0-based), without drawing the others."""
    ds = dataset_config(config)
    val = val_identities(ds)
    return [draw(ds, i, val) for i in indices]


def dataset_config(config: JobConfig) -> DatasetConfig:
    if config.dataset is None:
        raise ValueError(f"{config.source}: the job has no dataset: section")
    return config.dataset


def person(config: JobConfig, seed: int | None) -> IdentityParams | None:
    """The person of identity seed ``seed`` in the job's data set (None: the base head):
    drawn from ``dataset.people`` with the asset's local targets, as ``rig.build`` gives
    ``head.identity`` (none where the asset has no ``people.npz``)."""
    if seed is None:
        return None
    names = people.target_names(str(config.asset)) or frozenset()
    return _person(int(seed), names, dataset_config(config).people)


@functools.lru_cache(maxsize=1024)
def _person(seed: int, names: frozenset[str], population: PeopleDistribution) -> IdentityParams:
    return identities.from_seed(seed, names, population)


def grooming(config: JobConfig, seed: int | None, params: IdentityParams | None) -> Grooming:
    """The hair of identity seed ``seed``'s person: a scalp style drawn by their sex's odds
    (``dataset.people.hair``), a man's facial hair (``dataset.people.beard``), everyone's
    ``brows``; the groom's seed is the identity's. Bald and painted for the base head."""
    if seed is None or params is None:
        return Grooming()
    return draw_grooming(dataset_config(config).people, int(seed), params)


def draw_grooming(population: PeopleDistribution, seed: int, params: IdentityParams) -> Grooming:
    """``grooming``'s draw for the person ``params`` of identity seed ``seed``."""
    rng = np.random.default_rng([int(seed), GROOM_STREAM])
    male = params.sex >= 0.5
    hair = _draw(rng, population.hair_male if male else population.hair_female)
    beard = _draw(rng, population.beard) if male else "none"
    return Grooming(hair=hair, seed=int(seed), brows=population.brows, beard=beard)


GROOM_STREAM = 7919
"""Second word of a groom's random stream: apart from the person's own draws."""


def _draw(rng: np.random.Generator, odds: tuple[tuple[str, float], ...]) -> str:
    """A name by its odds; ``none`` without any."""
    if not odds:
        return "none"
    weights = np.array([w for _, w in odds], np.float64)
    return odds[int(rng.choice(len(odds), p=weights / weights.sum()))][0]

"""MakeHuman's identity space on the head: macro weights, offsets, appearance, and a rig
that stays valid for every sampled person."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import REPO

from pipeline import config
from pipeline.config.person import ANCESTRIES, PeopleDistribution
from pipeline.face import appearance, identity, people

PEOPLE_SEEDS = (11, 12, 13, 14, 15, 16)
"""Persons whose rigs are checked at rest and at the emotion apexes."""
APEX_FLIPS = 4


def person(**fields) -> identity.IdentityParams:
    return dataclasses.replace(identity.BASE, **fields)


@pytest.mark.parametrize(
    "params",
    [person(), person(sex=0.3, age=19.0), person(age=61.0, muscle=0.1, weight=0.9),
     person(african=0.5, asian=0.25, caucasian=0.25, sex=0.0, age=90.0)],
)  # fmt: skip
def test_macro_weights_are_makehumans_products(params):
    """The race-gender-age weights sum to 1 and so do the universal ones: each factor
    (gender, the age knots, ancestry, muscle, weight) is a partition of unity."""
    weights = people.macro_weights(params)
    race = sum(w for name, w in weights.items() if name.startswith(ANCESTRIES))
    universal = sum(w for name, w in weights.items() if name.startswith("universal-"))
    assert race == pytest.approx(1.0) and universal == pytest.approx(1.0)
    female = sum(w for name, w in weights.items() if "-female-" in name)
    assert female == pytest.approx(2.0 * (1.0 - params.sex))


def test_age_knots_are_linear_in_years():
    young = people.macro_weights(person(age=25.0))
    assert young["caucasian-male-young"] == 1.0
    half = people.macro_weights(person(age=57.5))
    assert half["caucasian-male-young"] == pytest.approx(0.5)
    assert half["caucasian-male-old"] == pytest.approx(0.5)
    teen = people.macro_weights(person(age=18.0))
    assert teen["caucasian-male-child"] == pytest.approx(0.5)


def test_reference_person_moves_nothing(head):
    data = people.load(str(head.asset))
    assert data is not None and len(data.corner) == head.n_vertices
    assert not people.uses_targets(identity.BASE)
    zero = people.skin_offsets(data, head.skin.positions, head.skin.faces, identity.BASE)
    assert np.abs(zero).max() == 0.0


def test_sex_age_and_ancestry_change_the_face(head):
    """A woman's face is narrower at the jaw than the base man's, an 80-year-old's nose
    and chin lower; an ancestry changes the nose; the offsets are centimetres at most."""

    def ibug(rig_, i):
        return rig_.skin.positions[rig_.landmarks["ibug68"][i]].astype(np.float64)

    woman = identity.apply(head, person(sex=0.0))
    jaw = abs(ibug(woman, 4)[0] - ibug(woman, 12)[0]) - abs(ibug(head, 4)[0] - ibug(head, 12)[0])
    assert jaw < -0.002
    for params in (person(sex=0.0), person(age=80.0), person(african=1.0, caucasian=0.0)):
        moved = identity.apply(head, params).skin.positions - head.skin.positions
        assert 0.003 < np.abs(moved).max() < 0.05, params
    african = identity.apply(head, person(african=1.0, caucasian=0.0))
    alae = abs(ibug(african, 31)[0] - ibug(african, 35)[0]) - abs(
        ibug(head, 31)[0] - ibug(head, 35)[0]
    )
    assert alae > 0.001  # MakeHuman's african macro widens the alae


def test_local_targets_by_name(head):
    names = people.target_names(str(head.asset))
    assert "nose-scale-horiz-incr" in names and not any(n.startswith("universal") for n in names)
    wide = identity.apply(head, person(targets=(("nose-scale-horiz-incr", 1.0),)))
    i, j = head.landmarks["ibug68"][31], head.landmarks["ibug68"][35]
    width = wide.skin.positions[j, 0] - wide.skin.positions[i, 0]
    assert width - (head.skin.positions[j, 0] - head.skin.positions[i, 0]) > 0.001


def test_sampled_people_keep_a_valid_rig(head):
    """For sampled persons: no triangle flips (``people.folded``) at rest, and at the
    happiness, surprise and disgust apexes at most ``APEX_FLIPS`` (of 79,824; the base head
    has none: a known gap, in the alar crease and by the ear); lids stay on the
    eyeballs; landmarks, zones and bases are kept; the teeth stay behind the lips."""
    from pipeline.jobs import runner

    faces = head.skin.faces.astype(np.int64)
    jobs = {
        name: config.load(REPO / "configs" / f"{name}.yaml")
        for name in ("happiness", "surprise", "disgust")
    }
    for seed in PEOPLE_SEEDS:
        params = identity.from_seed(seed)
        built = identity.apply(head, params)
        assert built.landmarks == head.landmarks and built.zone_masks is head.zone_masks
        assert not people.folded(head.skin.positions, built.skin.positions, faces).any(), seed
        for name, cfg in jobs.items():
            expr = runner.job_expression(cfg, built)
            posed = runner.pose_frames(built, expr.factors[[expr.apex_frame]])
            flips = people.folded(head.skin.positions, posed.skin[0], faces).sum()
            assert flips <= APEX_FLIPS, (seed, name, flips)
        for side in (0, 1):
            d_new = np.linalg.norm(built.skin.positions - built.eyelids.centres[side], axis=1)
            d_old = np.linalg.norm(head.skin.positions - head.eyelids.centres[side], axis=1)
            near = d_old < 0.015
            assert np.abs(d_new[near] - d_old[near]).max() < 1e-4, (seed, side)
        teeth = {p.name: p for p in built.parts}["teeth_upper"].positions
        lip = built.skin.positions[built.landmarks["named"]["lip_upper_centre"]]
        assert teeth[:, 2].max() < lip[2], seed


def test_population_is_honoured():
    women = [identity.from_seed(s, (), PeopleDistribution(female=1.0)) for s in range(40)]
    assert all(p.sex < 0.5 for p in women)
    old = PeopleDistribution(age_bins=((60.0, 70.0, 1.0), (20.0, 30.0, 0.0)))
    assert all(60.0 <= identity.from_seed(s, (), old).age <= 70.0 for s in range(40))
    african = PeopleDistribution(ancestry=(1.0, 0.0, 0.0))
    assert all(identity.from_seed(s, (), african).african >= 0.6 for s in range(40))
    mixed = [identity.from_seed(s) for s in range(300)]
    sexes = np.array([p.sex < 0.5 for p in mixed])
    assert 0.4 < sexes.mean() < 0.6
    dominant = np.array([np.argmax([getattr(p, a) for a in ANCESTRIES]) for p in mixed])
    assert all((dominant == k).sum() > 70 for k in range(3))
    melanin = {k: np.median([p.melanin for p, d in zip(mixed, dominant, strict=True) if d == k])
               for k in range(3)}  # fmt: skip
    assert melanin[0] > 2 * melanin[1] > 2 * melanin[2] * 0.9  # african > asian > caucasian


def test_appearance_by_sex_and_age(head):
    """A woman's brows lose their lower hair and her lips redden; a man's beard shadow
    darkens his chin; an old person keeps forehead and nasolabial lines at rest."""
    base = identity.linear_image(head.textures["skin_albedo"])
    regions = appearance.masks(head, base.shape[0])
    woman = identity.apply(head, person(brow_density=0.4, lip_tint=1.0)).images["skin_albedo"]
    brow = regions["brow"] > 0.9
    assert woman[brow].mean() > base[brow].mean() + 0.01  # brow hair replaced by skin
    lips = regions["lips"] > 0.9
    assert (woman[lips, 0] / woman[lips, 1]).mean() > (base[lips, 0] / base[lips, 1]).mean()
    man = identity.apply(head, person(beard_shadow=1.0, hair_eumelanin=8.0)).images["skin_albedo"]
    beard = regions["beard"] > 0.9
    assert man[beard].mean() < 0.85 * base[beard].mean()
    from pipeline.assets.wrinkles import LAYERS

    assert identity.apply(head, person(age=24.0, sex=0.5)).wrinkle_floor is None
    floor = identity.apply(head, person(age=75.0)).wrinkle_floor
    assert floor[0, LAYERS.index("forehead_medial")] > 0.5
    assert floor[0, LAYERS.index("nasolabial")] > 0.5 and floor[0, LAYERS.index("chin")] < 0.2


def test_config_people_fields_and_errors(tmp_path):
    from helpers import write_config

    from pipeline.errors import ConfigError

    text = "job: a\nexpression: {keyframes: [{time: 0, pose: neutral}]}\n"
    cfg = config.load(
        write_config(
            tmp_path,
            text + "head: {identity: {sex: 0.2, age: 40, ancestry: {african: 3, asian: 1},"
            " targets: {nose-hump-incr: 0.5}}}\n",
        )
    )
    params = identity.resolve(cfg.identity)
    assert (params.sex, params.age, params.african, params.asian) == (0.2, 40.0, 0.75, 0.25)
    assert params.targets == (("nose-hump-incr", 0.5),)
    bad = text + "head:\n  identity: {age: 5, ancestry: {afrcan: 1}, targets: {nose-hmp-incr: 1}}\n"
    with pytest.raises(ConfigError) as info:
        config.load(write_config(tmp_path, bad))
    message = "\n".join(info.value.problems)
    assert ":4:" in message and "head.identity.age" in message and "out of range" in message
    assert "did you mean 'african'" in message and "did you mean 'nose-hump-incr'" in message

"""Dataset mode: reproducible sampling within every bound, config errors, a small run."""

from __future__ import annotations

import dataclasses
import json
import math
import textwrap

import numpy as np
import pytest
from helpers import HEAD_ASSET, REPO, make_toy_asset

from pipeline import config
from pipeline.config.person import ANCESTRIES
from pipeline.errors import ConfigError
from pipeline.face import people
from pipeline.jobs import dataset, dataset_files, frame, sampling
from pipeline.motion import channels, facs
from pipeline.outputs import labels, writers
from pipeline.render import segmentation

BOUNDED = """
    dataset:
      samples: 300
      seed: 11
      identities: 10
      mapping: emfacs
      emotions: {neutral: 1, happiness: 2, fear: 1, anger: 0}
      intensity: [0.5, 0.8]
      au_jitter: 0.1
      au_dropout: 0.2
      head: {yaw: [-5, 12], pitch: [2, 3], roll: [0, 0]}
      gaze: {yaw: [-1, 1], pitch: [-20, -10]}
      camera: {distance: [0.6, 0.7], yaw: [10, 30], pitch: [-5, 0]}
      lighting: {presets: [studio, environment], rotation: [-30, 10]}
      modes: [clay, textured]
      val_fraction: 0.3
"""


def load(tmp_path, body: str, overrides=None) -> config.JobConfig:
    path = tmp_path / "ds.yaml"
    text = f"extends: {REPO / 'configs' / 'base.yaml'}\njob: ds\n" + textwrap.dedent(body)
    path.write_text(text)
    return config.load(path, {"output": str(tmp_path / "out"), **(overrides or {})})


def test_limits_are_the_head_pose_and_gaze_angles():
    assert config.DATASET_HEAD_LIMITS == pytest.approx(
        {
            k: math.degrees(v)
            for k, v in {
                "yaw": channels.HEAD_TURN,
                "pitch": channels.HEAD_NOD,
                "roll": channels.HEAD_TILT,
            }.items()
        }
    )
    assert config.DATASET_GAZE_LIMITS == pytest.approx(
        {"yaw": math.degrees(channels.GAZE_SIDE), "pitch": math.degrees(channels.GAZE_VERTICAL)}
    )


def test_plan_is_reproducible_and_any_subset_draws_the_same_samples(tmp_path):
    cfg = load(tmp_path, BOUNDED)
    first, again = sampling.plan(cfg), sampling.plan(cfg)
    assert first == again and len(first) == 300
    assert sampling.samples_at(cfg, [7, 250, 3]) == [first[7], first[250], first[3]]
    other = sampling.plan(
        dataclasses.replace(cfg, dataset=dataclasses.replace(cfg.dataset, seed=12))
    )
    assert other != first


def test_samples_respect_every_bound(tmp_path):
    cfg = load(tmp_path, BOUNDED)
    ds = cfg.dataset
    samples = sampling.plan(cfg)

    def inside(value, bounds):
        return bounds[0] <= value <= bounds[1]

    for s in samples:
        assert s.emotion in {"neutral", "happiness", "fear"}  # anger has weight 0
        assert 0 <= s.identity < 10
        assert s.lighting in ("studio", "environment") and s.mode in ("clay", "textured")
        assert inside(s.light_rotation, ds.light_rotation)
        for value, bounds in zip(s.head, (ds.head_yaw, ds.head_pitch, ds.head_roll), strict=True):
            assert inside(value, bounds)
        assert inside(s.gaze[0], ds.gaze_yaw) and inside(s.gaze[1], ds.gaze_pitch)
        for value, bounds in zip(
            s.camera, (ds.camera_distance, ds.camera_yaw, ds.camera_pitch), strict=True
        ):
            assert inside(value, bounds)
        if s.emotion == "neutral":
            assert s.aus == () and s.intensity == 0.0
            continue
        assert inside(s.intensity, ds.intensity)
        preset = facs.emotion_aus(s.emotion, "emfacs", s.intensity)
        for key, value in s.aus:
            expected = preset[facs.parse_au(key)]
            assert 0.0 <= value <= 1.0
            assert expected * 0.9 - 1e-9 <= value <= min(expected * 1.1, 1.0) + 1e-9
        assert s.aus  # an emotion label always has AUs
        for value in s.all_aus().values():
            assert 0.0 <= value <= 1.0
    emotions = {s.emotion for s in samples}
    assert emotions == {"neutral", "happiness", "fear"}
    # Dropout leaves some AUs of a preset out, and the ranges are used, not just their ends.
    assert any(len(s.aus) < len(facs.emotion_aus(s.emotion, "emfacs")) for s in samples if s.aus)
    assert np.ptp([s.head[0] for s in samples]) > 10


def test_presets_give_an_emotion_another_mapping_and_added_aus(tmp_path):
    body = BOUNDED.replace("anger: 0}", "anger: 1, sadness: 1}") + textwrap.indent(
        "presets:\n  anger: {mapping: thesis, aus: {9: 0.4}}\n  sadness: {aus: {41: C}}\n",
        "      ",
    )
    ds = load(tmp_path, body).dataset
    mapping, anger = ds.emotion_preset("anger")
    thesis = {str(k): v for k, v in facs.emotion_aus("anger", "thesis").items()}
    assert mapping == "thesis" and anger == {**thesis, "AU9": 0.4}  # 9 overrides the table's
    mapping, sadness = ds.emotion_preset("sadness")
    emfacs = {str(k): v for k, v in facs.emotion_aus("sadness", "emfacs").items()}
    assert mapping == "emfacs" and sadness == {**emfacs, "AU41": facs.INTENSITY_LETTERS["C"]}
    assert ds.emotion_preset("fear")[0] == "emfacs" and ds.emotion_preset("neutral")[1] == {}
    drawn = [s for s in sampling.plan(load(tmp_path, body)) if s.emotion == "sadness"]
    assert len(drawn) > 20
    for s in drawn:  # the added AU scales, jitters and drops out as the preset's do
        for key, value in s.aus:
            expected = sadness[key] * s.intensity
            assert expected * 0.9 - 1e-9 <= value <= min(expected * 1.1, 1.0) + 1e-9
    assert any(dict(s.aus).get("AU41", 0) > 0 for s in drawn)


def test_split_is_by_identity(tmp_path):
    cfg = load(tmp_path, BOUNDED)
    samples = sampling.plan(cfg)
    val = sampling.val_identities(cfg.dataset)
    assert len(val) == 3
    train_ids = {s.identity for s in samples if s.split == "train"}
    val_ids = {s.identity for s in samples if s.split == "val"}
    assert val_ids == set(val) and not train_ids & val_ids


def test_fixed_ranges_give_fixed_values(tmp_path):
    cfg = load(tmp_path, BOUNDED.replace("yaw: [-5, 12]", "yaw: [4, 4]"))
    assert {s.head[0] for s in sampling.plan(cfg)} == {4.0}


@pytest.mark.parametrize(
    "line, message",
    [
        ("head: {yaw: [-40, 12]}", "dataset.head.yaw[0]: -40 is out of range [-30.0, 30.0]"),
        ("intensity: [0.9, 0.2]", "dataset.intensity: lo 0.9 must not exceed hi 0.2"),
        ("emotions: {joy: 1}", "dataset.emotions.joy: 'joy' is not one of neutral"),
        ("modes: [claay]", "(did you mean 'clay'?)"),
        ("identitys: 3", "dataset.identitys: unknown key 'identitys' (did you mean 'identities'?)"),
        ("emotions: {happiness: 0}", "dataset.emotions: at least one emotion needs a weight"),
        ("presets: {neutral: {}}", "dataset.presets.neutral: 'neutral' is not one of anger"),
        ("presets: {anger: {mapping: facsgen}}", "dataset.presets.anger.mapping: 'facsgen'"),
        ("presets: {anger: {aus: {99: 1}}}", "dataset.presets.anger.aus.99: unknown AU 99"),
        ("presets: {sadness: {aus: {41: 2}}}", "dataset.presets.sadness.aus.41: 2 is out of"),
    ],
)
def test_bad_dataset_sections_are_one_line_errors_with_a_position(tmp_path, line, message):
    with pytest.raises(ConfigError) as error:
        load(tmp_path, f"dataset:\n  samples: 4\n  {line}\n")
    text = str(error.value)
    assert message in text
    assert "ds.yaml:" in text.splitlines()[0] and len(text.splitlines()) == 1


def test_a_dataset_needs_samples_but_no_expression(tmp_path):
    with pytest.raises(ConfigError, match="a data set needs 'samples'"):
        load(tmp_path, "dataset: {seed: 3}\n")
    cfg = load(tmp_path, "dataset: {samples: 5}\n", {"frames": "2-3"})
    assert cfg.n_frames == 5 and cfg.frame_indices == (1, 2)


def test_small_dataset_renders_labels_and_segmentation_and_reruns_identically(tmp_path):
    body = textwrap.dedent(BOUNDED).replace("samples: 300", "samples: 3")
    body = body.replace("identities: 10", "identities: 2\n  people: {female: 0, age: [40, 50]}")
    body += "render: {resolution: [48, 48], spp: 4}\noutputs: {kinds: [jpg, exr, sheet]}\n"
    cfg = load(tmp_path, body)
    summary = dataset.run(cfg, log=lambda message: None)
    assert summary.rendered == [0, 1, 2]
    job = summary.job_dir
    lines = (job / "labels.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]
    assert [r["sample"] for r in records] == [1, 2, 3]
    planned = sampling.plan(cfg)
    for r, s in zip(records, planned, strict=True):
        assert r["emotion"] == s.emotion and r["split"] == s.split
        assert r["head_pose"]["yaw"] == pytest.approx(s.head[0], abs=1e-6)
        assert len(r["landmarks"]["ibug68"]["points2d"]) == 68
        # The label carries every parameter of the sample's person, exactly.
        person = sampling.person(cfg, s.identity)
        assert (
            r["identity"] == s.identity
            and labels.identity_from_label(r["identity_params"]) == person
        )
        assert set(r["identity_params"]) == {f.name for f in dataclasses.fields(person)}
        assert r["identity_params"]["targets"] == dict(person.targets) and person.targets
        assert r["identity_params"]["sex"] >= 0.85 and 40 <= r["identity_params"]["age"] <= 50
        ids = segmentation.read_png(job / r["files"]["segmentation"])
        exr = writers.read_exr(job / r["files"]["exr"])
        alpha = np.asarray(exr["A"], np.float32)
        assert ids.shape == alpha.shape == (48, 48)
        assert (ids[alpha > 0] != 0).all() and (ids[alpha == 0] == 0).all()
        np.testing.assert_array_equal(np.asarray(exr["seg.id"]), ids)
        assert "seg.skin" in exr
    sheet = json.loads((job / "dataset.json").read_text())
    assert sheet["on_disk"] == 3 and sum(sheet["counts"]["emotion"].values()) == 3
    assert sum(sheet["histograms"]["camera.yaw"]["counts"]) == 3
    assert sheet["histograms"]["camera.yaw"]["edges"][0] == 10.0
    seen = {r["identity"] for r in records}
    assert sheet["people"]["identities"] == len(seen)
    assert sheet["people"]["sex"] == {"female": 0, "male": len(seen)}
    assert sheet["people"]["age"]["counts"][3] == len(seen)  # 40-50 years
    split_ids = sum(sheet["people"]["split"][k]["identities"] for k in ("train", "val"))
    assert split_ids == len(seen)  # by identity: none is in both splits
    assert sheet["sampling"]["people"]["female"] == 0.0
    splits = {s: (job / f"{s}.txt").read_text().split() for s in ("train", "val")}
    assert sorted(splits["train"] + splits["val"]) == sorted(r["files"]["jpg"] for r in records)
    assert (job / "contact_sheet.jpg").is_file() and (job / "manifest.json").is_file()
    assert (job / "segmentation_sheet.jpg").is_file()
    assert dataset_files.check(cfg, job) == []
    again = dataset.run(cfg, log=lambda message: None)
    assert again.rendered == [] and again.skipped == [0, 1, 2]
    assert (job / "labels.jsonl").read_text().splitlines() == lines
    # A fresh output folder renders the same labels again (same seed, same data set).
    (tmp_path / "b").mkdir()
    fresh = load(tmp_path / "b", body)
    redo = dataset.run(fresh, log=lambda message: None)
    assert (redo.job_dir / "labels.jsonl").read_text().splitlines() == lines
    # The check catches a missing file, a label that another seed drew, a broken split.
    (job / records[1]["files"]["segmentation"]).unlink()
    tampered = dict(records[2], head_pose={"yaw": 99.0, "pitch": 0.0, "roll": 0.0})
    text = "\n".join(json.dumps(r) for r in [records[0], records[1], tampered]) + "\n"
    (job / "labels.jsonl").write_text(text)
    (job / "val.txt").write_text("")
    other_person = dict(records[0], identity_params={**records[0]["identity_params"], "age": 41.5})
    text = "\n".join(json.dumps(r) for r in [other_person, records[1], tampered]) + "\n"
    (job / "labels.jsonl").write_text(text)
    problems = "\n".join(dataset_files.check(cfg, job))
    assert "sample 1: identity_params differ from the person identity seed" in problems
    assert "sample 2: segmentation/ds.000002.png is missing" in problems
    assert "sample 3: head_pose differ from what seed 11 draws" in problems
    if any(r["split"] == "val" for r in records):
        assert "val.txt: does not list the val samples" in problems


def test_a_reused_scene_renders_another_identity_as_a_fresh_scene_does(tmp_path):
    body = "dataset: {samples: 40, seed: 3, identities: 5, lighting: {presets: [studio]}}\n"
    cfg = load(tmp_path, body + "render: {resolution: [40, 40], spp: 4}\n")
    by_identity = {}
    for s in sampling.plan(cfg):
        by_identity.setdefault(s.identity, s)
    a, b = list(by_identity.values())[:2]
    reused = dataset.SampleRenderer(cfg)
    first = next(iter(reused.render([a])))
    swapped = next(iter(reused.render([b])))  # the scene built for a, b's textures put in
    fresh = next(iter(dataset.SampleRenderer(cfg).render([b])))
    np.testing.assert_array_equal(swapped.frame.albedo, fresh.frame.albedo)
    np.testing.assert_allclose(swapped.frame.rgba, fresh.frame.rgba, atol=1e-5)
    # Identities differ in shape and colour.
    assert np.abs(first.frame.albedo - fresh.frame.albedo).max() > 0.01


@pytest.mark.parametrize("lighting", ["three-point", "environment"])
def test_light_rotation_turns_the_lights_and_turning_back_restores_the_image(tmp_path, lighting):
    cfg = load(
        tmp_path, "dataset: {samples: 1, identities: 0}\nrender: {resolution: [32, 32], spp: 4}\n"
    )
    base = dataclasses.replace(sampling.plan(cfg)[0], lighting=lighting, light_rotation=0.0)
    renderer = dataset.SampleRenderer(cfg)
    images = [
        next(iter(renderer.render([dataclasses.replace(base, light_rotation=angle)]))).frame.rgba
        for angle in (0.0, 90.0, 0.0)
    ]
    assert np.abs(images[0] - images[1]).mean() > 0.01
    np.testing.assert_allclose(images[0], images[2], atol=1e-5)


def test_samples_number_their_files_with_six_digits_and_frames_with_four(tmp_path):
    sampled = load(tmp_path, "dataset: {samples: 2}\noutputs: {kinds: [jpg, exr]}\n")
    assert frame.output_files(sampled, 0) == {
        "jpg": "frames/ds.000001.jpg",
        "exr": "exr/ds.000001.exr",
        "segmentation": "segmentation/ds.000001.png",
    }
    assert frame.state_path(sampled, tmp_path, 0) == tmp_path / "state" / "000001.json"
    clip = dataclasses.replace(sampled, dataset=None)
    assert frame.output_files(clip, 11) == {"jpg": "frames/ds.0012.jpg", "exr": "exr/ds.0012.exr"}
    assert frame.state_path(clip, tmp_path, 11) == tmp_path / "state" / "0012.json"


def test_render_groups_are_one_identity_and_bounded(tmp_path):
    cfg = load(tmp_path, BOUNDED.replace("identities: 10", "identities: 2"))
    samples = sampling.plan(cfg)
    groups = dataset.by_identity(samples)
    assert sorted(s.index for g in groups for s in g) == list(range(300))
    assert all(0 < len(g) <= frame.DEFORM_CHUNK for g in groups)
    assert all(len({s.identity for s in g}) == 1 for g in groups)


def test_samples_rendered_in_any_order_and_grouping_give_the_same_files(tmp_path):
    from helpers import job_files

    body = (
        "dataset: {samples: 5, seed: 5, identities: 3, "
        "lighting: {presets: [studio, three-point]}}\n"
        "render: {resolution: [40, 40], spp: 4}\noutputs: {kinds: [jpg, exr, sheet]}\n"
    )
    whole = load(tmp_path, body)
    dataset.run(whole, log=lambda message: None)
    split = config.load(whole.source, {"output": str(tmp_path / "split")})
    job = tmp_path / "split" / split.job
    renderer = dataset.SampleRenderer(split)  # one scene set, reused across both calls
    dataset.render_samples(split, [4, 1], job, renderer, log=lambda message: None)
    dataset.render_samples(split, [3, 0, 2], job, renderer, log=lambda message: None)
    dataset_files.write_job_files(split, job, renderer.variant)
    a, b = job_files(tmp_path / "out" / whole.job), job_files(job)
    assert set(a) == set(b)
    assert [name for name in a if a[name] != b[name]] == []


# --------------------------------------------------------------------------- people

PEOPLE_BODY = "dataset:\n  samples: 10\n  identities: 80\n  people: {people}\n"


def persons(tmp_path, people: str, n: int = 80) -> list:
    cfg = load(tmp_path, PEOPLE_BODY.format(people=people))
    return [sampling.person(cfg, seed) for seed in range(n)]


def dominant(person) -> str:
    return max(ANCESTRIES, key=lambda name: getattr(person, name))


def test_the_identities_are_drawn_from_dataset_people(tmp_path):
    women = persons(tmp_path, "{female: 1.0, age: [30, 35], ancestry: {african: 1}}")
    assert all(p.sex < 0.5 and 30 <= p.age <= 35 and dominant(p) == "african" for p in women)
    men = persons(tmp_path, "{female: 0, ancestry: {asian: 1, caucasian: 0}}")
    assert all(p.sex >= 0.5 and dominant(p) == "asian" for p in men)
    binned = persons(tmp_path, "{age: {bins: [[20, 25, 1], [60, 70, 3], [70, 90, 0]]}}")
    ages = np.array([p.age for p in binned])
    assert (((ages >= 20) & (ages <= 25)) | ((ages >= 60) & (ages <= 70))).all()
    assert 0.6 < np.mean(ages >= 60) < 0.9  # three times the weight
    mixed = persons(tmp_path, "{}")  # the defaults: both sexes, every ancestry, 18-80
    assert 0.3 < np.mean([p.sex < 0.5 for p in mixed]) < 0.7
    assert {dominant(p) for p in mixed} == set(ANCESTRIES)
    assert all(18 <= p.age <= 80 for p in mixed)
    # The same seed and people give the same person; the base head is none.
    again = load(tmp_path, PEOPLE_BODY.format(people="{}"))
    assert sampling.person(again, 7) == mixed[7] and sampling.person(again, None) is None


def test_identities_take_the_head_assets_own_targets(tmp_path):
    real = load(tmp_path, "dataset: {samples: 2}\n")
    names = people.target_names(str(HEAD_ASSET))
    person = sampling.person(real, 0)
    assert person.targets and {name for name, _ in person.targets} <= names
    toy = tmp_path / "toy.yaml"  # an asset without people.npz: no local targets
    toy.write_text(
        f"job: toy\nhead: {{asset: {make_toy_asset(tmp_path / 'asset')}}}\n"
        f"dataset: {{samples: 2}}\noutputs: {{root: {tmp_path / 'out'}}}\n"
    )
    assert sampling.person(config.load(toy), 0).targets == ()


def test_the_split_stays_by_identity_and_people_do_not_move_it(tmp_path):
    cfg = load(tmp_path, BOUNDED)
    other = load(tmp_path, BOUNDED + "      people: {female: 1, ancestry: {asian: 1}}\n")
    assert sampling.plan(cfg) == sampling.plan(other)  # the same samples, other persons
    samples = sampling.plan(other)
    records = [
        {
            "identity": s.identity,
            "split": s.split,
            "identity_params": labels.identity_label(sampling.person(other, s.identity)),
        }
        for s in samples
    ]
    sheet = dataset_files.people_sheet(records)
    val = sampling.val_identities(other.dataset)
    assert sheet["identities"] == 10 and sheet["split"]["val"]["identities"] == len(val) == 3
    assert sheet["split"]["train"]["identities"] == 7
    assert sheet["sex"] == {"female": 10, "male": 0} and sheet["ancestry"]["asian"] == 10
    s = samples[0]
    assert dataset.input_hash(cfg, s, "h", {}) != dataset.input_hash(other, s, "h", {})


def test_the_datasheet_counts_each_identity_once_by_sex_decade_and_ancestry():
    def params(sex, age, african=0.0, asian=0.0, caucasian=1.0):
        return {"sex": sex, "age": age, "african": african, "asian": asian, "caucasian": caucasian}

    records = [
        {"identity": 0, "split": "train", "identity_params": params(0.1, 18.0)},
        {"identity": 0, "split": "train", "identity_params": params(0.1, 18.0)},  # again
        {
            "identity": 1,
            "split": "train",
            "identity_params": params(0.49, 29.9, asian=0.7, caucasian=0.3),
        },
        {
            "identity": 2,
            "split": "val",
            "identity_params": params(0.5, 30.0, african=0.6, caucasian=0.4),
        },
        {"identity": 3, "split": "val", "identity_params": params(0.9, 90.0)},
        {"identity": None, "split": "val", "identity_params": None},  # the base head
    ]
    sheet = dataset_files.people_sheet(records)
    assert sheet["identities"] == 4
    assert sheet["sex"] == {"female": 2, "male": 2}
    assert sheet["age"]["edges"] == [10, 20, 30, 40, 50, 60, 70, 80, 90]
    assert sheet["age"]["counts"] == [1, 1, 1, 0, 0, 0, 0, 1]  # 90 is in the last decade
    assert sheet["ancestry"] == {"african": 1, "asian": 1, "caucasian": 2}
    train, val = sheet["split"]["train"], sheet["split"]["val"]
    assert train["identities"] == 2 and train["sex"] == {"female": 2, "male": 0}
    assert val["identities"] == 2 and val["ancestry"] == {"african": 1, "asian": 0, "caucasian": 1}
    assert val["age"]["counts"] == [0, 0, 1, 0, 0, 0, 0, 1]
    empty = dataset_files.people_sheet([])
    assert empty["identities"] == 0 and sum(empty["age"]["counts"]) == 0


def test_grooms_are_drawn_by_sex_and_are_the_same_for_a_seed(tmp_path):
    path = tmp_path / "hair.yaml"
    path.write_text(
        f"extends: {REPO / 'configs' / 'base.yaml'}\njob: hair\n"
        "dataset:\n  samples: 2\n  identities: 40\n  people:\n"
        "    hair: {female: {bob: 1, ponytail: 1}, male: {crew_cut: 1}}\n"
        "    beard: {stubble: 1, none: 1}\n    brows: strands\n"
    )
    cfg = config.load(path)
    seen = {"female": set(), "male": set(), "beard": set()}
    for seed in range(40):
        params = sampling.person(cfg, seed)
        groom = sampling.grooming(cfg, seed, params)
        assert groom == sampling.grooming(cfg, seed, params) and groom.seed == seed
        assert groom.brows == "strands"
        if params.sex < 0.5:
            seen["female"].add(groom.hair)
            assert groom.beard == "none"
        else:
            seen["male"].add(groom.hair)
            seen["beard"].add(groom.beard)
    assert seen == {
        "female": {"bob", "ponytail"},
        "male": {"crew_cut"},
        "beard": {"stubble", "none"},
    }
    assert sampling.grooming(cfg, None, None).is_bare

"""run-pipeline export: each format read back by its own library (datasets, webdataset,
pycocotools) equals labels.jsonl and the files the job wrote."""

from __future__ import annotations

import io
import json

import datasets
import numpy as np
import pytest
import webdataset as wds
from PIL import Image
from pycocotools.coco import COCO

from pipeline import export
from pipeline.app import cli
from pipeline.export import coco
from pipeline.outputs.dataset_reader import AU_KEYS, EMOTIONS
from pipeline.render import segmentation

# pycocotools 2.0's own decode passes copy=False to numpy 2, which warns; not ours to fix.
pytestmark = pytest.mark.filterwarnings("ignore:__array__ implementation:DeprecationWarning")


@pytest.fixture(scope="module")
def exports(rendered_dataset, tmp_path_factory):
    """The three exports of the session's data set, through the command line."""
    out = tmp_path_factory.mktemp("exports")
    for name in export.FORMATS:
        argv = ["export", str(rendered_dataset.dir), "--format", name, "--output", str(out)]
        assert cli.main([*argv, "--shard-samples", "1"]) == 0
    return out


def ids_of(rendered_dataset, label) -> np.ndarray:
    return segmentation.read_png(rendered_dataset.dir / label["files"]["segmentation"])


def test_hf_reads_back_typed_by_identity_split(rendered_dataset, exports):
    loaded = datasets.load_from_disk(str(exports / "faces-hf"))
    by_split = {"train": "train", "validation": "val"}
    assert set(loaded) == set(by_split)
    features = loaded["train"].features
    assert isinstance(features["image"], datasets.Image)
    assert isinstance(features["emotion"], datasets.ClassLabel)
    assert features["emotion"].names == list(EMOTIONS)
    for split, name in by_split.items():
        labels = [x for x in rendered_dataset.labels if x["split"] == name]
        rows = list(loaded[split])
        assert [json.loads(r["label"]) for r in rows] == labels
        assert {r["identity"] for r in rows} == {x["identity"] for x in labels}
        for row, label in zip(rows, labels, strict=True):
            assert features["emotion"].int2str(row["emotion"]) == label["emotion"]
            assert np.array_equal(np.asarray(row["segmentation"]), ids_of(rendered_dataset, label))
            assert row["image"].size == (32, 32)
            aus = {k: v for k, v in zip(AU_KEYS, row["aus"], strict=True) if v}
            assert aus == pytest.approx(label["aus"])
            assert row["landmarks_visible"] == label["landmarks"]["ibug68"]["visible"]


def test_webdataset_streams_every_sample_from_its_shards(rendered_dataset, exports):
    folder = exports / "faces-webdataset"
    shards = json.loads((folder / "shards.json").read_text())
    for name in ("train", "val"):
        labels = [x for x in rendered_dataset.labels if x["split"] == name]
        assert len(shards[name]) == len(labels)  # --shard-samples 1
        urls = [str(folder / shard) for shard in shards[name]]
        streamed = list(wds.WebDataset(urls, shardshuffle=False).decode())
        assert [s["json"] for s in streamed] == labels
        for sample, label in zip(streamed, labels, strict=True):
            assert sample["__key__"] == f"faces_{label['sample']:06d}"
            assert set(sample) >= {"jpg", "png", "exr", "json"}
        raw = next(iter(wds.WebDataset(urls[:1], shardshuffle=False)))  # undecoded bytes
        assert (
            raw["png"] == (rendered_dataset.dir / labels[0]["files"]["segmentation"]).read_bytes()
        )
        ids = np.asarray(Image.open(io.BytesIO(raw["png"])))
        assert np.array_equal(ids, ids_of(rendered_dataset, labels[0]))


def test_coco_keypoints_and_rle_masks_read_back_with_pycocotools(rendered_dataset, exports):
    folder = exports / "faces-coco"
    for name in ("train", "val"):
        labels = [x for x in rendered_dataset.labels if x["split"] == name]
        api = COCO(str(folder / "annotations" / f"person_keypoints_{name}.json"))
        assert api.loadCats(coco.FACE_CATEGORY)[0]["keypoints"][0] == "ibug_0"
        assert {c["id"] for c in api.loadCats(api.getCatIds())} >= {1, 2, 13}
        for label in labels:
            image = api.loadImgs(label["sample"])[0]
            assert image["mimika"] == label
            assert (folder / "images" / image["file_name"]).read_bytes() == (
                rendered_dataset.dir / label["files"]["jpg"]
            ).read_bytes()
            face = api.loadAnns(api.getAnnIds(imgIds=image["id"], catIds=[coco.FACE_CATEGORY]))[0]
            flags = face["keypoints"][2::3]
            points = np.reshape(face["keypoints"], (68, 3))[:, :2]
            truth = label["landmarks"]["ibug68"]
            for k, (flag, seen) in enumerate(zip(flags, truth["visible"], strict=True)):
                assert flag == (2 if seen else flag)  # visible -> 2; hidden -> 1 or 0 (outside)
                if flag:
                    assert points[k] == pytest.approx(truth["points2d"][k], abs=1e-3)
            ids = ids_of(rendered_dataset, label)
            assert np.array_equal(api.annToMask(face).astype(bool), ids != 0)
            for cid in np.unique(ids[ids != 0]):
                part = api.loadAnns(api.getAnnIds(imgIds=image["id"], catIds=[int(cid)]))[0]
                assert np.array_equal(api.annToMask(part).astype(bool), ids == cid)
                assert part["area"] == int((ids == cid).sum())


def test_export_errors_are_one_line_and_stay_under_the_output(rendered_dataset, tmp_path, capsys):
    assert cli.main(["export", str(tmp_path), "--format", "coco", "--output", str(tmp_path)]) == 5
    assert "not a rendered data set" in capsys.readouterr().err
    (tmp_path / "faces-hf").mkdir()
    (tmp_path / "faces-hf" / "mine.txt").write_text("keep")
    argv = ["export", str(rendered_dataset.dir), "--format", "hf", "--output", str(tmp_path)]
    assert cli.main(argv) == 5
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not a Mimika export; refusing" in err[0]
    assert (tmp_path / "faces-hf" / "mine.txt").read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["faces-hf"]  # no partial left

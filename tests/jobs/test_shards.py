"""Shards: a deterministic split, their own locks, and a union equal to the unsharded run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers import DATASET_CONFIG, REPO, TOY_CONFIG, job_files, make_toy_asset, write_config

from pipeline import files
from pipeline.app import cli
from pipeline.errors import OutputError
from pipeline.jobs import shards


@pytest.fixture
def toy(tmp_path: Path) -> dict[str, str]:
    return {"asset": str(make_toy_asset(tmp_path / "asset")), "root": str(tmp_path / "out")}


@pytest.mark.parametrize("length", [0, 1, 5, 7, 64])
@pytest.mark.parametrize("count", [1, 2, 3, 8])
def test_shards_partition_the_frames_in_balanced_contiguous_blocks(length, count):
    indices = tuple(range(3, 3 + 2 * length, 2))  # a selection, not 0..n-1
    blocks = [shards.select(indices, shards.Shard(i, count)) for i in range(1, count + 1)]
    assert sum(blocks, ()) == indices  # each frame once, in order
    assert max(map(len, blocks)) - min(map(len, blocks)) <= 1
    parsed = [shards.parse(f"{i}/{count}") for i in range(1, count + 1)]
    assert blocks == [shards.select(indices, shard) for shard in parsed]
    assert shards.select(indices, None) == indices


@pytest.mark.parametrize("text", ["0/2", "3/2", "1/0", "1", "a/b", "-1/2", "1/2/3"])
def test_bad_shard_specs_are_refused(text):
    with pytest.raises(ValueError):
        shards.parse(text)


def test_bad_shard_flag_is_a_usage_error(toy, tmp_path, capsys):
    path = write_config(tmp_path, **toy)
    with pytest.raises(SystemExit) as exit_info:
        cli.main([str(path), "--shard", "3/2"])
    assert exit_info.value.code == 2
    assert "--shard" in capsys.readouterr().err


def test_shard_locks(tmp_path):
    job = tmp_path / "job"
    one, two = shards.Shard(1, 2), shards.Shard(2, 2)
    with shards.lock(job, one):
        with shards.lock(job, two):  # other shards run beside it
            pass
        with pytest.raises(OutputError, match="shard 1/2 is already running"):
            with shards.lock(job, one):
                pass
        with pytest.raises(OutputError, match="another run-pipeline process"):
            with files.job_lock(job):  # an unsharded run or finalize waits for the shards
                pass
    with files.job_lock(job):
        with pytest.raises(OutputError, match="unsharded run or finalize"):
            with shards.lock(job, two):
                pass
    with shards.lock(job, one):  # released again
        pass


def test_union_of_shards_equals_the_unsharded_run_byte_for_byte(toy, tmp_path):
    config = write_config(tmp_path, TOY_CONFIG.format(**toy).replace("frames: 5", "frames: 7"))
    common = [str(config), "--quiet", "--resolution", "40x32"]
    assert cli.main([*common, "--output", str(tmp_path / "plain")]) == 0
    sharded = tmp_path / "sharded" / "toy"
    # Out of order: shard 2/3 completes the job and writes the job-wide files itself.
    for i in (3, 1):
        assert cli.main([*common, "--output", str(sharded.parent), "--shard", f"{i}/3"]) == 0
        assert not (sharded / "manifest.json").exists()
        record = json.loads((sharded / "shards" / f"{i}-of-3.json").read_text())
        assert record["frames"] == {1: [1, 2], 3: [5, 6, 7]}[i] == record["rendered"]
    assert cli.main([*common, "--output", str(sharded.parent), "--shard", "2/3"]) == 0
    plain = job_files(tmp_path / "plain" / "toy")
    assert {"labels.jsonl", "contact_sheet.jpg", "frames/toy.0007.jpg", "exr/toy.0007.exr"} <= set(
        plain
    )
    assert job_files(sharded) == plain
    manifest = json.loads((sharded / "manifest.json").read_text())
    assert [f["frame"] for f in manifest["frames"]] == list(range(1, 8))


def test_finalize_refuses_an_incomplete_job_then_completes_it(toy, tmp_path, capsys):
    config = write_config(tmp_path, **toy)
    job = Path(toy["root"]) / "toy"
    assert cli.main([str(config), "--quiet", "--shard", "1/2"]) == 0
    capsys.readouterr()
    assert cli.main(["finalize", str(config)]) == 5
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "3 of 5 frame(s) not rendered yet (first: frame 3)" in err
    assert not (job / "manifest.json").exists()
    # A rerun of the done shard renders nothing; finalize after the other shard's frames
    # (rendered here without --shard, which also writes the manifest) is idempotent.
    assert cli.main([str(config), "--quiet", "--shard", "1/2"]) == 0
    assert json.loads((job / "shards" / "1-of-2.json").read_text())["rendered"] == []
    assert cli.main([str(config), "--quiet", "--frames", "3-5"]) == 0
    before = job_files(job)
    assert cli.main(["finalize", str(config)]) == 0
    after = job_files(job)
    assert after == before and len(after["labels.jsonl"].splitlines()) == 5


def test_data_set_shards_equal_the_unsharded_data_set(tmp_path):
    config = write_config(tmp_path, DATASET_CONFIG.format(repo=REPO, root=tmp_path / "plain"))
    assert cli.main([str(config), "--quiet"]) == 0
    sharded = tmp_path / "sharded" / "faces"
    for i in (2, 1):  # shard 1/2 completes the data set and finalizes it
        assert (
            cli.main([str(config), "--quiet", "--output", str(sharded.parent), "--shard", f"{i}/2"])
            == 0
        )
    assert json.loads((sharded / "shards" / "2-of-2.json").read_text())["rendered"] == [3, 4, 5]
    plain = job_files(tmp_path / "plain" / "faces")
    assert {"labels.jsonl", "dataset.json", "train.txt", "segmentation/faces.000005.png"} <= set(
        plain
    )
    assert job_files(sharded) == plain

"""pipeline.api: configs from files and dicts with the CLI's checks, renders into arrays
with nothing written, Jupyter previews, a data set on disk read lazily."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import REPO

from pipeline import api
from pipeline.errors import ConfigError
from pipeline.outputs import writers
from pipeline.render import segmentation

HAPPINESS = REPO / "configs" / "happiness.yaml"


def test_a_dict_config_is_the_file_it_extends_with_the_same_overrides():
    from_file = api.load_config(HAPPINESS, {"resolution": (64, 48), "frames": "2-3"})
    from_dict = api.load_config(
        {"extends": str(HAPPINESS)}, {"resolution": (64, 48), "frames": "2-3"}
    )
    assert from_dict.render == from_file.render
    assert from_dict.frame_indices == from_file.frame_indices == (1, 2)
    assert from_dict.keyframes == from_file.keyframes


def test_a_dict_config_fails_with_the_cli_messages_naming_the_dict():
    with pytest.raises(ConfigError) as failed:
        api.load_config({"extends": str(HAPPINESS), "render": {"spp": 0, "resolutoin": [8, 8]}})
    assert failed.value.problems == [
        "<dict>:1:1: render.resolutoin: unknown key 'resolutoin' (did you mean 'resolution'?)",
        "<dict>:1:1: render.spp: 0 is out of range [1, 65536]",
    ]
    with pytest.raises(TypeError, match="unknown override"):
        api.load(HAPPINESS, sp=4)


def test_a_sample_renders_into_arrays_equal_to_the_files_the_job_writes(rendered_dataset):
    first, label = rendered_dataset.first, rendered_dataset.labels[0]
    assert not rendered_dataset.wrote_before_run  # render() wrote nothing
    assert first.label == {k: v for k, v in label.items() if k != "files"}
    assert first.image.shape == (32, 32, 3) and first.image.dtype == np.uint8
    on_disk = rendered_dataset.dir / label["files"]["segmentation"]
    assert np.array_equal(first.layers["segmentation"], segmentation.read_png(on_disk))
    exr = writers.read_exr(rendered_dataset.dir / label["files"]["exr"])
    assert np.allclose(first.layers["rgba"][..., 3], exr["A"], atol=1e-3)
    # The same pixels: encoded as the job encodes them, they are the job's JPG, byte for byte.
    cfg = rendered_dataset.job.config
    rgba = first.layers["rgba"]
    linear = rgba[..., :3] + (1.0 - rgba[..., 3:]) * np.asarray(cfg.render.background, np.float32)
    assert np.array_equal(writers.display_from_linear(linear), first.image)
    jpg = (rendered_dataset.dir / label["files"]["jpg"]).read_bytes()
    assert writers.jpg_bytes(linear, cfg.output.jpg_quality) == jpg


def test_a_job_and_a_frame_show_as_png_in_jupyter(rendered_dataset):
    png = rendered_dataset.first._repr_png_()
    assert png.startswith(b"\x89PNG\r\n\x1a\n")
    shown = api.open_dataset(rendered_dataset.dir)
    assert len(shown) == len(rendered_dataset.labels) == len(rendered_dataset.job)


def test_a_data_set_on_disk_is_read_lazily_per_split(rendered_dataset):
    train = api.open_dataset(rendered_dataset.dir, "train")
    val = api.open_dataset(rendered_dataset.dir, "validation")
    assert {s["split"] for s in train.labels} == {"train"}
    assert len(train) + len(val) == len(rendered_dataset.labels)
    samples = iter(val)
    sample = next(samples)
    assert sample.label == val.labels[0] and set(sample.layers) == {"image", "segmentation"}
    with pytest.raises(ValueError, match="unknown split"):
        api.open_dataset(rendered_dataset.dir, "test")

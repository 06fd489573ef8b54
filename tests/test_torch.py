"""pipeline.torch.MimikaDataset read back with PyTorch: every tensor equals labels.jsonl."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from helpers import REPO

torch = pytest.importorskip(
    "torch", reason="torch is not installed (the torch extra: pip install -e '.[torch]')"
)

from pipeline.outputs import dataset_reader  # noqa: E402
from pipeline.render import segmentation  # noqa: E402
from pipeline.torch import AU_KEYS, EMOTIONS, IDENTITY_FIELDS, MimikaDataset  # noqa: E402


def test_items_equal_the_labels_and_files(rendered_dataset):
    train = MimikaDataset(rendered_dataset.dir, "train", layers=("image", "segmentation", "depth"))
    val = MimikaDataset(rendered_dataset.dir, "val")
    expected = {
        s: [x for x in rendered_dataset.labels if x["split"] == s] for s in ("train", "val")
    }
    assert len(train) == len(expected["train"]) >= 1 and len(val) == len(expected["val"]) >= 1
    for item, label in zip(train, expected["train"], strict=True):
        assert item["image"].shape == (3, 32, 32) and item["image"].dtype == torch.float32
        assert 0.0 <= item["image"].min() and item["image"].max() <= 1.0
        ids = segmentation.read_png(rendered_dataset.dir / label["files"]["segmentation"])
        assert torch.equal(item["segmentation"], torch.from_numpy(ids.astype(np.int64)))
        assert item["depth"].shape == (32, 32)
        points = label["landmarks"]["ibug68"]
        assert np.allclose(item["landmarks"].numpy(), points["points2d"], atol=1e-3)
        assert item["landmarks_visible"].tolist() == points["visible"]
        aus = dict(zip(AU_KEYS, item["aus"].tolist(), strict=True))
        assert {k: v for k, v in aus.items() if v} == pytest.approx(label["aus"])
        assert EMOTIONS[int(item["emotion"])] == label["emotion"]
        assert item["head_pose"].tolist() == pytest.approx(
            [label["head_pose"][k] for k in ("yaw", "pitch", "roll")], abs=1e-5
        )
        assert int(item["identity"]) == label["identity"]
        person = dict(zip(IDENTITY_FIELDS, item["identity_params"].tolist(), strict=True))
        assert person == pytest.approx(
            {k: label["identity_params"][k] for k in IDENTITY_FIELDS}, rel=1e-6
        )
        assert int(item["index"]) == label["sample"] - 1


def test_a_dataloader_with_workers_batches_the_same_items(rendered_dataset):
    data = MimikaDataset(rendered_dataset.dir, split=None, transform=lambda item: item)
    loader = torch.utils.data.DataLoader(data, batch_size=len(data), num_workers=2)
    batch = next(iter(loader))
    assert batch["landmarks"].shape == (len(data), dataset_reader.N_LANDMARKS, 2)
    for k in range(len(data)):
        assert torch.equal(batch["segmentation"][k], data[k]["segmentation"])
        assert torch.equal(batch["aus"][k], data[k]["aus"])


def test_loading_imports_neither_mitsuba_nor_drjit(rendered_dataset):
    code = (
        "import sys; from pipeline.torch import MimikaDataset; "
        f"MimikaDataset({str(rendered_dataset.dir)!r}, None)[0]; "
        "print(sorted({'mitsuba', 'drjit'} & set(sys.modules)))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True
    )
    assert done.stdout.strip() == "[]"

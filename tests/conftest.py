"""Shared fixtures. Dr.Jit must see a good libLLVM before it is first imported."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline import jit

jit.prepare_llvm()

DEMO_CONFIG = Path(__file__).resolve().parents[1] / "configs" / "happiness.yaml"


@pytest.fixture(scope="session")
def head():
    """The real head's rig as every emotion config builds it (``configs/happiness.yaml``),
    built once for the session: its arrays are read-only."""
    from pipeline import config
    from pipeline.face import rig

    return rig.build(config.load(DEMO_CONFIG))


def pytest_addoption(parser):
    parser.addoption(
        "--update-golden",
        action="store_true",
        help="re-render the golden references in tests/golden/ instead of comparing with them",
    )


@pytest.fixture(scope="session")
def rendered_dataset(tmp_path_factory):
    """A small data set of the real head (3 samples, 2 identities: both splits, 32x32,
    1 spp, one lighting preset) rendered once per session through ``pipeline.api``:
    sample 0 in memory first, then the job to its files, reusing that sample renderer."""
    import json
    from types import SimpleNamespace

    from pipeline import api

    root = tmp_path_factory.mktemp("rendered")
    job = api.load(
        {
            "extends": str(DEMO_CONFIG.parent / "examples" / "dataset.yaml"),
            "job": "faces",
            "dataset": {
                "samples": 3,
                "seed": 1,
                "identities": 2,
                "lighting": {"presets": ["studio"]},
            },
            "render": {"resolution": [32, 32], "spp": 1},
            "outputs": {"kinds": ["jpg", "exr"]},
        },
        output=str(root),
    )
    first = job.render(0)
    wrote_before_run = job.job_dir.exists()
    job.run(log=lambda message: None)
    lines = (job.job_dir / "labels.jsonl").read_text().splitlines()
    return SimpleNamespace(
        job=job,
        dir=job.job_dir,
        first=first,
        wrote_before_run=wrote_before_run,
        labels=[json.loads(line) for line in lines],
    )

"""Shared fixtures. Dr.Jit must see a good libLLVM before it is first imported.

The rig's disk cache (``pipeline.face.cache``) is a folder of this session, made before
the first test: every rig of the same inputs is derived once per session (the real head's
in about 6 s, then read back in a few hundredths), nothing is written to the user's
cache, and no entry of an earlier run or another checkout is read. Set
``MIMIKA_CACHE_DIR`` to keep the entries between sessions instead. Subprocesses the tests
start inherit the folder.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest

from pipeline import jit

jit.prepare_llvm()

_SESSION_CACHE: list[str] = []
"""The session's own cache folder, removed at the end (none when the user chose one)."""


def pytest_configure(config):
    if not os.environ.get("MIMIKA_CACHE_DIR"):
        _SESSION_CACHE.append(tempfile.mkdtemp(prefix="mimika-test-cache-"))
        os.environ["MIMIKA_CACHE_DIR"] = _SESSION_CACHE[0]


def pytest_unconfigure(config):
    for folder in _SESSION_CACHE:
        shutil.rmtree(folder, ignore_errors=True)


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

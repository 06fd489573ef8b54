"""Proof that the golden comparison catches real regressions.

Three deliberate regressions of the happiness apex, each must fall outside the
thresholds of ``tests/golden/meta.json``: one contraction factor +10 %, one muscle's
bone attachment moved 2 mm, and the key light 10 % brighter.
"""

from __future__ import annotations

import json
from pathlib import Path

import golden_support as gs
import numpy as np
import pytest
from helpers import REPO
from PIL import Image

from pipeline.config import mechanisms

META = gs.load_meta()
APEX = next(c for c in gs.CASES if c.name == "happiness_apex")


@pytest.fixture(scope="module")
def golden() -> np.ndarray:
    if "thresholds" not in META:
        pytest.fail("tests/golden/meta.json is missing: run pytest --update-golden")
    if META["versions"] != gs.versions():
        pytest.skip(f"golden references made with {META['versions']}, this is {gs.versions()}")
    return np.asarray(Image.open(gs.GOLDEN / f"{APEX.name}.png").convert("RGB"))


def caught(image: np.ndarray, golden: np.ndarray) -> tuple[bool, dict]:
    found = gs.metrics(image, golden)
    limits = META["thresholds"]
    ok = (
        found["psnr"] >= limits["psnr_min"]
        and found["flip"] <= limits["flip_max"]
        and found["tile"] <= limits["tile_max"]
    )
    return not ok, found


def test_unperturbed_apex_passes(golden):
    missed, found = caught(gs.render_case(APEX), golden)
    assert not missed, found


def test_contraction_factor_plus_ten_percent_is_caught(golden):
    image = gs.render_case(APEX, gs.Perturbation(factor_scale={"zygomatic_major_left": 1.1}))
    is_caught, found = caught(image, golden)
    assert is_caught, f"a 10 % factor change passed the golden comparison: {found}"


def test_muscle_attachment_moved_two_mm_is_caught(golden, tmp_path: Path):
    spec = mechanisms.default_muscle_specs()["zygomatic_major_left"]
    attachment = spec["attachment"]
    if not isinstance(attachment, dict):
        attachment = {"at": attachment}
    offset = list(attachment.get("offset", [0.0, 0.0, 0.0]))
    offset[1] += 0.002  # 2 mm up
    moved = {**attachment, "offset": offset}
    config = tmp_path / "moved.yaml"
    config.write_text(
        f"extends: {REPO / APEX.config}\n"
        f"mechanisms:\n  muscles:\n    zygomatic_major_left:\n"
        f"      attachment: {json.dumps(moved)}\n"
    )
    image = gs.render_case(gs.Case(APEX.name, str(config)))
    is_caught, found = caught(image, golden)
    assert is_caught, f"a 2 mm attachment shift passed the golden comparison: {found}"


def test_key_light_plus_ten_percent_is_caught(golden):
    image = gs.render_case(APEX, gs.Perturbation(light_scale={"key": 1.1}))
    is_caught, found = caught(image, golden)
    assert is_caught, f"a 10 % brighter key light passed the golden comparison: {found}"

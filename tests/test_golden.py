"""Golden-image and golden-geometry regression tests.

Each case renders at 128x128, 64 spp, box filter, fixed seed, and is compared with
its reference by PSNR, mean FLIP and the worst 16x16 tile; on failure the test,
reference and FLIP map go to ``outputs/test-failures/``. ``pytest --update-golden``
re-renders every reference (look at them before committing). References record the
Mitsuba/Dr.Jit versions and variant that made them: other versions skip with a
message (their pixels may differ legitimately), never pass silently.
"""

from __future__ import annotations

import json

import golden_support as gs
import numpy as np
import pytest
from PIL import Image

META = gs.load_meta()


@pytest.fixture(scope="session")
def update(request) -> bool:
    return bool(request.config.getoption("--update-golden"))


def _check_versions() -> None:
    recorded = META.get("versions")
    if recorded is None:
        pytest.fail("tests/golden/meta.json is missing: run pytest --update-golden")
    if recorded != gs.versions() or META.get("variant") != "llvm_ad_rgb":
        pytest.skip(
            f"golden references were made with {recorded} ({META.get('variant')}); "
            f"this is {gs.versions()}: re-run with --update-golden and review the images"
        )


@pytest.mark.parametrize("case", gs.CASES, ids=lambda c: c.name)
def test_golden_image(case, update):
    image = gs.render_case(case)
    path = gs.GOLDEN / f"{case.name}.png"
    if update:
        gs.GOLDEN.mkdir(parents=True, exist_ok=True)
        Image.fromarray(image).save(path, optimize=True)
        return
    _check_versions()
    golden = np.asarray(Image.open(path).convert("RGB"))
    found = gs.metrics(image, golden)
    limits = META["thresholds"]
    ok = (
        found["psnr"] >= limits["psnr_min"]
        and found["flip"] <= limits["flip_max"]
        and found["tile"] <= limits["tile_max"]
    )
    if not ok:
        diff = gs.write_failure(case.name, image, golden)
        pytest.fail(f"{case.name}: {found} outside {limits}; images in {diff.parent}")


def test_golden_geometry(update):
    """Posed skin of each emotion at apex, within 1e-5 of the head height. Stored as the
    displacement from rest (float32, mostly zeros, so it compresses well)."""
    from pipeline.conventions import HEAD_HEIGHT

    path = gs.GOLDEN / "geometry.npz"
    poses = {}
    for emotion in gs.EMOTIONS:
        case = gs.Case(emotion, f"configs/{emotion}.yaml")
        cfg, built = gs.load_case(case)
        factors, _ = gs.case_frame(cfg, built, case)
        poses[emotion] = (gs.pose_of(built, factors)[0] - built.skin.positions).astype(np.float32)
    if update:
        np.savez_compressed(path, **poses)
        return
    with np.load(path) as golden:
        assert sorted(golden.files) == sorted(poses)
        for emotion, pose in poses.items():
            error = np.abs(pose - golden[emotion]).max()
            assert error <= 1e-5 * HEAD_HEIGHT, f"{emotion}: max vertex error {error:.3g} m"


def test_golden_meta_records_how_references_were_made(update):
    if update:
        meta = dict(META)
        meta.update(
            {
                "versions": gs.versions(),
                "variant": "llvm_ad_rgb",
                "resolution": list(gs.RESOLUTION),
                "spp": gs.SPP,
                "thresholds": gs.THRESHOLDS,
                "cases": {
                    c.name: {"config": c.config, "frame": c.frame, "overrides": c.overrides}
                    for c in gs.CASES
                },
            }
        )
        (gs.GOLDEN / "meta.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
        return
    assert set(META["cases"]) == {c.name for c in gs.CASES}
    assert META["thresholds"] == gs.THRESHOLDS, "thresholds changed: re-run --update-golden"

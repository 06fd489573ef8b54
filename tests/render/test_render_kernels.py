"""The frame loop traces every Dr.Jit kernel it needs in its first frame (issue 12)."""

from __future__ import annotations

from pathlib import Path

import drjit as dr
import numpy as np

from pipeline import config
from pipeline.face import rig
from pipeline.jobs import runner
from pipeline.render import render

REPO = Path(__file__).resolve().parents[2]


def _kernel_hashes() -> set[int]:
    """Hashes of the JIT kernels launched since the last call (which clears the history)."""
    return {k["hash"] for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT}


def test_no_kernel_is_first_traced_after_frame_one():
    cfg = config.load(REPO / "configs" / "happiness.yaml", {"resolution": (32, 32), "spp": 1})
    built = rig.build(cfg)
    expr = runner.job_expression(cfg, built)
    # Neutral, creasing, held still at the apex (nothing changes), relaxing, neutral: the
    # frames after the first meet the wrinkle blend and a still frame for the first time.
    apex = int(expr.apex_frame)
    frames = [0, apex // 2, apex, apex, apex + 2, cfg.n_frames - 1]
    posed = runner.pose_frames(built, expr.factors[frames])
    with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
        renderer = render.Renderer(
            built, cfg.camera, cfg.render, render.select_variant("llvm"), with_masks=True
        )
        seen: set[int] = set()
        fresh = []
        for k, index in enumerate(frames):
            aus = dict(zip(expr.au_keys, map(float, expr.au_values[index]), strict=True))
            parts = {name: part[k] for name, part in posed.parts.items()}
            renderer.frame(posed.skin[k], parts=parts, aus=aus)
            hashes = _kernel_hashes()
            fresh.append(len(hashes - seen))
            seen |= hashes
    assert np.any(expr.au_values[apex] > 0), "the apex frame creases nothing"
    assert fresh[0] > 0, "frame 1 launched no kernel: the history is not recorded"
    assert fresh[1:] == [0] * (len(frames) - 1), fresh

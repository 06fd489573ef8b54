"""Measure how much golden renders vary, to set the golden-test thresholds from data.

    .venv/bin/python benchmarks/golden_variation.py [--cases happiness_apex,neutral,...]

For each case it renders the reference image and compares it (PSNR dB, mean FLIP,
worst 16x16 tile mean |diff| in 0..255) with: the same render again in this process,
a render in a fresh process, a render with one Dr.Jit thread, and a render with
another sampler seed (the size of a legitimate noise change, e.g. a new Mitsuba
sampling pattern). Then the three deliberate regressions of the sensitivity test.
Prints one line per comparison; ``--json`` for machines.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import golden_support as gs  # noqa: E402

from pipeline import jit  # noqa: E402

jit.prepare_llvm()


def render_in_subprocess(case: gs.Case, threads: int | None = None) -> np.ndarray:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "image.npy"
        threading = f"dr.set_thread_count({threads})" if threads else ""
        code = (
            f"import sys; sys.path[:0] = [{str(ROOT)!r}, {str(ROOT / 'tests')!r}]\n"
            "import numpy as np, drjit as dr, golden_support as gs\n"
            f"{threading}\n"
            f"case = [c for c in gs.CASES if c.name == {case.name!r}][0]\n"
            f"np.save({str(out)!r}, gs.render_case(case))\n"
        )
        subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
        return np.load(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default="neutral,happiness_apex,mode_wireframe,unilateral_au")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    rows = []
    for name in args.cases.split(","):
        case = next(c for c in gs.CASES if c.name == name)
        reference = gs.render_case(case)
        variants = {
            "same process": gs.render_case(case),
            "fresh process": render_in_subprocess(case),
            "1 thread": render_in_subprocess(case, threads=1),
            "other seed": gs.render_case(
                gs.Case(case.name, case.config, case.frame, {**case.overrides, "seed": 7})
            ),
        }
        for label, image in variants.items():
            rows.append({"case": name, "vs": label, **gs.metrics(image, reference)})
    apex = next(c for c in gs.CASES if c.name == "happiness_apex")
    reference = gs.render_case(apex)
    for label, perturbation in {
        "factor +10%": gs.Perturbation(factor_scale={"zygomatic_major_left": 1.1}),
        "key light +10%": gs.Perturbation(light_scale={"key": 1.1}),
    }.items():
        rows.append(
            {
                "case": apex.name,
                "vs": label,
                **gs.metrics(gs.render_case(apex, perturbation), reference),
            }
        )
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    for row in rows:
        print(
            f"{row['case']:16s} {row['vs']:16s} psnr {row['psnr']:7.2f} dB  "
            f"flip {row['flip']:.5f}  tile {row['tile']:6.3f}"
        )


if __name__ == "__main__":
    main()

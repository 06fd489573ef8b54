"""Every performance figure of issues 12 and 35 in one run: ``python -m benchmarks``.

Prints ratios measured in this run (and in the child processes it starts) and writes
``benchmarks/results/<date>.json`` with the keys

- ``overhead``: pipeline wall time / summed ``mi.render`` seconds of the demo job
  (``configs/happiness.yaml``, 24 frames, 512^2, JPG + EXR with every layer + labels),
  by spp (``bench_overhead.py``, which also gives the frame loop against a bare
  render loop);
- ``kernels_after_first_frame``: Dr.Jit kernels compiled in frames 2.. of that run;
- ``deform_vs_numpy``: numpy deformation time / Dr.Jit deformation time
  (``bench_deform.py``; > 1: Dr.Jit is faster);
- ``cycles_undenoised`` / ``cycles_denoised``: Cycles CPU time / Mimika CPU time at
  equal RMSE, whole frame vs whole frame on the full scene (``bench_cycles.py``; null
  when bpy is missing, with the install hint printed);
- ``scaling``: seconds per frame by resolution, threads and mesh size
  (``bench_scaling.py``, which also draws ``docs/scaling.png``);
- ``ray``: images/s of the plain executor and of Ray with 1 and 2 local workers on the
  demo job at 256^2, Ray's overhead, and a projection for N machines (``bench_ray.py``,
  issue 14; null when ray is missing, with the install hint printed).
- ``startup``: issue 35's waits (``bench_startup.py``): the dry run's wall time against
  1.0 s and the first frame of a 64^2, 1-spp job against 2.0 s, each with the rig cache
  warm, cold and off, and ``rig.build`` uncached / cached.

Options: ``--quick`` (fewer frames, spp and a 256-spp Cycles reference: minutes, not an
hour), ``--skip cycles scaling ...`` to leave parts out, ``--out`` for the JSON path.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

import bench_cycles  # noqa: E402
import bench_overhead  # noqa: E402
import bench_ray  # noqa: E402
import bench_scaling  # noqa: E402
import bench_startup  # noqa: E402

PARTS = ("overhead", "deform", "cycles", "scaling", "ray", "startup")


def machine() -> dict:
    """What the numbers were measured on."""
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "gpu": "none used (LLVM variant)",
            "python": platform.python_version(), "load_at_start": os.getloadavg()}  # fmt: skip


def deform_vs_numpy(frames: int) -> dict:
    """``bench_deform.py --json --no-render`` in a child: numpy / Dr.Jit time."""
    out = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "bench_deform.py"), "--json", "--no-render",
         "--frames", str(frames)],
        check=True, capture_output=True, text=True, cwd=REPO,
    )  # fmt: skip
    row = json.loads(out.stdout.strip().splitlines()[-1])
    return {"ratio": 1.0 / row["deform drjit/numpy"], "detail": row}


def main() -> None:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--skip", nargs="*", default=[], choices=PARTS)
    parser.add_argument("--config", default=str(REPO / "configs" / "happiness.yaml"))
    parser.add_argument(
        "--out", default=None, help="JSON path (default benchmarks/results/<date>.json)"
    )
    args = parser.parse_args()
    started = datetime.datetime.now(datetime.UTC)
    result: dict = {"date": started.isoformat(timespec="seconds"), "machine": machine(),
                    "quick": args.quick}  # fmt: skip
    print(f"machine: {result['machine']['cpu']}, {result['machine']['cores']} cores, no GPU")

    out = Path(args.out) if args.out else (
        REPO / "benchmarks" / "results" / f"{started.date().isoformat()}.json"
    )  # fmt: skip
    out.parent.mkdir(parents=True, exist_ok=True)

    def save() -> None:
        # After every part, so that a failure later keeps what was measured.
        out.write_text(json.dumps(result, indent=2, default=str) + "\n")

    def part(name: str, measure) -> None:
        if name in args.skip:
            return
        try:
            measure()
        except Exception as exc:  # one broken part must not lose the others' figures
            result.setdefault("errors", {})[name] = f"{type(exc).__name__}: {exc}"
            print(f"{name}: FAILED: {exc}")
        save()

    def overhead() -> None:
        rows = [bench_overhead.measure(args.config, spp, 512) for spp in (16, 64)]
        for row in rows:
            print(bench_overhead.report(row))
        result["overhead"] = {str(r["spp"]): r["overhead"] for r in rows}
        result["overhead_frame_loop"] = {str(r["spp"]): r["loop_overhead"] for r in rows}
        result["overhead_vs_bare_render_loop"] = {str(r["spp"]): r["vs_render_only"] for r in rows}
        result["kernels_after_first_frame"] = max(r["kernels_after_first_frame"] for r in rows)
        result["overhead_detail"] = rows

    def deform() -> None:
        row = deform_vs_numpy(20 if args.quick else 100)
        result["deform_vs_numpy"] = row["ratio"]
        result["deform_detail"] = row["detail"]
        print(f"deform numpy/Dr.Jit: {row['ratio']:.1f}x")

    def cycles() -> None:
        if not bench_cycles.have_bpy():
            print(f"cycles: skipped, bpy (Blender) is not installed: {bench_cycles.INSTALL_HINT}")
            return
        race = bench_cycles.race(
            args.config, 512, 256 if args.quick else 1024, args.quick, False,
            log=lambda message: print(f"  {message}"),
        )  # fmt: skip
        race["avx2"] = bench_cycles.avx2_slowdown(args.config, 512, 1 if args.quick else 2)
        print("\n".join(bench_cycles.summary_lines(race)))
        result["cycles_undenoised"] = race["cycles_undenoised"]
        result["cycles_denoised"] = race["cycles_denoised"]
        result["cycles_detail"] = race

    def scaling() -> None:
        rows = bench_scaling.measure(args.config, 16, 1 if args.quick else 3)
        result["scaling"] = rows
        try:
            bench_scaling.plot(rows, REPO / "docs" / "scaling.png")
        except ImportError:
            print("scaling: no plot, matplotlib is missing: pip install -e '.[plot]'")

    def ray() -> None:
        try:
            import ray  # noqa: F401
        except ImportError:
            print("ray: skipped, ray is not installed: pip install -e '.[distributed]'")
            return
        row = bench_ray.measure(args.config, 256, 16, 12 if args.quick else 48)
        print(bench_ray.report(row))
        result["ray"] = row

    def startup() -> None:
        row = bench_startup.measure(args.config, 1 if args.quick else 3)
        print("\n".join(bench_startup.report(row)))
        result["startup"] = row

    result["cycles_undenoised"] = result["cycles_denoised"] = result["ray"] = None
    for name, measure in (("startup", startup), ("deform", deform), ("cycles", cycles),
                          ("overhead", overhead), ("scaling", scaling), ("ray", ray)):  # fmt: skip
        part(name, measure)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

"""Cost of an identity against building the rig it is applied to.

Plain script, one process, prints ratios against a baseline measured in the same run:

    .venv/bin/python benchmarks/bench_identity.py [--config configs/happiness.yaml]
        [--identities 16] [--json]

Cases:
- ``rig.build``: the baseline, the config's rig from the asset (zones, 40+ muscle bases)
- ``identity.apply (first)``: the first identity of the process, which also reads and
  caches the base textures and smooths the skin's normals (once per asset)
- ``identity.apply``: the median over ``--identities`` seeds after that: shape offsets of
  every vertex, the recoloured 1024^2 skin and eye albedos, moved lids, jaw and muscles
- ``identity.from_seed``: sampling the parameters
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pipeline import config  # noqa: E402
from pipeline.face import identity, rig


def seconds(function, *args):
    start = time.perf_counter()
    result = function(*args)
    return time.perf_counter() - start, result


def main() -> None:
    root = Path(__file__).resolve().parents[1]
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default=str(root / "configs" / "happiness.yaml"))
    p.add_argument("--identities", type=int, default=16)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    cfg = config.load(args.config)
    build, base = seconds(rig.build, cfg)
    first, _ = seconds(identity.apply, base, identity.from_seed(0))
    applies = [
        seconds(identity.apply, base, identity.from_seed(seed))[0]
        for seed in range(1, args.identities + 1)
    ]
    samples = [seconds(identity.from_seed, seed)[0] for seed in range(100)]
    cases = {
        "rig.build": build,
        "identity.apply (first)": first,
        "identity.apply": statistics.median(applies),
        "identity.from_seed": statistics.median(samples),
    }
    if args.json:
        print(json.dumps({"vertices": base.n_vertices, "seconds": cases}, indent=2))
        return
    for name, value in cases.items():
        print(
            f"{name:24s} {value * 1000:8.1f} ms  {name}/rig.build {value / build:.3f}  "
            f"V={base.n_vertices}"
        )


if __name__ == "__main__":
    main()

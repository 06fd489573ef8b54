"""Command line: ``python -m pipeline.assets {build,preview,wrinkles,people}``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipeline.assets", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="generate assets/head/ from code")
    b.add_argument("--out", type=Path, default=Path("assets/head"))
    b.add_argument("--quiet", action="store_true")
    w = sub.add_parser("wrinkles", help="bake wrinkles.npz from the asset's skin and landmarks")
    w.add_argument("--asset", type=Path, default=Path("assets/head"))
    m = sub.add_parser("people", help="register MakeHuman's hm08 head and bake people.npz")
    m.add_argument("--anny", type=Path, required=True, help="the anny wheel or its folder")
    m.add_argument("--asset", type=Path, default=Path("assets/head"))
    p = sub.add_parser("preview", help="render self-check images with Mitsuba 3")
    p.add_argument("--asset", type=Path, default=Path("assets/head"))
    p.add_argument("--out", type=Path, default=Path("outputs/asset-preview"))
    p.add_argument("--sizes", type=int, nargs="+", default=[256, 512])
    p.add_argument("--spp", type=int, default=64)
    p.add_argument("--mode", choices=["textured", "clay"], default="textured")
    args = ap.parse_args(argv)
    if args.cmd == "build":
        from .build import build_asset

        build_asset(args.out, verbose=not args.quiet)
    elif args.cmd == "wrinkles":
        from .wrinkles import bake_asset

        print(bake_asset(args.asset))
    elif args.cmd == "people":
        from .people import bake

        print(bake(args.asset, args.anny))
    else:
        from .preview import write_previews

        for path in write_previews(args.asset, args.out, args.sizes, args.spp, args.mode):
            print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())

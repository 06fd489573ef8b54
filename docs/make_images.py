"""Regenerate the sheets in docs/: render modes, lighting presets, emotions x yaws, AU atlas.

    .venv/bin/python docs/make_images.py [--config configs/happiness.yaml] [--size 512]
        [--panel 256] [--spp 64]
        [--only modes,lighting,emotions,neutral,atlas,identities,people,hair]
        [--out docs] [--mode clay] [--lighting studio]

Writes ``docs/modes.jpg`` (textured, clay, wireframe, zones) and ``docs/lighting.jpg``
(three-point, studio, environment), each panel the config's apex at ``size`` x ``size``;
``docs/emotions.jpg``, the seven emotion configs' apexes (rows) at camera yaw -30, -15,
0, 15 and 30 deg (columns); ``docs/neutral.jpg``, the neutral face (the happiness
config's first frame) under each lighting preset (rows) at the same yaws; and
``docs/au_atlas.jpg``, ``configs/examples/au_atlas.yaml``
(neutral, then every Action Unit at E), both at ``panel`` x ``panel`` per panel
(``--mode clay``: ``emotions_clay.jpg`` and ``au_atlas_clay.jpg``, where folds show;
``--lighting studio``: ``emotions_studio.jpg`` and ``au_atlas_studio.jpg``, the configs'
own preset replaced; both restyle the identities sheet the same way);
``docs/identities.jpg``, 24 people (12 women, 12 men, 20-80 years, three ancestries,
with hair drawn by sex as in ``configs/examples/dataset_hair.yaml``), each neutral and
at the happiness apex, ``docs/ages.jpg``, one woman and one man at 20, 35, 50, 65 and
80 years, and ``docs/identity_fields.jpg``, the base head and each fine
shape field at -1 and +1 (clay); ``docs/emotions_people.jpg`` (``people``), the seven
emotion apexes on six people at yaw -30, 0 and +30; ``docs/hair.jpg`` (``hair``), the 12
strand scalp styles on women and men in black, brown and blond hair at yaw -30, 0 and
+30, and ``docs/beards.jpg``, clean-shaven and the four facial-hair styles.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline import config, jit  # noqa: E402
from pipeline.config.person import (  # noqa: E402
    ANCESTRIES,
    BEARD_STYLES,
    SCALP_STYLES,
    Grooming,
    PeopleDistribution,
)
from pipeline.face import hair, identity, rig  # noqa: E402
from pipeline.jobs import runner, sampling  # noqa: E402
from pipeline.motion import facs  # noqa: E402
from pipeline.outputs import media, writers  # noqa: E402
from pipeline.render import render  # noqa: E402

jit.prepare_llvm()

SHEETS = ("modes", "lighting", "emotions", "neutral", "atlas", "identities", "people", "hair")
AGES = (20.0, 35.0, 50.0, 65.0, 80.0)
EMOTIONS = ("happiness", "sadness", "anger", "fear", "surprise", "disgust", "contempt")
PEOPLE_YAWS = (-30, 0, 30)
YAWS = (-30, -15, 0, 15, 30)
ATLAS_CONFIG = ROOT / "configs" / "examples" / "au_atlas.yaml"


def frame_aus(expr, index: int) -> dict[str, float]:
    """AU intensities of one frame, for the renderer's wrinkle maps."""
    return dict(zip(expr.au_keys, map(float, expr.au_values[index]), strict=True))


def render_frames(cfg, built, settings, variant, indices, yaws=(None,)) -> list[np.ndarray]:
    """sRGB renders of the job's frames ``indices`` (each at every yaw, None: the config's
    own camera) with one Renderer; frame-major order."""
    expr = runner.job_expression(cfg, built)
    poses = runner.pose_frames(built, expr.factors[list(indices)])
    renderer = render.Renderer(built, cfg.camera, settings, variant)
    images = []
    for k, index in enumerate(indices):
        parts = {name: part[k] for name, part in poses.parts.items()}
        for yaw in yaws:
            camera = cfg.camera if yaw is None else dataclasses.replace(cfg.camera, yaw=float(yaw))
            frame = renderer.frame(poses.skin[k], camera, parts, aus=frame_aus(expr, index))
            images.append(writers.display_from_linear(frame.composited(settings.background)))
    return images


def full_width(columns: int, panel: int) -> int:
    """Sheet width at which ``columns`` panels keep their full ``panel`` pixels."""
    return columns * panel + (columns + 1) * media.GAP


def apex_image(cfg, built, settings, variant) -> np.ndarray:
    expr = runner.job_expression(cfg, built)
    return render_frames(cfg, built, settings, variant, [expr.apex_frame])[0]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default=str(ROOT / "configs" / "happiness.yaml"))
    p.add_argument("--size", type=int, default=512, help="panel size of modes and lighting")
    p.add_argument("--panel", type=int, default=256, help="panel size of emotions and atlas")
    p.add_argument("--spp", type=int, default=64)
    p.add_argument("--only", default=",".join(SHEETS), help=f"comma-separated of {SHEETS}")
    p.add_argument("--out", type=Path, default=ROOT / "docs", help="folder for the sheets")
    p.add_argument(
        "--mode",
        default="textured",
        choices=config.MODES,
        help="render mode of the emotions, atlas and identities sheets; another "
        "than textured writes emotions_<mode>.jpg, au_atlas_<mode>.jpg and "
        "identities_<mode>.jpg (clay shows folds)",
    )
    p.add_argument(
        "--lighting",
        choices=config.LIGHTING,
        help="lighting preset of the emotions, atlas and identities sheets instead "
        "of the configs' own; writes emotions_<preset>.jpg, au_atlas_<preset>.jpg "
        "and identities_<preset>.jpg",
    )
    args = p.parse_args()
    wanted = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = sorted(set(wanted) - set(SHEETS))
    if unknown:
        p.error(f"--only: unknown sheet(s) {', '.join(unknown)}; valid: {', '.join(SHEETS)}")
    variant = render.select_variant("auto")

    if {"modes", "lighting"} & set(wanted):
        cfg = config.load(args.config, {"resolution": (args.size, args.size), "spp": args.spp})
        built = rig.build(cfg)
        sheets = {
            "modes": [("mode", m) for m in ("textured", "clay", "wireframe", "zones")],
            "lighting": [("lighting", name) for name in ("three-point", "studio", "environment")],
        }
        for sheet, panels in sheets.items():
            if sheet not in wanted:
                continue
            images = [
                apex_image(cfg, built, dataclasses.replace(cfg.render, **{key: value}), variant)
                for key, value in panels
            ]
            media.write_contact_sheet(
                args.out / f"{sheet}.jpg",
                images,
                [value for _, value in panels],
                columns=len(images),
                max_width=len(images) * args.size,
                title=f"{cfg.job} apex, {args.size}x{args.size}, {args.spp} spp, {variant}",
            )
            print(f"wrote {args.out / sheet}.jpg")

    overrides = {"resolution": (args.panel, args.panel), "spp": args.spp}
    mode_suffix = "" if args.mode == "textured" else f"_{args.mode}"
    suffix = mode_suffix + (f"_{args.lighting}" if args.lighting else "")
    style = {"mode": args.mode, **({"lighting": args.lighting} if args.lighting else {})}

    def styled(cfg):  # --mode and --lighting on a config's render settings
        return dataclasses.replace(cfg, render=dataclasses.replace(cfg.render, **style))

    if "emotions" in wanted:
        images, captions, built, first = [], [], None, None
        for emotion in facs.EMOTIONS:
            cfg = styled(config.load(ROOT / "configs" / f"{emotion}.yaml", overrides))
            if built is None or (cfg.asset, cfg.zones, cfg.mechanisms) != first:
                built, first = rig.build(cfg), (cfg.asset, cfg.zones, cfg.mechanisms)
            apex = runner.job_expression(cfg, built).apex_frame
            images += render_frames(cfg, built, cfg.render, variant, [apex], YAWS)
            captions += [f"{emotion} ({cfg.mapping}), yaw {yaw:+d}" for yaw in YAWS]
        media.write_contact_sheet(
            args.out / f"emotions{suffix}.jpg",
            images,
            captions,
            columns=len(YAWS),
            max_width=full_width(len(YAWS), args.panel),
            title=f"emotion apexes x camera yaw, {args.mode}, {cfg.render.lighting} light, "
            f"{args.panel}x{args.panel}, {args.spp} spp",
        )
        print(f"wrote {args.out / f'emotions{suffix}.jpg'}")
    if "neutral" in wanted:
        cfg = styled(config.load(ROOT / "configs" / "happiness.yaml", overrides))
        built = rig.build(cfg)
        if np.any(runner.job_expression(cfg, built).au_values[0]):
            raise SystemExit(f"{cfg.source}: frame 1 is not the neutral face")
        images, captions = [], []
        for preset in config.LIGHTING:
            settings = dataclasses.replace(cfg.render, lighting=preset)
            images += render_frames(cfg, built, settings, variant, [0], YAWS)
            captions += [f"neutral, {preset}, yaw {yaw:+d}" for yaw in YAWS]
        media.write_contact_sheet(  # its rows are the presets: no --lighting suffix
            args.out / f"neutral{mode_suffix}.jpg",
            images,
            captions,
            columns=len(YAWS),
            max_width=full_width(len(YAWS), args.panel),
            title=f"neutral x lighting preset x camera yaw, {args.mode}, "
            f"{args.panel}x{args.panel}, {args.spp} spp",
        )
        print(f"wrote {args.out / f'neutral{mode_suffix}.jpg'}")
    if "atlas" in wanted:
        cfg = styled(config.load(ATLAS_CONFIG, overrides))
        built = rig.build(cfg)
        expr = runner.job_expression(cfg, built)
        images = render_frames(cfg, built, cfg.render, variant, range(cfg.n_frames))
        columns = 8
        media.write_contact_sheet(
            args.out / f"au_atlas{suffix}.jpg",
            images,
            list(expr.emotions),
            columns=columns,
            max_width=full_width(columns, args.panel),
            title=f"AU atlas: neutral, then each AU at E, {args.mode}, "
            f"{cfg.render.lighting} light, {args.panel}x{args.panel}, {args.spp} spp",
        )
        print(f"wrote {args.out / f'au_atlas{suffix}.jpg'}")
    if "identities" in wanted:
        people_sheets(args, styled, overrides, variant, suffix)
    if "people" in wanted:
        emotions_people(args, styled, overrides, variant, suffix)
    if "hair" in wanted:
        hair_sheets(args, styled, overrides, variant)


HAIR_COLOURS = {"black": (8.0, 0.1), "brown": (1.3, 0.35), "blond": (0.3, 0.25)}
"""Hair eumelanin and pheomelanin of the sheets' three colours."""
HAIR_WOMEN = ("buzz", "curly_short", "bob", "long_straight", "long_wavy", "afro", "ponytail")
"""Scalp styles the hair sheet shows on a woman (the others on a man)."""


def hair_sheets(args, styled, overrides, variant) -> None:
    """``hair.jpg``: each scalp style (columns) on a woman or a man, the colours in turn,
    at yaw -30, 0 and +30 (rows); ``beards.jpg``: the facial-hair styles on men."""
    cfg = styled(config.load(ROOT / "configs" / "happiness.yaml", overrides))
    base = rig.build(cfg)
    colours = list(HAIR_COLOURS.items())

    def groomed(params, k: int, grooming: Grooming):
        name, (eu, pheo) = colours[k % len(colours)]
        params = dataclasses.replace(params, hair_eumelanin=eu, hair_pheomelanin=pheo, hair_grey=0)
        built = hair.groomed(identity.apply(base, params), grooming, params)
        return built, name

    def sheet(name: str, looks: list, title: str) -> None:
        columns = [
            render_frames(cfg, built, cfg.render, variant, [0], PEOPLE_YAWS) for built, _ in looks
        ]
        images = [column[row] for row in range(len(PEOPLE_YAWS)) for column in columns]
        captions = [caption for _ in PEOPLE_YAWS for _, caption in looks]
        media.write_contact_sheet(
            args.out / name,
            images,
            captions,
            columns=len(looks),
            max_width=full_width(len(looks), args.panel),
            title=f"{title}, yaw {', '.join(map(str, PEOPLE_YAWS))} (rows), "
            f"{args.panel}x{args.panel}, {args.spp} spp",
        )
        print(f"wrote {args.out / name}")

    looks = []
    for k, style in enumerate(SCALP_STYLES):
        woman = style in HAIR_WOMEN
        params = person(500 + k, woman, 22.0 + 3.0 * k, ANCESTRIES[k % 3])
        built, colour = groomed(params, k, Grooming(hair=style, seed=k, brows="strands"))
        looks.append((built, f"{style}, {colour}, {'woman' if woman else 'man'}"))
    sheet("hair.jpg", looks, "the 12 strand scalp styles")
    looks = []
    for k, style in enumerate(("none", *BEARD_STYLES)):
        params = person(600 + k, False, 30.0 + 6.0 * k, ANCESTRIES[k % 3])
        grooming = Grooming(hair="crew_cut", seed=k, brows="strands", beard=style)
        built, colour = groomed(params, k, grooming)
        looks.append((built, f"{style}, {colour}"))
    sheet("beards.jpg", looks, "facial hair (crew cut, strand brows)")


def person(seed: int, woman: bool, age: float, ancestry: str) -> identity.IdentityParams:
    """A person of this sex, age and dominant ancestry; the rest drawn from ``seed``."""
    population = PeopleDistribution(
        female=1.0 if woman else 0.0,
        age_bins=((age, age + 1e-6, 1.0),),
        ancestry=tuple(1.0 if a == ancestry else 0.0 for a in ANCESTRIES),
    )
    return identity.from_seed(seed, None, population)


def caption(params: identity.IdentityParams) -> str:
    dominant = max(ANCESTRIES, key=lambda a: getattr(params, a))
    return f"{'woman' if params.sex < 0.5 else 'man'} {params.age:.0f} {dominant}"


def people_sheets(args, styled, overrides, variant, suffix: str) -> None:
    """``identities.jpg``: 24 people (12 women, 12 men, 20-80 years, three ancestries),
    neutral and smiling; ``ages.jpg``: one woman and one man at 20, 35, 50, 65 and 80;
    ``identity_fields.jpg``: the base head and each fine shape field at -1 and +1."""
    cfg = styled(config.load(ROOT / "configs" / "happiness.yaml", overrides))
    base = rig.build(cfg)
    odds = config.load(ROOT / "configs" / "examples" / "dataset_hair.yaml").dataset.people
    images, captions = [], []
    for k in range(24):
        params = person(100 + k, k % 2 == 0, 20.0 + 60.0 * (k // 2) / 11.0, ANCESTRIES[k % 3])
        groom = sampling.draw_grooming(odds, 100 + k, params)
        built = hair.groomed(identity.apply(base, params), groom, params)
        apex = runner.job_expression(cfg, built).apex_frame
        images += render_frames(cfg, built, cfg.render, variant, [0, apex])
        captions += [caption(params), "happiness apex"]
    media.write_contact_sheet(
        args.out / f"identities{suffix}.jpg",
        images,
        captions,
        columns=8,
        max_width=full_width(8, args.panel),
        title=f"24 people (12 women, 12 men, 20-80 years, three ancestries, hair drawn by sex "
        f"as in the example data set), neutral and happiness apex, {args.mode}, "
        f"{args.panel}x{args.panel}, {args.spp} spp",
    )
    print(f"wrote {args.out / f'identities{suffix}.jpg'}")
    images, captions = [], []
    for woman, seed in ((True, 300), (False, 301)):
        for age in AGES:
            params = person(seed, woman, age, "caucasian")
            images += render_frames(cfg, identity.apply(base, params), cfg.render, variant, [0])
            captions.append(caption(params))
    media.write_contact_sheet(
        args.out / f"ages{suffix}.jpg",
        images,
        captions,
        columns=len(AGES),
        max_width=full_width(len(AGES), args.panel),
        title=f"one woman and one man at {', '.join(f'{a:.0f}' for a in AGES)} years "
        f"(the same seed), neutral, {args.mode}, {args.panel}x{args.panel}, {args.spp} spp",
    )
    print(f"wrote {args.out / f'ages{suffix}.jpg'}")
    clay = dataclasses.replace(cfg.render, mode="clay")
    cases = [("base head", identity.BASE)] + [
        (f"{name} {value:+.0f}", dataclasses.replace(identity.BASE, **{name: value}))
        for name in identity.SHAPE_FIELDS
        for value in ((1.0,) if name == "sag" else (-1.0, 1.0))
    ]
    images = [
        render_frames(cfg, identity.apply(base, params), clay, variant, [0])[0]
        for _, params in cases
    ]
    media.write_contact_sheet(
        args.out / "identity_fields.jpg",
        images,
        [name for name, _ in cases],
        columns=7,
        max_width=full_width(7, args.panel),
        title=f"fine shape fields at -1 and +1 (sag at 1), neutral, clay, "
        f"{args.panel}x{args.panel}, {args.spp} spp",
    )
    print(f"wrote {args.out / 'identity_fields.jpg'}")


def emotions_people(args, styled, overrides, variant, suffix: str) -> None:
    """``emotions_people.jpg``: the seven emotion configs' apexes on six people (a woman
    and a man of each ancestry, 25-60 years) at yaw -30, 0 and +30."""
    cast = [
        person(400 + k, k % 2 == 0, (25.0, 32.0, 39.0, 46.0, 53.0, 60.0)[k], ANCESTRIES[k // 2])
        for k in range(6)
    ]
    images, captions = [], []
    for emotion in EMOTIONS:
        cfg = styled(config.load(ROOT / "configs" / f"{emotion}.yaml", overrides))
        base = rig.build(cfg)
        for params in cast:
            built = identity.apply(base, params)
            apex = runner.job_expression(cfg, built).apex_frame
            images += render_frames(cfg, built, cfg.render, variant, [apex], PEOPLE_YAWS)
            captions += [f"{emotion} {caption(params)}", "", ""]
    columns = 3 * 6
    media.write_contact_sheet(
        args.out / f"emotions_people{suffix}.jpg",
        images,
        captions,
        columns=columns,
        max_width=full_width(columns, args.panel),
        title=f"seven emotion apexes on six people at yaw -30, 0, +30, {args.mode}, "
        f"{args.panel}x{args.panel}, {args.spp} spp",
    )
    print(f"wrote {args.out / f'emotions_people{suffix}.jpg'}")


if __name__ == "__main__":
    main()

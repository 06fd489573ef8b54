"""``run-pipeline``: the command line (a job, ``serve``, ``finalize`` and ``export``) and
the progress display, a thin layer over ``pipeline.api`` and ``pipeline.export``. What
each error prints and the exit codes are ``console``'s.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import textwrap
import time
from collections.abc import Callable, Iterator, Sequence

from pipeline import __version__
from pipeline.app.console import LOG, exit_status, resolution, route_log, say

PLAIN_PROGRESS_SECONDS = 10.0
"""Without a terminal, a progress line at most this often (and one for the last frame)."""
COMMANDS = {
    "serve": "author an expression live in the browser (see --help there)",
    "finalize": "write the manifest, labels and previews of a job whose shards (--shard) "
    "are all rendered; pass the shards' options",
    "export": "write a rendered data set as a Hugging Face dataset (hf), WebDataset shards "
    "or COCO keypoint JSON under DIR/<job>-<format>/",
}
"""Subcommands and what they do; any other first argument is a job's config."""
HELP_COLUMNS = 78
"""Width of the main help's description and command table (argparse wraps the rest)."""
SERVE_PORT = 8750
SERVE_RESOLUTION = (256, 256)
"""``run-pipeline serve``'s default port and live image size."""


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _shard(text: str):
    from pipeline.jobs import shards

    try:
        return shards.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parser() -> argparse.ArgumentParser:
    """``run-pipeline CONFIG [options]``: render a job (the subcommands are ``commands``)."""
    p = argparse.ArgumentParser(
        prog="run-pipeline",
        description=textwrap.fill(
            "Render a facial-expression job: deform the head with Dr.Jit, render each frame "
            "with Mitsuba 3, write JPG + EXR frames and a manifest under OUTPUT/<job>/.",
            HELP_COLUMNS,
        ),
        epilog=_epilog(),
        formatter_class=argparse.RawDescriptionHelpFormatter,  # the epilog's columns
    )
    _job_arguments(p)
    return p


def _epilog() -> str:
    """The subcommands, one a row, then how re-runs behave and an example."""
    usages = {
        name: f"  run-pipeline {name} {'JOB_DIR' if name == 'export' else 'CONFIG'} [options]"
        for name in COMMANDS
    }
    column = 2 + max(map(len, usages.values()))
    rows = []
    for name, summary in COMMANDS.items():
        lines = textwrap.wrap(summary, HELP_COLUMNS - column)
        rows += [usages[name].ljust(column) + lines[0], *(" " * column + s for s in lines[1:])]
    return "\n".join(
        [
            "commands:",
            *rows,
            "",
            "Re-running a job skips frames whose inputs did not change. Example:",
            "  run-pipeline configs/happiness.yaml --frames 1-4 --resolution 256x256",
        ]
    )


def commands() -> argparse.ArgumentParser:
    """``run-pipeline serve|finalize|export ...``, as subparsers; each sets ``parser`` to
    its own parser (for its usage errors)."""
    p = argparse.ArgumentParser(prog="run-pipeline")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)
    serve = sub.add_parser(
        "serve",
        help=COMMANDS["serve"],
        description="Author an expression live: a local web page with AU sliders, emotion "
        "presets, the seed's zones and keys, camera and lighting; the websocket /ws is "
        "also an API (see docs/live.md).",
    )
    _serve_arguments(serve)
    finalize = sub.add_parser(
        "finalize",
        help=COMMANDS["finalize"],
        description=COMMANDS["finalize"].capitalize() + ".",
    )
    _job_arguments(finalize)
    export = sub.add_parser(
        "export",
        help=COMMANDS["export"],
        description="Write the data set rendered in JOB_DIR (run-pipeline of a config with a "
        "dataset: section) in a format training code reads; labels the format has no field "
        "for go into a side field (see docs/python.md).",
    )
    _export_arguments(export)
    for command in (serve, finalize, export):
        command.set_defaults(parser=command)
    return p


def _job_arguments(p: argparse.ArgumentParser) -> None:
    """A job's config and options: ``run-pipeline``'s and ``run-pipeline finalize``'s."""
    p.add_argument("config", nargs="?", help="job config (YAML), e.g. configs/happiness.yaml")
    p.add_argument(
        "--list-aus",
        action="store_true",
        help="print the FACS Action Unit catalogue (numbers, sides, channels) and exit",
    )
    p.add_argument(
        "--print-schema",
        action="store_true",
        help="print the config's JSON Schema (for editors: yaml-language-server) and exit",
    )
    _render_arguments(p)
    _output_arguments(p)
    _executor_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", help="show tracebacks for errors")
    p.add_argument("--version", action="version", version=f"mimika {__version__}")


def _render_arguments(p: argparse.ArgumentParser) -> None:
    from pipeline import config  # stdlib only at import: --help stays fast

    p.add_argument(
        "--output",
        metavar="DIR",
        help="output root; the job writes to DIR/<job>/ (default: ./outputs or outputs.root)",
    )
    p.add_argument(
        "--frames",
        metavar="SPEC",
        help="1-based frames to render: '1-24', '1,5,9', '10-' (default: all)",
    )
    p.add_argument(
        "--resolution",
        metavar="WxH",
        type=resolution,
        help="image size in pixels, e.g. 256x256 (default: render.resolution)",
    )
    p.add_argument(
        "--quality",
        choices=tuple(config.QUALITY_PRESETS),
        help="sampling preset by error target: "
        + " or ".join(
            f"{name} ({preset['spp']} spp + denoise, RMSE <= {config.QUALITY_TARGETS[name]})"
            for name, preset in config.QUALITY_PRESETS.items()
        )
        + "; --spp overrides its spp",
    )
    p.add_argument(
        "--spp",
        type=_positive,
        metavar="N",
        help="samples per pixel (default: render.spp; multijitter rounds up to a square)",
    )
    p.add_argument(
        "--variant",
        choices=("auto", "llvm", "cuda", "scalar"),
        help="Mitsuba/Dr.Jit backend; auto picks CUDA, then LLVM, then scalar",
    )
    p.add_argument(
        "--mode",
        choices=("textured", "clay", "wireframe", "zones"),
        help="render mode: textured skin (default), grey clay, mesh edges over clay, "
        "or each zone/muscle as a colour",
    )
    p.add_argument(
        "--denoise",
        action="store_true",
        help="denoise each frame with Intel Open Image Denoise (albedo + normal guided)",
    )


def _output_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--export-meshes",
        action="store_true",
        help="also write each posed skin mesh as meshes/<job>.NNNN.ply",
    )
    p.add_argument(
        "--export-arkit",
        action="store_true",
        help="also write the job's per-frame ARKit blendshape weights as a Live Link Face-style "
        "CSV, OUTPUT/<job>/<job>.arkit.csv (with --dry-run: only that file)",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="validate the config, build the rig, print the plan; render nothing",
    )
    p.add_argument(
        "--no-cache",
        action="store_true",
        help="derive the rig anew and leave the rig cache (~/.cache/mimika) alone; the same "
        "as MIMIKA_CACHE=0",
    )


def _executor_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--shard",
        metavar="I/N",
        type=_shard,
        help="render only shard I of N (1-based): the I-th of N contiguous blocks of the "
        "selected frames or samples; the shard that completes the job finalizes it",
    )
    p.add_argument(
        "--executor",
        choices=("local", "ray"),
        help="render in this process (local, default) or on Ray workers that each build "
        "the scene once (needs the distributed extra)",
    )
    p.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="join this Ray cluster (ray://HEAD:10001 or HEAD:6379) instead of starting a "
        "local one; implies --executor ray",
    )
    p.add_argument(
        "--workers",
        type=_positive,
        metavar="N",
        help="Ray workers (default: the cluster's CPUs divided by --worker-cpus)",
    )
    p.add_argument(
        "--worker-cpus",
        type=_positive,
        metavar="N",
        help="CPUs, and render threads, per Ray worker (default: 2)",
    )


def _serve_arguments(p: argparse.ArgumentParser) -> None:
    from pipeline import config

    width, height = SERVE_RESOLUTION
    p.add_argument("config", help="starting config (YAML), e.g. configs/happiness.yaml")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument(
        "--port",
        type=int,
        default=SERVE_PORT,
        help=f"port (default {SERVE_PORT}; 0 picks a free one)",
    )
    p.add_argument(
        "--resolution",
        type=resolution,
        default=SERVE_RESOLUTION,
        metavar="WxH",
        help=f"live image size (default {width}x{height})",
    )
    p.add_argument(
        "--output",
        metavar="DIR",
        help="output root; files go to DIR/<job>/live/ (default: the config's)",
    )
    p.add_argument("--variant", choices=config.VARIANTS, help="Mitsuba/Dr.Jit backend")
    p.add_argument("--debug", action="store_true", help="show tracebacks for errors")


def _export_arguments(p: argparse.ArgumentParser) -> None:
    from pipeline import export

    p.add_argument(
        "job_dir", metavar="JOB_DIR", help="a data set's job folder, e.g. outputs/dataset"
    )
    p.add_argument("--format", required=True, choices=export.FORMATS, help="what to write")
    p.add_argument(
        "--output",
        metavar="DIR",
        help="writes DIR/<job>-<format>/ (default: the folder JOB_DIR is in)",
    )
    p.add_argument(
        "--shard-samples",
        type=_positive,
        default=export.SHARD_SAMPLES,
        metavar="N",
        help=f"webdataset: samples per tar shard (default {export.SHARD_SAMPLES})",
    )
    p.add_argument("--debug", action="store_true", help="show tracebacks for errors")


def _overrides(args: argparse.Namespace) -> dict:
    keys = ("output", "frames", "resolution", "spp", "variant", "mode", "quality")
    out = {k: getattr(args, k) for k in keys if getattr(args, k) is not None}
    if args.denoise:
        out["denoise"] = True
    if args.export_meshes:
        out["export_meshes"] = True
    return out


def _terminal_columns() -> int:
    """Width of the terminal stderr is, 0 when it is none (or reports no size)."""
    try:
        return os.get_terminal_size(sys.stderr.fileno()).columns if sys.stderr.isatty() else 0
    except (OSError, ValueError):
        return 0


def _progress_factory(quiet: bool):
    """One progress line: a tqdm bar on a terminal; otherwise (a log file, a pipe) plain
    lines, since a bar's carriage returns would run together there."""
    if quiet:
        return None

    def factory(total: int):
        started = time.perf_counter()
        if not _terminal_columns():
            last = [started]

            def plain(done: int, index: int) -> None:
                now = time.perf_counter()
                if done < total and now - last[0] < PLAIN_PROGRESS_SECONDS:
                    return
                last[0] = now
                each = (now - started) / done
                LOG.info(
                    f"{done}/{total} frames (last: frame {index + 1}), {each:.1f} s/frame, "
                    f"{each * (total - done):.0f} s left"
                )

            return plain

        from tqdm import tqdm

        bar = tqdm(
            total=total,
            unit="frame",
            dynamic_ncols=True,
            file=sys.stderr,
            bar_format="{percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} frames "
            "[{elapsed}<{remaining}, {rate_fmt}]{postfix}",
        )

        def tick(done: int, index: int) -> None:
            bar.set_postfix_str(f"last: frame {index + 1}", refresh=False)
            bar.update(done - bar.n)
            if done == total:
                bar.close()

        return tick

    return factory


@contextlib.contextmanager
def _stop_on_interrupt() -> Iterator[Callable[[], bool]]:
    """While rendering, Ctrl-C (SIGINT) or SIGTERM asks the run to stop after the frame
    in flight, whose result is then thrown away; a second Ctrl-C stops at once. The
    flag does not depend on Python seeing a KeyboardInterrupt: Mitsuba installs its own
    SIGINT handler during a render, cuts the render short and only then chains to ours."""
    requested = []

    def handler(signum, frame):
        if requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        requested.append(signum)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield lambda: bool(requested)
    finally:
        for s, old in previous.items():
            signal.signal(s, old)


def _export_arkit(cfg, summary) -> None:
    """``--export-arkit``: the run's AUs as blendshape weights, ``<job>.arkit.csv``."""
    from pipeline import files
    from pipeline.motion import arkit, timeline

    expr = summary.expression
    if expr is None:  # a data set samples a face per image: no timeline to export
        LOG.warning(f"{cfg.job}: --export-arkit: a dataset job has no timeline, nothing written")
        return
    path = files.inside(summary.job_dir, f"{cfg.job}.arkit.csv")
    times = timeline.frame_times(len(expr.au_values), cfg.fps)
    files.write_bytes(path, arkit.export_csv(times, expr.au_keys, expr.au_values).encode())
    LOG.info(f"{cfg.job}: ARKit blendshapes of {len(times)} frame(s) -> {path}")


def _executor(cli: argparse.ArgumentParser, args: argparse.Namespace):
    """The Ray executor the flags ask for, or None for the in-process loop."""
    if args.ray_address is not None and args.executor == "local":
        cli.error("--ray-address needs --executor ray (or no --executor)")
    if args.executor != "ray" and args.ray_address is None:
        for flag, value in (("--workers", args.workers), ("--worker-cpus", args.worker_cpus)):
            if value is not None:
                cli.error(f"{flag} needs --executor ray")
        return None
    from pipeline.jobs import ray_executor

    return ray_executor.RayExecutor(
        address=args.ray_address, workers=args.workers, worker_cpus=args.worker_cpus or 2
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``run-pipeline ...``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] and argv[0] in COMMANDS:
        args, unknown = commands().parse_known_args(argv)
        cli = args.parser
        if unknown:  # said as the subcommand's error, with its usage
            cli.error(f"unrecognized arguments: {' '.join(unknown)}")
    else:
        cli = parser()
        args = cli.parse_args(argv)
        args.command = None
    if args.command == "serve":
        return _serve(cli, args)
    if args.command == "export":
        return _export(args)
    return _job(cli, args)


def _serve(cli: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """``run-pipeline serve``: live authoring (``pipeline/app/serve.py``)."""
    if not 0 <= args.port <= 65535:
        cli.error(f"--port {args.port} is not a port number")
    from pipeline.app import serve

    return serve.main(
        args.config,
        host=args.host,
        port=args.port,
        resolution=args.resolution,
        output=args.output,
        variant=args.variant,
        debug=args.debug,
    )


def _export(args: argparse.Namespace) -> int:
    """``run-pipeline export``: a data set in another format (``pipeline/export/``)."""
    from pipeline import export
    from pipeline.errors import OutputError

    route_log(args.debug)
    started = time.perf_counter()
    output = (
        args.output if args.output is not None else os.path.dirname(os.path.abspath(args.job_dir))
    )
    try:
        if not os.path.isdir(args.job_dir):
            raise OutputError(f"{args.job_dir}: no such folder (expected a data set's job folder)")
        target = export.export(args.job_dir, args.format, output, args.shard_samples)
    except (KeyboardInterrupt, Exception) as exc:
        return exit_status(exc, args.debug)
    seconds = time.perf_counter() - started
    say(f"exported {args.job_dir} as {args.format} in {seconds:.1f} s -> {target}")
    return 0


def _job(cli: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """A job (``run-pipeline CONFIG``) or its finalizing (``run-pipeline finalize``)."""
    executor = _executor(cli, args)
    if args.list_aus:
        from pipeline.motion import facs

        with contextlib.suppress(BrokenPipeError):  # e.g. piped into head
            print(facs.catalogue_text())
        return 0
    if args.print_schema:
        import json

        from pipeline.config import json_schema

        with contextlib.suppress(BrokenPipeError):
            print(json.dumps(json_schema(), indent=2))
        return 0
    if args.config is None:
        cli.error("the config argument is required (or use --list-aus)")
    from pipeline import api, jit

    if args.no_cache:  # through the environment, so that workers this run starts see it too
        os.environ["MIMIKA_CACHE"] = "0"
    jit.prepare_llvm()
    route_log(args.debug)
    started = time.perf_counter()
    cfg = None
    try:
        cfg = api.load_config(args.config, _overrides(args))
        for name in jit.NATIVE_MODULES:  # a bare root lacks their shared libraries: one line
            if args.dry_run and name in jit.PROBE_LIBRARIES:  # checked, not loaded
                jit.probe_native(name)
            else:
                jit.import_native(name)
        if not args.dry_run:  # a dry run starts no Mitsuba, so it has no log to route
            jit.route_mitsuba_log(debug=args.debug)
        if args.command == "finalize":
            api.Job(cfg).finalize(log=LOG.info)
            return 0
        summary = _run(cfg, args, executor)
    except (KeyboardInterrupt, Exception) as exc:
        return exit_status(exc, args.debug, cfg.files if cfg is not None else ())
    finally:
        if executor is not None:  # Ray workers of a run that failed before it rendered
            executor.close()
    if not args.dry_run:
        say(
            f"{cfg.job}: rendered {len(summary.rendered)} frame(s), skipped "
            f"{len(summary.skipped)} already done, in {time.perf_counter() - started:.1f} s "
            f"({summary.variant}) -> {summary.job_dir}"
        )
    return 0


def _run(cfg, args: argparse.Namespace, executor):
    """Render the job the arguments ask for; returns the runner's summary."""
    from pipeline import api

    with _stop_on_interrupt() as stop_requested:
        summary = api.Job(cfg).run(
            dry_run=args.dry_run,
            progress=_progress_factory(args.quiet),
            log=LOG.info,
            stop_requested=stop_requested,
            shard=args.shard,
            executor=executor,
        )
    if args.export_arkit:
        _export_arkit(cfg, summary)
    return summary


if __name__ == "__main__":
    sys.exit(main())

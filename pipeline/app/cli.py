"""``run-pipeline``: argument parsing, progress display, one-line errors and exit codes.

Exit codes: 0 success, 2 config error, 3 asset error, 4 render error,
5 output error, 130 interrupted (Ctrl-C or SIGTERM; finished frames stay valid, a re-run
resumes), 1 anything unexpected (the traceback only with ``--debug``).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence

from pipeline import __version__
from pipeline.errors import ConfigError, MimikaError, exit_code

EXIT_INTERRUPTED = 130
LOG = logging.getLogger("pipeline")
"""The pipeline's logger; Mitsuba's log arrives as its child ``pipeline.mitsuba``."""
PLAIN_PROGRESS_SECONDS = 10.0
"""Without a terminal, a progress line at most this often (and one for the last frame)."""


def _resolution(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH such as 512x512, got {text!r}") from None
    return width, height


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
    from pipeline import config  # stdlib only at import: --help stays fast

    p = argparse.ArgumentParser(
        prog="run-pipeline",
        description="Render a facial-expression job: deform the head with Dr.Jit, render each "
        "frame with Mitsuba 3, write JPG + EXR frames and a manifest under OUTPUT/<job>/.",
        epilog="Re-running a job skips frames whose inputs did not change. "
        "Example: run-pipeline configs/happiness.yaml --frames 1-4 --resolution 256x256. "
        "Live authoring in the browser: run-pipeline serve CONFIG (see --help there). "
        "run-pipeline finalize CONFIG [options] writes the manifest, labels and previews of "
        "a job whose shards (--shard) are all rendered; pass the shards' options.",
    )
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
    p.add_argument(
        "--output",
        metavar="DIR",
        help="output root; the job writes to DIR/<job>/ (default: ./outputs or writers.root)",
    )
    p.add_argument(
        "--frames",
        metavar="SPEC",
        help="1-based frames to render: '1-24', '1,5,9', '10-' (default: all)",
    )
    p.add_argument(
        "--resolution",
        metavar="WxH",
        type=_resolution,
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
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", help="show tracebacks for errors")
    p.add_argument("--version", action="version", version=f"mimika {__version__}")
    return p


def _overrides(args: argparse.Namespace) -> dict:
    keys = ("output", "frames", "resolution", "spp", "variant", "mode", "quality")
    out = {k: getattr(args, k) for k in keys if getattr(args, k) is not None}
    if args.denoise:
        out["denoise"] = True
    if args.export_meshes:
        out["export_meshes"] = True
    return out


class _ConsoleHandler(logging.Handler):
    """Each record as one ``run-pipeline: ...`` line on stderr, written above a live
    progress bar (tqdm clears and redraws it) instead of into it."""

    PREFIX = {logging.DEBUG: "debug: ", logging.WARNING: "warning: ", logging.ERROR: "error: "}

    def emit(self, record: logging.LogRecord) -> None:
        try:
            from tqdm import tqdm

            prefix = self.PREFIX.get(record.levelno, "")
            tqdm.write(f"run-pipeline: {prefix}{record.getMessage()}", file=sys.stderr)
        except Exception:
            self.handleError(record)


def _console(debug: bool) -> None:
    """Route the pipeline's log (and, once loaded, Mitsuba's) to stderr, one line each."""
    LOG.handlers[:] = [_ConsoleHandler()]  # main() may run several times in one process
    LOG.setLevel(logging.DEBUG if debug else logging.INFO)
    LOG.propagate = False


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
    from pipeline.motion import arkit, timeline
    from pipeline import files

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
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["serve"]:  # `run-pipeline serve CONFIG`: live authoring (pipeline/app/serve.py)
        from pipeline.app import serve

        return serve.main(argv[1:])
    finalizing = argv[:1] == ["finalize"]  # `run-pipeline finalize CONFIG [options]`
    cli = parser()
    if finalizing:
        argv, cli.prog = argv[1:], "run-pipeline finalize"
    args = cli.parse_args(argv)
    executor = _executor(cli, args)
    if args.list_aus:
        from pipeline.motion import facs

        try:
            print(facs.catalogue_text())
        except BrokenPipeError:  # e.g. piped into head
            pass
        return 0
    if args.print_schema:
        import json

        from pipeline.config import json_schema

        with contextlib.suppress(BrokenPipeError):
            print(json.dumps(json_schema(), indent=2))
        return 0
    if args.config is None:
        cli.error("the config argument is required (or use --list-aus)")
    from pipeline import config as config_module
    from pipeline import jit

    jit.prepare_llvm()
    _console(args.debug)
    started = time.perf_counter()
    cfg = None
    try:
        cfg = config_module.load(args.config, _overrides(args))
        for name in jit.NATIVE_MODULES:  # a bare root lacks their shared libraries: one line
            jit.import_native(name)
        jit.route_mitsuba_log(debug=args.debug)
        from pipeline.jobs import runner

        if finalizing:
            runner.finalize(cfg, log=LOG.info)
            return 0
        with _stop_on_interrupt() as stop_requested:
            summary = runner.run(
                cfg,
                dry_run=args.dry_run,
                progress=_progress_factory(args.quiet),
                log=LOG.info,
                stop_requested=stop_requested,
                shard=args.shard,
                executor=executor,
            )
        if args.export_arkit:
            _export_arkit(cfg, summary)
    except KeyboardInterrupt:
        print(
            "run-pipeline: interrupted; finished frames are kept, run again to resume",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    except ConfigError as exc:
        for problem in exc.problems:
            print(f"run-pipeline: {problem}", file=sys.stderr)
        return exc.exit_code
    except MimikaError as exc:
        if args.debug:
            raise
        print(f"run-pipeline: {exc}", file=sys.stderr)
        return exit_code(exc, cfg.files if cfg is not None else ())
    except Exception as exc:  # a bug or a library failure: one line unless --debug
        if args.debug:
            raise
        print(
            f"run-pipeline: unexpected {type(exc).__name__}: {exc} (use --debug for details)",
            file=sys.stderr,
        )
        return 1
    finally:
        if executor is not None:  # Ray workers of a run that failed before it rendered
            executor.close()
    if not args.dry_run:
        elapsed = time.perf_counter() - started
        print(
            f"run-pipeline: {cfg.job}: rendered {len(summary.rendered)} frame(s), skipped "
            f"{len(summary.skipped)} already done, in {elapsed:.1f} s ({summary.variant}) "
            f"-> {summary.job_dir}",
            file=sys.stderr,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

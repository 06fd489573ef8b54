"""What ``run-pipeline`` and its subcommands show on stderr: log lines, one-line errors,
and the exit codes they end with.

Exit codes: 0 success, 2 config error, 3 asset error, 4 render error, 5 output error,
130 interrupted, 1 anything unexpected (the traceback only with ``--debug``).
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Collection

from pipeline.errors import ConfigError, MimikaError, exit_code

EXIT_INTERRUPTED = 130
LOG = logging.getLogger("pipeline")
"""The pipeline's logger; Mitsuba's log arrives as its child ``pipeline.mitsuba``."""


def say(line: str) -> None:
    """One ``run-pipeline: ...`` line on stderr."""
    print(f"run-pipeline: {line}", file=sys.stderr, flush=True)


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


def route_log(debug: bool) -> None:
    """Route the pipeline's log (and, once loaded, Mitsuba's) to stderr, one line each."""
    LOG.handlers[:] = [_ConsoleHandler()]  # a command may run several times in one process
    LOG.setLevel(logging.DEBUG if debug else logging.INFO)
    LOG.propagate = False


def resolution(text: str) -> tuple[int, int]:
    """``WxH`` as ``(width, height)``: an argparse type."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH such as 512x512, got {text!r}") from None
    return width, height


def exit_status(
    error: Exception | KeyboardInterrupt, debug: bool, config_files: Collection[str] = ()
) -> int:
    """Report ``error`` on stderr and return the exit code it ends the command with.

    Ctrl-C: one line, 130. A ``ConfigError``: each problem on its own line, 2. Another
    ``MimikaError``: one line, ``errors.exit_code`` (``config_files`` are the job's
    config files). Anything else: one line, 1. With ``debug`` all but the first two are
    raised again, for their tracebacks.
    """
    if isinstance(error, KeyboardInterrupt):
        say("interrupted; finished frames are kept, run again to resume")
        return EXIT_INTERRUPTED
    if isinstance(error, ConfigError):
        for problem in error.problems:
            say(problem)
        return error.exit_code
    if debug:
        raise error
    if isinstance(error, MimikaError):
        say(str(error))
        return exit_code(error, config_files)
    say(f"unexpected {type(error).__name__}: {error} (use --debug for details)")
    return 1

"""Load the native modules cleanly and pick a working Dr.Jit backend before the first
kernel runs; route Mitsuba's log into the pipeline's.

Dr.Jit's LLVM backend loads a system libLLVM at import time. On Debian 12 the
image may ship libLLVM 14 (rejected by Dr.Jit) and 15 (crashes inside LLVM's
instruction selection), so ``prepare_llvm`` points ``DRJIT_LIBLLVM_PATH`` at the
newest libLLVM >= 16 it finds *before* drjit is imported, and ``backend`` checks
the version that was really loaded and fails with a clear message otherwise.

The wheels also need shared libraries that slim Debian/Ubuntu images lack (Dr.Jit
links ``libatomic.so.1``). ``import_native`` turns a failed import of such a module
into one ``RenderError`` line naming the missing library, its Debian package and the
command that installs it, instead of the loader's message or Dr.Jit's follow-on
``NameError``. ``route_mitsuba_log`` sends Mitsuba's log lines to the ``pipeline.mitsuba``
logger, so the CLI prints them as its own lines, not into its progress bar.
"""

from __future__ import annotations

import ast
import atexit
import ctypes
import glob
import importlib
import importlib.metadata
import importlib.util
import logging
import os
import re
import sys
from pathlib import Path
from types import ModuleType

from pipeline.errors import RenderError

MIN_LLVM = 16
LIB_GLOBS = (
    "/usr/lib/x86_64-linux-gnu/libLLVM*.so*",
    "/usr/lib/aarch64-linux-gnu/libLLVM*.so*",
    "/usr/lib/llvm-*/lib/libLLVM*.so*",
    "/usr/local/lib/libLLVM*.so*",
)
INSTALL_HINT = "install it with 'apt-get install libllvm19' or set DRJIT_LIBLLVM_PATH"
SETUP_COMMAND = "bash scripts/setup.sh"
NATIVE_MODULES = ("drjit", "mitsuba", "OpenEXR")
"""Modules with native code every render needs; the CLI imports them up front."""
DEBIAN_PACKAGES = {
    "libatomic.so.1": "libatomic1",
    "libgomp.so.1": "libgomp1",
    "libstdc++.so.6": "libstdc++6",
    "libgcc_s.so.1": "libgcc-s1",
    "libz.so.1": "zlib1g",
    "libexpat.so.1": "libexpat1",
}
"""Debian/Ubuntu package of shared libraries the native wheels may miss on a bare root
(of these, ``scripts/setup.sh`` installs what the wheels need: libatomic1)."""
_MISSING = re.compile(r"([\w.+-]+\.so[\w.]*): cannot open shared object file")


def find_libllvm() -> str | None:
    """Newest system libLLVM with major version >= ``MIN_LLVM``, or None."""
    best: tuple[int, str] | None = None
    for pattern in LIB_GLOBS:
        for path in glob.glob(pattern):
            match = re.search(r"libLLVM[-.]?(\d+)", os.path.basename(path))
            if (
                match
                and int(match.group(1)) >= MIN_LLVM
                and (best is None or int(match.group(1)) > best[0])
            ):
                best = (int(match.group(1)), path)
    return best[1] if best else None


def prepare_llvm() -> None:
    """Set ``DRJIT_LIBLLVM_PATH`` to a good libLLVM unless the user already chose one."""
    if "drjit" in sys.modules or os.environ.get("DRJIT_LIBLLVM_PATH"):
        return
    path = find_libllvm()
    if path:
        os.environ["DRJIT_LIBLLVM_PATH"] = path


def missing_library(error: BaseException, package: str | None = None) -> str | None:
    """The shared library whose absence made an import fail, or None.

    Looks through the exception chain for the loader's ``cannot open shared object
    file`` message (Dr.Jit replaces it by a ``NameError``, keeping it as the context),
    then, if given the package name, loads each of its bundled ``.so`` files to ask
    the loader directly.
    """
    seen: set[int] = set()
    exc: BaseException | None = error
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        match = _MISSING.search(str(exc))
        if match:
            return match.group(1)
        exc = exc.__cause__ or exc.__context__
    spec = importlib.util.find_spec(package) if package else None
    if spec is None or not spec.submodule_search_locations:
        return None
    for folder in spec.submodule_search_locations:
        for path in sorted(Path(folder).glob("*.so*")):
            try:
                ctypes.CDLL(str(path))
            except OSError as exc:
                match = _MISSING.search(str(exc))
                if match:
                    return match.group(1)
    return None


def import_failure(name: str, error: BaseException) -> str:
    """One line saying why ``import name`` failed and which command fixes it."""
    if isinstance(error, ModuleNotFoundError) and error.name == name:
        return (
            f"the Python package '{name}' is not installed in {sys.prefix}; "
            f"run '{SETUP_COMMAND}' (or 'pip install .')"
        )
    try:
        library = missing_library(error, name)
    except (ImportError, ValueError):  # find_spec re-runs a broken package's parent
        library = None
    if library:
        package = DEBIAN_PACKAGES.get(library)
        fix = (
            f"'apt-get install {package}' or '{SETUP_COMMAND}'"
            if package
            else (f"'{SETUP_COMMAND}', or install the Debian package that provides it")
        )
        return f"cannot load {name}: the shared library {library} is missing; install it with {fix}"
    reason = " ".join(str(error).split()) or type(error).__name__
    return f"cannot load {name}: {reason[:200]}; reinstall it with '{SETUP_COMMAND}'"


def import_native(name: str) -> ModuleType:
    """``import name`` for a module with native code (drjit, mitsuba, OpenEXR, pyoidn),
    after ``prepare_llvm``. Raises ``RenderError`` with ``import_failure``'s line."""
    prepare_llvm()
    try:
        return importlib.import_module(name)
    except (ImportError, NameError, OSError) as exc:
        raise RenderError(import_failure(name, exc)) from None


PROBE_LIBRARIES = {"mitsuba": "libmitsuba.so", "OpenEXR": None}
"""Modules ``probe_native`` checks without importing them, and the shared library it loads
for each (None: the extension module's own file): a dry run renders nothing, and importing
Mitsuba and OpenEXR costs it a quarter of a second."""


def probe_native(name: str) -> None:
    """Check that ``import name`` would find the module and its native code, without
    importing it: the package is installed and its shared library
    (``PROBE_LIBRARIES``) loads. Raises ``RenderError`` with ``import_failure``'s line,
    as ``import_native`` would."""
    if name in sys.modules:  # imported already, so it loads
        return
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError) as exc:
        raise RenderError(import_failure(name, exc)) from None
    if spec is None or spec.origin is None:
        missing = ModuleNotFoundError(f"No module named '{name}'", name=name)
        raise RenderError(import_failure(name, missing))
    library = PROBE_LIBRARIES.get(name)
    path = Path(spec.origin) if library is None else Path(spec.origin).parent / library
    try:
        ctypes.CDLL(str(path))
    except OSError as exc:
        raise RenderError(import_failure(name, exc)) from None


def mitsuba_variants() -> tuple[str, ...]:
    """The Mitsuba variants installed, without importing Mitsuba: those its build lists
    (``mitsuba/config.py``'s ``MI_VARIANTS``) whose extension module is present. Empty
    when Mitsuba is not installed."""
    loaded = sys.modules.get("mitsuba")
    if loaded is not None:  # imported: its own list costs nothing now, and the module that
        return tuple(loaded.variants())  # replaced the package has no folder to read
    spec = importlib.util.find_spec("mitsuba")
    if spec is None or not spec.submodule_search_locations:
        return ()
    folder = Path(next(iter(spec.submodule_search_locations)))
    try:
        text = (folder / "config.py").read_text()
    except OSError:
        return ()
    match = re.search(r"^MI_VARIANTS\s*=\s*(\[.*?\])", text, re.MULTILINE | re.DOTALL)
    listed = ast.literal_eval(match.group(1)) if match else []
    return tuple(v for v in listed if any(folder.glob(f"{v}.*.so")))


MITSUBA_LOG = logging.getLogger("pipeline.mitsuba")
REPORTED_BY_US = ("Sample count rounded up",)
"""Mitsuba warnings the pipeline reports itself, once, in its own words (render.py);
Mitsuba repeats this one on every render call."""
_routed: list = []  # the appender and formatter must outlive the call that installs them


def route_mitsuba_log(debug: bool = False) -> None:
    """Send Mitsuba's log to ``MITSUBA_LOG`` instead of its own coloured stdout lines:
    Warn and Error keep their level, Info and below become DEBUG (its Info lines are
    timings such as "Embree ready"). Mitsuba is asked for Info only when ``debug``."""
    mi = import_native("mitsuba")
    levels = {mi.LogLevel.Warn: logging.WARNING, mi.LogLevel.Error: logging.ERROR}

    class Formatter(mi.Formatter):
        def format(self, level, cname, fname, line, msg):
            return f"[{cname}] {msg}" if cname else msg

    class Appender(mi.Appender):
        def append(self, level, text):
            quiet = any(part in text for part in REPORTED_BY_US)
            MITSUBA_LOG.log(logging.DEBUG if quiet else levels.get(level, logging.DEBUG), text)

        def log_progress(self, progress, name, formatted, eta, ptr=None):
            pass  # the CLI draws its own progress line

    logger = mi.logger()
    if not _routed:
        _routed.extend((Appender(), Formatter()))
        atexit.register(logger.clear_appenders)  # no call into Python after shutdown
    logger.clear_appenders()
    logger.add_appender(_routed[0])
    logger.set_formatter(_routed[1])
    logger.set_log_level(mi.LogLevel.Info if debug else mi.LogLevel.Warn)


def backend(prefer_cuda: bool = True) -> ModuleType:
    """The Dr.Jit array namespace to run kernels on: ``drjit.cuda`` if present and
    preferred, else ``drjit.llvm``. Raises ``RenderError`` if neither works."""
    dr = import_native("drjit")

    if prefer_cuda and dr.has_backend(dr.JitBackend.CUDA):
        import drjit.cuda

        return drjit.cuda
    if dr.has_backend(dr.JitBackend.LLVM):
        version = dr.detail.llvm_version()
        if version[0] < MIN_LLVM:
            raise RenderError(
                f"Dr.Jit loaded libLLVM {'.'.join(map(str, version))}, which crashes its JIT; "
                f"need >= {MIN_LLVM}: {INSTALL_HINT}"
            )
        import drjit.llvm

        return drjit.llvm
    raise RenderError(
        f"no Dr.Jit backend: no CUDA device and no usable libLLVM found; {INSTALL_HINT}"
    )


def main() -> int:
    """``python -m pipeline.jit``: import every native module the pipeline uses and
    print their versions, or the one-line reason one fails (exit 4)."""
    loaded = []
    try:
        for name in (*NATIVE_MODULES, "pyoidn"):
            import_native(name)
            loaded.append(f"{name} {importlib.metadata.version(name)}")
    except RenderError as exc:
        print(f"mimika: {exc}", file=sys.stderr)
        return exc.exit_code
    print("mimika: native modules load: " + ", ".join(loaded))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Pick a working Dr.Jit backend before the first kernel runs.

Dr.Jit's LLVM backend loads a system libLLVM at import time. On Debian 12 the
image may ship libLLVM 14 (rejected by Dr.Jit) and 15 (crashes inside LLVM's
instruction selection), so ``prepare_llvm`` points ``DRJIT_LIBLLVM_PATH`` at the
newest libLLVM >= 16 it finds *before* drjit is imported, and ``backend`` checks
the version that was really loaded and fails with a clear message otherwise.
"""

from __future__ import annotations

import glob
import os
import re
import sys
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


def backend(prefer_cuda: bool = True) -> ModuleType:
    """The Dr.Jit array namespace to run kernels on: ``drjit.cuda`` if present and
    preferred, else ``drjit.llvm``. Raises ``RenderError`` if neither works."""
    prepare_llvm()
    import drjit as dr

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

"""Which Mitsuba variant a job renders with, chosen without importing Mitsuba.

Its own module, apart from ``pipeline.render.render``, whose scene and wrinkle modules
take half a second to import: a dry run reports the choice and renders nothing. The
installed variants come from the package's files (``pipeline.jit.mitsuba_variants``).
``pipeline.render.render`` re-exports both names.
"""

from __future__ import annotations

from pipeline import jit
from pipeline.errors import RenderError

VARIANTS = {"cuda": "cuda_ad_rgb", "llvm": "llvm_ad_rgb", "scalar": "scalar_rgb"}
"""The Mitsuba variant of each backend name (``render.variant`` in a config)."""


def select_variant(requested: str) -> str:
    """Mitsuba variant for ``auto|cuda|llvm|scalar``: auto takes CUDA, then LLVM, then scalar.

    Raises ``RenderError`` when an explicitly requested backend is unavailable.
    """
    jit.prepare_llvm()
    import drjit as dr

    available = set(jit.mitsuba_variants())
    has = {
        "cuda": dr.has_backend(dr.JitBackend.CUDA) and VARIANTS["cuda"] in available,
        "llvm": dr.has_backend(dr.JitBackend.LLVM) and VARIANTS["llvm"] in available,
        "scalar": VARIANTS["scalar"] in available,
    }
    if has["llvm"]:
        jit.backend(prefer_cuda=False)  # fails cleanly on a libLLVM that would crash the JIT
    if requested == "auto":
        for name in ("cuda", "llvm", "scalar"):
            if has[name]:
                return VARIANTS[name]
        raise RenderError("no Mitsuba variant is usable on this machine")
    if not has[requested]:
        hint = jit.INSTALL_HINT if requested == "llvm" else "try --variant auto"
        raise RenderError(f"Mitsuba variant '{VARIANTS[requested]}' is not usable here; {hint}")
    return VARIANTS[requested]

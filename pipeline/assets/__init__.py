"""Procedural, reproducible human head asset for Mimika.

``python -m pipeline.assets build [--out assets/head]`` regenerates ``assets/head/``
from code: a signed-distance sculpt (:mod:`.sculpt`) is meshed by marching cubes,
decimated to a render mesh (:mod:`.mesh`), given a spherical UV layout (:mod:`.uv`),
painted and normal-baked (:mod:`.textures`, :mod:`.bake`) and annotated with vertex
groups and landmarks (:mod:`.groups`). ``python -m pipeline.assets preview`` renders
self-check images with Mitsuba 3 (:mod:`.preview`).

All positions are head space (:mod:`pipeline.conventions`): metres, +Y up, +Z out of the
face, +X the subject's left.
"""

from .params import FORMAT_VERSION, BuildParams, HeadParams

__all__ = ["FORMAT_VERSION", "BuildParams", "HeadParams", "build_asset"]


def build_asset(*args, **kwargs):
    """See :func:`pipeline.assets.build.build_asset` (imported lazily: it pulls scipy/skimage)."""
    from .build import build_asset as _build

    return _build(*args, **kwargs)

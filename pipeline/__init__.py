"""Mimika: declarative batch renderer of human facial expressions.

The subpackages follow the data, each importing only those before it:
``motion`` (AUs, tracks, keyframes) -> ``config`` (the validated job) -> ``face`` (the
rig) -> ``deform`` (posed meshes) -> ``render`` (pixels) -> ``outputs`` (files) ->
``jobs`` (the modes that wire the stages) -> ``app`` (command line, live page).
``assets`` builds the head offline; ``errors``, ``conventions``, ``files`` and ``jit``
are shared by all.
"""

__version__ = "0.1.0"

"""Mimika: declarative batch renderer of human facial expressions.

Stages (one module each, data flows one way; only ``runner.py`` wires them):
``config`` -> ``rig`` -> ``expression``/``timeline`` -> ``deform`` -> ``headpose`` ->
``scene``/``render`` -> ``labels``/``outputs``.
"""

__version__ = "0.1.0"

"""What a run reports: the frames it rendered and skipped, and the versions it ran with."""

from __future__ import annotations

import platform
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

from pipeline import __version__
from pipeline.motion import expression

Progress = Callable[[int, int], None]
"""Called after each frame with (frames done, frame index)."""
Log = Callable[[str], None]
"""Where one-line status messages go."""


def stderr_log(message: str) -> None:
    """The default ``Log``: the message as one line on standard error."""
    print(message, file=sys.stderr)


@dataclass
class RunSummary:
    """What a run did: frames rendered and skipped, where, and how long each stage took."""

    job_dir: Path
    variant: str
    rendered: list[int] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    expression: expression.Expression | None = None
    """The job's per-frame AUs and factors, every frame (not only the selected ones)."""

    def add_seconds(self, timings: dict[str, float]) -> None:
        """Add one frame's ``timings`` to the run's ``seconds``."""
        for key, value in timings.items():
            self.seconds[key] = self.seconds.get(key, 0.0) + value


def package_versions() -> dict[str, str]:
    """Versions of everything that can change a pixel, for the manifest."""
    versions = {"mimika": __version__, "python": platform.python_version()}
    for name in ("mitsuba", "drjit", "numpy", "trimesh", "OpenEXR", "pillow"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "absent"
    return versions

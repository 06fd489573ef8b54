"""The motion stage's inputs, as the config builds them: poses, keys, AU envelopes and
which parts of life run. Plain frozen records (no numpy), so that ``pipeline.config``
can make them without importing the stage that reads them."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Pose:
    """A whole face state: Action Unit intensities plus direct channel factors.

    ``aus`` keys are canonical AU keys (``AU12``, ``L12``, ``R12``, see ``pipeline.motion.facs``);
    an emotion preset is expanded into them here, AU overrides replace preset values.
    ``emotion`` is the label for the labels file (``happiness``, ``happiness+surprise``).
    """

    aus: dict[str, float] = field(default_factory=dict)
    channels: dict[str, float] = field(default_factory=dict)
    emotion: str | None = None


@dataclass(frozen=True)
class Keyframe:
    """One key of the expression timeline: a time, the whole pose there and the curve
    of the segment that leaves this key."""

    time: float
    pose: Pose
    pose_name: str | None
    curve: str = "linear"
    where: str = ""


@dataclass(frozen=True)
class Envelope:
    """A FACS-style AU event (as FACSHuman's .fani holds): 0 until ``onset``, rising to
    ``peak`` at ``apex_start``, held until ``apex_end``, back to 0 at ``offset``.
    Times in seconds; ``curve`` shapes both ramps (``linear`` or ``smoothstep``)."""

    au: str
    onset: float
    apex_start: float
    apex_end: float
    offset: float
    peak: float = 1.0
    curve: str = "linear"
    where: str = ""


@dataclass(frozen=True)
class LifeConfig:
    """``expression.life``: which parts of ``pipeline.motion.life`` run, and its seed."""

    blink: bool = True
    gaze: bool = True
    sway: bool = True
    breathing: bool = True
    seed: int = 0

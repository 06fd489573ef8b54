"""Read-only arrays: a rig's arrays are shared by every frame, thread and derived rig."""

from __future__ import annotations

import numpy as np


def frozen(array: np.ndarray) -> np.ndarray:
    """``array`` itself, made read-only, so no stage can change a shared rig."""
    array.setflags(write=False)
    return array

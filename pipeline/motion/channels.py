"""Contraction channels: the names of what a pose may set, fixed once for rig and FACS.

A rig's channels are its zones (named by the config), then the mechanisms' channels in
``DEFAULT_CHANNELS`` order (``pipeline.config.mechanisms.channel_names``), then the head
and gaze channels. ``pipeline.motion.facs`` maps AUs onto these names.
"""

from __future__ import annotations

import math

PAIRED_MUSCLES = (
    # The 18 classic linear muscles (Waters' set), as 9 left/right pairs.
    "zygomatic_major",
    "angular_depressor",
    "frontalis_inner",
    "frontalis_major",
    "frontalis_outer",
    "labii_nasi",
    "inner_labii_nasi",
    "lateral_corrugator",
    "secondary_frontalis",
    # Linear muscles the FACS catalogue (pipeline/motion/facs.py) needs.
    "levator_labii",
    "depressor_labii",
    "risorius",
    "buccinator",
    "nasalis",
    "corrugator",
    "depressor_supercilii",
    "orbicularis_oculi_orbital",
    "orbicularis_oculi_palpebral",
    "dilator_naris",
)
"""Default muscles that come as ``<name>_left`` / ``<name>_right``."""

DEFAULT_CHANNELS = (
    "zygomatic_major_left",
    "zygomatic_major_right",
    "angular_depressor_left",
    "angular_depressor_right",
    "frontalis_inner_left",
    "frontalis_inner_right",
    "frontalis_major_left",
    "frontalis_major_right",
    "frontalis_outer_left",
    "frontalis_outer_right",
    "labii_nasi_left",
    "labii_nasi_right",
    "inner_labii_nasi_left",
    "inner_labii_nasi_right",
    "lateral_corrugator_left",
    "lateral_corrugator_right",
    "secondary_frontalis_left",
    "secondary_frontalis_right",
    "levator_labii_left",
    "levator_labii_right",  # AU10
    "depressor_labii_left",
    "depressor_labii_right",  # AU16
    "risorius_left",
    "risorius_right",  # AU20
    "buccinator_left",
    "buccinator_right",  # AU14
    "nasalis_left",
    "nasalis_right",  # AU9
    "corrugator_left",
    "corrugator_right",  # AU4
    "depressor_supercilii_left",
    "depressor_supercilii_right",  # AU4
    "orbicularis_oculi_orbital_left",
    "orbicularis_oculi_orbital_right",  # AU6
    "orbicularis_oculi_palpebral_left",
    "orbicularis_oculi_palpebral_right",  # AU7
    "dilator_naris_left",
    "dilator_naris_right",  # AU38
    "mentalis",  # AU17
    "orbicularis_oris",  # AU18/22 (pucker, funnel)
    "orbicularis_oris_marginal",  # AU23/24/28 (tighten, press, suck)
    "orbicularis_oculi_left",
    "orbicularis_oculi_right",  # AU43/45 squeeze
    "jaw_open",  # AU26/27
    "eyelid_close_left",
    "eyelid_close_right",  # AU43/45/46
    "eyelid_raise_left",
    "eyelid_raise_right",  # AU5 (levator palpebrae)
    "eyelid_lower_raise_left",
    "eyelid_lower_raise_right",  # AU7, AU6 (lower lid up)
)
"""Every channel of ``defaults: true``, in the rig's order. ``pipeline/motion/facs.py`` maps
AUs onto these names: rename nothing here without changing it there."""

JAW_CHANNEL = "jaw_open"
EYELID_CHANNELS = (
    "eyelid_close_left",
    "eyelid_close_right",
    "eyelid_raise_left",
    "eyelid_raise_right",
    "eyelid_lower_raise_left",
    "eyelid_lower_raise_right",
)
"""Order of the eyelid channels: closure L, R, upper-lid raise L, R, lower-lid raise L, R."""

HEAD_CHANNELS = (
    "head_turn_left",
    "head_turn_right",
    "head_up",
    "head_down",
    "head_tilt_left",
    "head_tilt_right",
    "head_forward",
    "head_back",
)
"""Rigid head pose (FACS AU 51-58), applied by ``pipeline.deform.headpose`` after deformation."""
GAZE_CHANNELS = ("eyes_left", "eyes_right", "eyes_up", "eyes_down")
"""Eye gaze (FACS AU 61-64): eyeball rotations, ``pipeline.deform.headpose``."""

# Rigid motion at channel value 1 (FACS AU 51-58 and 61-64 at full intensity): radians,
# except HEAD_SHIFT (metres along +Z for head_forward). Importers scale foreign angles by them.
HEAD_TURN = math.radians(30.0)
HEAD_NOD = math.radians(25.0)
HEAD_TILT = math.radians(20.0)
HEAD_SHIFT = 0.02
GAZE_SIDE = math.radians(25.0)
GAZE_VERTICAL = math.radians(20.0)

"""The stages' named constants: the procedure's numbers that are not settings."""

from __future__ import annotations

__all__ = [
    "COAST_MAX_S",
    "CONTACT_LOST_GRACE_S",
    "MAX_CONTACT_FRACTION",
    "PUSH_FORCE_FRACTION",
    "REFLEX_CLEAR_SAMPLES",
    "REFLEX_MAX_S",
    "REFLEX_RELEASE",
    "TARGET_BAND",
    "TARGET_CHECK_S",
]

CONTACT_LOST_GRACE_S = 0.2
"""Stage 3 counts no sample as "contact lost" during its first 0.2 s: the force loop starts
from the hold's load, which may lie below the lost-contact fraction of the target."""

TARGET_CHECK_S = 0.2
"""Stage 3 completes only if the measured torque's mean over its last 0.2 s is within
``TARGET_BAND`` of the target (else ``target_not_reached``)."""

TARGET_BAND = 0.05
"""The 5 % band of the paper's settling time."""

PUSH_FORCE_FRACTION = 0.5
"""Stage 2's push stops growing once the measured force reaches half the force limit: near
the clamp the rod is so stiff (about 1 N per mrad at lc = 0.05) that the paper's 1 deg push
would press with several newtons.  Not in the paper; elsewhere the push is the paper's."""

REFLEX_RELEASE = 0.8
"""A force-limit reflex (full reverse voltage) lasts until the measured force and torque are
below 0.8 x their limits for ``REFLEX_CLEAR_SAMPLES`` samples; the smooth retract follows."""

REFLEX_CLEAR_SAMPLES = 2
"""Samples below the release level that end the reflex (one could be noise)."""

REFLEX_MAX_S = 0.1
"""A reflex lasts at most 0.1 s (or ``retract_rad`` of travel), whatever the sensor says."""

MAX_CONTACT_FRACTION = 1.05
"""A contact estimate beyond ``1.05 L`` is refused (``estimation_failed``); up to it, it is
clipped to the tip (the frequency table ends at ``L``, the static ratio is noisy)."""

COAST_MAX_S = 1.0
"""After a category-0 stop (drives off) the run is recorded until both motors are at rest,
at most 1 s (stiction stops the prototype's geared motors within a few milliseconds)."""

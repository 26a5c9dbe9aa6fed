"""Orbit features -> regime label and contact state (the table of :mod:`rubsweep.regimes`).

* ``no_rub``: the orbit never reaches the clearance.
* ``full_annular``: continuous contact, forward synchronous circle (forward 1X carries the power).
* ``backward_whirl``: continuous contact, whirling against the rotation (dry friction backward whirl).
* ``partial``: intermittent contact, or continuous forward contact that is not synchronous
  (the quasi-periodic state beyond the Hopf bifurcation of full annular rub).
* ``other``: diverged, or contact whose whirl direction cannot be told.

``contact_state`` for contact regimes: ``rolling`` (vrel = 0 for >= 99% of contact time),
``slipping`` (<= 1%), else ``stick_slip``; ``none`` without contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .regimes import BACKWARD_WHIRL, CONTACT_STATES, FULL_ANNULAR, NO_RUB, OTHER, PARTIAL, REGIMES, contact_state  # noqa: F401

CONTINUOUS_CONTACT = 0.999  # contact fraction above which contact is continuous
SYNCHRONOUS_POWER = 0.99  # forward-1X share of the orbit power of a synchronous circle
BACKWARD_WHIRL_SPEED = -0.5  # mean whirl speed (multiple of Omega) below which contact whirls backward


@dataclass(frozen=True)
class Classification:
    """A regime label, contact state and the reason, in words."""

    regime: str
    contact_state: str
    detail: str = ""


def classify(f: dict, *, status: str = "stationary", periods: int | None = None) -> Classification:
    """Decide the regime from the features of :func:`rubsweep.spectrum.orbit_features`."""
    note = "" if status != "cap" else f"not converged after {periods} periods; "
    if status == "diverged" or not f:
        return Classification(OTHER, "none", "diverged (NaN or unbounded radius)")
    if any(not math.isfinite(f.get(k, 0.0)) for k in ("r_max", "r_mean", "contact_fraction")):
        return Classification(OTHER, "none", note + "non-finite orbit")
    cf = f["contact_fraction"]
    if cf == 0.0:
        return Classification(NO_RUB, "none", note + f"max radius {f['r_max']:.4g} below clearance")
    state = contact_state(f["rolling_fraction"])
    whirl = f.get("whirl_speed", math.nan)
    if cf >= CONTINUOUS_CONTACT:
        if math.isfinite(whirl) and whirl < BACKWARD_WHIRL_SPEED:
            return Classification(
                BACKWARD_WHIRL, state, note + f"continuous contact, mean whirl {whirl:.3g} x Omega, dominant {f['dominant_frequency']:.3g} x Omega"
            )
        if f.get("fwd_1x_fraction", 0.0) >= SYNCHRONOUS_POWER:
            return Classification(FULL_ANNULAR, state, note + "continuous contact, forward synchronous")
        if math.isfinite(whirl) and whirl > 0:
            return Classification(PARTIAL, state, note + "continuous contact, forward, not synchronous (quasi-periodic)")
        return Classification(OTHER, state, note + f"continuous contact, unresolved whirl {whirl:.3g} x Omega")
    return Classification(PARTIAL, state, note + f"intermittent contact ({cf:.3f} of the time)")

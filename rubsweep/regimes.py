"""The regime table and the contact states: one place that classify, theory and plot read.

Labels are those of ``docs/interfaces.md`` (exact). A regime is a name (the Parquet value), a
label in words and a colour for figures; the order is the order of the regime map's legend and
of a cell's wedges.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Regime:
    name: str
    label: str
    colour: str


REGIME_TABLE: tuple[Regime, ...] = (
    Regime("no_rub", "no rub", "#4daf4a"),
    Regime("full_annular", "synchronous full annular rub", "#377eb8"),
    Regime("partial", "partial rub", "#ff7f00"),
    Regime("backward_whirl", "dry friction backward whirl", "#e41a1c"),
    Regime("other", "other (unresolved / diverged)", "#222222"),
)
REGIMES = tuple(r.name for r in REGIME_TABLE)
BY_NAME = {r.name: r for r in REGIME_TABLE}
NO_RUB, FULL_ANNULAR, PARTIAL, BACKWARD_WHIRL, OTHER = REGIMES

# contact state of a contact regime, from the rolling (vrel = 0) share of contact time
CONTACT_STATES = ("none", "rolling", "slipping", "stick_slip")
ROLLING = 0.99  # rolling share of contact time for "rolling"
SLIPPING = 0.01  # rolling share of contact time below which it is "slipping"


def contact_state(rolling_fraction: float) -> str:
    """``rolling``, ``slipping`` or ``stick_slip`` from the rolling share of contact time."""
    if rolling_fraction >= ROLLING:
        return "rolling"
    if rolling_fraction <= SLIPPING:
        return "slipping"
    return "stick_slip"

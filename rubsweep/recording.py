"""Classify a run or recording file: pick its steady window, put it in one unit system, decide.

Dimensionless runs carry their model in the metadata. SI recordings need the clearance and
the contact (disk) radius, from the metadata or from a config's ``[rig]``; the classifier
then works in metres and rad/s directly (it only uses ratios: radius to clearance, frequency
to rotor speed, vrel to surface speed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .classify import Classification, classify
from .config import Config, Model
from .errors import InputError
from .io import RunData
from .spectrum import orbit_features


@dataclass
class FileClassification:
    """What ``rubsweep classify`` reports for a file."""

    path: str
    units: str
    speed: float  # Omega (dimensionless) or rad/s (SI)
    clearance: float
    window: tuple[float, float]
    result: Classification
    features: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        from .io import finite_or_none

        return {
            "file": self.path,
            "units": self.units,
            "speed": self.speed,
            "clearance": self.clearance,
            "window": list(self.window),
            "regime": self.result.regime,
            "contact_state": self.result.contact_state,
            "detail": self.result.detail,
            "features": {k: finite_or_none(v) for k, v in self.features.items()},
        }


def _speed(run: RunData, sel: np.ndarray) -> float:
    if run.speed is not None:
        return float(np.mean(run.speed[sel]))
    if run.meta.get("omega") is not None:
        return float(run.meta["omega"])
    if run.meta.get("speed_rad_s") is not None:
        return float(run.meta["speed_rad_s"])
    if run.keyphasor is not None:
        marks = run.t[sel][run.keyphasor[sel] > 0.5]
        if len(marks) >= 2:
            return 2.0 * math.pi * (len(marks) - 1) / (marks[-1] - marks[0])
    raise InputError("no rotor speed: needs a 'speed' column, a keyphasor column or metadata 'omega'", run.path)


def steady_window(run: RunData) -> np.ndarray:
    """Samples of the steady state: from the simulator's steady_start_tau, else the last half."""
    start = run.meta.get("steady_start_tau")
    if start is not None:
        sel = run.t >= float(start) - 1e-9 * max(1.0, abs(float(start)))
        if sel.sum() >= 16:
            return sel
    return run.t >= run.t[0] + 0.5 * (run.t[-1] - run.t[0])


@dataclass(frozen=True)
class Context:
    """What reading a file needs beyond its columns, in the file's own units."""

    R0: float  # clearance
    Rd: float  # contact (disk) radius
    omega0: float  # rad/s per unit of dimensionless speed (1 for a dimensionless file)
    whirl_freq: float  # the coupled mode sqrt(1 + beta) in the file's frequency units
    model: Model | None  # the dimensionless model, where known


def _positive(v, what: str, path: str) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number (got {v!r})", path) from None
    if not (math.isfinite(f) and f > 0):
        raise InputError(f"{what} must be > 0 (got {v!r})", path)
    return f


def context(run: RunData, config: Config | None = None) -> Context:
    """Clearance, contact radius and frequency scale of a run (metadata) or SI recording (metadata or rig)."""
    if run.units == "dimensionless":
        md = run.meta["model"]
        R0 = _positive(md.get("R0"), "metadata model R0", run.path)
        Rd = _positive(md.get("Rd"), "metadata model Rd", run.path)
        beta = md.get("beta")
        try:
            m = Model.from_dict(md)
        except (KeyError, TypeError, ValueError):
            m = None
        wf = math.sqrt(1.0 + float(beta)) if isinstance(beta, (int, float)) and beta > 0 else math.sqrt(1.3)
        return Context(R0, Rd, 1.0, wf, m)
    rig = config.rig if config is not None else None
    R0 = run.meta.get("clearance_m", rig.clearance_m if rig else None)
    Rd = run.meta.get("contact_radius_m", rig.contact_radius_m if rig else None)
    if R0 is None or Rd is None:
        raise InputError("SI recording without clearance_m/contact_radius_m in its metadata; pass --config with a [rig]",
                         run.path)
    R0 = _positive(R0, "clearance", run.path)
    Rd = _positive(Rd, "contact radius", run.path)
    if rig is not None:
        md = run.meta.get("model") if isinstance(run.meta.get("model"), dict) else {}
        mu = run.meta.get("mu", md.get("mu"))
        if not isinstance(mu, (int, float)) or not math.isfinite(mu) or mu < 0:
            mu = rig.mu if rig.mu is not None else config.model.mu
        m = rig.model(float(mu))
        return Context(R0, Rd, rig.omega0, rig.omega0 * math.sqrt(1.0 + m.beta), m)
    om = run.meta.get("omega0_rad_s")
    om = _positive(om, "metadata omega0_rad_s", run.path) if om is not None else None
    speed = float(np.max(np.abs(run.speed))) if run.speed is not None and len(run.speed) else 0.0
    wf = om * math.sqrt(1.3) if om else max(2.0 * speed, 1e-9)
    return Context(R0, Rd, om or 1.0, wf, None)


def speed_varies(run: RunData) -> bool:
    """A run whose speed changes by more than 2% is read window by window."""
    if run.speed is None or len(run.speed) < 2:
        return False
    lo, hi = float(np.min(run.speed)), float(np.max(run.speed))
    return hi - lo > 0.02 * max(abs(hi), 1e-300)


def classify_file(run: RunData, config: Config | None = None) -> FileClassification:
    """Regime, contact state and deciding features of a run or recording (its steady window)."""
    ctx = context(run, config)
    sel = steady_window(run)
    R0, Rd = ctx.R0, ctx.Rd
    speed = _speed(run, sel)
    vx = run.extra.get("vx")
    vy = run.extra.get("vy")
    stick = run.extra.get("rolling")
    feats = orbit_features(
        run.t[sel], run.x[sel], run.y[sel], speed, R0, Rd,
        vx=None if vx is None else vx[sel],
        vy=None if vy is None else vy[sel],
        stick=None if stick is None else stick[sel] > 0.5,
    )
    feats["r_max_over_clearance"] = feats["r_max"] / R0
    result = classify(feats, status=run.meta.get("status", "stationary"), periods=run.meta.get("periods"))
    return FileClassification(
        path=run.path, units=run.units, speed=speed, clearance=R0,
        window=(float(run.t[sel][0]), float(run.t[sel][-1])), result=result, features=feats,
    )


@dataclass
class VrelReport:
    """Relative velocity at the contact over a window of a run (Eq. 19 of the paper)."""

    t: np.ndarray
    vrel: np.ndarray  # file units (dimensionless or m/s); NaN where out of contact
    surface_speed: float  # Omega Rd (or omega rd), the vrel scale
    contact_fraction: float
    rolling_fraction: float  # of contact time
    transitions: int  # stick <-> slip switches in contact
    transitions_per_whirl: float
    whirl_periods: float

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("surface_speed", "contact_fraction", "rolling_fraction", "transitions",
                                              "transitions_per_whirl", "whirl_periods")}


def vrel_report(run: RunData, config: Config | None = None, whole: bool = False) -> VrelReport:
    """vrel(t), the rolling share of contact time and stick-slip transitions per whirl period."""
    from .spectrum import ROLLING_VREL_FRACTION, relative_velocity

    ctx = context(run, config)
    sel = np.ones(len(run.t), bool) if whole else steady_window(run)
    t, x, y = run.t[sel], run.x[sel], run.y[sel]
    vx = run.extra["vx"][sel] if "vx" in run.extra else np.gradient(x, t)
    vy = run.extra["vy"][sel] if "vy" in run.extra else np.gradient(y, t)
    speed = run.speed[sel] if run.speed is not None else np.full(len(t), _speed(run, sel))
    vrel = relative_velocity(x, y, vx, vy, speed, ctx.Rd)
    contact = np.hypot(x, y) > ctx.R0
    if "rolling" in run.extra:
        stick = run.extra["rolling"][sel] > 0.5
    else:
        stick = np.abs(vrel) < ROLLING_VREL_FRACTION * np.maximum(np.abs(speed) * ctx.Rd, 1e-300)
    sc = (stick & contact).astype(np.int8)
    both = contact[1:] & contact[:-1]
    transitions = int(np.sum(np.abs(np.diff(sc))[both]))
    r2 = np.maximum(x * x + y * y, 1e-300)
    whirl = (x * vy - y * vx) / r2
    dt = np.diff(t, prepend=t[0])
    periods = float(np.sum(np.abs(whirl) * dt * contact)) / (2 * math.pi)
    n_c = int(contact.sum())
    return VrelReport(
        t=t, vrel=np.where(contact, vrel, np.nan), surface_speed=float(np.mean(np.abs(speed)) * ctx.Rd),
        contact_fraction=float(contact.mean()), rolling_fraction=float(sc.sum() / n_c) if n_c else 0.0,
        transitions=transitions, transitions_per_whirl=transitions / periods if periods > 0 else 0.0, whirl_periods=periods,
    )


@dataclass
class RunView:
    """What the run figure draws (``rubsweep plot run``): the steady window's orbit, the relative
    velocity at the contact and the full spectrum, in the file's units."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    vrel: np.ndarray
    contact: np.ndarray
    freq: np.ndarray
    amp: np.ndarray
    clearance: float
    speed: float
    units: str
    result: Classification


def run_view(run: RunData, config: Config | None = None) -> RunView:
    """The steady window of a run or recording, classified, with vrel (Eq. 19) and the full spectrum."""
    from .spectrum import full_spectrum, relative_velocity

    res = classify_file(run, config)
    ctx = context(run, config)
    sel = steady_window(run)
    t, x, y = run.t[sel], run.x[sel], run.y[sel]
    vx = run.extra["vx"][sel] if "vx" in run.extra else np.gradient(x, t)
    vy = run.extra["vy"][sel] if "vy" in run.extra else np.gradient(y, t)
    vrel = relative_velocity(x, y, vx, vy, res.speed, ctx.Rd)
    freq, amp = full_spectrum(t, x + 1j * y)
    return RunView(t, x, y, vrel, np.hypot(x, y) > res.clearance, freq, amp, res.clearance, res.speed, run.units,
                   res.result)

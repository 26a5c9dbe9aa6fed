"""Run-up, coast-down and speed profiles: simulate with the state carried through a varying speed,
then read the run window by window (regime sequence, jumps, full-spectrum cascade).

A profile is a piecewise-linear Omega(tau) (dimensionless; tau = omega0 t). The run starts from the
steady state at the first speed (reached from the chosen start) and carries the state along; the
unbalance forcing follows the accumulated shaft angle. The window analysis works on any run or
recording with a ``speed`` column, in either unit system, through the same feature extraction and
classifier as a steady run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import integrate as K
from . import theory
from .classify import Classification, classify
from .config import Model, Solver
from .errors import InputError
from .initial import initial_state
from .layout import divergence_radius, pack, settings
from .simulate import plan_steps
from .spectrum import full_spectrum, orbit_features

WINDOW_REVOLUTIONS = 6  # a window spans at least this many shaft revolutions ...
WINDOW_WHIRLS = 12  # ... and this many periods of the coupled mode
MIN_WINDOWS = 40  # and at most 1/MIN_WINDOWS of the record
JUMP_RATIO = 0.25  # relative change of the mean radius between windows that counts as a jump


def ramp(start: float, stop: float, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """A linear speed ramp from ``start`` to ``stop`` at |rate| (Omega per tau)."""
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"must be > 0 (got {rate})", key="--rate")
    if start == stop:
        raise InputError("start and stop speeds are equal", key="--from/--to")
    return np.array([0.0, abs(stop - start) / rate]), np.array([start, stop])


@dataclass
class SpeedRun:
    """Samples of a run through a speed profile (columns of integrate.C_* incl. C_OMEGA, C_THETA)."""

    samples: np.ndarray
    status: str
    h: float
    settle_periods: int
    mu: float
    y_end: np.ndarray = field(default_factory=lambda: np.zeros(4))
    theta_end: float = 0.0
    model: Model | None = field(default=None, repr=False)  # what ran (set by rubsweep.sweep_speed)
    config: object = field(default=None, repr=False)

    def table(self, m: Model, cfg, direction: str, *, si: bool = False):
        """The run as a table (spec "Run / recording") and its metadata; SI units with the rig's
        ``omega0`` and ``e`` when ``si``."""
        import pyarrow as pa

        from .io import run_columns, si_meta, to_si, versions

        cols = run_columns(self.samples)
        meta = {"kind": "speed_run", "model": m.to_dict(), "mu": m.mu, "config": cfg.to_dict(), "versions": versions(),
                "units": "dimensionless", "direction": direction, "status": self.status, "step_tau": self.h,
                "settle_periods": self.settle_periods}
        if si:
            cols = to_si(cols, cfg.rig)
            meta.update(si_meta(cfg.rig))
        return pa.table(cols), meta


# samples are taken between the physics' steps (dense output) where a whole number of steps per
# sample would be shorter than this share of the physics' step: samples closer than it, or samples
# 1.4 steps apart, which whole steps would take in two of 0.7 (a 10 kHz recording's 100 us samples,
# on the paper rig's 100.8 us step: one step each, no interpolation, 0.8% more steps)
DENSE_BELOW = 0.9


def sample_step(h: float, sample_dt: float, dense: bool = False) -> tuple[float, int, bool]:
    """The kernel's step for samples ``sample_dt`` apart where the physics asks for steps of at
    most ``h`` (both tau, or both s): a whole number of steps per sample, (sample_dt / n, n,
    False); or, ``dense`` and those steps shorter than DENSE_BELOW h, steps of h with the samples
    taken between them (integrate.run_profile's S_SAMPLE_DT), (h, 1, True)."""
    every = max(1, math.ceil(sample_dt / h))
    if dense and sample_dt / every < DENSE_BELOW * h:
        return h, 1, True
    return sample_dt / every, every, False


def profile_step(m: Model, om_max: float, solver: Solver, sample_dt: float | None = None) -> tuple[float, int]:
    """Step and steps between samples of a profile run up to speed ``om_max``: the step resolves
    the forcing, the coupled mode and a mounted stator's mode; with ``sample_dt`` (tau, a
    recording's sampling rate) the step is that spacing over a whole number."""
    h = theory.max_step(m, om_max, solver.steps_per_whirl)
    h_rotor = 2.0 * math.pi / max(theory.coupled_frequency(m), om_max) / solver.steps_per_whirl
    every = max(1, round(h_rotor / h) * solver.steps_per_whirl // solver.samples_per_whirl)
    if sample_dt is not None:
        h, every, _ = sample_step(h, sample_dt)
    return h, every


def profile_run(m: Model, prof_tau, prof_om, solver: Solver | None = None, *, ic: int = 0, seed: int = 0,
                y0: np.ndarray | None = None, theta0: float = 0.0, settle: bool = True,
                sample_dt: float | None = None) -> SpeedRun:
    """Simulate through the profile; first settle to the steady state at the first speed.

    To continue an earlier run (the way back of a hysteresis loop) pass its ``y_end`` and
    ``theta_end`` with ``settle=False``. ``sample_dt`` (tau) samples at exactly that spacing (a
    recording's sampling rate); the step is then that spacing over a whole number.
    """
    solver = solver or Solver()
    prof_tau = np.ascontiguousarray(prof_tau, float)
    prof_om = np.ascontiguousarray(prof_om, float)
    if len(prof_tau) < 2 or np.any(np.diff(prof_tau) <= 0):
        raise InputError("speed profile needs at least two points with increasing time")
    if np.any(prof_om < 0) or not np.all(np.isfinite(prof_om)):
        raise InputError("speed profile must be finite and >= 0")
    om_max = float(np.max(prof_om))
    h, every = profile_step(m, om_max, solver, sample_dt)
    n_steps = (prof_tau[-1] - prof_tau[0]) / h
    if n_steps > solver.max_steps:
        raise InputError(f"the profile needs {n_steps:,.0f} steps, over max_steps = {solver.max_steps:,}; "
                         "shorten it or raise [solver] max_steps", key="[solver] max_steps")
    if y0 is None:
        y0 = initial_state(m, float(prof_om[0]), ic, seed)
    periods = 0
    if settle and prof_om[0] > 0:
        plan = plan_steps(m, float(prof_om[0]), solver)
        _, periods, _, blocks = K.run_steady(pack(m, float(prof_om[0])), np.ascontiguousarray(y0, float),
                                             plan.settings(m, float(prof_om[0])))
        y0 = blocks[-1, K.B_PX:K.B_PVY + 1].copy()  # state at a whole period: shaft angle 0
    s = settings(h, every, divergence_radius(m, om_max))
    status, samples, y_end, theta_end = K.run_profile(
        pack(m, float(prof_om[0])), np.ascontiguousarray(y0, float), s, prof_tau, prof_om, float(theta0), np.empty(0)
    )
    name = "diverged" if status == K.STATUS_DIVERGED else "done"
    return SpeedRun(samples, name, h, int(periods), m.mu, y_end, float(theta_end))


def profile_runs(m: Model, prof_tau, prof_om, solver: Solver | None = None, *, ic: int = 0,
                 back: bool = False) -> list[SpeedRun]:
    """The run through the profile and, with ``back``, the profile run backwards from its final
    state and shaft angle (the way back of a hysteresis loop)."""
    runs = [profile_run(m, prof_tau, prof_om, solver, ic=ic)]
    if back:
        rev_tau = prof_tau[-1] - prof_tau[::-1]
        runs.append(profile_run(m, rev_tau, prof_om[::-1], solver, y0=runs[0].y_end, theta0=runs[0].theta_end,
                                settle=False))
    return runs


# ---------------------------------------------------------------------------------------
# window-by-window reading of a run or recording with varying speed


@dataclass
class Window:
    t0: float
    t1: float
    speed: float  # mean speed (Omega or rad/s)
    speed_lo: float
    speed_hi: float
    result: Classification
    features: dict


@dataclass
class Segment:
    regime: str
    speed_from: float
    speed_to: float


@dataclass
class Jump:
    speed: float
    regime_from: str
    regime_to: str
    r_from: float
    r_to: float


def shaft_angle(t: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Accumulated shaft angle from the speed history (trapezoid rule)."""
    return np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])


def windows(t, x, y, speed, R0: float, Rd: float, whirl_freq: float, *, vx=None, vy=None, stick=None,
            theta=None) -> list[Window]:
    """Classify a run window by window. A window spans WINDOW_REVOLUTIONS shaft revolutions, but no
    more than 1/MIN_WINDOWS of the record and no less than WINDOW_WHIRLS periods of ``whirl_freq``
    (rad per time unit: the coupled mode, so that backward whirl is resolved at any speed)."""
    t = np.asarray(t, float)
    if theta is None:
        theta = shaft_angle(t, speed)
    span = t[-1] - t[0]
    out = []
    i0 = 0
    n = len(t)
    while i0 < n - 8:
        sp = max(abs(speed[i0]), 1e-12)
        dur = max(WINDOW_WHIRLS * 2 * math.pi / whirl_freq, min(WINDOW_REVOLUTIONS * 2 * math.pi / sp, span / MIN_WINDOWS))
        i1 = int(np.searchsorted(t, t[i0] + dur))
        if i1 - i0 < 16:
            i1 = min(n, i0 + 16)
        sl = slice(i0, i1)
        sm = float(np.mean(speed[sl]))
        f = orbit_features(t[sl], x[sl], y[sl], sm, R0, Rd,
                           vx=None if vx is None else vx[sl], vy=None if vy is None else vy[sl],
                           stick=None if stick is None else stick[sl], phase=theta[sl])
        out.append(Window(float(t[i0]), float(t[i1 - 1]), sm, float(np.min(speed[sl])), float(np.max(speed[sl])),
                          classify(f), f))
        i0 = i1
    return out


def segments(ws: list[Window], min_windows: int = 3) -> list[Segment]:
    """The regime sequence with its speed ranges: consecutive windows of one regime merged, and
    transitional runs left out (fewer than ``min_windows`` windows, or fewer than twice that and
    under 2% of the speed range: windows straddling a jump or its decaying transient)."""
    runs: list[list[Window]] = []
    for w in ws:
        if runs and runs[-1][0].result.regime == w.result.regime:
            runs[-1].append(w)
        else:
            runs.append([w])
    out: list[Segment] = []
    span = max(abs(ws[-1].speed - ws[0].speed), 1e-300) if ws else 1.0
    for r in runs:
        short = len(r) < min_windows or (len(r) < 2 * min_windows and abs(r[-1].speed - r[0].speed) < 0.02 * span)
        if short and len(runs) > 1:
            continue
        if out and out[-1].regime == r[0].result.regime:
            out[-1].speed_to = r[-1].speed
        else:
            out.append(Segment(r[0].result.regime, r[0].speed, r[-1].speed))
    return out


def jumps(ws: list[Window], R0: float) -> list[Jump]:
    """Where the radius envelope jumps (mean radius changes by > JUMP_RATIO and > 0.2 R0 from one
    window to the next, and by more than 3x the relative change of speed) or the regime changes;
    adjacent flagged window boundaries form one jump,
    from the state before them to the state after them."""
    flags = []
    for a, b in zip(ws, ws[1:]):
        ra, rb = a.features["r_mean"], b.features["r_mean"]
        rel = abs(rb - ra) / max(ra, rb, 1e-300)
        rel_speed = abs(b.speed - a.speed) / max(abs(a.speed), abs(b.speed), 1e-300)
        # a jump is a change the smooth speed dependence cannot explain (rolling whirl: R ~ speed)
        big = rel > JUMP_RATIO and rel > 3.0 * rel_speed and abs(rb - ra) > 0.2 * R0
        flags.append(big or a.result.regime != b.result.regime)
    out = []
    i = 0
    while i < len(flags):
        if not flags[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(flags) and flags[j + 1]:
            j += 1
        a, b = ws[i], ws[j + 1]
        if a.result.regime != b.result.regime or abs(b.features["r_mean"] - a.features["r_mean"]) > 0.2 * R0:
            out.append(Jump(0.5 * (ws[i].speed + ws[j + 1].speed), a.result.regime, b.result.regime,
                            a.features["r_mean"], b.features["r_mean"]))
        i = j + 1
    return out


def analytic_events(m: Model) -> dict[str, float]:
    """Speeds (Omega) at fixed mu where theory puts a transition (see theory.transition_speeds)."""
    return theory.transition_speeds(m)


def cascade(t, x, y, windows_: list[Window]) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Full spectrum of each window: (mean speed, frequencies, amplitudes)."""
    out = []
    for w in windows_:
        sel = (t >= w.t0) & (t <= w.t1)
        f, a = full_spectrum(t[sel], x[sel] + 1j * y[sel], pad=4)
        out.append((w.speed, f, a))
    return out


@dataclass
class SpeedAnalysis:
    """A run with varying speed read window by window, in the file's units."""

    path: str
    units: str
    windows: list[Window]
    segments: list[Segment]
    jumps: list[Jump]
    events: dict[str, float]  # analytic transition speeds, in the file's speed units
    clearance: float
    omega0: float

    def plot_data(self, label: str) -> dict:
        """What the sweep figure draws of this run: max radius and regime per window, the jumps."""
        d = self.to_dict()
        w = d["windows"]
        direction = "run-up" if w and w[-1]["speed"] > w[0]["speed"] else "coast-down"
        return {"label": f"{label} ({direction})", "speed": [x["speed"] for x in w], "r_max": [x["r_max"] for x in w],
                "regime": [x["regime"] for x in w], "jumps": d["jumps"], "clearance": self.clearance}

    def to_dict(self) -> dict:
        from .io import finite_or_none

        return {
            "file": self.path,
            "units": self.units,
            "sequence": [{"regime": s.regime, "speed_from": s.speed_from, "speed_to": s.speed_to} for s in self.segments],
            "jumps": [{"speed": j.speed, "from": j.regime_from, "to": j.regime_to, "r_from": j.r_from, "r_to": j.r_to,
                       "nearest_boundary": _nearest(j.speed, self.events)} for j in self.jumps],
            "analytic_speeds": self.events,
            "windows": [{"t0": w.t0, "t1": w.t1, "speed": w.speed, "regime": w.result.regime,
                         "contact_state": w.result.contact_state,
                         "r_mean": finite_or_none(w.features["r_mean"]), "r_max": finite_or_none(w.features["r_max"])}
                        for w in self.windows],
        }


def _nearest(speed: float, events: dict[str, float]) -> dict | None:
    if not events:
        return None
    name = min(events, key=lambda k: abs(events[k] - speed))
    return {"curve": name, "speed": events[name], "difference": speed - events[name]}


def analyse(run, config=None) -> SpeedAnalysis:
    """Window-by-window regime sequence, jumps and the analytic transition speeds of a file."""
    from .recording import context

    if run.speed is None:
        raise InputError("has no 'speed' column: needed to read a run window by window", run.path)
    ctx = context(run, config)
    ws = windows(run.t, run.x, run.y, run.speed, ctx.R0, ctx.Rd, ctx.whirl_freq,
                 vx=run.extra.get("vx"), vy=run.extra.get("vy"),
                 stick=None if "rolling" not in run.extra else run.extra["rolling"] > 0.5,
                 theta=None)
    if not ws:
        raise InputError("is too short to read window by window", run.path)
    ev = {}
    if ctx.model is not None:
        ev = {k: v * ctx.omega0 for k, v in analytic_events(ctx.model).items()}
    return SpeedAnalysis(run.path, run.units, ws, segments(ws), jumps(ws, ctx.R0), ev, ctx.R0, ctx.omega0)


def read_profile(path, omega0: float) -> tuple[np.ndarray, np.ndarray]:
    """A speed profile file (CSV or Parquet): columns t and speed, in tau and Omega, or in s and
    rad/s when ``omega0`` (rad/s) is the rig's; returned dimensionless."""
    from .io import read_table

    table, _ = read_table(path)
    for col in ("t", "speed"):
        if col not in table.column_names:
            raise InputError(f"missing column '{col}' (a profile needs t and speed)", path)
    try:
        t = table.column("t").to_numpy(zero_copy_only=False).astype(float)
        sp = table.column("speed").to_numpy(zero_copy_only=False).astype(float)
    except (ValueError, TypeError):
        raise InputError("columns t and speed must be numeric", path) from None
    if len(t) < 2 or not np.all(np.isfinite(t)) or not np.all(np.isfinite(sp)) or np.any(np.diff(t) <= 0):
        raise InputError("needs >= 2 finite rows with strictly increasing t", path)
    if np.any(sp < 0):
        raise InputError("speed must be >= 0", path)
    return (t - t[0]) * omega0, sp / omega0

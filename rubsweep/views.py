"""The views a rotating-machinery engineer reads first, computed for a recording or a run (the
figures are drawn by :mod:`rubsweep.plot`): the 1X vector against speed (Bode and polar plots),
orbits direct and 1X-filtered with the keyphasor dot, the shaft centreline, and the full-spectrum
cascade. Lengths in m here (drawn in um), speeds in rad/s (drawn in rpm as well).

The 1X vector is the forward synchronous component of z = x + iy along the shaft angle measured
from the keyphasor mark: X1 = mean(z e^(-i theta)) over whole revolutions. Its phase is given as
a lag (degrees, 0..360): how far the high spot trails the mark, as keyphasor phase is read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .spectrum import harmonics_1x

REVS_PER_POINT = 4  # revolutions per point of the Bode and polar plots
ORBIT_REVS = 3  # revolutions drawn of an orbit
RPM = 60.0 / (2 * math.pi)


@dataclass
class Vector1X:
    speed: np.ndarray  # rad/s
    fwd: np.ndarray  # complex, m
    bwd: np.ndarray  # complex, m
    centre: np.ndarray  # complex, m: the orbit centre (shaft centreline)

    @property
    def amplitude(self) -> np.ndarray:
        return np.abs(self.fwd)

    @property
    def lag_deg(self) -> np.ndarray:
        return np.degrees(-np.angle(self.fwd)) % 360.0


@dataclass
class OrbitView:
    speed: float  # rad/s
    x: np.ndarray
    y: np.ndarray
    x1: np.ndarray  # 1X-filtered (with the orbit centre)
    y1: np.ndarray
    marks: np.ndarray  # indices of keyphasor marks within the stretch (the keyphasor dot)


@dataclass
class RecordingViews:
    path: str
    units: str  # "SI" (m, rad/s) or "dimensionless" (e, Omega)
    clearance: float | None
    vectors: Vector1X
    orbits: list[OrbitView] = field(default_factory=list)
    cascade: list = field(default_factory=list)
    theta_source: str = ""


def vectors_1x(t, x, y, theta, speed, revs: int = REVS_PER_POINT) -> Vector1X:
    """The forward and backward 1X vectors and the orbit centre over consecutive stretches of
    ``revs`` whole revolutions."""
    turns = np.floor((theta - theta[0]) / (2 * math.pi * revs)).astype(int)
    edges = np.flatnonzero(np.diff(turns)) + 1
    bounds = np.concatenate([[0], edges, [len(t)]])
    sp, fw, bw, dc = [], [], [], []
    for a, b in zip(bounds[:-1], bounds[1:]):
        if b - a < 16 or (b == len(t) and turns[-1] == turns[a] and (theta[-1] - theta[a]) < 2 * math.pi * revs * 0.9):
            continue
        z = x[a:b] + 1j * y[a:b]
        f1, b1 = harmonics_1x(t[a:b], z, 0.0, theta[a:b])
        sp.append(float(np.mean(speed[a:b])))
        fw.append(f1)
        bw.append(b1)
        dc.append(complex(np.mean(z)))
    return Vector1X(np.array(sp), np.array(fw), np.array(bw), np.array(dc))


def orbit_at(t, x, y, theta, speed, marks, at: float, revs: int = ORBIT_REVS) -> OrbitView | None:
    """An orbit of ``revs`` revolutions at the speed nearest ``at``: the last revolutions of the
    constant-speed stretch there (the transient has settled), or of whatever precedes that sample
    during a run-up; direct and 1X-filtered (orbit centre, forward and backward 1X)."""
    k = int(np.argmin(np.abs(speed - at)))
    same = np.abs(speed - speed[k]) <= 0.003 * max(abs(speed[k]), 1e-9)
    b = k
    while b + 1 < len(t) and same[b + 1]:
        b += 1
    a = int(np.searchsorted(theta, theta[b] - revs * 2 * math.pi))
    if b + 1 - a < 16:
        return None
    z = x[a:b + 1] + 1j * y[a:b + 1]
    f1, b1 = harmonics_1x(t[a:b + 1], z, 0.0, theta[a:b + 1])
    e = np.exp(1j * theta[a:b + 1])
    z1 = np.mean(z) + f1 * e + b1 / e
    m = marks[(marks >= a) & (marks <= b)] - a
    return OrbitView(float(np.mean(speed[a:b + 1])), z.real, z.imag, z1.real, z1.imag, m)


def recording_views(run, config=None, n_orbits: int = 4) -> RecordingViews:
    """The views of a recording or run: 1X vectors, orbits at n_orbits speeds, the cascade."""
    from .recording import context
    from .speedrun import cascade, windows

    if run.speed is None and run.meta.get("omega") is None:
        raise InputError("has no speed: the views need a 'speed' column (or a keyphasor through ingest)", run.path)
    speed = run.speed if run.speed is not None else np.full(len(run.t), float(run.meta["omega"]))
    from .identify import unbalance_angle

    theta, src = unbalance_angle(run, 0.0)  # the shaft angle from the keyphasor mark
    ctx = context(run, config) if (run.units == "dimensionless" or config is not None or "clearance_m" in run.meta) else None
    clearance = ctx.R0 if ctx is not None else None
    vec = vectors_1x(run.t, run.x, run.y, theta, speed)
    marks = np.flatnonzero(run.keyphasor > 0.5) if run.keyphasor is not None else \
        np.flatnonzero(np.diff(np.floor(theta / (2 * math.pi))) > 0) + 1
    from .diagnose.features import plateaus

    lo, hi = float(np.min(speed)), float(np.max(speed))
    pls = plateaus(run.t, speed)
    if len(pls) >= 2:  # a stepped test: orbits at plateau speeds, the first and last among them
        pick = np.unique(np.linspace(0, len(pls) - 1, min(n_orbits, len(pls))).round().astype(int))
        targets = [pls[i].speed for i in pick]
    else:
        targets = np.linspace(lo, hi, n_orbits) if hi > lo * 1.02 else [hi]
    orbits = [o for o in (orbit_at(run.t, run.x, run.y, theta, speed, marks, s) for s in targets) if o is not None]
    casc = []
    if hi > lo * 1.02:
        wf = ctx.whirl_freq if ctx is not None else 2.0 * hi
        ws = windows(run.t, run.x, run.y, speed, clearance or np.inf, 1.0, wf)
        casc = cascade(run.t, run.x, run.y, ws)
    return RecordingViews(run.path, run.units, clearance, vec, orbits, casc, src)

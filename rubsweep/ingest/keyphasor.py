"""The keyphasor: once-per-revolution pulses in a voltage channel, made into revolutions and speed.

* Detection is a Schmitt trigger: an edge counts when the signal passes from beyond
  ``threshold + hysteresis / 2`` to beyond ``threshold - hysteresis / 2`` (falling; the reverse for
  rising), so noise on a slow edge cannot fire it twice. The pulse time is where the signal
  crosses the threshold, interpolated between the two samples around it.
* A plausibility pass (:func:`clean`): a pulse that splits one revolution in two short intervals
  is doubled (dropped), a revolution of two or three times both its agreeing neighbours holds
  missed pulses (inserted at equal shares), and any other interval outside its neighbours' range
  is implausible; more than MAX_IMPLAUSIBLE of the revolutions refuses the file.
* The shaft angle through the marks (2 pi per revolution) is a smoothing spline of time (its
  smoothing chosen by generalised cross-validation, as the timing noise of the marks asks), and
  the speed is its derivative: the speed's integral meets the marks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError

MAX_IMPLAUSIBLE = 0.05  # share of revolutions that may be implausible before a file is refused
NEIGHBOURS = 5  # intervals either side whose median is an interval's reference


@dataclass
class Revolutions:
    """Pulse times (s) after the plausibility pass, and what it did."""

    times: np.ndarray
    missed: list[float] = field(default_factory=list)  # times of pulses inserted
    doubled: list[float] = field(default_factory=list)  # times of pulses removed
    implausible: int = 0

    @property
    def count(self) -> int:
        return max(len(self.times) - 1, 0)


def detect(t: np.ndarray, v: np.ndarray, threshold: float, hysteresis: float, edge: str) -> np.ndarray:
    """Pulse times (s): the threshold crossings of the edges a Schmitt trigger sees."""
    s = -v if edge == "falling" else v  # a rising edge of s
    thr = -threshold if edge == "falling" else threshold
    lo, hi = s < thr - 0.5 * hysteresis, s > thr + 0.5 * hysteresis
    idx = np.flatnonzero(lo | hi)
    if len(idx) < 2:
        return np.zeros(0)
    state = hi[idx]
    up = np.flatnonzero(~state[:-1] & state[1:]) + 1  # the first sample above after one below
    out = []
    for j in up:
        k = idx[j]  # first sample beyond the upper level
        a = idx[j - 1]  # last sample beyond the lower level
        # the threshold crossing between a and k
        seg = s[a:k + 1]
        c = int(np.flatnonzero(seg >= thr)[0]) + a if np.any(seg >= thr) else k
        c0 = max(c - 1, a)
        if s[c] == s[c0]:
            out.append(t[c])
        else:
            f = (thr - s[c0]) / (s[c] - s[c0])
            out.append(t[c0] + min(max(f, 0.0), 1.0) * (t[c] - t[c0]))
    return np.asarray(out, float)


def clean(times: np.ndarray, path, channel: str) -> Revolutions:
    """The plausibility pass: doubled pulses dropped, missed ones inserted, the rest counted.

    An interval is plausible when it lies between its neighbours (within 0.75 of the shorter and
    1.33 of the longer: a speed change passes), a pulse is doubled when the two intervals beside it
    add up to about one neighbouring revolution, and a revolution holds missed pulses when it is
    about two or three times both of its neighbours, which agree with each other."""
    if len(times) < 3:
        raise InputError(f"has {len(times)} keyphasor pulses: too few to count revolutions (is the threshold or the "
                         "edge right?)", path, channel)
    t = list(times)
    doubled, missed, implausible = [], [], 0
    for _ in range(3):  # doubled: drop the pulse whose two intervals make one revolution
        d = np.diff(t)
        ref = _reference(d)
        drop = set()
        for j in range(len(d) - 1):
            if j in drop or j + 1 in drop or (j + 1) in {k + 1 for k in drop}:
                continue
            if min(d[j], d[j + 1]) < 0.7 * ref[j] and abs((d[j] + d[j + 1]) / ref[j] - 1) < 0.2:
                drop.add(j + 1)
        if not drop:
            break
        doubled += [t[k] for k in sorted(drop)]
        t = [x for k, x in enumerate(t) if k not in drop]
    d = np.diff(t)
    out = [t[0]]
    for j, dj in enumerate(d):
        nb = [d[i] for i in (j - 1, j + 1) if 0 <= i < len(d)]
        lo, hi = min(nb), max(nb)
        consistent = hi <= 1.25 * lo
        r = dj / np.median(nb)
        n = int(round(r))
        if consistent and 2 <= n <= 3 and abs(r - n) < 0.2 * n:
            for q in range(1, n):  # missed pulses: the revolution shared out equally
                missed.append(t[j] + q * dj / n)
                out.append(missed[-1])
        elif not (0.75 * lo <= dj <= 1.33 * hi):
            implausible += 1
        out.append(t[j + 1])
    rev = Revolutions(np.asarray(out), missed, doubled, implausible)
    if rev.count and implausible > MAX_IMPLAUSIBLE * rev.count:
        raise InputError(f"{implausible} of {rev.count} revolutions have an implausible length (more than "
                         f"{100 * MAX_IMPLAUSIBLE:.0f}%): the keyphasor cannot be trusted (threshold, hysteresis or edge?)",
                         path, channel)
    return rev


def _reference(d: np.ndarray) -> np.ndarray:
    """Each interval's reference revolution: the median of its NEIGHBOURS either side (itself and
    the next left out: a doubled pulse splits one revolution in two)."""
    out = np.empty(len(d))
    for j in range(len(d)):
        lo, hi = max(0, j - NEIGHBOURS), min(len(d), j + NEIGHBOURS + 1)
        nb = np.concatenate([d[lo:j], d[j + 2:hi + 1]])
        out[j] = np.median(nb) if len(nb) else d[j]
    return out


STEADY_TOL = 0.002  # revolutions within this of their stretch's median speed (and the timing noise) make a constant-speed stretch ...
STEADY_LEAST = 5  # ... of at least this many revolutions
SMOOTH_LEAST = 30  # a varying stretch of this many revolutions or more is a run-up: a smoothing spline


def stretches(rev: Revolutions, ts: float = 0.0) -> list[tuple[int, int, bool]]:
    """The revolutions in stretches (first mark, last mark, constant speed?): runs of at least
    STEADY_LEAST revolutions whose speeds stay within STEADY_TOL of the run's median, widened by
    three times the timing noise of a revolution's length (its two marks, each within one sample
    ts), and what lies between."""
    d = np.diff(rev.times)
    w = 2 * math.pi / d
    out, k, n = [], 0, len(w)
    while k < n:
        j = k
        while j + 1 < n and abs(w[j + 1] / np.median(w[k:j + 1]) - 1) <= STEADY_TOL + 3.0 * ts / d[j + 1]:
            j += 1
        if j - k + 1 >= STEADY_LEAST:
            out.append((k, j + 1, True))
            k = j + 1
        else:
            if out and not out[-1][2]:
                out[-1] = (out[-1][0], k + 1, False)
            else:
                out.append((k, k + 1, False))
            k += 1
    return out


def angle_and_speed(t: np.ndarray, rev: Revolutions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The shaft angle (rad, 0 at the first mark) and the speed (rad/s) at the samples, through
    the marks (2 pi a revolution), stretch by stretch: on a constant-speed stretch the line fitted
    to all its marks (their timing noise of +- one sample averages out; a real plateau has one
    speed), on a short varying stretch (a ramp between plateaus) the monotone cubic (PCHIP)
    through its marks, on a long one (a run-up) a smoothing spline of its marks chosen by
    generalised cross-validation; the speed is the angle's derivative. Before the first and after
    the last mark: the nearest stretch's speed.

    Also the angle's 1-sigma (rad) at each sample: the marks' timing noise (their scatter about the
    constant-speed lines, at least a uniform sample's, ts / sqrt 12) times the speed, over the
    square root of the marks a line rests on (one for a cubic through single marks, five for a
    run-up's spline); and the speed's (rad/s): on a constant-speed stretch its line's, on a cubic
    through a ramp half the speed change across it (the keyphasor does not say when within a
    revolution the speed changed), on a spline a tenth of the change per revolution."""
    from scipy.interpolate import PchipInterpolator, make_smoothing_spline

    tk = rev.times
    th = 2 * math.pi * np.arange(len(tk))
    ang = np.empty(len(t))
    spd = np.empty(len(t))
    sig = np.empty(len(t))
    ssig = np.empty(len(t))
    if len(tk) < 2:
        raise ValueError("needs two marks")
    ts_sample = float(t[1] - t[0]) if len(t) > 1 else 0.0
    parts = stretches(rev, ts_sample)
    floor = ts_sample / math.sqrt(12.0)  # a mark known to within one sample
    fits = []
    for a, b, steady in parts:
        if steady:
            ts_, th_ = tk[a:b + 1], th[a:b + 1]
            slope, icpt = np.polyfit(ts_, th_, 1)
            fits.append((slope, icpt, max(floor, float(np.std(ts_ - (th_ - icpt) / slope)))))
        else:
            fits.append(None)
    typical = float(np.median([f[2] for f in fits if f])) if any(fits) else floor  # the marks' timing noise
    pieces = []  # (t_from, t_to, angle(t), speed(t), timing noise, marks the angle rests on)
    for (a, b, steady), line in zip(parts, fits):
        ts_, th_ = tk[a:b + 1], th[a:b + 1]
        w = 2 * math.pi / np.diff(ts_)
        # the speeds the piece passes between: its own revolutions' and its neighbours'
        w_around = 2 * math.pi / np.diff(tk[max(a - 1, 0):min(b + 2, len(tk))])
        if steady:
            slope, icpt, jit = line
            span = ts_[-1] - ts_[0]
            pieces.append((ts_[0], ts_[-1], (lambda x, s=slope, c=icpt: s * x + c), (lambda x, s=slope: np.full(len(x), s)),
                           jit, len(ts_), abs(slope) * jit * math.sqrt(12.0 / len(ts_)) / span))
        elif b - a >= SMOOTH_LEAST and len(ts_) >= 5:
            spl = make_smoothing_spline(ts_, th_)
            pieces.append((ts_[0], ts_[-1], spl, spl.derivative(), typical, 5, 0.1 * float(np.median(np.abs(np.diff(w))))))
        else:
            pc = PchipInterpolator(ts_, th_)
            pieces.append((ts_[0], ts_[-1], pc, pc.derivative(), typical, 1, 0.5 * float(np.ptp(w_around))))
    for i, (a, b, f, df, sigma_t, n_marks, speed_sigma) in enumerate(pieces):
        lo = -np.inf if i == 0 else a
        hi = np.inf if i == len(pieces) - 1 else b
        sel = (t >= lo) & (t < hi) if i < len(pieces) - 1 else (t >= lo)
        inside = sel & (t >= a) & (t <= b)
        ang[inside], spd[inside] = f(t[inside]), df(t[inside])
        for out, edge in ((sel & (t < a), a), (sel & (t > b), b)):
            if out.any():
                w = float(df(np.array([edge]))[0])
                ang[out] = float(f(np.array([edge]))[0]) + w * (t[out] - edge)
                spd[out] = w
        sig[sel] = np.abs(spd[sel]) * sigma_t / math.sqrt(n_marks)
        ssig[sel] = speed_sigma
    return ang, spd, sig, ssig

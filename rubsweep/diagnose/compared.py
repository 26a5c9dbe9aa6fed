"""The part of a recording a diagnosis compares: what its features need, and no more.

A diagnosis simulates the model through the recording's speed history once per evaluation, some
thousands of times. Its cost should be set by the plateaus and the physics, not by how long the
rig dwelt or how fast the DAQ sampled, so two reductions are made once, before anything is
fitted:

* **decimation**: every ``step``-th sample, down to COMPARE_PER_PERIOD samples per period of the
  fastest motion the features read (the coupled rotor/stator mode, or the 2X line of the top
  speed). Plain subsampling, no filter: each kept sample carries the probe noise it had, so the
  noise level measured on the full-rate recording still holds. What a left-out sample would
  give away is read from the recording at its full rate (``full_rate``): every segment's
  averages over two windows, as a trimmed dwell's (below), and each transient's spread, against
  the model's noise-free with the noise's share added (:func:`.features.expected_spread`). The
  maxima, contact share, whirl line and sliding speed are read on the compared samples of both,
  the model's with noise of the recording's level added; their sigmas do not depend on the
  samples' number (the maxima are of a moving average of SMOOTH samples), but for the contact
  share's 0.02 + 1/sqrt(n), which a coarser step widens (0.040 -> 0.048 at every 4th sample of
  25.6 kHz against every 2nd, over a dwell's 0.2 s steady window). A clipped recording is compared at the
  rate that keeps the most samples for the kernel's steps, as before: the mean of a clipped
  noisy signal is not that of the clipped clean one.
* **trimming**: a dwell longer than TRIM_OVER times what it needs keeps its first ``half`` (the
  transient after the ramp, compared as it was) and its last ``half`` (the steady state), where
  the first lasts SETTLE_DECAYS decay times of the free rotor (1/(zeta omega0)) and the last
  STEADY_REVS revolutions, each at least TRIM_MIN_S (:func:`kept_halves`). The cut leaves out whole revolutions of the
  keyphasor's angle (to within half a sample of it), so the unbalance keeps its phase, and the
  model is carried over it by the once-per-revolution map (:mod:`rubsweep.shooting`, in
  :class:`.forward.Simulator`): to the state the whole dwell would have left it in, however slowly
  its transient dies (in full annular rub near the Hopf point, seconds).
* **two windows**: no evidence is given away. The averaged features of a trimmed dwell's steady
  state (phasors, orbit centre, mean radius) are the recording's over its whole steady half at
  the full rate, against the model's over the same revolutions without noise: the left-out ones
  as the carry gives them (to first order in what is left of the transient), the kept ones from
  its samples (``long``: each window's first sample and its number of revolutions, read by
  :func:`.features.angle_means` over exactly that many).

The recording's middle is left out only where it is evidence of nothing but that steady state:
no dwell that seeds one whose orbit grows (:func:`grows`, :func:`seeds_of`: an instability,
whose onset is set by the tiniest seed the synchronous dwells before it leave, and which the
carry, landing exactly on their periodic orbits, would delay: a whirl growing to 35 clearances at
the top of a side-loaded test came 0.35 s late, its chi^2 556 times the noise's where the whole
record's is 1.2) is cut;
the first kept part lasts until the recording is stationary (:func:`settled`), so a transient in
full annular rub that takes a second to die is kept for that second, and an orbit that grows for
seconds past a Hopf point and then jumps into backward whirl is kept up to the jump. A dwell that
does not settle is kept whole, and so is one that does not end synchronous (partial rub, backward
whirl: the model has no period-1 orbit there to be carried by, and integrating every left-out
revolution would cost what comparing them does), and every dwell of a clipped recording (the mean
of a clipped noisy signal is not that of the clipped clean one).

Lengths in m, speeds in rad/s, times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..integrate import writable
from ..spectrum import hann, whirl_lines
from ..speedrun import DENSE_BELOW, sample_step
from .features import (FLOOR, QP_SIGMA, SATURATED, SMOOTH, Plateau, carries_1x, orbit_power, saturated, smoothed_max,
                       smoothed_radius_max)

COMPARE_PER_PERIOD = 40  # samples per period of the fastest motion the features read
TRIM_OVER = 1.5  # a dwell is trimmed where it is longer than this many times what it keeps
TRIM_MIN_S = 0.2  # each kept half of a trimmed dwell lasts at least this long ...
SETTLE_DECAYS = 5.0  # ... and this many decay times of the free rotor (e^-5: 0.7% of a transient left) ...
# ... and this many revolutions: the dwell is synchronous there (it is trimmed only then), so its whirl
# line is the 1X bin of the kept samples whatever their length; 10 revolutions kept 0.55 s at 0.2
# omega0, where 0.2 s is enough for the transient half (a seventh of a long recording's kernel steps)
STEADY_REVS = 5
STATIONARY_SIGMAS = 3.0  # a window of a dwell differs from its last one where a feature moves by this many of its sigmas
SETTLED_SHARE = 0.005  # ... and, on a synchronous orbit, by this share of the radius (1 um of 200: a slowly
# decaying whirl near a Hopf point is not settled, and cutting it would change the seed of the next dwell's instability)
SETTLED_BATCH = 32  # stationarity windows computed at once (a dwell of a minute at 51.2 kHz has hundreds)
GROWS = 1.5  # a dwell whose smoothed radius peaks this many times higher at the end of its steady window than at its start is an instability's


@dataclass
class Compared:
    """The compared record: a recording reduced to what its features need (``run``, with a
    ``theta`` that stays continuous across the cuts), its segments in the reduced samples, and
    what was left out."""

    run: object  # RunData of the kept samples, on a uniform time axis
    theta: np.ndarray  # the unbalance angle at the kept samples (rad), continuous
    segments: list[Plateau]  # indices into the kept samples
    step: int  # decimation: every step-th sample
    recorded_s: float  # the recording's duration
    cuts: list[dict] = field(default_factory=list)  # per trimmed dwell: speed_rad_s, seconds cut
    # per cut: the first kept sample after it, the whole revolutions left out before that sample, and
    # the angle's rate there (rad/s): where the model is carried over the cut by the map of a revolution
    joins: list[tuple[int, int, float]] = field(default_factory=list)
    # per segment, None, or for a trimmed dwell the two windows of its steady state, each (first
    # sample, whole revolutions): the recording's as given, whose averaged features are the recorded
    # ones; the kept samples', where the model's are read from its samples; then the first left-out
    # revolution inside the recording's window, and the index of its cut in ``joins``
    long: list = field(default_factory=list)
    growing: list[float] = field(default_factory=list)  # speeds (rad/s) of the dwells whose orbit grows: none that seeds them is cut
    # decimated and not clipped: every segment's averages are read over two windows as a trimmed dwell's
    # are (``long``: the recording's at its full rate, the model's noise-free), and so is the spread
    # of its transient (``transients``: per segment, None or the recording's samples a .. b of it)
    full_rate: bool = False
    transients: list = field(default_factory=list)

    @property
    def compared_s(self) -> float:
        t = self.run.t
        return float(t[-1] - t[0]) if len(t) > 1 else 0.0

    def to_dict(self) -> dict:
        return {"decimation": self.step, "sample_rate_hz": 1.0 / float(self.run.t[1] - self.run.t[0]),
                "recorded_s": self.recorded_s, "compared_s": self.compared_s, "trimmed": self.cuts,
                "growing_rad_s": self.growing, "full_rate": self.full_rate}


def revolutions(theta: np.ndarray, a: int, b: int) -> tuple[int, int]:
    """The whole revolutions of the angle ``theta`` (continuous, rad) from sample a that samples
    a .. b - 1 cover: (a, how many)."""
    return a, int((theta[b - 1] - theta[a]) // (2.0 * math.pi))


def decimation(fs: float, w_fast: float, top_speed: float, step_s: float | None = None, full_rate: bool = False) -> int:
    """The subsampling step that leaves at least COMPARE_PER_PERIOD samples per period of the
    faster of the coupled mode ``w_fast`` and the 2X line of ``top_speed`` (rad/s) at rate ``fs``
    (Hz). With the kernel's own step ``step_s`` (s: what the physics needs), the step among those
    that gives the kernel the fewest steps per second, and of those the largest (the fewest
    samples to interpolate and reduce). Samples closer than the step are taken between the steps
    (:mod:`.forward`'s dense output: 1 / step_s steps a second, whatever the rate); samples
    further apart are a whole number of steps each (25.6 kHz kept every 3rd sample, 8.5 kHz,
    would take two steps of 59 us per sample, 17k a second, where every 2nd, 12.8 kHz, takes the
    physics' 100 us steps, 9.9k on the paper's rig).

    The steps counted here are those of samples closer than DENSE_BELOW of the step taken between
    steps, and of samples further apart a whole number of steps each, although the kernel now takes
    the physics' steps wherever whole ones would be short (:func:`~rubsweep.speedrun.sample_step`):
    counted so, every decimation would cost the kernel the same and the largest would win, and a
    sample left out is evidence given away (an averaged feature's sigma grows as one over the root
    of its samples: held-out wide seed 110 case 6, a contact damping at 5 kHz compared every 2nd
    sample, lost half its chi^2 gain and was missed).

    ``full_rate``: the features whose evidence grows with the samples (the averages, the
    transient's spread) are read from the recording at its full rate and from the model noise-free
    (:class:`Compared`'s ``full_rate``), so a sample left out gives nothing away: the step among
    those the kernel runs in the fewest steps (as it runs them, between the steps where whole ones
    would be short) is the largest."""
    f = max(w_fast, 2.0 * top_speed) / (2.0 * math.pi)
    most = max(1, int(fs // (COMPARE_PER_PERIOD * f)))
    if step_s is None:
        return most

    def steps_per_s(k: int) -> float:
        dt = k / fs
        if full_rate:
            return 1.0 / sample_step(step_s, dt, dense=True)[0]
        return 1.0 / (step_s if dt < DENSE_BELOW * step_s else sample_step(step_s, dt)[0])

    return min(range(1, most + 1), key=lambda k: (round(steps_per_s(k), 6), -k))


def settling_s(rig) -> float:
    """Seconds a transient is given to settle: SETTLE_DECAYS decay times of the free rotor,
    1 / (zeta omega0) each (the kept transient half of a trimmed dwell; the model's settling at a
    cut where it holds no period-1 orbit, :mod:`.forward`)."""
    return SETTLE_DECAYS / max(rig.zeta * rig.omega0, 1e-9)


def kept_halves(rig, speed: float) -> tuple[float, float]:
    """Seconds of the two kept parts of a trimmed dwell at ``speed`` (rad/s): the transient after
    the ramp, :func:`settling_s`; the steady state, STEADY_REVS revolutions (its whirl line to a
    tenth of the speed); each at least TRIM_MIN_S."""
    return max(TRIM_MIN_S, settling_s(rig)), max(TRIM_MIN_S, STEADY_REVS * 2.0 * math.pi / max(speed, 1e-9))


def _window(z, rot, dt, speed):
    """r_mean, forward and backward 1X (complex, Hann-weighted), the smoothed radius maximum and the whirl
    frequency (multiples of the speed) of a window's samples z = x + i y (m) with rot = e^(-i theta)
    at them, and whether the orbit is synchronous: its
    forward 1X carries QUASI_PERIODIC of the power of the orbit about the origin, or of its motion
    about its own centre (a side load or an offset stator holds a period-1 orbit hundreds of um
    off the bore's centre, its 1X circle a tenth of that: synchronous all the same, and carried
    over a cut by its periodic orbit like any other; wide seed 106 case 2 had seven such dwells of
    3.5 s compared whole). :func:`_windows` of the one window."""
    rmean, f1, b1, rmax, whirl, sync = (v[0] for v in _windows(z, rot, dt, speed, np.zeros(1, np.int64), len(z)))
    return float(rmean), complex(f1), complex(b1), float(rmax), float(whirl), bool(sync)


def _windows(z, rot, dt, speed, starts, nh):
    """:func:`_window` of the windows z[a:a + nh] (rot likewise) at each a of ``starts``, as arrays
    (:func:`settled` reads a dwell's some forty windows at once: one at a time, they had been half
    the setup of a 40 s recording at 25.6 kHz)."""
    idx = np.asarray(starts, np.int64)[:, None] + np.arange(nh)
    Z, E = z[idx], rot[idx]
    R = np.abs(Z)
    win = hann(nh)
    E = E * (win / np.sum(win))  # Hann-weighted: a window of no whole number of revolutions leaks under 1e-4 of the orbit into backward 1X, not 1e-2
    f1, b1 = np.sum(Z * E, axis=1), np.sum(np.conj(Z) * E, axis=1)
    rmax = np.array([smoothed_radius_max(r, 0, nh) for r in R])  # the features' own r_max
    w = whirl_lines(dt, Z) if nh >= 4 else np.full(len(Z), np.nan)  # (whirl_line's None under 4 samples)
    whirl = np.where(np.isfinite(w), w / speed, 1.0)
    # Hann-weighted too: an orbit off centre has a 1X in its radius, which a plain mean over no whole
    # number of revolutions does not average out (+-5 um from window to window of 5 revolutions, for
    # a 60 um circle 400 um off centre, where 2 um would say the dwell has not settled)
    rmean = np.sum(R * win, axis=1) / np.sum(win)
    # (the noise left in: a window trims only where the 1X carries the noise's power too)
    return rmean, f1, b1, rmax, whirl, carries_1x(np.abs(f1) ** 2, rmean, orbit_power(Z))


def grows(x, y, p: Plateau, nh: int) -> bool:
    """Whether the recorded orbit of dwell ``p`` grows over its steady window: the smoothed radius
    peaks GROWS times higher over its last ``nh`` samples than over its first (a whirl that
    diverges or jumps to a larger orbit there; a beat that decays, or a stationary orbit, does not)."""
    nh = max(min(nh, (p.i1 - p.i0) // 2), SMOOTH)
    if p.i1 - p.i0 < 2 * nh:
        return False
    x, y = writable(x), writable(y)  # (a file's columns can be read-only)
    return smoothed_max(x, y, p.i1 - nh, p.i1) > GROWS * smoothed_max(x, y, p.i0, p.i0 + nh)


def seeds_of(growing: list[int], sync: list[bool]) -> set[int]:
    """The dwells that seed the growth of the ``growing`` ones: each growing dwell and the
    unbroken run of synchronous dwells before it. A synchronous dwell ends on its periodic orbit
    and hands on only the trace of its transient, the tiny seed the instability grows from (and
    which the carry over a cut, landing exactly on the orbit, would change); a dwell that ends in
    partial rub or whirl hands on its own motion, of the order of the clearance, and a cut before
    it changes that by no more than the carry's error."""
    out: set[int] = set()
    for g in growing:
        out.add(g)
        k = g - 1
        while k >= 0 and sync[k]:
            out.add(k)
            k -= 1
    return out


def settled(x, y, theta, p: Plateau, nh: int, dt: float, noise: float, r0: float) -> int:
    """The first sample of dwell ``p`` from which the recording stays as it ends: every window of
    ``nh`` samples from there on (in steps of half a window) shows the last window's regime and
    size. Synchronous windows: mean radius, forward and backward 1X and smoothed maximum radius
    within STATIONARY_SIGMAS of their noise and model floor, or SETTLED_SHARE of the radius (a
    beat of a few um that never decays is stationary too); other windows (a whirl not locked to
    the shaft, whose phasors turn from window to window): mean and maximum radius within
    STATIONARY_SIGMAS of QP_SIGMA of the radius. The whirl frequency within two lines of the
    spectrum throughout. ``p.i1`` where even the last two windows differ."""
    o = max(0, min(p.start, p.i1 - nh))
    z, rot = x[o:p.i1] + 1j * y[o:p.i1], np.exp(-1j * theta[o:p.i1])  # once for all its windows
    s_avg = math.hypot(math.sqrt(2.0) * noise / math.sqrt(nh), FLOOR * r0)
    s_max = math.hypot(math.sqrt(2.0) * noise / math.sqrt(SMOOTH), FLOOR * r0)
    bin_ = 2.0 * math.pi / (nh * dt * p.speed)
    starts = list(range(p.i1 - nh - nh // 2, p.start - 1, -(nh // 2))) if nh // 2 > 0 else []
    ref = _window(z[p.i1 - nh - o:], rot[p.i1 - nh - o:], dt, p.speed)
    first, ws = p.i1, None
    for j, a in enumerate(starts):
        if j % SETTLED_BATCH == 0:  # the next windows, at once
            ws = _windows(z, rot, dt, p.speed, [b - o for b in starts[j:j + SETTLED_BATCH]], nh)
        w = tuple(v[j % SETTLED_BATCH] for v in ws)
        if w[5] and ref[5]:
            tol = max(STATIONARY_SIGMAS * s_avg, SETTLED_SHARE * ref[0])
            tol_max = max(STATIONARY_SIGMAS * s_max, SETTLED_SHARE * ref[0])
            same = abs(w[1] - ref[1]) <= tol and abs(w[2] - ref[2]) <= tol
        else:
            tol = tol_max = STATIONARY_SIGMAS * max(s_max, QP_SIGMA * ref[0])
            same = True
        same = (same and abs(w[0] - ref[0]) <= tol and abs(w[3] - ref[3]) <= tol_max
                and abs(w[4] - ref[4]) <= 2.0 * bin_)
        if not same:
            break
        first = a
    return first


def compare(run, theta: np.ndarray, segs: list[Plateau], kind: str, rig, w_fast: float, noise: float,
            whole: bool = False, step_s: float | None = None) -> Compared:
    """The compared record of ``run`` (its unbalance angle ``theta``, its segments ``segs`` of
    ``kind`` "plateaus" or "windows") for ``rig``, with probe noise ``noise`` (m) and the kernel's
    step ``step_s`` (s). A run-up
    (windows) is only decimated: its state moves all the time, and no stretch of it can be left
    out. ``whole``: every sample (the baseline the reduction is measured against)."""
    t = run.t
    n = len(t)
    dt = float(t[1] - t[0])
    if whole:
        return Compared(run, theta, segs, 1, float(t[-1] - t[0]))
    clip = clipped(run, segs, noise)
    step = decimation(1.0 / dt, w_fast, float(np.max(np.abs(run.speed))), step_s, full_rate=not clip)
    cuts_at = []  # (k, a, target): dwell k is cut from sample a to about target
    growing = []
    if kind == "plateaus":
        # each kept part as the physics asks (the free rotor's decay, ten revolutions): the averaged
        # features of a trimmed dwell's steady state are the recording's over its whole steady half,
        # at the full rate, against the model's over the same revolutions, noise-free: those left out
        # carried by the map of a revolution to first order in what is left of the transient
        # (shooting.carry), those kept from its samples (two windows), so a short kept part gives no
        # evidence away
        halves = [tuple(int(math.ceil(h / dt)) for h in kept_halves(rig, p.speed)) for p in segs]
        # The transient is kept until the recording has settled (settled(), in windows of the steady
        # part's length), and at least its SETTLE_DECAYS free decay times: in contact it can take
        # seconds, and an orbit that grows for seconds past a Hopf point and jumps into backward whirl
        # is kept up to the jump. The model needs no such care: it is carried over a cut by the
        # once-per-revolution map (forward.Simulator), to the state the whole dwell would have left.
        # A clipped probe: the mean of a clipped noisy signal is not that of the clipped clean one, so
        # the model's steady state cannot be read noise-free: compared whole
        growing = [k for k, (p, (_, n1)) in enumerate(zip(segs, halves)) if grows(run.x, run.y, p, n1)]
        if not clip:
            # (over the dwell's steady half where that is shorter than the steady window: a 0.45 s
            # dwell at 56 rad/s is shorter than its 5 revolutions, and a window reaching before the
            # recording's first sample had crashed the diagnosis, wide seed 105 case 4)
            sync = [_window(run.x[a:p.i1] + 1j * run.y[a:p.i1], np.exp(-1j * theta[a:p.i1]), dt, p.speed)[5]
                    for p, (_, n1) in zip(segs, halves) for a in [max(p.i1 - n1, p.i0)]]
            seeding = seeds_of(growing, sync)
            for k, (p, (n0, n1)) in enumerate(zip(segs, halves)):
                if (p.i1 - p.start) <= TRIM_OVER * (n0 + n1) or k in seeding:
                    continue  # short; or seeding an instability, whose seed a cut would change
                if not sync[k]:
                    continue  # not synchronous (partial rub, backward whirl): no period-1 orbit to carry it by
                n0 = max(n0, settled(run.x, run.y, theta, p, n1, dt, noise, rig.clearance_m) - p.start)
                if (p.i1 - p.start) > TRIM_OVER * (n0 + n1):
                    cuts_at.append((k, p.start + n0, p.i1 - n1))
    speeds = [float(segs[k].speed) for k in growing]
    if step == 1 and not cuts_at:  # nothing to leave out: the recording as it is
        return Compared(run, theta, segs, 1, float(t[-1] - t[0]), growing=speeds)
    idx_parts, th_parts, cuts = [], [], []
    cur, shift, junction, rates, cut_from = 0, 0.0, {}, [], {}
    cut_start = {k: a for k, a, _ in cuts_at}
    for k, a, target in cuts_at:
        idx = np.arange(cur, a, step)
        last = int(idx[-1])
        w = segs[k].speed
        if last >= step:  # the angle's own slope where the cut starts (the speed column may differ a little)
            w = float((theta[last] - theta[last - step]) / (step * dt))
        # the first kept sample after the cut: where the angle has turned whole revolutions and one
        # step more, searched over a revolution before the target
        rev = int(math.ceil(2.0 * math.pi / max(abs(w), 1e-9) / dt)) + 1
        cand = np.arange(max(target - rev, last + step), target + 1)
        d = theta[cand] - theta[last] - w * step * dt
        wrapped = d - 2.0 * math.pi * np.round(d / (2.0 * math.pi))
        j = int(cand[int(np.argmin(np.abs(wrapped)))])
        idx_parts.append(idx)
        th_parts.append(theta[idx] - shift)
        revs = float(np.round((theta[j] - theta[last] - w * step * dt) / (2.0 * math.pi)))
        shift += 2.0 * math.pi * revs
        cuts.append({"speed_rad_s": float(segs[k].speed), "seconds_cut": float((j - last - step) * dt),
                     "revolutions_cut": int(revs)})
        rates.append(w)
        cut_from[k] = float(theta[last] + w * step * dt)  # the angle where the left-out revolutions begin
        cur = junction[k] = j
    idx = np.arange(cur, n, step)
    idx_parts.append(idx)
    th_parts.append(theta[idx] - shift)
    keep = np.concatenate(idx_parts)
    theta_c = np.concatenate(th_parts)
    extra = {key: np.asarray(v)[keep] for key, v in run.extra.items() if np.ndim(v) == 1 and len(v) == n}
    extra.pop("theta", None)
    reduced = replace(run, t=t[0] + np.arange(len(keep)) * step * dt, x=run.x[keep], y=run.y[keep],
                      speed=None if run.speed is None else run.speed[keep],
                      keyphasor=None, extra=extra)

    def at(i: int) -> int:
        return int(np.searchsorted(keep, i))

    full_rate = step > 1 and not clip
    out, long, transients = [], [], []
    for k, p in enumerate(segs):
        mid = at(junction[k]) if k in junction else at(p.i0)
        out.append(Plateau(mid, at(p.i1), p.speed, at(p.start)))
        if k in junction:
            rec_w = revolutions(theta, max(p.i0, cut_start[k]), p.i1)  # the recording's steady half, cut or later
            cmp_w = revolutions(theta_c, mid, at(p.i1))  # the model's kept part
            first = int(round((theta[rec_w[0]] - cut_from[k]) / (2.0 * math.pi)))  # its first left-out revolution
            long.append((rec_w, cmp_w, first, sorted(junction).index(k)))
        elif full_rate:
            # the same revolutions in both: from the first compared sample of the steady part, as many
            # whole ones as the recording's samples and the compared ones both cover
            (ra, rn), (ca, cn) = revolutions(theta, int(keep[mid]), p.i1), revolutions(theta_c, mid, at(p.i1))
            long.append(((ra, min(rn, cn)), (ca, min(rn, cn)), None, None) if min(rn, cn) >= 1 else None)
        else:
            long.append(None)
        # the transient's samples in the recording: those its compared samples stand for, each step of them
        s0 = at(p.start)
        transients.append((int(keep[s0]), int(keep[mid - 1]) + step) if full_rate and mid > s0 else None)
    joins = [(at(junction[k]), c["revolutions_cut"], w) for (k, _, _), c, w in zip(cuts_at, cuts, rates)]
    return Compared(reduced, theta_c, out, step, float(t[-1] - t[0]), cuts, joins, long, speeds, full_rate, transients)


def clipped(run, segs: list[Plateau], noise: float) -> bool:
    """Whether any dwell of the recording is clipped: its ``saturated`` feature (the share of its
    samples at the probe's extreme) at SATURATED or more, as the diagnosis reads it."""
    return bool(np.any(saturated(run.x, run.y, segs, noise) >= SATURATED))

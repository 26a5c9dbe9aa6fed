"""The part of a recording a diagnosis compares: what its features need, and no more.

A diagnosis simulates the model through the recording's speed history once per evaluation, some
thousands of times. Its cost should be set by the plateaus and the physics, not by how long the
rig dwelt or how fast the DAQ sampled, so two reductions are made once, before anything is
fitted:

* **decimation**: every ``step``-th sample, down to COMPARE_PER_PERIOD samples per period of the
  fastest motion the features read (the coupled rotor/stator mode, or the 2X line of the top
  speed). Plain subsampling, no filter: each kept sample carries the probe noise it had, so the
  noise level measured on the full-rate recording still holds.
* **trimming**: a dwell longer than TRIM_OVER times what it needs keeps its first ``half`` (the
  transient after the ramp, compared as it was) and its last ``half`` (the steady state), where
  ``half`` is the longest of TRIM_MIN_S, SETTLE_DECAYS decay times of the free rotor
  (1/(zeta omega0)), STEADY_REVS revolutions, and as many compared samples as keep the probe noise
  under half the model floor of the averaged features, (2 noise / (FLOOR clearance))^2: 10,000 for
  1 um of noise in a 100 um clearance, so that no evidence worth the name is given away. The cut
  is a whole number of revolutions of the keyphasor's angle (to within half a sample of it), so
  the unbalance keeps its phase, and the model is carried over it by the once-per-revolution map
  (:mod:`rubsweep.shooting`): to the state the whole dwell would have left it in, however slowly
  its transient dies (in full annular rub near the Hopf point, seconds). The recording's middle is
  left out only where it is evidence of nothing: where the recording is stationary from the end
  of its first half on (:func:`settled`). An orbit that grows for seconds past a Hopf point and then
  jumps into backward whirl is kept whole, and so is one that grows by a few um over its dwell.

Lengths in m, speeds in rad/s, times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..spectrum import full_spectrum, strongest_line
from .features import FLOOR, QUASI_PERIODIC, QP_SIGMA, SMOOTH, Plateau

COMPARE_PER_PERIOD = 40  # samples per period of the fastest motion the features read
TRIM_OVER = 1.5  # a dwell is trimmed where it is longer than this many times what it keeps
TRIM_MIN_S = 0.2  # each kept half of a trimmed dwell lasts at least this long ...
SETTLE_DECAYS = 5.0  # ... and this many decay times of the free rotor (e^-5: 0.7% of a transient left) ...
STEADY_REVS = 10  # ... and this many revolutions (the whirl frequency to a tenth of the speed)
STATIONARY_SIGMAS = 3.0  # a window of a dwell differs from its last one where a feature moves by this many of its sigmas
SETTLED_SHARE = 0.005  # ... and, on a synchronous orbit, by this share of the radius (1 um of 200: a slowly
# decaying whirl near a Hopf point is not settled, and cutting it would change the seed of the next dwell's instability)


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

    @property
    def compared_s(self) -> float:
        t = self.run.t
        return float(t[-1] - t[0]) if len(t) > 1 else 0.0

    def to_dict(self) -> dict:
        return {"decimation": self.step, "sample_rate_hz": 1.0 / float(self.run.t[1] - self.run.t[0]),
                "recorded_s": self.recorded_s, "compared_s": self.compared_s, "trimmed": self.cuts}


def decimation(fs: float, w_fast: float, top_speed: float, step_s: float | None = None) -> int:
    """The subsampling step that leaves at least COMPARE_PER_PERIOD samples per period of the
    faster of the coupled mode ``w_fast`` and the 2X line of ``top_speed`` (rad/s) at rate ``fs``
    (Hz). With the kernel's own step ``step_s`` (s: what the physics needs), the step among those
    that gives the kernel the fewest steps per second (it takes a whole number of steps per
    sample: 25.6 kHz kept every 3rd sample, 8.5 kHz, would take two steps of 59 us per sample,
    17k a second; every 2nd, 12.8 kHz, one step of 78 us, 12.8k), and of those the smallest (the
    most samples: a trimmed dwell keeps a number of samples, not of seconds)."""
    f = max(w_fast, 2.0 * top_speed) / (2.0 * math.pi)
    most = max(1, int(fs // (COMPARE_PER_PERIOD * f)))
    if step_s is None:
        return most

    def steps_per_s(k: int) -> float:
        return fs / k * math.ceil(k / (fs * step_s) - 1e-9)

    return min(range(1, most + 1), key=lambda k: (steps_per_s(k), k))


def kept_half(rig, speed: float) -> float:
    """Seconds of each kept half of a trimmed dwell at ``speed`` (rad/s): SETTLE_DECAYS decay times
    of the free rotor, STEADY_REVS revolutions, TRIM_MIN_S."""
    decay = 1.0 / max(rig.zeta * rig.omega0, 1e-9)
    return max(TRIM_MIN_S, SETTLE_DECAYS * decay, STEADY_REVS * 2.0 * math.pi / max(speed, 1e-9))


def _window(x, y, theta, a, b, dt, speed):
    """r_mean, forward and backward 1X (complex, Hann-weighted), the smoothed radius maximum and the whirl
    frequency (multiples of the speed) of samples a .. b, and whether the orbit is synchronous."""
    z = x[a:b] + 1j * y[a:b]
    r = np.abs(z)
    hann = np.hanning(b - a)  # Hann-weighted: a window of no whole number of revolutions leaks
    e = np.exp(-1j * theta[a:b]) * (hann / np.sum(hann))  # under 1e-4 of the orbit into backward 1X, not 1e-2
    f1, b1 = complex(np.sum(z * e)), complex(np.sum(np.conj(z) * e))
    k = min(SMOOTH, len(r))
    rmax = float(np.max(np.convolve(r, np.ones(k) / k, mode="valid")))
    freq, amp = full_spectrum(np.arange(b - a) * dt, z, fast=True)
    whirl = strongest_line(freq, amp) / speed if len(amp) else 1.0
    rmean = float(np.mean(r))
    return rmean, f1, b1, rmax, whirl, abs(f1) ** 2 >= QUASI_PERIODIC * rmean**2


def settled(x, y, theta, p: Plateau, nh: int, dt: float, noise: float, r0: float) -> int:
    """The first sample of dwell ``p`` from which the recording stays as it ends: every window of
    ``nh`` samples from there on (in steps of half a window) shows the last window's regime and
    size. Synchronous windows: mean radius, forward and backward 1X and smoothed maximum radius
    within STATIONARY_SIGMAS of their noise and model floor, or SETTLED_SHARE of the radius (a
    beat of a few um that never decays is stationary too); other windows (a whirl not locked to
    the shaft, whose phasors turn from window to window): mean and maximum radius within
    STATIONARY_SIGMAS of QP_SIGMA of the radius. The whirl frequency within two lines of the
    spectrum throughout. ``p.i1`` where even the last two windows differ."""
    ref = _window(x, y, theta, p.i1 - nh, p.i1, dt, p.speed)
    s_avg = math.hypot(math.sqrt(2.0) * noise / math.sqrt(nh), FLOOR * r0)
    s_max = math.hypot(math.sqrt(2.0) * noise / math.sqrt(SMOOTH), FLOOR * r0)
    bin_ = 2.0 * math.pi / (nh * dt * p.speed)
    first = p.i1
    a = p.i1 - nh - nh // 2
    while a >= p.start:
        w = _window(x, y, theta, a, a + nh, dt, p.speed)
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
        a -= nh // 2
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
    step = decimation(1.0 / dt, w_fast, float(np.max(np.abs(run.speed))), step_s)
    cuts_at = []  # (k, a, target): dwell k is cut from sample a to about target
    if kind == "plateaus":
        # each kept part holds at least enough samples that the probe noise stays under half the
        # model floor of each averaged feature: its uncertainty then within 12% of what the whole
        # dwell gives (a transient window of 0.2 s instead of 1 s cost a contact damping a fifth of
        # its evidence)
        floor_n = int(math.ceil((2.0 * noise / (FLOOR * rig.clearance_m)) ** 2)) * step
        halves = [max(int(math.ceil(kept_half(rig, p.speed) / dt)), floor_n) for p in segs]
        # a dwell is stationary when the recording holds still from the end of its first half on;
        # one that still moves later (a whirl growing for seconds past a Hopf point, a jump into
        # backward whirl) is kept whole: its middle is evidence. The model needs no such care: it
        # is carried over a cut by the once-per-revolution map (forward.Simulator), to the state the
        # whole dwell would have left, so a cut before a growing whirl leaves its seed as it was
        # (a dwell too short to cut is compared whole, and counts as still: its two halves are its own)
        long = [(p.i1 - p.start) > TRIM_OVER * 2 * nh for p, nh in zip(segs, halves)]
        for k, (p, nh) in enumerate(zip(segs, halves)):
            if long[k] and settled(run.x, run.y, theta, p, nh, dt, noise, rig.clearance_m) <= p.start + nh:
                cuts_at.append((k, p.start + nh, p.i1 - nh))
    if step == 1 and not cuts_at:  # nothing to leave out: the recording as it is
        return Compared(run, theta, segs, 1, float(t[-1] - t[0]))
    idx_parts, th_parts, cuts = [], [], []
    cur, shift, junction, rates = 0, 0.0, {}, []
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

    out = []
    for k, p in enumerate(segs):
        mid = at(junction[k]) if k in junction else at(p.i0)
        out.append(Plateau(mid, at(p.i1), p.speed, at(p.start)))
    joins = [(at(junction[k]), c["revolutions_cut"], w) for (k, _, _), c, w in zip(cuts_at, cuts, rates)]
    return Compared(reduced, theta_c, out, step, float(t[-1] - t[0]), cuts, joins)

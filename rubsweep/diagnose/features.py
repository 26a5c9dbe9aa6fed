"""Plateaus, probe noise and the features a recording and a simulation are compared on.

The features of every constant-speed plateau (the steady second half, and the transient after the
ramp into it) are named in :data:`FEATURES`; :class:`FeatureTable` computes them for the recording
and for any simulation of it, and :func:`sigmas` gives each one's uncertainty. Lengths in m,
speeds in rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..spectrum import full_spectrum, relative_velocity

PLATEAU_TOL = 0.003  # relative speed variation within a plateau
MIN_PLATEAU_S = 0.1
FLOOR = 2e-4  # model floor of each length feature, as a fraction of the clearance
NOISE_WINDOW = 1024  # samples per window of the noise estimate
SMOOTH = 15  # samples of the moving average under the radius maxima (noise would bias a raw maximum)
SATURATION_TOL = 0.05  # probe noise sigmas: how near a signal's extreme a sample counts as saturated
QUASI_PERIODIC = 0.9  # forward-1X power share below which a plateau's orbit is not synchronous
QP_SIGMA = 0.03  # uncertainty of every length feature there, as a fraction of the mean radius
QP_CONTACT = 0.05  # and of the contact fraction
SAT_SIGMA = 0.003  # uncertainty floor of the saturated share
VREL_SIGMA = 0.01  # of the sliding-speed ratio (its noise from differentiated displacements is far smaller)

FEATURES = ("fwd1_re", "fwd1_im", "bwd1_re", "bwd1_im", "fwd2_re", "fwd2_im", "bwd2_re", "bwd2_im",
            "dc_x", "dc_y", "r_mean", "r_max", "contact_fraction", "transient_r_std", "transient_r_max", "saturated",
            "whirl_frequency", "vrel_ratio")
J = {name: j for j, name in enumerate(FEATURES)}
LENGTHS = [j for j, f in enumerate(FEATURES) if f not in ("contact_fraction", "saturated", "whirl_frequency", "vrel_ratio")]


@dataclass
class Plateau:
    i0: int  # the steady second half: i0 .. i1
    i1: int
    speed: float  # rad/s
    start: int = 0  # the plateau's first sample (its first half holds the transient after the ramp)


def plateaus(t: np.ndarray, speed: np.ndarray) -> list[Plateau]:
    """Constant-speed stretches of at least MIN_PLATEAU_S; their steady second halves."""
    out = []
    n = len(t)
    i = 0
    while i < n:
        j = i
        ref = speed[i]
        while j + 1 < n and abs(speed[j + 1] - ref) <= PLATEAU_TOL * max(abs(ref), 1e-9):
            j += 1
        if t[j] - t[i] >= MIN_PLATEAU_S and abs(ref) > 0:
            mid = i + (j - i) // 2
            out.append(Plateau(mid, j + 1, float(np.mean(speed[mid:j + 1])), i))
        i = j + 1
    return out


def noise_sigma(x: np.ndarray, y: np.ndarray) -> float:
    """Probe noise (m) from 4th differences, which take out motion that is smooth at the sampling
    rate. The median over windows of NOISE_WINDOW samples: stretches of fast whirl (dry whip), whose
    own 4th differences are not small, or of a saturated probe, whose are zero, do not bias it."""
    d = np.stack([np.diff(x, 4), np.diff(y, 4)])
    nw = d.shape[1] // NOISE_WINDOW
    if nw < 3:
        return float(np.std(d) / math.sqrt(70.0))
    w = d[:, :nw * NOISE_WINDOW].reshape(2, nw, NOISE_WINDOW)
    return float(np.median(np.sqrt(np.mean(w**2, axis=(0, 2)))) / math.sqrt(70.0))


def _smooth(r: np.ndarray) -> np.ndarray:
    if len(r) < SMOOTH:
        return r
    return np.convolve(r, np.ones(SMOOTH) / SMOOTH, mode="valid")


def clip_level(x: np.ndarray, y: np.ndarray) -> float:
    """Where a probe channel saturates (m): the largest |x| or |y|. A saturated DAQ repeats its
    full-scale value exactly, so that is the limit itself; without clipping it is a start."""
    return float(max(np.max(np.abs(x)), np.max(np.abs(y))))


class FeatureTable:
    """The features of every plateau of one recording, for the recording and for any simulation
    of it: (n_plateaus, len(FEATURES)), columns named by :data:`FEATURES`. The shaft-locked
    phasors are computed once.

    The radius maxima, ripple and saturation carry the probe noise, so a simulation is compared
    with noise of the recording's level added. ``saturated`` is the share of a plateau's samples
    within SATURATION_TOL noise of the signal's own extreme |x| or |y|: a saturated DAQ repeats
    its full-scale value exactly, so it is near 0 for a signal that is not clipped and the clipped
    share for one that is. ``whirl_frequency`` is the strongest line of the full spectrum in
    multiples of the speed (+1 synchronous, negative for backward whirl); ``vrel_ratio`` the mean
    sliding speed in contact over the surface speed (Eq. 19: 0 when the rotor rolls on the
    stator, about 1 when it slides; 1 without contact).
    """

    def __init__(self, t: np.ndarray, theta: np.ndarray, r0: float, rd: float, pls: list[Plateau], noise: float):
        self.t, self.r0, self.rd, self.pls, self.tol = t, r0, rd, pls, SATURATION_TOL * noise
        self.e1 = [np.exp(-1j * theta[p.i0:p.i1]) for p in pls]

    def plateau(self, x: np.ndarray, y: np.ndarray, p: Plateau, e1: np.ndarray, top: float) -> dict[str, float]:
        """The features of one plateau, by name."""
        z = x[p.i0:p.i1] + 1j * y[p.i0:p.i1]
        f1 = np.mean(z * e1)
        b1 = np.mean(z * e1.conj())
        f2 = np.mean(z * e1 * e1)
        b2 = np.mean(z * (e1 * e1).conj())
        dc = np.mean(z)
        r = np.abs(z)
        rt = np.hypot(x[p.start:p.i0], y[p.start:p.i0])  # the transient after the ramp into the plateau
        t = self.t[p.i0:p.i1]
        freq, amp = full_spectrum(t, z)
        touch = r > self.r0
        if touch.any():
            vx, vy = np.gradient(z.real, t), np.gradient(z.imag, t)
            vrel = relative_velocity(z.real[touch], z.imag[touch], vx[touch], vy[touch], p.speed, self.rd)
            vratio = float(np.mean(vrel)) / (p.speed * self.rd)
        else:
            vratio = 1.0
        return {
            "fwd1_re": f1.real, "fwd1_im": f1.imag, "bwd1_re": b1.real, "bwd1_im": b1.imag,
            "fwd2_re": f2.real, "fwd2_im": f2.imag, "bwd2_re": b2.real, "bwd2_im": b2.imag,
            "dc_x": dc.real, "dc_y": dc.imag, "r_mean": r.mean(), "r_max": _smooth(r).max(),
            "contact_fraction": float(np.mean(touch)),
            "transient_r_std": float(np.std(rt)) if len(rt) else 0.0,
            "transient_r_max": _smooth(rt).max() if len(rt) else 0.0,
            "saturated": float(np.mean((np.abs(x[p.start:p.i1]) >= top) | (np.abs(y[p.start:p.i1]) >= top))),
            "whirl_frequency": float(freq[np.argmax(amp)] / p.speed) if len(amp) else 1.0,
            "vrel_ratio": vratio,
        }

    def __call__(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        out = np.zeros((len(self.pls), len(FEATURES)))
        top = max(float(np.max(np.abs(x))), float(np.max(np.abs(y)))) - self.tol
        for k, (p, e1) in enumerate(zip(self.pls, self.e1)):
            for name, value in self.plateau(x, y, p, e1, top).items():
                out[k, J[name]] = value
        return out


def sigmas(pls: list[Plateau], noise: float, r0: float, ts: float, rec: np.ndarray) -> np.ndarray:
    """Uncertainty of each feature: the noise of two independent realisations (the recording's and
    the one the simulation is measured with) over the plateau's samples, plus the model floor.
    On a plateau whose recorded orbit is not synchronous (partial rub, backward whirl, dry whip),
    the averages over a finite window depend on where in its beat or whirl the window falls, which
    a tiny parameter change moves: every length feature there gets QP_SIGMA of the mean radius, and
    the plateau counts by its regime and rough size rather than sample by sample."""
    out = np.zeros((len(pls), len(FEATURES)))
    noise = math.sqrt(2.0) * noise
    for k, p in enumerate(pls):
        n = max(p.i1 - p.i0, 1)
        s = math.hypot(noise / math.sqrt(n), FLOOR * r0)
        out[k, :J["r_max"]] = s  # the phasors, orbit centre and mean radius
        out[k, J["r_max"]] = math.hypot(noise / math.sqrt(SMOOTH), FLOOR * r0)  # a maximum of the smoothed radius
        out[k, J["contact_fraction"]] = 0.02 + 1.0 / math.sqrt(n)
        out[k, J["transient_r_std"]] = math.hypot(noise / math.sqrt(max(p.i0 - p.start, 1) / 2.0), FLOOR * r0)
        out[k, J["transient_r_max"]] = out[k, J["r_max"]]
        n_all = max(p.i1 - p.start, 1)
        out[k, J["saturated"]] = SAT_SIGMA + 3.0 * math.sqrt(rec[k, J["saturated"]] / n_all)
        out[k, J["whirl_frequency"]] = 2 * math.pi / (ts * n * p.speed)  # one bin of the full spectrum, in multiples of the speed
        out[k, J["vrel_ratio"]] = VREL_SIGMA
        f1sq = rec[k, J["fwd1_re"]] ** 2 + rec[k, J["fwd1_im"]] ** 2
        if f1sq < QUASI_PERIODIC * rec[k, J["r_mean"]] ** 2:
            out[k, LENGTHS] = np.maximum(out[k, LENGTHS], QP_SIGMA * rec[k, J["r_mean"]])
            out[k, J["contact_fraction"]] = max(out[k, J["contact_fraction"]], QP_CONTACT)
    return out

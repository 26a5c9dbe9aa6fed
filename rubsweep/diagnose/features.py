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
from numba import njit

from ..integrate import writable
from ..layout import C_THETA, C_X, C_Y
from ..spectrum import full_spectrum, rival_line, sample_interval, whirl_lines

PLATEAU_TOL = 0.003  # relative speed variation within a plateau
MIN_PLATEAU_S = 0.1
FLOOR = 2e-4  # model floor of each length feature, as a fraction of the clearance
NOISE_WINDOW = 1024  # samples per window of the noise estimate
SMOOTH = 15  # samples of the moving average under the radius maxima (noise would bias a raw maximum)
SATURATION_TOL = 0.05  # probe noise sigmas: how near a signal's extreme a sample counts as saturated
SATURATED = 0.01  # a plateau with this share of its samples at the probe's extreme is clipped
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
# the averages over a steady window: what a trimmed dwell reads over two windows (the recording's
# whole steady half, the model's kept part without noise); the maxima, ripple, saturation, contact
# share and whirl line carry the noise or the window's length, and are read over one
AVERAGED = list(range(J["r_max"]))  # fwd1, bwd1, fwd2, bwd2 (re, im), dc_x, dc_y, r_mean


@dataclass
class Plateau:
    i0: int  # the steady second half: i0 .. i1
    i1: int
    speed: float  # rad/s
    start: int = 0  # the plateau's first sample (its first half holds the transient after the ramp)


@njit(cache=True)
def _stretches(speed: np.ndarray, tol: float) -> np.ndarray:
    """(first, last) sample of each stretch whose speeds stay within ``tol`` (relative) of its
    first one, in order: one pass over the record (a million samples of a rig test took 1.1 s as
    a Python loop, half of a long recording's setup)."""
    n = len(speed)
    out = np.empty((n, 2), np.int64)
    k, i = 0, 0
    while i < n:
        ref = speed[i]
        bar = tol * max(abs(ref), 1e-9)
        j = i
        while j + 1 < n and abs(speed[j + 1] - ref) <= bar:
            j += 1
        out[k, 0], out[k, 1] = i, j
        k += 1
        i = j + 1
    return out[:k]


def plateaus(t: np.ndarray, speed: np.ndarray) -> list[Plateau]:
    """Constant-speed stretches of at least MIN_PLATEAU_S; their steady second halves."""
    out = []
    for i, j in _stretches(np.ascontiguousarray(speed, np.float64), PLATEAU_TOL):
        if t[j] - t[i] >= MIN_PLATEAU_S and abs(speed[i]) > 0:
            mid = i + (j - i) // 2
            out.append(Plateau(int(mid), int(j + 1), float(np.mean(speed[mid:j + 1])), int(i)))
    return out


PLATEAU_COVER = 0.5  # plateaus covering less of the record than this: the record is read in speed windows
WINDOW_S = 0.2  # a speed window lasts at least this long ...
WINDOW_REVOLUTIONS = 8  # ... and this many revolutions at its speed ...
WINDOW_WHIRLS = 12  # ... and this many periods of the coupled rotor/stator mode
MIN_WINDOWS = 6  # a record too short for this many windows is too short to diagnose


def speed_windows(t: np.ndarray, speed: np.ndarray, w_fast: float) -> list[Plateau]:
    """A record without (enough) constant-speed plateaus, a run-up say, read in consecutive
    windows: each at least WINDOW_S long, WINDOW_REVOLUTIONS revolutions and WINDOW_WHIRLS periods of
    the coupled mode ``w_fast`` (rad/s). A window has no transient part (start = i0)."""
    out = []
    n = len(t)
    i0 = 0
    while i0 < n:
        sp = max(abs(float(speed[i0])), 1e-9)
        dur = max(WINDOW_S, WINDOW_REVOLUTIONS * 2 * math.pi / sp, WINDOW_WHIRLS * 2 * math.pi / w_fast)
        i1 = int(np.searchsorted(t, t[i0] + dur))
        if i1 > n:
            break
        if i1 >= n and out and (t[-1] - t[i0]) < 0.5 * dur:
            break
        i1 = min(i1, n)
        if float(np.mean(speed[i0:i1])) > 0:
            out.append(Plateau(i0, i1, float(np.mean(speed[i0:i1])), i0))
        i0 = i1
    return out if len(out) >= MIN_WINDOWS else []


MIN_PLATEAU_REVS = 3  # a plateau must hold this many revolutions to say anything of the orbit


def segments(t: np.ndarray, speed: np.ndarray, w_fast: float) -> tuple[list[Plateau], str]:
    """The stretches a recording is compared on: its constant-speed plateaus (of MIN_PLATEAU_REVS
    revolutions at least) where they cover at least PLATEAU_COVER of the record (a stepped test
    plan), else speed windows (a run-up)."""
    pls = [p for p in plateaus(t, speed) if p.speed * (t[p.i1 - 1] - t[p.start]) >= 2 * math.pi * MIN_PLATEAU_REVS]
    cover = sum(p.i1 - p.start for p in pls) / max(len(t), 1)
    if pls and cover >= PLATEAU_COVER:
        return pls, "plateaus"
    return speed_windows(t, speed, w_fast), "windows"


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


def clip_level(x: np.ndarray, y: np.ndarray) -> float:
    """Where a probe channel saturates (m): the largest |x| or |y|. A saturated DAQ repeats its
    full-scale value exactly, so that is the limit itself; without clipping it is a start."""
    return float(max(np.max(np.abs(x)), np.max(np.abs(y))))


class FeatureTable:
    """The features of every plateau of one recording, for the recording and for any simulation
    of it: (n_plateaus, len(FEATURES)), columns named by :data:`FEATURES`. The shaft-locked
    phasors are computed once; all but the whirl frequency come from one compiled pass over the
    samples (:func:`_segment_features`).

    The radius maxima, ripple and saturation carry the probe noise, so a simulation is compared
    with noise of the recording's level added. ``saturated`` is the share of a plateau's samples
    within SATURATION_TOL noise of the signal's own extreme |x| or |y|: a saturated DAQ repeats
    its full-scale value exactly, so it is near 0 for a signal that is not clipped and the clipped
    share for one that is. ``whirl_frequency`` is the strongest line of the full spectrum in
    multiples of the speed (+1 synchronous, negative for backward whirl); ``vrel_ratio`` the mean
    sliding speed in contact over the surface speed (Eq. 19: 0 when the rotor rolls on the
    stator, about 1 when it slides; 1 without contact).
    """

    def __init__(self, t: np.ndarray, theta: np.ndarray, r0: float, rd: float, pls: list[Plateau], noise: float,
                 whirl: bool = True):
        self.t, self.r0, self.rd, self.pls, self.tol = t, r0, rd, pls, SATURATION_TOL * noise
        self.whirl = whirl  # False: the whirl frequency is not computed (left 1)
        self.cos, self.sin = np.cos(theta), np.sin(theta)
        # (i0, i1, start, whether its AVERAGED features are computed here)
        self.seg = np.array([[p.i0, p.i1, p.start, 1] for p in pls], dtype=np.int64).reshape(-1, 4)
        self._lean: dict = {}  # the plateaus whose averages are read elsewhere -> seg with them off
        self.speed = np.array([p.speed for p in pls], float)
        self.dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
        self._rad = None  # the radii's buffer (_segment_features), each process its own
        # the plateaus whose whirl line is read, grouped by their length and sample interval: each
        # group one transform (a run-up's windows, most of equal length: a third of its evaluation)
        groups: dict[tuple[int, float], list[int]] = {}
        for k, p in enumerate(pls):
            n = p.i1 - p.i0
            if n >= 4:
                groups.setdefault((n, sample_interval(t[p.i0:p.i1])), []).append(k)
        self._whirl_groups = [(n, h, np.array(ks)) for (n, h), ks in groups.items()]

    def __getstate__(self):
        return dict(self.__dict__, _rad=None)

    def __call__(self, x: np.ndarray, y: np.ndarray, elsewhere: np.ndarray | None = None) -> np.ndarray:
        """The features of x, y (m). ``elsewhere``: the plateaus (indices) whose AVERAGED features
        the caller reads elsewhere (over two windows, noise-free): left 0 here, not computed."""
        seg = self.seg
        if elsewhere is not None and len(elsewhere):
            key = tuple(int(k) for k in elsewhere)
            if key not in self._lean:
                self._lean[key] = self.seg.copy()
                self._lean[key][list(key), 3] = 0
            seg = self._lean[key]
        out = np.zeros((len(self.pls), len(FEATURES)))
        top = _saturation_level(x, y, self.tol)
        if self._rad is None or len(self._rad) != len(x):
            self._rad = np.empty(len(x))
        _segment_features(*(writable(np.ascontiguousarray(a, float)) for a in (x, y, self.cos, self.sin)),
                          writable(seg), writable(self.speed), self.r0, self.rd, top, self.dt, out, self._rad)
        out[:, WHIRL] = 1.0  # (where it is not read: fewer than 4 samples, or whirl=False)
        if self.whirl:
            for n, h, ks in self._whirl_groups:
                Z = np.empty((len(ks), n), complex)
                for j, k in enumerate(ks):
                    p = self.pls[k]
                    Z[j].real, Z[j].imag = x[p.i0:p.i1], y[p.i0:p.i1]
                out[ks, WHIRL] = whirl_lines(h, Z) / self.speed[ks]
        return out

    def rivals(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Each plateau's second line of the full spectrum (:func:`~rubsweep.spectrum.rival_line`):
        (n_plateaus, 2) of its frequency in multiples of the speed and its amplitude over the
        strongest line's."""
        out = np.zeros((len(self.pls), 2))
        for k, p in enumerate(self.pls):
            freq, amp = full_spectrum(self.t[p.i0:p.i1], x[p.i0:p.i1] + 1j * y[p.i0:p.i1], fast=True)
            f2, share = rival_line(freq, amp)
            out[k] = f2 / p.speed, share
        return out


RMAX, CF, TSTD, TMAX, SAT, VREL = (J[k] for k in ("r_max", "contact_fraction", "transient_r_std", "transient_r_max",
                                                 "saturated", "vrel_ratio"))
WHIRL = J["whirl_frequency"]


@njit(cache=True, inline="always")
def smoothed_max(x, y, a, b):
    """The largest SMOOTH-sample moving average of the radius over samples a .. b (the plain
    maximum where there are fewer)."""
    n = max(b - a, 0)
    r = np.empty(n)
    for i in range(n):
        r[i] = math.sqrt(x[a + i] * x[a + i] + y[a + i] * y[a + i])
    return smoothed_radius_max(r, 0, n)


@njit(cache=True, inline="always")
def smoothed_radius_max(r, a, b):
    """:func:`smoothed_max` of the radii ``r`` (computed once for every feature that reads them)."""
    n = b - a
    if n <= 0:
        return 0.0
    if n < SMOOTH:
        m = 0.0
        for i in range(a, b):
            m = max(m, r[i])
        return m
    s = 0.0
    for i in range(a, a + SMOOTH):
        s += r[i]
    best = s
    for i in range(a + SMOOTH, b):
        s += r[i] - r[i - SMOOTH]
        if s > best:
            best = s
    return best / SMOOTH


@njit(cache=True, inline="always")
def _spread(r, a, b):
    """The standard deviation of the radii r[a:b] (m): the transient's spread."""
    m = b - a
    s1, s2 = 0.0, 0.0
    for i in range(a, b):
        s1 += r[i]
        s2 += r[i] * r[i]
    mean = s1 / m
    return math.sqrt(max(s2 / m - mean * mean, 0.0))


@njit(cache=True)
def radius_spread(x, y, a, b):
    """The transient's spread (``transient_r_std``) of samples x, y (m) a .. b - 1: the standard
    deviation of their radius (0 for no samples)."""
    if b <= a:
        return 0.0
    r = np.empty(b - a)
    for i in range(b - a):
        r[i] = math.sqrt(x[a + i] * x[a + i] + y[a + i] * y[a + i])
    return _spread(r, 0, b - a)


@njit(cache=True, inline="always")
def _i0e_i1e(u):
    """exp(-u) I0(u) and exp(-u) I1(u) for u >= 0 (Abramowitz and Stegun 9.8.1-9.8.4, relative
    error under 2e-7)."""
    if u <= 3.75:
        t = (u / 3.75) ** 2
        i0 = 1.0 + t * (3.5156229 + t * (3.0899424 + t * (1.2067492 + t * (0.2659732 + t * (0.0360768 + t * 0.0045813)))))
        i1 = u * (0.5 + t * (0.87890594 + t * (0.51498869 + t * (0.15084934 + t * (0.02658733 + t * (0.00301532
                                                                                                    + t * 0.00032411))))))
        e = math.exp(-u)
        return i0 * e, i1 * e
    t = 3.75 / u
    g = 1.0 / math.sqrt(u)
    i0 = g * (0.39894228 + t * (0.01328592 + t * (0.00225319 + t * (-0.00157565 + t * (0.00916281 + t * (
        -0.02057706 + t * (0.02635537 + t * (-0.01647633 + t * 0.00392377))))))))
    i1 = g * (0.39894228 + t * (-0.03988024 + t * (-0.00362018 + t * (0.00163801 + t * (-0.01031555 + t * (
        0.02282967 + t * (-0.02895312 + t * (0.01787654 - t * 0.00420059))))))))
    return i0, i1


@njit(cache=True, inline="always")
def rice_mean(rho, sigma):
    """The mean radius (m) of a point at radius ``rho`` (m) measured with Gaussian noise of
    ``sigma`` (m) on each axis: the Rice distribution's, sigma sqrt(pi/2) L_1/2(-rho^2 / 2 sigma^2);
    rho + sigma^2 / (2 rho) far from the origin, 1.25 sigma at it. A model read noise-free takes
    it for each sample's radius: the mean radius of an orbit off the centre, whose radius varies
    over a revolution, is not biased by sigma^2 / (2 r_mean) but by the mean of sigma^2 / (2 r)."""
    if sigma <= 0.0:
        return rho
    k = rho / sigma
    if k > 8.0:  # its asymptotic series, to 3e-9 sigma there
        q = 1.0 / (k * k)
        return rho * (1.0 + q * (0.5 + q * (0.125 + q * (0.1875 + q * (75.0 / 128.0 + q * 735.0 / 256.0)))))
    u = 0.25 * k * k
    i0, i1 = _i0e_i1e(u)
    return sigma * math.sqrt(0.5 * math.pi) * ((1.0 + 2.0 * u) * i0 + 2.0 * u * i1)


@njit(cache=True)
def expected_spread(x, y, a, b, sigma):
    """The transient's spread that samples x, y (m, noise-free) a .. b - 1 would show measured with
    Gaussian noise of ``sigma`` (m) on each axis: sqrt(mean E[R^2] - (mean E[R])^2), with E[R^2] =
    rho^2 + 2 sigma^2 and E[R] the Rice mean (:func:`rice_mean`), each sample's radius R. Its own
    fluctuation (the noise's, over the samples) is left out: a model read this way is compared
    with the recording's spread at the recording's full rate, one realisation of noise."""
    m = b - a
    if m <= 0:
        return 0.0
    s1, s2 = 0.0, 0.0
    for i in range(a, b):
        rho2 = x[i] * x[i] + y[i] * y[i]
        s1 += rice_mean(math.sqrt(rho2), sigma)
        s2 += rho2 + 2.0 * sigma * sigma
    mean = s1 / m
    return math.sqrt(max(s2 / m - mean * mean, 0.0))


@njit(cache=True)
def expected_spreads(x, y, a, b, sigma):
    """:func:`expected_spread` of samples a[k] .. b[k] - 1 for each k, in one call."""
    out = np.empty(len(a))
    for k in range(len(a)):
        out[k] = expected_spread(x, y, a[k], b[k], sigma)
    return out


@njit(cache=True, inline="always")
def _averaged_at(x, y, c, s, v, sigma):
    """The AVERAGED products of one sample (x, y, shaft angle's cos c and sin s) into ``v``:
    z e^-i theta, z e^i theta, z e^-2i theta, z e^2i theta (re, im), z, |z|; with ``sigma`` > 0
    (a noise-free model read as a recording with that noise, m) the radius measured so, on average
    (:func:`rice_mean`): the noise's bias of every other product is nothing."""
    _products_at(x, y, c, s, rice_mean(math.sqrt(x * x + y * y), sigma), v)


@njit(cache=True, inline="always")
def _products_at(x, y, c, s, r, v):
    """:func:`_averaged_at` with the sample's radius ``r`` given."""
    c2, s2 = c * c - s * s, 2.0 * c * s
    v[0], v[1] = x * c + y * s, y * c - x * s
    v[2], v[3] = x * c - y * s, y * c + x * s
    v[4], v[5] = x * c2 + y * s2, y * c2 - x * s2
    v[6], v[7] = x * c2 - y * s2, y * c2 + x * s2
    v[8], v[9], v[10] = x, y, r


@njit(cache=True)
def _segment_features(x, y, c1, s1, seg, speed, r0, rd, top, dt, out, rad):
    """All features but the whirl frequency, for every segment (i0, i1, start, averaged) of ``seg``:
    the steady part i0 .. i1, the transient start .. i0, the AVERAGED features left 0 where
    ``averaged`` is 0 (read elsewhere). c1, s1: cos and sin of the shaft angle.
    ``rad``: a buffer as long as x for the radii, each computed once for every feature that
    reads it (the phasors' products, both maxima, the transient's spread: three square roots a
    sample had been a third of the features' time)."""
    v = np.empty(11)
    acc = np.empty(11)
    for k in range(seg.shape[0]):
        i0, i1, st = seg[k, 0], seg[k, 1], seg[k, 2]
        for i in range(min(st, i0), i1):
            rad[i] = math.sqrt(x[i] * x[i] + y[i] * y[i])
        n = i1 - i0
        vsum = 0.0
        acc[:] = 0.0
        touch = 0
        avg = seg[k, 3] != 0
        for i in range(i0, i1):
            zx, zy = x[i], y[i]
            r = rad[i]
            if avg:
                _products_at(zx, zy, c1[i], s1[i], r, v)  # the phasors' products, the centre and the radius
                for j in range(11):
                    acc[j] += v[j]
            if r > r0:
                touch += 1
                # velocity: central differences inside, one-sided at the ends (as numpy.gradient)
                if i == i0:
                    vx, vy = (x[i + 1] - x[i]) / dt, (y[i + 1] - y[i]) / dt
                elif i == i1 - 1:
                    vx, vy = (x[i] - x[i - 1]) / dt, (y[i] - y[i - 1]) / dt
                else:
                    vx, vy = (x[i + 1] - x[i - 1]) / (2.0 * dt), (y[i + 1] - y[i - 1]) / (2.0 * dt)
                vsum += speed[k] * rd + (zx * vy - zy * vx) / r
        o = out[k]
        for j in range(11):  # AVERAGED: the features' first 11 columns, in _averaged_at's order
            o[j] = acc[j] / n
        o[RMAX] = smoothed_radius_max(rad, i0, i1)
        o[CF] = touch / n
        o[VREL] = (vsum / touch) / (speed[k] * rd) if touch > 0 else 1.0
        if i0 > st:
            o[TSTD] = _spread(rad, st, i0)
            o[TMAX] = smoothed_radius_max(rad, st, i0)
        o[SAT] = _saturated(x, y, st, i1, top)


@njit(cache=True, inline="always")
def _saturated(x, y, a, b, top):
    """The share of samples a .. b - 1 with |x| or |y| at ``top`` or beyond."""
    sat = 0
    for i in range(a, b):
        if abs(x[i]) >= top or abs(y[i]) >= top:
            sat += 1
    return sat / max(b - a, 1)


@njit(cache=True)
def _saturated_shares(x, y, seg, top, out):
    """:func:`_saturated` of every segment (i0, i1, start) of ``seg``, from its start."""
    for k in range(seg.shape[0]):
        out[k] = _saturated(x, y, seg[k, 2], seg[k, 1], top)


def _saturation_level(x: np.ndarray, y: np.ndarray, tol: float) -> float:
    """The level (m) at or beyond which a sample counts as saturated: the signal's own extreme
    |x| or |y|, less ``tol`` (a saturated DAQ repeats its full-scale value exactly)."""
    return max(float(np.max(np.abs(x))), float(np.max(np.abs(y)))) - tol


def saturated(x: np.ndarray, y: np.ndarray, pls: list[Plateau], noise: float) -> np.ndarray:
    """Per segment, the ``saturated`` feature of x, y (m), as :class:`FeatureTable` gives it,
    without the others (the setup's check for a clipped recording, on every sample of it)."""
    out = np.zeros(len(pls))
    if len(pls):
        top = _saturation_level(x, y, SATURATION_TOL * noise)
        seg = np.array([[p.i0, p.i1, p.start] for p in pls], dtype=np.int64)
        _saturated_shares(writable(np.ascontiguousarray(x, float)), writable(np.ascontiguousarray(y, float)), seg, top, out)
    return out


@njit(cache=True, inline="always")
def _mean_products(x, y, theta, e, out, sigma):
    """Plain means of the AVERAGED products over the samples x, y (scaled by ``e``) at shaft angles
    ``theta`` (as _segment_features takes them; the radius as :func:`_averaged_at` with ``sigma``)."""
    v = np.empty(11)
    for j in range(11):
        out[j] = 0.0
    for i in range(len(x)):
        _averaged_at(x[i] * e, y[i] * e, math.cos(theta[i]), math.sin(theta[i]), v, sigma)
        for j in range(11):
            out[j] += v[j]
    for j in range(11):
        out[j] /= max(len(x), 1)


@njit(cache=True)
def _averaged(x, y, theta, out, sigma):
    """:func:`_mean_products` of samples x, y (m) at shaft angles theta."""
    _mean_products(x, y, theta, 1.0, out, sigma)


@njit(cache=True)
def _averaged_rows(samples, a, b, e, out, sigma):
    """:func:`_mean_products` of rows a .. b-1 of a kernel's samples, x and y scaled by ``e``."""
    _mean_products(samples[a:b, C_X], samples[a:b, C_Y], samples[a:b, C_THETA], e, out, sigma)


class AveragedFeatures:
    """The AVERAGED features of a model's samples (dimensionless x, y times ``e``: m) through no
    measuring chain: a once-per-revolution map's ``feats`` that reads a run's samples where the
    kernel wrote them (``of_samples``: a Python function of x, y and theta took 25 us a revolution,
    a fifth of a long recording's carries). ``sigma``: the noise (m) the model is read as if
    measured with, on average (:func:`_averaged_at`)."""

    def __init__(self, e: float, sigma: float = 0.0):
        self.e, self.sigma = float(e), float(sigma)

    def __call__(self, xd: np.ndarray, yd: np.ndarray, th: np.ndarray) -> np.ndarray:
        return averaged(xd * self.e, yd * self.e, th, self.sigma)

    def of_samples(self, samples: np.ndarray, a: int, b: int) -> np.ndarray:
        """The features of rows a .. b - 1 of a kernel's samples."""
        out = np.empty(len(AVERAGED))
        _averaged_rows(samples, a, b, self.e, out, self.sigma)
        return out


def averaged(x: np.ndarray, y: np.ndarray, theta: np.ndarray, sigma: float = 0.0) -> np.ndarray:
    """The AVERAGED features (fwd1, bwd1, fwd2, bwd2 as re, im; dc_x, dc_y, r_mean) of samples x, y
    (m) at shaft angles ``theta`` (rad), as :func:`_segment_features` gives them for a window; with
    ``sigma`` (m), as a noise-free model measured with that noise would give them on average."""
    out = np.empty(len(AVERAGED))
    _averaged(*(writable(np.ascontiguousarray(a, float)) for a in (x, y, theta)), out, float(sigma))
    return out


@njit(cache=True)
def _angle_means(x, y, theta, cos, sin, first, revs, out, sigma):
    """The trapezoid rule in the angle of :func:`angle_means`, window k from sample first[k] over
    revs[k] whole revolutions."""
    va, vb, ve = np.empty(11), np.empty(11), np.empty(11)
    n = len(theta)
    for k in range(len(first)):
        a = first[k]
        end = theta[a] + 2.0 * math.pi * revs[k]
        b = np.searchsorted(theta, end, side="right")  # theta[b - 1] <= end < theta[b]
        b = min(max(b, a + 2), n - 1)
        frac = (end - theta[b - 1]) / (theta[b] - theta[b - 1])
        for j in range(11):
            out[k, j] = 0.0
        _averaged_at(x[a], y[a], cos[a], sin[a], va, sigma)
        for i in range(a, b - 1):
            _averaged_at(x[i + 1], y[i + 1], cos[i + 1], sin[i + 1], vb, sigma)
            d = theta[i + 1] - theta[i]
            for j in range(11):
                out[k, j] += 0.5 * (va[j] + vb[j]) * d
                va[j] = vb[j]
        # the last interval up to where the revolutions end, the value there linear between samples
        _averaged_at(x[b], y[b], cos[b], sin[b], vb, sigma)
        d = end - theta[b - 1]
        for j in range(11):
            ve[j] = va[j] + frac * (vb[j] - va[j])
            out[k, j] += 0.5 * (va[j] + ve[j]) * d
            out[k, j] /= end - theta[a]


def angle_means(x: np.ndarray, y: np.ndarray, theta: np.ndarray, windows: list[tuple[int, int]],
                cos_sin: tuple[np.ndarray, np.ndarray] | None = None, sigma: float = 0.0) -> np.ndarray:
    """The AVERAGED features of each window (a, revs) of samples x, y (m) at shaft angles ``theta``
    (rad, continuous): means over exactly ``revs`` revolutions from sample a, by the trapezoid rule
    in the angle, the last interval cut where the angle completes them. A plain mean over samples
    spans a whole number of revolutions only to within a sample, and the orbit's own forward 1X
    leaks that share of itself into every other average (up to half the model floor over tens of
    revolutions at 200 samples a revolution); over whole revolutions exactly, the trapezoid rule
    leaves the square of it. ``cos_sin``: cos and sin of ``theta``, where the caller keeps them.
    ``sigma`` (m): as a noise-free model measured with that noise would give them on average
    (:func:`_averaged_at`)."""
    out = np.zeros((len(windows), len(AVERAGED)))
    if windows:
        theta = np.ascontiguousarray(theta, float)
        c, s = cos_sin if cos_sin is not None else (np.cos(theta), np.sin(theta))
        first = np.array([w[0] for w in windows], dtype=np.int64)
        revs = np.array([w[1] for w in windows], dtype=np.int64)
        _angle_means(*(writable(np.ascontiguousarray(a, float)) for a in (x, y, theta, c, s)), first, revs, out,
                     float(sigma))
    return out


SYNC_ORDERS = 8  # harmonics of the shaft angle in the synchronous part of an orbit: -8X .. 8X
# the whirl frequency is the strongest line; where the second comes within this share of it (a partial
# rub's forward 1X and its backward line, equal at the speed the whirl turns), which one a window shows
# is a tie, and its sigma widens linearly towards TIE_WIDTH of the two lines' distance at an equal
# pair: one window's line flipping between them had carried 814 of a run-up's chi^2 of 1,750, a cost
# least squares cannot cross (blind seed 16 case 12)
LINE_TIE = 0.5
TIE_WIDTH = 0.5
UNLOCKED = 0.02  # RMS of the orbit not locked to the shaft above this share of the mean radius: not synchronous


def carries_1x(f1sq, r_mean, motion=None):
    """Whether an orbit's forward 1X (of power ``f1sq``, m^2) carries QUASI_PERIODIC of its power:
    about the origin (``r_mean`` squared), or about its own centre (``motion``, the mean of
    |z - mean z|^2, where given). A side load or an offset stator holds a period-1 orbit hundreds
    of um off the bore's centre, its 1X circle a fraction of its mean radius: synchronous all the
    same, its averages as steady as a centred orbit's."""
    ok = np.asarray(f1sq) >= QUASI_PERIODIC * np.asarray(r_mean) ** 2
    if motion is not None:
        ok = ok | (np.asarray(f1sq) >= QUASI_PERIODIC * np.asarray(motion))
    return ok


def orbit_power(z: np.ndarray, noise: float = 0.0):
    """The power of an orbit z = x + iy about its own centre, mean |z - mean z|^2 (m^2), with the
    noise's 2 noise^2 taken out (0 for no samples); of each row where z has rows (an array)."""
    z = np.asarray(z)
    if z.shape[-1] == 0:
        return 0.0 if z.ndim == 1 else np.zeros(z.shape[0])
    p = np.maximum(np.mean(np.abs(z - np.mean(z, axis=-1, keepdims=True)) ** 2, axis=-1) - 2.0 * noise**2, 0.0)
    return float(p) if z.ndim == 1 else p


def motion_power(x: np.ndarray, y: np.ndarray, pls: list[Plateau], noise: float) -> np.ndarray:
    """Per plateau, :func:`orbit_power` of the recorded orbit over its steady part."""
    return np.array([orbit_power(x[p.i0:p.i1] + 1j * y[p.i0:p.i1], noise) for p in pls], float)


def unlocked_share(x: np.ndarray, y: np.ndarray, theta: np.ndarray, pls: list[Plateau], noise: float) -> np.ndarray:
    """Per plateau, the RMS of the orbit that is not locked to the shaft (the orbit less its
    shaft-locked part, the harmonics -8X .. 8X of the shaft angle, with the noise taken out), as a
    share of the mean radius. A synchronous orbit, circular or not (full annular rub, period-1
    partial rub), has none; quasi-periodic partial rub, backward whirl and dry whip have much."""
    out = np.zeros(len(pls))
    orders = np.arange(-SYNC_ORDERS, SYNC_ORDERS + 1)
    for k, p in enumerate(pls):
        z = x[p.i0:p.i1] + 1j * y[p.i0:p.i1]
        e = np.exp(1j * np.outer(theta[p.i0:p.i1], orders))
        c, *_ = np.linalg.lstsq(e, z, rcond=None)
        res = np.mean(np.abs(z - e @ c) ** 2) - 2.0 * noise**2
        out[k] = math.sqrt(max(res, 0.0)) / max(float(np.mean(np.abs(z))), 1e-300)
    return out


def sigmas(pls: list[Plateau], noise: float, r0: float, ts: float, rec: np.ndarray,
           unlocked: np.ndarray | None = None, phase_sigma: np.ndarray | None = None,
           long_n: dict | None = None, rivals: np.ndarray | None = None, motion: np.ndarray | None = None,
           spread_n: dict | None = None) -> np.ndarray:
    """Uncertainty of each feature: the noise of two independent realisations (the recording's and
    the one the simulation is measured with) over the plateau's samples, plus the model floor.
    On a plateau whose recorded orbit is not synchronous (partial rub, backward whirl, dry whip),
    the averages over a finite window depend on where in its beat or whirl the window falls, which
    a tiny parameter change moves: every length feature there gets QP_SIGMA of the mean radius, and
    the plateau counts by its regime and rough size rather than sample by sample. Not synchronous:
    forward 1X under QUASI_PERIODIC of the power (about the origin, and about the orbit's centre
    where ``motion`` gives its power there: :func:`carries_1x`), or more than UNLOCKED of the orbit
    not locked to the shaft (:func:`unlocked_share`). Where the recording says how well its shaft angle is
    known (``phase_sigma``, rad, of a keyphasor-only rig file), a shaft-locked phasor of order q
    gains q |phasor| phase_sigma in quadrature. ``long_n``: plateau -> samples of the recording's
    window of its AVERAGED features, where it is read over two windows (a trimmed dwell, compared
    with the model's noise-free ones): one realisation of noise over that many samples.
    ``rivals``: each plateau's second line of the recorded full spectrum (:meth:`FeatureTable.rivals`);
    where it comes within LINE_TIE of the strongest, which of the two is the whirl frequency is a
    tie a trifle settles, and its sigma widens towards TIE_WIDTH of the distance between them.
    ``spread_n``: plateau -> samples of the recording's transient, where its spread is read at the
    full rate against the model's noise-free one: one realisation of noise over that many samples."""
    out = np.zeros((len(pls), len(FEATURES)))
    noise = math.sqrt(2.0) * noise
    for k, p in enumerate(pls):
        n = max(p.i1 - p.i0, 1)
        s = math.hypot(noise / math.sqrt(n), FLOOR * r0)
        out[k, :J["r_max"]] = s  # the phasors, orbit centre and mean radius
        if long_n and k in long_n:  # the recording's noise over its long window; the model's has none
            out[k, AVERAGED] = math.hypot(noise / math.sqrt(2.0 * long_n[k]), FLOOR * r0)
        out[k, J["r_max"]] = math.hypot(noise / math.sqrt(SMOOTH), FLOOR * r0)  # a maximum of the smoothed radius
        out[k, J["contact_fraction"]] = 0.02 + 1.0 / math.sqrt(n)
        out[k, J["transient_r_std"]] = math.hypot(noise / math.sqrt(max(p.i0 - p.start, 1) / 2.0), FLOOR * r0)
        if spread_n and k in spread_n:  # the recording's noise over its full rate; the model's has none
            out[k, J["transient_r_std"]] = math.hypot(noise / math.sqrt(max(spread_n[k], 1)), FLOOR * r0)
        out[k, J["transient_r_max"]] = out[k, J["r_max"]]
        n_all = max(p.i1 - p.start, 1)
        out[k, J["saturated"]] = SAT_SIGMA + 3.0 * math.sqrt(rec[k, J["saturated"]] / n_all)
        out[k, J["whirl_frequency"]] = 2 * math.pi / (ts * n * p.speed)  # one bin of the full spectrum (the line itself is read to a fraction of one)
        out[k, J["vrel_ratio"]] = VREL_SIGMA
        if rivals is not None and rivals[k, 1] > LINE_TIE:
            w = TIE_WIDTH * (rivals[k, 1] - LINE_TIE) / (1.0 - LINE_TIE)
            gap = abs(rec[k, J["whirl_frequency"]] - rivals[k, 0])
            out[k, J["whirl_frequency"]] = math.hypot(out[k, J["whirl_frequency"]], w * gap)
        if phase_sigma is not None:  # a shaft angle known to d rad turns a phasor of order q by q d
            d = float(np.mean(phase_sigma[p.i0:p.i1]))
            for name, q in (("fwd1", 1), ("bwd1", 1), ("fwd2", 2), ("bwd2", 2)):
                amp = math.hypot(rec[k, J[f"{name}_re"]], rec[k, J[f"{name}_im"]])
                for part in ("re", "im"):
                    out[k, J[f"{name}_{part}"]] = math.hypot(out[k, J[f"{name}_{part}"]], q * amp * d)
        f1sq = rec[k, J["fwd1_re"]] ** 2 + rec[k, J["fwd1_im"]] ** 2
        if (not carries_1x(f1sq, rec[k, J["r_mean"]], None if motion is None else motion[k])
                or (unlocked is not None and unlocked[k] > UNLOCKED)):
            out[k, LENGTHS] = np.maximum(out[k, LENGTHS], QP_SIGMA * rec[k, J["r_mean"]])
            out[k, J["contact_fraction"]] = max(out[k, J["contact_fraction"]], QP_CONTACT)
    return out


def warm() -> None:
    """Compile the feature kernels now, for the argument types the diagnosis passes (or load them
    from numba's cache), as :func:`rubsweep.simulate.warm` does the simulation kernels: every
    process that runs a diagnosis otherwise compiles them at its first one (4 s)."""
    from numba import types

    a1, a2 = types.float64[::1], types.float64[:, ::1]
    i1, i2, f, i = types.int64[::1], types.int64[:, ::1], types.float64, types.int64
    _segment_features.compile((a1, a1, a1, a1, i2, a1, f, f, f, f, a2, a1))
    _angle_means.compile((a1, a1, a1, a1, a1, i1, i1, a2, f))
    _averaged.compile((a1, a1, a1, a1, f))
    _averaged_rows.compile((a2, i, i, f, a1, f))
    smoothed_max.compile((a1, a1, i, i))
    smoothed_radius_max.compile((a1, i, i))
    radius_spread.compile((a1, a1, i, i))
    expected_spread.compile((a1, a1, i, i, f))
    expected_spreads.compile((a1, a1, i1, i1, f))

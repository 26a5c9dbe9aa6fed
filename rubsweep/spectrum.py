"""Full spectrum of x + iy and the orbit features the classifier decides on.

The full spectrum is the two-sided spectrum of Z = X + iY: a positive frequency is forward
whirl (with the rotation), a negative one backward whirl. Frequencies are in rad per unit time
of the input (tau for dimensionless runs, s for SI) and reported as multiples of the rotor
speed Omega.
"""

from __future__ import annotations

import functools
import math

import numpy as np

# a sample counts as rolling when |vrel| is below this fraction of the surface speed Omega*Rd
# (only for files without the simulator's exact stick flag)
ROLLING_VREL_FRACTION = 0.01


def full_spectrum(t: np.ndarray, z: np.ndarray, pad: int = 1, fast: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Signed angular frequencies (sorted) and amplitudes of Z, Hann-windowed.

    A whirl A exp(i w t) shows a peak of height ~|A| at +w (forward) or -w (backward).
    ``pad`` > 1 zero-pads to pad times the length (a smoother curve, not more resolution).
    ``fast`` pads further, to the next length of small prime factors (under 1% more for the
    lengths of a plateau: the same line, read five times faster than at a length such as the
    prime 2503).
    """
    n = len(z)
    if n < 4:
        return np.zeros(0), np.zeros(0)
    dt = sample_interval(t)
    win = hann(n)
    m = _fast_length(n * pad) if fast else n * pad
    spec = np.fft.fftshift(np.fft.fft((z - z.mean()) * win, m)) / win.sum()
    return _frequencies(m, float(dt)), np.abs(spec)


@functools.lru_cache(maxsize=64)
def _fast_length(n: int) -> int:
    from scipy.fft import next_fast_len

    return next_fast_len(n)


@functools.lru_cache(maxsize=64)
def _frequencies(m: int, dt: float) -> np.ndarray:
    """The sorted signed angular frequencies of an m-point FFT at sample interval dt (read-only)."""
    freq = np.fft.fftshift(np.fft.fftfreq(m, dt)) * 2.0 * math.pi
    freq.flags.writeable = False
    return freq


def _vertex(amp: np.ndarray, k: int) -> tuple[float, float]:
    """The vertex of the parabola through the log amplitudes of bin k and the two beside it: its
    offset from bin k (in bins) and its height. (0, amp[k]) where there is no such parabola (an
    edge bin, an empty neighbour, no maximum)."""
    if 0 < k < len(amp) - 1 and amp[k - 1] > 0 and amp[k + 1] > 0:
        a, b, c = np.log(amp[k - 1:k + 2])
        den = a - 2.0 * b + c
        if den < 0:
            return 0.5 * (a - c) / den, float(np.exp(b - 0.125 * (a - c) ** 2 / den))
    return 0.0, float(amp[k])


def _line(freq: np.ndarray, amp: np.ndarray, k: int) -> tuple[float, float]:
    """The line at bin k, read between bins: its frequency and height."""
    off, height = _vertex(amp, k)
    step = freq[k + 1] - freq[k] if k + 1 < len(freq) else 0.0
    return float(freq[k] + off * step), height


def strongest_line(freq: np.ndarray, amp: np.ndarray) -> float:
    """The frequency of the strongest line of a Hann-windowed spectrum (rad/s), between bins: a
    parabola through the log amplitudes of its bin and the two beside it. Unlike the bin itself,
    it moves smoothly with the whirl, so a fit can follow it (a line's frequency to a fraction of a
    bin, not to a bin)."""
    return _line(freq, amp, int(np.argmax(amp)))[0]


def sample_interval(t: np.ndarray) -> float:
    """The mean sample interval (s) of the times ``t`` (2 or more) that a window's spectrum is read at:
    its span over its intervals. One expression for every reader, so that windows grouped by it
    (:class:`~rubsweep.diagnose.features.FeatureTable`) read the line each reads alone, bit for bit."""
    return float((t[-1] - t[0]) / (len(t) - 1))


def whirl_line(t: np.ndarray, z: np.ndarray) -> float | None:
    """``strongest_line(*full_spectrum(t, z, fast=True))`` (rad/s; None for fewer than 4 samples),
    without building the sorted spectrum of amplitudes: the strongest bin by its power, found in
    the transform's own order (the sorted spectrum's first half is its second), its line read
    from it and its two neighbours' amplitudes as the sorted spectrum gives them. The same line
    but where two bins tie to the last bit (a spectrum of round-off). A plateau's spectrum took a
    third of an evaluation's features, most of it in the amplitudes of every bin, to read three."""
    n = len(z)
    if n < 4:
        return None
    return float(whirl_lines(sample_interval(t), np.asarray(z)[None, :])[0])


def whirl_lines(dt: float, Z: np.ndarray) -> np.ndarray:
    """:func:`whirl_line` of each row of ``Z`` (windows of 4 samples or more, ``dt`` apart): one
    transform of them all (a dwell's stationarity windows, some forty of them)."""
    n = Z.shape[1]
    win = hann(n)
    m = _fast_length(n)
    spec = np.fft.fft((Z - Z.mean(axis=1, keepdims=True)) * win, m, axis=1)
    p = spec.real**2 + spec.imag**2  # (the power: the amplitude's order, without a square root a bin)
    h = m - m // 2  # the sorted spectrum is p[h:], then p[:h]
    freq = _frequencies(m, float(dt))
    out = np.empty(len(Z))
    for r in range(len(Z)):
        i1, i2 = int(np.argmax(p[r, h:])), int(np.argmax(p[r, :h]))
        i = i1 if p[r, h + i1] >= p[r, i2] else m // 2 + i2  # the strongest's place in it (the first, as argmax there)
        lo, hi = max(i - 1, 0), min(i + 2, m)
        amp = np.abs(spec[r, (np.arange(lo, hi) - m // 2) % m] / win.sum())  # full_spectrum's amplitudes there
        out[r] = _line(freq[lo:hi], amp, i - lo)[0]
    return out


def rival_line(freq: np.ndarray, amp: np.ndarray, apart: int = 3) -> tuple[float, float]:
    """The second line of a spectrum: the frequency of its strongest peak at least ``apart`` bins
    from the strongest (rad/s, between bins as :func:`strongest_line`) and its height over the
    strongest's, both read between bins (0 to 1; 0 where there is no other peak). Where it is near 1
    the strongest line is a tie: which of the two a window shows is set by a trifle, not by the whirl."""
    k = int(np.argmax(amp)) if len(amp) else 0
    if len(amp) < 3 or amp[k] <= 0:
        return float(freq[k]) if len(amp) else 0.0, 0.0
    peak = np.zeros(len(amp), bool)
    peak[1:-1] = (amp[1:-1] >= amp[:-2]) & (amp[1:-1] >= amp[2:])
    peak[max(k - apart, 0):k + apart + 1] = False
    if not peak.any():
        return float(freq[k]), 0.0
    f2, h2 = _line(freq, amp, int(np.argmax(np.where(peak, amp, -1.0))))
    return f2, h2 / _line(freq, amp, k)[1]


@functools.lru_cache(maxsize=32)
def hann(n: int) -> np.ndarray:
    """np.hanning(n), kept for the lengths in use (read-only: shared by every caller)."""
    w = np.hanning(n)
    w.flags.writeable = False
    return w


def harmonics_1x(t: np.ndarray, z: np.ndarray, w: float, phase: np.ndarray | None = None) -> tuple[complex, complex]:
    """Forward and backward 1X complex amplitudes together (one complex exponential for both)."""
    e = np.exp(-1j * (w * t if phase is None else phase))
    n = len(z)
    return complex(np.dot(z, e) / n), complex(np.dot(z, np.conj(e)) / n)


def relative_velocity(x, y, vx, vy, omega: float, Rd: float) -> np.ndarray:
    """vrel = Omega Rd + R phi' = Omega Rd + (X Y' - Y X') / R, Eq. (19) of the paper."""
    r = np.hypot(x, y)
    with np.errstate(invalid="ignore", divide="ignore"):
        vt = np.where(r > 0, (x * vy - y * vx) / np.where(r > 0, r, 1.0), 0.0)
    return omega * Rd + vt


def orbit_features(t, x, y, omega: float, R0: float, Rd: float, *, vx=None, vy=None, stick=None, phase=None) -> dict:
    """Features of a steady orbit sampled at times t (uniform spacing).

    Radii are in the units of x, y (R0 in the same units); frequencies as multiples of omega.
    Velocities are differentiated from x, y when not given; rolling is the simulator's stick flag
    when given, else |vrel| < ROLLING_VREL_FRACTION * omega * Rd. ``phase`` is the shaft angle per
    sample when the speed varies (1X is then taken along it).
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    z = x + 1j * y
    r = np.abs(z)
    if vx is None or vy is None:
        vx = np.gradient(x, t)
        vy = np.gradient(y, t)
    contact = r > R0
    cf = float(contact.mean()) if len(r) else 0.0
    r2 = np.where(r > 0, r * r, np.inf)
    whirl = float(np.mean((x * vy - y * vx) / r2)) if len(r) else math.nan
    vrel = relative_velocity(x, y, vx, vy, omega, Rd)
    if stick is None:
        stick = np.abs(vrel) < ROLLING_VREL_FRACTION * max(omega * Rd, 1e-300)
    n_contact = int(contact.sum())
    rolling = float(np.sum(stick & contact) / n_contact) if n_contact else 0.0
    # stick-slip transitions: changes of the rolling flag while in contact
    sc = (stick & contact).astype(np.int8)
    transitions = int(np.sum(np.abs(np.diff(sc))[contact[1:] & contact[:-1]])) if len(sc) > 1 else 0
    feats = {
        "contact_fraction": cf,
        "r_min": float(r.min()),
        "r_max": float(r.max()),
        "r_mean": float(r.mean()),
        "rolling_fraction": rolling,
        "stick_slip_transitions": transitions,
        "vrel_mean": float(np.mean(vrel[contact])) if n_contact else math.nan,
        "vrel_min": float(np.min(vrel[contact])) if n_contact else math.nan,
        "vrel_max": float(np.max(vrel[contact])) if n_contact else math.nan,
        "x_mean": float(x.mean()),
        "y_mean": float(y.mean()),
    }
    power = float(np.mean(r * r)) if len(r) else 0.0
    if omega > 0:
        freq, amp = full_spectrum(t, z)
        fwd, bwd = harmonics_1x(t, z, omega, phase)
        k = int(np.argmax(amp)) if len(amp) else 0
        feats.update(
            dominant_frequency=float(freq[k] / omega) if len(amp) else math.nan,
            dominant_amplitude=float(amp[k]) if len(amp) else math.nan,
            fwd_1x=abs(fwd),
            bwd_1x=abs(bwd),
            fwd_1x_phase_deg=math.degrees(math.atan2(fwd.imag, fwd.real)),
            fwd_1x_fraction=abs(fwd) ** 2 / power if power > 0 else 0.0,
            whirl_speed=whirl / omega,
        )
    else:
        feats.update(
            dominant_frequency=math.nan, dominant_amplitude=math.nan, fwd_1x=0.0, bwd_1x=0.0,
            fwd_1x_phase_deg=math.nan, fwd_1x_fraction=0.0, whirl_speed=math.nan,
        )
    feats["whirl_rate"] = whirl
    return feats

"""The full spectrum's strongest line, read between bins (rubsweep.spectrum.strongest_line)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rubsweep.spectrum import full_spectrum, strongest_line, whirl_line, whirl_lines


@pytest.mark.parametrize("w", [-648.3, -251.7, 314.159, 486.0 + 0.37 * 2 * math.pi])
def test_a_whirl_between_bins_is_read_to_a_small_share_of_a_bin(w):
    # 0.8 s at 10 kHz: bins of 2 pi / 0.8 = 7.85 rad/s; the bin alone is off by up to half of one
    t = np.arange(0, 0.8, 1e-4)
    rng = np.random.default_rng(0)
    z = 5e-5 * np.exp(1j * w * t) + 1e-6 * (rng.standard_normal(len(t)) + 1j * rng.standard_normal(len(t)))
    freq, amp = full_spectrum(t, z)
    bin_w = 2 * math.pi / (t[-1] - t[0])
    assert abs(strongest_line(freq, amp) - w) < 0.1 * bin_w
    assert math.copysign(1.0, strongest_line(freq, amp)) == math.copysign(1.0, w)  # backward stays backward


def test_the_line_moves_smoothly_with_the_whirl():
    t = np.arange(0, 0.8, 1e-4)
    ws = np.linspace(300.0, 310.0, 21)
    est = [strongest_line(*full_spectrum(t, np.exp(1j * w * t))) for w in ws]
    assert np.all(np.diff(est) > 0)  # no plateaus of one bin: a fit sees every change


def test_a_partial_rubs_tied_lines_widen_the_whirl_frequency_not_a_single_line():
    """A window whose forward 1X and backward line are equal (a partial rub at the speed where its
    strongest line changes) has no definite whirl frequency: a trifle decides which line wins, so
    one line flipping to the other costs the fit about 2 sigma, not the 28 of one bin. A window
    whose forward 1X dominates keeps the bin's sigma, and a flip there still costs hundreds."""
    from rubsweep.diagnose.features import J, FeatureTable, Plateau, sigmas
    from rubsweep.spectrum import rival_line

    w, fs = 400.0, 10_000.0
    t = np.arange(4000) / fs
    th = w * t
    p = Plateau(0, len(t), w, 0)
    for share, tie in ((1.0, True), (0.3, False)):
        z = 50e-6 * (np.exp(1j * th) + share * np.exp(-1j * 1.21 * th))
        table = FeatureTable(t, th, 1e-4, 0.0375, [p], 1e-6)
        rec = table(z.real, z.imag)
        f2, ratio = rival_line(*full_spectrum(t, z, fast=True))
        assert ratio == pytest.approx(min(share, 1 / share), abs=0.05)
        sig = sigmas([p], 1e-6, 1e-4, 1 / fs, rec, rivals=table.rivals(z.real, z.imag))[0, J["whirl_frequency"]]
        flip = (1.0 - (-1.21)) / sig  # one line's frequency against the other's, in sigmas
        if tie:
            assert 1.5 < flip < 3.0, flip
        else:
            assert abs(f2 / w + 1.21) < 0.01 and flip > 15.0, flip


@settings(max_examples=80, deadline=None, derandomize=True)
@given(n=st.integers(4, 5000), w=st.floats(-3.2e4, 3.2e4), a=st.floats(0.0, 5.0), noise=st.floats(1e-9, 1.0),
       seed=st.integers(0, 9))
def test_the_lean_line_is_the_sorted_spectrums_line(n, w, a, noise, seed):
    """whirl_line (the strongest bin found in the transform's own order) reads the line the whole
    sorted spectrum gives, for any whirl up to the Nyquist line at 10 kHz (its edges included),
    forward or backward, buried in noise or not: bit for bit (the power and the amplitude differ
    in their last bits, and a spectrum of round-off alone can tie two bins there)."""
    t = 2.0 + np.arange(n) * 1e-4
    rng = np.random.default_rng(seed)
    z = a * np.exp(1j * w * t) + noise * (rng.standard_normal(n) + 1j * rng.standard_normal(n)) + 0.3
    want = strongest_line(*full_spectrum(t, z, fast=True))
    assert whirl_line(t, z) == want


def test_the_lines_of_many_windows_at_once_are_each_window_s_line():
    """whirl_lines (one transform of a dwell's stationarity windows) reads each row's line as
    whirl_line reads it alone, bit for bit: forward, backward, off centre, in noise."""
    rng = np.random.default_rng(11)
    for n in (4, 37, 2503, 5120):
        t = np.arange(n) * 1e-4
        rows = [a * np.exp(1j * w * t) + c + noise * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
                for a, w, c, noise in zip(rng.uniform(0, 2, 6), rng.uniform(-3e4, 3e4, 6), rng.uniform(-1, 1, 6),
                                          10.0 ** rng.uniform(-6, 0, 6))]
        got = whirl_lines((t[-1] - t[0]) / (n - 1), np.array(rows))
        assert [float(g) for g in got] == [whirl_line(t, z) for z in rows]

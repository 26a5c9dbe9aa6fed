"""The full spectrum's strongest line, read between bins (rubsweep.spectrum.strongest_line)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rubsweep.spectrum import full_spectrum, strongest_line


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

"""Closed-form boundaries against the paper's numbers and against the model's own right-hand side."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rubsweep import integrate as K
from rubsweep.layout import pack
from rubsweep import theory


def test_rub_limits_match_paper(paper):
    lo, hi = theory.omega_rub_limits(paper)
    assert lo == pytest.approx(0.4227, abs=2e-4)
    assert hi == pytest.approx(0.9306, abs=2e-4)
    # and the linear response really has radius R0 there
    for om in (lo, hi):
        assert abs(theory.linear_response(paper, om)) == pytest.approx(paper.R0, rel=1e-9)


def test_df_limit_at_high_speed(paper):
    assert theory.mu_df(paper, 1e6) == pytest.approx(2 * 0.042 * math.sqrt(1.2927), rel=1e-4)
    assert 2 * paper.zeta * math.sqrt(1 + paper.beta) == pytest.approx(0.0955, abs=1e-4)


def test_full_annular_radius_solves_balance(paper):
    for om, mu in [(0.5, 0.05), (0.7, 0.12), (0.9, 0.2)]:
        m = paper.with_mu(mu)
        for R in theory.full_annular_radii(m, om):
            A = theory.full_annular_amplitude(m, om, R)
            assert abs(A) == pytest.approx(R, rel=1e-9)
            a = 1 + m.beta - om**2
            b = 2 * m.zeta * om + m.mu
            assert (a * R - m.R0) ** 2 + (b * R - m.mu * m.R0) ** 2 == pytest.approx(om**4, rel=1e-9)


def test_rolling_whirl_has_zero_relative_velocity(paper):
    for om in (0.04, 0.7, 1.3):
        w, R = theory.rolling_backward_whirl(paper, om)
        assert om * paper.Rd - w * R == pytest.approx(0.0, abs=1e-9)
        assert w * w == pytest.approx(1 + paper.beta - paper.R0 / R, rel=1e-12)


def _rotating_jacobian(m, om, W0):
    """Numerical Jacobian of the kernel's right-hand side in the frame rotating with Omega."""

    def f(s):
        u, v, du, dv = s
        # inertial state at tau = 0: Z = W, Z' = W' + i Omega W; forcing Omega^2 along x
        vx, vy = du - om * v, dv + om * u
        ax, ay = K.acceleration(pack(m, om), np.array([u, v, vx, vy]), om * om, 0.0, om, False, 1.0)
        # W'' = Z'' - 2 i Omega W' + Omega^2 W
        return np.array([du, dv, ax + 2 * om * dv + om * om * u, ay - 2 * om * du + om * om * v])

    s0 = np.array([W0.real, W0.imag, 0.0, 0.0])
    assert np.max(np.abs(f(s0))) < 1e-9  # it is an equilibrium of the rotating frame
    J = np.zeros((4, 4))
    for j in range(4):
        d = np.zeros(4)
        d[j] = 1e-6
        J[:, j] = (f(s0 + d) - f(s0 - d)) / 2e-6
    return J


@pytest.mark.parametrize("om,mu", [(0.6, 0.05), (0.7, 0.12), (0.875, 0.12), (0.9, 0.3), (1.0, 0.02)])
def test_stability_quartic_matches_numerical_jacobian(paper, om, mu):
    m = paper.with_mu(mu)
    radii = theory.full_annular_radii(m, om)
    assert radii
    for R in radii:
        W0 = theory.full_annular_amplitude(m, om, R)
        eig = np.sort_complex(np.linalg.eigvals(_rotating_jacobian(m, om, W0)))
        quart = np.sort_complex(np.roots([1.0, *theory.full_annular_quartic(m, om, R)]))
        assert np.allclose(eig, quart, atol=1e-5)
        assert theory.full_annular_stable(m, om, R) == bool(np.all(eig.real < 0))


def test_model_paper_disagreement_at_500_rad_s(paper):
    """Known to us: at mu = 0.12, Omega = 0.875 full annular rub is Hopf-unstable in the model."""
    om = 500 / 571.1883
    R = theory.full_annular_radii(paper, om)[0]
    a = theory.full_annular_quartic(paper, om, R)
    assert a[2] > 0 and a[3] > 0 and theory.hurwitz(a) < 0


def test_slipping_saddle_lies_on_df(paper):
    """As mu falls to mu_DF(Omega), the slipping circle grows to meet the rolling one."""
    om = 1.2
    mu = theory.mu_df(paper, om)
    w_s, R_s = theory.slipping_backward_whirl(paper.with_mu(mu))
    w_r, R_r = theory.rolling_backward_whirl(paper, om)
    assert R_s == pytest.approx(R_r, rel=1e-6)
    assert w_s == pytest.approx(w_r, rel=1e-6)

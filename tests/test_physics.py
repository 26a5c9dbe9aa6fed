"""The simulator against physics: the paper's observations, closed-form states, rolling, aliasing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rubsweep import integrate as K
from rubsweep import theory
from rubsweep.initial import IC_KINDS
from rubsweep.simulate import simulate
from rubsweep.spectrum import relative_velocity

from .conftest import OMEGA0, reference_path

import tomllib

OBSERVATIONS = tomllib.loads(reference_path().read_text())["observation"]
N_STARTS = len(IC_KINDS) + 2  # the deterministic seeds and two random starts


def regimes_at(m, om, n=N_STARTS):
    return {simulate(m, om, ic=i).result.regime for i in range(n)}


@pytest.mark.parametrize("obs", OBSERVATIONS, ids=[f"{o['regime']}@{o['omega']}rad/s,mu={o['mu']}" for o in OBSERVATIONS])
def test_paper_observation_is_reproduced(paper, obs):
    """Each regime the paper reports at (omega, mu) is among the model's steady states there."""
    found = regimes_at(paper.with_mu(obs["mu"]), obs["omega"] / OMEGA0)
    assert obs["regime"] in found, f"{obs['source']}: found {sorted(found)}"


def test_coexistence_backward_whirl_and_no_rub_at_685(paper):
    """Fig. 11d / 13b: region "0", dry friction backward whirl coexists with no rub."""
    assert {"backward_whirl", "no_rub"} <= regimes_at(paper, 685 / OMEGA0)


def test_500_rad_s_gives_partial_not_full_annular(paper):
    """The experiment shows full annular rub coexisting with partial rub at 500 rad/s; in the model
    the full annular branch is Hopf-unstable there, so no start settles on it."""
    om = 500 / OMEGA0
    found = regimes_at(paper, om, n=16)
    assert "partial" in found
    assert "full_annular" not in found
    assert not any(theory.full_annular_stable(paper, om, R) for R in theory.full_annular_radii(paper, om))


def test_no_rub_radius_is_linear_response(paper):
    for om in (0.04, 0.3, 1.25):
        run = simulate(paper, om, ic=0)
        assert run.result.regime == "no_rub"
        assert run.features["r_mean"] == pytest.approx(abs(theory.linear_response(paper, om)), rel=1e-3)


def test_full_annular_radius_is_analytic(paper):
    m = paper.with_mu(0.05)
    for om in (0.5, 0.6, 0.8):
        R = theory.full_annular_radii(m, om)[0]
        assert theory.full_annular_stable(m, om, R)
        run = simulate(m, om, ic=0)
        assert run.result.regime == "full_annular"
        assert run.features["r_mean"] == pytest.approx(R, rel=5e-3)
        assert run.features["dominant_frequency"] == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("om", [0.04, 0.7, 1.2])
def test_rolling_backward_whirl_is_exact(paper, om):
    """Rolling without slip is resolved: vrel = 0 to round-off, radius Omega Rd / w."""
    m = paper.with_mu(0.3)
    run = simulate(m, om, ic=IC_KINDS.index("backward"))
    assert run.result.regime == "backward_whirl"
    assert run.result.contact_state == "rolling"
    s = run.samples
    vrel = relative_velocity(s[:, K.C_X], s[:, K.C_Y], s[:, K.C_VX], s[:, K.C_VY], om, m.Rd)
    assert np.max(np.abs(vrel)) < 1e-9 * om * m.Rd
    w, R = theory.rolling_backward_whirl(m, om)
    assert run.features["r_mean"] == pytest.approx(R, rel=0.01)


def test_backward_whirl_frequency_not_aliased_at_low_speed(paper):
    """At Omega = 0.04 the whirl is ~28x faster than the rotation; the full spectrum must show it."""
    om = 0.04
    run = simulate(paper, om, ic=IC_KINDS.index("backward"))
    w, _ = theory.rolling_backward_whirl(paper, om)
    assert run.result.regime == "backward_whirl"
    assert run.features["dominant_frequency"] == pytest.approx(-w / om, rel=0.02)


@pytest.mark.parametrize("om", [0.3, 1.2])
def test_backward_whirl_exists_only_above_df(paper, om):
    """Curve DF: rolling backward whirl persists for mu above 2 zeta w / (w^2 - beta), not below."""
    mu_df = theory.mu_df(paper, om)
    above = simulate(paper.with_mu(1.1 * mu_df), om, ic=IC_KINDS.index("backward"))
    below = simulate(paper.with_mu(0.9 * mu_df), om, ic=IC_KINDS.index("backward"))
    assert above.result.regime == "backward_whirl"
    assert below.result.regime != "backward_whirl"


def test_slipping_circle_is_a_threshold(paper):
    """Backward whirl started just outside the slipping saddle grows into rolling; just inside, it
    dies out. mu = 0.1 puts the saddle (R ~ 21) well above the unbalance response (R ~ 1.25)."""
    m = paper.with_mu(0.1)
    om = 1.2
    _, R_s = theory.slipping_backward_whirl(m)

    def start(R):  # backward circle in radial balance: w^2 = 1 + beta - R0 / R
        w = math.sqrt(1 + m.beta - m.R0 / R)
        return np.array([0.0, R, R * w, 0.0])

    assert simulate(m, om, y0=start(1.1 * R_s)).result.regime == "backward_whirl"
    assert simulate(m, om, y0=start(0.9 * R_s)).result.regime == "no_rub"


def test_unbalance_free_system_comes_to_rest(paper):
    """Omega = 0: no forcing and no surface speed, so every start decays to no rub."""
    for i in range(4):
        assert simulate(paper, 0.0, ic=i).result.regime == "no_rub"


def test_stator_mount_limits(paper):
    """A stator on a very stiff mount is the rigid stator; on a soft, light, undamped mount full
    annular rub follows the quasi-static analysis: the stator deflects by U = F/k_mount under the
    contact force (normal and friction), the contact acts on d = Z - U."""

    from scipy.optimize import brentq

    m = paper.with_mu(0.05)
    om = 0.6
    rigid = simulate(m, om, ic=0).features["r_mean"]
    stiff = simulate(m.with_terms(stator_inv_mass=90.0, mount_stiffness=3000.0, mount_damping=0.2), om, ic=0)
    assert stiff.features["r_mean"] == pytest.approx(rigid, rel=2e-3)
    km = 1.0
    soft = simulate(m.with_terms(stator_inv_mass=900.0, mount_stiffness=km, mount_damping=1e-3), om, ic=0)
    c = complex(1.0, m.mu)
    lin = complex(m.beta - om**2, 2 * m.zeta * om)

    def gap(D):  # |D| |lin (1 + k c / km) + k c| - Omega^2 with k = 1 - R0 / |D|
        k = 1.0 - m.R0 / D
        return D * abs(lin * (1 + k * c / km) + k * c) - om**2

    D = brentq(gap, m.R0 * (1 + 1e-9), 100.0)
    R = D * abs(1 + (1 - m.R0 / D) * c / km)
    assert soft.result.regime == "full_annular"
    assert soft.features["r_mean"] == pytest.approx(R, rel=0.01)

"""Shooting on the once-per-revolution map: its fixed points and Floquet multipliers against the
closed forms of the isotropic model, and the carry over left-out revolutions against integrating
them."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from rubsweep import theory
from rubsweep.config import Model
from rubsweep.diagnose.features import AveragedFeatures
from rubsweep.layout import divergence_radius, pack
from rubsweep.shooting import Revolution, carry, periodic_orbit

PAPER = Model(zeta=0.042, beta=0.2927, R0=1.4967, Rd=561.25, mu=0.12)
H = 0.01  # tau: some 600 steps per revolution at 0.9 omega0


def _map(m: Model, om: float, theta0: float = 0.3) -> Revolution:
    return Revolution(pack(m, om), om, theta0, H, divergence_radius(m, om))


def _state(A: complex, om: float, theta0: float) -> np.ndarray:
    """x, y, x', y' of the synchronous orbit A e^{i theta} at shaft angle theta0."""
    z = A * np.exp(1j * theta0)
    return np.array([z.real, z.imag, (1j * om * z).real, (1j * om * z).imag])


def test_off_contact_the_fixed_point_is_the_linear_response():
    """Below the rub speeds the map is linear: one Newton step finds the unbalance response of the
    free rotor (closed form), stable, with multipliers exp(-zeta T) (the free rotor's decay over a
    revolution of T = 2 pi / Omega)."""
    om = 0.3
    P = _map(PAPER, om)
    orbit = periodic_orbit(P, np.zeros(4), PAPER.R0)
    want = _state(theory.linear_response(PAPER, om), om, P.theta0)
    assert orbit.found and orbit.stable
    assert np.max(np.abs(orbit.state - want)) < 1e-6 * PAPER.R0
    lam = np.abs(orbit.multipliers)
    assert np.allclose(lam, math.exp(-PAPER.zeta * 2 * math.pi / om), rtol=1e-4)


@pytest.mark.parametrize("om", [0.5, 0.59, 0.67])
def test_full_annular_multipliers_are_the_rotating_frame_eigenvalues(om):
    """Full annular rub is an equilibrium of the rotating frame, whose perturbations grow as
    exp(s tau) with s the roots of the linearised quartic; over a revolution the frame turns back,
    so the fixed frame's Floquet multipliers are exp(s T): the largest |multiplier| within 1% (in
    its logarithm), and the orbit on the clearance-radius the closed form gives."""
    R = theory.full_annular_radii(PAPER, om)[0]
    A = theory.full_annular_amplitude(PAPER, om, R)
    P = _map(PAPER, om)
    orbit = periodic_orbit(P, _state(A * 1.01, om, P.theta0), PAPER.R0, exact=True)
    assert orbit.found and orbit.stable
    assert math.hypot(orbit.state[0], orbit.state[1]) == pytest.approx(R, rel=1e-4)
    s = np.roots([1.0, *theory.full_annular_quartic(PAPER, om, R)])
    want = float(np.max(s.real)) * 2 * math.pi / om
    assert math.log(float(np.max(np.abs(orbit.multipliers)))) == pytest.approx(want, rel=0.01)


def test_past_the_hopf_point_the_orbit_is_found_unstable():
    """At 0.9 omega0 (past the Hopf point of mu = 0.12) full annular rub still exists, but a
    multiplier lies outside the unit circle, as the quartic's root with a positive real part says."""
    om = 0.9
    R = theory.full_annular_radii(PAPER, om)[0]
    assert not theory.full_annular_stable(PAPER, om, R)
    P = _map(PAPER, om)
    orbit = periodic_orbit(P, _state(theory.full_annular_amplitude(PAPER, om, R), om, P.theta0), PAPER.R0, exact=True)
    assert orbit.found and not orbit.stable


@pytest.mark.parametrize("m, om", [(PAPER, 0.59), (PAPER, 0.67),
                                   (PAPER.with_terms(stator_inv_mass=20.0, mount_stiffness=3.0, mount_damping=0.05), 0.59)])
def test_a_carry_over_left_out_revolutions_is_integrating_them(m, om):
    """A transient of 3% of the clearance in full annular rub, carried over 60 revolutions by the
    linearised map about the orbit, lands where integrating the 60 revolutions does, to 1e-4 of
    the clearance (0.01 um in 100 um; the probe noise is some 1 um); with a mounted stator too
    (eight states)."""
    R = theory.full_annular_radii(PAPER, om)[0]
    P = _map(m, om)
    z = np.zeros(P.dim)
    z[:4] = _state(theory.full_annular_amplitude(PAPER, om, R) * 1.03, om, P.theta0)
    exact = P(z, 60)
    carried, how, _ = carry(P, z, 60, m.R0)
    assert how == "linear"
    assert np.max(np.abs(carried[:2] - exact[:2])) < 1e-4 * m.R0
    assert np.max(np.abs(z[:2] - exact[:2])) > 1e-2 * m.R0  # the transient had not died: the test can fail


def test_past_the_hopf_point_a_small_transient_is_carried_as_it_grows():
    """Past the Hopf point the transient about full annular rub grows; while it stays small the
    linear map carries it (a recording that holds still there for seconds), to 1e-4 of the
    clearance of integrating the revolutions; where it would grow large, they are integrated."""
    om = 0.76
    R = theory.full_annular_radii(PAPER, om)[0]
    P = _map(PAPER, om)
    z = _state(theory.full_annular_amplitude(PAPER, om, R) * 1.002, om, P.theta0)
    orbit = periodic_orbit(P, z, PAPER.R0, exact=True)
    assert not orbit.stable
    exact = P(z, 60)
    carried, how, _ = carry(P, z, 60, PAPER.R0)
    assert how == "linear"
    assert np.max(np.abs(carried[:2] - exact[:2])) < 1e-4 * PAPER.R0
    _, how, _ = carry(P, _state(theory.full_annular_amplitude(PAPER, om, R) * 1.05, om, P.theta0), 600, PAPER.R0)
    assert how == "integrated"


def test_a_transient_newton_misses_is_carried_by_its_orbit_once_it_has_settled():
    """In full annular rub at 0.59 omega0, a transient as large as the orbit itself (twice its
    amplitude) is too far for Newton: without ``settle`` all 300 revolutions are integrated. With
    ``settle`` = 10 (the revolutions a recording's transient was given) the map is integrated
    those 10, the orbit is found, and the rest is carried by it: where integrating the 300 lands,
    to 1e-5 of the clearance, for under half the kernel steps."""
    om = 0.59
    R = theory.full_annular_radii(PAPER, om)[0]
    z = _state(theory.full_annular_amplitude(PAPER, om, R) * 2.0, om, 0.3)
    P = _map(PAPER, om)
    assert not periodic_orbit(P, z, PAPER.R0).found
    P = _map(PAPER, om)
    exact = P(z, 300)
    whole = P.steps
    assert carry(_map(PAPER, om), z, 300, PAPER.R0)[1] == "integrated"
    P = _map(PAPER, om)
    carried, how, _ = carry(P, z, 300, PAPER.R0, settle=10)
    assert how == "linear" and np.max(np.abs(carried[:2] - exact[:2])) < 1e-5 * PAPER.R0
    assert P.steps < 0.5 * whole


def test_a_motion_without_a_period_1_orbit_is_taken_as_stationary_after_settling():
    """Past the Hopf point (0.9 omega0) the rotor whirls in contact, with no period-1 orbit near
    it before or after settling: its state after the settling revolutions stands for the rest of
    the cut, still in contact, for a tenth of the kernel steps of integrating the 400."""
    om = 0.9
    R = theory.full_annular_radii(PAPER, om)[0]
    P = _map(PAPER, om)
    z = P(_state(theory.full_annular_amplitude(PAPER, om, R) * 1.05, om, P.theta0), 300)  # the whirl
    P = _map(PAPER, om)
    exact = P(z, 400)
    whole = P.steps
    P = _map(PAPER, om)
    carried, how, _ = carry(P, z, 400, PAPER.R0, settle=10)
    assert how == "stationary" and P.orbit is None
    assert math.hypot(*carried[:2]) > PAPER.R0 and math.hypot(*exact[:2]) > PAPER.R0
    assert P.steps < 0.1 * whole


# -- dense output: samples between the kernel's steps --------------------------------------


def _profile(m: Model, om: float, y0, h: float, span: float, sample_dt: float = 0.0, every: int = 1):
    from rubsweep import integrate as K
    from rubsweep.layout import settings

    s = settings(h, every, divergence_radius(m, om), sample_dt=sample_dt)
    _, smp, _, _ = K.run_profile(pack(m, om), np.asarray(y0, float), s, np.array([0.0, span]), np.array([om, om]),
                                 0.3, np.array([0.3, 0.3 + om * span]))
    return smp


def test_dense_samples_between_steps_follow_the_linear_response():
    """Off contact the steady orbit is A e^{i theta} in closed form: samples taken at 0.37 of the
    step, between the steps (cubic Hermite through both ends), sit on it to the accuracy of RK4
    itself (1e-7 of the orbit, 1e-6 for velocities), and at their own times and angles."""
    from rubsweep import integrate as K

    om, h = 0.3, 0.05
    A = theory.linear_response(PAPER, om)
    smp = _profile(PAPER, om, _state(A, om, 0.3), h, 40.0, sample_dt=0.37 * h)
    assert len(smp) >= int(40.0 / (0.37 * h))
    t = smp[:, K.C_TAU]
    assert np.allclose(np.diff(t), 0.37 * h, rtol=1e-9)
    z = A * np.exp(1j * (0.3 + om * t))
    assert np.max(np.abs(smp[:, K.C_X] + 1j * smp[:, K.C_Y] - z)) < 1e-7 * abs(A)
    assert np.max(np.abs(smp[:, K.C_VX] + 1j * smp[:, K.C_VY] - 1j * om * z)) < 1e-6 * abs(A) * om
    assert np.allclose(np.unwrap(smp[:, K.C_THETA]), 0.3 + om * t, atol=1e-9)


def test_dense_samples_in_full_annular_rub_agree_with_finer_steps():
    """In contact, from rest through the transient into rub: the dense samples of steps of h
    agree with a run of h / 8 sampled at the same times within what the step of h itself leaves
    (the stepped run of h, compared at its own steps), to a factor 3."""
    from rubsweep import integrate as K

    om, h = 0.6, 0.04
    dt = 2.5 * h / 4  # 0.625 h: four samples every two and a half steps
    y0 = np.zeros(4)
    dense = _profile(PAPER, om, y0, h, 60.0, sample_dt=dt)
    fine = _profile(PAPER, om, y0, h / 8, 60.0, every=5)  # h / 8 * 5 = dt
    stepped = _profile(PAPER, om, y0, h, 60.0, every=1)
    n = min(len(dense), len(fine))
    assert np.max(np.hypot(fine[:n, K.C_X], fine[:n, K.C_Y])) > PAPER.R0  # it rubs
    err_dense = np.max(np.abs(dense[:n, K.C_X] - fine[:n, K.C_X]))
    fine_at_h = _profile(PAPER, om, y0, h / 8, 60.0, every=8)
    m = min(len(stepped), len(fine_at_h))
    err_step = np.max(np.abs(stepped[:m, K.C_X] - fine_at_h[:m, K.C_X]))
    assert err_dense < 3 * err_step + 1e-9, (err_dense, err_step)


def _chord(m: Model, om: float, z: np.ndarray):
    """The (Jacobian, features' gradient) of model m's orbit near z: a chord for another model."""
    P = _map(m, om)
    P.feats = AveragedFeatures(1.0)
    o = periodic_orbit(P, z, m.R0)
    assert o.found
    return o.jacobian, o.gradient


@pytest.mark.parametrize("near, off", [(False, 1e-4), (True, 0.02)])
def test_newton_from_a_nearby_models_orbit_finds_this_models_orbit_in_fewer_revolutions(near, off):
    """In full annular rub at 0.59 omega0, the orbit of a model whose friction is off by a
    Jacobian column's step (to the chord's tolerance, 1e-9 of the clearance) or by 2% (a fit's
    other start, to Newton's, 1e-6) as Newton's matrix finds this model's orbit where the finite
    differences do, in at most half their revolutions. (The transient at a cut of a recording
    that has settled: 1e-4 of the orbit.)"""
    om = 0.59
    R = theory.full_annular_radii(PAPER, om)[0]
    z = _state(theory.full_annular_amplitude(PAPER, om, R) * 1.0001, om, 0.3)
    other = replace(PAPER, mu=PAPER.mu * (1.0 + off))
    P = _map(PAPER, om)
    fresh = periodic_orbit(P, z, PAPER.R0)
    Q = _map(PAPER, om)
    chorded = periodic_orbit(Q, z, PAPER.R0, chord=_chord(other, om, z), near=near)
    assert fresh.found and chorded.found
    assert np.max(np.abs(chorded.state - fresh.state)) < 2e-6 * PAPER.R0
    assert Q.steps <= 0.5 * P.steps


def test_an_orbit_found_at_the_guess_itself_reads_its_own_revolution():
    """Newton from a nearby model's orbit runs the guess's revolution without its samples (the
    end of a revolution is the same to the last bit whether its samples are kept or not); where
    the guess is this model's orbit already (within the chord's tolerance) and Newton takes no
    step, the orbit's features are still those of its own revolution, the mean over it of the
    once-per-revolution map's samples."""
    om = 0.59
    R = theory.full_annular_radii(PAPER, om)[0]
    z = _state(theory.full_annular_amplitude(PAPER, om, R), om, 0.3)
    P = _map(PAPER, om)
    P.feats = AveragedFeatures(1.0)
    own = periodic_orbit(P, z, PAPER.R0)
    assert own.found
    assert np.array_equal(P.run(own.state, 1, None)[0], P.run(own.state, 1, 0)[0])
    Q = _map(PAPER, om)
    Q.feats = AveragedFeatures(1.0)
    at = periodic_orbit(Q, own.image, PAPER.R0, chord=(own.jacobian, own.gradient))
    assert at.found and at.iterations == 0 and at.features is not None
    assert np.array_equal(at.features, Q.run(own.image, 1, 0)[1])
    # the mean radius of a full annular orbit of radius R (dimensionless): R to the Newton tolerance
    assert abs(at.features[-1] - R) < 1e-5 * PAPER.R0


def test_newton_from_a_far_models_orbit_falls_back_to_this_models_own():
    """Where the other model's orbit is too far for its Jacobian to converge (a stiffness 40%
    off), Newton starts over from the guess with this model's finite differences: the orbit found
    without a chord, to the last bit."""
    om = 0.59
    R = theory.full_annular_radii(PAPER, om)[0]
    z = _state(theory.full_annular_amplitude(PAPER, om, R) * 1.01, om, 0.3)
    far = replace(PAPER, beta=PAPER.beta * 1.4)
    fresh = periodic_orbit(_map(PAPER, om), z, PAPER.R0)
    chorded = periodic_orbit(_map(PAPER, om), z, PAPER.R0, chord=_chord(far, om, z), near=True)
    assert chorded.found and np.array_equal(chorded.state, fresh.state)


def test_a_carry_started_from_another_models_orbit_reads_the_window_as_its_own():
    """A carry whose Newton starts from another start's orbit (a fit's starts, ``step`` False)
    lands where the carry of its own lands, and reads the features of the window its recording
    compares (an average over revolutions 20-59, where 3% of the clearance of transient is still
    decaying at 0.67 omega0) with this model's own gradient: both to 1e-6 of the clearance."""
    om = 0.67
    R = theory.full_annular_radii(PAPER, om)[0]
    z = _state(theory.full_annular_amplitude(PAPER, om, R) * 1.03, om, 0.3)
    other = replace(PAPER, mu=PAPER.mu * 1.05)

    def run(chord):
        P = _map(PAPER, om)
        P.feats = AveragedFeatures(1.0)
        return carry(P, z, 60, PAPER.R0, first=20, chord=chord, step=False)

    (y0, how0, f0), (y1, how1, f1) = run(None), run(_chord(other, om, z))
    assert how0 == how1 == "linear" and f0 is not None and f1 is not None
    assert np.max(np.abs(y1[:2] - y0[:2])) < 1e-6 * PAPER.R0
    assert np.max(np.abs(f1 - f0)) < 1e-6 * PAPER.R0
    P = _map(PAPER, om)
    P.feats = AveragedFeatures(1.0)
    mean = P.run(z, 60, 20)[1]  # the window's average from every revolution: the carry's is first order
    assert np.max(np.abs(f0 - mean)) < 2e-4 * PAPER.R0
    assert np.max(np.abs(P.run(z, 1, 0)[1] - mean)) > 1e-3 * PAPER.R0  # the transient is in the window


def test_a_window_the_transient_has_left_is_read_without_this_models_own_gradient():
    """Where what is left of the transient when the window starts is under Newton's tolerance (a
    transient of 4e-4 of the clearance, 120 revolutions at multiplier 0.94 in full annular rub at
    0.59 omega0), a carry from another start's orbit (friction 2% off) takes no finite
    differences at its orbit: the revolutions of its Newton steps only, against seven where the
    window starts 20 revolutions in. Its window's features are those of this model's own carry
    and of integrating every revolution, to 1e-6 of the clearance."""
    om = 0.59
    R = theory.full_annular_radii(PAPER, om)[0]
    z = _state(theory.full_annular_amplitude(PAPER, om, R) * 1.0003, om, 0.3)
    other = replace(PAPER, mu=PAPER.mu * 1.02)

    def run(chord, first):
        P = _map(PAPER, om)
        P.feats = AveragedFeatures(1.0)
        y, how, f = carry(P, z, 160, PAPER.R0, first=first, chord=chord, step=False)
        return y, f, P.steps // P.n

    (y_own, f_own, _), (y_near, f_near, revs_late) = run(None, 120), run(_chord(other, om, z), 120)
    revs_early = run(_chord(other, om, z), 20)[2]
    assert revs_late <= 3 and revs_early >= revs_late + 4  # (at the orbit: a Jacobian's 4 revolutions)
    assert np.max(np.abs(y_near[:2] - y_own[:2])) < 1e-6 * PAPER.R0
    assert np.max(np.abs(f_near - f_own)) < 1e-6 * PAPER.R0
    P = _map(PAPER, om)
    P.feats = AveragedFeatures(1.0)
    assert np.max(np.abs(f_near - P.run(z, 160, 120)[1])) < 1e-6 * PAPER.R0

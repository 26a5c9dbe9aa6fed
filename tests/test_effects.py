"""The effect catalogue, effect by effect: what a config may give it, and the physics each term adds
to the kernel or the measuring chain, against closed-form limits (fast: a few kernel runs each)."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from rubsweep import config, theory
from rubsweep.catalogue import check
from rubsweep.effects import CATALOGUE, stribeck_mu
from rubsweep.errors import InputError
from rubsweep.layout import pack
from rubsweep.simulate import simulate

from .conftest import ROOT

RIG = config.load(ROOT / "configs" / "paper_rig.toml").rig
M0 = RIG.model(0.12)
NAMES = list(CATALOGUE)


@pytest.mark.parametrize("name", NAMES)
def test_parameters_are_checked(name):
    eff = CATALOGUE[name]
    assert check(name, dict(eff.example)) == eff.example
    first = eff.param_names[0]
    with pytest.raises(InputError, match="needs"):
        check(name, {k: v for k, v in eff.example.items() if k != first})
    with pytest.raises(InputError, match="unknown parameter"):
        check(name, dict(eff.example, bogus=1.0))
    with pytest.raises(InputError, match="finite"):
        check(name, dict(eff.example, **{first: math.nan}))


@pytest.mark.parametrize("name", NAMES)
def test_an_effect_changes_only_its_own_part(name):
    """A dynamic effect changes the kernel's parameter vector and not the measuring chain; a
    measurement effect the reverse. At its null parameters (where it has them) it vanishes."""
    eff = CATALOGUE[name]
    p0 = pack(M0, 0.5)
    x = np.linspace(-3e-4, 3e-4, 50)  # beyond any example's clipping limit
    th = np.linspace(0, 10, 50)
    changed = eff.apply(M0, RIG, eff.example)
    xm, ym = eff.measure(x, -x, th, eff.example)
    if eff.kind == "dynamic":
        assert not np.array_equal(pack(changed, 0.5), p0)
        assert np.array_equal(xm, x) and np.array_equal(ym, -x)
    else:
        assert changed == M0
        assert not (np.array_equal(xm, x) and np.array_equal(ym, -x))
    null = eff.null(RIG, M0.mu)
    if null is not None:
        assert np.array_equal(pack(eff.apply(M0, RIG, null), 0.5), p0)
        xn, yn = eff.measure(x, -x, th, null)
        assert np.allclose(xn, x, atol=1e-18) and np.allclose(yn, -x, atol=1e-18)


@pytest.mark.parametrize("name", NAMES)
def test_a_blind_study_draw_is_valid(name):
    eff = CATALOGUE[name]
    p = eff.draw(np.random.default_rng(1), RIG)
    if eff.needs_clean_recording:
        p = eff.finish(p, {"x": np.array([1e-4, -2e-4]), "y": np.array([0.0, 1e-5])}, 0.8)
    assert check(name, p) == p


def _mean_position(m, omega):
    run = simulate(m, omega, ic=0)
    return complex(run.features["x_mean"], run.features["y_mean"])


def test_side_load_gives_the_static_deflection_f_over_ks():
    """Far below resonance and out of contact the orbit centre is the static deflection F / ks."""
    p = {"force_N": 3.0, "angle_deg": -60.0}
    m = CATALOGUE["side_load"].apply(M0, RIG, p)
    c = _mean_position(m, 0.05) * RIG.eccentricity_m
    expected = p["force_N"] / RIG.ks_N_per_m * complex(math.cos(math.radians(-60)), math.sin(math.radians(-60)))
    assert abs(c - expected) < 0.005 * abs(expected)


def test_anisotropic_support_gives_the_linear_response_on_each_axis():
    """Out of contact each axis responds as its own oscillator: |X| = Omega^2 / |beta_x - Omega^2 + 2i zeta Omega|."""
    p = {"ks_x_N_per_m": 94316.0, "ks_y_N_per_m": 77168.0}
    m = CATALOGUE["anisotropic_support"].apply(M0, RIG, p)
    om = 0.3
    run = simulate(m, om, ic=0)
    s = run.samples[run.samples[:, 0] >= run.steady_start]
    for col, k in ((1, p["ks_x_N_per_m"]), (2, p["ks_y_N_per_m"])):
        beta = k / RIG.kb_N_per_m
        amp = om**2 / abs(complex(beta - om**2, 2 * m.zeta * om))
        assert 0.5 * (s[:, col].max() - s[:, col].min()) == pytest.approx(amp, rel=2e-3)


def test_stator_offset_moves_the_contact_circle():
    """Full annular rub about an offset stator: the orbit is the concentric state around the
    stator centre (the offset is small against the orbit), and the no-rub orbit is unchanged."""
    p = {"dx_m": 2e-5, "dy_m": 0.0}
    m = CATALOGUE["stator_offset"].apply(M0, RIG, p)
    assert simulate(m, 0.3, ic=0).features["r_max"] == pytest.approx(simulate(M0, 0.3, ic=0).features["r_max"], rel=1e-9)
    run = simulate(m, 0.7, ic=0)
    assert run.result.regime == "full_annular"
    # the contact force is centred on the stator: the mean position moves towards it
    assert _mean_position(m, 0.7).real > 0.05 * p["dx_m"] / RIG.eccentricity_m


def test_contact_damping_leaves_synchronous_full_annular_rub_unchanged():
    """Contact damping acts on the radial velocity only: a circular synchronous orbit in full
    annular rub has none, so its radius is the nominal one (theory), while the model differs."""
    m = CATALOGUE["contact_damping"].apply(M0, RIG, {"damping_Ns_per_m": 200.0})
    om = 0.6
    R = theory.full_annular_radii(M0, om)[0]
    assert simulate(m, om, ic=2).features["r_mean"] == pytest.approx(R, rel=2e-3)


def test_stribeck_friction_gives_full_annular_rub_at_the_friction_of_its_sliding_speed():
    """Steady full annular rub slides at vrel = Omega (Rd + R): with a Stribeck law its radius is
    the Coulomb state's at mu(vrel)."""
    p = {"mu_static": 0.2, "mu_kinetic": 0.08, "v_stribeck_m_per_s": 10.0}
    m = CATALOGUE["stribeck_friction"].apply(M0, RIG, p)
    om = 0.6
    R = simulate(m, om, ic=2).features["r_mean"]
    vrel_si = om * RIG.omega0 * (RIG.contact_radius_m + R * RIG.eccentricity_m)
    mu = float(stribeck_mu(vrel_si, p["mu_static"], p["mu_kinetic"], p["v_stribeck_m_per_s"]))
    assert R == pytest.approx(theory.full_annular_radii(M0.with_mu(mu), om)[0], rel=2e-3)


def test_probe_runout_adds_a_shaft_locked_1x():
    t = np.linspace(0, 1, 2001)
    th = 300 * t
    x, y = CATALOGUE["probe_runout"].measure(np.zeros_like(t), np.zeros_like(t), th, {"amplitude_m": 5e-6, "phase_deg": 30})
    f1 = np.mean((x + 1j * y) * np.exp(-1j * th))
    assert abs(f1) == pytest.approx(5e-6, rel=1e-3) and math.degrees(np.angle(f1)) == pytest.approx(30, abs=0.1)


def test_probe_clipping_saturates_at_its_limit():
    x = np.linspace(-3e-4, 3e-4, 101)
    xc, yc = CATALOGUE["probe_clipping"].measure(x, -x, x, {"limit_m": 1e-4})
    assert xc.max() == 1e-4 and yc.min() == -1e-4 and np.array_equal(xc[40:61], x[40:61])


@pytest.mark.parametrize("mu,sigma,flat", [((0.1357, 0.1361), (0.001, 0.001), True),
                                           ((0.150, 0.120), (0.002, 0.002), False)])
def test_a_stribeck_law_that_does_not_fall_is_coulomb(mu, sigma, flat):
    """A fitted law whose friction at the slowest and fastest tested sliding speed agrees within 3
    sigma is Coulomb friction: the diagnosis does not name it (blind seed 8, case 27); one that
    falls by 10 sigma is a Stribeck law."""
    extra = {"friction_at_tested_speeds": {"v_m_per_s": [9.2, 18.7], "mu": list(mu), "mu_sigma": list(sigma)}}
    why = CATALOGUE["stribeck_friction"].indistinct(extra, 3.0)
    assert (why is not None and "Coulomb" in why) if flat else why is None
    assert CATALOGUE["side_load"].indistinct({}, 3.0) is None


def test_a_contact_damping_that_dissipates_less_than_any_rub_is_not_named():
    """A mass striking a spring and dashpot of damping ratio z rebounds at exp(-pi z / sqrt(1 -
    z^2)) of its speed (integrated here through the contact: to 1e-3). A fitted contact damping
    under 1% of the contact's critical damping (a restitution over 0.97; wide seed 118 case 1's 10
    Ns/m on a 20 kg rig was 3e-4 of it) is not named: no rub's contact loses so little, and its
    gain is a mismatch elsewhere. The catalogue's contact dampings (5-39% of critical) are."""
    from rubsweep.effects import CONTACT_DAMPING_MIN, _restitution

    for z in (CONTACT_DAMPING_MIN, 0.05, 0.3):
        x, v, h = 0.0, -1.0, 1e-4  # in the contact's units: stiffness and mass 1, so omega = 1
        while True:  # RK4 on x'' = -x - 2 z x' while the spring is compressed
            f = lambda x, v: (v, -x - 2.0 * z * v)  # noqa: E731
            k1 = f(x, v)
            k2 = f(x + 0.5 * h * k1[0], v + 0.5 * h * k1[1])
            k3 = f(x + 0.5 * h * k2[0], v + 0.5 * h * k2[1])
            k4 = f(x + h * k3[0], v + h * k3[1])
            xn = x + h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            vn = v + h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            if xn >= 0.0:  # leaving the contact (between steps, linearly)
                v = v + (vn - v) * (-x) / (xn - x)
                break
            x, v = xn, vn
        assert v == pytest.approx(_restitution(z), abs=1e-3)
    cd = CATALOGUE["contact_damping"]
    rig = config.load(ROOT / "configs" / "paper_rig.toml").rig
    cc = 2.0 * math.sqrt(rig.kb_N_per_m * rig.mass_kg)

    ctx = SimpleNamespace(rig=rig)  # what extra() reads of a fit's context
    for c, named in ((3e-4 * cc, False), (0.049 * cc, True), (0.39 * cc, True)):
        why = cd.indistinct(cd.extra({"damping_Ns_per_m": c}, {"damping_Ns_per_m": 0.1 * c}, ctx), 3.0)
        assert (why is None) == named
        assert named or "restitution" in why


def test_a_runout_under_three_model_floors_is_not_named():
    """A runout adds a e^(i(theta + phase)) to what the probe sees, so it moves the forward 1X
    phasor of every plateau by exactly its amplitude (checked on an orbit of 30 um, to 1e-12 m).
    A fitted runout under RUNOUT_FLOORS model floors of a length feature (features.FLOOR of the
    clearance) moves each 1X by less than the model is known to, and is not named (held-out blind
    seed 56 case 1: a kb error, calibrated, then 0.044 um at a 100 um clearance, 2.2 floors, had
    been named); the catalogue's runouts (2-10 um) are, at any clearance up to 1 mm."""
    from rubsweep.diagnose.features import FLOOR
    from rubsweep.effects import RUNOUT_FLOORS

    ro = CATALOGUE["probe_runout"]
    theta = np.linspace(0.0, 2.0 * math.pi * 20, 20 * 64, endpoint=False)
    z = 30e-6 * np.exp(1j * (theta + 0.7))
    p = {"amplitude_m": 4.4e-8, "phase_deg": 41.0}
    x, y = ro.measure(z.real, z.imag, theta, p)
    f1 = lambda x, y: np.mean((x + 1j * y) * np.exp(-1j * theta))  # noqa: E731
    assert abs(f1(x, y) - f1(z.real, z.imag) - 4.4e-8 * np.exp(1j * math.radians(41.0))) < 1e-12
    rig = config.load(ROOT / "configs" / "paper_rig.toml").rig
    assert rig.clearance_m == pytest.approx(1e-4)
    ctx = SimpleNamespace(rig=rig)
    why = ro.indistinct(ro.extra(p, {}, ctx), 3.0)
    assert 4.4e-8 < RUNOUT_FLOORS * FLOOR * rig.clearance_m and "floor" in why
    assert ro.indistinct(ro.extra({"amplitude_m": 2e-6, "phase_deg": 0.0}, {}, ctx), 3.0) is None
    wide = SimpleNamespace(rig=replace(rig, clearance_m=1e-3))
    assert ro.indistinct(ro.extra({"amplitude_m": 2e-6, "phase_deg": 0.0}, {}, wide), 3.0) is None


@pytest.mark.parametrize("name", ["stator_mount", "contact_damping"])
def test_a_similar_rig_is_searched_in_the_same_dimensionless_terms(name):
    """A rig 36 times the paper's in mass and in both stiffnesses has the same natural frequencies
    and the same dimensionless model: the stator's mass ratio, the mount's stiffness over kb, the
    dampings over sqrt(kb m). An effect's fit must search the same dimensionless ranges from the
    same dimensionless starts there, with the same natural sizes (its finite differences and steps
    mean the same); before, a mount's masses were grams whatever the rotor, and on a 32 kg rotor
    its 5 g stator's mode was 100 times faster than the rotor's (and a 1 kg stator out of reach)."""
    from types import SimpleNamespace

    s = 36.0
    big = replace(RIG, mass_kg=RIG.mass_kg * s, ks_N_per_m=RIG.ks_N_per_m * s, kb_N_per_m=RIG.kb_N_per_m * s)
    eff = CATALOGUE[name]

    def groups(rig):
        def unit(c):  # each coordinate's dimensionless unit on this rig
            return {"mass_kg": rig.mass_kg, "stiffness_N_per_m": rig.kb_N_per_m,
                    "damping_Ns_per_m": math.sqrt(rig.kb_N_per_m * rig.mass_kg)}[c]

        ctx = SimpleNamespace(rig=rig, nominal_calibration={"kb_N_per_m": math.log(0.7)})
        coords = eff.coordinates(ctx)
        bounds = [(c.lo / unit(c.name), c.hi / unit(c.name), c.scale / unit(c.name)) for c in coords]
        starts = [tuple(v / unit(c.name) for v, c in zip(g, coords)) for g in eff.starts(ctx)]
        return np.array(bounds), np.array(starts)

    (b0, s0), (b1, s1) = groups(RIG), groups(big)
    assert np.allclose(b0, b1, rtol=1e-12) and np.allclose(s0, s1, rtol=1e-12)


def test_an_unexplained_verdict_says_why_a_model_at_the_noise_is_not_named():
    """Where the only model that reaches the noise is not named (a contact damping no rub has),
    the sentence says so and why, rather than that no model reaches the noise."""
    import importlib

    from rubsweep.diagnose.candidates import Fit

    dg = importlib.import_module("rubsweep.diagnose")
    rem = {"features": [{"feature": "fwd1_im"}], "speed_ranges": [{"speed_rad_s": [500.0, 501.0]}], "removed": 0.6}
    nominal = Fit(effects=(), chi2=37.4, n=200, n_coords=8, noise_chi2=18.9)
    weak = Fit(effects=("contact_damping",), chi2=25.9, n=200, n_coords=9, noise_chi2=18.9,
               extra={"contact_damping_ratio": {"ratio": 3e-4, "sigma": 1e-4}})
    assert weak.adequate and not nominal.adequate and weak.indistinct
    s = dg._sentence_unexplained(weak, nominal, rem)
    assert "is not named" in s and "restitution" in s and "No model" not in s
    far = Fit(effects=("contact_damping",), chi2=80.0, n=200, n_coords=9, noise_chi2=18.9,
              extra={"contact_damping_ratio": {"ratio": 0.1, "sigma": 0.01}})
    assert dg._sentence_unexplained(far, nominal, rem).startswith("No model the tool can fit")
    # a dwell is one speed; a run-up's window a stretch of them
    assert "at 500-501 rad/s." in s
    rem["speed_ranges"] = [{"speed_rad_s": [121.0, 121.1]}, {"speed_rad_s": [300.0, 420.0]}]
    assert "at 121 rad/s, 300-420 rad/s." in dg._sentence_unexplained(far, nominal, rem)


def test_a_mount_stands_only_for_a_softer_stator():
    """Below its mode a stator mount is a spring in series with the contact, which only softens
    it: a model without the mount bends kb down to imitate it, never up. A Stribeck law, whose
    friction falling with speed looks like a stiffer stator or a smaller contact radius, stands for
    either bend (the config's direction is not known from the law)."""
    mount, law = CATALOGUE["stator_mount"], CATALOGUE["stribeck_friction"]
    assert mount.imitates("kb_N_per_m", -0.5) and not mount.imitates("kb_N_per_m", 0.16)
    assert not mount.imitates("clearance_m", -0.1)
    assert law.imitates("kb_N_per_m", 0.16) and law.imitates("kb_N_per_m", -0.2) and law.imitates("contact_radius_m", -0.1)
    assert not law.imitates("eccentricity_m", 0.1)

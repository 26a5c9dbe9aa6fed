"""Physics outside the catalogue: the library terms' kernel slots against closed forms, the residual
force against the calibrated model, the sparse selection, and a discovery end to end."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq
from typer.testing import CliRunner

from rubsweep import config
from rubsweep.cli import app
from rubsweep.diagnose import diagnose, public
from rubsweep.diagnose.residual import NotReconstructable, reconstruct, select_terms
from rubsweep.effects import CATALOGUE
from rubsweep.identify import unbalance_angle
from rubsweep.io import RunData
from rubsweep.simulate import simulate
from rubsweep.synth import recording, stepped_plan
from rubsweep.terms import LIBRARY, residue_columns

from .conftest import ROOT

runner = CliRunner()
CFG = config.load(ROOT / "configs" / "paper_rig.toml")
RIG = CFG.rig
HOLDS = (0.5,) * 8  # the end-to-end discovery: every dwell 0.5 s (the default plan holds its top past the Hopf point for 2 s)


def _rec(effect=None, params=None, seed=1, noise_m=1e-6, holds_s=None):
    plan = stepped_plan(RIG) if holds_s is None else stepped_plan(RIG, holds_s=holds_s)
    cols, meta = recording(RIG.model(0.12), RIG, *plan, effect=effect, params=params or {}, seed=seed,
                           noise_m=noise_m)
    return RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta=meta, path="<rec>", speed=cols["speed"],
                   keyphasor=cols["keyphasor"])


def _theta(run):
    return unbalance_angle(run, RIG.unbalance_phase_deg)[0]


# -- kernel slots: the free rotor's synchronous circle in closed form -----------------------------

def _radius(m, om, extra):
    """R of the synchronous circle R |beta - om^2 + 2 i zeta om + extra(R)| = om^2 (harmonic balance,
    exact for a circular orbit)."""
    return brentq(lambda R: R * abs(m.beta - om**2 + 2j * m.zeta * om + extra(R)) - om**2, 1e-6, 50.0)


@pytest.mark.parametrize("om", [0.3, 0.4])
def test_support_cubic_slot_is_the_hardening_circle(om):
    p = {"k3_N_per_m3": 2e12}
    m = LIBRARY["support_cubic"].apply(RIG.model(0.12), RIG, p)
    k3 = p["k3_N_per_m3"] * RIG.eccentricity_m**2 / RIG.kb_N_per_m
    R = _radius(m, om, lambda R: k3 * R * R)
    run = simulate(m, om, ic=0)
    assert run.result.regime == "no_rub" and R < m.R0
    assert run.features["r_mean"] == pytest.approx(R, rel=2e-3)
    # and it differs from the linear rotor by more than that tolerance
    assert abs(_radius(m, om, lambda R: 0.0) / R - 1) > 0.01


def test_damping_cubic_slot_is_the_damped_circle():
    om = 0.4  # near resonance (0.54), where damping matters, and out of contact
    p = {"c3_Ns3_per_m3": 3e5}
    m = LIBRARY["damping_cubic"].apply(RIG.model(0.12), RIG, p)
    c3 = p["c3_Ns3_per_m3"] * RIG.eccentricity_m**2 * RIG.omega0**3 / RIG.kb_N_per_m
    R = _radius(m, om, lambda R: 1j * c3 * om**3 * R * R)
    run = simulate(m, om, ic=0)
    assert run.result.regime == "no_rub"
    assert run.features["r_mean"] == pytest.approx(R, rel=2e-3)
    assert abs(_radius(m, om, lambda R: 0.0) / R - 1) > 0.01


def test_shaft_force_slot_adds_a_bow_to_the_unbalance():
    om = 0.3
    p = {"force_N": 2.0, "phase_deg": 90.0}
    m = LIBRARY["shaft_force_1x"].apply(RIG.model(0.12), RIG, p)
    b = p["force_N"] / (RIG.kb_N_per_m * RIG.eccentricity_m) * np.exp(1j * math.radians(p["phase_deg"]))
    R = abs(om**2 + b) / abs(m.beta - om**2 + 2j * m.zeta * om)
    run = simulate(m, om, ic=0)
    assert run.features["r_mean"] == pytest.approx(R, rel=2e-3)


@pytest.mark.parametrize("term,order", [("bore_harmonic", 2), ("bore_harmonic_3", 3)])
def test_bore_slot_is_the_clearance_of_the_contact_angle(term, order):
    """The normal force of a bore that is not round: -(r - r0 (1 + a cos(k (psi - psi_k)))) along the
    radius at every contact angle psi (no friction, at rest), none inside that clearance."""
    from rubsweep.integrate import acceleration
    from rubsweep.layout import pack

    p = {"order": float(order), "amplitude": 0.12, "angle_deg": 25.0}
    m = LIBRARY[term].apply(RIG.model(0.0), RIG, p)
    q = pack(m, 0.0)
    for psi in np.linspace(0.0, 2 * math.pi, 13):
        rc = m.R0 * (1 + p["amplitude"] * math.cos(order * (psi - math.radians(p["angle_deg"]))))
        for r in (0.98 * rc, 1.03 * rc):
            x, y = r * math.cos(psi), r * math.sin(psi)
            ax, ay = acceleration(q, np.array([x, y, 0.0, 0.0]), 0.0, 0.0, 0.0, False, 1.0)
            contact = max(r - rc, 0.0)
            assert ax == pytest.approx(-m.beta * x - contact * math.cos(psi), rel=1e-9, abs=1e-12)
            assert ay == pytest.approx(-m.beta * y - contact * math.sin(psi), rel=1e-9, abs=1e-12)
    # a round bore is the config's stator
    m0 = LIBRARY[term].apply(RIG.model(0.0), RIG, dict(p, amplitude=0.0))
    assert np.array_equal(pack(m0, 0.0)[:21], pack(RIG.model(0.0), 0.0)[:21])


@pytest.mark.parametrize("om", [0.25, 0.35])
def test_shaft_stiffness_2x_slot_is_the_closed_form_circle(om):
    """A stiffness turning with the shaft on a synchronous circle R e^(i om tau) adds the force
    -a conj(R) e^(i om tau) (a = dk e^(2i phi) / kb): the orbit stays a circle with D R + a conj(R)
    = om^2, D = beta - om^2 + 2 i zeta om, so R = om^2 (conj(D) - a) / (|D|^2 - |a|^2)."""
    p = {"dk_N_per_m": 0.1 * RIG.ks_N_per_m, "phase_deg": 30.0}
    m = LIBRARY["shaft_stiffness_2x"].apply(RIG.model(0.12), RIG, p)
    a = p["dk_N_per_m"] / RIG.kb_N_per_m * np.exp(2j * math.radians(p["phase_deg"]))
    D = m.beta - om**2 + 2j * m.zeta * om
    R = om**2 * (np.conj(D) - a) / (abs(D) ** 2 - abs(a) ** 2)
    run = simulate(m, om, ic=0)
    assert run.result.regime == "no_rub" and abs(R) < m.R0
    assert run.features["r_mean"] == pytest.approx(abs(R), rel=2e-3)
    assert run.features["r_max"] - run.features["r_min"] < 2e-3 * abs(R)  # a circle
    assert abs(abs(om**2 / D) / abs(R) - 1) > 0.01  # the round shaft's circle is another


def test_shaft_stiffness_2x_is_stiffer_along_the_shaft_axis():
    """At rest (no friction, no contact): a displacement along the shaft-fixed axis theta + phi meets
    ks + dk, one across it ks - dk, at every shaft angle."""
    from rubsweep.integrate import acceleration
    from rubsweep.layout import pack

    p = {"dk_N_per_m": 0.08 * RIG.ks_N_per_m, "phase_deg": -40.0}
    m = LIBRARY["shaft_stiffness_2x"].apply(RIG.model(0.0), RIG, p)
    q = pack(m, 0.0)
    dk = p["dk_N_per_m"] / RIG.kb_N_per_m
    for theta in np.linspace(0.0, 2 * math.pi, 7):
        axis = np.exp(1j * (theta + math.radians(p["phase_deg"])))
        for direction, k in ((axis, m.beta + dk), (1j * axis, m.beta - dk)):
            r = 0.3 * m.R0 * direction
            ax, ay = acceleration(q, np.array([r.real, r.imag, 0.0, 0.0]), 0.0, 0.0, 0.0, False, 1.0, theta)
            assert complex(ax, ay) == pytest.approx(-k * r, rel=1e-9, abs=1e-12)


def test_contact_power_slot_is_the_power_law_of_the_penetration():
    """Fn = R0 (pen / R0)^p (kb e units) along the radius, and nothing inside the clearance."""
    from rubsweep.integrate import acceleration
    from rubsweep.layout import pack

    m = LIBRARY["contact_power"].apply(RIG.model(0.0), RIG, {"exponent": 1.4})
    q = pack(m, 0.0)
    for psi in (0.3, 2.0):
        for pen in (-0.02, 0.01, 0.05):
            r = m.R0 * (1 + pen)
            ax, ay = acceleration(q, np.array([r * math.cos(psi), r * math.sin(psi), 0.0, 0.0]), 0.0, 0.0, 0.0, False, 1.0)
            fn = m.R0 * max(pen, 0.0) ** 1.4
            assert complex(ax, ay) == pytest.approx(-(m.beta * r + fn) * np.exp(1j * psi), rel=1e-9)
    # p = 1 is Eq. (1)'s linear contact
    assert np.array_equal(pack(LIBRARY["contact_power"].apply(RIG.model(0.1), RIG, {"exponent": 1.0}), 0.3),
                          pack(RIG.model(0.1), 0.3))


@pytest.mark.parametrize("term,params", [("friction_speed", {"mu1": 0.08, "v_ref_m_per_s": 3.0}),
                                         ("friction_load", {"mu2": 0.1, "f_ref_N": 4.0})])
def test_friction_slots_make_mu_linear_in_speed_and_load(term, params):
    """Sliding at rest in contact (vrel = Omega Rd): the tangential force is -mu(v, Fn) Fn with
    mu = mu0 + mu1 |vrel| / v_ref or mu0 + mu2 Fn / F_ref, in SI."""
    from rubsweep.integrate import acceleration
    from rubsweep.layout import pack

    mu0, om, psi, pen = 0.12, 0.4, 0.7, 0.04
    m = LIBRARY[term].apply(RIG.model(mu0), RIG, params)
    q = pack(m, om)
    r = m.R0 * (1 + pen)
    ax, ay = acceleration(q, np.array([r * math.cos(psi), r * math.sin(psi), 0.0, 0.0]), 0.0, 0.0, om, False, 1.0)
    fn = r - m.R0
    v_si = om * m.Rd * RIG.eccentricity_m * RIG.omega0  # the sliding speed, m/s
    f_si = fn * RIG.kb_N_per_m * RIG.eccentricity_m  # the normal force, N
    mu = mu0 + (params["mu1"] * v_si / params["v_ref_m_per_s"] if "mu1" in params else params["mu2"] * f_si / params["f_ref_N"])
    tangential = complex(ax, ay) + (m.beta * r + fn) * np.exp(1j * psi)
    assert tangential == pytest.approx(-mu * fn * 1j * np.exp(1j * psi), rel=1e-9)


def test_a_corrected_config_takes_a_library_term(tmp_path):
    text = (ROOT / "configs" / "paper_rig.toml").read_text() + "\n[effects]\nsupport_cubic = { k3_N_per_m3 = 1.3e12 }\n"
    f = tmp_path / "rig.toml"
    f.write_text(text)
    cfg = config.load(f)
    assert cfg.model.terms["support_k3"] == pytest.approx(1.3e12 * RIG.eccentricity_m**2 / RIG.kb_N_per_m)
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("support_cubic", "bore_harmonic_9"))
    r = runner.invoke(app, ["map", str(bad), "-o", str(tmp_path / "m.parquet")])
    assert r.exit_code == 2 and "bore_harmonic_9" in r.output.splitlines()[-1]


# -- the residual force and the selection -------------------------------------------------------

def test_residual_force_of_the_true_model_is_the_noise():
    """Against the rig that made a noise-free recording, the reconstructed force is nearly zero:
    a calibration change fitted to it is under 1% of each value."""
    run = _rec(noise_m=1e-9)
    st, f = reconstruct(run, _theta(run), RIG, 0.12)
    res = residue_columns(st)
    X = np.column_stack(list(res.values()))
    A = np.concatenate([X.real, X.imag])
    y = np.concatenate([f.real, f.imag])
    c = dict(zip(res, np.linalg.lstsq(A, y, rcond=None)[0]))
    assert abs(c["calibration.ks"]) < 0.01 * RIG.ks_N_per_m
    assert abs(c["calibration.kb"]) < 0.01 * RIG.kb_N_per_m
    assert abs(c["calibration.eccentricity"]) < 0.01 * RIG.eccentricity_m
    assert abs(c["calibration.mu"]) < 0.01 * 0.12


@pytest.mark.parametrize("term,params", [("support_cubic", {"k3_N_per_m3": 1.3e12}),
                                         ("shaft_force_1x", {"force_N": 2.0, "phase_deg": 90.0})])
def test_selection_finds_a_hidden_term(term, params):
    """With 1 um of probe noise, the regression picks the hidden term alone, stable under
    resampling, with its parameters within 5% (phase within 5 degrees)."""
    run = _rec(term, params)
    sel = select_terms(run, _theta(run), RIG, 0.12)
    assert [t["term"] for t in sel.terms] == [term], sel.terms
    t = sel.terms[0]
    assert t["stability"] >= 0.8
    for k, truth in params.items():
        got = t["parameters"][k]
        if k.endswith("_deg"):
            assert abs((got - truth + 180) % 360 - 180) < 5
        else:
            assert got == pytest.approx(truth, rel=0.05)


@pytest.mark.parametrize("effect,params", [(None, {}), ("side_load", {"force_N": 3.0, "angle_deg": -90.0})])
def test_selection_leaves_the_catalogue_and_the_noise_alone(effect, params):
    """No library term on a recording with no effect, nor on one with a catalogue effect (the
    regression carries the catalogue's forces)."""
    run = _rec(effect, params, seed=4)
    sel = select_terms(run, _theta(run), RIG, 0.12)
    assert sel.terms == []


def test_a_turning_stiffness_is_a_near_miss_of_the_regression():
    """A stiffness turning with the shaft (6% of ks) on a plan with no static load acts as a 1X force
    that the calibration imitates at each plateau: sample by sample it removes far less than 1% of
    the residual power (the probe noise's acceleration swamps it), so the selection takes nothing.
    Its evidence alone is still positive, and it is the first near miss, dk within 15% and the phase
    within 10 degrees: the proposal the simulation then verifies."""
    from rubsweep.diagnose.residual import LEAST_SHARE, NEAR_EVIDENCE

    truth = {"dk_N_per_m": 0.06 * RIG.ks_N_per_m, "phase_deg": 60.0}
    run = _rec("shaft_stiffness_2x", truth, seed=3)
    sel = select_terms(run, _theta(run), RIG, 0.12)
    assert sel.terms == []
    t = sel.near[0]
    assert t["term"] == "shaft_stiffness_2x", sel.near
    assert t["evidence"] > NEAR_EVIDENCE and t["share_removed"] < LEAST_SHARE
    assert t["parameters"]["dk_N_per_m"] == pytest.approx(truth["dk_N_per_m"], rel=0.15)
    assert abs((t["parameters"]["phase_deg"] - 60.0 + 90) % 180 - 90) < 10


def test_plateau_stability_is_the_bootstrap_share():
    """The near miss's stability: evidence spread over every plateau survives every resample of the
    plateaus; evidence held by one plateau of m is lost where a resample misses it, with the
    probability (1 - 1/m)^m (0.35 for m = 10)."""
    from types import SimpleNamespace

    from rubsweep.diagnose.discovery import plateau_stability

    m, n = 10, 400
    base = SimpleNamespace(z=np.full((m, 4), 3.0), k=3, prior_chi2=0.0)
    spread = SimpleNamespace(z=np.full((m, 4), 1.0), k=5, prior_chi2=0.0)
    assert plateau_stability(base, spread, n) == 1.0
    z = base.z.copy()
    z[4] = 0.0  # one plateau holds all of the evidence (36 chi^2 against the 18 needed)
    held = SimpleNamespace(z=z, k=5, prior_chi2=0.0)
    assert plateau_stability(base, held, n) == pytest.approx(1 - (1 - 1 / m) ** m, abs=0.08)


def test_what_cannot_be_reconstructed_says_why():
    run = _rec()
    every = 12  # 833 Hz: 8 samples per period of the fastest whirl
    slow = replace(run, t=run.t[::every], x=run.x[::every], y=run.y[::every], speed=run.speed[::every],
                   keyphasor=run.keyphasor[::every])
    with pytest.raises(NotReconstructable, match="samples per period"):
        reconstruct(slow, _theta(run)[::every], RIG, 0.12)
    with pytest.raises(NotReconstructable, match="saturated"):
        reconstruct(run, _theta(run), RIG, 0.12, saturated=0.2)
    with pytest.raises(NotReconstructable, match="keyphasor"):
        reconstruct(run, None, RIG, 0.12)


# -- end to end -----------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("candidates", [
    # the effects that change the support's stiffness or the orbit's centre: the nearest the
    # catalogue comes to a hardening support (every run of the suite)
    ("anisotropic_support", "side_load"),
    pytest.param(tuple(CATALOGUE), marks=pytest.mark.study),  # the whole catalogue (-m study; and the discovery study)
], ids=["near effects", "catalogue"])
def test_a_hardening_support_is_discovered(tmp_path, candidates):
    """A cubic support no catalogue effect has: the verdict is `discovered`, the term verified
    through the full simulation (adequate), k3 within 15%, its formula in words; the corrected
    config carries it and `rubsweep map` reads it."""
    run = _rec("support_cubic", {"k3_N_per_m3": 1.3e12}, holds_s=HOLDS)
    rep = diagnose(run, CFG, jobs=1, candidates=candidates)
    d = public(rep)
    v = d["verdict"]
    assert v["effect"] == "discovered", v["sentence"]
    assert v["adequate"] and [t["term"] for t in v["terms"]] == ["support_cubic"]
    t = v["terms"][0]
    assert t["parameters"]["k3_N_per_m3"] == pytest.approx(1.3e12, rel=0.15)
    assert "hardens" in t["formula"] and "k3" in t["formula"]
    assert d["discovery"]["reconstructed"] and d["discovery"]["residual_force"]["terms"][0]["term"] == "support_cubic"
    assert rep.figure_data.residual_force["support_cubic"]["x"]
    from rubsweep.diagnose.report import corrected_config_text

    f = tmp_path / "fitted.toml"
    f.write_text(corrected_config_text(rep, CFG, "rec"))
    cfg = config.load(f)
    assert cfg.effects["support_cubic"]["k3_N_per_m3"] == pytest.approx(t["parameters"]["k3_N_per_m3"])
    json.dumps(d)  # strict JSON


def test_discovery_says_why_it_could_not_reconstruct():
    """When the force cannot be reconstructed, the search outside the catalogue gives the reason
    and fits nothing (the diagnosis then rests on the features): a clipped probe, too slow a DAQ."""
    from types import SimpleNamespace

    from rubsweep.diagnose.discovery import discover, summary
    from rubsweep.diagnose.features import FEATURES

    run = _rec()
    rec = np.zeros((3, len(FEATURES)))

    def never(*a, **k):
        raise AssertionError("nothing is fitted without a reconstructed force")

    clipped = rec.copy()
    clipped[1, FEATURES.index("saturated")] = 0.2
    d = SimpleNamespace(original=run, sim=SimpleNamespace(theta_original=_theta(run)), rig=RIG, rec=clipped)
    out = discover(d, SimpleNamespace(mu=0.12), never, 1, None, {})
    assert out.verified is None and "saturated" in out.reason
    every = 12
    slow = replace(run, t=run.t[::every], x=run.x[::every], y=run.y[::every], speed=run.speed[::every],
                   keyphasor=run.keyphasor[::every])
    d = SimpleNamespace(original=slow, sim=SimpleNamespace(theta_original=_theta(run)[::every]), rig=RIG, rec=rec)
    out = discover(d, SimpleNamespace(mu=0.12), never, 1, None, {})
    assert out.verified is None and "samples per period" in out.reason
    assert "not reconstructed" in summary(out.to_dict())

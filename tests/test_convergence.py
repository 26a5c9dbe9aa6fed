"""Convergence: halving the step, integrating 500+ periods, tighter tolerances and more starts
change neither the classification nor the steady radius."""

from __future__ import annotations

import pytest

from rubsweep.config import Solver
from rubsweep.simulate import simulate

# (Omega, mu, start) covering every regime and contact state
CELLS = [
    (0.3, 0.05, 0, "no_rub"),
    (0.7, 0.12, 2, "full_annular"),
    (0.875, 0.12, 0, "partial"),
    (0.574, 0.2, 0, "partial"),
    (1.2, 0.12, 1, "backward_whirl"),
    (0.6, 0.10, 1, "backward_whirl"),
    (0.04, 0.3, 1, "backward_whirl"),
]
VARIANTS = {
    "half step": Solver(steps_per_whirl=192),
    "500+ periods": Solver(min_periods=500, record_tau=1600.0),
    "tighter tolerances": Solver(tol_periodic=1e-8, tol_window=5e-4),
}


@pytest.mark.parametrize("om,mu,ic,regime", CELLS)
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_steady_state_is_converged(paper, om, mu, ic, regime, variant):
    m = paper.with_mu(mu)
    base = simulate(m, om, ic=ic)
    other = simulate(m, om, VARIANTS[variant], ic=ic)
    assert base.result.regime == regime
    assert other.result.regime == base.result.regime
    assert other.result.contact_state == base.result.contact_state
    assert other.features["r_mean"] == pytest.approx(base.features["r_mean"], rel=0.01)
    assert other.features["r_max"] == pytest.approx(base.features["r_max"], rel=0.01)
    assert other.features["contact_fraction"] == pytest.approx(base.features["contact_fraction"], abs=0.01)
    if variant == "500+ periods":
        assert other.periods >= 500


@pytest.mark.parametrize("om,mu", [(0.875, 0.12), (1.2, 0.12), (0.7, 0.12), (0.6, 0.3), (0.3, 0.12), (0.5, 0.1)])
def test_ensemble_size(paper, om, mu):
    """The default starts find every regime that 32 starts find."""
    m = paper.with_mu(mu)
    few = {simulate(m, om, ic=i).result.regime for i in range(8)}
    many = {simulate(m, om, ic=i).result.regime for i in range(32)}
    assert few == many


@pytest.mark.parametrize("mount", [
    {"mass_kg": 0.005, "stiffness_N_per_m": 0.3, "damping_Ns_per_m": 5.0},  # stiffness in units of kb
    {"mass_kg": 0.01, "stiffness_N_per_m": 1.0, "damping_Ns_per_m": 20.0},
    {"mass_kg": 0.05, "stiffness_N_per_m": 3.0, "damping_Ns_per_m": 50.0},
])
def test_a_mounted_stator_is_converged_in_its_step(monkeypatch, mount):
    """A mounted stator's mode is resolved by theory.STATOR_STEPS steps per period: through the
    default test plan, every compared feature is within 0.1 of its sigma of the same run at four
    times as many steps (light and heavy stators, soft and stiff mounts; the top dwell of 2 s is
    trimmed, its steady averages read over two windows against the model floor)."""
    import numpy as np

    from rubsweep import config, theory
    from rubsweep.diagnose.candidates import Diagnosis
    from rubsweep.catalogue import lookup
    from rubsweep.io import RunData
    from rubsweep.synth import recording, stepped_plan

    from .conftest import ROOT

    cfg = config.load(ROOT / "configs" / "paper_rig.toml")
    rig = cfg.rig
    p = dict(mount, stiffness_N_per_m=mount["stiffness_N_per_m"] * rig.kb_N_per_m)
    cols, meta = recording(rig.model(0.12), rig, *stepped_plan(rig), effect="stator_mount", params=p, seed=1)
    run = RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta=meta, path="<rec>", speed=cols["speed"],
                  keyphasor=cols["keyphasor"])
    d = Diagnosis(run, cfg)
    m = lookup("stator_mount").apply(rig.model(0.12), rig, p)
    z = {}
    for steps in (theory.STATOR_STEPS, 4 * theory.STATOR_STEPS):
        monkeypatch.setattr(theory, "STATOR_STEPS", steps)
        z[steps], _ = d.residual(rig, m)  # what the diagnosis compares, in sigmas (a trimmed dwell's two windows too)
    a, b = z.values()
    assert np.max(np.abs(a - b)) < 0.1


def test_past_the_hopf_point_a_diagnosis_model_is_converged_in_its_step(monkeypatch):
    """Past the Hopf point of full annular rub (the paper's rig at 0.8 and 0.9 omega0, mu 0.12 over
    mu_hopf 0.115 and 0.108) the orbit grows from the seed the ramps leave, and a step's own error
    seeds it too. A recording at a quarter of the model's step (synth.RECORDING_FINE; it agreed with
    an independent simulator at a relative tolerance of 1e-10 to 0.02 um) swings some 2 um over the
    top dwell's steady half. The diagnosis's model, its step halved from the ramp into the dwell
    before the Hopf point (forward.FINE_STEPS), swings as far to within 30% (2.2 um against 1.8: the
    rest is seeded before the finer steps start, and three or four times finer steps there leave it
    as it is); at the default step throughout it swung seven times as far."""
    import importlib

    import numpy as np

    from rubsweep import config
    from rubsweep.diagnose.candidates import Diagnosis
    from rubsweep.io import RunData
    from rubsweep.synth import recording, stepped_plan

    forward = importlib.import_module("rubsweep.diagnose.forward")
    cfg = config.load("configs/paper_rig.toml")
    rig = cfg.rig
    speeds = (0.2, 0.25, 0.3, 0.35, 0.4, 0.6, 0.7, 0.8, 0.9)
    cols, _ = recording(rig.model(0.12), rig, *stepped_plan(rig, speeds=speeds, holds_s=1.4), seed=3, noise_m=0.0)
    run = RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta={"units": "SI"}, path="<hopf>", speed=cols["speed"],
                  keyphasor=cols["keyphasor"])

    def swings(fine: int):
        monkeypatch.setattr(forward, "FINE_STEPS", fine)
        d = Diagnosis(run, cfg)
        v = {c.name: 0.0 for c in d.problem((), None, []).coords}
        v["mu"] = 0.12
        r, m, _, _, _ = d.build((), v, None)
        x, y = d.sim.simulate(r, m)
        p = d.sim.pls[-1]
        assert p.speed == pytest.approx(0.9 * rig.omega0, rel=1e-3)
        sl = slice(p.i0, p.i1)
        return np.ptp(np.hypot(d.run.x[sl], d.run.y[sl])), np.ptp(np.hypot(x[sl], y[sl])), d.sim.fine_from, d.sim.pls

    rec, model, start, pls = swings(forward.FINE_STEPS)
    assert 1e-6 < rec < 5e-6  # it grows, slowly: a few um on an orbit of 277 um
    assert model == pytest.approx(rec, rel=0.3)
    # the finer steps start at the ramp into the dwell at 0.7 omega0 (mu_hopf 0.124, within HOPF_MARGIN)
    assert start == pls[-4].i1
    _, coarse, _, _ = swings(1)
    assert coarse > 3.0 * rec

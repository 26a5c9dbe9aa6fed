"""Continued branches of period-1 responses against the closed-form theory, against slow run-ups
and against simulation from nearby starts (`rubsweep branches`)."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from rubsweep import periodic as B
from rubsweep import integrate as K
from rubsweep import theory
from rubsweep.cli import app
from rubsweep.config import Model, Solver
from rubsweep.continuation import Steps
from rubsweep.simulate import simulate
from rubsweep.speedrun import jumps, profile_run, ramp, windows

MUS = (0.05, 0.12, 0.2)
SIDE = Model(mu=0.05).with_terms(force_y=-0.15)  # a side load of 0.15 kb e (its static deflection 0.34 R0)


def continued(m, method, lo=0.05, hi=1.3, param="omega", fixed=None, starts=0):
    prob = B.formulation(m, param, m.mu if fixed is None else fixed, (lo, hi), Solver(), method)
    res = B.continue_branches(prob, starts=starts)
    return prob, res, B.rows(res)


def at(rows, name, key="omega"):
    return [r[key] for r in rows if r["event"] == name]


def rel(a, b):
    return abs(a - b) / abs(b)


@pytest.fixture(scope="module")
def frame():
    return {mu: continued(Model(mu=mu), "frame") for mu in MUS}


@pytest.fixture(scope="module")
def side():
    return continued(SIDE, "shooting", hi=1.2)


@pytest.mark.parametrize("mu", MUS)
def test_isotropic_events_lie_on_the_analytic_boundaries(frame, mu):
    """Fold, Hopf point and contact onset / loss of the one branch from the linear response
    within 0.5% in Omega of the closed forms (saddle-node, Routh-Hurwitz, Omega_l and Omega_u)."""
    _, res, rows = frame[mu]
    t = theory.transition_speeds(Model(mu=mu))
    assert len(res.branches) == 1 and res.branches[0].end.startswith("reached Omega = 1.3")
    (fold,) = at(rows, "fold")
    (onset,) = at(rows, "contact_onset")
    (loss,) = at(rows, "contact_loss")
    assert rel(fold, t["saddle_node"]) < 5e-3
    assert rel(onset, t["omega_l"]) < 5e-3
    assert rel(loss, t["omega_u"]) < 5e-3
    hopf = at(rows, "hopf")
    if "hopf" in t:  # mu = 0.12: the upper branch loses stability at the Routh-Hurwitz point
        assert rel(min(hopf), t["hopf"]) < 5e-3
    else:  # none on the upper branch before the fold (0.05), or it is born unstable at contact onset (0.2)
        assert not [h for h in hopf if h < fold - 0.02]


@pytest.mark.parametrize("mu", MUS)
def test_radius_and_stability_are_those_of_the_closed_form(frame, mu):
    """Every point in contact is a full annular rub state of the quadratic's radius, and stable
    exactly where Routh-Hurwitz says (points where the Hurwitz determinant is near zero left out);
    every point off contact is the free rotor's response, stable."""
    m = Model(mu=mu)
    _, _, rows = frame[mu]
    checked = 0
    for r in rows:
        if r["event"]:
            continue
        if r["gap"] < -1e-6:
            assert rel(r["r_max"], abs(theory.linear_response(m, r["omega"]))) < 1e-6
            assert r["stable"]
            continue
        if r["gap"] < 1e-4:
            continue
        radii = theory.full_annular_radii(m, r["omega"])
        R = min(radii, key=lambda x: abs(x - r["r_max"]))
        assert rel(r["r_max"], R) < 1e-6
        a = theory.full_annular_quartic(m, r["omega"], R)
        if abs(theory.hurwitz(a)) > 1e-3 and min(a[2], a[3]) > 1e-3 or a[3] < -1e-3:
            assert r["stable"] == theory.full_annular_stable(m, r["omega"], R), r
            checked += 1
    assert checked > 50


def test_stability_lost_at_contact_onset_where_theory_says_it_is_born_unstable(frame):
    """mu = 0.2: the full annular branch is Hopf-unstable from Omega_l (Hurwitz < 0 there): the
    continuation reports the change of stability on the contact event, not as a smooth Hopf point."""
    _, _, rows = frame[0.2]
    (onset,) = [r for r in rows if r["event"] == "contact_onset"]
    assert "change of stability" in onset["detail"] and not onset["stable"]
    _, _, rows = frame[0.05]
    (onset,) = [r for r in rows if r["event"] == "contact_onset"]
    assert "change of stability" not in onset["detail"] and onset["stable"]


def test_shooting_finds_what_the_turning_frame_finds():
    """On the isotropic rig the once-per-revolution map gives the same events (within 0.5% of the
    theory) and the same multipliers as exp(lambda T) of the turning frame (to 1e-3)."""
    prob, res, rows = continued(Model(mu=0.12), "shooting")
    t = theory.transition_speeds(Model(mu=0.12))
    assert rel(at(rows, "fold")[0], t["saddle_node"]) < 5e-3
    assert rel(min(at(rows, "neimark_sacker")), t["hopf"]) < 5e-3
    assert rel(at(rows, "contact_onset")[0], t["omega_l"]) < 5e-3
    assert rel(at(rows, "contact_loss")[0], t["omega_u"]) < 5e-3
    fr = B.Frame(Model(mu=0.12), "omega", 0.12, (0.05, 1.3), Solver())
    picked = [r for r in rows if not r["event"] and abs(r["gap"]) > 1e-3][::25]
    assert len(picked) > 10
    for r in picked:
        u = fr.unknowns(r["omega"], np.array([r["x"], r["y"]]))
        mult = fr.multipliers(u, None)
        assert abs(np.max(np.abs(mult)) - r["multiplier_abs"]) < 1e-3, r


def test_continuation_in_mu_finds_the_hopf_friction():
    """At fixed Omega = 0.6 the full annular state loses stability at the mu of Routh-Hurwitz."""
    m = Model(mu=0.0)
    prob = B.formulation(m, "mu", 0.6, (0.0, 0.4), Solver(), "frame")
    sync = theory.full_annular_amplitude(m, 0.6, theory.full_annular_radii(m, 0.6)[0])
    res = B.continue_branches(prob, starts=0, guess=np.array([sync.real, sync.imag]))
    rows = B.rows(res)
    (hopf,) = at(rows, "hopf", "mu")
    assert rel(hopf, theory.mu_hopf(Model(), 0.6)) < 5e-3


def test_side_load_fold_is_the_jump_of_a_slow_run_up(side):
    """No closed form: the fold of the side-loaded rig's full annular branch is where a slow
    run-up (dOmega/dtau = 1e-5) jumps down, within 1%; and it is not the isotropic fold."""
    _, res, rows = side
    folds = at(rows, "fold")
    upper = max(folds)
    run = profile_run(SIDE, *ramp(0.9, 1.2, 1e-5), Solver())
    s = run.samples
    ws = windows(s[:, K.C_TAU], s[:, K.C_X], s[:, K.C_Y], s[:, K.C_OMEGA], SIDE.R0, SIDE.Rd,
                 theory.coupled_frequency(SIDE))
    down = [j for j in jumps(ws, SIDE.R0) if j.r_to < j.r_from]
    assert down
    assert rel(down[0].speed, upper) < 1e-2
    assert len(folds) == 2  # the branch turns back, and again onto a stable partial contact branch


def poincare_distance(run, r) -> float:
    """Largest distance (of R0) of the run's steady state, once a revolution at shaft angle 0,
    from the branch point's state."""
    rec = run.samples[run.samples[:, K.C_TAU] >= run.steady_start - 1e-9 * run.plan.period]
    every = run.plan.steps_per_period // run.plan.sample_every
    pts = rec[::every]
    return float(np.max(np.hypot(pts[:, K.C_X] - r["x"], pts[:, K.C_Y] - r["y"]))) / SIDE.R0


def test_stability_is_what_simulation_from_a_nearby_start_finds(side):
    """Every stable point sampled is found again by `simulate` from a start 1e-3 R0 off it (the
    offset decays over 50-fold); every unstable one is left: the steady state reached stays at
    least a tenth of the start's offset away (another orbit; a small period-2 orbit just past a
    period doubling; a torus past a Neimark-Sacker point)."""
    _, _, rows = side
    pts = [r for r in rows if not r["event"] and abs(r["multiplier_abs"] - 1.0) > 0.03 and r["gap"] > 0.0]
    stable = [r for r in pts if r["stable"]][::40][:6]
    unstable = [r for r in pts if not r["stable"]][::8][:4]
    assert len(stable) >= 4 and len(unstable) >= 2
    for r in stable + unstable:
        y0 = np.array([r["x"] + 1e-3 * SIDE.R0, r["y"], r["vx"], r["vy"]])
        dev = poincare_distance(simulate(SIDE, r["omega"], y0=y0), r)
        if r["stable"]:
            assert dev < 2e-5, (r["omega"], dev)
        else:
            assert dev > 1e-4, (r["omega"], dev)


def test_a_branch_ends_with_its_reason():
    """A branch that leaves the window, one that runs out of points, and a start that does not
    converge each say why; nothing silently wrong."""
    prob = B.formulation(Model(mu=0.12), "omega", 0.12, (0.05, 1.3), Solver(), "frame")
    prob.r_limit = 2.0
    res = B.continue_branches(prob, starts=0)
    assert res.branches[0].end.startswith("left the window: the orbit's radius passed 2 R0")
    assert max(r["r_max"] for r in B.rows(res)) < 2.2 * prob.R0
    res = B.continue_branches(prob, starts=0, steps=Steps(max_points=30))
    assert res.branches[0].end == "30 points"
    res = B.continue_branches(prob, starts=0, guess=np.array([np.nan, 0.0]))
    assert not res.branches and res.starts[0].outcome == "the start diverged"


def test_cli_writes_branches_and_plots_them(tmp_path):
    out = tmp_path / "b.parquet"
    r = CliRunner().invoke(app, ["branches", "configs/paper.toml", "--mu", "0.12", "--starts", "1", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "hopf 0.7413" in r.output and "reached Omega = 1.3" in r.output
    t = pq.read_table(out)
    for c in ("branch", "omega", "mu", "r_max", "fwd1", "bwd1", "contact", "stable", "multiplier_abs",
              "multiplier_arg", "event"):
        assert c in t.column_names
    d = t.to_pydict()
    assert set(d["event"]) >= {"", "fold", "hopf", "contact_onset", "contact_loss"}
    assert d["end"][-1].startswith("reached Omega")
    import json

    meta = json.loads(pq.read_schema(out).metadata[b"rubsweep"])
    assert meta["kind"] == "branches" and meta["branches"][0]["end"] == d["end"][-1]
    png = tmp_path / "b.png"
    r = CliRunner().invoke(app, ["plot", "branches", str(out), "-o", str(png)])
    assert r.exit_code == 0 and png.stat().st_size > 10_000, r.output


@pytest.mark.parametrize("args, words", [
    (["--mu", "0.1", "--omega", "0.5"], "--mu/--omega"),
    (["--from", "1.0", "--to", "0.5"], "--to"),
    (["--mu", "abc"], "--mu"),
    (["--from", "0"], "--from"),
    (["--method", "newton"], "--method"),
])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, args, words):
    out = tmp_path / "b.parquet"
    r = CliRunner().invoke(app, ["branches", "configs/paper.toml", *args, "-o", str(out)])
    assert r.exit_code == 2 and words in r.output and len(r.output.strip().splitlines()) == 1, r.output
    assert not out.exists()


def test_frame_refuses_a_rig_that_is_not_isotropic(tmp_path):
    cfg = tmp_path / "side.toml"
    cfg.write_text(open("configs/paper.toml").read().replace("mu = 0.12", "mu = 0.12\nforce_y = -0.1"))
    r = CliRunner().invoke(app, ["branches", str(cfg), "--method", "frame", "-o", str(tmp_path / "b.parquet")])
    assert r.exit_code == 2 and "isotropic" in r.output


def test_a_simulated_start_is_continued_both_ways_into_the_same_branch(frame):
    """Without the linear start, the steady state simulated from the synchronous start at
    mid-window is continued down and up: the same one branch and events as from the linear response."""
    prob = B.formulation(Model(mu=0.05), "omega", 0.05, (0.05, 1.3), Solver(), "frame")
    res = B.continue_branches(prob, starts=1, ics=(2,), guess=np.array([np.nan, 0.0]))
    assert len(res.branches) == 1 and res.starts[1].outcome == "branch 0"
    rows = B.rows(res)
    ref = frame[0.05][2]
    for name in ("contact_onset", "fold", "contact_loss"):
        assert rel(at(rows, name)[0], at(ref, name)[0]) < 1e-6
    lam = [r["omega"] for r in rows]
    assert min(lam) == pytest.approx(0.05) and max(lam) == pytest.approx(1.3)
    assert "reached Omega = 0.05" in res.branches[0].end and "reached Omega = 1.3" in res.branches[0].end

"""Boundaries: each curve is where its defining condition holds, finely enough sampled, and the
simulated map agrees with the theory's regime sets."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rubsweep import config, theory
from rubsweep.boundaries import Window, boundaries_table, closed_form_curves, mu_dw
from rubsweep.compare import compare
from rubsweep.sweep import run_map

from .conftest import ROOT

W = Window()


@pytest.fixture(scope="module")
def curves(paper_module):
    return closed_form_curves(paper_module, W)


@pytest.fixture(scope="module")
def paper_module():
    return config.Model()


def test_saddle_node_is_where_the_branch_folds(paper, curves):
    c = curves["saddle_node"]
    lo, hi = theory.omega_rub_limits(paper)
    for om, mu in zip(c["omega"], c["mu"]):
        m = paper.with_mu(mu)
        assert om > hi
        assert len(theory.full_annular_radii(m, om - 1e-4)) == 2  # two branches just below the fold
        assert theory.full_annular_radii(m, om + 1e-4) == []  # none just above


def test_hopf_is_where_stability_changes(paper, curves):
    c = curves["hopf"]
    assert len(c["omega"]) > 10
    for om, mu in zip(c["omega"], c["mu"]):
        R_lo = theory.full_annular_radii(paper.with_mu(mu - 1e-4), om)[0]
        R_hi = theory.full_annular_radii(paper.with_mu(mu + 1e-4), om)[0]
        assert theory.full_annular_stable(paper.with_mu(mu - 1e-4), om, R_lo)
        assert not theory.full_annular_stable(paper.with_mu(mu + 1e-4), om, R_hi)
    # mu = 0.12 at Omega = 0.875 lies above it (Hopf-unstable), at Omega = 0.7 below it
    assert np.interp(0.875, c["omega"], c["mu"]) < 0.12 < np.interp(0.7, c["omega"], c["mu"])


@pytest.mark.parametrize("name,f", [
    ("df", lambda m, o: theory.mu_df(m, o)),
    ("hopf", lambda m, o: theory.mu_hopf(m, o, 0.4)),
])
def test_linear_interpolation_within_1e3(paper, curves, name, f):
    c = curves[name]
    o = np.array(c["omega"])
    u = np.array(c["mu"])
    mids = 0.5 * (o[1:] + o[:-1])
    exact = np.array([f(paper, x) for x in mids])
    ok = np.isfinite(exact) & (exact <= 0.8)  # the part of DF that is drawn (it rises to infinity at Omega -> 0)
    assert np.max(np.abs(np.interp(mids[ok], o, u) - exact[ok])) <= 1e-3


@pytest.mark.slow
def test_dw_lies_between_df_and_where_rest_gives_partial(paper):
    om = 0.8
    mu, unc = mu_dw(paper, om, W)
    assert theory.mu_df(paper, om) < mu < 0.4 and unc < 0.01
    from rubsweep.simulate import simulate

    assert simulate(paper.with_mu(mu - 2 * unc - 0.01), om, ic=0).result.regime == "partial"
    assert simulate(paper.with_mu(mu + 2 * unc + 0.01), om, ic=0).result.regime == "backward_whirl"


def test_table_has_the_spec_columns(paper):
    t = boundaries_table(paper, Window(0.0, 1.3, 0.0, 0.4), dw=False)
    assert t.column_names == ["curve", "omega", "mu", "uncertainty"]
    assert set(t.column("curve").to_pylist()) == {"omega_l", "omega_u", "saddle_node", "hopf", "df"}


def test_coarse_paper_grid_agrees_with_theory(tmp_path):
    """Issue target: at least 95% of cells have exactly the regime set theory predicts."""
    cfg = config.load(ROOT / "configs" / "paper.toml")
    sw = replace(cfg.sweep, omega=tuple(np.round(np.linspace(0.0, 1.3, 14), 4)), mu=(0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4))
    cfg = replace(cfg, sweep=sw)
    out = tmp_path / "map.parquet"
    run_map(cfg, out, jobs=1)
    import pyarrow.parquet as pq

    res = compare(pq.read_table(out), cfg.model, cfg.solver)
    assert len(res.cells) == 14 * 7
    assert res.agreement >= 0.95, res.to_dict()["disagreeing"]

"""Which test separates two models that explain a recording equally well (rubsweep.diagnose.separate)."""

from __future__ import annotations

import numpy as np

from rubsweep.diagnose.candidates import Diagnosis, Fit
from rubsweep.diagnose.separate import SEPARATES, plan, separation

from .test_diagnose import CFG, rec


def _fits(d: Diagnosis, offset_m: float):
    base = {c.name: 0.0 for c in d.cal_coords()}
    base.update(mu=0.12, dphase=0.0)
    a = Fit((), values=dict(base))
    b = Fit(("stator_offset",), values=dict(base, **{"stator_offset.dx_m": offset_m, "stator_offset.dy_m": 0.0}))
    return a, b


def test_plan_goes_up_and_down_beyond_the_tested_speeds():
    t, w, steps = plan([100.0, 300.0, 500.0], 10_000.0)
    assert min(w) < 100.0 and max(w) > 500.0
    assert [d for _, d in steps].count("up") == [d for _, d in steps].count("down") + 1
    assert np.all(np.diff(t) > 0)


def test_a_model_is_not_separated_from_itself_and_an_offset_is():
    run = rec(seed=2)[0]
    d = Diagnosis(run, CFG)
    a, b = _fits(d, 2e-5)
    ctx = None  # no effect here reads the context
    same = separation(d, a, a, ctx)
    assert same["sigma"] < 1e-6 and not same["separates"]
    # a stator 20 um off centre moves the orbit only where the rotor touches it: in contact, by a
    # share of the offset that the noise (1 um over a plateau's samples) resolves many times over
    diff = separation(d, a, b, ctx)
    assert diff["separates"] and diff["sigma"] > 10 * SEPARATES
    assert diff["direction"] in ("up", "down") and "rad/s" in diff["advice"]


def test_the_separation_figure_is_drawn(tmp_path):
    from rubsweep.plot import separation_figure

    d = Diagnosis(rec(seed=2)[0], CFG)
    a, b = _fits(d, 2e-5)
    sep = separation(d, a, b, None)
    assert len(sep["curve"]["a"]) == len(sep["curve"]["speed_rad_s"]) == len(sep["plan"]["speeds_rad_s"])
    (out,) = separation_figure([sep], tmp_path / "separation.png")
    assert out.stat().st_size > 10_000

"""A lone fit's simulations spread over processes: the same numbers, counted the same."""

from __future__ import annotations

import numpy as np
import pytest

from rubsweep import config
from rubsweep.diagnose import Diagnosis
from rubsweep.diagnose.fit import FD_STEP, Problem, fit, forward_columns, scaled
from rubsweep.diagnose.spread import SHARED_BYTES, evaluate, spreading
from rubsweep.effects import Coord
from rubsweep.io import RunData
from rubsweep.synth import recording, stepped_plan

from .conftest import ROOT

CFG = config.load(ROOT / "configs" / "paper_rig.toml")


def test_a_jacobian_spread_over_two_processes_is_the_one_computed_here():
    """The columns of a nominal model's Jacobian at a point in contact, each a simulation of the
    whole recording started from the orbits of the evaluation it perturbs (the simulator's chord
    steps): spread, they are bit for bit those computed in this process, and the simulations the
    workers ran are counted here."""
    rig = CFG.rig
    cols, meta = recording(rig.model(0.12), rig, *stepped_plan(rig), seed=4)
    run = RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta=meta, path="<rec>", speed=cols["speed"],
                  keyphasor=cols["keyphasor"])
    d = Diagnosis(run, CFG)
    prob = d.problem((), None, [])
    fun, lo, hi, scale = scaled(prob)
    v = {c.name: c.centre for c in prob.coords}
    v["mu"], v["dphase"] = 0.15, 0.0
    u = np.array([v[n] for n in prob.names]) / scale
    f0 = fun(u)  # the evaluation the columns perturb: its orbits are where they start
    with d.sim.perturbing():
        here = forward_columns(fun, u, f0, range(len(u)), hi / scale, FD_STEP, d.sim)
    e0 = d.sim.evaluations
    with spreading(2), d.sim.perturbing():
        spread = forward_columns(fun, u, f0, range(len(u)), hi / scale, FD_STEP, d.sim)
    assert d.sim.evaluations - e0 == len(u)
    assert np.array_equal(here, spread)
    assert np.count_nonzero(np.abs(here).sum(axis=0)) >= len(u) - 1  # columns that see their coordinate


def test_a_fit_spread_over_two_processes_ends_where_it_ends_here():
    """A curve fit whose residual carries a large array (shared with the workers as a file once,
    not pickled at every hand-over): the same optimum to the last bit, spread or not; and the
    shared array cannot be changed in place while it is shared (the workers' copy would then
    differ silently); one that was read-only before stays so."""
    t = np.linspace(0.0, 1.0, SHARED_BYTES // 8 * 2).copy()  # twice the size that goes as a file (its own data)
    data = np.exp(-3.0 * t) * np.cos(20.0 * t + 0.3)
    weight = np.full(len(t), 100.0)
    weight.flags.writeable = False  # read-only before the stage: so it stays

    def residual(v):
        return (np.exp(-v["a"] * t) * np.cos(v["w"] * t + v["p"]) - data) * weight, None

    coords = [Coord("a", 0.0, 10.0, 1.0), Coord("w", 10.0, 30.0, 1.0), Coord("p", -1.0, 1.0, 0.1)]
    starts = [{"a": a, "w": w, "p": 0.0} for a in (1.0, 5.0) for w in (18.0, 22.0)]

    def problem():
        return Problem(coords, residual, lambda v: dict(v), starts, max_nfev=30)

    here = fit(problem())
    with spreading(2):
        spread = fit(problem())
        with pytest.raises(ValueError):
            t[0] = 1.0  # shared with the workers: read-only
    t[0] = 0.0  # writable again once the stage is over
    assert not weight.flags.writeable
    assert spread.values == here.values
    assert spread.values["w"] == pytest.approx(20.0, abs=1e-3)


def test_without_a_pool_nothing_is_spread():
    """Outside :func:`spreading` (a worker fitting side by side with others) the points are
    evaluated here, in order."""
    seen = []
    assert evaluate(lambda u: seen.append(float(u[0])) or u * 2, [np.array([1.0]), np.array([2.0])]) == [2.0, 4.0]
    assert seen == [1.0, 2.0]


def test_read_only_arrays_are_simulated_by_the_kernels_compiled_for_writable_ones():
    """A worker's arrays (joblib's memory maps, a spread stage's shared files) are read-only, and
    numba compiles a kernel once more for each read-only argument (48 s for the profile kernel on
    a cold cache): the kernels see writable copies, and the residual is the same to the last bit."""
    from numba import types

    from rubsweep import integrate as K
    from rubsweep.diagnose import features as F

    rig = CFG.rig
    cols, meta = recording(rig.model(0.12), rig, *stepped_plan(rig), seed=5)
    run = RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta=meta, path="<rec>", speed=cols["speed"],
                  keyphasor=cols["keyphasor"])
    d = Diagnosis(run, CFG)
    m = rig.model(0.12)
    here, _ = d.residual(rig, m)
    for a in (d.sim.theta_prof, d.sim.theta, d.features.cos, d.features.sin, d.features.seg, d.features.speed,
              d.run.x, d.run.y):
        a.flags.writeable = False
    again, _ = d.residual(rig, m)
    assert np.array_equal(here, again)
    for kernel in (K.run_profile_into, F._segment_features, F._angle_means, F._averaged_rows):
        assert kernel.signatures
        for sig in kernel.signatures:
            assert not [t for t in sig if isinstance(t, types.Array) and not t.mutable], (kernel.__name__, sig)

"""The generic fitter: least squares from the best starts, as many as the problem asks for."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rubsweep.diagnose.fit import Problem, fit
from rubsweep.effects import Coord


def _two_basins(x: float) -> np.ndarray:
    """A shallow wide basin at 0 (cost 1) and a deep narrow one at 5 (cost 0), as a friction level
    that trades against the damping: the deep one's starts look worse than the shallow one's."""
    return np.array([math.sqrt(1.0 + x * x)]) if x < 2.5 else np.array([4.0 * (x - 5.0)])


@pytest.mark.parametrize("n_polish,deep", [(2, False), (3, True)])
def test_more_polished_starts_reach_a_basin_the_best_start_cost_hides(n_polish, deep):
    """Starts at 0.2, -0.3 (cost 1.04, 1.09) and 5.4 (cost 2.56): the two best by start cost both
    end in the shallow basin; a third least-squares run reaches the deep one."""
    prob = Problem([Coord("x", -10.0, 10.0, 1.0)], lambda v: (_two_basins(v["x"]), None), lambda v: {"x": v["x"]},
                   [{"x": 0.2}, {"x": -0.3}, {"x": 5.4}], max_nfev=50, n_polish=n_polish)
    sol = fit(prob)
    assert (sol.chi2 < 1e-6 and abs(sol.values["x"] - 5.0) < 1e-3) if deep else (sol.chi2 == pytest.approx(1.0, abs=1e-4))


@pytest.mark.parametrize("pinned,deep", [((), False), ((2,), True)])
def test_a_pinned_start_is_polished_whatever_its_start_cost(pinned, deep):
    """The same three starts with the fitter's two runs: the two cheapest end in the shallow basin;
    a pinned start (an effect's estimate read off the recording) is polished as
    well, and reaches the deep one."""
    prob = Problem([Coord("x", -10.0, 10.0, 1.0)], lambda v: (_two_basins(v["x"]), None), lambda v: {"x": v["x"]},
                   [{"x": 0.2}, {"x": -0.3}, {"x": 5.4}], max_nfev=50, n_polish=2, pinned=pinned)
    sol = fit(prob)
    assert (sol.chi2 < 1e-6 and abs(sol.values["x"] - 5.0) < 1e-3) if deep else (sol.chi2 == pytest.approx(1.0, abs=1e-4))

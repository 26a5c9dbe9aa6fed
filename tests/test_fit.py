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


def _banana(v) -> tuple[np.ndarray, None]:
    """Rosenbrock's valley as residuals (in units of a few sigma): its minimum, cost 0, at x = y = 1,
    reached from (-1.2, 1) along a curved valley in many small steps (25 evaluations)."""
    return 3.0 * np.array([10.0 * (v["y"] - v["x"] ** 2), 1.0 - v["x"]]), None


def test_a_run_its_evaluation_cap_stops_on_its_way_down_is_run_again_until_it_converges():
    """Capped at 10 evaluations, one least-squares run stops in the valley far from its end; run
    again from where it stopped while it is still descending, it reaches the minimum. A run that
    converges within its cap is not run again (the linear problem: one run, a handful of calls)."""
    coords = [Coord("x", -5.0, 5.0, 1.0), Coord("y", -5.0, 5.0, 1.0)]
    one = least_squares_once(coords, max_nfev=10)
    assert one > 1.0  # one capped run does not get there
    prob = Problem(coords, _banana, lambda v: dict(v), [{"x": -1.2, "y": 1.0}], max_nfev=10, n_polish=1)
    sol = fit(prob)
    assert sol.chi2 < 1e-6 and abs(sol.values["x"] - 1.0) < 1e-3 and abs(sol.values["y"] - 1.0) < 1e-3
    calls = []

    def line(v):
        calls.append(1)
        return np.array([v["x"] - 0.3, 2.0 * (v["y"] + 0.1)]), None

    sol = fit(Problem(coords, line, lambda v: dict(v), [{"x": 0.0, "y": 0.0}], max_nfev=10, n_polish=1))
    assert sol.chi2 < 1e-12 and len(calls) <= 1 + 10 * 3 + 3  # start, one run (with its Jacobians), the final


def least_squares_once(coords, max_nfev: int) -> float:
    """The cost one capped least-squares run reaches on the valley (scipy's, as the fitter calls it)."""
    from scipy.optimize import least_squares

    res = least_squares(lambda u: _banana({"x": u[0], "y": u[1]})[0], np.array([-1.2, 1.0]),
                        bounds=([-5.0, -5.0], [5.0, 5.0]), max_nfev=max_nfev)
    return 2.0 * res.cost


def _two_regimes(v):
    """A cost with a basin (minimum 0 at x = 1) and, past x = 4, a far regime: chi^2 22,500 at
    least, along Rosenbrock's valley about x = 7 (a start there, at 44,000, crawls along it and
    never sees the basin: it cannot fall even 2-fold)."""
    x, y = v["x"], v["y"]
    if x < 4.0:
        return np.array([x - 1.0, 0.5 * (x - 1.0) * y, 0.0]), None
    return np.array([150.0, *(10.0 * _banana({"x": x - 6.0, "y": y})[0])]), None


def _falls(v):
    """A shallow basin at x = -2 (chi^2 6.25) and, past x = 4, Rosenbrock's valley again, its
    minimum (0) the global one: from chi^2 2e6 least squares falls 8-fold in its first six
    evaluations (still 40,000 times the basin's), then crawls along the valley to the end."""
    x, y = v["x"], v["y"]
    if x < 4.0:
        return np.array([x + 2.0, 2.5, 0.0]), None
    return np.array([0.0, *(100.0 * _banana({"x": x - 6.0, "y": y})[0])]), None


def test_a_run_stuck_far_above_its_fits_best_is_abandoned_and_one_that_falls_fast_is_not():
    """A run from the far regime's plateau, after the basin's run reached ~0, is abandoned within
    STUCK_EVALS evaluations (alone it crawls for many more); the fit's result is the basin's. A run
    that starts as far above but falls (into a valley whose minimum is the global one) is run to
    its end and wins."""
    from rubsweep.diagnose import fit as F

    coords = [Coord("x", -5.0, 40.0, 1.0), Coord("y", -5.0, 5.0, 1.0)]
    calls = []

    def counted(v):
        calls.append(v["x"])
        return _two_regimes(v)

    far = {"x": 4.8, "y": 1.0}
    alone = fit(Problem(coords, counted, lambda v: dict(v), [far], max_nfev=40, n_polish=1))
    # its start, and each evaluation least squares asks for with the Jacobian's columns there
    abandoned_by = 1 + F.STUCK_EVALS * (1 + len(coords))
    assert alone.chi2 > 2e4 and len(calls) > abandoned_by  # alone it crawls along the far valley
    calls.clear()
    prob = Problem(coords, counted, lambda v: dict(v), [far, {"x": 0.5, "y": 0.2}], max_nfev=40, n_polish=2)
    sol = fit(prob)
    assert sol.chi2 < 1e-8 and prob.abandoned == 1
    on_plateau = [x for x in calls if x >= 4.0]
    assert len(on_plateau) <= abandoned_by

    prob = Problem(coords, _falls, lambda v: dict(v), [{"x": -2.1, "y": 0.0}, far], max_nfev=40, n_polish=2)
    sol = fit(prob)
    assert prob.abandoned == 0 and sol.chi2 < 1e-6 and abs(sol.values["x"] - 7.0) < 1e-3


def test_a_fit_whose_runs_are_stuck_far_above_a_model_it_must_beat_ends_at_its_lowest_point():
    """``beat``: the cost of a model fitted before (chi^2 1). Every run of a fit started only in
    the far regime (chi^2 >= 22,500) is abandoned within STUCK_EVALS evaluations, and the fit
    ends at the lowest point they reached, with its covariance; without ``beat`` the same fit crawls on.
    A fit that falls fast from as far above (Rosenbrock's valley, 8-fold in six evaluations) is
    not abandoned, and reaches its minimum."""
    from rubsweep.diagnose import fit as F

    coords = [Coord("x", -5.0, 40.0, 1.0), Coord("y", -5.0, 5.0, 1.0)]
    calls = []

    def counted(v):
        calls.append(v["x"])
        return _two_regimes(v)

    starts = [{"x": 4.8, "y": 1.0}, {"x": 4.75, "y": 1.1}]
    start_cost = min(float(np.sum(_two_regimes(s)[0] ** 2)) for s in starts)
    prob = Problem(coords, counted, lambda v: dict(v), starts, max_nfev=40, n_polish=2, beat=1.0)
    sol = fit(prob)
    assert prob.abandoned == 2
    assert 22_500 <= sol.chi2 <= start_cost and all(math.isfinite(s) for s in sol.sigma.values())
    # the starts, each run's evaluations with their Jacobians, and the Jacobian at the lowest point
    assert len(calls) <= len(starts) + 2 * F.STUCK_EVALS * (1 + len(coords)) + (1 + len(coords)) + 1
    n_abandoned = len(calls)
    calls.clear()
    fit(Problem(coords, counted, lambda v: dict(v), starts, max_nfev=40, n_polish=2))
    assert len(calls) > n_abandoned  # without a model to beat, each run crawls on

    prob = Problem(coords, _falls, lambda v: dict(v), [{"x": 4.8, "y": 1.0}], max_nfev=40, n_polish=1, beat=1.0)
    sol = fit(prob)
    assert prob.abandoned == 0 and sol.chi2 < 1e-6 and abs(sol.values["x"] - 7.0) < 1e-3


def test_a_run_far_above_must_fall_a_share_of_its_distance_in_decades_to_go_on():
    """After STUCK_EVALS evaluations, a run a billion times above the bar that has fallen 2.1-fold
    (blind seed 29 case 8: 4.7e12 -> 2.2e12 against a best of 6.4e4; it crawled on for 29 s and
    ended above that best) is stuck; Rosenbrock's valley, 8-fold from 2e6 above, is not, nor is a
    runout that fell 1e4-fold from 1e12; a run 1000 times above that falls 2-fold is not stuck."""
    from rubsweep.diagnose.fit import STUCK_EVALS, ForwardDifferences

    def stuck(costs, best):
        fd = ForwardDifferences(None, np.ones(1), best=best)
        fd.costs = list(costs)
        return fd.stuck()

    flat = [4.7e12, 4.6e12, 4.2e12, 2.9e12, 2.2e12, 2.2e12]
    assert len(flat) == STUCK_EVALS
    assert stuck(flat, 6.354e4)
    assert not stuck(flat[:-1], 6.354e4)  # (before its sixth evaluation, nothing is decided)
    assert not stuck([2e6, 1.6e6, 1e6, 6e5, 4e5, 2.5e5], 1.0)
    assert not stuck([1.4e12, 3e10, 1.4e8, 1.3e8, 1.3e8, 1.3e8], 30.0)
    assert not stuck([4e6, 3.5e6, 3e6, 2.5e6, 2.2e6, 1.9e6], 1000.0)


def _rippled(v) -> tuple[np.ndarray, None]:
    """A valley (floor 1 at x = 1, y = 0.5) seen through two features that turn fast with the
    coordinates, as a model's backward whirl lines do in partial rub: their norm is constant, so
    they add nothing to the cost's shape, but their derivative on a scale of 3e-4 is thousands."""
    ph = 2.0 * math.pi * (v["x"] + 0.7 * v["y"]) / 3e-4
    return np.array([3.0 * (v["x"] - 1.0), 3.0 * (v["y"] - 0.5), math.cos(ph), math.sin(ph)]), None


def test_a_wide_problem_is_polished_across_a_ripple_that_stops_least_squares_short_of_the_floor():
    """With Jacobians of FD_STEP least squares sees the ripple and stops on its step size far
    above the floor; a problem marked wide is polished again across FD_WIDE and reaches it."""
    coords = [Coord("x", -5.0, 5.0, 1.0), Coord("y", -5.0, 5.0, 1.0)]
    start = [{"x": 0.0, "y": 0.0}]
    short = fit(Problem(coords, _rippled, lambda v: dict(v), start, n_polish=1))
    assert short.chi2 > 5.0  # the floor is 1: the fine Jacobian stops well above it
    sol = fit(Problem(coords, _rippled, lambda v: dict(v), start, n_polish=1, wide=True))
    assert sol.chi2 < 1.0 + 1e-3
    assert abs(sol.values["x"] - 1.0) < 1e-3 and abs(sol.values["y"] - 0.5) < 1e-3


def _rippled_by_a_jump(v) -> tuple[np.ndarray, None]:
    """The rippled valley (floor 1 at x = 1, y = 0.5, steeper in x) with a jump just past its floor,
    x > 1.01, as the onset of backward whirl stands a step of 1e-3 of mu from a Stribeck law's
    truth (blind seed 32 case 6)."""
    z, _ = _rippled(v)
    return np.concatenate([[30.0 * (v["x"] - 1.0)], z[1:], [1e3 if v["x"] > 1.01 else 0.0]]), None


def test_a_difference_across_a_jump_is_taken_from_the_other_side():
    """A column whose step lands past the jump is the jump's, not the slope's: given the lower bounds it
    is taken backward, and is the valley's slope (30 per unit of x) to the step's error; not
    where the backward step would pass the lower bound."""
    from rubsweep.diagnose.fit import forward_columns

    def fun(u):
        return _rippled_by_a_jump({"x": u[0], "y": u[1]})[0][[0, 4]]

    u = np.array([0.95, 0.5])
    hi = np.array([5.0, 5.0])
    plain = forward_columns(fun, u, fun(u), [0], hi, h=0.1)
    kept = forward_columns(fun, u, fun(u), [0], hi, h=0.1, lo=-hi)
    assert plain[1, 0] > 1e3  # across the jump
    assert kept[0, 0] == pytest.approx(30.0) and kept[1, 0] == 0.0
    assert np.array_equal(forward_columns(fun, u, fun(u), [0], hi, h=0.01, lo=-hi),
                          forward_columns(fun, u, fun(u), [0], hi, h=0.01))  # no jump, no change
    assert forward_columns(fun, u, fun(u), [0], hi, h=0.1, lo=np.array([0.9, -5.0]))[1, 0] > 1e3


def test_the_polish_across_the_ripple_reaches_a_floor_beside_a_jump():
    """A friction law's truth beside the onset of backward whirl: the wide polish's differences
    reach across the jump, and must be kept off it to reach the floor."""
    coords = [Coord("x", -5.0, 5.0, 1.0), Coord("y", -5.0, 5.0, 1.0)]
    start = [{"x": 0.0, "y": 0.0}]
    sol = fit(Problem(coords, _rippled_by_a_jump, lambda v: dict(v), start, n_polish=1, wide=True))
    assert sol.chi2 < 1.0 + 1e-3  # (with the differences across the jump: 1.016, x 0.996)
    assert abs(sol.values["x"] - 1.0) < 1e-3 and abs(sol.values["y"] - 0.5) < 1e-3


def test_a_problem_without_a_polish_ends_at_its_cheapest_start_with_its_jacobian():
    """n_polish 0 (a fit ended far above the model it must beat): no least squares, the cheapest
    start as it is, with the Jacobian its covariance and a screen need."""
    coords = [Coord("x", -5.0, 5.0, 1.0), Coord("y", -5.0, 5.0, 1.0)]
    sol = fit(Problem(coords, _banana, lambda v: dict(v), [{"x": -1.2, "y": 1.0}, {"x": 0.5, "y": 0.2}], n_polish=0))
    assert sol.values == {"x": 0.5, "y": 0.2} and sol.jac.shape == (2, 2)
    assert sol.jac[1, 0] == pytest.approx(-3.0, rel=1e-6) and sol.jac[0, 1] == pytest.approx(30.0, rel=1e-6)


def test_starts_that_differ_only_in_what_the_fit_holds_are_polished_once():
    """A stage holds the coordinates its plateaus cannot see (here b: the residual does not depend
    on it), so two starts that differ only in b are one start to it: polished once. Where they
    differ in a, both are polished."""
    calls = []

    def resid(v):
        calls.append(1)
        return np.array([v["a"] - 1.0, 0.5 * (v["a"] - 1.0) ** 2]), None

    coords = [Coord("a", -5.0, 5.0, 1.0), Coord("b", -5.0, 5.0, 1.0)]

    def evaluations(starts):
        calls.clear()
        sol = fit(Problem(coords, resid, lambda v: dict(v), starts, n_polish=2, hold=frozenset({"b"})))
        assert sol.chi2 < 1e-8
        return len(calls)

    one = evaluations([{"a": 3.0, "b": 0.0}])
    assert evaluations([{"a": 3.0, "b": 0.0}, {"a": 3.0, "b": 2.0}]) == one + 1  # the second start's cost only
    assert evaluations([{"a": 3.0, "b": 0.0}, {"a": 2.0, "b": 2.0}]) > one + 2  # a second polish

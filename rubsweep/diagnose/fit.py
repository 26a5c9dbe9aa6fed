"""A generic least-squares fitter over named coordinates; it knows no effect by name.

A :class:`Problem` is a list of :class:`~rubsweep.effects.Coord` (bounds and natural sizes), a
residual function of the named coordinate values, a map from them to the values it reports
(parameters with their sigmas), and the starts of a coarse global search. :func:`fit` evaluates
every start (a regime change makes the cost jump, and least squares cannot cross a jump), runs
least squares from the best ones, and gives the covariance of the reported values.
"""

from __future__ import annotations

from contextlib import nullcontext
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..effects import Coord
from .spread import evaluate

N_POLISH = 2  # least-squares runs per problem, from its best starts
FD_STEP = 1e-3  # finite-difference step of the fits, in each coordinate's natural size
# a model in partial rub ripples: its backward whirl lines turn with mu and the damping on a scale of
# 1e-4 of mu (a period-1 orbit in contact two thirds of each revolution, blind seed 30 case 1), so
# that a Jacobian of FD_STEP sees the ripple, not the valley, and least squares stops on its step
# size far above the valley's floor (chi^2 36.4 where the cost falls without a barrier to 13.9). A
# problem marked ``wide`` is polished once more from its best end with Jacobians across each of
# FD_WIDE in turn, widest first (a filter of the ripple that narrows: Kelley's implicit filtering),
# and then as before from the lowest end, where one went lower. A friction law fitted at two
# sliding speeds ripples in both, and its truth sits a step of 1e-3 of mu from the onset of backward
# whirl (blind seed 32 case 6, a Stribeck law: chi^2 31.5 from its fit, 20.3 from the truth): the
# widest differences reach across that onset, and a column whose step lands past a jump (CLIFF) is
# taken to the other side. From its fit: 31.5 with FD_WIDE = 3e-2 alone, 24.6 with the jump
# avoided, 20.9 narrowing from 1e-1
FD_WIDE = (1e-1, 3e-2)
# a difference step whose chi^2 exceeds the point's by more than CLIFF times it (and one unit) has
# crossed a jump (a regime change): the column is taken from the other side where that is lower
CLIFF = 1.0
PROFILE = (0.25, 0.4, 0.6, 0.8, 1.25, 1.6, 2.5, 4.0)  # multiples of a profiled coordinate's best value
PROFILE_CHI2 = 4.0  # a profile point this close to the best cost is within 2 sigma
PROFILE_NFEV = 10
# least squares stops when the cost changes by less than FTOL of itself (a chi^2 of order 100 then
# moves by under 0.01: nothing, against the noise), or the step by less than XTOL of a coordinate's natural size
FTOL = 1e-4
XTOL = 1e-5
# least squares in the natural sizes of the coordinates (scipy's "trf" default, x_scale = 1). More's
# scaling by the Jacobian's columns (x_scale = "jac") was tried at stop 34 and taken out: it took a
# 4.5 um runout's own fit from reduced chi^2 5.97 to 1.09 (blind seed 21 case 8, 120 -> 48 s, the
# same verdict), but left a 2.1 N side load on a 0.7 kg rig at 3.3, where the natural sizes reach
# 0.60, and the verdict went from side_load to unexplained (held-out wide seed 109 case 2)
X_SCALE = 1.0
# a least-squares run stopped by its evaluation cap (scipy's status 0), not by its tolerances, has
# not converged: where it was still descending (its best cost fell over the last quarter of its
# evaluations by more than CONTINUE_GAIN of itself, and by more than one unit of chi^2) it is run
# again from where it stopped, up to CONTINUE times (a stator mount's own fit, capped at 15
# evaluations, had stopped at chi^2 557 on its way to 33.5, which only a pair's refit then found:
# blind seed 23 case 10, 236 s)
CONTINUE = 3
CONTINUE_GAIN = 0.01
# a run from a start in a far regime is stuck there: after STUCK_EVALS evaluations its best cost is
# still more than STUCK_ABOVE times the best an earlier run of the same fit reached, and has not
# fallen STUCK_FALL-fold from its start. It is abandoned; the polishes run cheapest start first, so
# that best is known early. Measured on traced diagnoses (blind seeds 21-23 and the side-load CLI
# case): such runs (starts at chi^2 1e12, where the others reach 54 or 2.5e4) took 1-10 s of
# 27-164 s and none would have won. The runs that won from far above had fallen faster: a stator
# mount's own fit 11-fold by its second evaluation (3.6e8 -> 34.7 in the end, blind seed 23 case
# 10), a runout's from 1.4e12 by 1e4-fold by its third; Rosenbrock's valley from 2e6 falls 8-fold
# in six (tests/test_fit.py). A looser bar (10-fold) saved up to twice as much on these cases and
# was not taken: a crawl along a valley can fall that slowly and still win
# The same bar holds against a cost from outside the fit that the fit must come near to matter
# (``Problem.beat``): a candidate the screen left out, fitted because no model reaches the noise,
# against the best model fitted so far; a single refitted from a pair's point, against the pair.
# Where every run of such a fit is abandoned, the fit ends at the lowest point its runs reached.
# The fall asked for grows with the distance: at least STUCK_SHARE of the way to the bar in
# decades, so that a run a billion times above the bar does not pass by falling 2.1-fold (blind seed
# 29 case 8: from 4.7e12 to 2.2e12 in six evaluations, where the fit's best was 6.4e4; it crawled
# on for 29 s of the diagnosis' 157 and ended above that best). The runs that won from far above
# had fallen a seventh of the way or more (Rosenbrock's valley, 8-fold from 2e6, 0.14; a stator
# mount 11-fold from 1e7 times its end by its second evaluation). Thirteen runs of seven traced
# diagnoses stood over 1000 times above the bar after six evaluations, and none won: seven had
# fallen 0.00-0.06 of the way (the 2-fold rule let two of them through, 31 s), six 0.13-0.54
STUCK_EVALS = 6
STUCK_ABOVE = 1000.0
STUCK_FALL = 2.0
STUCK_SHARE = 0.075


class Abandoned(Exception):
    """A least-squares run stuck far above its fit's best (STUCK_EVALS)."""


@dataclass
class Problem:
    """What to fit: coordinates, the normalised residuals of named coordinate values (and what
    the model simulated, kept for the report), the reported values of coordinate values, the
    starts (one dict of coordinate values each), a cap on evaluations and an optional
    coordinate to profile (its cost is not one quadratic valley)."""

    coords: list[Coord]
    residual: Callable[[dict[str, float]], tuple[np.ndarray, object]]
    report: Callable[[dict[str, float]], dict[str, float]]
    starts: list[dict[str, float]]
    max_nfev: int = 40
    profile: str | None = None
    carried: bool = False  # the first start is carried over from an earlier stage: always polish it
    # starts (indices) polished besides the best ones: an effect's estimate read off the recording
    # at the config's calibration
    pinned: tuple[int, ...] = ()
    hold: frozenset = frozenset()  # coordinates held at each start's own values (the data of this fit cannot see them)
    n_polish: int = N_POLISH  # least-squares runs, from the best starts
    # a context for the evaluations of a finite-difference Jacobian's columns (the residual's
    # simulator may start them from the point they perturb: diagnose.forward.Simulator.perturbing)
    perturbing: Callable | None = None
    # and for the evaluations of the other starts, near the first (Simulator.near)
    near: Callable | None = None
    # what counts the simulations (``evaluations``, ``kernel_steps``): those :mod:`.spread` runs on
    # another process are added to it
    counter: object = None
    abandoned: int = 0  # least-squares runs abandoned as stuck (STUCK_EVALS)
    # a cost from outside the fit that a run must come near to matter (STUCK_EVALS; None: none)
    beat: float | None = None
    wide: bool = False  # the best end polished again with Jacobians across FD_WIDE (the ripple of partial rub)

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.coords]

    @property
    def free(self) -> int:
        """Coordinates without a prior: the parameters a BIC counts."""
        return sum(c.prior is None for c in self.coords)

    def prior_residual(self, v: np.ndarray) -> np.ndarray:
        """(v - centre) / prior of every coordinate with a prior."""
        return np.array([(x - c.centre) / c.prior for x, c in zip(v, self.coords) if c.prior is not None])

    def values(self, v: np.ndarray) -> dict[str, float]:
        return {n: float(x) for n, x in zip(self.names, v)}


@dataclass
class Solution:
    """The best point of a problem: coordinate values, chi^2, the residuals and simulation
    there, the reported values with their 1-sigma, and the coordinate covariance."""

    values: dict[str, float]
    chi2: float  # of the data residuals
    prior_chi2: float  # of the prior residuals: the MAP cost is chi2 + prior_chi2
    z: np.ndarray = field(repr=False)
    sim: object = field(repr=False)
    reported: dict[str, float]
    sigma: dict[str, float]
    coord_sigma: dict[str, float]
    start_costs: list[float] = field(default_factory=list)  # the MAP cost at every start, in order
    # d(residuals, prior rows) / d(coordinate / its scale) at the best point, columns in the
    # problem's coordinate order (``names``): what a screen linearises about (diagnose.screen)
    jac: np.ndarray | None = field(repr=False, default=None)
    names: list[str] = field(default_factory=list)

    @property
    def cost(self) -> float:
        return self.chi2 + self.prior_chi2


class ForwardDifferences:
    """Residuals and their Jacobian for least squares: forward differences of FD_STEP in the
    scaled coordinates (backward at an upper bound). scipy's own ``diff_step`` is relative to the
    value, so a parameter that starts at 0 (no offset, no damping) would never move. The residual
    at the point itself is kept from the call least squares has just made."""

    def __init__(self, fun, hi: np.ndarray, h: float = FD_STEP, perturbing=None, counter=None,
                 best: float | None = None, lo: np.ndarray | None = None):
        self.fun, self.hi, self.h, self.lo = fun, hi, h, lo
        self.perturbing = perturbing or nullcontext
        self.counter = counter
        self.best = best  # the cost a run must come near (None: none, this is the fit's first run)
        self._last = (None, None)
        self.costs: list[float] = []  # the cost at each point least squares asked for, in order
        self.lowest = (np.inf, None)  # the lowest cost seen, and its point (a run abandoned leaves it)

    def residual(self, u: np.ndarray) -> np.ndarray:
        if self._last[0] != u.tobytes():
            self._last = (u.tobytes(), self.fun(u))
            self.costs.append(float(np.sum(self._last[1] ** 2)))
            if self.costs[-1] < self.lowest[0]:
                self.lowest = (self.costs[-1], u.copy())
            if self.stuck():
                raise Abandoned
        return self._last[1]

    def stuck(self) -> bool:
        """Whether this run crawls far above the fit's best (STUCK_EVALS)."""
        if self.best is None or len(self.costs) < STUCK_EVALS:
            return False
        low, bar = min(self.costs), max(self.best, 1.0)
        fall = max(STUCK_FALL, (self.costs[0] / bar) ** STUCK_SHARE)
        return low > STUCK_ABOVE * bar and low > self.costs[0] / fall

    def descending(self) -> bool:
        """Whether the best cost fell over the last quarter of the evaluations by more than
        CONTINUE_GAIN of itself and one unit of chi^2 (a run its cap stopped on its way down)."""
        if len(self.costs) < 4:
            return False
        best = np.minimum.accumulate(self.costs)
        before, now = float(best[(3 * len(best)) // 4 - 1]), float(best[-1])
        return before - now > max(CONTINUE_GAIN * now, 1.0)

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        f0 = self.residual(u)  # (the last evaluation: least squares asks at the point it has just evaluated)
        with self.perturbing():
            return forward_columns(self.fun, u, f0, range(len(u)), self.hi, self.h, self.counter, self.lo)


def forward_columns(fun, u: np.ndarray, f0: np.ndarray, idx, hi: np.ndarray, h: float = FD_STEP,
                    counter=None, lo: np.ndarray | None = None) -> np.ndarray:
    """The Jacobian columns of ``fun`` at ``u`` (where it is ``f0``) in the coordinates ``idx``:
    forward differences of ``h``, backward where that would pass the upper bound ``hi``. Given the
    lower bounds ``lo``, the columns are kept off jumps: one whose step lands past a jump (CLIFF) is
    taken backward where that stays within ``lo`` and is lower. The columns are independent
    simulations: spread over the processes where :mod:`.spread` says so."""
    steps, points = [], []
    for i in idx:
        step = h if u[i] + h <= hi[i] else -h
        w = u.copy()
        w[i] += step
        steps.append(step)
        points.append(w)
    zs = evaluate(fun, points, counter)
    if lo is not None:
        idx, bar = list(idx), (1.0 + CLIFF) * float(np.sum(f0**2)) + 1.0
        cost = [float(np.sum(z**2)) for z in zs]
        jumped = [k for k in range(len(zs)) if cost[k] > bar and lo[idx[k]] <= u[idx[k]] - steps[k] <= hi[idx[k]]]
        back = [points[k].copy() for k in jumped]
        for k, w in zip(jumped, back):
            w[idx[k]] -= 2.0 * steps[k]
        for k, z in zip(jumped, evaluate(fun, back, counter)):
            if float(np.sum(z**2)) < cost[k]:
                zs[k], steps[k] = z, -steps[k]
    return np.column_stack([(z - f0) / step for z, step in zip(zs, steps)])


def near_first(fun, points: list[np.ndarray], near=None, counter=None) -> list[np.ndarray]:
    """``fun`` at every point, in order: the first alone, then the others (side by side where
    :mod:`.spread` says so) in the context ``near`` (the simulator's :meth:`~.forward.Simulator.near`:
    each started from the first's periodic orbits, where a model of its own costs a Jacobian of
    the once-per-revolution map at every cut)."""
    if near is None or len(points) < 2:
        return evaluate(fun, points, counter)
    first = fun(points[0])
    with near():
        return [first] + evaluate(fun, points[1:], counter)


def map_jacobian(f, v: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """d f / d v by central differences of 1e-6 of each coordinate's scale."""
    cols = []
    for i in range(len(v)):
        h = 1e-6 * scale[i]
        up, dn = v.copy(), v.copy()
        up[i] += h
        dn[i] -= h
        cols.append((f(up) - f(dn)) / (2 * h))
    return np.column_stack(cols)


def parameter_covariance(jac: np.ndarray, chi2: float, n: int, k: int | None = None) -> np.ndarray:
    """Covariance of the fitted values from the Jacobian of the normalised residuals (and the
    priors' rows) at the optimum, (J^T J)^-1, inflated by the reduced chi^2 of the n data residuals
    where the model does not reach the noise (k fitted coordinates). A value the test cannot
    determine (a flat direction) gets a sigma as large as the value or larger, or its prior's."""
    k = jac.shape[1] if k is None else k
    w, V = np.linalg.eigh(jac.T @ jac)
    w = np.maximum(w, 1e-12 * max(float(w.max()), 1e-300))  # a flat direction: a huge, not a zero, variance
    return (V / w) @ V.T * max(1.0, chi2 / max(n - k, 1))


def scaled(problem: Problem):
    """The problem as least squares sees it: the residuals and prior rows of u = v / scale, and
    the bounds and scales (each coordinate in its natural size)."""
    coords = problem.coords
    lo = np.array([c.lo for c in coords], float)
    hi = np.array([c.hi for c in coords], float)
    scale = np.array([c.scale for c in coords], float)
    has_prior = any(c.prior is not None for c in coords)

    def fun(u):
        z = problem.residual(problem.values(u * scale))[0]
        return np.concatenate([z, problem.prior_residual(u * scale)]) if has_prior else z

    return fun, lo, hi, scale


def _until_converged(fd: ForwardDifferences, u0: np.ndarray, lo: np.ndarray, hi: np.ndarray, max_nfev: int):
    """Least squares from ``u0`` (in the scaled coordinates) with ``fd``'s residuals and Jacobian,
    run again from where it stopped while its evaluation cap stops it on its way down (CONTINUE)."""
    from scipy.optimize import least_squares

    res = None
    for _ in range(1 + CONTINUE):
        fd.costs = []
        res = least_squares(fd.residual, u0 if res is None else res.x, jac=fd.jacobian, bounds=(lo, hi),
                            max_nfev=max_nfev, ftol=FTOL, xtol=XTOL, x_scale=X_SCALE)
        if res.status != 0 or not fd.descending():
            break
    return res


def _moving(fun, u0: np.ndarray, move: np.ndarray):
    """``fun`` of the moving coordinates ``w``, the held ones at ``u0``'s values."""
    def fun_m(w):
        u = u0.copy()
        u[move] = w
        return fun(u)

    return fun_m


def _across_the_ripple(problem: Problem, fun, lo, hi, scale, move, best):
    """``best`` polished again with Jacobians across each of FD_WIDE in turn (each run from the
    lowest end so far, its columns kept off jumps), then with FD_STEP's from that end (the Jacobian
    every fit's covariance takes), where a wide run went lower; else ``best``."""
    fun_m, bounds = _moving(fun, best.x, move), (lo[move] / scale[move], hi[move] / scale[move])

    def run(u, h, off_jumps):
        fd = ForwardDifferences(fun_m, bounds[1], h=h, perturbing=problem.perturbing, counter=problem.counter,
                                lo=bounds[0] if off_jumps else None)
        return _until_converged(fd, u, *bounds, problem.max_nfev)

    low = None
    for h in FD_WIDE:
        r = run(best.x[move] if low is None else low.x, h, True)
        if r.cost < (best.cost if low is None else low.cost):
            low = r
    if low is None or low.cost >= best.cost * (1.0 - FTOL):
        return best
    end = run(low.x, FD_STEP, False)
    return _unheld(end.cost, end.x, end.jac, best.x, move)


def _unheld(cost: float, w: np.ndarray, jac_m: np.ndarray, u0: np.ndarray, move: np.ndarray):
    """A run's end (least squares' cost, 1/2 the sum of squares; its point and Jacobian in the
    moving coordinates) in every coordinate: the held ones at the start's values."""
    from types import SimpleNamespace

    x = u0.copy()
    x[move] = w
    jac = np.zeros((jac_m.shape[0], len(u0)))
    jac[:, move] = jac_m
    return SimpleNamespace(cost=cost, x=x, jac=jac)


def fit(problem: Problem) -> Solution:
    """The cost at every start, then least squares from the n_polish best and the pinned ones; the
    reported values' 1-sigma from the fit's covariance (nuisance coordinates marginalised) through
    the Jacobian of the report map (:func:`profile_sigmas` widens them where a coordinate needs a profile).

    The optimiser works on v / scale (each coordinate in its natural size: metres of a clearance,
    newtons, N/m of the shaft), so that its finite-difference steps mean the same everywhere.
    """
    coords = problem.coords
    fun, lo, hi, scale = scaled(problem)
    has_prior = any(c.prior is not None for c in coords)
    u_starts = [np.clip(np.array([start[n] for n in problem.names], float), lo, hi) / scale for start in problem.starts]
    tried = [(float(np.sum(z**2)), u0) for z, u0 in zip(near_first(fun, u_starts, problem.near, problem.counter), u_starts)]
    start_costs = [c for c, _ in tried]
    first = [0] if problem.carried and tried else []
    # a pinned start is polished whatever its cost against the others: a start at the config's
    # calibration costs more than one at a calibration bent to imitate the effect, and can be the
    # one in the effect's basin
    always = first + [i for i in problem.pinned if i not in first and i < len(tried)]
    rest = sorted((tried[i] for i in range(len(tried)) if i not in always), key=lambda cu: cu[0])
    # cheapest start first, so that a later run stuck far above what it reached is known (STUCK_EVALS)
    polish = sorted([tried[i] for i in always] + rest[:max(problem.n_polish - len(first), 0)], key=lambda cu: cu[0])
    best = None
    lowest = (np.inf, None, None, None)  # the lowest point of the runs abandoned: cost, point, residuals, start
    move = np.array([c.name not in problem.hold for c in coords])
    seen = set()
    for c0, u0 in polish:
        # a start polished already is not polished again: the polish is a function of its start
        # alone (its moving coordinates: a stage holds the coordinates its plateaus cannot see, and
        # hands every start the same values of the others, so that starts which differed only there
        # arrive as one at the same cost; a runout's fit polished the same start twice at three of
        # its stages, 8 s each time, blind seed 17 case 11, and a nominal fit its first stage's best
        # start twice, blind seed 39 case 8)
        key = (u0[move].tobytes(), c0)
        if key in seen:
            continue
        seen.add(key)
        bars = ([] if best is None else [2.0 * best.cost]) + ([] if problem.beat is None else [problem.beat])
        reached = min(bars, default=None)

        fd = ForwardDifferences(_moving(fun, u0, move), hi[move] / scale[move], perturbing=problem.perturbing,
                                counter=problem.counter, best=reached)  # the held coordinates at this start's values
        try:
            res = _until_converged(fd, u0[move], lo[move] / scale[move], hi[move] / scale[move], problem.max_nfev)
        except Abandoned:
            problem.abandoned += 1
            if fd.lowest[0] < lowest[0]:
                lowest = (*fd.lowest, fd, u0)
            continue
        if best is None or res.cost < best.cost:
            best = _unheld(res.cost, res.x, res.jac, u0, move)
    if lowest[1] is not None and (best is None or lowest[0] < 2.0 * best.cost):
        # every run abandoned (problem.beat), or one abandoned below those that ended: the lowest point reached
        _, w, fd, u0 = lowest
        fd.best = None
        best = _unheld(0.5 * lowest[0], w, fd.jacobian(w), u0, move)
    if best is None:  # nothing polished (n_polish 0): the cheapest start as it is
        c0, u0 = min(tried, key=lambda cu: cu[0])
        fd = ForwardDifferences(_moving(fun, u0, move), hi[move] / scale[move], perturbing=problem.perturbing,
                                counter=problem.counter)
        best = _unheld(0.5 * c0, u0[move], fd.jacobian(u0[move]), u0, move)
    if problem.wide:
        best = _across_the_ripple(problem, fun, lo, hi, scale, move, best)
    v = best.x * scale
    values = problem.values(v)
    z, sim = problem.residual(values)
    chi2 = float(np.sum(z**2))
    prior_chi2 = float(np.sum(problem.prior_residual(v) ** 2)) if has_prior else 0.0
    # 1-sigma of the reported values: the fit's covariance through the report map's Jacobian
    keep = [i for i, c in enumerate(coords) if not c.nuisance]
    cov = parameter_covariance(best.jac, chi2, len(z), len(coords))[np.ix_(keep, keep)] * np.outer(scale[keep], scale[keep])
    vk = v[keep]

    def flat(w):
        full = v.copy()
        full[keep] = w
        return np.array(list(problem.report(problem.values(full)).values()))

    reported = problem.report(values)
    T = map_jacobian(flat, vk, scale[keep])
    sd = np.sqrt(np.maximum(np.diag(T @ cov @ T.T), 0.0))
    coord_sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return Solution(values, chi2, prior_chi2, z, sim, reported, dict(zip(reported, map(float, sd))),
                    {coords[i].name: float(s) for i, s in zip(keep, coord_sd)}, start_costs, best.jac, problem.names)


def profile_sigmas(problem: Problem, sol: Solution) -> dict[str, float]:
    """The reported values' 1-sigma widened by a profile of ``problem.profile`` (a coordinate whose
    cost is not one quadratic valley, Stribeck's speed: curves that agree over the tested sliding
    speeds and part beyond them): it is held at PROFILE multiples of its best value while the
    others are refitted, and every point within PROFILE_CHI2 of the best widens the sigmas to
    cover it. Run for a verdict's model only: it costs some hundred evaluations."""
    from scipy.optimize import least_squares

    coords = problem.coords
    fun, lo, hi, scale = scaled(problem)
    keep = [i for i, c in enumerate(coords) if not c.nuisance]
    v = np.array([sol.values[n] for n in problem.names], float)

    def flat(w):
        full = v.copy()
        full[keep] = w
        return np.array(list(problem.report(problem.values(full)).values()))

    sd = np.array([sol.sigma[k] for k in sol.reported])
    j = problem.names.index(problem.profile)
    ref = flat(v[keep])
    free = [i for i in range(len(v)) if i != j]
    best = v / scale
    for f in PROFILE:
        vi = float(np.clip(v[j] * f, lo[j], hi[j]))

        def fun_i(w, vi=vi):
            return fun(np.insert(w, j, vi / scale[j]))

        fd = ForwardDifferences(fun_i, hi[free] / scale[free], perturbing=problem.perturbing,
                                counter=problem.counter)
        r = least_squares(fd.residual, best[free], jac=fd.jacobian,
                          bounds=(lo[free] / scale[free], hi[free] / scale[free]), max_nfev=PROFILE_NFEV, ftol=FTOL,
                          xtol=XTOL, x_scale=X_SCALE)
        if 2 * r.cost - sol.cost <= PROFILE_CHI2:
            w = np.insert(r.x, j, vi / scale[j]) * scale
            sd = np.maximum(sd, np.abs(flat(w[keep]) - ref) / 2.0)
    return dict(zip(sol.reported, map(float, sd)))

"""Pseudo-arclength continuation of a branch of solutions of G(y, lam) = 0, with its events located.

Generic over the problem (:class:`Problem`): the unknowns ``u = (y, lam)`` are scaled by the
problem so that a unit of arclength is comparable in every component; the branch is followed by
a tangent predictor and a Newton corrector on the arclength condition t . (u - u_a) = sigma, so
that a fold (a turning point in lam) is passed and the branch beyond it kept, stable or not.
Between two accepted points a test function that changes sign marks an event; it is located on
the branch by regula falsi (Illinois) in the arclength. The tangent's lam component is the fold's
test function; the problem supplies the others (stability, contact).

This is the scheme of AUTO and of the shooting toolboxes (Doedel's lecture notes on
continuation; Seydel, *Practical Bifurcation and Stability Analysis*), written for maps whose
Jacobian is only known by finite differences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

TOL = 1e-9  # |G| (scaled) at which a corrected point is accepted
MAX_ITER = 10  # corrector iterations before a step is retried shorter
FRESH_AFTER = 4  # the corrector's Jacobian is recomputed after this many Broyden updates
MAX_TURN = 0.35  # rad: a step whose tangent turns more is retried shorter (events stay resolved) ...
KINK_DS = 8.0  # ... unless it is already within this many times the least step (a contact's kink)
LOCATE_TOL = 1e-7  # arclength (scaled) to which an event is located
LOCATE_ITER = 40


class Problem(Protocol):
    """What the continuation needs of a problem: ``n`` equations in ``n + 1`` scaled unknowns."""

    n: int

    def residual(self, u: np.ndarray) -> np.ndarray:
        """G(u), scaled; NaN where it cannot be evaluated (the orbit diverged)."""

    def jacobian(self, u: np.ndarray, G: np.ndarray) -> np.ndarray:
        """dG/du, n x (n + 1), at u whose residual is G."""

    def tests(self, u: np.ndarray, J: np.ndarray) -> dict[str, float]:
        """Test functions of the problem's events at a point on the branch (sign changes mark them)."""

    bounds: tuple[float, float]  # the window of lam (unscaled); the branch ends on its edges

    def stop(self, u: np.ndarray) -> str | None:
        """Why the branch must end at u (e.g. its orbit grew past the window), or None."""

    def edge_reason(self, lam: float) -> str:
        """What the end on the window's edge at ``lam`` is called."""


@dataclass
class Point:
    """A point of a branch: the scaled unknowns, the Jacobian there, the unit tangent, the test
    functions, (for an event's point) the event's name, and what the problem's ``describe`` says
    of it (the orbit's radii, 1X, overlap), computed once, when the point is made."""

    u: np.ndarray
    J: np.ndarray
    tangent: np.ndarray
    tests: dict
    event: str = ""
    info: dict = field(default_factory=dict)


@dataclass
class Branch:
    points: list = field(default_factory=list)
    end: str = ""  # why the branch ended
    corrections: int = 0  # corrector runs (each a few residuals)


@dataclass(frozen=True)
class Steps:
    """Arclength steps (scaled units): first, least, largest; and the most points of a branch."""

    ds: float = 0.02
    ds_min: float = 1e-6
    ds_max: float = 0.05
    max_points: int = 2000


class Singular(Exception):
    pass


def tangent(J: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    """The unit null vector of J (n x (n + 1)), oriented along ``previous`` (else with lam increasing)."""
    if previous is not None:
        try:
            t = np.linalg.solve(np.vstack([J, previous]), np.r_[np.zeros(len(J)), 1.0])
        except np.linalg.LinAlgError:
            t = np.linalg.svd(J)[2][-1]
    else:
        t = np.linalg.svd(J)[2][-1]
    if not np.all(np.isfinite(t)):
        raise Singular("the tangent is not finite")
    t = t / np.linalg.norm(t)
    ref = previous if previous is not None else np.r_[np.zeros(len(J)), 1.0]
    return t if t @ ref >= 0.0 else -t


def correct(prob: Problem, u_pred: np.ndarray, t: np.ndarray, u_ref: np.ndarray, sigma: float, J0: np.ndarray):
    """Newton (Broyden-updated chord) on G(u) = 0, t . (u - u_ref) = sigma, from u_pred. Returns
    (u, G, iterations) or (None, reason, iterations)."""
    u = u_pred.copy()
    J = J0.copy()
    G = prob.residual(u)
    since = 0
    for it in range(1, MAX_ITER + 1):
        if not np.all(np.isfinite(G)):
            return None, "the orbit diverged", it
        h = float(t @ (u - u_ref) - sigma)
        if it > 1 and np.max(np.abs(G)) < TOL and abs(h) < TOL:
            return u, G, it
        A = np.vstack([J, t])
        try:
            du = np.linalg.solve(A, -np.r_[G, h])
        except np.linalg.LinAlgError:
            return None, "singular Jacobian", it
        if not np.all(np.isfinite(du)):
            return None, "singular Jacobian", it
        u_new = u + du
        G_new = prob.residual(u_new)
        if np.all(np.isfinite(G_new)) and float(du @ du) > 0.0:
            since += 1
            if since >= FRESH_AFTER:
                J, since = prob.jacobian(u_new, G_new), 0
            else:
                J = J + np.outer(G_new - G - J @ du, du) / float(du @ du)
        u, G = u_new, G_new
        if np.all(np.isfinite(G)) and np.max(np.abs(G)) < TOL and np.max(np.abs(du)) < 1e3 * TOL:
            return u, G, it
    return None, "the corrector did not converge", MAX_ITER


def first_point(prob: Problem, u0: np.ndarray, direction: float) -> Point | str:
    """The branch's first point: Newton in y at the fixed lam of ``u0``; its tangent points to
    increasing lam for ``direction`` > 0. A reason (str) where Newton does not converge."""
    u = u0.copy()
    n = prob.n
    G = prob.residual(u)
    for _ in range(3 * MAX_ITER):
        if not np.all(np.isfinite(G)):
            return "the start diverged"
        J = prob.jacobian(u, G)
        if np.max(np.abs(G)) < TOL:
            try:
                t = tangent(J, None)
            except Singular as exc:
                return f"the start's {exc}"
            if t[-1] * direction < 0 or (t[-1] == 0 and direction < 0):
                t = -t
            return _made(prob, u, J, t)
        try:
            dy = np.linalg.solve(J[:, :n], -G)
        except np.linalg.LinAlgError:
            return "singular Jacobian at the start"
        u = u.copy()
        u[:n] += dy
        G = prob.residual(u)
    return "Newton did not converge at the start"


def _made(prob: Problem, u: np.ndarray, J: np.ndarray, t: np.ndarray) -> Point:
    describe = getattr(prob, "describe", None)
    return Point(u, J, t, prob.tests(u, J), info=describe(u) if describe else {})


def _point(prob: Problem, u: np.ndarray, G: np.ndarray, previous: np.ndarray) -> Point:
    J = prob.jacobian(u, G)
    return _made(prob, u, J, tangent(J, previous))


def _fold_test(p: Point) -> float:
    return float(p.tangent[-1])


def locate(prob: Problem, a: Point, ds: float, fa: float, fb: float, test) -> Point | None:
    """The point between ``a`` and its successor (ds on) where ``test`` (a function of a Point)
    vanishes: regula falsi (Illinois) in the arclength from a along a's tangent."""
    lo, hi, f_lo, f_hi = 0.0, ds, fa, fb
    best = None
    side = 0
    for _ in range(LOCATE_ITER):
        s = hi - f_hi * (hi - lo) / (f_hi - f_lo) if f_hi != f_lo else 0.5 * (lo + hi)
        if not lo < s < hi:
            s = 0.5 * (lo + hi)
        u, G, _ = correct(prob, a.u + s * a.tangent, a.tangent, a.u, s, a.J)
        if u is None:
            s = 0.5 * (lo + hi)
            u, G, _ = correct(prob, a.u + s * a.tangent, a.tangent, a.u, s, a.J)
            if u is None:
                return best
        try:
            p = _point(prob, u, G, a.tangent)
        except Singular:
            return best
        f = test(p)
        best = p
        if f == 0.0 or hi - lo < LOCATE_TOL:
            return p
        if (f > 0) == (f_lo > 0):
            lo, f_lo = s, f
            if side == -1:
                f_hi *= 0.5
            side = -1
        else:
            hi, f_hi = s, f
            if side == 1:
                f_lo *= 0.5
            side = 1
    return best


def _sign_changes(a: Point, b: Point) -> list[str]:
    names = [k for k in a.tests if k in b.tests and np.isfinite(a.tests[k]) and np.isfinite(b.tests[k])
             and a.tests[k] * b.tests[k] < 0.0]
    if _fold_test(a) * _fold_test(b) < 0.0:
        names.append("fold")
    return names


def follow(prob: Problem, start: Point, steps: Steps = Steps(), on_point=None) -> Branch:
    """The branch from ``start`` along its tangent until ``prob.stop`` says it left the window,
    the step falls under ``steps.ds_min``, or ``steps.max_points``. Event points (located) are
    inserted in order, with ``event`` set to the test's name (``fold`` for a turning point)."""
    br = Branch([start])
    a = start
    ds = steps.ds
    while True:
        if len(br.points) >= steps.max_points:
            br.end = f"{steps.max_points} points"
            return br
        u, G, it = correct(prob, a.u + ds * a.tangent, a.tangent, a.u, ds, a.J)
        br.corrections += 1
        b = None
        reason = G if u is None else ""
        if u is not None:
            try:
                b = _point(prob, u, G, a.tangent)
            except Singular as exc:
                b, reason = None, f"singular Jacobian ({exc})"
            if b is not None and float(b.tangent @ a.tangent) < math.cos(MAX_TURN) and ds > KINK_DS * steps.ds_min:
                b, reason = None, "the tangent turned too far"
        if b is None:
            ds *= 0.5
            if ds < steps.ds_min:
                br.end = f"{reason} (step under {steps.ds_min:g})"
                return br
            continue
        events = []
        for name in _sign_changes(a, b):
            test = _fold_test if name == "fold" else (lambda p, k=name: p.tests[k])
            e = locate(prob, a, ds, test(a), test(b), test)
            if e is not None:
                e.event = name
                events.append(e)
        lo, hi = prob.bounds
        br.points += sorted((e for e in events if lo <= e.u[-1] <= hi), key=lambda p: float(a.tangent @ (p.u - a.u)))
        lam = float(b.u[-1])
        if not lo <= lam <= hi:  # the window's edge: the point on it, and the branch ends there
            edge = hi if lam > hi else lo
            e = locate(prob, a, ds, float(a.u[-1]) - edge, lam - edge, lambda p: float(p.u[-1]) - edge)
            if e is not None:
                br.points.append(e)
            br.end = prob.edge_reason(edge)
            return br
        br.points.append(b)
        if on_point is not None:
            on_point(b)
        why = prob.stop(b.u)
        if why:
            br.end = why
            return br
        a = b
        ds = min(ds * (1.3 if it <= 3 else (1.0 if it <= 5 else 0.6)), steps.ds_max)

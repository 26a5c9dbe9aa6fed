"""The continuation itself on problems with known answers: folds passed and located, events found,
a singular Jacobian and a diverging residual reported, not silently wrong."""

from __future__ import annotations

import math

import numpy as np

from rubsweep.continuation import Steps, first_point, follow


class Toy:
    """G(y, lam) given as a function, its Jacobian by central differences; one test: y - 0.5."""

    def __init__(self, g, n=1, bounds=(-2.0, 2.0)):
        self.g, self.n, self.bounds = g, n, bounds

    def residual(self, u):
        return np.atleast_1d(self.g(u))

    def jacobian(self, u, G):
        d = 1e-7
        return np.column_stack([(self.residual(u + d * e) - self.residual(u - d * e)) / (2 * d) for e in np.eye(len(u))])

    def tests(self, u, J):
        return {"half": float(u[0] - 0.5)}

    def stop(self, u):
        return None if abs(u[0]) < 10 else "left"

    def edge_reason(self, lam):
        return f"edge {lam:g}"


def test_a_circle_is_followed_round_its_folds():
    """y^2 + lam^2 = 1 from (y, lam) = (-0.6, -0.8): the branch turns at lam = +1 (a fold, where the
    tangent's lam component changes sign) and at lam = -1, located to 1e-6; y = 0.5 is crossed twice."""
    prob = Toy(lambda u: u[0] ** 2 + u[1] ** 2 - 1.0)
    p0 = first_point(prob, np.array([-0.6, -0.8]), +1.0)
    br = follow(prob, p0, Steps(ds=0.05, ds_max=0.1, max_points=200))
    folds = [p.u for p in br.points if p.event == "fold"]
    assert len(folds) >= 2
    assert any(abs(f[1] - 1.0) < 1e-6 and abs(f[0]) < 2e-3 for f in folds)
    assert any(abs(f[1] + 1.0) < 1e-6 for f in folds)
    halves = [p.u for p in br.points if p.event == "half"]
    assert any(abs(h[0] - 0.5) < 1e-7 and abs(h[1] - math.sqrt(0.75)) < 1e-6 for h in halves)
    for p in br.points:
        assert abs(p.u[0] ** 2 + p.u[1] ** 2 - 1.0) < 1e-8


def test_the_window_edge_ends_a_branch_on_it():
    prob = Toy(lambda u: u[0] - u[1] ** 3, bounds=(-1.0, 1.5))
    br = follow(prob, first_point(prob, np.array([-1.0, -1.0]), +1.0))
    assert br.end == "edge 1.5" and abs(br.points[-1].u[1] - 1.5) < 1e-7 and abs(br.points[-1].u[0] - 3.375) < 1e-6


def test_a_singular_start_and_a_diverging_residual_say_so():
    prob = Toy(lambda u: 0.0 * u[0] + 1.0)  # no solution, and dG/dy = 0
    assert first_point(prob, np.array([0.0, 0.0]), +1.0) == "singular Jacobian at the start"
    prob = Toy(lambda u: np.nan if u[1] > 0.3 else u[0] - u[1])
    br = follow(prob, first_point(prob, np.array([0.0, 0.0]), +1.0), Steps(ds=0.05))
    assert br.end.startswith("the orbit diverged") and max(p.u[1] for p in br.points) <= 0.3

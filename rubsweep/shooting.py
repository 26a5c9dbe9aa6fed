"""Periodic responses by shooting: Newton on the once-per-revolution map of the profile kernel.

At a constant speed the unbalance forcing repeats every revolution, so a synchronous (period-1)
response is a fixed point y* of the map P that integrates one revolution, P(y*) = y*, and its
stability is that of the Floquet multipliers, the eigenvalues of P's Jacobian there. Near y* a
state z is carried by N revolutions to y* + J^N (z - y*): a transient that would take seconds of
simulation to die is settled in a few revolutions of work, exactly to first order in its size.
This is what lets a diagnosis leave out the middle of a long dwell and still start its steady part
from the state the rig had there (:mod:`rubsweep.diagnose.forward`).

Dimensionless, as the kernels are: time tau = omega0 t, lengths in units of e. The state is the
rotor's (X, Y, X', Y'), with a mounted stator's (U, V, U', V') after it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import integrate as K
from .layout import P_INV_MR, settings

NEWTON_ITER = 8  # Newton steps before a fixed point counts as not found
NEWTON_TOL = 1e-8  # |P(y) - y| (of the clearance R0) at which a fixed point is found (1e-6 um in 100)
FD_DELTA = 1e-6  # the finite-difference step of the Jacobian columns (of R0, and of Omega R0 for velocities)
EXACT_J = 1e-6  # a transient left larger than this (of R0) after the cut is carried by the Jacobian at the orbit
LINEAR = 0.02  # a transient of at most this share of R0 is carried by the linear map; a larger one is
# integrated until it is this small (its second-order error is then ~LINEAR^2 R0: 0.04 um in 100 um)


class Revolution:
    """The once-per-revolution map of a packed model ``p`` at dimensionless speed ``om``, started
    at shaft angle ``theta0`` (rad), with at most ``h`` per step (a whole number of steps per
    revolution, so that the map is exactly periodic). ``steps`` counts the kernel steps taken."""

    def __init__(self, p: np.ndarray, om: float, theta0: float, h: float, r_diverge: float):
        self.p, self.om, self.theta0 = p, float(om), float(theta0)
        self.period = 2.0 * math.pi / self.om
        self.n = max(1, int(math.ceil(self.period / h - 1e-9)))
        self.h = self.period / self.n * (1.0 + 1e-12)  # n steps exactly, whatever the round-off of n h
        self.r_diverge = r_diverge
        self.dim = 8 if p[P_INV_MR] > 0.0 else 4
        self.steps = 0

    def __call__(self, y: np.ndarray, revs: int = 1) -> np.ndarray:
        """The state after ``revs`` revolutions from ``y`` (NaN where the run diverged)."""
        s = settings(self.h, self.n * revs + 1, self.r_diverge)
        tau = np.array([0.0, revs * self.period])
        status, _, y_end, _ = K.run_profile(self.p, np.ascontiguousarray(y, float), s, tau,
                                            np.array([self.om, self.om]), self.theta0,
                                            np.array([self.theta0, self.theta0 + 2.0 * math.pi * revs]))
        self.steps += self.n * revs
        if status == K.STATUS_DIVERGED:
            return np.full(self.dim, np.nan)
        return y_end[:self.dim]


@dataclass
class Orbit:
    """A fixed point of the once-per-revolution map: ``state`` at the map's start angle, the map's
    Jacobian there, its Floquet multipliers, and whether Newton found it."""

    state: np.ndarray
    jacobian: np.ndarray
    multipliers: np.ndarray
    found: bool
    iterations: int

    @property
    def stable(self) -> bool:
        return self.found and float(np.max(np.abs(self.multipliers))) < 1.0


def _scales(P: Revolution, R0: float) -> np.ndarray:
    """The finite-difference steps of the state's components: positions by R0, velocities by Omega R0."""
    pos, vel = FD_DELTA * R0, FD_DELTA * R0 * max(P.om, 0.1)
    return np.array([pos, pos, vel, vel, pos, pos, vel, vel][:P.dim])


def jacobian(P: Revolution, y: np.ndarray, Py: np.ndarray, R0: float) -> np.ndarray:
    """The map's Jacobian at ``y`` (whose image is ``Py``) by forward differences."""
    d = _scales(P, R0)
    cols = []
    for i in range(P.dim):
        yi = y.copy()
        yi[i] += d[i]
        cols.append((P(yi) - Py) / d[i])
    return np.column_stack(cols)


def periodic_orbit(P: Revolution, guess: np.ndarray, R0: float) -> Orbit:
    """The period-1 response near ``guess``: Newton on G(y) = P(y) - y = 0, its Jacobian by
    finite differences once, at the guess, and then kept up to date by Broyden's update (each new
    one would cost dim more revolutions; the guess is near the orbit, where it changes little).
    The multipliers are those of that Jacobian: exact where the map is linear (off contact), and to
    first order in the distance from guess to orbit in contact. Not found where Newton does not
    converge to NEWTON_TOL R0 in NEWTON_ITER steps, or the run diverges."""
    y = np.asarray(guess, float)[:P.dim].copy()
    Py = P(y)
    G = jacobian(P, y, Py, R0) - np.eye(P.dim)
    F = Py - y
    for it in range(1, NEWTON_ITER + 1):
        if not (np.all(np.isfinite(F)) and np.all(np.isfinite(G))):
            break
        if np.max(np.abs(F)) < NEWTON_TOL * R0:
            J = G + np.eye(P.dim)
            return Orbit(y, J, np.linalg.eigvals(J), True, it)
        try:
            dy = -np.linalg.solve(G, F)
        except np.linalg.LinAlgError:
            break
        y = y + dy
        F_new = P(y) - y
        G = G + np.outer(F_new, dy) / float(dy @ dy)  # Broyden: G dy = F_new - F, as G dy = -F
        F = F_new
    J = G + np.eye(P.dim)
    return Orbit(y, J, np.linalg.eigvals(J) if np.all(np.isfinite(J)) else np.full(P.dim, np.nan), False, NEWTON_ITER)


def carry(P: Revolution, z: np.ndarray, revs: int, R0: float) -> tuple[np.ndarray, str]:
    """The state ``revs`` revolutions after ``z``, and how it was found: "linear" (y* + J^revs
    (z - y*) about the stable period-1 orbit, once the transient is under LINEAR R0, integrating
    the revolutions it takes to get there), or "integrated" (every revolution, where no stable
    orbit is found near z: the map itself, as the dwell would have run)."""
    z = np.asarray(z, float)[:P.dim]
    if revs <= 0:
        return z, "linear"
    orbit = periodic_orbit(P, z, R0)
    if not orbit.stable:
        return P(z, revs), "integrated"
    d = z - orbit.state
    size = float(np.max(np.abs(d[:2])))
    lam = float(np.max(np.abs(orbit.multipliers)))
    if lam**revs * size > EXACT_J * R0:  # what is left of the transient matters: the Jacobian at the orbit itself
        J = jacobian(P, orbit.state, P(orbit.state), R0)
        orbit = Orbit(orbit.state, J, np.linalg.eigvals(J), True, orbit.iterations)
        lam = float(np.max(np.abs(orbit.multipliers)))
        if lam >= 1.0:
            return P(z, revs), "integrated"
    k = 0
    if size > LINEAR * R0:  # integrate the revolutions the transient needs to shrink under LINEAR R0
        k = int(math.ceil(math.log(LINEAR * R0 / size) / math.log(lam))) if lam > 0 else 1
        if k >= revs:
            return P(z, revs), "integrated"
        z = P(z, k)
        d = z - orbit.state
    return orbit.state + np.linalg.matrix_power(orbit.jacobian, revs - k) @ d, "linear"

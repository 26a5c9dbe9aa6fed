"""Initial conditions per cell: deterministic seeds first, then seeded random starts.

Order (a cell with n starts takes the first n): rest, rolling backward whirl, the analytic
synchronous solution (the largest full annular rub radius where that exists), the linear no-rub
response, the static deflection the paper starts from, the perturbed synchronous solution, a
start just outside the slipping backward-whirl saddle, then random ones. Backward whirl comes
second so that even a 2-start sweep finds the region "0" coexistence, and the linear response
fourth so that a 4-start sweep finds no rub coexisting with full annular rub past Omega_u.
States are (X, Y, X', Y') at tau = 0, dimensionless.
"""

from __future__ import annotations

import math

import numpy as np

from . import theory
from .config import Model

SYNC_NUDGE = complex(1.001, 0.001)
IC_KINDS = ("rest", "backward", "synchronous", "linear", "static", "synchronous_perturbed", "backward_saddle")


def start_index(ic: int | str) -> int:
    """A start given by its name (``rest``, ``backward``, ``synchronous``, ...) or number (``--ic``)."""
    from .errors import InputError

    if isinstance(ic, int):
        return ic
    if ic.isdigit():
        return int(ic)
    if ic in IC_KINDS:
        return IC_KINDS.index(ic)
    raise InputError(f"unknown start {ic!r}; use one of {', '.join(IC_KINDS)} or a number", key="--ic")


def ic_kind(index: int) -> str:
    """Name of the start with this index in a cell."""
    return IC_KINDS[index] if index < len(IC_KINDS) else "random"


def synchronous_amplitude(m: Model, omega: float) -> complex:
    """Amplitude of the synchronous state: the largest full annular rub radius, else the no-rub response."""
    radii = theory.full_annular_radii(m, omega)
    if radii:
        return theory.full_annular_amplitude(m, omega, radii[0])
    return theory.linear_response(m, omega)


def _circle(A: complex, w: float) -> np.ndarray:
    """State of the whirl Z = A exp(i w tau) at tau = 0."""
    v = 1j * w * A
    return np.array([A.real, A.imag, v.real, v.imag])


def initial_state(m: Model, omega: float, index: int, seed: int = 0) -> np.ndarray:
    """Start number ``index`` of the cell (omega, m.mu); reproducible from ``seed`` alone."""
    kind = ic_kind(index)
    if kind == "rest":
        return np.zeros(4)
    if kind == "backward":
        w, R = theory.rolling_backward_whirl(m, omega)
        if R <= m.R0 or not math.isfinite(w):
            return np.zeros(4)
        return _circle(complex(R, 0.0), -w)
    if kind == "synchronous":
        # nudged by 1e-3 so that an unstable (Hopf) branch is left rather than mistaken for converged
        return _circle(synchronous_amplitude(m, omega) * SYNC_NUDGE, omega)
    if kind == "linear":
        return _circle(theory.linear_response(m, omega) * SYNC_NUDGE, omega)
    if kind == "static":
        # deflection under the unbalance force at tau = 0, with the stator where it reaches R0
        f = omega**2
        X = f / m.beta
        if X > m.R0:
            X = (f + m.R0) / (1.0 + m.beta)
        return np.array([X, 0.0, 0.0, 0.0])
    if kind == "synchronous_perturbed":
        A = synchronous_amplitude(m, omega) * 0.85 * complex(math.cos(-0.3), math.sin(-0.3))
        return _circle(A, omega)
    if kind == "backward_saddle":
        saddle = theory.slipping_backward_whirl(m)
        w_r, R_r = theory.rolling_backward_whirl(m, omega)
        if saddle is not None and saddle[1] < R_r:
            w_s, R_s = saddle
            return _circle(complex(0.0, 1.1 * R_s), -w_s)
        # no saddle below the rolling circle: a large slipping start instead
        return _circle(complex(0.0, max(2.0 * m.R0, 0.5 * R_r)), -theory.coupled_frequency(m))
    rng = np.random.default_rng(_seed_sequence(seed, omega, m.mu, index))
    w_r, R_r = theory.rolling_backward_whirl(m, omega)
    r_top = 1.2 * max(R_r if math.isfinite(R_r) else 0.0, abs(synchronous_amplitude(m, omega)), 2.0 * m.R0)
    R = r_top * math.sqrt(rng.random())
    phi = 2.0 * math.pi * rng.random()
    wf = theory.coupled_frequency(m)
    w = rng.uniform(-1.5 * wf, 1.5 * wf)
    vr = rng.normal(0.0, 0.1 * wf * R)
    z = R * complex(math.cos(phi), math.sin(phi))
    v = (vr / R if R > 0 else 0.0) * z + 1j * w * z
    return np.array([z.real, z.imag, v.real, v.imag])


def _seed_sequence(seed: int, omega: float, mu: float, index: int) -> np.random.SeedSequence:
    """Seed from the cell's values (not its grid position) so a start does not depend on the grid."""
    return np.random.SeedSequence([seed, index, int(round(omega * 1e9)), int(round(mu * 1e9))])

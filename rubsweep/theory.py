"""Closed-form solutions of Eq. (4): the states whose existence bounds the regime map.

All quantities are dimensionless (lengths in units of the unbalance eccentricity e, time
tau = omega0 t). Complex amplitudes use Z = X + iY, so a positive frequency is forward whirl.
"""

from __future__ import annotations

import math
import numpy as np

from .config import Model
from .regimes import BACKWARD_WHIRL, FULL_ANNULAR, NO_RUB, PARTIAL


def coupled_frequency(m: Model) -> float:
    """Natural frequency of the rotor in full contact with the stator, sqrt(1 + beta) (tau units)."""
    return math.sqrt(1.0 + m.beta)


STATOR_STEPS = 16  # RK4 steps per period of a mounted stator's own mode (RK4 is stable from 2.2): every compared
# feature within 0.01 sigma of 64 steps (tests/test_convergence.py); 12 sufficed for whole dwells, but not for the
# violent first 0.2 s after a ramp that a trimmed dwell keeps as its transient (0.16 sigma, 50 g on a stiff mount)


def max_step(m: Model, omega: float, steps_per_whirl: int) -> float:
    """The largest step (tau) that resolves the forcing and the coupled rotor mode with
    ``steps_per_whirl`` steps per period, and a mounted stator's mode with STATOR_STEPS."""
    w = max(math.sqrt(1.0 + max(m.beta, m.term("beta_y"))), omega)
    h = 2.0 * math.pi / w / steps_per_whirl
    if m.term("stator_inv_mass") > 0.0:
        ws = math.sqrt((m.term("mount_stiffness") + 1.0) * m.term("stator_inv_mass") + 1.0 + m.beta)
        h = min(h, 2.0 * math.pi / ws / STATOR_STEPS)
    return h


def linear_response(m: Model, omega: float) -> complex:
    """Complex amplitude A of the no-rub synchronous response Z = A exp(i Omega tau)."""
    return omega**2 / complex(m.beta - omega**2, 2.0 * m.zeta * omega)


def full_annular_radii(m: Model, omega: float) -> list[float]:
    """Radii R > R0 of synchronous full annular rub, largest first.

    Roots of [aR - R0]^2 + [bR - mu R0]^2 = Omega^4 with a = 1 + beta - Omega^2,
    b = 2 zeta Omega + mu (forward whirl, so sgn(vrel) = +1).
    """
    a = 1.0 + m.beta - omega**2
    b = 2.0 * m.zeta * omega + m.mu
    qa = a * a + b * b
    qb = -2.0 * m.R0 * (a + m.mu * b)
    qc = m.R0**2 * (1.0 + m.mu**2) - omega**4
    disc = qb * qb - 4.0 * qa * qc
    if qa == 0.0 or disc < 0.0:
        return []
    sq = math.sqrt(disc)
    roots = [(-qb + sq) / (2.0 * qa), (-qb - sq) / (2.0 * qa)]
    return [r for r in roots if r > m.R0]


def full_annular_amplitude(m: Model, omega: float, R: float) -> complex:
    """Complex amplitude of the full annular rub state of radius R (one of full_annular_radii)."""
    a = 1.0 + m.beta - omega**2
    b = 2.0 * m.zeta * omega + m.mu
    return omega**2 / complex(a - m.R0 / R, b - m.mu * m.R0 / R)


def rolling_backward_whirl(m: Model, omega: float) -> tuple[float, float]:
    """Backward whirl in pure rolling (vrel = 0): whirl speed w > 0 (backward) and radius R.

    Omega Rd w^2 + R0 w - Omega Rd (1 + beta) = 0 and R = Omega Rd / w (unbalance neglected).
    """
    if omega <= 0.0:
        return math.nan, 0.0
    qa = omega * m.Rd
    w = (-m.R0 + math.sqrt(m.R0**2 + 4.0 * qa * qa * (1.0 + m.beta))) / (2.0 * qa)
    return w, omega * m.Rd / w


def mu_df(m: Model, omega: float) -> float:
    """Least friction for which rolling backward whirl exists at Omega (curve DF): 2 zeta w / (w^2 - beta)."""
    w, _ = rolling_backward_whirl(m, omega)
    if not math.isfinite(w) or w * w <= m.beta:
        return math.inf
    return 2.0 * m.zeta * w / (w * w - m.beta)


def slipping_backward_whirl(m: Model) -> tuple[float, float] | None:
    """The slipping backward-whirl circle (a saddle): whirl speed w and radius R, or None.

    Tangential balance mu (w^2 - beta) = 2 zeta w, radial w^2 = 1 + beta - R0/R. It exists for
    mu > 2 zeta sqrt(1 + beta) and separates orbits that grow into rolling from those that decay.
    It is slipping at Omega only where R < Omega Rd / w.
    """
    if m.mu <= 0.0:
        return None
    w = (m.zeta + math.sqrt(m.zeta**2 + m.mu**2 * m.beta)) / m.mu
    gap = 1.0 + m.beta - w * w
    if gap <= 0.0:
        return None
    return w, m.R0 / gap


def omega_rub_limits(m: Model) -> tuple[float, float] | None:
    """Omega_l, Omega_u: where the no-rub response radius equals R0 (None if it never does).

    Omega^4 = R0^2 [(beta - Omega^2)^2 + (2 zeta Omega)^2] is a quadratic in s = Omega^2.
    """
    r2 = m.R0**2
    qa = 1.0 - r2
    qb = r2 * (2.0 * m.beta - 4.0 * m.zeta**2)
    qc = -r2 * m.beta**2
    # (1 - R0^2) s^2 + R0^2 (2 beta - 4 zeta^2) s - R0^2 beta^2 = 0
    roots = np.roots([qa, qb, qc]) if qa != 0.0 else np.array([-qc / qb])
    s = sorted(float(r.real) for r in np.atleast_1d(roots) if abs(r.imag) < 1e-12 and r.real > 0.0)
    if not s:
        return None
    if len(s) == 1:
        return math.sqrt(s[0]), math.inf
    return math.sqrt(s[0]), math.sqrt(s[1])


def full_annular_quartic(m: Model, omega: float, R: float) -> tuple[float, float, float, float]:
    """Coefficients (a1, a2, a3, a4) of lambda^4 + a1 lambda^3 + a2 lambda^2 + a3 lambda + a4.

    The characteristic polynomial of Eq. (4) linearised about full annular rub of radius R, in
    the frame rotating with Omega: with W = u + iv about the real W0 = R and k = 1 - R0/R,
    (lambda^2 + 2 zeta lambda + p)(lambda^2 + 2 zeta lambda + q) + (2 Omega lambda + c1)(2 Omega lambda + c2) = 0,
    p = beta - Omega^2 + 1, q = beta - Omega^2 + k, c1 = 2 zeta Omega + mu k, c2 = 2 zeta Omega + mu.
    """
    k = 1.0 - m.R0 / R
    p = m.beta - omega**2 + 1.0
    q = m.beta - omega**2 + k
    c1 = 2.0 * m.zeta * omega + m.mu * k
    c2 = 2.0 * m.zeta * omega + m.mu
    a1 = 4.0 * m.zeta
    a2 = 4.0 * m.zeta**2 + p + q + 4.0 * omega**2
    a3 = 2.0 * m.zeta * (p + q) + 2.0 * omega * (c1 + c2)
    a4 = p * q + c1 * c2
    return a1, a2, a3, a4


def hurwitz(a: tuple[float, float, float, float]) -> float:
    """The Hurwitz determinant a1 a2 a3 - a3^2 - a1^2 a4: its sign change is the Hopf bifurcation."""
    a1, a2, a3, a4 = a
    return a1 * a2 * a3 - a3 * a3 - a1 * a1 * a4


def full_annular_stable(m: Model, omega: float, R: float) -> bool:
    """Routh-Hurwitz stability of full annular rub of radius R (a1 = 4 zeta > 0 always)."""
    a = full_annular_quartic(m, omega, R)
    return a[0] > 0.0 and a[2] > 0.0 and a[3] > 0.0 and hurwitz(a) > 0.0


# ---------------------------------------------------------------------------------------
# existence boundaries in the Omega-mu plane


def full_annular_discriminant(m: Model, omega: float) -> float:
    """Discriminant of the full annular radius quadratic; it vanishes at the saddle-node."""
    a = 1.0 + m.beta - omega**2
    b = 2.0 * m.zeta * omega + m.mu
    qa = a * a + b * b
    qb = -2.0 * m.R0 * (a + m.mu * b)
    qc = m.R0**2 * (1.0 + m.mu**2) - omega**4
    return qb * qb - 4.0 * qa * qc


def omega_saddle_node(m: Model, omega_hi: float = 3.0) -> float:
    """Omega of the saddle-node (fold) where the full annular branch past Omega_u ends (the jump).

    The two roots R > R0 that coexist between Omega_u and the fold merge there (discriminant 0).
    """
    from scipy.optimize import brentq

    lim = omega_rub_limits(m)
    if lim is None:
        return math.nan
    lo = lim[1]
    grid = np.linspace(lo + 1e-9, omega_hi, 600)
    d = np.array([full_annular_discriminant(m, o) for o in grid])
    for i in range(len(grid) - 1):
        if d[i] > 0 >= d[i + 1]:
            return float(brentq(lambda o: full_annular_discriminant(m, o), grid[i], grid[i + 1], xtol=1e-12))
    return math.nan


def hurwitz_upper(m: Model, omega: float) -> float:
    """Hurwitz determinant of the largest full annular root at Omega (NaN where there is none)."""
    radii = full_annular_radii(m, omega)
    if not radii:
        return math.nan
    return hurwitz(full_annular_quartic(m, omega, radii[0]))


def mu_hopf(m: Model, omega: float, mu_max: float = 1.0) -> float:
    """Least mu at which the (upper) full annular branch at Omega loses stability through a Hopf
    bifurcation (Hurwitz determinant through zero); NaN where it is stable up to mu_max or absent."""
    from scipy.optimize import brentq

    mus = np.linspace(0.0, mu_max, 201)
    h = np.array([hurwitz_upper(m.with_mu(u), omega) for u in mus])
    for i in range(len(mus) - 1):
        if np.isfinite(h[i]) and np.isfinite(h[i + 1]) and h[i] > 0 >= h[i + 1]:
            return float(brentq(lambda u: hurwitz_upper(m.with_mu(u), omega), mus[i], mus[i + 1], xtol=1e-12))
    return math.nan


def sample_curve(f, lo: float, hi: float, tol: float = 1e-3, n0: int = 65, depth: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Points (s, f(s)) on [lo, hi], refined until linear interpolation is within tol of f at
    every interval midpoint. NaN values (the curve does not exist there) are kept as gaps."""
    s = list(np.linspace(lo, hi, n0))
    v = [f(x) for x in s]
    out_s, out_v = [s[0]], [v[0]]

    def refine(a, fa, b, fb, d):
        mid = 0.5 * (a + b)
        fm = f(mid)
        ok = math.isfinite(fa) and math.isfinite(fb) and math.isfinite(fm) and abs(fm - 0.5 * (fa + fb)) <= tol
        both_nan = not math.isfinite(fa) and not math.isfinite(fb) and not math.isfinite(fm)
        if d == 0 or ok or both_nan:
            return [(b, fb)]
        return refine(a, fa, mid, fm, d - 1) + refine(mid, fm, b, fb, d - 1)

    for i in range(len(s) - 1):
        for x, y in refine(s[i], v[i], s[i + 1], v[i + 1], depth):
            out_s.append(x)
            out_v.append(y)
    return np.array(out_s), np.array(out_v)


def regimes_expected(m: Model, omega: float, mu_dw: float = math.nan) -> set[str]:
    """The regimes theory says exist at (Omega, m.mu).

    no_rub where the linear response stays inside the clearance; full_annular where a stable
    (Routh-Hurwitz) full annular state exists; backward_whirl where mu >= mu_DF(Omega); partial
    where neither no rub nor stable full annular rub exists and mu is below the numerically found
    DW boundary (above it partial rub has ceased into backward whirl).
    """
    out = set()
    if abs(linear_response(m, omega)) < m.R0:
        out.add(NO_RUB)
    if any(full_annular_stable(m, omega, R) for R in full_annular_radii(m, omega)):
        out.add(FULL_ANNULAR)
    if omega > 0 and m.mu >= mu_df(m, omega):
        out.add(BACKWARD_WHIRL)
    if not out & {NO_RUB, FULL_ANNULAR} and not (math.isfinite(mu_dw) and m.mu >= mu_dw):
        out.add(PARTIAL)
    return out


def coexistence_regions(m: Model, omega_hi: float, mu_hi: float, n: int = 240) -> dict:
    """Masks on an (Omega, mu) grid of the theory's coexistence regions: "0" = no rub with
    backward whirl, "1" = full annular rub with backward whirl. Returns {name: (O, M, mask)}."""
    og, mg = np.meshgrid(np.linspace(0.0, omega_hi, n), np.linspace(0.0, mu_hi, max(n // 2, 2)))
    r0 = np.zeros(og.shape, bool)
    r1 = np.zeros(og.shape, bool)
    for j in range(og.shape[1]):
        om = og[0, j]
        nr = abs(linear_response(m, om)) < m.R0
        mdf = mu_df(m, om) if om > 0 else math.inf
        for i in range(og.shape[0]):
            mu = mg[i, 0]
            if mu < mdf:
                continue
            if nr:
                r0[i, j] = True
            mm = m.with_mu(mu)
            if any(full_annular_stable(mm, om, R) for R in full_annular_radii(mm, om)):
                r1[i, j] = True
    return {"0": (og, mg, r0), "1": (og, mg, r1)}


def transition_speeds(m: Model) -> dict[str, float]:
    """Speeds (Omega) at the model's mu where theory puts a transition: rub starts / ends
    (omega_l, omega_u), the full annular fold (saddle_node), the Hopf point on the full annular
    branch (hopf), and the lowest speed at which backward whirl exists (df)."""
    from scipy.optimize import brentq

    ev: dict[str, float] = {}
    lim = omega_rub_limits(m)
    ev["saddle_node"] = omega_saddle_node(m)
    if lim is not None:
        ev["omega_l"], ev["omega_u"] = lim
        top = ev["saddle_node"] - 1e-6 if math.isfinite(ev["saddle_node"]) else lim[1]
        grid = np.linspace(lim[0] + 1e-6, top, 200)
        hz = [hurwitz_upper(m, o) for o in grid]
        for a, b, ha, hb in zip(grid, grid[1:], hz, hz[1:]):
            if math.isfinite(ha) and math.isfinite(hb) and ha > 0 >= hb:
                ev["hopf"] = float(brentq(lambda o: hurwitz_upper(m, o), a, b))
                break
    if m.mu > 2 * m.zeta * math.sqrt(1 + m.beta):
        f = lambda o: mu_df(m, o) - m.mu  # noqa: E731  (positive at low speed)
        if f(1e-6) > 0 > f(10.0):
            ev["df"] = float(brentq(f, 1e-6, 10.0))
    return {k: v for k, v in ev.items() if math.isfinite(v)}

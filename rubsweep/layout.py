"""The flat float64 vectors the numba kernels read and write, defined in one place.

* the **parameter vector** ``p``: the core of Eq. (4) (zeta, beta, R0, Rd, mu, Omega), then the
  optional *terms* the catalogue's dynamic effects (and ``[model]`` keys) switch on; every slot has
  a default that makes it absent. :func:`pack` builds it from a :class:`~rubsweep.config.Model`.
* the **settings vector** ``s`` (step, sampling, steady-state tolerances); :func:`settings`
  builds it for both kernels.
* status codes, the columns of the stored samples and of the per-period statistics.

All values are dimensionless (time tau = omega0 t, lengths in units of the unbalance
eccentricity e, forces in units of kb e). This module imports nothing of the package, so the
config reader, the effects and the kernels can all read it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# ---------------------------------------------------------------------------------------
# parameter vector

P_ZETA, P_BETA, P_R0, P_RD, P_MU, P_OMEGA = 0, 1, 2, 3, 4, 5
CORE = ("zeta", "beta", "R0", "Rd", "mu")  # the model's own fields, in slot order (then P_OMEGA)


@dataclass(frozen=True)
class Term:
    """An optional slot of the parameter vector: its name (a key of ``Model.terms`` and of
    ``[model]``), index, the value that makes it absent (a number, or the core parameter it then
    equals), the least value it may take (None: any sign) and what it means."""

    name: str
    index: int
    default: float | str
    minimum: float | None
    doc: str


TERMS: tuple[Term, ...] = (
    Term("mu_static", 6, "mu", 0.0, "static friction: the bound of rolling; friction falls from it to mu with "
                                    "the sliding speed when v_stribeck > 0 (stribeck_friction)"),
    Term("v_stribeck", 7, 0.0, 0.0, "Stribeck speed (e omega0): mu(v) = mu + (mu_static - mu) exp(-|v| / v_stribeck); "
                                    "0 = Coulomb friction"),
    Term("beta_y", 8, "beta", 0.0, "shaft stiffness ratio in y (beta is x): anisotropic_support"),
    Term("stator_x", 9, 0.0, None, "stator centre x (e): stator_offset"),
    Term("stator_y", 10, 0.0, None, "stator centre y (e): stator_offset"),
    Term("contact_damping", 11, 0.0, 0.0, "normal contact damping c / sqrt(kb m): contact_damping"),
    Term("force_x", 12, 0.0, None, "constant force x (kb e): side_load"),
    Term("force_y", 13, 0.0, None, "constant force y (kb e): side_load"),
    Term("stator_inv_mass", 14, 0.0, 0.0, "m / m_stator (0: rigid stator): stator_mount"),
    Term("mount_stiffness", 15, 0.0, 0.0, "k_mount / kb: stator_mount"),
    Term("mount_damping", 16, 0.0, 0.0, "c_mount / sqrt(kb m): stator_mount"),
    # terms of the library (rubsweep.terms): physics outside the catalogue, for `discovered`
    Term("support_k3", 17, 0.0, None, "cubic support stiffness k3 e^2 / kb: F = -k3 |r|^2 r (support_cubic)"),
    Term("damping_c3", 18, 0.0, None, "cubic support damping c3 e^2 omega0^3 / kb: F = -c3 |v|^2 v (damping_cubic)"),
    Term("shaft_force_c", 19, 0.0, None, "shaft-locked force in phase with the unbalance (kb e): shaft_force_1x"),
    Term("shaft_force_s", 20, 0.0, None, "shaft-locked force 90 degrees ahead of the unbalance (kb e): shaft_force_1x"),
    Term("bore_order", 21, 0.0, 0.0, "lobes k of a bore that is not round (0: round): bore_harmonic"),
    Term("bore_c", 22, 0.0, None, "the clearance R0 (1 + bore_c cos(k psi) + bore_s sin(k psi)), psi the contact "
                                  "angle: a cos(k psi_k) of bore_harmonic"),
    Term("bore_s", 23, 0.0, None, "... a sin(k psi_k) of bore_harmonic"),
    Term("shaft_k2_c", 24, 0.0, None, "a stiffness that turns with the shaft, dk e^(2i phi) / kb (real part): "
                                      "F = -dk e^(2i (theta + phi)) conj(r), theta the unbalance's angle "
                                      "(shaft_stiffness_2x)"),
    Term("shaft_k2_s", 25, 0.0, None, "... its imaginary part (shaft_stiffness_2x)"),
    Term("contact_exponent", 26, 1.0, 0.0, "the normal force R0 (pen / R0)^p in the penetration pen (1: linear): "
                                           "contact_power"),
    Term("mu_speed", 27, 0.0, None, "friction's slope in the sliding speed, per e omega0: mu + mu_speed |vrel| "
                                    "(friction_speed)"),
    Term("mu_load", 28, 0.0, None, "friction's slope in the normal force, per kb e: mu + mu_load Fn (friction_load)"),
)
TERM = {t.name: t for t in TERMS}
N_PARAMS = 1 + max(t.index for t in TERMS)

# named indices for the kernels (numba reads module-level ints as compile-time constants)
(P_MU_S, P_V_S, P_BETA_Y, P_SX, P_SY, P_CC, P_FX, P_FY, P_INV_MR, P_KM, P_CM, P_K3, P_C3, P_B1C, P_B1S, P_BK, P_BC, P_BS,
 P_K2C, P_K2S, P_PW, P_MU1, P_MU2) = (
    TERM[n].index for n in ("mu_static", "v_stribeck", "beta_y", "stator_x", "stator_y", "contact_damping",
                            "force_x", "force_y", "stator_inv_mass", "mount_stiffness", "mount_damping",
                            "support_k3", "damping_c3", "shaft_force_c", "shaft_force_s", "bore_order", "bore_c",
                            "bore_s", "shaft_k2_c", "shaft_k2_s", "contact_exponent", "mu_speed", "mu_load"))


def term_value(core: dict[str, float], terms: dict[str, float], name: str) -> float:
    """The value of term ``name``: as set, else its default (a number or a core parameter)."""
    t = TERM[name]
    if name in terms:
        return float(terms[name])
    return float(core[t.default]) if isinstance(t.default, str) else float(t.default)


def pack(model, omega: float) -> np.ndarray:
    """The flat parameter vector of a model (anything with the CORE fields and a ``terms``
    mapping) at rotor speed ``omega``."""
    p = np.zeros(N_PARAMS)
    core = {k: float(getattr(model, k)) for k in CORE}
    for k, i in zip(CORE, (P_ZETA, P_BETA, P_R0, P_RD, P_MU)):
        p[i] = core[k]
    p[P_OMEGA] = omega
    for t in TERMS:
        p[t.index] = term_value(core, model.terms, t.name)
    if p[P_V_S] <= 0.0:  # Coulomb friction: the static bound is mu itself
        p[P_MU_S] = p[P_MU]
    return p


# ---------------------------------------------------------------------------------------
# settings vector

(
    S_H,  # step, tau units
    S_STEPS_PER_PERIOD,  # steps per forcing period (block) of the steady kernel
    S_SAMPLE_EVERY,  # steps between stored samples
    S_MIN_PERIODS,  # periods before convergence may be declared
    S_MAX_PERIODS,  # cap on transient periods
    S_WINDOW,  # periods per stationarity window
    S_TOL_PERIODIC,  # Poincare-section tolerance (relative to orbit scale)
    S_TOL_WINDOW,  # window-statistics tolerance (relative to orbit scale)
    S_RECORD_PERIODS,  # periods recorded after convergence
    S_ETA,  # |vrel| below which a sliding step becomes stick-candidate, relative to 1 + |Omega| Rd
    S_R_DIVERGE,  # radius treated as divergence
    S_KEEP_TRANSIENT,  # 1: store samples from tau = 0, else only the record window
    S_BLOCK_TAU,  # forcing period (block length), tau units
    S_SAMPLE_DT,  # > 0: the profile kernel samples at this spacing (tau), between its steps (dense output)
) = range(14)
N_SETTINGS = 14

ETA = 1e-9  # the stick-candidate band of |vrel|, relative to 1 + |Omega| Rd


def divergence_radius(model, omega: float) -> float:
    """The radius (e) beyond which a run counts as diverged: 100x any physical orbit."""
    return 100.0 * (omega * model.Rd + model.R0 + 10.0)


def settings(h: float, sample_every: int, r_diverge: float, *, steps_per_period: int = 0, min_periods: int = 0,
             max_periods: int = 0, window: int = 0, record_periods: int = 0, tol_periodic: float = 0.0,
             tol_window: float = 0.0, keep_transient: bool = False, block_tau: float = 0.0,
             sample_dt: float = 0.0) -> np.ndarray:
    """The settings vector of the kernels. The profile kernel reads only the step, the sample
    spacing (steps, or ``sample_dt`` in tau for samples between the steps), S_ETA and the
    divergence radius; the steady kernel reads all of it."""
    s = np.zeros(N_SETTINGS)
    s[S_H] = h
    s[S_STEPS_PER_PERIOD] = steps_per_period
    s[S_SAMPLE_EVERY] = sample_every
    s[S_MIN_PERIODS] = min_periods
    s[S_MAX_PERIODS] = max_periods
    s[S_WINDOW] = window
    s[S_RECORD_PERIODS] = record_periods
    s[S_TOL_PERIODIC] = tol_periodic
    s[S_TOL_WINDOW] = tol_window
    s[S_ETA] = ETA
    s[S_R_DIVERGE] = r_diverge
    s[S_KEEP_TRANSIENT] = 1.0 if keep_transient else 0.0
    s[S_BLOCK_TAU] = block_tau
    s[S_SAMPLE_DT] = sample_dt
    return s


# ---------------------------------------------------------------------------------------
# results

# status codes (scipy-style: a result, not an exception)
STATUS_PERIODIC = 0  # Poincare section converged: period-1 orbit
STATUS_STATIONARY = 1  # window statistics converged (quasi-periodic / non-synchronous)
STATUS_CAP = 2  # cap reached before convergence
STATUS_DIVERGED = 3  # NaN or radius beyond S_R_DIVERGE
STATUS_NAMES = {STATUS_PERIODIC: "periodic", STATUS_STATIONARY: "stationary", STATUS_CAP: "cap",
                STATUS_DIVERGED: "diverged"}

# columns of the per-period statistics of the steady kernel
B_RMIN, B_RMAX, B_RMEAN, B_CONTACT, B_WHIRL, B_STICK, B_PX, B_PY, B_PVX, B_PVY = range(10)
N_BLOCK = 10

# columns of the stored samples (the profile kernel adds the speed and the shaft angle)
C_TAU, C_X, C_Y, C_VX, C_VY, C_CONTACT, C_STICK = range(7)
N_COLS = 7
C_OMEGA, C_THETA = 7, 8
N_COLS_PROFILE = 9

TWO_PI = 2.0 * math.pi

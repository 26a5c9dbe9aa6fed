"""Numba kernels: fixed-step RK4 for the Jeffcott rub model, Eq. (4) of Wang, Li & Liu (2025).

Contract (kernels only; the Python wrappers in ``simulate.py`` and ``speedrun.py`` own the
input checks):

* all arrays are float64; no Python objects cross the boundary;
* ``p`` is the flat parameter vector of :func:`rubsweep.layout.pack`, ``s`` the settings vector
  of :func:`rubsweep.layout.settings` (indices ``P_*``, ``S_*`` in ``layout``); both are
  dimensionless: time tau = omega0 t, lengths in units of e;
* the state is ``(X, Y, X', Y')`` of the rotor; a mounted stator (``stator_mount``) adds its
  own ``(U, V, U', V')``, zero for the rigid stator.

The parts, as in scipy's ``OdeSolver.step`` / ``_step_impl``: :func:`_step` is the one step both
kernels take (the friction mode from the start state, then RK4 in that mode); the kernels do the
bookkeeping (forcing, samples, statistics, the steady-state test :func:`_steady_status`).

Friction: the set-valued sgn(0) of Eq. (4) is resolved with a *switch model* (Leine et al.
1998). Each step chooses a mode from its start state: sliding with a fixed direction, or
stick-candidate. In a stick-candidate step the friction force is the one that keeps the
relative velocity ``vrel = Omega Rd + R phi'`` at zero (with a Baumgarte term that pulls any
residual ``vrel`` to zero over ``2 h``), clipped to the Coulomb bound ``mu Fn``. While that
force is within the bound, the velocity is projected onto vrel = 0 at the start of each step.
Rolling without slip is therefore an exact state of the integrator (vrel = 0 to round-off at
every step start), not a smeared one, and a step that jumps over vrel = 0 is caught by the
sign change of vrel between step starts. Contact is ``R > R0`` with normal force
``Fn = R - R0`` (continuous, slope discontinuous at R0); a bore that is not round has R0 of the
contact angle there (bore_harmonic), and a contact law that is not linear has
``Fn = R0 ((R - R0) / R0)^p`` (contact_power). Library terms may also make friction linear in
the sliding speed and the normal force, and add a stiffness that turns with the shaft.

In the steady kernel the forcing cos/sin come from a phasor recurrence (two complex multiplies
per step) which is re-set to (1, 0) at every forcing period: the step divides the period exactly.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .layout import (  # noqa: F401  (the constants are part of this module's interface)
    B_CONTACT, B_PVX, B_PVY, B_PX, B_PY, B_RMAX, B_RMEAN, B_RMIN, B_STICK, B_WHIRL, C_CONTACT, C_OMEGA, C_STICK,
    C_TAU, C_THETA, C_VX, C_VY, C_X, C_Y, N_BLOCK, N_COLS, N_COLS_PROFILE, N_PARAMS, N_SETTINGS, S_SAMPLE_DT, P_BETA, P_BETA_Y,
    P_B1C, P_B1S, P_BC, P_BK, P_BS, P_C3, P_CC, P_CM, P_FX, P_FY, P_INV_MR, P_K2C, P_K2S, P_K3, P_KM, P_MU, P_MU1,
    P_MU2, P_MU_S, P_PW, P_OMEGA, P_R0, P_RD, P_SX, P_SY, P_V_S, P_ZETA, S_ETA, S_H,
    S_KEEP_TRANSIENT, S_MAX_PERIODS, S_MIN_PERIODS, S_R_DIVERGE, S_RECORD_PERIODS, S_SAMPLE_EVERY,
    S_STEPS_PER_PERIOD, S_TOL_PERIODIC, S_TOL_WINDOW, S_WINDOW, STATUS_CAP, STATUS_DIVERGED, STATUS_PERIODIC,
    STATUS_STATIONARY,
)

# fast-math without the no-NaN / no-inf assumptions: divergence is detected with isfinite
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}

# the parameter vector unpacked once per run into named scalars
Params = namedtuple("Params", ["zeta", "beta_x", "beta_y", "R0", "Rd", "mu", "mu_s", "v_s", "sx", "sy", "cc",
                               "fsx", "fsy", "inv_mr", "km", "cm", "k3", "c3", "cubic", "bk", "bc", "bs", "k2c", "k2s",
                               "crack", "pw", "power", "mu1", "mu2", "mu_var"])
# the state: rotor (x, y, vx, vy) and stator (u, v, vu, vv)
State = namedtuple("State", ["x", "y", "vx", "vy", "u", "v", "vu", "vv"])


@njit(cache=True, inline="always")
def _unpack(p):
    """The Params of a parameter vector (beta_y 0 means isotropic)."""
    by = p[P_BETA_Y] if p[P_BETA_Y] > 0.0 else p[P_BETA]
    return Params(p[P_ZETA], p[P_BETA], by, p[P_R0], p[P_RD], p[P_MU], p[P_MU_S], p[P_V_S], p[P_SX], p[P_SY],
                  p[P_CC], p[P_FX], p[P_FY], p[P_INV_MR], p[P_KM], p[P_CM], p[P_K3], p[P_C3],
                  p[P_K3] != 0.0 or p[P_C3] != 0.0, int(p[P_BK]), p[P_BC], p[P_BS], p[P_K2C], p[P_K2S],
                  p[P_K2C] != 0.0 or p[P_K2S] != 0.0, p[P_PW], p[P_PW] != 1.0, p[P_MU1], p[P_MU2],
                  p[P_MU1] != 0.0 or p[P_MU2] != 0.0)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _clearance(q, dx, dy, r):
    """The clearance at the contact angle psi of (dx, dy): R0, or for a bore of k lobes (bore_harmonic)
    R0 (1 + bc cos(k psi) + bs sin(k psi)), with cos and sin of k psi from the k-th power of the unit
    vector (no trigonometric call)."""
    if q.bk == 0 or r <= 0.0:
        return q.R0
    c = dx / r
    s = dy / r
    ck = c
    sk = s
    for _ in range(q.bk - 1):
        ck, sk = ck * c - sk * s, ck * s + sk * c
    return q.R0 * (1.0 + q.bc * ck + q.bs * sk)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _nonfriction(q, z, fx, fy, c, s):
    """Rotor acceleration without friction, its contact (normal) part, the contact radius R and
    the elastic normal force Fn (positive in contact only; computed once per state, here).

    Support (damping zeta, stiffness beta per axis), unbalance force (fx, fy), the constant force
    of a side load, and the normal contact force against the stator centred at (sx, sy) + (u, v)
    with its optional damping. R = |Z - S - U|; (c, s) = e^(i theta), the unbalance's angle, for
    a stiffness that turns with the shaft. Fn = R - R0 (a bore's R0 of the contact angle), or
    R0 (pen / R0)^p for a contact law that is not linear (contact_power).
    """
    ax = -2.0 * q.zeta * z.vx - q.beta_x * z.x + fx + q.fsx
    ay = -2.0 * q.zeta * z.vy - q.beta_y * z.y + fy + q.fsy
    if q.cubic:  # library terms: a support that hardens (or softens), -k3 |r|^2 r; damping -c3 |v|^2 v
        r2 = z.x * z.x + z.y * z.y
        v2 = z.vx * z.vx + z.vy * z.vy
        ax -= q.k3 * r2 * z.x + q.c3 * v2 * z.vx
        ay -= q.k3 * r2 * z.y + q.c3 * v2 * z.vy
    if q.crack:  # a stiffness turning with the shaft: -A conj(r), A = (k2c + i k2s) e^(2i theta)
        c2 = c * c - s * s
        s2 = 2.0 * c * s
        a_c = q.k2c * c2 - q.k2s * s2
        a_s = q.k2c * s2 + q.k2s * c2
        ax -= a_c * z.x + a_s * z.y
        ay -= a_s * z.x - a_c * z.y
    dx = z.x - q.sx - z.u
    dy = z.y - q.sy - z.v
    r = math.sqrt(dx * dx + dy * dy)
    ncx = 0.0
    ncy = 0.0
    rc = _clearance(q, dx, dy, r)
    fn = r - rc
    if fn > 0.0:
        if q.power:
            fn = q.R0 * (fn / q.R0) ** q.pw
        k = fn / r if q.power else 1.0 - rc / r
        ncx = -k * dx
        ncy = -k * dy
        if q.cc > 0.0:
            vr = ((z.vx - z.vu) * dx + (z.vy - z.vv) * dy) / r
            ncx -= q.cc * vr * dx / r
            ncy -= q.cc * vr * dy / r
        ax += ncx
        ay += ncy
    return ax, ay, ncx, ncy, r, fn


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _stator_accel(q, z, ncx, ncy):
    """A mounted stator's acceleration without friction: the contact force back, its spring and damper."""
    if q.inv_mr > 0.0:
        return q.inv_mr * (-ncx - q.cm * z.vu - q.km * z.u), q.inv_mr * (-ncy - q.cm * z.vv - q.km * z.v)
    return 0.0, 0.0


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _stick_force(dx, dy, wx, wy, arx, ary, r, fn, q, om, dom, inv_tc):
    """Tangential friction that holds vrel at 0, and the Coulomb bound mu_s Fn.

    (dx, dy) is the rotor relative to the stator centre, (wx, wy) the relative velocity and
    (arx, ary) the relative acceleration without friction. d(vrel)/dtau = Omega' Rd + a_t - vt vr / R,
    and friction F moves both bodies: the relative acceleration gains F (1 + m / m_stator). The
    required force makes d(vrel)/dtau = -vrel / Tc. Returns (f_required, bound, vrel); only
    meaningful in contact (Fn > 0). A friction that grows with the load has the bound
    (mu_s + mu_load Fn) Fn.
    """
    inv_r = 1.0 / r
    etx = -dy * inv_r
    ety = dx * inv_r
    vt = wx * etx + wy * ety
    vr = (wx * dx + wy * dy) * inv_r
    vrel = om * q.Rd + vt
    ft = arx * etx + ary * ety
    freq = (-vrel * inv_tc - dom * q.Rd - ft + vt * vr * inv_r) / (1.0 + q.inv_mr)
    bound = (q.mu_s + q.mu2 * fn) * fn if q.mu2 != 0.0 else q.mu_s * fn
    return freq, bound, vrel


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _with_friction(q, z, ax, ay, ncx, ncy, r, fn, om, dom, stick, sgn, inv_tc):
    """Rotor and stator accelerations with the friction of the mode chosen for this step (r, fn:
    the contact radius and the elastic normal force, from :func:`_nonfriction`)."""
    asx, asy = _stator_accel(q, z, ncx, ncy)
    if fn > 0.0 and q.mu_s > 0.0:
        dx = z.x - q.sx - z.u
        dy = z.y - q.sy - z.v
        if stick:
            ff, bound, _ = _stick_force(dx, dy, z.vx - z.vu, z.vy - z.vv, ax - asx, ay - asy, r, fn, q, om, dom, inv_tc)
            if ff > bound:
                ff = bound
            elif ff < -bound:
                ff = -bound
        else:
            mu = q.mu
            if q.v_s > 0.0:  # Stribeck: friction falls from static to kinetic with the sliding speed
                vrel = om * q.Rd + ((z.vy - z.vv) * dx - (z.vx - z.vu) * dy) / r
                mu += (q.mu_s - q.mu) * math.exp(-abs(vrel) / q.v_s)
            if q.mu_var:  # library terms: friction linear in the sliding speed and in the normal force
                vrel = om * q.Rd + ((z.vy - z.vv) * dx - (z.vx - z.vu) * dy) / r
                mu += q.mu1 * abs(vrel) + q.mu2 * fn
                if mu < 0.0:
                    mu = 0.0
            ff = -mu * fn * sgn
        inv_r = 1.0 / r
        fxf = ff * (-dy * inv_r)
        fyf = ff * (dx * inv_r)
        ax += fxf
        ay += fyf
        asx -= q.inv_mr * fxf
        asy -= q.inv_mr * fyf
    return ax, ay, asx, asy


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _accel(q, z, fx, fy, c, s, om, dom, stick, sgn, inv_tc):
    """Rotor and stator accelerations in the mode chosen for this step (the right-hand side)."""
    ax, ay, ncx, ncy, r, fn = _nonfriction(q, z, fx, fy, c, s)
    return _with_friction(q, z, ax, ay, ncx, ncy, r, fn, om, dom, stick, sgn, inv_tc)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _mode(q, z, fx, fy, c, s, om, dom, sticking, vrel_prev, eta, inv_tc):
    """Friction mode of the next step, from its start state (the switch model).

    Stick-candidate if the last step ended rolling, |vrel| <= eta, or vrel changed sign since
    the last step start; rolling holds if the required force is within mu Fn, and then the
    relative velocity is projected onto vrel = 0 (split between rotor and stator by their
    masses, so momentum is kept). Returns the (projected) state, the non-friction acceleration,
    its contact part and R at the start, and (contact, stick, sgn, sticking, vrel).
    """
    ax0, ay0, ncx, ncy, r, fn = _nonfriction(q, z, fx, fy, c, s)
    dx = z.x - q.sx - z.u
    dy = z.y - q.sy - z.v
    contact = fn > 0.0
    stick = False
    sgn = 1.0
    if contact and q.mu_s > 0.0:
        asx, asy = _stator_accel(q, z, ncx, ncy)
        freq, bound, vrel = _stick_force(dx, dy, z.vx - z.vu, z.vy - z.vv, ax0 - asx, ay0 - asy, r, fn, q, om,
                                         dom, inv_tc)
        if sticking or abs(vrel) <= eta or vrel * vrel_prev < 0.0:
            stick = True
        elif vrel < 0.0:
            sgn = -1.0
        sticking = stick and abs(freq) <= bound
        if sticking:
            # rolling holds: project the relative velocity onto vrel = 0 (removes the O(h^3) drift
            # of the constraint, and the overshoot of a step that crossed vrel = 0)
            share = 1.0 / (1.0 + q.inv_mr)
            z = State(z.x, z.y, z.vx + share * vrel * dy / r, z.vy - share * vrel * dx / r, z.u, z.v,
                      z.vu - q.inv_mr * share * vrel * dy / r, z.vv + q.inv_mr * share * vrel * dx / r)
            vrel = 0.0
            ax0, ay0, ncx, ncy, r, fn = _nonfriction(q, z, fx, fy, c, s)
    else:
        sticking = False
        vrel = om * q.Rd + (dx * (z.vy - z.vv) - dy * (z.vx - z.vu)) / r if r > 0.0 else om * q.Rd
    return z, ax0, ay0, ncx, ncy, r, fn, contact, stick, sgn, sticking, vrel


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _advance(z, hh, zs, d):
    """An RK stage: z + hh dz/dtau with the derivative of stage zs (its velocities, and d its
    accelerations of rotor and stator)."""
    return State(z.x + hh * zs.vx, z.y + hh * zs.vy, z.vx + hh * d[0], z.vy + hh * d[1],
                 z.u + hh * zs.vu, z.v + hh * zs.vv, z.vu + hh * d[2], z.vv + hh * d[3])


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _rk4(q, z, a0, f, w, stick, sgn, h, inv_tc, rigid):
    """One classical RK4 step in a fixed friction mode. ``a0`` = (ax, ay, ncx, ncy, r, fn): the
    non-friction acceleration at the start (from the mode decision); ``f`` = the forcing (fx, fy)
    at the start, middle and end of the step, then e^(i theta) (cos, sin) there; ``w`` = Omega
    there and Omega'. ``rigid``: the
    stator is at rest (a literal at the call site, so the stator terms fold away)."""
    hh = 0.5 * h
    s6 = h / 6.0
    om0, omm, ome, dom = w
    d = _with_friction(q, z, a0[0], a0[1], a0[2], a0[3], a0[4], a0[5], om0, dom, stick, sgn, inv_tc)
    # the sums of the RK4 combination, stage 1 first (weights 1, 2, 2, 1)
    sx, sy, su, sv = z.vx, z.vy, z.vu, z.vv
    sax, say, sau, sav = d[0], d[1], d[2], d[3]
    zs = z
    # stages 2-4 in one loop, so that the right-hand side is compiled once, not three times (its
    # inlined copies were most of the kernels' compile time)
    for st in range(3):
        zn = _advance(z, hh if st < 2 else h, zs, d)
        if rigid:
            zn = State(zn.x, zn.y, zn.vx, zn.vy, 0.0, 0.0, 0.0, 0.0)
        e = 0 if st < 2 else 2  # the middle of the step, then its end
        d = _accel(q, zn, f[2 + e], f[3 + e], f[8 + e], f[9 + e], omm if st < 2 else ome, dom, stick, sgn, inv_tc)
        g = 2.0 if st < 2 else 1.0
        sx += g * zn.vx
        sy += g * zn.vy
        su += g * zn.vu
        sv += g * zn.vv
        sax += g * d[0]
        say += g * d[1]
        sau += g * d[2]
        sav += g * d[3]
        zs = zn
    x = z.x + s6 * sx
    y = z.y + s6 * sy
    vx = z.vx + s6 * sax
    vy = z.vy + s6 * say
    if rigid:
        return State(x, y, vx, vy, 0.0, 0.0, 0.0, 0.0)
    return State(x, y, vx, vy, z.u + s6 * su, z.v + s6 * sv, z.vu + s6 * sau, z.vv + s6 * sav)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _step(q, z, f, w, sticking, vrel_prev, eta, h, inv_tc, rigid):
    """The step both kernels take: the friction mode from the start state (with rolling's
    velocity projection), then RK4 in that mode. Returns the start state as projected (what is
    stored and counted), the end state, R and contact at the start, and the mode memory
    (sticking, vrel)."""
    z0, ax0, ay0, ncx, ncy, r, fn, contact, stick, sgn, sticking, vrel = _mode(
        q, z, f[0], f[1], f[6], f[7], w[0], w[3], sticking, vrel_prev, eta, inv_tc)
    if rigid:
        z0 = State(z0.x, z0.y, z0.vx, z0.vy, 0.0, 0.0, 0.0, 0.0)
    z1 = _rk4(q, z0, (ax0, ay0, ncx, ncy, r, fn), f, w, stick, sgn, h, inv_tc, rigid)
    return z0, z1, r, contact, sticking, vrel


@njit(cache=True, inline="always")
def _store(row, tau, z, contact, sticking):
    """One stored sample: tau, rotor state, contact and rolling flags."""
    row[C_TAU] = tau
    row[C_X] = z.x
    row[C_Y] = z.y
    row[C_VX] = z.vx
    row[C_VY] = z.vy
    row[C_CONTACT] = 1.0 if contact else 0.0
    row[C_STICK] = 1.0 if (contact and sticking) else 0.0


@njit(cache=True, inline="always")
def _store_profile(row, tau, u, h, z0, z1, contact, sticking, om0, slope, theta, d_e):
    """One profile sample at ``tau``, a share ``u`` (0 <= u < 1) into the step of length h from
    z0 to z1 whose speed starts at om0 (slope dOmega/dtau) and whose angle turns by d_e from
    theta: at u = 0 the step's start as it is; between steps (dense output) the cubic Hermite
    interpolant of the position through both ends' positions and velocities, and its derivative
    (of the order of RK4's own local error, h^4)."""
    z = z0
    if u > 0.0:
        u2, u3 = u * u, u * u * u
        h00, h10, h01, h11 = 2.0 * u3 - 3.0 * u2 + 1.0, (u3 - 2.0 * u2 + u) * h, 3.0 * u2 - 2.0 * u3, (u3 - u2) * h
        d00, d10, d01, d11 = (6.0 * u2 - 6.0 * u) / h, 3.0 * u2 - 4.0 * u + 1.0, (6.0 * u - 6.0 * u2) / h, 3.0 * u2 - 2.0 * u
        z = State(h00 * z0.x + h10 * z0.vx + h01 * z1.x + h11 * z1.vx, h00 * z0.y + h10 * z0.vy + h01 * z1.y + h11 * z1.vy,
                  d00 * z0.x + d10 * z0.vx + d01 * z1.x + d11 * z1.vx, d00 * z0.y + d10 * z0.vy + d01 * z1.y + d11 * z1.vy,
                  0.0, 0.0, 0.0, 0.0)
    _store(row, tau, z, contact, sticking)
    row[C_OMEGA] = om0 + slope * u * h
    row[C_THETA] = (theta + u * d_e) % (2.0 * math.pi)


@njit(cache=True, inline="always")
def _finite(z):
    return math.isfinite(z.x) and math.isfinite(z.y) and math.isfinite(z.vx) and math.isfinite(z.vy)


@njit(cache=True)
def _window_stats(blocks, start, win):
    """Min, max and mean radius, contact fraction, whirl speed, stick fraction and mean
    Poincare-point increment of a window of periods."""
    out = np.zeros(7)
    out[0] = 1e300
    for j in range(start, start + win):
        out[0] = min(out[0], blocks[j, B_RMIN])
        out[1] = max(out[1], blocks[j, B_RMAX])
        out[2] += blocks[j, B_RMEAN] / win
        out[3] += blocks[j, B_CONTACT] / win
        out[4] += blocks[j, B_WHIRL] / win
        out[5] += blocks[j, B_STICK] / win
        if j > 0:
            d = max(abs(blocks[j, B_PX] - blocks[j - 1, B_PX]), abs(blocks[j, B_PY] - blocks[j - 1, B_PY]))
            out[6] += d / win
    return out


@njit(cache=True, fastmath=FASTMATH)
def _steady_status(blocks, k, win, R0, om, tol_p, tol_w):
    """The steady-state test after period k: STATUS_PERIODIC if the Poincare points agree over
    the last window (a period-1 orbit), STATUS_STATIONARY if three consecutive windows have the
    same statistics and the departure from periodicity is not growing, else -1."""
    scale = max(R0, blocks[k - 1, B_RMAX])
    vscale = scale * max(om, 1.0)
    dmax = 0.0
    for j in range(k - win, k):
        d = max(abs(blocks[j, B_PX] - blocks[j - 1, B_PX]), abs(blocks[j, B_PY] - blocks[j - 1, B_PY]))
        dv = max(abs(blocks[j, B_PVX] - blocks[j - 1, B_PVX]), abs(blocks[j, B_PVY] - blocks[j - 1, B_PVY]))
        d = max(d / scale, dv / vscale)
        if d > dmax:
            dmax = d
    if dmax < tol_p:
        return STATUS_PERIODIC
    ok = True
    # a departure that grows window after window (a slowly unstable orbit) is no steady state
    d_old = _window_stats(blocks, k - 3 * win, win)[6]
    d_mid = _window_stats(blocks, k - 2 * win, win)[6]
    d_new = _window_stats(blocks, k - win, win)[6]
    if d_new > 1.1 * d_mid and d_mid > 1.1 * d_old:
        ok = False
    for w in range(2):
        s_a = _window_stats(blocks, k - (w + 2) * win, win)
        s_b = _window_stats(blocks, k - (w + 1) * win, win)
        if abs(s_a[0] - s_b[0]) > tol_w * scale or abs(s_a[1] - s_b[1]) > tol_w * scale:
            ok = False
        if abs(s_a[2] - s_b[2]) > tol_w * scale:
            ok = False
        if abs(s_a[3] - s_b[3]) > 10.0 * tol_w:
            ok = False
        if abs(s_a[4] - s_b[4]) > tol_w * max(om, 1.0):
            ok = False
        if abs(s_a[5] - s_b[5]) > 10.0 * tol_w:
            ok = False
    return STATUS_STATIONARY if ok else -1


@njit(cache=True, fastmath=FASTMATH)
def run_steady(p, y0, s):
    """Integrate from ``y0`` at the constant speed p[P_OMEGA] until the steady state is certain,
    then record it.

    Returns ``(status, periods, samples, blocks)``:

    * ``periods``: forcing periods integrated before the record window (the transient);
    * ``samples``: (n, N_COLS) stored samples (tau, X, Y, X', Y', contact, stick);
    * ``blocks``: (periods + record, N_BLOCK) per-period statistics.
    """
    q = _unpack(p)
    om = p[P_OMEGA]
    h = s[S_H]
    n_per = int(s[S_STEPS_PER_PERIOD])
    every = int(s[S_SAMPLE_EVERY])
    min_per = int(s[S_MIN_PERIODS])
    max_per = int(s[S_MAX_PERIODS])
    win = int(s[S_WINDOW])
    n_rec = int(s[S_RECORD_PERIODS])
    eta = s[S_ETA] * (1.0 + om * q.Rd)
    r_div = s[S_R_DIVERGE]
    keep = s[S_KEEP_TRANSIENT] > 0.5
    inv_tc = 1.0 / (2.0 * h)
    w = (om, om, om, 0.0)

    per_samples = n_per // every
    cap_samples = ((max_per + n_rec) if keep else n_rec) * per_samples + 1
    samples = np.empty((cap_samples, N_COLS))
    blocks = np.zeros((max_per + n_rec, N_BLOCK))

    # the unbalance force om^2 e^{i theta} and a shaft-locked force (b1c + i b1s) e^{i theta} (a bow)
    amp = om * om + p[P_B1C]
    b1s = p[P_B1S]
    bow = b1s != 0.0
    ch = math.cos(0.5 * om * h)
    sh = math.sin(0.5 * om * h)

    z = State(y0[0], y0[1], y0[2], y0[3], 0.0, 0.0, 0.0, 0.0)
    mounted = q.inv_mr > 0.0
    sticking = False
    vrel_prev = 0.0
    n_s = 0
    status = STATUS_CAP
    recording = False
    rec_start = 0
    k = 0  # period index
    while True:
        c = 1.0
        sn = 0.0
        rmin = 1e300
        rmax = 0.0
        rsum = 0.0
        ncont = 0
        nstick = 0
        wsum = 0.0
        for i in range(n_per):
            # forcing at the start, middle and end of the step (phasor recurrence)
            cm = c * ch - sn * sh
            sm = sn * ch + c * sh
            ce = cm * ch - sm * sh
            se = sm * ch + cm * sh
            if bow:
                f = (amp * c - b1s * sn, amp * sn + b1s * c, amp * cm - b1s * sm, amp * sm + b1s * cm,
                     amp * ce - b1s * se, amp * se + b1s * ce, c, sn, cm, sm, ce, se)
            else:
                f = (amp * c, amp * sn, amp * cm, amp * sm, amp * ce, amp * se, c, sn, cm, sm, ce, se)
            if mounted:
                z0, z, r, contact, sticking, vrel_prev = _step(q, z, f, w, sticking, vrel_prev, eta, h, inv_tc,
                                                               False)
            else:  # rigid stator: literal zeros, so the stator terms fold away in the hot loop
                z0, z, r, contact, sticking, vrel_prev = _step(
                    q, State(z.x, z.y, z.vx, z.vy, 0.0, 0.0, 0.0, 0.0), f, w, sticking, vrel_prev, eta, h, inv_tc,
                    True)
            # statistics at the step start
            if r < rmin:
                rmin = r
            if r > rmax:
                rmax = r
            rsum += r
            if contact:
                ncont += 1
                if sticking:
                    nstick += 1
            if r > 1e-150:
                wsum += (z0.x * z0.vy - z0.y * z0.vx) / (r * r)
            if (keep or recording) and i % every == 0 and n_s < cap_samples:
                _store(samples[n_s], (k * n_per + i) * h, z0, contact, sticking)
                n_s += 1
            c = ce
            sn = se
        # end of period k
        b = blocks[k]
        b[B_RMIN] = rmin
        b[B_RMAX] = rmax
        b[B_RMEAN] = rsum / n_per
        b[B_CONTACT] = ncont / n_per
        b[B_WHIRL] = wsum / n_per
        b[B_STICK] = nstick / ncont if ncont > 0 else 0.0
        b[B_PX] = z.x
        b[B_PY] = z.y
        b[B_PVX] = z.vx
        b[B_PVY] = z.vy
        k += 1
        if not _finite(z) or z.x * z.x + z.y * z.y > r_div * r_div:
            status = STATUS_DIVERGED
            break
        if recording:
            if k - rec_start >= n_rec:
                break
            continue
        done = False
        if k >= min_per and k >= 3 * win + 1:
            st = _steady_status(blocks, k, win, q.R0, om, s[S_TOL_PERIODIC], s[S_TOL_WINDOW])
            if st >= 0:
                status = st
                done = True
        if not done and k >= max_per:
            status = STATUS_CAP
            done = True
        if done:
            recording = True
            rec_start = k
            if not keep:
                n_s = 0
    return status, rec_start, samples[:n_s], blocks[:k]


RESYNC = 64  # steps between exact cos/sin of the shaft angle in the profile kernel


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _rotate(c, s, d):
    """(c, s) turned by the small angle d (|d| < 0.3 rad): cos and sin of d from their series to
    d^9, which is exact to round-off there (the next term is below 1e-16 d)."""
    d2 = d * d
    cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0 - d2 * (1.0 / 40320.0))))
    sd = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0 - d2 * (1.0 / 362880.0)))))
    return c * cd - s * sd, s * cd + c * sd


@njit(cache=True)
def profile_rows(s, prof_tau):
    """The sample rows a run of :func:`run_profile` over ``prof_tau`` with settings ``s`` can write."""
    h = s[S_H]
    n_steps = int(math.ceil((prof_tau[-1] - prof_tau[0]) / h))
    if s[S_SAMPLE_DT] > 0.0:
        return int(n_steps * h / s[S_SAMPLE_DT]) + 2
    return n_steps // int(s[S_SAMPLE_EVERY]) + 2


def writable(a: np.ndarray) -> np.ndarray:
    """``a``, or a copy of it where it is read-only: numba compiles a kernel once more for each
    read-only argument, and the arrays a process pool hands its workers (joblib's memory maps, a
    spread stage's shared files: diagnose.spread) are read-only. On a cold cache that second
    compilation of the profile kernel took 48 s of a first diagnosis (119 s against 35 s warm)."""
    return a if a.flags.writeable else np.array(a)


def run_profile(p, y0, s, prof_tau, prof_om, theta0, prof_theta):
    """Integrate through a piecewise-linear speed profile Omega(tau) with the state carried along.

    The unbalance force follows the shaft angle, including the tangential part of an angular
    acceleration: F = Omega^2 e^{i theta} - i Omega' e^{i theta}. The angle is the accumulated
    theta = theta0 + int Omega dtau, or, where ``prof_theta`` gives it at every breakpoint of the
    profile (a recording's keyphasor angle at its samples), that angle, linear between breakpoints
    and shifted to start at ``theta0``: a speed column's small errors then cannot drift the phase.
    An empty ``prof_theta`` integrates the speed. Uses S_H, S_SAMPLE_EVERY, S_SAMPLE_DT, S_ETA and
    S_R_DIVERGE of ``s``: samples every S_SAMPLE_EVERY steps, or with S_SAMPLE_DT > 0 at that
    spacing from the start, between the steps (dense output: the cubic Hermite interpolant of
    the position through the step's end states, its derivative for the velocity), so that the
    step is what the physics needs whatever the sample rate. ``theta0`` is the shaft angle at the start (to continue a run). ``y0``: the rotor's
    (X, Y, X', Y'), or with a mounted stator's (U, V, U', V') after it (else the stator starts at
    rest). Returns ``(status, samples, y_end, theta_end)``, ``y_end`` all eight states; samples
    have N_COLS_PROFILE columns (tau, X, Y, X', Y', contact,
    stick, Omega, theta mod 2 pi).
    """
    # (a Python function around the compiled one: compiled together, LLVM had reordered the
    # fast-math arithmetic of a run into a fresh array, and its samples differed in the last bits)
    samples = np.empty((profile_rows(s, prof_tau), N_COLS_PROFILE))
    status, n_s, y_end, theta_end = run_profile_into(samples, p, y0, s, prof_tau, prof_om, theta0, prof_theta)
    return status, samples[:n_s], y_end, theta_end


@njit(cache=True, fastmath=FASTMATH)
def run_profile_into(samples, p, y0, s, prof_tau, prof_om, theta0, prof_theta):
    """:func:`run_profile` writing its samples into the rows of ``samples`` (at most as many as it
    has: :func:`profile_rows` says how many the run needs), a buffer kept between runs: a recording's
    samples (a million at 25.6 kHz) are then neither allocated nor copied at every simulation.
    Returns ``(status, rows written, y_end, theta_end)``."""
    if samples.shape[0] < profile_rows(s, prof_tau):
        raise ValueError("run_profile_into: fewer sample rows than profile_rows asks for")
    follow = len(prof_theta) == len(prof_tau)
    shift = theta0 - prof_theta[0] if follow else 0.0
    q = _unpack(p)
    b1c, b1s = p[P_B1C], p[P_B1S]  # a shaft-locked force (b1c + i b1s) e^{i theta}
    h = s[S_H]
    every = int(s[S_SAMPLE_EVERY])
    eta_rel = s[S_ETA]
    r_div = s[S_R_DIVERGE]
    inv_tc = 1.0 / (2.0 * h)
    n_steps = int(math.ceil((prof_tau[-1] - prof_tau[0]) / h))
    dense_dt = s[S_SAMPLE_DT]
    dense = dense_dt > 0.0
    t_next = prof_tau[0]
    if len(y0) >= 8:  # a mounted stator's state carried on (a continued run, a shooting map)
        z = State(y0[0], y0[1], y0[2], y0[3], y0[4], y0[5], y0[6], y0[7])
    else:
        z = State(y0[0], y0[1], y0[2], y0[3], 0.0, 0.0, 0.0, 0.0)
    mounted = q.inv_mr > 0.0
    sticking = False
    vrel_prev = 0.0
    theta = theta0
    c0, s0 = math.cos(theta), math.sin(theta)
    seg = 0
    n_s = 0
    status = STATUS_STATIONARY
    tau = prof_tau[0]
    for i in range(n_steps):
        while seg < len(prof_tau) - 2 and tau >= prof_tau[seg + 1]:
            seg += 1
        t0, t1 = prof_tau[seg], prof_tau[seg + 1]
        slope = (prof_om[seg + 1] - prof_om[seg]) / (t1 - t0)
        om0 = prof_om[seg] + slope * (tau - t0)
        omm = om0 + 0.5 * h * slope
        ome = om0 + h * slope
        if follow:
            w_th = (prof_theta[seg + 1] - prof_theta[seg]) / (t1 - t0)
            d_m = 0.5 * h * w_th
            d_e = h * w_th
            if i % RESYNC == 0:  # the angle itself, not its accumulated increments, now and then
                theta = prof_theta[seg] + w_th * (tau - t0) + shift
        else:
            d_m = 0.25 * h * (om0 + omm)
            d_e = 0.5 * h * (om0 + ome)
        th_e = theta + d_e
        if i % RESYNC == 0:  # the phasor from the angle itself, now and then
            c0, s0 = math.cos(theta), math.sin(theta)
        cm, sm = _rotate(c0, s0, d_m)
        ce, se = _rotate(c0, s0, d_e)
        a0, am, ae = om0 * om0 + b1c, omm * omm + b1c, ome * ome + b1c
        f = (a0 * c0 + (slope - b1s) * s0, a0 * s0 - (slope - b1s) * c0,
             am * cm + (slope - b1s) * sm, am * sm - (slope - b1s) * cm,
             ae * ce + (slope - b1s) * se, ae * se - (slope - b1s) * ce, c0, s0, cm, sm, ce, se)
        eta = eta_rel * (1.0 + abs(om0) * q.Rd)
        w = (om0, omm, ome, slope)
        if mounted:
            z0, z, r, contact, sticking, vrel_prev = _step(q, z, f, w, sticking, vrel_prev, eta, h, inv_tc, False)
        else:
            z0, z, r, contact, sticking, vrel_prev = _step(
                q, State(z.x, z.y, z.vx, z.vy, 0.0, 0.0, 0.0, 0.0), f, w, sticking, vrel_prev, eta, h, inv_tc, True)
        if dense:
            while t_next < tau + h and n_s < samples.shape[0]:
                _store_profile(samples[n_s], t_next, (t_next - tau) / h, h, z0, z, contact, sticking, om0, slope, theta, d_e)
                n_s += 1
                t_next = prof_tau[0] + n_s * dense_dt
        elif i % every == 0:  # (the rows profile_rows counts)
            _store_profile(samples[n_s], tau, 0.0, h, z0, z, contact, sticking, om0, slope, theta, d_e)
            n_s += 1
        theta = th_e
        c0, s0 = ce, se
        tau += h
        if i % 256 == 0:
            if not _finite(z) or z.x * z.x + z.y * z.y > r_div * r_div:
                status = STATUS_DIVERGED
                break
    y_end = np.array([z.x, z.y, z.vx, z.vy, z.u, z.v, z.vu, z.vv])
    return status, n_s, y_end, theta % (2.0 * math.pi)


@njit(cache=True, fastmath=FASTMATH)
def acceleration(p, state, fx, fy, om, stick, sgn, theta=0.0):
    """The right-hand side at one rotor state (x, y, vx, vy) with a rigid stator: the rotor's
    acceleration (ax, ay) under the unbalance force (fx, fy) in the given friction mode, at the
    unbalance's angle ``theta`` (rad). For tests against closed-form states and Jacobians."""
    q = _unpack(p)
    z = State(state[0], state[1], state[2], state[3], 0.0, 0.0, 0.0, 0.0)
    a = _accel(q, z, fx, fy, math.cos(theta), math.sin(theta), om, 0.0, stick, sgn, 1.0)
    return a[0], a[1]

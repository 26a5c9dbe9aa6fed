"""An independent rig simulator, for blind studies and tests of the diagnosis: Eq. (1) of the paper
in SI units, written apart from rubsweep's kernel and integrated with scipy's solve_ivp (RK45),
friction regularised finely (tanh(vrel / eps), eps = 1 mm/s) instead of the kernel's switch model,
started from rest, with the shaft angle integrated as a state. Recordings come out as a rig's
probes give them: t (s), x, y (m, Gaussian noise), speed (rad/s), a 0/1 keyphasor.

Besides the nominal rig it knows the catalogue effects that need no second body: side_load,
stator_offset, anisotropic_support, contact_damping, stribeck_friction (dynamic), probe_runout and
probe_clipping (the measuring chain). The stator mount is left to the kernel.

Only numpy, scipy and the rig's numbers are used here: none of rubsweep's code.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from scipy.integrate import solve_ivp

EPS_FRICTION = 1e-3  # m/s: width of the regularised sgn(vrel)
DYNAMIC = {"side_load", "stator_offset", "anisotropic_support", "contact_damping", "stribeck_friction"}
MEASUREMENT = {"probe_runout", "probe_clipping"}


def stepped_plan_si(omega0: float, speeds=(0.2, 0.3, 0.4, 0.5, 0.55, 0.6, 0.65, 0.85),
                    holds=(0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 2.0), ramp_s: float = 0.05):
    """A stepped test plan: (t, speed) breakpoints in s and rad/s (speeds as multiples of omega0)."""
    t, w = [0.0], [speeds[0] * omega0]
    for k, (s, hold) in enumerate(zip(speeds, holds)):
        if k:
            t.append(t[-1] + ramp_s)
            w.append(s * omega0)
        t.append(t[-1] + hold)
        w.append(s * omega0)
    return np.array(t), np.array(w)


def run_up_si(w_from: float, w_to: float, duration_s: float):
    return np.array([0.0, duration_s]), np.array([w_from, w_to])


class Rig:
    """SI parameters: m (kg), ks (N/m; ks_x, ks_y for anisotropy), kb (N/m), c (N s/m), e, r0, rd (m),
    mu, phase (rad), and the effects' parameters."""

    def __init__(self, m, ks, kb, c, e, r0, rd, mu, phase=0.0, effects=None):
        self.m, self.kb, self.c, self.e, self.r0, self.rd, self.mu, self.phase = m, kb, c, e, r0, rd, mu, phase
        self.ks_x = self.ks_y = ks
        self.fx = self.fy = 0.0
        self.sx = self.sy = 0.0
        self.cc = 0.0
        self.mu_s, self.v_s = mu, 0.0
        self.runout = None
        self.clip = None
        self.bore = None  # (order, amplitude, angle rad): a bore that is not round
        self.deadband = None  # (gap m, stiffness N/m): a support with a clearance of its own
        for name, p in (effects or {}).items():
            if name == "side_load":
                a = math.radians(p["angle_deg"])
                self.fx, self.fy = p["force_N"] * math.cos(a), p["force_N"] * math.sin(a)
            elif name == "stator_offset":
                self.sx, self.sy = p["dx_m"], p["dy_m"]
            elif name == "anisotropic_support":
                self.ks_x, self.ks_y = p["ks_x_N_per_m"], p["ks_y_N_per_m"]
            elif name == "contact_damping":
                self.cc = p["damping_Ns_per_m"]
            elif name == "stribeck_friction":
                self.mu, self.mu_s, self.v_s = p["mu_kinetic"], p["mu_static"], p["v_stribeck_m_per_s"]
            elif name == "probe_runout":
                self.runout = (p["amplitude_m"], math.radians(p["phase_deg"]))
            elif name == "probe_clipping":
                self.clip = p["limit_m"]
            elif name == "bore_harmonic":  # outside the kernel: the clearance r0 (1 + a cos(k (psi - psi_k)))
                self.bore = (int(p["order"]), p["amplitude"], math.radians(p["angle_deg"]))
            elif name == "support_deadband":  # outside the library: -k2 (|r| - g) r / |r| beyond |r| = g
                self.deadband = (p["gap_m"], p["stiffness_N_per_m"])
            else:
                raise ValueError(f"rigsim does not know the effect {name!r}")

    def friction(self, v: float) -> float:
        if self.v_s > 0:
            return self.mu + (self.mu_s - self.mu) * math.exp(-abs(v) / self.v_s)
        return self.mu

    def rhs(self, t, s, prof_t, prof_w):
        # Python floats and a bisection on lists: the same IEEE arithmetic as on numpy's scalars, in
        # a third of the time (a 6 s recording is 180,000 calls)
        x, y, vx, vy, th = s.tolist()
        k = min(max(bisect.bisect_right(prof_t, t) - 1, 0), len(prof_t) - 2)
        dw = (prof_w[k + 1] - prof_w[k]) / (prof_t[k + 1] - prof_t[k])
        w = prof_w[k] + dw * (t - prof_t[k])
        a = th + self.phase
        ca, sa = math.cos(a), math.sin(a)
        me = self.m * self.e
        fx = me * (w * w * ca + dw * sa) - self.c * vx - self.ks_x * x + self.fx
        fy = me * (w * w * sa - dw * ca) - self.c * vy - self.ks_y * y + self.fy
        if self.deadband is not None:
            g, k2 = self.deadband
            rr = math.hypot(x, y)
            if rr > g:
                fx -= k2 * (rr - g) * x / rr
                fy -= k2 * (rr - g) * y / rr
        dx, dy = x - self.sx, y - self.sy
        r = math.hypot(dx, dy)
        r0 = self.r0
        if self.bore is not None:
            k, amp, ang = self.bore
            r0 = self.r0 * (1.0 + amp * math.cos(k * (math.atan2(dy, dx) - ang)))
        if r > r0:
            nx, ny = dx / r, dy / r
            pen = r - r0
            vr = vx * nx + vy * ny
            fn = self.kb * pen + self.cc * vr
            vrel = w * self.rd + (dx * vy - dy * vx) / r
            ft = -self.friction(vrel) * self.kb * pen * math.tanh(vrel / EPS_FRICTION)
            fx += -fn * nx - ft * ny
            fy += -fn * ny + ft * nx
        return [vx, vy, fx / self.m, fy / self.m, w]


def record(rig: Rig, prof_t, prof_w, *, fs_hz: float = 10_000.0, noise_m: float = 1e-6, seed: int = 0,
           rtol: float = 1e-8):
    """A recording from rest: dict of t, x, y, speed, keyphasor (SI)."""
    prof_t = np.asarray(prof_t, float)
    prof_w = np.asarray(prof_w, float)
    n = int(math.floor(prof_t[-1] * fs_hz)) + 1
    t = np.arange(n) / fs_hz
    sol = solve_ivp(rig.rhs, (0.0, t[-1]), [0.0, 0.0, 0.0, 0.0, 0.0], method="RK45", t_eval=t, rtol=rtol,
                    atol=[1e-12, 1e-12, 1e-9, 1e-9, 1e-9], max_step=2e-4, args=(prof_t.tolist(), prof_w.tolist()))
    if sol.status != 0:
        raise RuntimeError(sol.message)
    x, y, th = sol.y[0], sol.y[1], sol.y[4]
    rng = np.random.default_rng(seed)
    x = x + rng.normal(0.0, noise_m, n)
    y = y + rng.normal(0.0, noise_m, n)
    if rig.runout is not None:
        amp, ph = rig.runout
        x = x + amp * np.cos(th + ph)
        y = y + amp * np.sin(th + ph)
    if rig.clip is not None:
        x, y = np.clip(x, -rig.clip, rig.clip), np.clip(y, -rig.clip, rig.clip)
    turns = np.floor(th / (2 * math.pi))
    key = np.zeros(n)
    key[1:] = turns[1:] > turns[:-1]
    return {"t": t, "x": x, "y": y, "speed": np.interp(t, prof_t, prof_w), "keyphasor": key}


def from_config_rig(r, effects=None) -> Rig:
    """A rigsim Rig from a rubsweep config's [rig] (its numbers only)."""
    c = 2.0 * r.zeta * math.sqrt(r.kb_N_per_m * r.mass_kg)
    return Rig(r.mass_kg, r.ks_N_per_m, r.kb_N_per_m, c, r.eccentricity_m, r.clearance_m, r.contact_radius_m,
               r.mu if r.mu is not None else 0.12, math.radians(r.unbalance_phase_deg), effects)

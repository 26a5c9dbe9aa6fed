"""Rig parameters from drawings and measurements, as in Section 4.1 of the paper (Eqs. 5-13).

Input (SI): the keys of the paper's ``[table1]`` (shaft length, stator and disk positions, shaft
radius and Young's modulus, masses, unbalance, clearance, disk radius) and of ``[identification]``
(the measured natural frequencies omega_s0 of the rotor alone and omega_b0 with continuous
contact). Every value is reported with its equation; where a reference value is given (the
paper's ``[table2]``) the difference is reported too, never hidden.

Reading of Eq. 7 (garbled in the text version of the paper): ks1 = 3 pi E r^4 / (4 [l2^3 - (l2 -
l1)^3]), ks2 = 3 pi E r^4 / (4 (l2 - l1)^3), ks3 = 3 pi E r^4 / (4 (l - l2)^3). Then ks1 and ks2 in
series give 3EI/l2^3 exactly, whatever the stator position, and Eq. 9 is the stiffness of two
cantilevers meeting at the disk: 48 EI / l^3 for a disk at mid-span (tested).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError

RPM = 60.0 / (2.0 * math.pi)

TABLE1_KEYS = {
    "rotor_length_m": "l", "stator_position_m": "l1", "disk_position_m": "l2", "shaft_radius_m": "r_shaft",
    "disk_radius_m": "r_d", "clearance_m": "r0", "shaft_mass_kg": "m_shaft", "disk_mass_kg": "m_d",
    "stator_mass_kg": "m_b", "shaft_youngs_modulus_Pa": "E", "unbalance_mass_kg": "m_u",
    "unbalance_radius_m": "l_e",
}


@dataclass
class Value:
    name: str
    value: float
    unit: str
    source: str  # the equation or "measured" / "given"
    reference: float | None = None  # the paper's (or user's) value to compare with

    @property
    def difference(self) -> float | None:
        if self.reference is None or self.reference == 0:
            return None
        return self.value / self.reference - 1.0


@dataclass
class StiffnessResult:
    values: list[Value] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    rig: dict = field(default_factory=dict)
    config_text: str = ""  # a config (TOML) for `rubsweep map`, set by rubsweep.identify_stiffness

    def get(self, name: str) -> float:
        return next(v.value for v in self.values if v.name == name)


def read_rig_description(path: str | Path) -> tuple[dict, dict, dict]:
    """[table1], [identification] and (optional) reference [table2] of a rig description TOML."""
    from .config import read_toml

    p = Path(path)
    data = read_toml(p)
    t1 = data.get("table1")
    if not isinstance(t1, dict):
        raise InputError("needs a [table1] table with the rig's geometry and masses", p)
    ident = data.get("identification", {})
    ref = data.get("table2", {})
    out1 = {}
    for key in TABLE1_KEYS:
        if key not in t1:
            raise InputError("is required (Eqs. 5-13 need it)", p, f"[table1] {key}")
        out1[key] = _positive(t1[key], p, f"[table1] {key}")
    unknown = sorted(set(t1) - set(TABLE1_KEYS))
    if unknown:
        raise InputError(f"unknown key {unknown[0]!r}", p, "[table1]")
    outi = {}
    for key in ("omega_s0_measured_rad_per_s", "omega_b0_measured_rad_per_s"):
        if key not in ident:
            raise InputError("is required (the measured natural frequency)", p, f"[identification] {key}")
        outi[key] = _positive(ident[key], p, f"[identification] {key}")
    for key in ("cs_Ns_per_m", "zeta", "mu"):
        if key in ident:
            outi[key] = _positive(ident[key], p, f"[identification] {key}", allow_zero=True)
    for key in ("cs_Ns_per_m", "zeta", "mu"):
        if key not in outi and key in ref:
            outi[key] = _positive(ref[key], p, f"[table2] {key}", allow_zero=True)
    l, l1, l2 = out1["rotor_length_m"], out1["stator_position_m"], out1["disk_position_m"]
    if not 0 < l1 < l2 < l:
        raise InputError(f"needs 0 < stator position < disk position < rotor length (got {l1}, {l2}, {l})", p, "[table1]")
    refv = {k: float(v) for k, v in ref.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
    return out1, outi, refv


def _positive(v, path, key, allow_zero=False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise InputError(f"must be a finite number (got {v!r})", path, key)
    if float(v) < 0 or (float(v) == 0 and not allow_zero):
        raise InputError(f"must be > 0 (got {v!r})", path, key)
    return float(v)


def section_stiffness(E: float, r: float, l: float, l1: float, l2: float) -> tuple[float, float, float]:
    """Eq. 7: the three shaft-section stiffnesses ks1, ks2, ks3 (N/m)."""
    c = 3.0 * math.pi * E * r**4 / 4.0
    return c / (l2**3 - (l2 - l1) ** 3), c / (l2 - l1) ** 3, c / (l - l2) ** 3


def equivalent_stiffness(k1: float, k2: float, k3: float) -> float:
    """Eq. 9 without the mass: k1, k2 in series, parallel to k3."""
    return (k1 * k3 + k2 * k3 + k1 * k2) / (k1 + k2)


def bearing_stiffness(ms: float, ws0: float, k1: float, k2: float, k3: float) -> float:
    """Eq. 12: the positive root k_e of a2 ke^2 + a1 ke + ms ws0^2 k1 k2 k3 = 0 (N/m)."""
    K = ms * ws0**2
    a1 = K * (k1 * k3 + k1 * k2 + k2 * k3) - 2.0 * k1 * k2 * k3
    a2 = (k1 + k2) * (K - k3) - k1 * k2
    roots = np.roots([a2, a1, K * k1 * k2 * k3])
    pos = [float(x.real) for x in roots if abs(x.imag) < 1e-9 * abs(x) and x.real > 0]
    if len(pos) != 1:
        raise InputError(f"Eq. 12 has {len(pos)} positive roots for k_e (measured omega_s0 = {ws0:g} rad/s); "
                         "the shaft alone is softer than the measurement says", key="[identification] omega_s0_measured_rad_per_s")
    return pos[0]


def series(k: float, ke: float) -> float:
    return k * ke / (k + ke)


def coupled_frequency(ms: float, mb: float, kr1: float, kr2: float, kr3: float, kb: float) -> float:
    """Eq. 13: lowest natural frequency of the rotor with the stator (mass mb, stiffness kb) in contact."""
    a = (kr2 + kr3) / (2.0 * ms) + (kr1 + kr2 + kb) / (2.0 * mb)
    b = ((kr2 + kr3) / (2.0 * ms) - (kr1 + kr2 + kb) / (2.0 * mb)) ** 2 + kr2**2 / (ms * mb)
    return math.sqrt(a - math.sqrt(b))


def stator_stiffness(ms, mb, kr1, kr2, kr3, wb0: float) -> float:
    """kb such that Eq. 13 gives the measured omega_b0 (Eq. 13 solved for kb)."""
    from scipy.optimize import brentq

    lo, hi = 1e-6, 1e12
    f = lambda kb: coupled_frequency(ms, mb, kr1, kr2, kr3, kb) - wb0  # noqa: E731  increasing in kb
    if f(lo) > 0 or f(hi) < 0:
        raise InputError(f"no stator stiffness gives omega_b0 = {wb0:g} rad/s in Eq. 13 (reachable: "
                         f"{coupled_frequency(ms, mb, kr1, kr2, kr3, lo):.4g} .. {coupled_frequency(ms, mb, kr1, kr2, kr3, hi):.4g})",
                         key="[identification] omega_b0_measured_rad_per_s")
    return float(brentq(f, lo, hi, xtol=1e-6, rtol=1e-12))


def identify_stiffness(t1: dict, ident: dict, ref: dict | None = None) -> StiffnessResult:
    """Eqs. 5-13: equivalent mass, eccentricity, section, bearing and stator stiffness, the model."""
    ref = ref or {}
    res = StiffnessResult()
    V = res.values
    l, l1, l2 = t1["rotor_length_m"], t1["stator_position_m"], t1["disk_position_m"]
    ms = t1["disk_mass_kg"] + 17.0 / 35.0 * t1["shaft_mass_kg"]
    m_ref = ref["kb_N_per_m"] / ref["omega0_rad_per_s"] ** 2 if "kb_N_per_m" in ref and "omega0_rad_per_s" in ref else None
    V.append(Value("ms", ms, "kg", "Eq. 5: md + 17/35 m_shaft", m_ref))
    e = t1["unbalance_mass_kg"] * t1["unbalance_radius_m"] / ms
    V.append(Value("e", e, "m", "Eq. 6: m_u l_e / ms", ref.get("e_m")))
    k1, k2, k3 = section_stiffness(t1["shaft_youngs_modulus_Pa"], t1["shaft_radius_m"], l, l1, l2)
    V += [Value("ks1", k1, "N/m", "Eq. 7"), Value("ks2", k2, "N/m", "Eq. 7"), Value("ks3", k3, "N/m", "Eq. 7")]
    ws0_th = math.sqrt(equivalent_stiffness(k1, k2, k3) / ms)
    V.append(Value("omega_s0_theory", ws0_th * RPM, "RPM", "Eq. 9", 3198.0 if ref else None))
    ws0 = ident["omega_s0_measured_rad_per_s"]
    wb0 = ident["omega_b0_measured_rad_per_s"]
    V.append(Value("omega_s0_measured", ws0, "rad/s", "measured (Fig. 5)"))
    ks = ms * ws0**2
    V.append(Value("ks", ks, "N/m", "Eq. 10: ms omega_s0^2", ref.get("ks_N_per_m")))
    ke = bearing_stiffness(ms, ws0, k1, k2, k3)
    V.append(Value("ke", ke, "N/m", "Eq. 12 (positive root)"))
    kse1, kse2, kse3 = series(k1, ke), k2, series(k3, ke)
    V += [Value("kse1", kse1, "N/m", "Eq. 10: ks1 ke/(ks1+ke)"), Value("kse2", kse2, "N/m", "Eq. 10: ks2"),
          Value("kse3", kse3, "N/m", "Eq. 10: ks3 ke/(ks3+ke)")]
    V.append(Value("omega_s0_check", math.sqrt(equivalent_stiffness(kse1, kse2, kse3) / ms), "rad/s",
                   "Eq. 11 with ke (equals the measurement)", ws0))
    mb = t1["stator_mass_kg"]
    kb = stator_stiffness(ms, mb, kse1, kse2, kse3, wb0)
    V.append(Value("omega_b0_measured", wb0, "rad/s", "measured (Fig. 6)"))
    V.append(Value("kb", kb, "N/m", "Eq. 13 solved for kb at the measured omega_b0", ref.get("kb_N_per_m")))
    if "kb_N_per_m" in ref:
        V.append(Value("omega_b0_with_reference_kb", coupled_frequency(ms, mb, kse1, kse2, kse3, ref["kb_N_per_m"]),
                       "rad/s", "Eq. 13 with the reference kb", wb0))
    w0 = math.sqrt(kb / ms)
    V.append(Value("omega0", w0, "rad/s", "sqrt(kb / ms)", ref.get("omega0_rad_per_s")))
    zeta_cs = ident["cs_Ns_per_m"] / (2.0 * math.sqrt(kb * ms)) if "cs_Ns_per_m" in ident else None
    if "zeta" in ident:
        zeta = ident["zeta"]
        if zeta_cs is not None:
            V.append(Value("zeta_from_cs", zeta_cs, "-", "2 zeta = cs / sqrt(kb ms)", zeta))
            if abs(zeta_cs / zeta - 1) > 0.05:
                res.notes.append(
                    f"damping: cs = {ident['cs_Ns_per_m']:g} Ns/m gives zeta = {zeta_cs:.4g}, not the given {zeta:g}; "
                    f"rubsweep keeps zeta = {zeta:g} (the value the simulations use; a free-decay cs of the shaft "
                    "alone need not be the damping of the coupled system)")
    elif zeta_cs is not None:
        zeta = zeta_cs
        V.append(Value("zeta", zeta, "-", "2 zeta = cs / sqrt(kb ms)"))
    else:
        raise InputError("needs zeta or cs_Ns_per_m in [identification] (or [table2])", key="[identification] zeta")
    r0, rd = t1["clearance_m"], t1["disk_radius_m"]
    for name, val, unit, src, key in (("beta", ks / kb, "-", "ks / kb", "beta"), ("R0", r0 / e, "-", "r0 / e", "R0"),
                                       ("Rd", rd / e, "-", "rd / e", "Rd")):
        V.append(Value(name, val, unit, src, ref.get(key)))
    V.append(Value("zeta", zeta, "-", "kept", ref.get("zeta")))
    for v in V:
        d = v.difference
        if d is not None and abs(d) > 0.01 and v.source != "kept":
            res.notes.append(f"{v.name}: {v.source} gives {v.value:.6g} {v.unit}; the reference says "
                             f"{v.reference:.6g} ({100 * d:+.1f}%)")
    mu = ident.get("mu", ref.get("mu", 0.12))
    res.rig = {"mass_kg": ms, "ks_N_per_m": ks, "kb_N_per_m": kb, "zeta": zeta, "eccentricity_m": e,
               "clearance_m": r0, "contact_radius_m": rd, "mu": mu}
    return res


def rig_toml(res: StiffnessResult, source: str) -> str:
    """The identified rig as a config that ``rubsweep map`` accepts (with the paper's grid)."""
    from .config import PAPER_SWEEP, toml_text

    r = res.rig
    beta, R0, Rd = r["ks_N_per_m"] / r["kb_N_per_m"], r["clearance_m"] / r["eccentricity_m"], r["contact_radius_m"] / r["eccentricity_m"]
    header = [f"identified by `rubsweep identify stiffness {source}` (Eqs. 5-13 of Wang, Li & Liu 2025)"]
    header += [f"note: {n}" for n in res.notes]
    return toml_text({"rig": r, "model": {"zeta": r["zeta"], "beta": beta, "R0": R0, "Rd": Rd, "mu": r["mu"]},
                      "sweep": PAPER_SWEEP}, header, {"model": "follows from [rig]"})


# ---------------------------------------------------------------------------------------
# friction from a recording (Section 4.2, Eqs. 14-18, with every contact sample)

MIN_SAMPLES_PER_REV = 20
CUTOFF_HARMONICS = 4.0  # low-pass of the displacements at this multiple of the fastest frequency
SLIDING = 0.05  # a sample slides when |vrel| > this share of the surface speed


@dataclass
class FrictionResult:
    mu: float
    ci: tuple[float, float]  # 95% block-bootstrap interval
    samples: int  # sliding contact samples used
    normal_force_ratio: float  # identified Fn / (kb (r - r0)): 1 when the contact model holds
    curve: list[dict]  # mu against sliding speed: bins of |vrel|
    paper_four_point: float | None  # the paper's estimate from the contact angles 0, 90, 180, 270 deg
    units: str
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"mu": self.mu, "ci95": list(self.ci), "samples": self.samples,
                "normal_force_ratio": self.normal_force_ratio, "mu_vs_sliding_speed": self.curve,
                "paper_four_point": self.paper_four_point, "units": self.units, "notes": self.notes}


def _discrete(m: float, c: float, k: float, ts: float):
    """Eq. 16: Ad = exp(A ts) and the force column of Id = A^-1 (Ad - I) for one axis."""
    from scipy.linalg import expm

    A = np.array([[0.0, 1.0], [-k / m, -c / m]])
    Ad = expm(A * ts)
    Id = np.linalg.solve(A, Ad - np.eye(2))
    return Ad, Id[:, 1]


def _mechanics(run, config):
    """(m, c, k, kb, e, r0, rd) in the file's units."""
    if run.units == "dimensionless":
        md = run.meta["model"]
        return 1.0, 2.0 * float(md["zeta"]), float(md["beta"]), 1.0, 1.0, float(md["R0"]), float(md["Rd"])
    if config is None or config.rig is None:
        raise InputError("an SI recording needs --config with a [rig] (mass, stiffness, damping, clearance)", run.path)
    r = config.rig
    return (r.mass_kg, 2.0 * r.zeta * math.sqrt(r.kb_N_per_m * r.mass_kg), r.ks_N_per_m, r.kb_N_per_m,
            r.eccentricity_m, r.clearance_m, r.contact_radius_m)


KEYPHASOR_SMOOTH = 25  # marks either side over which a drifting speed column is re-anchored on the keyphasor


def unbalance_angle(run, phase_deg: float = 0.0) -> tuple[np.ndarray, str]:
    """The unbalance angle at each sample: a theta column (a run's shaft angle, or an ingested rig
    file's from its keyphasor), else the keyphasor, plus the unbalance phase (and the mark's own
    angle, metadata ``keyphasor_angle_deg``); else the speed integrated from an angle 0 at the
    first sample.

    With a keyphasor, the angle is the speed column's integral S(t) plus the offset 2 pi k - S(t_k)
    of the marks, averaged over all of them. A mark sampled at ts is known only to within one
    sample (+- omega ts / 2: a 1X phasor of 100 um moves by 0.17 um for 0.1 degree), the speed's
    integral is smooth, and the average over hundreds of marks takes the quantisation out. Where
    the offsets drift by more than the quantisation explains (a speed column that does not follow
    the shaft), the angle follows the marks, averaged over KEYPHASOR_SMOOTH either side."""
    from .speedrun import shaft_angle as integrate_speed

    t = run.t
    if "theta" in run.extra:
        # the shaft angle as the file gives it; an ingested rig file's comes from its keyphasor
        # (its phase_sigma says how well) and its mark has an angle of its own
        extra = float(run.meta.get("keyphasor_angle_deg", 0.0)) if isinstance(run.meta, dict) else 0.0
        theta = np.unwrap(run.extra["theta"])
        if "phase_sigma" in run.extra:
            return theta + math.radians(phase_deg + extra), "keyphasor"
        return theta + math.radians(phase_deg + extra), "theta column"
    if run.keyphasor is not None and np.sum(run.keyphasor > 0.5) >= 2:
        ts = t[1] - t[0]
        # the mark passed somewhere in the sample interval before the flagged sample: take its middle
        marks = t[run.keyphasor > 0.5] - 0.5 * ts
        sp = run.speed if run.speed is not None else np.full(len(t), 2 * math.pi / np.mean(np.diff(marks)))
        S = integrate_speed(t, sp)
        off = np.unwrap(2 * math.pi * np.arange(len(marks)) - np.interp(marks, t, S))
        quantisation = float(np.median(np.abs(np.interp(marks, t, sp)))) * ts / math.sqrt(12.0)
        extra = float(run.meta.get("keyphasor_angle_deg", 0.0)) if isinstance(run.meta, dict) else 0.0
        if np.std(off - off.mean()) <= 3.0 * quantisation + 1e-12:
            return S + float(off.mean()) + math.radians(phase_deg + extra), "keyphasor"
        k = KEYPHASOR_SMOOTH
        c = np.concatenate([[0.0], np.cumsum(off)])
        lo = np.clip(np.arange(len(off)) - k, 0, len(off))
        hi = np.clip(np.arange(len(off)) + k + 1, 0, len(off))
        return S + np.interp(t, marks, (c[hi] - c[lo]) / (hi - lo)) + math.radians(phase_deg + extra), "keyphasor"
    if run.speed is None:
        raise InputError("needs a keyphasor, a theta column or a speed column for the unbalance phase", run.path)
    if run.meta.get("units") == "dimensionless":
        return integrate_speed(t, run.speed) + run.speed[0] * t[0], "speed (simulated run: angle 0 at t = 0)"
    return integrate_speed(t, run.speed) + math.radians(phase_deg), "speed (no keyphasor: unbalance angle 0 at the first sample)"


def identify_friction(run, config=None, *, bootstrap: int = 300, seed: int = 0) -> FrictionResult:
    """mu = F_mu / F_n from the recorded orbit: Eqs. 16-18 on every sliding contact sample.

    Displacements are low-passed (zero phase, 4x the fastest physical frequency) and differentiated,
    the linear part of Eq. 2 is discretised exactly (Ad, Id), and the contact force of each
    step solved from eta(k+1) = Ad eta(k) + Id (f_unbalance + F_contact) / m; its normal and
    tangential parts give F_n and F_mu. mu is the least-squares ratio over all sliding samples, with a
    block-bootstrap interval; mu against |vrel| in bins shows a speed-dependent friction.
    """
    from scipy.signal import butter, filtfilt

    m, c, k, kb, e, r0, rd = _mechanics(run, config)
    t, x, y = run.t, run.x, run.y
    ts = float(t[1] - t[0])
    if run.speed is None:
        raise InputError("needs a speed column", run.path)
    speed = run.speed
    om = float(np.median(np.abs(speed)))
    if om <= 0:
        raise InputError("rotor speed is zero: nothing slides", run.path)
    per_rev = 2 * math.pi / (om * ts)
    if per_rev < MIN_SAMPLES_PER_REV:
        raise InputError(f"has {per_rev:.1f} samples per revolution; at least {MIN_SAMPLES_PER_REV} are needed", run.path)
    w_fast = max(om, math.sqrt((k + kb) / m))
    # zero-phase low-pass at CUTOFF_HARMONICS x the fastest physical frequency: the probe noise
    # above it would otherwise swamp the accelerations (friction is a small residual force)
    fc = min(0.45 / ts, CUTOFF_HARMONICS * w_fast / (2 * math.pi))
    bf, af = butter(4, fc * 2 * ts)
    xs = filtfilt(bf, af, x)
    ys = filtfilt(bf, af, y)
    vx = np.gradient(xs, ts)
    vy = np.gradient(ys, ts)
    win = int(3.0 / (fc * ts)) + 2  # samples near the ends spoiled by the filter's start-up
    theta, phase_src = unbalance_angle(run, config.rig.unbalance_phase_deg if config is not None and config.rig else 0.0)
    Ad, idc = _discrete(m, c, k, ts)
    noise = float(run.meta.get("noise_m", 0.0)) if run.units == "SI" else 0.0
    # the contact samples first: the forces below are those of each step k -> k + 1 in contact only
    # (the same arithmetic sample by sample: a 40 s recording at 25.6 kHz took 0.4 s for all of them)
    rs = np.hypot(xs, ys)
    r_all = np.hypot(0.5 * (xs[1:] + xs[:-1]), 0.5 * (ys[1:] + ys[:-1]))
    contact = (r_all > r0 * 1.02 + 3 * noise) & (rs[1:] > r0) & (rs[:-1] > r0)
    edge = win
    contact[:edge] = False
    contact[-edge:] = False
    at = np.flatnonzero(contact)
    amp0, amp1 = m * e * speed[at] ** 2, m * e * speed[at + 1] ** 2
    thm = 0.5 * (theta[at + 1] + theta[at])
    fux = (0.5 * (amp1 + amp0)) * np.cos(thm)
    fuy = (0.5 * (amp1 + amp0)) * np.sin(thm)
    F = []
    for pos, vel, fu in ((xs, vx, fux), (ys, vy, fuy)):
        eta0 = np.vstack([pos[at], vel[at]])
        eta1 = np.vstack([pos[at + 1], vel[at + 1]])
        delta = eta1 - Ad @ eta0
        F.append(m * (idc @ delta) / (idc @ idc) - fu)
    Fx, Fy = F
    gx = -(0.5 * (amp1 + amp0)) * np.sin(thm)  # d(unbalance force)/d(angle): for a phase correction
    gy = (0.5 * (amp1 + amp0)) * np.cos(thm)
    xm, ym = 0.5 * (xs[at + 1] + xs[at]), 0.5 * (ys[at + 1] + ys[at])
    vxm, vym = 0.5 * (vx[at + 1] + vx[at]), 0.5 * (vy[at + 1] + vy[at])
    r = r_all[at]
    erx, ery = xm / np.maximum(r, 1e-300), ym / np.maximum(r, 1e-300)
    Fn = -(Fx * erx + Fy * ery)
    Ft = Fx * (-ery) + Fy * erx
    spm = 0.5 * (speed[at + 1] + speed[at])
    vrel = spm * rd + (xm * vym - ym * vxm) / np.maximum(r, 1e-300)
    sliding = (np.abs(vrel) > SLIDING * np.abs(spm) * rd) & (Fn > 0)
    n = int(sliding.sum())
    if n < 50:
        raise InputError(f"has {n} sliding contact samples (r > clearance, |vrel| > {SLIDING:g} of the surface speed); "
                         "nothing to identify friction from", run.path)
    sgn = np.sign(vrel[sliding])
    fn0, ft0 = Fn[sliding], Ft[sliding]
    gr = gx[sliding] * erx[sliding] + gy[sliding] * ery[sliding]
    gt = gx[sliding] * (-ery[sliding]) + gy[sliding] * erx[sliding]
    fn_model = kb * (r[sliding] - r0)
    # a keyphasor sampled at ts places the unbalance to within +-omega ts / 2; friction is a small
    # residual of the unbalance force, so the phase is refined from the radial balance with the
    # known contact stiffness (F_c(delta) = F_c - delta g), unless the angle is known exactly
    # (only for continuous contact: in partial rub the impacts bias the radial balance; there the
    # phase uncertainty is added to the interval instead)
    exact_phase = phase_src == "theta column"
    fit_phase = not exact_phase and float(np.mean(contact[edge:-edge])) > 0.99

    def estimate(sel, d_fixed=None):
        if d_fixed is not None:
            d = d_fixed
        else:
            d = float(np.sum(gr[sel] * (fn_model[sel] - fn0[sel])) / np.sum(gr[sel] ** 2)) if fit_phase else 0.0
        fn_ = fn0[sel] + d * gr[sel]
        fr_ = -(ft0[sel] - d * gt[sel]) * sgn[sel]
        return float(np.sum(fr_ * fn_) / np.sum(fn_ * fn_)), d

    everything = np.arange(n)
    mu, delta = estimate(everything)
    fn = fn0 + delta * gr
    fric = -(ft0 - delta * gt) * sgn
    # block bootstrap over contiguous blocks of sliding samples
    blocks = np.array_split(everything, min(40, max(5, n // 50)))
    rng = np.random.default_rng(seed)
    boots = []
    for _ in range(bootstrap):
        pick = np.concatenate([blocks[i] for i in rng.integers(0, len(blocks), len(blocks))])
        boots.append(estimate(pick)[0])
    ci = (float(np.percentile(boots, 2.5)), float(np.percentile(boots, 97.5))) if boots else (math.nan, math.nan)
    if boots and not fit_phase and not exact_phase:
        # keyphasor timing: uniform within +-omega ts / 2, 2 sigma = omega ts / sqrt(3)
        d2 = om * ts / math.sqrt(3.0)
        sys_half = 0.5 * abs(estimate(everything, d2)[0] - estimate(everything, -d2)[0])
        stat_lo, stat_hi = mu - ci[0], ci[1] - mu
        ci = (mu - math.hypot(stat_lo, sys_half), mu + math.hypot(stat_hi, sys_half))
    ratio = float(np.sum(fn * fn_model) / np.sum(fn_model**2))
    # mu against sliding speed
    v = np.abs(vrel[sliding])
    curve = []
    nb = int(min(8, max(1, n // 200)))
    edges = np.quantile(v, np.linspace(0, 1, nb + 1))
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (v >= a) & (v <= b)
        if sel.sum() >= 20:
            # the least-squares ratio over the bin's samples, and the speed it stands for: the same
            # weighting of the samples (F_n^2)
            f, w = fn[sel], fn[sel] ** 2
            sw = float(np.sum(w))
            curve.append({"v_lo": float(a), "v_hi": float(b), "v_mid": float(np.sum(v[sel] * w)) / sw,
                          "mu": float(np.sum(fric[sel] * f)) / sw, "samples": int(sel.sum())})
    notes = [f"unbalance phase from the {phase_src}" + (f", refined by {math.degrees(delta):+.3f} deg" if fit_phase else "")]
    if abs(ratio - 1) > 0.1:
        notes.append(f"identified normal force is {ratio:.2f} x kb (r - r0): the contact stiffness or the clearance "
                     "in the config does not match the recording")
    four = _four_point(xm, ym, Fn, Ft, vrel, sliding)
    return FrictionResult(mu, ci, n, ratio, curve, four, run.units, notes)


def _four_point(x, y, Fn, Ft, vrel, sliding) -> float | None:
    """The paper's estimate: the contact samples nearest the angles 0, 90, 180 and 270 degrees."""
    at = np.flatnonzero(sliding)  # (the sliding samples only: the nearest of them, as among all with the rest at inf)
    if not len(at):
        return None
    ang = np.degrees(np.arctan2(y[at], x[at])) % 360
    vals = []
    for a in (0, 90, 180, 270):
        d = np.abs(((ang - a) + 180) % 360 - 180)
        j = int(np.argmin(d))
        i = at[j]
        if d[j] < 5 and Fn[i] > 0:
            vals.append(-Ft[i] * np.sign(vrel[i]) / Fn[i])
    return float(np.mean(vals)) if vals else None

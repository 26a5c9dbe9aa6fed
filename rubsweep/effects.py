"""The effect catalogue (shared/spec/interfaces.md): physics the nominal Eq. (1) leaves out.

Each effect has SI parameters. Dynamic effects become optional terms of the one model in the
kernel (a :class:`~rubsweep.config.Model` with extra fields; ``stator_mount`` gives the stator two
degrees of freedom of its own); measurement effects change what the probes report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .config import Model, Rig
from .errors import InputError


@dataclass(frozen=True)
class Effect:
    name: str
    params: tuple[str, ...]
    kind: str  # "dynamic" or "measurement"
    doc: str


CATALOGUE = {
    "side_load": Effect("side_load", ("force_N", "angle_deg"), "dynamic", "a constant radial force on the rotor"),
    "stator_offset": Effect("stator_offset", ("dx_m", "dy_m"), "dynamic", "the stator's centre off the bearing line"),
    "anisotropic_support": Effect("anisotropic_support", ("ks_x_N_per_m", "ks_y_N_per_m"), "dynamic",
                                  "different support stiffness in x and y"),
    "stator_mount": Effect("stator_mount", ("mass_kg", "stiffness_N_per_m", "damping_Ns_per_m"), "dynamic",
                           "the stator on its own spring and damper"),
    "stribeck_friction": Effect("stribeck_friction", ("mu_static", "mu_kinetic", "v_stribeck_m_per_s"), "dynamic",
                                "friction falling from a static to a kinetic value with sliding speed"),
    "contact_damping": Effect("contact_damping", ("damping_Ns_per_m",), "dynamic", "damping in the normal contact force"),
    "probe_runout": Effect("probe_runout", ("amplitude_m", "phase_deg"), "measurement",
                           "a once-per-revolution signal locked to the shaft"),
    "probe_clipping": Effect("probe_clipping", ("limit_m",), "measurement", "the measuring chain saturates"),
}
NOT_IMPLEMENTED: set[str] = set()


def check(name: str, params: dict, where: str | None = None) -> dict:
    """Validate an effect's name and SI parameters; returns them as floats."""
    if name not in CATALOGUE:
        raise InputError(f"unknown effect {name!r}; the catalogue: {', '.join(CATALOGUE)}", key=where or "--effect")
    if name in NOT_IMPLEMENTED:
        raise InputError(f"{name} needs the stator's own degrees of freedom, not in the kernel yet", key=where or "--effect")
    eff = CATALOGUE[name]
    out = {}
    for k, v in params.items():
        if k not in eff.params:
            raise InputError(f"unknown parameter {k!r} of {name}; it takes {', '.join(eff.params)}", key=where or "--param")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise InputError(f"{name}.{k} must be a finite number (got {v!r})", key=where or "--param")
        out[k] = float(v)
    missing = [k for k in eff.params if k not in out]
    if missing:
        raise InputError(f"{name} needs {', '.join(missing)}", key=where or "--param")
    for k in ("force_N", "ks_x_N_per_m", "ks_y_N_per_m", "mu_static", "mu_kinetic", "v_stribeck_m_per_s",
              "damping_Ns_per_m", "amplitude_m", "limit_m"):
        if k in out and out[k] < 0:
            raise InputError(f"{name}.{k} must be >= 0 (got {out[k]:g})", key=where or "--param")
    if name == "anisotropic_support" and min(out.values()) <= 0:
        raise InputError("anisotropic_support stiffnesses must be > 0", key=where or "--param")
    if name == "stribeck_friction" and out["v_stribeck_m_per_s"] <= 0:
        raise InputError("stribeck_friction.v_stribeck_m_per_s must be > 0", key=where or "--param")
    if name == "stator_mount" and (out["mass_kg"] <= 0 or out["stiffness_N_per_m"] <= 0 or out["damping_Ns_per_m"] < 0):
        raise InputError("stator_mount needs mass_kg > 0, stiffness_N_per_m > 0, damping_Ns_per_m >= 0",
                         key=where or "--param")
    if name == "probe_clipping" and out["limit_m"] <= 0:
        raise InputError("probe_clipping.limit_m must be > 0", key=where or "--param")
    return out


def stribeck_mu(v, mu_static: float, mu_kinetic: float, v_stribeck: float):
    """The Stribeck law of the kernel: mu(v) = mu_k + (mu_s - mu_k) exp(-|v| / v_s) (v, v_s in the
    same units)."""
    return mu_kinetic + (mu_static - mu_kinetic) * np.exp(-np.abs(v) / v_stribeck)


def apply_dynamic(m: Model, rig: Rig, name: str | None, p: dict) -> Model:
    """The model with a dynamic effect's term switched on (SI parameters made dimensionless)."""
    if name is None or CATALOGUE[name].kind != "dynamic":
        return m
    e, kb = rig.eccentricity_m, rig.kb_N_per_m
    if name == "side_load":
        a = math.radians(p["angle_deg"])
        f = p["force_N"] / (kb * e)
        return replace(m, force_x=f * math.cos(a), force_y=f * math.sin(a))
    if name == "stator_offset":
        return replace(m, stator_x=p["dx_m"] / e, stator_y=p["dy_m"] / e)
    if name == "anisotropic_support":
        return replace(m, beta=p["ks_x_N_per_m"] / kb, beta_y=p["ks_y_N_per_m"] / kb)
    if name == "stribeck_friction":
        return replace(m, mu=p["mu_kinetic"], mu_static=p["mu_static"],
                       v_stribeck=p["v_stribeck_m_per_s"] / (e * rig.omega0))
    if name == "contact_damping":
        return replace(m, contact_damping=p["damping_Ns_per_m"] / math.sqrt(kb * rig.mass_kg))
    if name == "stator_mount":
        return replace(m, stator_inv_mass=rig.mass_kg / p["mass_kg"], mount_stiffness=p["stiffness_N_per_m"] / kb,
                       mount_damping=p["damping_Ns_per_m"] / math.sqrt(kb * rig.mass_kg))
    raise InputError(f"{name} is not a dynamic effect")


def apply_measurement(x: np.ndarray, y: np.ndarray, theta: np.ndarray, name: str | None, p: dict):
    """What the probes report with a measurement effect (SI displacements; theta the shaft angle)."""
    if name == "probe_runout":
        a, ph = p["amplitude_m"], math.radians(p["phase_deg"])
        return x + a * np.cos(theta + ph), y + a * np.sin(theta + ph)
    if name == "probe_clipping":
        lim = p["limit_m"]
        return np.clip(x, -lim, lim), np.clip(y, -lim, lim)
    return x, y


def parse_params(items: list[str]) -> dict:
    """--param key=value pairs."""
    out = {}
    for it in items:
        if "=" not in it:
            raise InputError(f"expected key=value (got {it!r})", key="--param")
        k, v = it.split("=", 1)
        try:
            out[k.strip()] = float(v)
        except ValueError:
            raise InputError(f"{k.strip()} must be a number (got {v!r})", key="--param") from None
    return out

"""Calibration of a rig: the ``[rig]`` quantities a diagnosis fits as part of every model, each
one object that knows its key, unit, default prior and how a value enters the rig.

No rig's nominal parameters are right (the paper's own Table 2 and its equations differ by 18% in
ks, 27% in kb, 0.042 against 0.136 in zeta), so a diagnosis fits each quantity with a Gaussian
prior on ln(value / nominal) whose 1-sigma is the relative uncertainty the engineer gives in
``[rig.uncertainty]`` (or :data:`DEFAULT_UNCERTAINTY`): the least squares is then a MAP estimate.
``mu`` and the unbalance phase are always fitted freely.

The mass is not among the fitted quantities. Under unbalance forcing (m e omega^2) a displacement
recording fixes only ks/m, kb/m, c/m, e, r0 and rd: dividing Eq. (1) by m leaves no m. Its
posterior is its prior, so the report gives the nominal value with the prior's sigma and says it
is not determined, and ks, kb (and cs) are calibrated at the nominal mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .errors import InputError

# relative 1-sigma of each [rig] value without [rig.uncertainty] (docs/diagnosis.md: "Calibration")
DEFAULT_UNCERTAINTY = {
    "eccentricity_m": 0.30,
    "zeta": 0.50,
    "cs_Ns_per_m": 0.50,
    "ks_N_per_m": 0.10,
    "kb_N_per_m": 0.30,
    "clearance_m": 0.15,
    "contact_radius_m": 0.05,
    "mass_kg": 0.02,
}
FREE = ("mu", "unbalance_phase_deg")  # always fitted, without a prior
MAX_LOG = math.log(5.0)  # a calibrated value stays within a factor 5 of the nominal one


@dataclass(frozen=True)
class RigQuantity:
    """A ``[rig]`` quantity a diagnosis calibrates."""

    key: str
    unit: str
    doc: str

    def value(self, rig) -> float:
        return float(getattr(rig, self.key))

    def set(self, rig, value: float):
        """The rig with this quantity at ``value`` (the quantities that follow from it follow)."""
        return replace(rig, **{self.key: float(value)})


@dataclass(frozen=True)
class Damping(RigQuantity):
    """The damping as the rig gives it: zeta, or cs (then zeta = cs / (2 sqrt(kb m)) follows kb)."""

    def set(self, rig, value: float):
        if self.key == "cs_Ns_per_m":
            return replace(rig, cs_Ns_per_m=float(value), zeta=float(value) / (2.0 * math.sqrt(rig.kb_N_per_m * rig.mass_kg)))
        return replace(rig, zeta=float(value))


QUANTITIES = {
    "eccentricity_m": RigQuantity("eccentricity_m", "m", "unbalance eccentricity e"),
    "zeta": Damping("zeta", "-", "damping ratio zeta = c / (2 sqrt(kb m))"),
    "cs_Ns_per_m": Damping("cs_Ns_per_m", "N s/m", "support damping c"),
    "ks_N_per_m": RigQuantity("ks_N_per_m", "N/m", "shaft (support) stiffness ks"),
    "kb_N_per_m": RigQuantity("kb_N_per_m", "N/m", "stator (contact) stiffness kb"),
    "clearance_m": RigQuantity("clearance_m", "m", "radial clearance r0"),
    "contact_radius_m": RigQuantity("contact_radius_m", "m", "contact (disk) radius rd"),
}
NAMES = {"eccentricity_m": "eccentricity", "zeta": "damping ratio", "cs_Ns_per_m": "damping",
         "ks_N_per_m": "shaft stiffness", "kb_N_per_m": "stator stiffness", "clearance_m": "clearance",
         "contact_radius_m": "contact radius", "mass_kg": "mass"}


def calibrated(rig) -> list[RigQuantity]:
    """The quantities a diagnosis fits for this rig (its damping as it gives it), those with a
    prior of 0 (exact) left out."""
    keys = ["eccentricity_m", rig.damping_key, "ks_N_per_m", "kb_N_per_m", "clearance_m", "contact_radius_m"]
    return [QUANTITIES[k] for k in keys if prior(rig, k) > 0]


def prior(rig, key: str) -> float:
    """The relative 1-sigma of a [rig] value: [rig.uncertainty], else the default."""
    return float(rig.uncertainty.get(key, DEFAULT_UNCERTAINTY[key]))


def read_uncertainty(data, path, damping_key: str) -> dict[str, float]:
    """[rig.uncertainty]: relative 1-sigma per [rig] key (numbers >= 0; 0 = exact)."""
    if not isinstance(data, dict):
        raise InputError("must be a table of relative 1-sigma values, e.g. eccentricity_m = 0.3", path,
                         "[rig.uncertainty]")
    out = {}
    for k, v in data.items():
        key = f"[rig.uncertainty] {k}"
        if k in FREE:
            raise InputError(f"{k} is always fitted freely and takes no uncertainty", path, key)
        if k not in DEFAULT_UNCERTAINTY:
            raise InputError(f"unknown key {k!r}; it takes {', '.join(DEFAULT_UNCERTAINTY)}", path, "[rig.uncertainty]")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise InputError(f"must be a number (got {v!r})", path, key)
        if v < 0:
            raise InputError(f"must be >= 0 (got {v:g}); it is a relative 1-sigma, 0 = exact", path, key)
        if v > 5:
            raise InputError(f"must be <= 5 (got {v:g}): a relative 1-sigma, e.g. 0.3 for 30%", path, key)
        out[k] = float(v)
    other = "zeta" if damping_key == "cs_Ns_per_m" else "cs_Ns_per_m"
    if other in out and damping_key not in out:
        raise InputError(f"the rig gives its damping as {damping_key}; give its uncertainty under that key", path,
                         f"[rig.uncertainty] {other}")
    return out

"""Engineering units where a person reads (the text and HTML reports): lengths in um, speeds in
rad/s with rpm, angles in degrees. Files and JSON keep SI, the unit in each key (``force_N``,
``dx_m``, ``speed_rad_s``); this turns such a key and its value into what an engineer writes."""

from __future__ import annotations

import math

RPM = 30.0 / math.pi  # rpm per rad/s

# key suffix -> (shown suffix, factor from SI), longest suffix first
_SUFFIXES = (
    ("_Ns_per_m", "N s/m", 1.0),
    ("_N_per_m", "N/m", 1.0),
    ("_m_per_s", "mm/s", 1e3),
    ("_rad_s", "rad/s", 1.0),
    ("_deg", "deg", 1.0),
    ("_kg", "kg", 1.0),
    ("_N", "N", 1.0),
    ("_m", "um", 1e6),
)


def speed(rad_s: float) -> str:
    """A speed as '241.5 rad/s (2306 rpm)'."""
    return f"{rad_s:.1f} rad/s ({rad_s * RPM:.0f} rpm)"


def speed_range(lo: float, hi: float) -> str:
    """A speed range as '228.5-229.0 rad/s (2182-2187 rpm)', or one speed where they agree."""
    if abs(hi - lo) < 0.05:
        return speed(lo)
    return f"{lo:.1f}-{hi:.1f} rad/s ({lo * RPM:.0f}-{hi * RPM:.0f} rpm)"


def quantity(key: str, value) -> tuple[str, str]:
    """(name, value with its unit) of an SI key and value: ('dx', '0.253 um') for ('dx_m', 2.53e-7)."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return key, str(value)
    for suffix, shown, factor in _SUFFIXES:
        if key.endswith(suffix):
            return key[: -len(suffix)], f"{value * factor:.4g} {shown}"
    return key, f"{value:.4g}"


def scale(key: str) -> tuple[float, str]:
    """The factor and the unit a person reads an SI key's values in: (1e6, 'um') for a '_m' key."""
    for suffix, shown, factor in _SUFFIXES:
        if key.endswith(suffix):
            return factor, shown
    return 1.0, ""


def parameters(params: dict, sigma: dict | None = None) -> str:
    """'force = 3.002 N +- 0.0026, angle = -90.02 deg +- 0.045' from SI keys."""
    out = []
    for k, v in params.items():
        name, text = quantity(k, v)
        s = (sigma or {}).get(k)
        if s is not None and isinstance(v, (int, float)):
            f, _ = scale(k)
            text += f" +- {s * f:.2g}"
        out.append(f"{name} = {text}")
    return ", ".join(out)


def feature_unit(feature: str) -> str:
    """The SI unit of a compared feature of a recording: 'm' for the lengths, '1' for shares and ratios."""
    from .diagnose.features import FEATURES, LENGTHS

    return "m" if feature in FEATURES and FEATURES.index(feature) in LENGTHS else "1"


def feature_value(feature: str, value: float) -> str:
    """A feature's value as read: a length in um, a share or ratio as it is."""
    return f"{value * 1e6:+.4g} um" if feature_unit(feature) == "m" else f"{value:+.4g}"

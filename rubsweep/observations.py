"""Regime observations to overlay on a map: the ``[[observation]]`` entries of a reference TOML
(the paper's ``reference.toml``), omega in rad/s placed at Omega = omega / omega0."""

from __future__ import annotations

from pathlib import Path

from .errors import InputError


def read_observations(path: Path, omega0: float) -> list[dict]:
    """Each observation as {omega (dimensionless), mu, regime, label}."""
    from .config import read_toml

    data = read_toml(path)
    obs = data.get("observation")
    if not isinstance(obs, list):
        raise InputError("has no [[observation]] entries", path)
    out = []
    for i, o in enumerate(obs):
        try:
            out.append({"omega": float(o["omega"]) / omega0, "mu": float(o["mu"]), "regime": str(o["regime"]),
                        "label": f"({chr(97 + i)}) {o['omega']:g} rad/s, mu {o['mu']:g}: {o['regime']} [{o.get('source', '')}]"})
        except (KeyError, TypeError, ValueError):
            raise InputError(f"observation {i + 1} needs numeric omega, mu and a regime", path) from None
    return out

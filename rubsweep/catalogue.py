"""Every physics rubsweep can simulate, by name: the effect catalogue (:mod:`rubsweep.effects`) and
the library terms that have a kernel slot (:mod:`rubsweep.terms`). Here, not in either, so that
neither imports the other's users: the terms build on the effects' classes, and this module on both."""

from __future__ import annotations

import math

from .effects import CATALOGUE, Effect
from .errors import InputError
from .terms import LIBRARY


def simulated() -> dict[str, Effect]:
    """Everything the kernel can simulate: the catalogue, and the library terms that have a kernel
    slot (:mod:`rubsweep.terms`), by name."""
    return {**CATALOGUE, **{k: t for k, t in LIBRARY.items() if t.kernel}}


def lookup(name: str) -> Effect:
    """A catalogue effect or a library term with a kernel slot, by name (KeyError if neither)."""
    if name in CATALOGUE:
        return CATALOGUE[name]
    return simulated()[name]


def check(name: str, params: dict, where: str | None = None) -> dict:
    """Validate an effect's (or a simulated library term's) name and SI parameters; returns them as floats."""
    known = simulated()
    if name not in known:
        raise InputError(f"unknown effect {name!r}; the catalogue: {', '.join(CATALOGUE)}; library terms: "
                         f"{', '.join(k for k in known if k not in CATALOGUE)}", key=where or "--effect")
    eff = known[name]
    names = eff.param_names
    out = {}
    for k, v in params.items():
        if k not in names:
            raise InputError(f"unknown parameter {k!r} of {name}; it takes {', '.join(names)}", key=where or "--param")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise InputError(f"{name}.{k} must be a finite number (got {v!r})", key=where or "--param")
        out[k] = float(v)
    missing = [k for k in names if k not in out]
    if missing:
        raise InputError(f"{name} needs {', '.join(missing)}", key=where or "--param")
    for p in eff.params:
        v = out[p.name]
        if p.positive and v <= 0:
            raise InputError(f"{name}.{p.name} must be > 0 (got {v:g})", key=where or "--param")
        if p.minimum is not None and v < p.minimum:
            raise InputError(f"{name}.{p.name} must be >= {p.minimum:g} (got {v:g})", key=where or "--param")
    eff.check(out)
    return out


def candidates(names) -> tuple[str, ...]:
    """The catalogue effects a diagnosis tries (``--effects``): these names (None: the whole
    catalogue), each checked to be one."""
    if names is None:
        return tuple(CATALOGUE)
    names = tuple(names)
    bad = [n for n in names if n not in CATALOGUE]
    if bad or not names:
        raise InputError(f"{', '.join(bad) or 'nothing'} is not an effect of the catalogue ({', '.join(CATALOGUE)})",
                         key="--effects")
    return names


def slow(names) -> bool:
    """Whether a model with these effects is slow to simulate: one of them caps its fits'
    evaluations (the mounted stator's small step). Such fits and screens are dispatched first, so
    that no process idles at the end."""
    return any(lookup(n).max_nfev is not None for n in names)

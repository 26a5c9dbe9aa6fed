"""Load and validate a rubsweep TOML config into frozen dataclasses.

This is the one place that knows the config keys (see ``docs/interfaces.md``):
``[model]`` (dimensionless Eq. 4), ``[sweep]`` (the Omega-mu grid and the starts per cell),
``[rig]`` (SI parameters of Eq. 1, from which ``[model]`` follows) and ``[solver]`` (ours).
Every problem is an :class:`~rubsweep.errors.InputError` naming the file and the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from .errors import InputError
from .layout import CORE, TERM, TERMS, term_value

# relative tolerance within which a [model] value agrees with the one derived from [rig]
RIG_MODEL_RTOL = 2e-3
# upper limits of the dimensionless parameters: far outside any rig, and where the step plan
# or the arithmetic would stop making sense
MAX = {"zeta": 100.0, "beta": 1e6, "R0": 1e9, "Rd": 1e9, "mu": 100.0, "omega": 1000.0, "term": 1e9}


@dataclass(frozen=True)
class Model:
    """Dimensionless parameters of Eq. (4): damping ratio zeta, stiffness ratio beta = ks/kb,
    clearance R0 = r0/e, disk (contact) radius Rd = rd/e, friction coefficient mu; and the
    optional kernel ``terms`` (names and meanings in :data:`rubsweep.layout.TERMS`), which the
    catalogue's dynamic effects switch on. A term that is not set is absent. Data only."""

    zeta: float = 0.042
    beta: float = 0.2927
    R0: float = 1.4967
    Rd: float = 561.25
    mu: float = 0.12
    terms: dict = field(default_factory=dict)

    def with_mu(self, mu: float) -> "Model":
        return replace(self, mu=float(mu))

    def with_terms(self, **terms: float) -> "Model":
        """The model with these terms set (on top of the ones it has)."""
        unknown = set(terms) - set(TERM)
        if unknown:
            raise ValueError(f"unknown kernel term(s) {sorted(unknown)}")
        return replace(self, terms={**self.terms, **{k: float(v) for k, v in terms.items()}})

    def term(self, name: str) -> float:
        """A term's value: as set, else the value that makes it absent."""
        return term_value({k: getattr(self, k) for k in CORE}, self.terms, name)

    @property
    def mu_s(self) -> float:
        """Static friction: the bound of rolling (mu itself under Coulomb friction)."""
        return self.term("mu_static") if self.term("v_stribeck") > 0 else self.mu

    def to_dict(self) -> dict[str, float]:
        """The model as the keys of ``[model]``: the core, then the terms that are set."""
        return {**{k: float(getattr(self, k)) for k in CORE}, **{t.name: self.terms[t.name] for t in TERMS
                                                                   if t.name in self.terms}}

    @classmethod
    def from_dict(cls, d: dict) -> "Model":
        """The inverse of :meth:`to_dict`."""
        return cls(**{k: float(d[k]) for k in CORE}, terms={k: float(v) for k, v in d.items() if k in TERM})


@dataclass(frozen=True)
class Rig:
    """SI parameters of a physical rig (Eq. 1). Lengths m, masses kg, stiffness N/m."""

    mass_kg: float
    ks_N_per_m: float
    kb_N_per_m: float
    eccentricity_m: float
    clearance_m: float
    contact_radius_m: float
    zeta: float
    cs_Ns_per_m: float | None = None
    mu: float | None = None
    unbalance_phase_deg: float = 0.0
    uncertainty: dict = field(default_factory=dict)  # [rig.uncertainty]: relative 1-sigma by [rig] key
    damping_key: str = "zeta"  # how [rig] gives the damping: zeta, or cs_Ns_per_m alone

    @property
    def omega0(self) -> float:
        """Reference frequency sqrt(kb/m), rad/s: tau = omega0 t, Omega = omega/omega0."""
        return math.sqrt(self.kb_N_per_m / self.mass_kg)

    def to_dict(self) -> dict[str, Any]:
        """The rig as the keys of ``[rig]`` (with ``[rig.uncertainty]`` as ``uncertainty``)."""
        d = {k: v for k, v in asdict(self).items() if v is not None and k not in ("uncertainty", "damping_key")}
        if self.damping_key == "cs_Ns_per_m":
            d.pop("zeta")
        if self.uncertainty:
            d["uncertainty"] = dict(self.uncertainty)
        return d

    def model(self, mu: float) -> Model:
        e = self.eccentricity_m
        return Model(
            zeta=self.zeta,
            beta=self.ks_N_per_m / self.kb_N_per_m,
            R0=self.clearance_m / e,
            Rd=self.contact_radius_m / e,
            mu=mu,
        )


@dataclass(frozen=True)
class Sweep:
    """The Omega-mu grid, starts per cell and the seed of the random starts."""

    omega: tuple[float, ...]
    mu: tuple[float, ...]
    initial_conditions: int = 4
    seed: int = 0


@dataclass(frozen=True)
class Solver:
    """Step, steady-state and recording settings (dimensionless time tau).

    The step is the smaller of (forcing period / min_steps_per_period) and
    (2 pi / sqrt(1+beta)) / steps_per_whirl, rounded so that a forcing period holds a whole
    number of steps. Convergence: the Poincare section (once per forcing period) agrees to
    tol_periodic over a window, or three consecutive windows of at least window_tau have the
    same radius, contact and whirl statistics to tol_window; capped at max_periods / max_tau.
    """

    steps_per_whirl: int = 96
    min_steps_per_period: int = 64
    samples_per_whirl: int = 16
    min_samples_per_period: int = 64
    min_periods: int = 20
    min_tau: float = 300.0
    max_periods: int = 3000
    max_tau: float = 30000.0
    window_tau: float = 150.0
    record_tau: float = 400.0
    min_record_periods: int = 8
    tol_periodic: float = 1e-6
    tol_window: float = 2e-3
    max_steps: int = 20_000_000
    chunk_size: int = 16


@dataclass(frozen=True)
class Config:
    """A validated config: the model, an optional sweep and rig, solver settings."""

    model: Model
    solver: Solver = field(default_factory=Solver)
    sweep: Sweep | None = None
    rig: Rig | None = None
    path: str | None = None
    effects: dict = field(default_factory=dict)  # [effects]: name -> SI parameters (already in model)
    nominal: Model | None = None  # the model of [model] / [rig] before [effects] (None: the same as model)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-able) of the whole config, as stored in output metadata. It reads
        back (:func:`from_dict`) to the same config: the model is written before its effects,
        which are written as [effects]."""
        d: dict[str, Any] = {"model": (self.nominal or self.model).to_dict(), "solver": asdict(self.solver)}
        if self.sweep is not None:
            d["sweep"] = {
                "omega": list(self.sweep.omega),
                "mu": list(self.sweep.mu),
                "initial_conditions": self.sweep.initial_conditions,
                "seed": self.sweep.seed,
            }
        if self.rig is not None:
            d["rig"] = self.rig.to_dict()
        if self.effects:
            d["effects"] = {k: dict(v) for k, v in self.effects.items()}
        return d


# ---------------------------------------------------------------------------------------
# writing a config

PAPER_SWEEP = {"omega": {"start": 0.0, "stop": 1.3, "num": 27}, "mu": {"start": 0.0, "stop": 0.4, "num": 9},
               "initial_conditions": 4, "seed": 0}


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"no TOML for {type(v).__name__}")


def toml_text(tables: dict[str, dict], header: list[str] = (), comments: dict[str, str] | None = None) -> str:
    """A config as TOML text: ``tables`` maps a table name ([rig], [effects], [sweep], ...) to its
    keys (scalars, lists, or inline tables); ``header`` lines become comments on top, and
    ``comments`` a comment after a table's header. It reads back with :func:`load`."""
    lines = [f"# {h}" for h in header]
    for name, keys in tables.items():
        if lines:
            lines.append("")
        c = (comments or {}).get(name)
        lines.append(f"[{name}]" + (f"  # {c}" if c else ""))
        for k, v in keys.items():
            lines.append(f"{k} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------
# parsing helpers


class _Reader:
    """Reads one TOML table, checking types and reporting file + key on any problem."""

    def __init__(self, path: str | None, table: str, data: Any):
        self.path = path
        self.table = table
        if not isinstance(data, dict):
            raise InputError("must be a table", path, f"[{table}]")
        self.data = data
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"[{self.table}] {name}"

    def fail(self, name: str, msg: str) -> InputError:
        return InputError(msg, self.path, self.key(name))

    def number(self, name, default=None, *, minimum=None, positive=False, maximum=None, required=False):
        if name not in self.data:
            if required:
                raise self.fail(name, "is required")
            return default
        self.used.add(name)
        v = self.data[name]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(name, f"must be a number (got {type(v).__name__} {v!r})")
        v = float(v)
        if not math.isfinite(v):
            raise self.fail(name, f"must be finite (got {v})")
        if positive and v <= 0.0:
            raise self.fail(name, f"must be > 0 (got {v:g})")
        if minimum is not None and v < minimum:
            raise self.fail(name, f"must be >= {minimum:g} (got {v:g})")
        if maximum is not None and v > maximum:
            raise self.fail(name, f"must be <= {maximum:g} (got {v:g})")
        return v

    def integer(self, name, default=None, *, minimum=None, maximum=None):
        if name not in self.data:
            return default
        self.used.add(name)
        v = self.data[name]
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(name, f"must be an integer (got {type(v).__name__} {v!r})")
        if minimum is not None and v < minimum:
            raise self.fail(name, f"must be >= {minimum} (got {v})")
        if maximum is not None and v > maximum:
            raise self.fail(name, f"must be <= {maximum} (got {v})")
        return int(v)

    def axis(self, name, *, minimum=None, maximum=None):
        """A sweep axis: {start, stop, num} or a list of numbers; non-empty, increasing."""
        if name not in self.data:
            raise self.fail(name, "is required")
        self.used.add(name)
        v = self.data[name]
        if isinstance(v, dict):
            unknown = set(v) - {"start", "stop", "num"}
            if unknown:
                raise self.fail(name, f"unknown key(s) {sorted(unknown)}; expected start, stop, num")
            sub = _Reader(self.path, f"{self.table}.{name}", v)
            start = sub.number("start", required=True)
            stop = sub.number("stop", required=True)
            num = sub.integer("num")
            if num is None:
                raise self.fail(name, "needs num")
            if num < 1:
                raise self.fail(name, f"num must be >= 1 (got {num})")
            if num > 100_000:
                raise self.fail(name, f"num must be <= 100000 (got {num})")
            if num == 1 and start != stop:
                raise self.fail(name, "num = 1 needs start = stop")
            if stop < start:
                raise self.fail(name, f"is reversed: stop {stop:g} < start {start:g}")
            if num > 1 and stop == start:
                raise self.fail(name, "is empty: start = stop with num > 1")
            vals = [start + (stop - start) * i / (num - 1) for i in range(num)] if num > 1 else [start]
        elif isinstance(v, list):
            if not v:
                raise self.fail(name, "is empty")
            for x in v:
                if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(float(x)):
                    raise self.fail(name, f"must hold finite numbers (got {x!r})")
            vals = [float(x) for x in v]
            if any(b <= a for a, b in zip(vals, vals[1:])):
                raise self.fail(name, "values must be strictly increasing")
        else:
            raise self.fail(name, f"must be {{start, stop, num}} or a list of numbers (got {type(v).__name__})")
        if minimum is not None and vals[0] < minimum:
            raise self.fail(name, f"values must be >= {minimum:g} (got {vals[0]:g})")
        if maximum is not None and vals[-1] > maximum:
            raise self.fail(name, f"values must be <= {maximum:g} (got {vals[-1]:g})")
        return tuple(round(x, 12) for x in vals)

    def finish(self):
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise InputError(f"unknown key {unknown[0]!r}", self.path, f"[{self.table}]")


_TABLES = {"model", "sweep", "rig", "solver", "effects"}


def read_toml(path: str | Path) -> dict:
    """A TOML file as a dict; a missing, binary or malformed file is an InputError."""
    p = Path(path)
    if not p.exists():
        raise InputError("no such file", p)
    if p.is_dir():
        raise InputError("is a directory, expected a TOML file", p)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError("is not a text (UTF-8) TOML file", p) from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"malformed TOML: {exc}", p) from None


def load(path: str | Path) -> Config:
    """Read and validate a TOML config file."""
    return from_dict(read_toml(path), str(path))


def from_dict(data: dict[str, Any], path: str | None = None) -> Config:
    """Validate a parsed TOML document (a dict) into a Config."""
    unknown = sorted(set(data) - _TABLES)
    if unknown:
        raise InputError(f"unknown table [{unknown[0]}]; expected one of {sorted(_TABLES)}", path)
    rig = _read_rig(path, data["rig"]) if "rig" in data else None
    model = _read_model(path, data.get("model"), rig)
    solver = _read_solver(path, data.get("solver", {}))
    sweep = _read_sweep(path, data["sweep"]) if "sweep" in data else None
    effects, nominal = {}, None
    if "effects" in data:
        nominal = model
        model, effects = _read_effects(path, data["effects"], model, rig)
    return Config(model=model, solver=solver, sweep=sweep, rig=rig, path=path, effects=effects,
                  nominal=nominal if effects else None)


def _read_effects(path, data, model: Model, rig: Rig | None):
    """[effects]: dynamic effects of the catalogue (SI parameters, needs [rig]) switched on in the model."""
    from .catalogue import check, lookup

    if not isinstance(data, dict):
        raise InputError("must be a table", path, "[effects]")
    if data and rig is None:
        raise InputError("needs a [rig]: effect parameters are in SI units", path, "[effects]")
    out = {}
    for name, params in data.items():
        key = f"[effects] {name}"
        if not isinstance(params, dict):
            raise InputError("must be a table of parameters, e.g. { force_N = 3, angle_deg = -90 }", path, key)
        try:
            p = check(name, params, key)
        except InputError as exc:
            raise InputError(exc.message, path, key) from None
        effect = lookup(name)
        if effect.kind != "dynamic":
            raise InputError("is a measurement effect: it changes what probes report, not the regimes", path, key)
        model = effect.apply(model, rig, p)
        out[name] = p
    return model, out


def _read_model(path, data, rig: Rig | None) -> Model:
    if data is None:
        if rig is None:
            raise InputError("a config needs [model] or [rig]", path)
        return rig.model(rig.mu if rig.mu is not None else Model().mu)
    r = _Reader(path, "model", data)
    vals = {
        "zeta": r.number("zeta", minimum=0.0, maximum=MAX["zeta"]),
        "beta": r.number("beta", positive=True, maximum=MAX["beta"]),
        "R0": r.number("R0", positive=True, maximum=MAX["R0"]),
        "Rd": r.number("Rd", positive=True, maximum=MAX["Rd"]),
        "mu": r.number("mu", minimum=0.0, maximum=MAX["mu"]),
    }
    # the kernel's optional terms, dimensionless (rubsweep.layout.TERMS)
    terms = {t.name: r.number(t.name, minimum=t.minimum, maximum=MAX["mu"] if t.name == "mu_static" else MAX["term"])
             for t in TERMS}
    terms = {k: v for k, v in terms.items() if v is not None}
    r.finish()
    if ("mu_static" in terms) != ("v_stribeck" in terms) or terms.get("v_stribeck", 1.0) <= 0:
        raise InputError("mu_static and v_stribeck (> 0) go together (Stribeck friction)", path, "[model]")
    if rig is not None:
        derived = rig.model(rig.mu if rig.mu is not None else (vals["mu"] or 0.0))
        for k, v in vals.items():
            if v is None:
                continue
            if rig.mu is None and k == "mu":
                continue
            dv = getattr(derived, k)
            if not math.isclose(v, dv, rel_tol=RIG_MODEL_RTOL, abs_tol=1e-12):
                raise InputError(
                    f"{v:g} contradicts {dv:.6g} derived from [rig] (see the rig's keys); remove one", path, f"[model] {k}"
                )
        merged = {k: (vals[k] if vals[k] is not None else getattr(derived, k)) for k in vals}
        return Model(**merged, terms=terms)
    missing = [k for k in ("zeta", "beta", "R0", "Rd") if vals[k] is None]
    if missing:
        raise InputError("is required (or give a [rig])", path, f"[model] {missing[0]}")
    if vals["mu"] is None:
        vals["mu"] = Model().mu
    return Model(**vals, terms=terms)


def _read_rig(path, data) -> Rig:
    from .calibration import read_uncertainty

    if not isinstance(data, dict):
        raise InputError("must be a table", path, "[rig]")
    data = dict(data)
    unc = data.pop("uncertainty", {})
    r = _Reader(path, "rig", data)
    m = r.number("mass_kg", positive=True, required=True)
    ks = r.number("ks_N_per_m", positive=True, required=True)
    kb = r.number("kb_N_per_m", positive=True, required=True)
    e = r.number("eccentricity_m", positive=True, required=True)
    r0 = r.number("clearance_m", positive=True, required=True)
    rd = r.number("contact_radius_m", positive=True, required=True)
    zeta = r.number("zeta", minimum=0.0)
    cs = r.number("cs_Ns_per_m", minimum=0.0)
    mu = r.number("mu", minimum=0.0)
    phase = r.number("unbalance_phase_deg", 0.0)
    r.finish()
    if zeta is None and cs is None:
        raise InputError("is required (or cs_Ns_per_m)", path, "[rig] zeta")
    damping_key = "zeta" if zeta is not None else "cs_Ns_per_m"
    zeta_cs = None if cs is None else cs / (2.0 * math.sqrt(kb * m))
    if zeta is None:
        zeta = zeta_cs
    return Rig(m, ks, kb, e, r0, rd, zeta, cs, mu, phase, read_uncertainty(unc, path, damping_key), damping_key)


def rig_warnings(rig: Rig) -> list[str]:
    """Disagreements inside a rig that are not errors (zeta against cs, as in the paper)."""
    out = []
    if rig.cs_Ns_per_m is not None:
        zc = rig.cs_Ns_per_m / (2.0 * math.sqrt(rig.kb_N_per_m * rig.mass_kg))
        if not math.isclose(zc, rig.zeta, rel_tol=0.05):
            out.append(
                f"[rig] zeta = {rig.zeta:g} disagrees with cs_Ns_per_m = {rig.cs_Ns_per_m:g}, which gives "
                f"zeta = cs / (2 sqrt(kb m)) = {zc:.4g}; using zeta = {rig.zeta:g}"
            )
    return out


def _read_sweep(path, data) -> Sweep:
    r = _Reader(path, "sweep", data)
    omega = r.axis("omega", minimum=0.0, maximum=MAX["omega"])
    mu = r.axis("mu", minimum=0.0, maximum=MAX["mu"])
    n_ic = r.integer("initial_conditions", 4, minimum=1, maximum=10_000)
    seed = r.integer("seed", 0, minimum=0)
    r.finish()
    return Sweep(omega, mu, n_ic, seed)


def _read_solver(path, data) -> Solver:
    r = _Reader(path, "solver", data)
    d = Solver()
    ints = {
        "steps_per_whirl": (16, 100_000),
        "min_steps_per_period": (8, 1_000_000),
        "samples_per_whirl": (4, 10_000),
        "min_samples_per_period": (8, 100_000),
        "min_periods": (1, 10**7),
        "max_periods": (4, 10**7),
        "min_record_periods": (1, 10**6),
        "chunk_size": (1, 10**6),
        "max_steps": (10_000, 10**10),
    }
    kw: dict[str, Any] = {}
    for name, (lo, hi) in ints.items():
        kw[name] = r.integer(name, getattr(d, name), minimum=lo, maximum=hi)
    for name in ("min_tau", "max_tau", "window_tau", "record_tau", "tol_periodic", "tol_window"):
        kw[name] = r.number(name, getattr(d, name), positive=True)
    r.finish()
    if kw["max_periods"] < kw["min_periods"]:
        raise InputError(f"must be >= min_periods ({kw['min_periods']})", path, "[solver] max_periods")
    return Solver(**kw)

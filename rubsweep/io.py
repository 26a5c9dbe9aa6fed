"""Files: Parquet / CSV reading and writing with the ``rubsweep`` metadata key; atomic writes.

One :func:`write` and one :func:`read_table` dispatch on the file's suffix (the FORMATS
registry: a writer and a reader per format; Parquet keeps the metadata in the schema, a CSV as
JSON on its first line). Every file is written to a temporary name in the target folder and
renamed into place, so a reader never sees a half-written file. Reading checks what the spec
(``docs/interfaces.md``) requires and raises an :class:`~rubsweep.errors.InputError` naming the
file and the column.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from .errors import InputError

META_KEY = b"rubsweep"


def versions() -> dict[str, str]:
    """Versions that make a result reproducible."""
    import numba
    import numpy

    from . import __version__

    return {"rubsweep": __version__, "numba": numba.__version__, "numpy": numpy.__version__}


# ---------------------------------------------------------------------------------------
# formats: a writer and a reader per file suffix, behind write() and read_table()

CSV_META_PREFIX = "# rubsweep: "  # a CSV keeps the metadata as JSON on its first line


def _write_parquet(table: pa.Table, meta: dict[str, Any] | None, tmp: str) -> None:
    if meta is not None:
        md = dict(table.schema.metadata or {})
        md[META_KEY] = json.dumps(meta, default=_json_default).encode()
        table = table.replace_schema_metadata(md)
    pq.write_table(table, tmp)


def _read_parquet(p: Path) -> tuple[pa.Table, dict[str, Any]]:
    try:
        table = pq.read_table(p)
    except (pa.ArrowInvalid, pa.ArrowTypeError, OSError, ValueError) as exc:
        raise InputError(f"not a readable Parquet file ({_first_line(exc)})", p) from None
    raw = (table.schema.metadata or {}).get(META_KEY)
    return table, _meta(raw, p) if raw is not None else {}


def _write_csv(table: pa.Table, meta: dict[str, Any] | None, tmp: str) -> None:
    with open(tmp, "wb") as f:
        if meta is not None:
            f.write((CSV_META_PREFIX + json.dumps(meta, default=_json_default) + "\n").encode())
        pacsv.write_csv(table.replace_schema_metadata(None), f)


def _read_csv(p: Path) -> tuple[pa.Table, dict[str, Any]]:
    try:
        with open(p, "rb") as f:
            first = f.readline()
        head = first.decode("utf-8", errors="replace")
        meta = _meta(head[len(CSV_META_PREFIX):].strip(), p) if head.startswith(CSV_META_PREFIX) else {}
        table = pacsv.read_csv(p, read_options=pacsv.ReadOptions(skip_rows=1 if head.startswith(CSV_META_PREFIX) else 0))
    except (pa.ArrowInvalid, pa.ArrowTypeError, UnicodeDecodeError, OSError) as exc:
        raise InputError(f"not a readable CSV file ({_first_line(exc)})", p) from None
    return table, meta


@dataclass(frozen=True)
class Format:
    name: str
    write: Callable[[pa.Table, dict | None, str], None]
    read: Callable[[Path], tuple[pa.Table, dict[str, Any]]]


PARQUET = Format("Parquet", _write_parquet, _read_parquet)
FORMATS = {".csv": Format("CSV", _write_csv, _read_csv), ".parquet": PARQUET}


def format_of(path: str | Path) -> Format:
    """The format of a file by its suffix; Parquet for any suffix not in FORMATS."""
    return FORMATS.get(Path(path).suffix.lower(), PARQUET)


def write(table: pa.Table, meta: dict[str, Any] | None, path: str | Path) -> None:
    """Write ``table`` (with ``meta`` under the ``rubsweep`` key) to ``path`` atomically, in the
    format its suffix names: a temporary file in the same folder, then a rename, so a reader never
    sees a half-written file."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.exists():
        raise InputError("output folder does not exist", folder)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    os.close(fd)
    try:
        format_of(path).write(table, meta, tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(text: str, path: str | Path) -> None:
    """Write a text file atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def read_table(path: str | Path) -> tuple[pa.Table, dict[str, Any]]:
    """Read a Parquet or CSV file and its ``rubsweep`` metadata (empty dict if none)."""
    p = Path(path)
    if not p.exists():
        raise InputError("no such file", p)
    if p.is_dir():
        raise InputError("is a directory, expected a Parquet or CSV file", p)
    return format_of(p).read(p)


def _meta(raw, p: Path) -> dict[str, Any]:
    try:
        meta = json.loads(raw)
    except (ValueError, UnicodeDecodeError):
        raise InputError("metadata key 'rubsweep' is not valid JSON", p) from None
    if not isinstance(meta, dict):
        raise InputError("metadata key 'rubsweep' must hold a JSON object", p)
    return meta


def _first_line(exc: BaseException) -> str:
    s = str(exc).strip().splitlines()
    return s[0] if s else type(exc).__name__


# ---------------------------------------------------------------------------------------
# runs and recordings


@dataclass
class RunData:
    """A run or recording as read from a file (spec "Run / recording")."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    meta: dict[str, Any]
    path: str
    speed: np.ndarray | None = None
    keyphasor: np.ndarray | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def units(self) -> str:
        return self.meta.get("units", "SI")

    def columns(self) -> dict[str, np.ndarray]:
        """The file's columns: t, x, y, then speed, keyphasor and the extra ones it has."""
        cols = {"t": self.t, "x": self.x, "y": self.y}
        for name, v in (("speed", self.speed), ("keyphasor", self.keyphasor), *self.extra.items()):
            if v is not None:
                cols[name] = v
        return cols

    def write(self, path: str | Path) -> None:
        """The run or recording as a Parquet (or CSV) file, written atomically, with its metadata."""
        write(pa.table(self.columns()), dict(self.meta, versions=versions()), path)


def _column(table: pa.Table, name: str, path: str, required: bool) -> np.ndarray | None:
    if name not in table.column_names:
        if required:
            raise InputError(f"missing column '{name}' (have: {', '.join(table.column_names) or 'none'})", path)
        return None
    col = table.column(name)
    if not (pa.types.is_floating(col.type) or pa.types.is_integer(col.type) or pa.types.is_boolean(col.type)):
        raise InputError(f"column '{name}' must be numeric (is {col.type})", path)
    if col.null_count:
        raise InputError(f"column '{name}' has {col.null_count} missing values", path)
    arr = col.to_numpy(zero_copy_only=False).astype(np.float64)
    if not np.all(np.isfinite(arr)):
        bad = int(np.sum(~np.isfinite(arr)))
        raise InputError(f"column '{name}' has {bad} NaN or infinite values", path)
    return arr


def read_run(path: str | Path) -> RunData:
    """Read a run or recording: columns t, x, y (required), speed, keyphasor, vx, vy, rolling."""
    table, meta = read_table(path)
    p = str(path)
    units = meta.get("units", "SI")
    if units not in ("SI", "dimensionless"):
        raise InputError(f"metadata units must be 'SI' or 'dimensionless' (got {units!r})", p)
    if units == "dimensionless" and not isinstance(meta.get("model"), dict):
        raise InputError("dimensionless run has no 'model' in its metadata", p)
    t = _column(table, "t", p, True)
    x = _column(table, "x", p, True)
    y = _column(table, "y", p, True)
    if len(t) < 16:
        raise InputError(f"has {len(t)} samples; at least 16 are needed", p)
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise InputError("column 't' must be strictly increasing", p)
    if np.max(dt) > 1.01 * np.min(dt) + 1e-12 * abs(t[-1]):
        raise InputError("column 't' must be uniformly sampled", p)
    run = RunData(t=t, x=x, y=y, meta=meta, path=p)
    run.speed = _column(table, "speed", p, False)
    run.keyphasor = _column(table, "keyphasor", p, False)
    for name in ("vx", "vy", "rolling", "contact", "theta", "phase_sigma", "speed_sigma"):
        v = _column(table, name, p, False)
        if v is not None:
            run.extra[name] = v
    return run


def run_columns(samples: np.ndarray, speed: float | None = None) -> dict[str, np.ndarray]:
    """Columns of the run spec from kernel samples (constant ``speed``, or the profile's own)."""
    from . import integrate as K

    s = samples
    cols = {
        "t": s[:, K.C_TAU], "x": s[:, K.C_X], "y": s[:, K.C_Y], "vx": s[:, K.C_VX], "vy": s[:, K.C_VY],
        "speed": s[:, K.C_OMEGA] if s.shape[1] > K.C_OMEGA else np.full(len(s), float(speed)),
    }
    if s.shape[1] > K.C_THETA:
        theta = s[:, K.C_THETA]
        cols["theta"] = theta
        key = np.zeros(len(s))
        key[1:] = theta[1:] < theta[:-1]  # the angle wrapped: the once-per-revolution mark passed
        cols["keyphasor"] = key
    cols["contact"] = s[:, K.C_CONTACT] > 0.5
    cols["rolling"] = s[:, K.C_STICK] > 0.5
    return cols


def to_si(cols: dict[str, np.ndarray], rig) -> dict[str, np.ndarray]:
    """A dimensionless run in SI units: t = tau / omega0 (s), x = X e (m), speed = Omega omega0 (rad/s)."""
    w0, e = rig.omega0, rig.eccentricity_m
    out = dict(cols)
    out["t"] = cols["t"] / w0
    for k in ("x", "y"):
        out[k] = cols[k] * e
    for k in ("vx", "vy"):
        out[k] = cols[k] * e * w0
    out["speed"] = cols["speed"] * w0
    return out


def si_meta(rig) -> dict[str, Any]:
    """Metadata an SI recording needs to be read without a config."""
    return {"units": "SI", "clearance_m": rig.clearance_m, "contact_radius_m": rig.contact_radius_m,
            "omega0_rad_s": rig.omega0, "eccentricity_m": rig.eccentricity_m}


def run_table(run, m, config_dict: dict | None = None) -> tuple[pa.Table, dict[str, Any]]:
    """Table and metadata of a simulated run (dimensionless), as ``rubsweep simulate`` writes it."""
    table = pa.table(run_columns(run.samples, run.omega))
    meta = {
        "units": "dimensionless",
        "model": m.to_dict(),
        "omega": run.omega,
        "mu": run.mu,
        "ic": run.ic,
        "ic_kind": run.ic_kind,
        "initial_state": [float(v) for v in run.y0],
        "status": run.status,
        "periods": run.periods,
        "steady_start_tau": run.steady_start,
        "step_tau": run.plan.h,
        "regime": run.result.regime,
        "contact_state": run.result.contact_state,
        "config": config_dict,
        "versions": versions(),
    }
    return table, meta


def finite_or_none(v: Any) -> Any:
    """JSON-safe float (NaN/inf -> None)."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v

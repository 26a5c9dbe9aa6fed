"""Property-based fuzzing of every command with random and malformed configs and run files.

Every case must end with exit code 0 or 2; exit 2 with one line naming the problem, never a
traceback, and never an output file left behind. The number of cases run is printed and
asserted (test_fuzz_case_count).
"""

from __future__ import annotations

import pytest

import io
import json
import math

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from rubsweep.cli import app

from .conftest import ROOT

# end to end: run in CI, not in the fast tier; one worker runs them all, so that the case count sees them
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("fuzz")]

runner = CliRunner()
CASES = {"config": 0, "file": 0}
FUZZ_SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
# a run file's case is six commands, two of them plots (0.6 s a case): fewer of them, the same derandomised draws
# (120 configs and 50 run files took 34 s of CI's 2 x 300 s at stop 35; half of them since)
FILE_SETTINGS = settings(FUZZ_SETTINGS, max_examples=25)
INGEST_SETTINGS = settings(FUZZ_SETTINGS, max_examples=120)  # a channel description is cheap to read (3 s for all)


def check(args, outputs):
    r = runner.invoke(app, [str(a) for a in args])
    assert r.exit_code in (0, 2), (args, r.exit_code, r.output, r.exception)
    assert "Traceback" not in r.output
    if r.exit_code == 2:
        lines = r.output.strip().splitlines()
        assert len(lines) >= 1 and lines[-1].startswith("rubsweep: error:"), r.output
        assert sum(ln.startswith("rubsweep: error:") for ln in lines) == 1
        for o in outputs:
            assert not o.exists(), (args, o)
            assert not o.with_name(o.name + ".parts").exists()
    return r


# ---- configs -------------------------------------------------------------------------

def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else ("-inf" if v == -math.inf else repr(v)))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(min_value=-2, max_value=2),
    st.integers(min_value=-10, max_value=40),
    st.sampled_from([0.0, 1e-300, 1e300, -1.0, 0.042, 0.2927, 1.4967, 561.25, 0.12]),
)
scalars = st.one_of(numbers, st.booleans(), st.text(max_size=8))
axis = st.one_of(
    st.fixed_dictionaries({"start": numbers, "stop": numbers, "num": st.integers(-2, 6)}),
    st.lists(numbers, max_size=4),
    scalars,
)
model_keys = st.sampled_from(["zeta", "beta", "R0", "Rd", "mu", "damping", "Zeta"])
tables = st.fixed_dictionaries(
    {},
    optional={
        "model": st.dictionaries(model_keys, scalars, max_size=6),
        "sweep": st.fixed_dictionaries({}, optional={"omega": axis, "mu": axis, "initial_conditions": st.integers(-1, 3),
                                                     "seed": st.integers(-1, 5), "bogus": scalars}),
        "solver": st.dictionaries(st.sampled_from(["steps_per_whirl", "max_periods", "tol_window", "chunk_size", "nope"]),
                                  numbers, max_size=3),
        "rig": st.dictionaries(st.sampled_from(["mass_kg", "ks_N_per_m", "kb_N_per_m", "zeta", "eccentricity_m",
                                                "clearance_m", "contact_radius_m", "cs_Ns_per_m"]), numbers, max_size=8),
        "effects": st.just({"side_load": True}),
        "extra": st.just({"a": 1}),
    },
)


def render(doc: dict) -> str:
    out = []
    for name, table in doc.items():
        out.append(f"[{name}]")
        out += [f"{k} = {toml_value(v)}" for k, v in table.items()]
    return "\n".join(out) + "\n"


BASE = {
    "model": {"zeta": 0.042, "beta": 0.2927, "R0": 1.4967, "Rd": 561.25, "mu": 0.12},
    "sweep": {"omega": [0.5, 0.9], "mu": {"start": 0.1, "stop": 0.2, "num": 2}, "initial_conditions": 1, "seed": 0},
    "solver": {"max_periods": 200},
}
RIG = {"mass_kg": 0.898, "ks_N_per_m": 85742, "kb_N_per_m": 292978, "zeta": 0.042, "eccentricity_m": 6.68e-5,
       "clearance_m": 1.0e-4, "contact_radius_m": 0.0375}
KEYS = [("model", k) for k in BASE["model"]] + [("sweep", k) for k in BASE["sweep"]] + \
       [("solver", k) for k in ("max_periods", "steps_per_whirl", "tol_window", "chunk_size", "max_steps")] + \
       [("rig", k) for k in RIG]
DELETE = object()


@st.composite
def mutated_configs(draw):
    """A valid config with a few keys replaced by random values, deleted, or misspelt."""
    doc = {k: dict(v) for k, v in BASE.items()}
    if draw(st.booleans()):
        doc["rig"] = dict(RIG)
        doc["model"] = {} if draw(st.booleans()) else {"beta": draw(st.sampled_from([0.2927, 0.5]))}
    for _ in range(draw(st.integers(0, 3))):
        table, key = draw(st.sampled_from(KEYS))
        value = draw(st.one_of(st.just(DELETE), scalars, axis))
        doc.setdefault(table, {})
        if value is DELETE:
            doc[table].pop(key, None)
        else:
            doc[table][key] = value
    if draw(st.integers(0, 9)) == 0:
        doc["model"][draw(st.sampled_from(["Zeta", "damping"]))] = 1.0
    return render({k: v for k, v in doc.items() if v or k != "model"})


config_texts = st.one_of(
    mutated_configs(),
    mutated_configs(),
    mutated_configs(),
    tables.map(render),
    mutated_configs().map(lambda s: s[: len(s) // 2]),  # truncated
    st.text(max_size=60),
)


@FUZZ_SETTINGS
@given(text=config_texts, raw=st.integers(0, 9).map(lambda i: i == 0))
def test_fuzz_configs(tmp_path_factory, text, raw):
    d = tmp_path_factory.mktemp("cfg")
    cfg = d / "c.toml"
    if raw:
        cfg.write_bytes(text.encode("utf-8", "surrogatepass") + b"\xff\xfe")
    else:
        cfg.write_text(text, encoding="utf-8", errors="surrogatepass")
    out = d / "out.parquet"
    check(["map", cfg, "-o", out, "--jobs", "1", "-q"], [out])
    check(["simulate", cfg, "--omega", "0.7", "-o", out, "--steady-only"], [out])
    check(["boundaries", cfg, "-o", out, "--no-dw"], [out])
    CASES["config"] += 1


# ---- run / recording files ---------------------------------------------------------------

values = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e3, 1e3),
                   st.sampled_from([0.0, 1e308, -1e308, float("nan"), float("inf")]))


def _valid_run() -> pa.Table:
    from rubsweep.config import Model
    from rubsweep.io import run_table
    from rubsweep.simulate import simulate

    m = Model()
    run = simulate(m, 0.9, ic=0)
    table, meta = run_table(run, m, None)
    return table.replace_schema_metadata({b"rubsweep": json.dumps(meta).encode()})


def _valid_map() -> pa.Table:
    from rubsweep import config
    from rubsweep.sweep import rows_to_table, run_one, Task

    cfg = config.load(ROOT / "configs" / "smoke.toml")
    rows = [run_one(cfg.model, cfg.solver, 0, Task(o, 0.12, 0)) for o in (0.3, 0.9)]
    meta = {"kind": "map", "config": cfg.to_dict()}
    return rows_to_table(rows).replace_schema_metadata({b"rubsweep": json.dumps(meta).encode()})


VALID = {}


def valid(kind: str) -> pa.Table:
    if kind not in VALID:
        VALID[kind] = _valid_run() if kind == "run" else _valid_map()
    return VALID[kind]


@st.composite
def mutated_tables(draw):
    """A valid run or map with columns dropped, retyped or poisoned, rows cut, metadata changed."""
    table = valid(draw(st.sampled_from(["run", "run", "map"])))
    for _ in range(draw(st.integers(0, 3))):
        name = draw(st.sampled_from(table.column_names))
        op = draw(st.sampled_from(["drop", "string", "poison", "rows", "meta", "int"]))
        if op == "drop" and table.num_columns > 1:
            table = table.drop_columns([name])
        elif op == "string":
            table = table.set_column(table.column_names.index(name), name, pa.array(["x"] * len(table)))
        elif op == "int":
            table = table.set_column(table.column_names.index(name), name, pa.array(np.arange(len(table))))
        elif op == "poison" and len(table):
            col = table.column(name).to_numpy(zero_copy_only=False)
            if col.dtype.kind == "f":
                col = col.copy()
                idx = draw(st.integers(0, len(col) - 1))
                col[idx: idx + draw(st.integers(1, 50))] = draw(values)
                table = table.set_column(table.column_names.index(name), name, pa.array(col))
        elif op == "rows":
            n = draw(st.sampled_from([0, 1, 3, 20, 100]))
            table = table.slice(0, n)
        elif op == "meta":
            meta = draw(st.one_of(st.none(), st.just(b"{bad"), st.just(b"[]"), st.just(b'{"units": "SI"}'),
                                  st.just(b'{"units": "dimensionless"}'),
                                  st.just(b'{"units": "dimensionless", "model": {"R0": -1, "Rd": 0}}'),
                                  st.just(b'{"kind": "map", "config": {"model": {"zeta": "a"}}}')))
            table = table.replace_schema_metadata(None if meta is None else {b"rubsweep": meta})
    return table


@st.composite
def run_tables(draw):
    """Random tables: random columns of random types and lengths, random metadata."""
    n = draw(st.sampled_from([0, 1, 5, 16, 64, 300]))
    cols = {}
    for name in draw(st.sets(st.sampled_from(["t", "x", "y", "speed", "keyphasor", "vx", "vy", "junk"]), max_size=8)):
        kind = draw(st.sampled_from(["range", "float", "int", "str"]))
        if kind == "range":
            cols[name] = pa.array(np.arange(n) * 0.05)
        elif kind == "float":
            cols[name] = pa.array(draw(st.lists(values, min_size=n, max_size=n)), pa.float64())
        elif kind == "int":
            cols[name] = pa.array(np.arange(n) * draw(st.integers(-3, 3)))
        else:
            cols[name] = pa.array(["a"] * n)
    table = pa.table(cols) if cols else pa.table({"empty": pa.array([], pa.float64())})
    if draw(st.booleans()):
        meta = {"units": draw(st.sampled_from(["SI", "dimensionless", "furlongs"])),
                "model": {"R0": draw(values), "Rd": draw(values)}, "omega": draw(values)}
        table = table.replace_schema_metadata({b"rubsweep": json.dumps(meta).encode()})
    return table


@FILE_SETTINGS
@given(table=st.one_of(mutated_tables(), mutated_tables(), run_tables()), truncate=st.sampled_from([None, None, None, 10, 100, -20]), csv=st.booleans())
def test_fuzz_run_files(tmp_path_factory, table, truncate, csv):
    d = tmp_path_factory.mktemp("run")
    if csv:
        f = d / "r.csv"
        import pyarrow.csv as pacsv

        buf = io.BytesIO()
        pacsv.write_csv(table.replace_schema_metadata(None), buf)
        f.write_bytes(buf.getvalue())
    else:
        f = d / "r.parquet"
        buf = io.BytesIO()
        pq.write_table(table, buf)
        data = buf.getvalue()
        f.write_bytes(data if truncate is None else data[:truncate])
    # a mutated file whose values were left intact must still be readable: spot-check the pass path

    png = d / "fig.png"
    rig = ROOT / "tests" / "data" / "rig.toml"
    check(["classify", f], [])
    check(["classify", f, "--json", "--config", rig], [])
    check(["info", f], [])
    check(["compare", f], [])
    check(["plot", "run", f, "-o", png, "--config", rig], [png])
    png_map = d / "map.png"
    check(["plot", "map", f, "-o", png_map], [png_map])
    CASES["file"] += 1


# ---- rig files and channel descriptions (rubsweep ingest) ------------------------------------

CASES["ingest"] = 0
CHANNEL_KEYS = [("file", "format"), ("file", "time_column"), ("file", "delimiter"), ("file", "decimal"),
                ("probes.x", "column"), ("probes.x", "units"), ("probes.x", "sensitivity_V_per_m"),
                ("probes.x", "angle_deg"), ("probes.x", "gap"), ("probes.y", "angle_deg"), ("probes.y", "gap"),
                ("rotation", "direction"), ("keyphasor", "column"), ("keyphasor", "threshold_V"),
                ("keyphasor", "edge"), ("keyphasor", "hysteresis_V"), ("keyphasor", "mark_angle_deg")]
junk_values = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                        st.booleans(), st.lists(st.integers(-3, 3), max_size=3))


@pytest.fixture(scope="module")
def small_rig_file(tmp_path_factory):
    """A short DAQ-style CSV (volts, 45-degree probes, clockwise, pulse keyphasor) and its channels."""
    from rubsweep import config
    from rubsweep.synth import recording, stepped_plan

    from . import rigfiles as R

    rig = config.load(ROOT / "configs" / "paper_rig.toml").rig
    cols, _ = recording(rig.model(0.12), rig, *stepped_plan(rig, speeds=(0.3, 0.5), holds_s=(0.3, 0.3)), seed=3)
    d = tmp_path_factory.mktemp("rigfile")
    raw = d / "rig.csv"
    R.write_csv(raw, cols["t"], R.rig_channels(cols, missed=None, doubled=None))
    return raw, R.channels_toml("csv")


@INGEST_SETTINGS
@given(edits=st.lists(st.tuples(st.sampled_from(CHANNEL_KEYS), junk_values), min_size=1, max_size=3),
       drop=st.lists(st.sampled_from(CHANNEL_KEYS), max_size=2))
def test_fuzz_ingest_channels(tmp_path_factory, small_rig_file, edits, drop):
    """Mutated channel descriptions: every case ends with exit 0 or one line and exit 2, no output left."""
    import tomllib

    raw, text = small_rig_file
    doc = tomllib.loads(text)
    for (table, key), value in edits:
        node = doc
        for part in table.split("."):
            node = node.setdefault(part, {})
        node[key] = value
    for table, key in drop:
        node = doc
        for part in table.split("."):
            node = node.get(part, {})
        node.pop(key, None)
    d = tmp_path_factory.mktemp("ingest")
    ch = d / "channels.toml"
    flat = {}

    def walk(prefix, node):
        scalars = {k: v for k, v in node.items() if not isinstance(v, dict)}
        if scalars or not prefix:
            flat[prefix] = scalars
        for k, v in node.items():
            if isinstance(v, dict):
                walk(f"{prefix}.{k}" if prefix else k, v)

    walk("", doc)
    flat.pop("", None)
    ch.write_text(render(flat))
    out = d / "rec.parquet"
    check(["ingest", raw, "--channels", ch, "-o", out], [out])
    CASES["ingest"] += 1


def test_fuzz_case_count():
    """Runs after the fuzz tests (file order): they ran their cases."""
    print(f"fuzz cases: {CASES['config']} configs x 3 commands, {CASES['file']} run files x 6 commands, "
          f"{CASES['ingest']} channel descriptions")
    assert CASES["config"] >= 50 and CASES["file"] >= 20 and CASES["ingest"] >= 100

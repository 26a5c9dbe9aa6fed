"""The command line as a user meets it: the smoke sweep through the real CLI, and bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import defaultdict

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from rubsweep.cli import app

from .conftest import ROOT

runner = CliRunner()
PAPER = ROOT / "configs" / "paper.toml"
SMOKE = ROOT / "configs" / "smoke.toml"


def cli(*args):
    return subprocess.run([sys.executable, "-m", "rubsweep.cli", *map(str, args)], capture_output=True, text=True, timeout=600)


def test_smoke_sweep_through_the_cli(tmp_path):
    """A coarse grid through the real CLI: every regime of the paper appears where it should."""
    out = tmp_path / "smoke.parquet"
    r = cli("map", SMOKE, "-o", out, "--jobs", "2")
    assert r.returncode == 0, r.stderr
    table = pq.read_table(out)
    meta = json.loads(table.schema.metadata[b"rubsweep"])
    assert meta["config"]["model"]["zeta"] == 0.042 and "versions" in meta and "solver" in meta
    assert len(table) == 5 * 3 * 3
    cells = defaultdict(set)
    for row in table.to_pylist():
        cells[(row["omega"], row["mu"])].add(row["regime"])
    assert cells[(0.04, 0.12)] == {"no_rub", "backward_whirl"}
    assert cells[(0.7, 0.05)] == {"full_annular"}
    assert "partial" in cells[(0.875, 0.12)]
    assert cells[(1.2, 0.12)] == {"no_rub", "backward_whirl"}
    assert cells[(0.7, 0.3)] == {"backward_whirl"}
    assert not (tmp_path / "smoke.parquet.parts").exists()
    for col in ("omega", "mu", "ic", "regime", "contact_state", "contact_fraction", "r_min", "r_max", "r_mean",
                "dominant_frequency", "fwd_1x", "bwd_1x", "whirl_speed", "rolling_fraction", "detail"):
        assert col in table.column_names


def test_simulate_then_classify(tmp_path):
    run = tmp_path / "run.parquet"
    r = runner.invoke(app, ["simulate", str(PAPER), "--omega", "0.7", "--mu", "0.12", "--ic", "rest", "-o", str(run)])
    assert r.exit_code == 0, r.output
    t = pq.read_table(run)
    for col in ("t", "x", "y", "speed"):
        assert col in t.column_names
    r = runner.invoke(app, ["classify", str(run), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["regime"] == "full_annular" and d["contact_state"] == "slipping"
    assert d["features"]["contact_fraction"] == 1.0
    r = runner.invoke(app, ["classify", str(run)])
    assert r.exit_code == 0 and "full_annular" in r.output


def test_classify_si_recording_with_rig_config(tmp_path):
    """An SI recording (metres, seconds, rad/s) through the same classifier, rig from --config."""
    run = tmp_path / "run.parquet"
    r = runner.invoke(app, ["simulate", str(PAPER), "--omega", "1.2", "--mu", "0.12", "--ic", "backward", "-o", str(run)])
    assert r.exit_code == 0, r.output
    t = pq.read_table(run)
    meta = json.loads(t.schema.metadata[b"rubsweep"])
    e, w0 = 6.68e-5, 571.1883
    steady = t.filter(pa.compute.greater_equal(t["t"], meta["steady_start_tau"]))
    rec = pa.table({"t": steady["t"].to_numpy() / w0, "x": steady["x"].to_numpy() * e,
                    "y": steady["y"].to_numpy() * e, "speed": steady["speed"].to_numpy() * w0})
    pq.write_table(rec, tmp_path / "rec.parquet")
    rig = tmp_path / "rig.toml"
    rig.write_text("[rig]\nmass_kg = 0.898\nks_N_per_m = 85742\nkb_N_per_m = 292978\nzeta = 0.042\n"
                   "eccentricity_m = 6.68e-5\nclearance_m = 1.0e-4\ncontact_radius_m = 0.0375\nmu = 0.12\n")
    r = runner.invoke(app, ["classify", str(tmp_path / "rec.parquet"), "--config", str(rig), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["regime"] == "backward_whirl" and d["contact_state"] == "rolling"
    r = runner.invoke(app, ["classify", str(tmp_path / "rec.parquet")])
    assert r.exit_code == 2 and "--config" in r.output


def test_help_has_examples():
    r = runner.invoke(app, ["--help"])
    assert r.exit_code == 0 and "rubsweep map configs/paper.toml" in r.output
    for cmd in ("map", "simulate", "classify", "info"):
        r = runner.invoke(app, [cmd, "--help"])
        assert r.exit_code == 0 and "Example" in r.output, cmd


BAD_CONFIGS = {
    "malformed": ("[model\nzeta = 0.04", "malformed TOML"),
    "unknown key": ("[model]\nzeta = 0.042\nbeta = 0.29\nR0 = 1.5\nRd = 561\ndamping = 3\n", "'damping'"),
    "wrong type": ('[model]\nzeta = "low"\nbeta = 0.29\nR0 = 1.5\nRd = 561\n', "[model] zeta: must be a number"),
    "negative damping": ("[model]\nzeta = -0.1\nbeta = 0.29\nR0 = 1.5\nRd = 561\n", "[model] zeta: must be >= 0"),
    "zero clearance": ("[model]\nzeta = 0.04\nbeta = 0.29\nR0 = 0\nRd = 561\n", "[model] R0: must be > 0"),
    "empty grid": ("[model]\nzeta = 0.04\nbeta = 0.29\nR0 = 1.5\nRd = 561\n[sweep]\nomega = []\nmu = [0.1]\n", "[sweep] omega: is empty"),
    "reversed grid": ("[model]\nzeta = 0.04\nbeta = 0.29\nR0 = 1.5\nRd = 561\n[sweep]\nomega = {start = 1.0, stop = 0.1, num = 5}\nmu = [0.1]\n", "reversed"),
    "unknown table": ("[modle]\nzeta = 0.04\n", "unknown table [modle]"),
    "rig contradicts model": ("[model]\nbeta = 0.5\n[rig]\nmass_kg = 0.898\nks_N_per_m = 85742\nkb_N_per_m = 292978\nzeta = 0.042\n"
                              "eccentricity_m = 6.68e-5\nclearance_m = 1.0e-4\ncontact_radius_m = 0.0375\n[sweep]\nomega=[0.5]\nmu=[0.1]\n",
                              "[model] beta: 0.5 contradicts"),
}


@pytest.mark.parametrize("name", list(BAD_CONFIGS))
def test_bad_config_is_one_line_exit_2_and_nothing_written(tmp_path, name):
    text, expected = BAD_CONFIGS[name]
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    out = tmp_path / "map.parquet"
    r = runner.invoke(app, ["map", str(cfg), "-o", str(out), "--jobs", "1"])
    assert r.exit_code == 2, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.output
    assert str(cfg) in lines[0] and expected in lines[0]
    assert not out.exists() and not (tmp_path / "map.parquet.parts").exists()


def test_bad_run_files(tmp_path):
    cases = {}
    cases["missing"] = tmp_path / "nope.parquet"
    junk = tmp_path / "junk.parquet"
    junk.write_bytes(b"this is not parquet")
    cases["not parquet"] = junk
    no_x = tmp_path / "nox.parquet"
    pq.write_table(pa.table({"t": [float(i) for i in range(32)], "y": [0.0] * 32}), no_x)
    cases["no x"] = no_x
    nan = tmp_path / "nan.parquet"
    pq.write_table(pa.table({"t": [float(i) for i in range(32)], "x": [float("nan")] * 32, "y": [0.0] * 32}), nan)
    cases["nan"] = nan
    expected = {"missing": "no such file", "not parquet": "not a readable Parquet", "no x": "missing column 'x'",
                "nan": "NaN"}
    for name, path in cases.items():
        r = runner.invoke(app, ["classify", str(path)])
        assert r.exit_code == 2, (name, r.output)
        assert len(r.output.strip().splitlines()) == 1 and str(path) in r.output and expected[name] in r.output, r.output


def test_simulate_rejects_bad_options(tmp_path):
    out = tmp_path / "run.parquet"
    for args, expected in [(["--omega", "-1"], "--omega"), (["--omega", "0.5", "--ic", "sideways"], "--ic")]:
        r = runner.invoke(app, ["simulate", str(PAPER), *args, "-o", str(out)])
        assert r.exit_code == 2 and expected in r.output, r.output
        assert not out.exists()


@pytest.mark.slow
def test_ctrl_c_then_resume(tmp_path):
    """A real SIGINT to `rubsweep map`: exit 130, finished runs kept, --resume completes the map."""
    import signal
    import time

    cfg = tmp_path / "grid.toml"
    # parts of 8 runs: three are written within a second of the start, and 1,080 runs are left to resume
    cfg.write_text(PAPER.read_text().replace("num = 27", "num = 30").replace("[sweep]", "[solver]\nchunk_size = 8\n\n[sweep]"))
    out = tmp_path / "map.parquet"
    parts = tmp_path / "map.parquet.parts"
    # as from a terminal: a test run in the background (nohup ... &) starts with SIGINT ignored, which
    # a child would inherit, and then no Ctrl-C reaches it
    p = subprocess.Popen([sys.executable, "-m", "rubsweep.cli", "map", str(cfg), "-o", str(out), "--jobs", "2"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 300  # a fresh clone compiles the kernels first (no numba cache yet)
    while time.time() < deadline and len(list(parts.glob("part-*.parquet"))) < 3 and p.poll() is None:
        time.sleep(0.05)
    assert p.poll() is None, "the map finished before the interrupt: make the grid larger"
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "--resume" in err and "Traceback" not in err
    assert not out.exists() and len(list(parts.glob("part-*.parquet"))) >= 3
    r = cli("map", cfg, "-o", out, "--jobs", "2", "--resume")
    assert r.returncode == 0, r.stderr
    t = pq.read_table(out)
    keys = set(zip(t["omega"].to_pylist(), t["mu"].to_pylist(), t["ic"].to_pylist()))
    assert len(t) == len(keys) == 30 * 9 * 4


@pytest.mark.slow
def test_boundaries_compare_and_plots(tmp_path):
    curves = tmp_path / "curves.parquet"
    r = runner.invoke(app, ["boundaries", str(SMOKE), "-o", str(curves), "--jobs", "1"])
    assert r.exit_code == 0, r.output
    t = pq.read_table(curves)
    assert {"omega_l", "omega_u", "saddle_node", "hopf", "df", "dw"} <= set(t.column("curve").to_pylist())
    mp = tmp_path / "map.parquet"
    assert runner.invoke(app, ["map", str(SMOKE), "-o", str(mp), "--jobs", "1"]).exit_code == 0
    r = runner.invoke(app, ["compare", str(mp), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["cells"] == 15 and 0.0 <= d["agreement"] <= 1.0
    ref = ROOT / "tests" / "data" / "reference.toml"
    png, svg = tmp_path / "map.png", tmp_path / "map.svg"
    r = runner.invoke(app, ["plot", "map", str(mp), "--boundaries", str(curves), "--observations", str(ref),
                            "-o", str(png), "-o", str(svg)])
    assert r.exit_code == 0, r.output
    assert png.read_bytes()[:4] == b"\x89PNG" and b"<svg" in svg.read_bytes()[:500]
    run = tmp_path / "run.parquet"
    assert runner.invoke(app, ["simulate", str(PAPER), "--omega", "0.6", "--mu", "0.1", "--ic", "backward", "-o", str(run)]).exit_code == 0
    fig = tmp_path / "run.png"
    r = runner.invoke(app, ["plot", "run", str(run), "-o", str(fig)])
    assert r.exit_code == 0, r.output
    assert fig.stat().st_size > 10_000
    # a run is not a map
    r = runner.invoke(app, ["compare", str(run)])
    assert r.exit_code == 2 and "not a rubsweep map" in r.output


def test_map_with_effects_table(tmp_path):
    """A regime map of a corrected model: [effects] with SI parameters switches terms on in the kernel."""
    cfg = tmp_path / "eff.toml"
    rig = (ROOT / "tests" / "data" / "rig.toml").read_text()
    cfg.write_text(rig + "\n[effects]\nside_load = { force_N = 3.0, angle_deg = -90 }\n\n[sweep]\nomega = [0.3]\nmu = [0.12]\ninitial_conditions = 1\n")
    out = tmp_path / "m.parquet"
    r = runner.invoke(app, ["map", str(cfg), "-o", str(out), "--jobs", "1"])
    assert r.exit_code == 0, r.output
    assert len(pq.read_table(out)) == 1
    # a 3 N side load on ks = 85.7 kN/m shifts the orbit centre by F/ks = 35 um = 0.52 e
    from rubsweep import config as C
    from rubsweep.simulate import simulate
    c = C.load(cfg)
    run = simulate(c.model, 0.3)
    assert abs(complex(run.features["x_mean"], run.features["y_mean"])) == pytest.approx(3.0 / 85742 / 6.68e-5, rel=0.05)
    r = runner.invoke(app, ["compare", str(out)])
    assert r.exit_code == 0 and "effects" in r.output
    cfg.write_text(rig + "\n[effects]\nprobe_runout = { amplitude_m = 1e-6, phase_deg = 0 }\n")
    r = runner.invoke(app, ["simulate", str(cfg), "--omega", "0.5", "-o", str(out)])
    assert r.exit_code == 2 and "measurement effect" in r.output


def test_diagnose_rejects_an_unknown_effect(tmp_path):
    """--effects with a name outside the catalogue: one line naming the option, the bad name and
    the catalogue, exit 2, before the recording is read, and no report written."""
    out = tmp_path / "report.json"
    r = runner.invoke(app, ["diagnose", str(tmp_path / "missing.parquet"), "--config", str(ROOT / "configs" / "paper_rig.toml"),
                            "--effects", "side_load,side_lod", "--json", str(out)])
    assert r.exit_code == 2, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and "--effects" in lines[0] and "side_lod" in lines[0] and "stator_offset" in lines[0]
    assert not out.exists()

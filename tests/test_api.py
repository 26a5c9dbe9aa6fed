"""The library API (``import rubsweep as rs``): each function against the command that calls it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

import rubsweep as rs
from rubsweep import config
from rubsweep.cli import app
from rubsweep.synth import recording, stepped_plan

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "configs" / "smoke.toml"
PAPER = ROOT / "configs" / "paper.toml"
RIG_CFG = ROOT / "configs" / "paper_rig.toml"
runner = CliRunner()


def cli(*args):
    r = runner.invoke(app, [str(a) for a in args])
    assert r.exit_code == 0, r.output
    return r.output


def same_tables(a: pa.Table, b: pa.Table):
    assert a.column_names == b.column_names
    for c in a.column_names:
        x, y = a.column(c).to_pylist(), b.column(c).to_pylist()
        if x and isinstance(x[0], float):
            np.testing.assert_array_equal(np.array(x, float), np.array(y, float), err_msg=c)
        else:
            assert x == y, c


def test_the_names_are_the_api():
    assert set(rs.__all__) >= {"load_config", "run_map", "RegimeMap", "simulate", "classify", "boundaries",
                               "branches", "read", "ingest", "diagnose"}
    for name in rs.__all__:
        assert callable(getattr(rs, name)) or name == "__version__", name
        assert getattr(rs, name).__doc__ or name == "__version__", name


def test_load_config_from_a_path_or_toml_text():
    a, b = rs.load_config(PAPER), rs.load_config(PAPER.read_text())
    assert a.to_dict() == b.to_dict() == config.load(PAPER).to_dict()
    with pytest.raises(rs.InputError, match="zeta"):
        rs.load_config("[model]\nmu = 0.1\n")


def test_run_map_is_rubsweep_map(tmp_path):
    cli("map", SMOKE, "-o", tmp_path / "m.parquet", "--jobs", "1", "-q")
    m = rs.run_map(SMOKE, jobs=1, progress=False)
    same_tables(m.table, pq.read_table(tmp_path / "m.parquet"))
    assert isinstance(rs.read(tmp_path / "m.parquet"), rs.RegimeMap)
    assert sum(len(v) for v in m.cells().values()) >= len(m.cells())
    assert "runs" in repr(m)
    fig = m.plot()
    assert fig.axes and m.plot(tmp_path / "map.png").stat().st_size > 10_000


def test_simulate_and_classify_are_their_commands(tmp_path):
    cli("simulate", PAPER, "--omega", 0.7, "--mu", 0.12, "--ic", "rest", "-o", tmp_path / "cli.parquet")
    run = rs.simulate(PAPER, 0.7, 0.12, ic="rest")
    run.write(tmp_path / "api.parquet")
    same_tables(pq.read_table(tmp_path / "api.parquet"), pq.read_table(tmp_path / "cli.parquet"))
    assert rs.classify(run).regime == "full_annular"
    d = json.loads(cli("classify", tmp_path / "cli.parquet", "--json"))
    res = rs.classify(tmp_path / "cli.parquet").to_dict()
    assert res["regime"] == d["regime"] == "full_annular" and res["features"] == d["features"]


def test_boundaries_and_branches_are_their_commands(tmp_path):
    cli("boundaries", PAPER, "--no-dw", "-o", tmp_path / "b.parquet")
    table, meta = rs.boundaries(PAPER, dw=False)
    same_tables(table, pq.read_table(tmp_path / "b.parquet"))
    assert rs.read(tmp_path / "b.parquet").num_rows == table.num_rows
    cli("branches", PAPER, "--mu", 0.12, "--starts", 0, "-o", tmp_path / "br.parquet")
    br = rs.branches(PAPER, mu=0.12, starts=0)
    same_tables(br.table, pq.read_table(tmp_path / "br.parquet"))
    back = rs.read(tmp_path / "br.parquet")
    assert isinstance(back, rs.Branches) and [e["event"] for e in back.events()] == [e["event"] for e in br.events()]
    meta = rs.info(tmp_path / "br.parquet")
    assert meta["kind"] == "branches" and meta["rows"] == br.table.num_rows and "r_max" in meta["columns"]
    assert "kind" in cli("info", tmp_path / "br.parquet")
    assert br.plot(tmp_path / "br.png").stat().st_size > 10_000 and br.plot().get_size_inches()[0] > 5


def small_recording(path: Path) -> Path:
    rig = config.load(RIG_CFG).rig
    cols, meta = recording(rig.model(0.12), rig, *stepped_plan(rig, speeds=(0.3, 0.5, 0.65), holds_s=0.4),
                           effect="side_load", params={"force_N": 3.0, "angle_deg": -90.0}, seed=3, fs_hz=5000.0)
    meta.pop("noise_m", None)
    pq.write_table(pa.table(cols).replace_schema_metadata({b"rubsweep": json.dumps(meta).encode()}), path)
    return path


@pytest.mark.slow  # two end-to-end diagnoses (12 s)
def test_diagnose_is_rubsweep_diagnose(tmp_path):
    rec = small_recording(tmp_path / "rec.parquet")
    out = cli("diagnose", rec, "--config", RIG_CFG, "--effects", "side_load", "--jobs", 1, "--json", tmp_path / "r.json",
              "--corrected-config", tmp_path / "fixed.toml")
    rep = rs.diagnose(rec, RIG_CFG, jobs=1, effects=["side_load"])
    d = json.loads((tmp_path / "r.json").read_text())
    assert rep.verdict.effect == d["verdict"]["effect"] == "side_load"
    assert rep.verdict.parameters == d["verdict"]["parameters"]
    assert rep.verdict.parameters["force_N"] == pytest.approx(3.0, rel=0.05)
    assert rep.to_dict()["verdict"] == d["verdict"]
    # a person reads um, rad/s with rpm and degrees; the JSON keeps SI with the unit in each key or entry
    assert " um " in out and " rpm)" in out and "angle = -90" in out and " deg" in out
    assert d["mismatch"] and all(m["unit"] in ("m", "1") for m in d["mismatch"])
    assert "speed_rad_s" in d["mismatch"][0] and "force_N" in d["verdict"]["parameters"]
    fixed = rep.corrected_config()
    assert rs.load_config(fixed).effects == rs.load_config(tmp_path / "fixed.toml").effects
    page = rep._repr_html_()
    assert page.startswith("<iframe srcdoc=") and "Verdict: side_load" in rep.html()
    assert rep.html() is rep.html()  # drawn once: a notebook's display and a save draw nothing again
    figs = rep.figures()
    assert figs and all(f.get_size_inches()[0] > 3 for f in figs)
    with pytest.raises(rs.InputError, match="not an effect of the catalogue"):
        rs.diagnose(rec, RIG_CFG, effects=["wobble"])


def test_ingest_is_rubsweep_ingest(tmp_path):
    from . import rigfiles as R

    rig = config.load(RIG_CFG).rig
    cols, _ = recording(rig.model(0.12), rig, *stepped_plan(rig, speeds=(0.3, 0.5), holds_s=0.3), seed=5,
                        fs_hz=5000.0)
    raw = tmp_path / "rig.csv"
    R.write_csv(raw, cols["t"], R.rig_channels(cols))
    ch = tmp_path / "channels.toml"
    ch.write_text(R.channels_toml("csv"))
    cli("ingest", raw, "--channels", ch, "-o", tmp_path / "cli.parquet")
    run = rs.ingest(raw, ch)
    run.write(tmp_path / "api.parquet")
    same_tables(pq.read_table(tmp_path / "api.parquet"), pq.read_table(tmp_path / "cli.parquet"))
    assert run.meta["ingest_report"]


def test_compare_sweep_speed_synth_and_identify_are_their_commands(tmp_path):
    cli("map", SMOKE, "-o", tmp_path / "m.parquet", "--jobs", "1", "-q")
    d = json.loads(cli("compare", tmp_path / "m.parquet", "--json"))
    assert rs.compare(tmp_path / "m.parquet").to_dict() == d
    cli("sweep-speed", PAPER, "--mu", 0.05, "--from", 0.4, "--to", 0.5, "--rate", 1e-3, "-o", tmp_path / "s.parquet")
    (run,) = rs.sweep_speed(PAPER, mu=0.05, start=0.4, stop=0.5, rate=1e-3)
    table, _ = run.table(run.model, run.config, "forward")
    same_tables(table, pq.read_table(tmp_path / "s.parquet"))
    cli("synth-recording", RIG_CFG, "--effect", "side_load", "--param", "force_N=3", "--param", "angle_deg=-90",
        "--fs", 2000, "-o", tmp_path / "rec.parquet")
    rec, truth = rs.synth_recording(RIG_CFG, effect="side_load", params={"force_N": 3, "angle_deg": -90}, fs_hz=2000)
    rec.write(tmp_path / "api_rec.parquet")
    a, b = pq.read_table(tmp_path / "api_rec.parquet"), pq.read_table(tmp_path / "rec.parquet")
    same_tables(a, b)
    assert truth == json.loads((tmp_path / "rec.truth.json").read_text())
    ref = ROOT.parent / "shared" / "paper" / "reference.toml"
    if ref.exists():
        d = json.loads(cli("identify", "stiffness", ref, "--json"))
        res = rs.identify_stiffness(ref)
        assert [v.value for v in res.values] == [v["value"] for v in d["values"]] and "[rig]" in res.config_text
    d = json.loads(cli("identify", "friction", tmp_path / "rec.parquet", "--config", RIG_CFG, "--json"))
    assert rs.identify_friction(tmp_path / "rec.parquet", RIG_CFG).to_dict() == d

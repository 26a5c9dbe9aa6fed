"""The redesign changed no behaviour: maps made before it (tests/data/before_redesign, by commit
c3ab2fc) come out the same, row for row; and the bugs found on the way stay fixed."""

from __future__ import annotations

import json
import math

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from rubsweep import config
from rubsweep.cli import app
from rubsweep.sweep import run_map

from .conftest import ROOT

runner = CliRunner()
BEFORE = ROOT / "tests" / "data" / "before_redesign"
MAPS = {"smoke": ROOT / "configs" / "smoke.toml", "effects_small": BEFORE / "effects_small.toml",
        "stribeck_small": BEFORE / "stribeck_small.toml", "mount_small": BEFORE / "mount_small.toml"}


@pytest.mark.parametrize("name", list(MAPS))
def test_maps_equal_those_made_before_the_redesign(tmp_path, name):
    """Same regime, contact state, status and transient periods in every row; the features equal
    to 1e-6 wherever the run converged. A run that reaches the period cap unconverged is chaotic
    partial rub: its statistics are a sample of the attractor that round-off moves (the kernel's
    fast-math may reassociate differently), so only its regime must agree."""
    out = tmp_path / "map.parquet"
    run_map(config.load(MAPS[name]), out, jobs=1)
    old = pq.read_table(BEFORE / f"{name}.parquet").to_pylist()
    new = pq.read_table(out).to_pylist()
    assert len(old) == len(new)
    for a, b in zip(old, new):
        where = (a["omega"], a["mu"], a["ic"])
        for k in ("omega", "mu", "ic", "regime", "contact_state", "status"):
            assert a[k] == b[k], (where, k, a[k], b[k])
        if a["status"] == "cap":
            continue
        assert a["periods"] == b["periods"], where
        for k, v in a.items():
            if isinstance(v, float) and math.isfinite(v):
                assert b[k] == pytest.approx(v, rel=1e-6, abs=1e-9), (where, k)


def test_stribeck_model_survives_metadata_and_resume(tmp_path):
    """Bug 1: [model] mu_static and v_stribeck are in a map's metadata and its resume identity;
    compare and plot map rebuild the Stribeck model, and a resume with another law is refused."""
    cfgp = BEFORE / "stribeck_small.toml"
    out = tmp_path / "map.parquet"
    r = runner.invoke(app, ["map", str(cfgp), "-o", str(out), "--jobs", "1", "-q"])
    assert r.exit_code == 0, r.output
    meta = json.loads(pq.read_table(out).schema.metadata[b"rubsweep"])
    assert meta["config"]["model"]["mu_static"] == 0.2 and meta["config"]["model"]["v_stribeck"] == 50.0
    from rubsweep.cli import _map_input

    _, cfg = _map_input(out)
    assert cfg.model.term("mu_static") == 0.2 and cfg.model.term("v_stribeck") == 50.0
    # an interrupted sweep's parts may not be resumed with another Stribeck speed
    cfg1 = config.load(cfgp)
    pdir = tmp_path / "other.parquet.parts"
    pdir.mkdir()
    from rubsweep.sweep import _write_manifest

    _write_manifest(pdir, cfg1)
    other = tmp_path / "other.toml"
    other.write_text(cfgp.read_text().replace("v_stribeck = 50.0", "v_stribeck = 20.0"))
    r = runner.invoke(app, ["map", str(other), "-o", str(tmp_path / "other.parquet"), "--resume", "-q"])
    assert r.exit_code == 2 and "v_stribeck" in r.output, r.output


def test_map_with_anisotropic_support_reads_back(tmp_path):
    """A map with [effects] anisotropic_support reads back for compare and plot map (its
    metadata holds the nominal model and the effect, not a beta that contradicts the rig)."""
    out = tmp_path / "map.parquet"
    r = runner.invoke(app, ["map", str(BEFORE / "mount_small.toml"), "-o", str(out), "--jobs", "1", "-q"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["compare", str(out)])
    assert r.exit_code == 0, r.output
    from rubsweep.cli import _map_input

    _, cfg = _map_input(out)
    assert cfg.model == config.load(BEFORE / "mount_small.toml").model


def test_simulate_to_csv_then_classify(tmp_path):
    """Bug 2: `simulate -o run.csv` writes CSV (with the metadata on its first line), and
    `classify run.csv` reads it back to the same regime as the Parquet run."""
    for suffix in (".csv", ".parquet"):
        out = tmp_path / f"run{suffix}"
        r = runner.invoke(app, ["simulate", str(ROOT / "configs" / "paper.toml"), "--omega", "0.7", "--mu", "0.12",
                                "-o", str(out)])
        assert r.exit_code == 0, r.output
        r = runner.invoke(app, ["classify", str(out), "--json"])
        assert r.exit_code == 0, r.output
        assert json.loads(r.output)["regime"] == "full_annular"
    assert (tmp_path / "run.csv").read_text().startswith("# rubsweep: {")

"""The views engineers read first (Bode, polar, orbits, shaft centreline, cascade) against closed
forms (the HTML diagnosis report's browser test is in test_diagnose.py)."""

from __future__ import annotations

import math

import numpy as np
import pyarrow as pa
import pytest
from typer.testing import CliRunner

from rubsweep import config, theory
from rubsweep.cli import app
from rubsweep.io import RunData, write
from rubsweep.synth import recording, stepped_plan
from rubsweep.views import recording_views

from .conftest import ROOT

runner = CliRunner()
CFG = config.load(ROOT / "configs" / "paper_rig.toml")
RIG = CFG.rig


@pytest.fixture(scope="module")
def side_loaded():
    cols, meta = recording(RIG.model(0.12), RIG, *stepped_plan(RIG), effect="side_load",
                           params={"force_N": 3.0, "angle_deg": -90.0}, seed=5)
    return cols, meta


def _run(cols, meta):
    return RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta=meta, path="<rec>", speed=cols["speed"],
                   keyphasor=cols["keyphasor"])


def test_bode_and_centreline_follow_the_free_rotor(side_loaded):
    """Below the first contact the 1X vector is the linear response e W^2 / (beta - W^2 + 2i zeta W)
    (amplitude within 1%, phase lag within 1 degree), and the orbit centre is the side load's static
    deflection F / ks (within 2%)."""
    v = recording_views(_run(*side_loaded), CFG)
    m = RIG.model(0.12)
    for om in (0.2, 0.3):
        sel = np.abs(v.vectors.speed / RIG.omega0 - om) < 1e-3
        assert sel.sum() >= 2  # a 0.5 s plateau at 114 rad/s holds nine revolutions
        a = theory.linear_response(m, om) * RIG.eccentricity_m
        assert np.median(v.vectors.amplitude[sel]) == pytest.approx(abs(a), rel=0.01)
        lag = (-math.degrees(np.angle(a))) % 360
        assert abs(((np.median(v.vectors.lag_deg[sel]) - lag) + 180) % 360 - 180) < 1.0
    slow = np.abs(v.vectors.speed / RIG.omega0 - 0.2) < 1e-3
    c = np.median(v.vectors.centre[slow].imag)
    assert c == pytest.approx(-3.0 / RIG.ks_N_per_m, rel=0.02)
    assert v.clearance == RIG.clearance_m and len(v.orbits) == 4 and v.cascade


def test_plot_recording_writes_the_views(tmp_path, side_loaded):
    rec = tmp_path / "rec.parquet"
    write(pa.table(side_loaded[0]), side_loaded[1], rec)
    r = runner.invoke(app, ["plot", "recording", str(rec), "--config", str(ROOT / "configs" / "paper_rig.toml"),
                            "-o", str(tmp_path / "views")])
    assert r.exit_code == 0, r.output
    for name in ("bode", "polar", "orbits", "centreline", "cascade"):
        assert (tmp_path / "views" / f"{name}.png").stat().st_size > 10_000

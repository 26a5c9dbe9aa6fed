"""Recordings as they come off a rig: a synthetic recording written as a DAQ would write it (volts
with the gap, probes at +-45 degrees from the top, Y before X, the shaft turning clockwise, a
negative-going pulse keyphasor with one pulse missed and one doubled, no speed channel, 12.8 kHz),
in each format, is ingested back to the original."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from rubsweep import config
from rubsweep.cli import app
from rubsweep.diagnose.features import plateaus
from rubsweep.ingest import ingest
from rubsweep.synth import recording, stepped_plan

from . import rigfiles as R
from .conftest import ROOT

runner = CliRunner()
CFG = config.load(ROOT / "configs" / "paper_rig.toml")
RIG = CFG.rig
FS = 12_800.0


@pytest.fixture(scope="module")
def original():
    cols, meta = recording(RIG.model(0.12), RIG, *stepped_plan(RIG), effect="side_load",
                           params={"force_N": 3.0, "angle_deg": -90.0}, seed=2, fs_hz=FS)
    meta.pop("noise_m", None)
    return cols, meta


WRITERS = {
    "csv": (".csv", R.write_csv, "csv"),
    "tdms": (".tdms", R.write_tdms, "tdms"),
    "mat_v5": (".mat", R.write_mat, "mat"),
    "mat_v73": (".mat", lambda p, t, c: R.write_mat(p, t, c, v73=True), "mat"),
    "vendor_text": (".txt", R.write_vendor, "vendor_text"),
}


def _rig_file(tmp_path, cols, kind, **kw):
    suffix, writer, fmt = WRITERS[kind]
    raw = tmp_path / f"rig_{kind}{suffix}"
    writer(raw, cols["t"], R.rig_channels(cols, **kw))
    ch = tmp_path / f"channels_{kind}.toml"
    ch.write_text(R.channels_toml(fmt, direction=kw.get("direction", "cw"), mat_names=fmt == "mat"))
    return raw, ch


@pytest.mark.parametrize("kind", list(WRITERS))
def test_rig_file_round_trip(tmp_path, original, kind):
    """Volts, 45-degree probes, Y before X, clockwise, a missed and a doubled pulse, no speed
    channel, 12.8 kHz: ingested, the orbit equals the original to far below the probe noise (1 um),
    the keyphasor marks the same samples, and the keyphasor's speed meets the true one on every
    plateau's steady half within 0.1%."""
    cols, _ = original
    raw, ch = _rig_file(tmp_path, cols, kind)
    ing = ingest(raw, ch)
    c = ing.columns
    assert np.max(np.abs(c["x"] - cols["x"])) < 1e-3 * 1e-6  # 1/1000 of the probe noise
    assert np.max(np.abs(c["y"] - cols["y"])) < 1e-3 * 1e-6
    assert np.array_equal(c["keyphasor"], cols["keyphasor"])
    for p in plateaus(cols["t"], cols["speed"]):
        err = np.abs(c["speed"][p.i0:p.i1] / cols["speed"][p.i0:p.i1] - 1)
        assert np.median(err) < 1e-3, (p.speed, np.median(err))
    k = ing.meta["transforms"]["keyphasor"]
    assert len(k["missed_pulses_inserted_s"]) == 1 and len(k["doubled_pulses_removed_s"]) == 1
    assert ing.meta["transforms"]["frame"]["mirrored"] is True
    assert "phase_sigma" in c and np.all(c["phase_sigma"] > 0)


@pytest.mark.slow
def test_diagnosis_of_the_ingested_rig_file_equals_the_original(tmp_path, original):
    """The rig file (volts, 45-degree probes, a keyphasor with a missed and a doubled pulse, no
    speed channel) gives the verdict and side load that the SI recording it was written from
    holds, to the tolerances of the catalogue test on SI recordings (force within 5%, angle within
    3 degrees): the ingest loses nothing the diagnosis reads."""
    cols, _ = original
    raw, ch = _rig_file(tmp_path, cols, "tdms")
    cfgp = str(ROOT / "configs" / "paper_rig.toml")
    out = tmp_path / "rep.json"
    # among the effects that a wrong probe angle, frame or keyphasor could pass for (a shifted
    # orbit, a shaft-locked error): what is asserted is the ingest, not the catalogue
    r = runner.invoke(app, ["diagnose", str(raw), "--channels", str(ch), "--config", cfgp, "--json", str(out), "--jobs", "1",
                            "--effects", "side_load,probe_runout"])
    assert r.exit_code == 0, r.output
    v = json.loads(out.read_text())["verdict"]
    assert v["effect"] == "side_load" and v["adequate"], v
    assert v["parameters"]["force_N"] == pytest.approx(3.0, rel=0.05)
    assert abs(v["parameters"]["angle_deg"] + 90.0) < 3.0


def test_clockwise_backward_whirl_stays_backward(tmp_path):
    """A rotor in dry friction backward whirl, recorded on a rig whose shaft turns clockwise: the
    raw file's orbit turns the other way, ingested it is backward whirl again."""
    from dataclasses import replace

    from rubsweep.synth import constant_speed

    # a small contact radius keeps the dry whip within a probe's range (R = Omega Rd / w)
    rig = replace(RIG, contact_radius_m=1e-3)
    cfgp = tmp_path / "rig.toml"
    cfgp.write_text(config.toml_text({"rig": rig.to_dict()}))
    cols, meta = recording(rig.model(0.3), rig, *constant_speed(0.8, 0.5 * rig.omega0), seed=4, fs_hz=FS, ic=1)
    raw, ch = _rig_file(tmp_path, cols, "csv", missed=None, doubled=None)
    out = tmp_path / "rec.parquet"
    r = runner.invoke(app, ["ingest", str(raw), "--channels", str(ch), "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "mirrored" in r.output
    r = runner.invoke(app, ["classify", str(out), "--config", str(cfgp), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["regime"] == "backward_whirl", d
    # the raw frame's orbit turns the other way: read with "ccw" it would be forward
    ch.write_text(ch.read_text().replace('direction = "cw"', 'direction = "ccw"'))
    r = runner.invoke(app, ["classify", str(raw), "--channels", str(ch), "--config", str(cfgp), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout[r.stdout.index("{"):])["regime"] != "backward_whirl"


def test_slow_roll_runout_is_subtracted(tmp_path):
    """A once-per-revolution runout of 5 um at 30 degrees, with a slow roll at 25 rad/s first:
    the slow-roll vector is the runout plus the rotor's own (small) response there, and
    subtracting it leaves the rotor's orbit."""
    plan_tau, plan_om = stepped_plan(RIG, speeds=(25.0 / RIG.omega0, 0.3), holds_s=(1.5, 0.6))
    clean, _ = recording(RIG.model(0.12), RIG, plan_tau, plan_om, seed=3, fs_hz=FS, noise_m=1e-7)
    run_out, _ = recording(RIG.model(0.12), RIG, plan_tau, plan_om, seed=3, fs_hz=FS, noise_m=1e-7,
                           effect="probe_runout", params={"amplitude_m": 5e-6, "phase_deg": 30.0})
    raw, ch = _rig_file(tmp_path, run_out, "tdms", missed=None, doubled=None)
    ch.write_text(ch.read_text() + "\n[slow_roll]\nspeed_rad_s = [20.0, 30.0]\n")
    ing = ingest(raw, ch)
    r = ing.meta["transforms"]["runout_subtracted"]
    # the slow-roll vector is the runout plus the rotor's own 1X at slow roll (linear response)
    from rubsweep import theory

    om = 25.0 / RIG.omega0
    expected = 5e-6 * complex(math.cos(math.radians(30)), math.sin(math.radians(30))) + \
        theory.linear_response(RIG.model(0.12), om) * RIG.eccentricity_m
    got = r["amplitude_m"] * complex(math.cos(math.radians(r["phase_deg"])), math.sin(math.radians(r["phase_deg"])))
    assert abs(got - expected) < 0.05 * 5e-6  # six revolutions of slow roll
    fast = clean["speed"] > 100
    assert np.sqrt(np.mean((ing.columns["x"][fast] - clean["x"][fast]) ** 2)) < 0.5e-6


def _bad(tmp_path, original, edit_channels=None, edit_chans=None, kind="tdms", truncate=None):
    cols, _ = original
    suffix, writer, fmt = WRITERS[kind]
    chans = R.rig_channels(cols)
    if edit_chans:
        edit_chans(chans)
    raw = tmp_path / f"bad{suffix}"
    writer(raw, cols["t"], chans)
    if truncate:
        data = raw.read_bytes()
        raw.write_bytes(data[:int(len(data) * truncate)])
    text = R.channels_toml(fmt, mat_names=fmt == "mat")
    if edit_channels:
        text = edit_channels(text)
    ch = tmp_path / "bad.toml"
    ch.write_text(text)
    out = tmp_path / "out.parquet"
    r = runner.invoke(app, ["ingest", str(raw), "--channels", str(ch), "-o", str(out)])
    return r, out


def _nan(chans):
    chans["Mach1.P1.Y"] = chans["Mach1.P1.Y"] * np.nan


def _flat_keyphasor(chans):
    chans["Ext. sync. 1"] = np.full(len(chans["Ext. sync. 1"]), -10.0)


BAD = {
    "missing column": (dict(edit_channels=lambda t: t.replace('"Mach1.P1.X"', '"Mach1.P9.X"')), "Mach1.P9.X"),
    "channel of NaN": (dict(edit_chans=_nan), "NaN"),
    "no keyphasor pulses": (dict(edit_chans=_flat_keyphasor), "no keyphasor pulses"),
    "sensitivity 0": (dict(edit_channels=lambda t: t.replace("sensitivity_V_per_m = 7874\nangle_deg = 45",
                                                             "sensitivity_V_per_m = 0\nangle_deg = 45")), "sensitivity"),
    "volts declared as um": (dict(edit_channels=lambda t: t.replace('units = "V"', 'units = "um"').replace("gap = -9.52", "gap = -2000")),
                             "range"),
    "probes not 90 degrees apart": (dict(edit_channels=lambda t: t.replace("angle_deg = 135", "angle_deg = 120")), "90"),
    "truncated TDMS": (dict(truncate=0.4), "TDMS"),
    "truncated mat": (dict(kind="mat_v5", truncate=0.4), "MATLAB"),
    "truncated mat v7.3": (dict(kind="mat_v73", truncate=0.4), "MATLAB"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_rig_files_are_refused(tmp_path, original, name):
    """One line naming the file and the channel (or key), exit code 2, nothing written."""
    kw, expected = BAD[name]
    r, out = _bad(tmp_path, original, **kw)
    assert r.exit_code == 2, (name, r.output)
    last = r.output.strip().splitlines()[-1]
    assert expected in last, (name, last)
    assert "Traceback" not in r.output
    assert not out.exists()

"""Rig identification: Section 4 of the paper, its numbers where they follow, its discrepancies reported."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from rubsweep import config
from rubsweep.cli import app
from rubsweep.identify import (equivalent_stiffness, identify_friction, identify_stiffness, read_rig_description,
                               section_stiffness)
from rubsweep.io import RunData
from rubsweep.synth import constant_speed, recording

from .conftest import ROOT, reference_path

runner = CliRunner()
RIG = config.load(ROOT / "tests" / "data" / "rig.toml").rig


@pytest.fixture(scope="module")
def stiffness():
    return identify_stiffness(*read_rig_description(reference_path()))


def test_eccentricity_follows_eq6(stiffness):
    assert stiffness.get("e") == pytest.approx(6.68e-5, rel=0.01)  # 0.0665 mm with ms = 0.902 kg


def test_section_stiffness_is_beam_theory():
    """Eq. 7 as read: ks1, ks2 in series are 3EI/l2^3 whatever the stator position; for a disk at
    mid-span Eq. 9 gives the simply supported shaft's 48 EI / l^3."""
    E, r, l = 2e11, 0.005, 0.34
    EI = E * math.pi * r**4 / 4
    for l1 in (0.05, 0.13, 0.16):
        k1, k2, k3 = section_stiffness(E, r, l, l1, 0.17)
        assert k1 * k2 / (k1 + k2) == pytest.approx(3 * EI / 0.17**3, rel=1e-12)
        assert equivalent_stiffness(k1, k2, k3) == pytest.approx(48 * EI / l**3, rel=1e-12)


def test_measurements_are_reproduced(stiffness):
    v = {x.name: x for x in stiffness.values}
    assert v["omega_s0_check"].value == pytest.approx(335.0, rel=1e-9)  # Eq. 11 with the identified ke
    assert v["ks"].value == pytest.approx(0.902 * 335.0**2, rel=1e-9)
    assert v["kb"].value > 0 and v["ke"].value > 0


def test_discrepancies_with_the_paper_are_reported(stiffness):
    notes = " ".join(stiffness.notes)
    # Eq. 9 from Table 1 gives 3482 RPM, not the paper's 3198 RPM: said, not hidden
    assert stiffness.get("omega_s0_theory") == pytest.approx(3481.5, rel=1e-3)
    assert "omega_s0_theory" in notes and "3198" in notes
    assert "zeta = 0.1578" in notes and "keeps zeta = 0.042" in notes  # cs = 139 Ns/m against zeta = 0.042
    assert "ks:" in notes and "kb:" in notes


def test_identified_rig_feeds_map(tmp_path):
    out = tmp_path / "rig.toml"
    r = runner.invoke(app, ["identify", "stiffness", str(reference_path()), "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "Eq. 12" in r.output and "note:" in r.output
    cfg = config.load(out)
    assert cfg.rig is not None and cfg.sweep is not None
    assert cfg.model.beta == pytest.approx(cfg.rig.ks_N_per_m / cfg.rig.kb_N_per_m)


def test_bad_rig_description(tmp_path):
    p = tmp_path / "rig.toml"
    p.write_text(reference_path().read_text().replace("shaft_radius_m = 0.005", ""))
    r = runner.invoke(app, ["identify", "stiffness", str(p)])
    assert r.exit_code == 2 and "[table1] shaft_radius_m" in r.output


def _rec(m, omega, seed=0, noise=1e-6):
    cols, meta = recording(m, RIG, *constant_speed(omega, 571.0), noise_m=noise, seed=seed)
    return RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta=meta, path="<rec>", speed=cols["speed"],
                   keyphasor=cols["keyphasor"]), cols, meta


@pytest.mark.parametrize("mu,omega", [(0.05, 0.6), (0.12, 0.7), (0.3, 0.5)])
def test_friction_from_a_noisy_recording(mu, omega):
    """1 s at 10 kHz, 1 um probe noise: mu within 5%, the 95% interval covering the truth."""
    m = RIG.model(mu)
    run, _, _ = _rec(m, omega)
    res = identify_friction(run, config.Config(model=m, rig=RIG))
    assert res.mu == pytest.approx(mu, rel=0.05)
    assert res.ci[0] <= mu <= res.ci[1]
    assert res.normal_force_ratio == pytest.approx(1.0, abs=0.02)


def test_stribeck_friction_curve_follows_the_truth():
    """Friction falling from 0.2 to 0.08 with sliding speed, a run-up in full annular rub: mu(|vrel|)."""
    m = RIG.model(0.08).with_terms(mu_static=0.2, v_stribeck=300.0)
    cols, meta = recording(m, RIG, np.array([0.0, 1200.0]), np.array([0.45, 0.8]), noise_m=1e-6)
    run = RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta=meta, path="<rec>", speed=cols["speed"],
                  keyphasor=cols["keyphasor"])
    res = identify_friction(run, config.Config(model=m, rig=RIG))
    vs = 300.0 * RIG.eccentricity_m * RIG.omega0
    assert len(res.curve) >= 5
    for b in res.curve:
        truth = 0.08 + 0.12 * math.exp(-b["v_mid"] / vs)
        assert b["mu"] == pytest.approx(truth, rel=0.1)
    assert res.curve[0]["mu"] > res.curve[-1]["mu"] + 0.015  # it falls


def test_a_friction_curve_bin_spanning_two_dwells_reads_the_law_at_its_own_speed():
    """A stepped test of the paper's rig (eight 0.5 s dwells, 1 um of noise) with a Stribeck law
    (0.25 -> 0.10 over 16 m/s): a bin of the curve whose samples span two dwells' sliding speeds
    reads the friction the law gives at the speed its own estimate weighs its samples at (the
    normal force squared), within 2.5%. At the bin's median speed one was 3.4% off here, and blind
    seed 62 case 6's lowest bin (0.92-10.7 m/s, the contact onsets' slow sliding with the first
    dwell's) 15%: 0.204 against the law's 0.177 at its median, 0.206 at the weighted speed. The
    lowest dwell's own bins read some 7% low either way (the next dwell's 2%), not asked here."""
    from rubsweep.effects import stribeck_mu
    from rubsweep.synth import stepped_plan

    rig = config.load(ROOT / "configs" / "paper_rig.toml").rig
    ms, mk, vs = 0.25, 0.10, 16.0
    m = rig.model(mk).with_terms(mu_static=ms, v_stribeck=vs / (rig.eccentricity_m * rig.omega0))
    tau, om = stepped_plan(rig, speeds=(0.2, 0.3, 0.4, 0.5, 0.55, 0.6, 0.65, 0.85), holds_s=0.5)
    cols, meta = recording(m, rig, tau, om, noise_m=1e-6, seed=1)
    run = RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta=meta, path="<rec>", speed=cols["speed"],
                  keyphasor=cols["keyphasor"])
    curve = identify_friction(run, config.Config(model=m, rig=rig)).curve
    lowest = min(b["v_hi"] for b in curve)  # (the lowest dwell's sliding speed and below)
    above = [b for b in curve if b["v_lo"] >= lowest + 0.5]
    assert len(above) >= 4 and any(b["v_hi"] - b["v_lo"] > 2.0 for b in above)  # one spans two dwells
    for b in above:
        assert b["v_lo"] <= b["v_mid"] <= b["v_hi"]
        assert b["mu"] == pytest.approx(stribeck_mu(b["v_mid"], ms, mk, vs), rel=0.025)


def test_friction_cli_and_bad_recordings(tmp_path):
    rig = ROOT / "tests" / "data" / "rig.toml"
    _, cols, meta = _rec(RIG.model(0.12), 0.7)
    f = tmp_path / "rec.parquet"
    t = pa.table(cols).replace_schema_metadata({b"rubsweep": json.dumps(meta).encode()})
    pq.write_table(t, f)
    r = runner.invoke(app, ["identify", "friction", str(f), "--config", str(rig), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["mu"] == pytest.approx(0.12, rel=0.05)
    # no contact: a no-rub recording
    _, cols, meta = _rec(RIG.model(0.12), 0.3)
    f2 = tmp_path / "norub.parquet"
    pq.write_table(pa.table(cols).replace_schema_metadata({b"rubsweep": json.dumps(meta).encode()}), f2)
    r = runner.invoke(app, ["identify", "friction", str(f2), "--config", str(rig)])
    assert r.exit_code == 2 and "nothing to identify" in r.output
    # too few samples per revolution
    sub = {k: v[::40] for k, v in cols.items()}
    f3 = tmp_path / "coarse.parquet"
    pq.write_table(pa.table(sub).replace_schema_metadata({b"rubsweep": json.dumps(meta).encode()}), f3)
    r = runner.invoke(app, ["identify", "friction", str(f3), "--config", str(rig)])
    assert r.exit_code == 2 and "samples per revolution" in r.output
    # SI recording without a rig
    r = runner.invoke(app, ["identify", "friction", str(f)])
    assert r.exit_code == 2 and "--config" in r.output

"""The compared record: decimated to the rate the features need, long dwells cut by whole
revolutions, and only where the recording has settled."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rubsweep import config
from rubsweep.catalogue import lookup
from rubsweep.diagnose import Diagnosis
from rubsweep.diagnose.compared import (COMPARE_PER_PERIOD, SETTLED_BATCH, STEADY_REVS, _window, _windows, decimation,
                                       kept_halves, settled)
from rubsweep.diagnose.features import AVERAGED, QP_SIGMA, TSTD, J, Plateau, expected_spread, rice_mean
from rubsweep.io import RunData
from rubsweep.synth import recording, stepped_plan

from .conftest import ROOT

CFG = config.load(ROOT / "configs" / "paper_rig.toml")
RIG = CFG.rig
W_FAST = RIG.omega0 * math.sqrt(1.0 + RIG.ks_N_per_m / RIG.kb_N_per_m)


def _run(cols, meta):
    return RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta=meta, path="<rec>", speed=cols["speed"],
                   keyphasor=cols["keyphasor"])


@pytest.fixture(scope="module")
def long_dwells():
    """Three dwells of 2.5 s at 12.8 kHz, one in full annular rub, from the kernel (the truth is the config's rig)."""
    tau, om = stepped_plan(RIG, speeds=(0.3, 0.5, 0.75), holds_s=2.5)
    cols, meta = recording(RIG.model(0.12), RIG, tau, om, seed=4, fs_hz=12_800.0)
    return _run(cols, meta)


def test_decimation_keeps_enough_samples_per_period():
    """At least COMPARE_PER_PERIOD samples per period of the coupled mode and of the top speed's
    2X line, whatever the DAQ's rate; a rate that has fewer is kept as it is."""
    for fs in (5_000.0, 10_000.0, 25_600.0, 51_200.0):
        k = decimation(fs, W_FAST, 0.9 * RIG.omega0)
        f = max(W_FAST, 1.8 * RIG.omega0) / (2 * math.pi)  # the 2X line of 0.9 omega0 is the faster here
        assert fs / k >= COMPARE_PER_PERIOD * f or k == 1
        assert fs / (k + 1) < COMPARE_PER_PERIOD * f  # and no more than that
    assert decimation(10_000.0, W_FAST, 0.9 * RIG.omega0) == 1
    assert decimation(51_200.0, W_FAST, 0.9 * RIG.omega0) >= 6


def test_the_kernel_takes_the_physics_steps_and_keeps_the_samples_that_cost_it_nothing():
    """Samples 1.4 physics steps apart are taken between steps of the physics' length (whole steps
    would be two of 0.7, 43% more); samples one step apart are one whole step each. The decimation
    does not give samples away to that: at 51.2 kHz on a rig whose physics asks for 41.8 us steps
    (a 32 kg rig at 1340 rad/s, wide seed 110 case 7) every sample is kept, sampled between the
    kernel's 23.9k steps a second (every 3rd would cost as many steps and give away two thirds of
    the samples each averaged feature is measured on)."""
    from rubsweep.speedrun import sample_step

    assert sample_step(1.0, 1.4, dense=True) == (1.0, 1, True)
    assert sample_step(1.0, 1.4) == (0.7, 2, False)
    assert sample_step(1.0, 0.99, dense=True) == (0.99, 1, False)  # 1% more steps, no interpolation
    h, fs, w_fast, top = 4.182e-5, 51_200.0, 1565.0, 1336.3
    assert decimation(fs, w_fast, top) >= 3 and decimation(fs, w_fast, top, step_s=h) == 1
    assert 1.0 / sample_step(h, 3 / fs, dense=True)[0] == pytest.approx(1.0 / h)


def test_long_dwells_are_cut_by_whole_revolutions_and_keep_the_phase(long_dwells):
    """Each dwell keeps its first and last ``half``; the angle left out is a whole number of
    revolutions to within one sample's turn, so the kept samples see the unbalance where the
    recording saw it (cos and sin of the angle unchanged), and the reduced angle runs on smoothly."""
    d = Diagnosis(long_dwells, CFG)
    c = d.sim.compared
    dt = float(long_dwells.t[1] - long_dwells.t[0])
    # every 2nd sample of 12.8 kHz: the kernel takes the physics' steps at either rate, and the features
    # whose evidence grows with the samples are read from the recording at its full rate (full_rate);
    # every dwell is cut, the two in full annular rub too (0.5 and 0.75 omega0, the second past the Hopf
    # point, but stationary over its 2.5 s): the model is carried over the cut by the map of a revolution
    assert decimation(1 / dt, W_FAST, 0.75 * RIG.omega0) == 2 and c.step == 2 and c.full_rate
    assert [round(cut["speed_rad_s"] / RIG.omega0, 2) for cut in c.cuts] == [0.3, 0.5, 0.75]
    assert c.compared_s == pytest.approx(c.recorded_s - sum(cut["seconds_cut"] for cut in c.cuts), abs=4 * dt)
    full = d.sim.theta_original
    ts = c.run.t[1] - c.run.t[0]
    assert ts == pytest.approx(c.step * dt)
    steps = np.diff(c.theta)
    speed = c.run.speed[:-1]
    assert np.all(np.abs(steps - speed * ts) <= speed * ts * 0.5 + 1e-9)  # no jump of the angle at a cut
    # the kept samples are samples of the recording, and their angle is the recording's, mod 2 pi
    idx = np.flatnonzero(np.isin(long_dwells.x, c.run.x))
    assert len(idx) == len(c.run.x)
    assert np.allclose(np.cos(c.theta), np.cos(full[idx]), atol=1e-9)
    assert np.allclose(np.sin(c.theta), np.sin(full[idx]), atol=1e-9)
    for p, cut in zip(d.sim.pls, c.cuts):
        first, last = kept_halves(RIG, p.speed)
        assert (p.i0 - p.start) * ts == pytest.approx(first, abs=2 * ts + 2 * math.pi / p.speed)
        assert (p.i1 - p.i0) * ts == pytest.approx(last, abs=2 * math.pi / p.speed + 2 * ts)
    # a trimmed dwell's steady averages over two windows, each a whole number of revolutions (to half
    # a sample's turn): the recording's whole steady half, and the kept part of the model's
    trimmed = [w for w in c.long if w is not None and w[3] is not None]
    assert len(trimmed) == len(c.cuts) == len(c.long)
    for k, ((ra, rn), (ca, cn), first, _) in enumerate(c.long):
        p = d.sim.pls[k]
        assert ca == p.i0 and c.theta[ca] + 2 * math.pi * cn <= c.theta[p.i1 - 1]  # the kept part's revolutions
        assert full[ra] + 2 * math.pi * rn <= full[-1]
        assert cn >= STEADY_REVS - 1 and rn > 2 * cn  # the recording's window is the longer
        assert first >= 0  # and it starts inside the left-out revolutions


def test_in_contact_a_transient_dies_as_full_annular_rub_s_slowest_mode():
    """The kernel's full annular rub on the paper's rig, pushed 1% off its radius, returns to it at
    the rate of the slowest root of the linearised quartic (within 15%), far slower than the free
    rotor's zeta omega0: a cut that only waited out the free rotor's decay would leave the model a
    transient the recording had lost (what the carry over a cut is for)."""
    from rubsweep import theory
    from rubsweep.integrate import C_X, C_Y, C_TAU
    from rubsweep.speedrun import profile_run

    m = RIG.model(0.12)
    om = 0.59
    R = theory.full_annular_radii(m, om)[0]
    A = theory.full_annular_amplitude(m, om, R) * 1.01
    y0 = np.array([A.real, A.imag, (1j * om * A).real, (1j * om * A).imag])
    run = profile_run(m, np.array([0.0, 2000.0]), np.array([om, om]), y0=y0, settle=False)
    tau, r = run.samples[:, C_TAU], np.hypot(run.samples[:, C_X], run.samples[:, C_Y])
    period = 2 * math.pi / 0.2  # the envelope over windows longer than the slow mode's beat with the forcing
    env = [np.max(np.abs(r[(tau >= t0) & (tau < t0 + period)] - R)) for t0 in (300.0, 1200.0)]
    rate = math.log(env[0] / env[1]) / 900.0 * RIG.omega0  # 1/s
    slowest = max(np.roots([1.0, *theory.full_annular_quartic(m, om, R)]).real)
    assert rate == pytest.approx(-slowest * RIG.omega0, rel=0.15)
    assert 1.0 / rate > 4.0 / (RIG.zeta * RIG.omega0)


def test_the_model_through_the_compared_record_is_the_model_through_the_whole(long_dwells):
    """The model carried over each cut lands where the whole dwell brings it: at every kept sample
    the compared record's simulation and the whole recording's agree to 0.15 of the probe noise
    (what is left is the two runs' different steps over the left-out revolutions, RK4's own
    error), in full annular rub whose transient dies over seconds as well as off contact. Carried
    over the cut as if the dwell had been shorter (the model before the carry), the dwell past the
    Hopf point misses by more than half a noise sigma."""
    d = Diagnosis(long_dwells, CFG)
    whole = Diagnosis(long_dwells, CFG, whole=True)
    m = RIG.model(0.12)
    x, y = d.sim.simulate(RIG, m)
    xw, yw = whole.sim.simulate(RIG, m)
    assert d.sim.carried["linear"] >= 2  # the dwells in stable full annular rub (and the free one)
    idx = np.flatnonzero(np.isin(long_dwells.x, d.sim.run.x))
    miss = np.hypot(x - xw[idx], y - yw[idx]) / d.noise
    assert float(np.max(miss)) < 0.15
    from rubsweep.diagnose import forward

    real = forward.carry
    try:
        forward.carry = lambda P, z, revs, R0, first=None, chord=None, settle=None, step=True: (z[:P.dim], "linear", None)  # the dwell as if shorter
        x0, y0 = d.sim.simulate(RIG, m)
    finally:
        forward.carry = real
    assert float(np.max(np.hypot(x0 - xw[idx], y0 - yw[idx]))) / d.noise > 0.5


def test_the_truth_explains_the_compared_record_to_the_noise(long_dwells):
    """The rig that made the recording, simulated through the compared record, leaves residuals
    of the noise: a cut that turned the unbalance by a tenth of a radian would leave forward 1X
    residuals of hundreds of sigmas."""
    d = Diagnosis(long_dwells, CFG)
    z, _ = d.residual(RIG, RIG.model(0.12))
    assert np.sum(z**2) / len(z) < 2.0
    whole = Diagnosis(long_dwells, CFG, whole=True)
    zw, _ = whole.residual(RIG, RIG.model(0.12))
    assert np.sum(zw**2) / len(zw) < 2.0


def test_the_warm_up_compiles_the_feature_kernels_the_diagnosis_calls(long_dwells):
    """features.warm compiles each feature kernel for the argument types a diagnosis passes: a
    diagnosis after it (trimmed dwells: every kernel) adds no signature, so a process warmed by it
    compiles nothing more (tests/conftest.py warms them before the suite)."""
    from rubsweep.diagnose import features as F

    F.warm()
    kernels = (F._segment_features, F._angle_means, F._averaged, F._averaged_rows, F.smoothed_max, F.smoothed_radius_max,
               F.radius_spread, F.expected_spreads)
    before = [set(k.signatures) for k in kernels]
    d = Diagnosis(long_dwells, CFG)
    d.residual(RIG, RIG.model(0.12))
    assert [set(k.signatures) for k in kernels] == before
    assert all(len(b) == 1 for b in before)


def test_two_windows_read_the_model_over_the_recording_s_steady_window():
    """A trimmed dwell's averaged features (phasors, orbit centre, mean radius) are the recording's
    over its whole steady half against the model's over the same revolutions: the left-out ones
    carried to first order in the transient, the kept ones from its samples. They are the whole
    recording's simulation over that window to 0.05 of their uncertainty (the model floor, 2e-4 of
    the clearance, 20 nm here) on every dwell, in full annular rub up to and past the Hopf point
    (0.75 omega0) as well as off contact."""
    from rubsweep.diagnose.features import AVERAGED, angle_means

    m = RIG.model(0.12)
    tau, om = stepped_plan(RIG, speeds=(0.3, 0.63, 0.69, 0.75), holds_s=2.5)
    cols, meta = recording(m, RIG, tau, om, seed=4, fs_hz=12_800.0)
    run = _run(cols, meta)
    d = Diagnosis(run, CFG)
    rows = list(d.long_rows)
    assert len(rows) == 4
    th = d.sim.theta_original
    xw, yw = Diagnosis(run, CFG, whole=True).sim.simulate(RIG, m)
    # (both read as the recording's noise would leave them on average: each radius its Rice mean)
    want = angle_means(xw, yw, th, [d.long[k][0] for k in rows], sigma=d.noise)
    _, _, xc, yc = d.sim.simulate(RIG, m, clean=True)
    sig = d.sig[np.ix_(rows, AVERAGED)]
    f = d._long(xc, yc)
    assert float(np.max(np.abs(f - want) / sig)) < 0.05


def test_a_dwell_that_changes_is_not_cut():
    """A synchronous orbit that grows for 1.5 s and then jumps into backward whirl is stationary
    only after the jump (so the dwell is kept whole); a dwell that holds still settles at its start."""
    fs, w = 10_000.0, 300.0
    t = np.arange(int(4.0 * fs)) / fs
    theta = w * t
    rng = np.random.default_rng(3)
    r = np.where(t < 1.5, 1e-4 * (1 + 0.3 * t / 1.5), 1.3e-4)
    z = np.where(t < 1.5, r * np.exp(1j * theta), 1.3e-4 * np.exp(-1j * 1.1 * theta))
    x = z.real + rng.normal(0, 1e-6, len(t))
    y = z.imag + rng.normal(0, 1e-6, len(t))
    p = Plateau(len(t) // 2, len(t), w, 0)
    nh = int(0.3 * fs)
    a = settled(x, y, theta, p, nh, 1 / fs, 1e-6, 1e-4)
    assert 1.5 - 0.15 <= a / fs <= 1.5 + 0.3  # to within the half window it is read in steps of
    still = 1e-4 * np.exp(1j * theta)
    a = settled(still.real + rng.normal(0, 1e-6, len(t)), still.imag + rng.normal(0, 1e-6, len(t)), theta, p, nh,
                1 / fs, 1e-6, 1e-4)
    assert a / fs < 0.3


def test_a_dwell_read_in_many_windows_settles_where_its_orbit_stops_growing():
    """A synchronous orbit growing for 6 s of a 10 s dwell, read in windows of 0.2 s (more than one
    batch of SETTLED_BATCH from the end back to 6 s), settles at 6 s to within a window; each
    window of a batch is the window read alone (_window), to the last bit."""
    fs, w = 10_000.0, 300.0
    t = np.arange(int(10.0 * fs)) / fs
    theta = w * t
    rng = np.random.default_rng(8)
    z = 1e-4 * (1.0 + 0.5 * np.minimum(t, 6.0) / 6.0) * np.exp(1j * theta)
    x, y = z.real + rng.normal(0, 1e-6, len(t)), z.imag + rng.normal(0, 1e-6, len(t))
    nh = int(0.2 * fs)
    assert (4.0 * fs) / (nh // 2) > SETTLED_BATCH
    a = settled(x, y, theta, Plateau(len(t) // 2, len(t), w, 0), nh, 1 / fs, 1e-6, 2e-4)
    assert 6.0 - 0.2 <= a / fs <= 6.0 + 0.2, a / fs
    zz, rot = x + 1j * y, np.exp(-1j * theta)
    starts = [0, 777, 50_000, len(t) - nh]
    batch = _windows(zz, rot, 1 / fs, w, starts, nh)
    for j, b in enumerate(starts):
        alone = _window(zz[b:b + nh], rot[b:b + nh], 1 / fs, w)
        assert tuple(v[j] for v in batch) == alone


def test_an_orbit_held_off_centre_is_synchronous_and_settled():
    """A 60 um circle 400 um off centre (a side load's orbit) is a period-1 orbit: synchronous, and
    settled from its start in windows of no whole number of revolutions (the radius' 1X must not
    read as a change); the same circle whirling backward about that centre is not synchronous."""
    fs, w = 10_000.0, 200.0
    t = np.arange(int(3.0 * fs)) / fs
    theta = w * t
    rng = np.random.default_rng(5)
    c = 4e-4 * np.exp(1j * 0.7)
    nh = int(5.3 * 2 * math.pi / w * fs)  # 5.3 revolutions
    p = Plateau(len(t) // 2, len(t), w, 0)
    for sign, sync in ((1, True), (-1, False)):
        z = c + 6e-5 * np.exp(1j * sign * theta)
        x, y = z.real + rng.normal(0, 1e-6, len(t)), z.imag + rng.normal(0, 1e-6, len(t))
        a = len(t) - nh
        assert _window(x[a:] + 1j * y[a:], np.exp(-1j * theta[a:]), 1 / fs, w)[5] is sync
        if sync:
            assert settled(x, y, theta, p, nh, 1 / fs, 1e-6, 7e-4) / fs < 0.3


def test_a_side_loaded_test_is_trimmed_and_the_truth_explains_it():
    """Dwells whose orbit a side load holds far off centre are cut like any synchronous dwell (they
    were compared whole), and the rig that made the recording, carried over the cuts, still
    explains the compared record to the noise."""
    tau, om = stepped_plan(RIG, speeds=(0.15, 0.25), holds_s=2.0)
    cols, meta = recording(RIG.model(0.12), RIG, tau, om, effect="side_load", params={"force_N": 6.0, "angle_deg": 30.0},
                           seed=6, fs_hz=10_000.0)
    run = _run(cols, meta)
    d = Diagnosis(run, CFG)
    f1 = np.hypot(d.rec[:, J["fwd1_re"]], d.rec[:, J["fwd1_im"]])
    centre = np.hypot(d.rec[:, J["dc_x"]], d.rec[:, J["dc_y"]])
    assert np.all(centre > 2 * f1)  # held off centre: the old test (1X over the mean radius) said not synchronous
    assert len(d.sim.compared.cuts) == 2
    # and its features count sample by sample, as a synchronous orbit's: not widened to QP_SIGMA of
    # the mean radius as a beat's or a whirl's would be
    assert d.synchronous().all()
    assert np.all(d.sig[:, J["r_mean"]] < 0.2 * QP_SIGMA * d.rec[:, J["r_mean"]])
    m = lookup("side_load").apply(RIG.model(0.12), RIG, {"force_N": 6.0, "angle_deg": 30.0})
    z, _ = d.residual(RIG, m)
    assert np.sum(z**2) / len(z) < 2.0


def test_a_clipped_recording_is_compared_whole(long_dwells):
    """A probe that saturates: the mean of a clipped noisy signal is not that of the clipped clean
    one, so no dwell's steady state is read over two windows; none is trimmed."""
    from dataclasses import replace

    top = 0.9 * float(np.max(np.abs(long_dwells.x)))
    clipped = replace(long_dwells, x=np.clip(long_dwells.x, -top, top), y=np.clip(long_dwells.y, -top, top))
    assert Diagnosis(long_dwells, CFG).sim.compared.cuts
    assert not Diagnosis(clipped, CFG).sim.compared.cuts


def test_the_samples_buffer_holds_what_fresh_arrays_would(long_dwells):
    """A simulation writes its segments into the simulator's kept buffer (the state at each cut in
    the row before it); the same run not kept goes into an array of its own. Bit for bit the same
    samples, and the buffer, reused by a run of another model in between, leaves nothing of that
    run in the next."""
    from rubsweep import integrate as K

    d = Diagnosis(long_dwells, CFG)
    sim = d.sim
    assert sim.compared.joins  # the dwells are cut: segments and carries
    m = RIG.model(0.12)
    y0 = sim.start_state(RIG, m)
    theta0 = float(sim.theta[0])
    fresh = sim._run(RIG, m, y0, theta0)[:sim.n, [K.C_X, K.C_Y]]
    first = sim._run(RIG, m, y0, theta0, kept=True)[:sim.n, [K.C_X, K.C_Y]].copy()
    sim._run(RIG, RIG.model(0.3), y0, theta0, kept=True)  # another model through the same buffer
    again = sim._run(RIG, m, y0, theta0, kept=True)[:sim.n, [K.C_X, K.C_Y]]
    assert np.array_equal(fresh, first) and np.array_equal(first, again)


def test_a_diagnosis_sent_to_a_worker_leaves_the_full_rate_recording_behind(long_dwells):
    """What joblib sends to a worker (cloudpickle) holds the compared part, not the recording as
    given: fewer bytes than the recording alone, and the same model through the compared samples
    on the other side."""
    import cloudpickle

    d = Diagnosis(long_dwells, CFG)
    sent = cloudpickle.dumps(d)
    w = cloudpickle.loads(sent)
    assert w.original is None and w.sim.original is None and w.sim.theta_original is None
    assert d.original is long_dwells and d.sim.theta_original is not None  # the sender keeps them
    assert len(sent) < len(cloudpickle.dumps(long_dwells)), len(sent)  # less than the recording alone
    m = RIG.model(0.12)
    xd, yd = d.sim.simulate(RIG, m)
    xw, yw = w.sim.simulate(RIG, m)
    assert np.array_equal(xd, xw) and np.array_equal(yd, yw)


@pytest.fixture(scope="module")
def growing_whirl():
    """A side-loaded rig (4 N, a static deflection of half the clearance) through a user's 12 s
    stepped test at 10 kHz, from the kernel: at the top speed (0.85 omega0) a backward whirl
    grows out of the step's transient to 35 clearances (blind seed 15, case 2's truth)."""
    return _user_test(dict(zeta=0.0394, eccentricity_m=7.316e-5, clearance_m=9.914e-5), 0.1288,
                      "side_load", {"force_N": 4.017, "angle_deg": 123.8})


def _user_test(rig_keys: dict, mu: float, effect: str, params: dict):
    """The recording (kernel, 10 kHz), rig and model of a user's 12 s stepped test (eight 1.4 s
    dwells at 0.2-0.85 omega0) of the paper's rig changed by ``rig_keys``, at friction ``mu``,
    with one catalogue effect."""
    from dataclasses import replace

    from rubsweep.effects import CATALOGUE

    rig = replace(RIG, **rig_keys)
    m = CATALOGUE[effect].apply(rig.model(mu), rig, params)
    tau, om = stepped_plan(rig, speeds=(0.2, 0.3, 0.4, 0.5, 0.55, 0.6, 0.65, 0.85), holds_s=1.4)
    cols, meta = recording(m, rig, tau, om, seed=5, fs_hz=10_000.0)
    return _run(cols, meta), rig, m


def test_no_dwell_before_a_growing_whirl_is_cut(growing_whirl, monkeypatch):
    """An instability's onset is set by the tiniest seed the earlier dwells leave, and the carry
    lands exactly on their periodic orbits: no dwell before one whose orbit grows is cut, and the
    rig that made the recording explains the compared record to the noise. Cut as before (the
    growth not seen), the whirl comes late and the truth misses by thousands of noise chi^2."""
    from rubsweep.diagnose import compared

    run, rig, m = growing_whirl
    d = Diagnosis(run, CFG)
    c = d.sim.compared
    top = d.sim.pls[-1]
    r = np.hypot(run.x, run.y)
    assert np.max(r) > 10 * rig.clearance_m  # the whirl grows far beyond the clearance
    assert c.growing == [pytest.approx(top.speed)] and not c.cuts
    z, _ = d.residual(rig, m)
    assert np.sum(z**2) / len(z) < 2.0
    monkeypatch.setattr(compared, "grows", lambda *a: False)
    cut = Diagnosis(run, CFG)
    assert cut.sim.compared.cuts  # the dwells the growth keeps whole are long enough to be cut
    zc, _ = cut.residual(rig, m)
    assert np.sum(zc**2) / len(zc) > 10.0


def test_a_stationary_or_decaying_orbit_does_not_grow():
    """grows() sees a whirl that doubles over the dwell, not one that holds still or a beat that decays."""
    from rubsweep.diagnose.compared import grows

    fs, w = 10_000.0, 300.0
    t = np.arange(int(2.0 * fs)) / fs
    rng = np.random.default_rng(2)
    p = Plateau(len(t) // 4, len(t), w, 0)
    nh = int(0.2 * fs)
    sync = 1e-4 * np.exp(1j * w * t)
    for z, growing in ((sync, False), (sync * (1 + 0.5 * np.exp(-3 * t) * np.cos(40 * t)), False),
                       (sync + 2e-5 * np.exp(2.0 * t) * np.exp(-1j * 1.2 * w * t), True)):
        x, y = z.real + rng.normal(0, 1e-6, len(t)), z.imag + rng.normal(0, 1e-6, len(t))
        assert grows(x, y, p, nh) is growing


@pytest.fixture(scope="module")
def whirl_after_partial_rub():
    """Stribeck friction (static 0.18, kinetic 0.089 at 18 m/s) on a light, tight rig through the
    same 12 s test, from the kernel: the 0.65 omega0 dwell ends in partial rub, and the top dwell's
    backward whirl grows out of that, already at a hundred clearances (blind seed 15, case 6's truth)."""
    return _user_test(dict(mass_kg=0.898, ks_N_per_m=85742.0, kb_N_per_m=292978.0, zeta=0.0370,
                           eccentricity_m=6.470e-5, clearance_m=9.080e-5), 0.110,
                      "stribeck_friction", {"mu_static": 0.1797, "mu_kinetic": 0.0888, "v_stribeck_m_per_s": 18.49})


def test_a_whirl_grown_out_of_partial_rub_leaves_the_dwells_before_it_cut(whirl_after_partial_rub):
    """A dwell that ends in partial rub hands its own motion on, not the trace of a transient: the
    synchronous dwells before it are cut, and the rig that made the recording still explains the
    compared record to the noise, as it explains the whole one."""
    run, rig, m = whirl_after_partial_rub
    d = Diagnosis(run, CFG)
    c = d.sim.compared
    assert c.growing == [pytest.approx(d.sim.pls[-1].speed)]
    assert c.cuts and max(cut["speed_rad_s"] for cut in c.cuts) < d.sim.pls[-2].speed
    z, _ = d.residual(rig, m)
    zw, _ = Diagnosis(run, CFG, whole=True).residual(rig, m)
    assert np.sum(z**2) / len(z) < 2.0 and np.sum(zw**2) / len(zw) < 2.0


def test_dwells_shorter_than_their_steady_window_are_compared_whole():
    """A user's quick test: 0.2 s dwells from 0.2 omega0 (114 rad/s), shorter than the 5 revolutions
    (0.275 s) a trimmed dwell keeps of its steady state. Nothing is cut, every sample is compared,
    and the steady window of the synchronous test stays inside the dwell (it had reached before the
    recording's first sample and crashed the diagnosis: wide seed 105 case 4)."""
    from . import rigsim

    plan = rigsim.stepped_plan_si(RIG.omega0, speeds=(0.2, 0.3, 0.4, 0.5, 0.6), holds=(0.2,) * 5)
    cols = rigsim.record(rigsim.from_config_rig(RIG, {}), *plan, seed=5)
    run = RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta={"units": "SI"}, path="<quick>", speed=cols["speed"],
                  keyphasor=cols["keyphasor"])
    assert kept_halves(RIG, 0.2 * RIG.omega0)[1] > 0.2
    d = Diagnosis(run, CFG)
    assert not d.sim.compared.cuts and d.sim.compared.step >= 1
    assert len(d.sim.pls) == 5


def test_the_rice_mean_is_the_mean_radius_of_a_noisy_point():
    """A point at radius rho measured with Gaussian noise sigma on each axis: its mean radius is the
    Rice distribution's (numerical integration of r times its density), 1.2533 sigma at the origin,
    rho + sigma^2 / (2 rho) far from it; and a noise-free orbit's spread with the noise's share added
    is what its noisy realisations show, on average, to 0.15 of their own scatter (its mean over 1,000
    realisations is known to 0.03 of it; without the noise's share it is 27-58 of it off)."""
    from scipy import integrate, special

    for k in (0.0, 0.3, 1.0, 2.5, 7.0, 20.0, 39.0, 41.0, 150.0):
        dens = lambda r: r * np.exp(-(r - k) ** 2 / 2.0) * special.i0e(r * k)  # r exp(-(r^2 + k^2)/2) I0(r k)
        want = integrate.quad(lambda r: r * dens(r), max(k - 12, 0), k + 12, limit=200)[0]
        assert rice_mean(k, 1.0) == pytest.approx(want, rel=1e-6)
    assert rice_mean(0.0, 2e-6) == pytest.approx(2e-6 * math.sqrt(math.pi / 2), rel=1e-7)
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 0.2, 2000)
    for rho, wobble, sigma in ((40e-6, 3e-6, 1e-6), (4e-6, 2e-6, 3e-6), (1e-6, 0.5e-6, 5e-6)):
        r = rho + wobble * np.exp(-t / 0.05) * np.cos(2 * math.pi * 90 * t)  # a decaying transient
        x, y = r * np.cos(2 * math.pi * 60 * t), r * np.sin(2 * math.pi * 60 * t)
        spreads = [np.std(np.hypot(x + sigma * rng.standard_normal(len(t)), y + sigma * rng.standard_normal(len(t))))
                   for _ in range(1000)]
        assert expected_spread(x, y, 0, len(t), sigma) == pytest.approx(np.mean(spreads), abs=0.15 * np.std(spreads))


def test_a_decimated_recording_is_read_at_its_full_rate():
    """At 25.6 kHz the paper's rig is compared every 4th sample (the kernel takes the physics' steps
    at every 2nd, 3rd or 4th), and what a left-out sample would give away is read from the
    recording at its full rate and from the model noise-free: every dwell's averages over the same
    whole revolutions, and each transient's spread, the model's with the noise's share added. The
    recording's own model, read so, explains it down to the noise (each such feature within 3.5
    sigma, their sigmas those of one realisation over all the recording's samples); without the
    noise's share its spreads would be tens of sigma off."""
    m = RIG.model(0.12)
    tau, om = stepped_plan(RIG, speeds=(0.3, 0.5, 0.7), holds_s=0.5)  # short dwells: none is cut
    noise = 1.5e-6
    cols, meta = recording(m, RIG, tau, om, seed=5, fs_hz=25_600.0, noise_m=noise)
    d = Diagnosis(_run(cols, meta), CFG)
    c = d.sim.compared
    assert c.step == 4 and c.full_rate and not c.cuts
    assert all(w is not None and w[3] is None for w in c.long) and len(d.spread_rows) == len(d.sim.pls)
    for k in d.spread_rows:  # one realisation over the recording's samples (4x the compared ones)
        p = d.sim.pls[k]
        assert d.spread_n[int(k)] == pytest.approx(4 * (p.i0 - p.start), abs=4)
        assert d.sig[k, TSTD] == pytest.approx(math.hypot(math.sqrt(2) * d.noise / math.sqrt(d.spread_n[int(k)]),
                                                          2e-4 * RIG.clearance_m), rel=1e-9)
    z, _ = d.residual(RIG, m)
    tab = d.table(z)
    assert float(np.max(np.abs(tab[:, AVERAGED]))) < 3.5
    assert float(np.max(np.abs(tab[:, TSTD]))) < 3.5
    _, _, xc, yc = d.sim.simulate(RIG, m, clean=True)
    bare = [expected_spread(xc, yc, d.sim.pls[k].start, d.sim.pls[k].i0, 0.0) for k in d.spread_rows]
    assert float(np.max(np.abs((np.array(bare) - d.rec[d.spread_rows, TSTD]) / d.sig[d.spread_rows, TSTD]))) > 20


def test_an_off_centre_orbit_s_mean_radius_is_read_as_its_noisy_realisations_show_it():
    """A noise-free orbit held off the centre (a side load's: a 35 um circle about a point 40 um
    out, passing 5 um from the centre), read as measured with 3.7 um of noise on each axis: its
    mean radius is its noisy realisations' mean to 0.1 of their scatter (each sample's radius its
    Rice mean). The noise's bias taken at the mean radius instead, noise^2 / (2 r_mean), is 0.1 um
    off, over four times that scatter (the mean of noise^2 / (2 r) over a revolution is larger):
    on a side load of this kind (wide seed 118 case 2) it was 5 sigma of a dwell's mean radius."""
    from rubsweep.diagnose.features import averaged

    rng = np.random.default_rng(11)
    th = np.linspace(0.0, 20 * 2 * math.pi, 20_000, endpoint=False)
    z = 40e-6 + 35e-6 * np.exp(1j * th)
    sigma = 3.7e-6
    read = averaged(z.real, z.imag, th, sigma)[-1]
    means = [np.mean(np.abs(z + sigma * (rng.standard_normal(len(z)) + 1j * rng.standard_normal(len(z)))))
             for _ in range(200)]
    scatter = np.std(means)
    assert read == pytest.approx(np.mean(means), abs=0.1 * scatter)
    r = np.mean(np.abs(z))
    assert abs(r + sigma**2 / (2 * r) - np.mean(means)) > 4 * scatter

"""Synthetic recordings: the model seen through a measuring chain (SI units, probe noise, sampling
rate, keyphasor), for testing identification and diagnosis on data whose truth is known."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .config import Model, Rig, Solver
from .io import run_columns, si_meta, to_si
from .speedrun import profile_run

RECORDING_COLUMNS = ("t", "x", "y", "speed", "keyphasor")
# a recording stands for the rig, so its step is this many times finer than a model's: converged.
# Near the Hopf point of full annular rub a dwell's transient grows, or dies over seconds, from the
# seed its ramp leaves, and the step's own error seeds it too: on the paper's rig past the Hopf
# point the default step's orbit swung 8 times as far as an independent simulation's at a relative
# tolerance of 1e-10, and 4 times finer steps agreed with it to 0.02 um (diagnose.forward.FINE_STEPS)
RECORDING_FINE = 4


def recording(m: Model, rig: Rig, profile_tau, profile_omega, *, solver: Solver | None = None, ic: int = 0,
              seed: int = 0, noise_m: float = 1e-6, fs_hz: float = 10_000.0, effect: str | None = None,
              params: dict | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """A recording of the model ``m`` through the profile (dimensionless tau, Omega), as the rig's probes
    would give it: t (s), x, y (m, with Gaussian noise of ``noise_m`` RMS), speed (rad/s), keyphasor.
    An ``effect`` of the catalogue (SI ``params``) is built into the dynamics or the measuring chain.
    The state's velocities, contact and rolling flags are not in it: a real recording has none."""
    from .catalogue import lookup

    params = params or {}
    eff = lookup(effect) if effect is not None else None
    if eff is not None:
        m = eff.apply(m, rig, params)
    solver = solver or Solver()
    solver = replace(solver, steps_per_whirl=RECORDING_FINE * solver.steps_per_whirl)
    run = profile_run(m, profile_tau, profile_omega, solver, ic=ic, seed=seed, sample_dt=rig.omega0 / fs_hz)
    cols = to_si(run_columns(run.samples), rig)
    theta = np.unwrap(cols["theta"])
    rng = np.random.default_rng(seed + 7919)
    x = cols["x"] + rng.normal(0.0, noise_m, len(cols["x"]))
    y = cols["y"] + rng.normal(0.0, noise_m, len(cols["y"]))
    if eff is not None:  # the measuring chain, after the noise (a DAQ saturates on the noisy signal)
        x, y = eff.measure(x, y, theta, params)
    cols["x"], cols["y"] = x, y
    cols["t"] = cols["t"] - cols["t"][0]
    meta = si_meta(rig)
    meta.update(kind="recording", sampling_hz=fs_hz, noise_m=noise_m, status=run.status)
    return {k: cols[k] for k in RECORDING_COLUMNS}, meta


def constant_speed(omega: float, duration_tau: float) -> tuple[np.ndarray, np.ndarray]:
    """A profile holding Omega for ``duration_tau``."""
    return np.array([0.0, duration_tau]), np.array([omega, omega])


# the default test plan: plateaus of Omega (no rub, full annular rub, then a long hold where the
# paper's rig is past the Hopf point, so that partial rub has time to grow out of full annular rub)
DEFAULT_PLAN = (0.2, 0.3, 0.4, 0.5, 0.55, 0.6, 0.65, 0.85)
DEFAULT_HOLDS = (0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 2.0)


def stepped_plan(rig: Rig, speeds=DEFAULT_PLAN, holds_s=DEFAULT_HOLDS, ramp_s: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """A stepped-speed test plan: each speed (Omega) held for its ``holds_s``, ramps of ``ramp_s`` between."""
    if np.isscalar(holds_s):
        holds_s = [float(holds_s)] * len(speeds)
    w0 = rig.omega0
    tau, om = [0.0], [speeds[0]]
    for k, (s, hold) in enumerate(zip(speeds, holds_s)):
        if k:
            tau.append(tau[-1] + ramp_s * w0)
            om.append(s)
        tau.append(tau[-1] + hold * w0)
        om.append(s)
    return np.array(tau), np.array(om)

"""One run at fixed (Omega, mu): choose the step, integrate to steady state, classify.

The step resolves both the forcing and the coupled rotor/stator mode sqrt(1 + beta): at low
Omega the backward whirl is many times faster than the rotation, so the step (and the
sample spacing of the stored orbit, which must not alias the whirl) is set by the faster one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import integrate as K
from . import theory
from .classify import Classification, classify
from .config import Model, Solver
from .errors import InputError
from .initial import ic_kind, initial_state
from .layout import STATUS_NAMES, divergence_radius, pack, settings
from .spectrum import orbit_features



@dataclass(frozen=True)
class StepPlan:
    """Step and windows for one Omega, derived from the solver settings (tau units)."""

    h: float
    period: float
    steps_per_period: int
    sample_every: int
    min_periods: int
    max_periods: int
    window: int
    record_periods: int
    tol_periodic: float
    tol_window: float

    def settings(self, m: Model, omega: float, keep_transient: bool = False) -> np.ndarray:
        """The flat settings vector of the steady kernel."""
        return settings(self.h, self.sample_every, divergence_radius(m, omega), steps_per_period=self.steps_per_period,
                        min_periods=self.min_periods, max_periods=self.max_periods, window=self.window,
                        record_periods=self.record_periods, tol_periodic=self.tol_periodic,
                        tol_window=self.tol_window, keep_transient=keep_transient, block_tau=self.period)


def plan_steps(m: Model, omega: float, solver: Solver) -> StepPlan:
    """Step so that a forcing period holds a whole number of steps, fine enough for the fast mode."""
    w_fast = max(theory.coupled_frequency(m), omega)
    # at Omega = 0 there is no forcing period; use blocks of 8 whirl periods
    period = 2.0 * math.pi / omega if omega > 0.0 else 16.0 * math.pi / w_fast
    h_max = theory.max_step(m, omega, solver.steps_per_whirl)
    n_needed = max(solver.min_steps_per_period, math.ceil(period / h_max))
    n_samp = max(solver.min_samples_per_period, math.ceil(period * w_fast / (2.0 * math.pi) * solver.samples_per_whirl))
    n_samp = min(n_samp, n_needed)
    every = math.ceil(n_needed / n_samp)
    n_per = every * n_samp
    window = max(2, math.ceil(solver.window_tau / period))
    min_periods = max(solver.min_periods, math.ceil(solver.min_tau / period))
    max_periods = min(solver.max_periods, math.ceil(solver.max_tau / period))
    max_periods = max(max_periods, min_periods, 3 * window + 1)
    record = max(solver.min_record_periods, math.ceil(solver.record_tau / period))
    # a hard bound on the work of one run
    need = (max(min_periods, 3 * window + 1) + record) * n_per
    if need > solver.max_steps:
        raise InputError(
            f"at Omega = {omega:g} a run needs at least {need:,} steps (fast mode {w_fast:.3g} rad/tau), "
            f"over max_steps = {solver.max_steps:,}; lower beta or raise max_steps",
            key="[solver] max_steps",
        )
    max_periods = min(max_periods, solver.max_steps // n_per - record)
    return StepPlan(
        period / n_per, period, n_per, every, min_periods, max_periods, window, record,
        solver.tol_periodic, solver.tol_window,
    )


@dataclass
class Run:
    """A finished run: its steady-state samples, features and classification."""

    omega: float
    mu: float
    ic: int
    ic_kind: str
    y0: np.ndarray
    status: str
    periods: int
    plan: StepPlan
    samples: np.ndarray  # (n, 7): tau, X, Y, X', Y', contact, stick
    steady_start: float  # tau where the record window (the steady state) starts
    result: Classification
    features: dict = field(default_factory=dict)
    model: Model | None = field(default=None, repr=False)  # the model it ran (set by rubsweep.simulate)
    config: object = field(default=None, repr=False)  # and its config, for the file's metadata

    def write(self, path) -> None:
        """The run as a Parquet (or CSV) file of docs/interfaces.md, with its model in the metadata."""
        from .io import run_table, write

        table, meta = run_table(self, self.model or Model(mu=self.mu),
                                self.config.to_dict() if self.config is not None else None)
        write(table, meta, path)

    @property
    def steps(self) -> int:
        return (self.periods + self.plan.record_periods) * self.plan.steps_per_period


def simulate(
    m: Model,
    omega: float,
    solver: Solver | None = None,
    *,
    ic: int = 0,
    seed: int = 0,
    y0: np.ndarray | None = None,
    keep_transient: bool = False,
) -> Run:
    """Integrate Eq. (4) at (omega, m.mu) from start ``ic`` (or ``y0``) to steady state and classify it."""
    solver = solver or Solver()
    plan = plan_steps(m, omega, solver)
    if y0 is None:
        y0 = initial_state(m, omega, ic, seed)
    y0 = np.ascontiguousarray(y0, dtype=np.float64)
    status, periods, samples, _blocks = K.run_steady(pack(m, omega), y0, plan.settings(m, omega, keep_transient))
    steady_start = periods * plan.period
    status_name = STATUS_NAMES[int(status)]
    rec = samples[samples[:, K.C_TAU] >= steady_start - 1e-9 * plan.period]
    if status == K.STATUS_DIVERGED:
        feats = {}
    else:
        feats = orbit_features(
            rec[:, K.C_TAU], rec[:, K.C_X], rec[:, K.C_Y], omega, m.R0, m.Rd,
            vx=rec[:, K.C_VX], vy=rec[:, K.C_VY], stick=rec[:, K.C_STICK] > 0.5,
        )
    result = classify(feats, status=status_name, periods=int(periods))
    return Run(
        omega=float(omega), mu=float(m.mu), ic=int(ic), ic_kind=ic_kind(ic) if y0 is not None else "given",
        y0=y0, status=status_name, periods=int(periods), plan=plan, samples=samples,
        steady_start=steady_start, result=result, features=feats, model=m,
    )


def warm(kernel: str) -> None:
    """Compile one kernel now, "steady" or "profile" (each with a form of ``acceleration``), or load it
    from numba's cache: two processes compiling the two side by side take half the minute that one
    process takes for both, one after the other (numba's compile is single-threaded Python)."""
    m = Model(mu=0.12)
    p = pack(m, 0.7)
    if kernel == "steady":
        simulate(m, 0.7)
        K.acceleration(p, np.zeros(4), 0.0, 0.0, 0.7, False, 1.0)
    elif kernel == "profile":
        K.run_profile(p, np.zeros(4), settings(0.05, 1, 10.0), np.array([0.0, 1.0]), np.array([0.7, 0.7]), 0.0,
                    np.empty(0))
        K.acceleration(p, np.zeros(4), 0.0, 0.0, 0.7, False, 1.0, 0.0)
    else:
        raise ValueError(f"unknown kernel {kernel!r}")

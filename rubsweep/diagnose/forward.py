"""The forward simulator of a diagnosis: a model through a recording's own speed history, at its
sample times, its unbalance angle anchored on the keyphasor, measured as the recording was (noise
added before the measuring chain's own effects, as a DAQ adds it). SI in, SI out."""

from __future__ import annotations

import math

import numpy as np

from ..config import Config, Model
from ..errors import InputError
from .features import MIN_PLATEAU_S, plateaus


class Simulator:
    """The model through a recording's speed history, at its sample times, measured like it."""

    def __init__(self, run, cfg: Config):
        from ..identify import unbalance_angle

        if cfg.rig is None:
            raise InputError("diagnose needs a config with a [rig] (the nominal model in SI units)", cfg.path)
        if run.units != "SI":
            raise InputError("diagnose reads SI recordings (metres, seconds, rad/s)", run.path)
        if run.speed is None:
            raise InputError("has no 'speed' column: diagnose simulates through the recording's speed history",
                             run.path)
        self.run, self.cfg, self.rig = run, cfg, cfg.rig
        t = run.t
        self.ts = float(t[1] - t[0])
        self.theta, self.phase_source = unbalance_angle(run, self.rig.unbalance_phase_deg)
        if self.phase_source not in ("keyphasor", "theta column"):
            raise InputError("has no keyphasor: the unbalance phase is unknown (a dropped keyphasor?)", run.path)
        w0 = self.rig.omega0
        # one sample past the end, so the run covers every recorded sample
        self.prof_tau = np.append((t - t[0]) * w0, (t[-1] - t[0] + 2 * self.ts) * w0)
        self.prof_om = np.append(np.maximum(run.speed, 0.0), max(run.speed[-1], 0.0)) / w0
        self.pls = plateaus(t, run.speed)
        if not self.pls:
            raise InputError(f"has no constant-speed plateau of {MIN_PLATEAU_S} s or longer to compare on", run.path)

    def simulate(self, m: Model, chain=(), dphase: float = 0.0, noise=None):
        """x, y (m) of model ``m`` at the recording's samples, noise-free or with ``noise`` (x and y
        arrays, m) added before the measuring ``chain`` ((effect, parameters) pairs of the
        catalogue's measurement effects); ``dphase`` (rad) turns the unbalance."""
        from ..io import run_columns, to_si
        from ..speedrun import profile_run

        theta0 = float(self.theta[0] + dphase)
        r = profile_run(m, self.prof_tau, self.prof_om, self.cfg.solver, ic=0, theta0=theta0,
                        settle=False, sample_dt=self.ts * self.rig.omega0, y0=self._start(m, theta0))
        cols = to_si(run_columns(r.samples), self.rig)
        n = len(self.run.t)
        x, y = cols["x"][:n], cols["y"][:n]
        if len(x) < n:
            x = np.concatenate([x, np.full(n - len(x), np.nan)])
            y = np.concatenate([y, np.full(n - len(y), np.nan)])
        if noise is not None:
            x, y = x + noise[0], y + noise[1]
        th = self.theta + dphase
        for effect, params in chain:
            x, y = effect.measure(x, y, th, params)
        return x, y

    def _start(self, m: Model, theta0: float) -> np.ndarray:
        """The steady state at the first speed, at shaft angle theta0 (as the recording starts)."""
        from .. import integrate as K
        from ..initial import initial_state
        from ..simulate import plan_steps
        from ..layout import pack
        from ..speedrun import profile_run

        om = float(self.prof_om[0])
        if om <= 0:
            return np.zeros(4)
        plan = plan_steps(m, om, self.cfg.solver)
        _, _, _, blocks = K.run_steady(pack(m, om), initial_state(m, om, 0), plan.settings(m, om))
        s = blocks[-1, K.B_PX:K.B_PVY + 1].copy()  # at shaft angle 0
        extra = (theta0 % (2 * math.pi)) / om
        if extra < 1e-9:
            return s
        r = profile_run(m, np.array([0.0, extra]), np.array([om, om]), self.cfg.solver, y0=s, settle=False)
        return r.y_end

"""The forward simulator of a diagnosis: a model of a (calibrated) rig through a recording's own
speed history, at its sample times, its unbalance angle anchored on the keyphasor, started from
the state the recording shows, and measured as the recording was (noise added before the
measuring chain's own effects, as a DAQ adds it). SI in, SI out."""

from __future__ import annotations

import math
from contextlib import contextmanager

import numpy as np

from .. import integrate as K
from ..config import Config, Model
from ..errors import InputError
from ..layout import divergence_radius, pack, settings
from ..shooting import Revolution, carry
from ..speedrun import profile_step, sample_step
from .compared import compare, settling_s
from .features import AveragedFeatures, averaged, MIN_PLATEAU_REVS, MIN_PLATEAU_S, MIN_WINDOWS, WINDOW_REVOLUTIONS, noise_sigma, segments

START_SAMPLES = 300  # samples of the start window (30 ms at 10 kHz: 1.5 periods of the free rotor)
START_MIN = 24  # fewer samples before the first contact: the start from a local polynomial instead
START_CONTACT = 0.7  # the start window ends where the recorded radius first reaches this share of the clearance
START_POLY = 21  # samples of the local cubic fit of a start in contact
START_DELTA = 1e-3  # the perturbation of the start state (of the clearance, dimensionless) for its linear response
FINE_STEPS = 2  # the kernel's step is this many times finer from the ramp into a dwell near its Hopf point ...
HOPF_MARGIN = 1.1  # ... one whose full annular rub loses stability (theory.mu_hopf) below this many times the friction


class Simulator:
    """Models through a recording's speed history, at its sample times, measured like it: the
    part of it a diagnosis compares (:mod:`.compared`), or all of it (``whole``)."""

    def __init__(self, run, cfg: Config, whole: bool = False):
        from ..identify import unbalance_angle

        if cfg.rig is None:
            raise InputError("diagnose needs a config with a [rig] (the nominal model in SI units)", cfg.path)
        if run.units != "SI":
            raise InputError("diagnose reads SI recordings (metres, seconds, rad/s)", run.path)
        if run.speed is None:
            raise InputError("has no 'speed' column: diagnose simulates through the recording's speed history",
                             run.path)
        self.cfg, self.rig = cfg, cfg.rig
        self.evaluations = 0  # simulations through the record (diagnose.costs)
        self.kernel_steps = 0  # kernel steps of every run, the start windows' included
        self.carried = {"linear": 0, "integrated": 0, "stationary": 0}  # how the model was carried over the record's cuts
        self.cut_features: dict = {}  # trimmed dwell -> the model's AVERAGED features over its left-out revolutions
        self.original = run  # the recording as given; self.run is the part compared
        # the orbits each cut's carry went by at the last evaluation not in ``perturbing``: the
        # chord start of the next evaluations a parameter's step away (a fit's Jacobian columns)
        self.orbits: dict = {}
        self.chord = False
        self._samples = None  # the buffer the kernel writes a whole record's samples into (_run)
        self._prep = None  # the last model's step and packed parameters (_prepared) ...
        self._profile = None  # ... and the buffers of its speed profile (omega0, tau, Omega)
        t = run.t
        w_fast = self.rig.omega0 * math.sqrt(1.0 + self.rig.ks_N_per_m / self.rig.kb_N_per_m)
        pls, kind = segments(t, run.speed, w_fast)
        if not pls:
            span, top = float(t[-1] - t[0]), float(np.max(run.speed))
            raise InputError(
                f"is too short or too slow to compare on: {span:.3g} s up to {top:.4g} rad/s holds no constant-speed "
                f"plateau of {MIN_PLATEAU_S} s and {MIN_PLATEAU_REVS} revolutions, nor {MIN_WINDOWS} speed windows of "
                f"{WINDOW_REVOLUTIONS} revolutions", run.path)
        theta, self.phase_source = unbalance_angle(run, self.rig.unbalance_phase_deg)
        if self.phase_source not in ("keyphasor", "theta column"):
            raise InputError("has no keyphasor: the unbalance phase is unknown (a dropped keyphasor?)", run.path)
        self.theta_original = theta
        # decimated to the rate the features need, long dwells trimmed: the cost of every
        # evaluation is set by the plateaus and the physics, not by the samples
        self.noise = noise_sigma(run.x, run.y)  # at the full rate: the compared samples keep each their noise
        # the kernel's step through this recording (s), as the physics asks for it
        m0 = self.rig.model(self.rig.mu if self.rig.mu is not None else cfg.model.mu)
        h, _ = profile_step(m0, float(np.max(run.speed)) / self.rig.omega0, cfg.solver)
        self.compared = compare(run, theta, pls, kind, self.rig, w_fast, self.noise, whole=whole,
                                step_s=h / self.rig.omega0)
        run = self.run = self.compared.run
        # cut (index in joins) -> (dwell, its first left-out revolution in the recording's steady window)
        self.windows = {w[3]: (k, w[2]) for k, w in enumerate(self.compared.long) if w is not None and w[3] is not None}
        self.theta, self.pls, self.kind = self.compared.theta, self.compared.segments, kind
        self.fine_from, self._mu_hopf = None, None
        self.refine(m0)
        t = run.t
        self.n = len(t)
        self.ts = float(t[1] - t[0])
        # one sample past the end, so the run covers every recorded sample
        self.t_rel = np.append(t - t[0], t[-1] - t[0] + 2 * self.ts)
        self.speed = np.append(np.maximum(run.speed, 0.0), max(run.speed[-1], 0.0))
        # the kernel follows the keyphasor's angle, not the speed column's integral
        self.theta_prof = np.append(self.theta, self.theta[-1] + 2 * self.ts * self.speed[-1])
        # the start window: the first samples before the recording nears the stator
        r = np.hypot(run.x, run.y)
        near = np.flatnonzero(r[:START_SAMPLES] > START_CONTACT * self.rig.clearance_m)
        self.n_start = int(near[0]) if len(near) else min(START_SAMPLES, self.n)
        self.start_poly = None
        if self.n_start < START_MIN:
            self.start_poly = self._polynomial_start()

    def refine(self, m0: Model) -> None:
        """Finer steps from the ramp into the first dwell near its Hopf point at ``m0``'s friction
        (:meth:`_fine_from`): the config's at first, the recording's own where a diagnosis has
        identified it. Set before the first simulation: it moves the model's last digits."""
        self.fine_from = self._fine_from(m0)

    def _fine_from(self, m0: Model) -> int | None:
        """The compared sample from which the kernel takes FINE_STEPS times finer steps (None:
        nowhere): the start of the ramp into the first dwell whose full annular rub is near or past
        its Hopf point, where it loses stability at a friction under HOPF_MARGIN times ``m0``'s
        (the dwell before the Hopf point matters too: its transient dies slowly). There a transient grows, or dies over seconds, from the seed the ramp leaves,
        and the step's own error seeds it too: on the paper's rig past the Hopf point (0.9 omega0,
        mu 0.12, 1.4 s dwells) the orbit's radius swung 8 times as far at the default step as in
        an independent simulation at a relative tolerance of 1e-8 or 1e-10, and at half the step
        it agreed with it to 0.3 um of 1.9 (chi^2 at the truth 4,972 -> 30.6 at 0.3 um of noise, 27.6
        at a quarter of the step, where finer steps only from the ramp into the dwell past the Hopf
        point left 429; the default 0.2-0.85 plan at 1 um of noise: the top dwell's 32.4 -> 23.3, as
        at a quarter of the step, for 22% more kernel steps)."""
        from .. import theory

        if self._mu_hopf is None:  # (each dwell's Hopf friction is the rig's, whatever m0's mu: once)
            self._mu_hopf = [theory.mu_hopf(m0, p.speed / self.rig.omega0) for p in self.pls]
        for k, mu in enumerate(self._mu_hopf):
            if math.isfinite(mu) and mu < HOPF_MARGIN * m0.mu:
                return int(self.pls[k - 1].i1) if k else 0
        return None

    def _polynomial_start(self) -> np.ndarray:
        """x, y, vx, vy (SI) at the first sample from a local cubic fit of the first START_POLY samples."""
        k = min(START_POLY, self.n)
        tt = self.run.t[:k] - self.run.t[0]
        out = []
        for c in (self.run.x[:k], self.run.y[:k]):
            p = np.polyfit(tt, c, 3)
            out.append((p[-1], p[-2]))
        return np.array([out[0][0], out[1][0], out[0][1], out[1][1]])

    def _run(self, rig, m: Model, y0: np.ndarray, theta0: float, n_samples: int | None = None, feats=None,
             kept: bool = False):
        """The kernel through the recording's speed profile (the first n_samples of it), sampled at
        the recording's times: dimensionless samples. At each cut of the compared record the state
        is carried over the revolutions left out by the map of one revolution (shooting.carry): the
        steady half of the dwell starts where the whole dwell would have brought the model. With
        ``feats`` (x, y (dimensionless), theta -> the AVERAGED features, m), the features' means
        over the left-out revolutions inside the recording's steady window of each trimmed dwell
        are kept in ``self.cut_features`` (dwell -> (features, seconds)), for the two windows.
        ``kept``: the samples go into the simulator's own buffer, kept between simulations (a view
        of it is returned: read it before the next kept run), else into an array of this run's."""
        w0 = rig.omega0
        end = len(self.t_rel) if n_samples is None else min(n_samples + 1, len(self.t_rel))
        prof_tau, prof_om, dt, coarse, fine, r_div, p = self._prepared(rig, m, end)
        # the finer steps from here on (the ramp into a dwell near its Hopf point, _fine_from)
        fine_at = self.fine_from if self.fine_from is not None and 0 < self.fine_from < end - 1 else None
        if self.fine_from == 0:
            coarse = fine

        def stepping(at: int) -> tuple:
            """(step, steps per sample, dense) of a run from sample ``at``."""
            return fine if fine_at is not None and at >= fine_at else coarse

        def steps(tau, at: int):
            """The settings of a run over ``tau`` from sample ``at`` and its steps: densely sampled, a
            whole number of the physics' steps over the run, so that it ends on its last sample's time."""
            h, every, dense = stepping(at)
            span = float(tau[-1] - tau[0])
            if not dense:
                return settings(h, every, r_div), int(math.ceil(span / h))
            n = max(1, int(math.ceil(span / h - 1e-9)))
            return settings(span / n * (1.0 + 1e-12), 1, r_div, sample_dt=dt), n

        def upto(b: int) -> bool:
            """The state from sample a to sample ``b`` (a run whose last sample is the state there,
            so that the next run starts from it): False where it diverged."""
            nonlocal a, y
            tau = prof_tau[a:b + 1].copy()
            h, _, dense = stepping(a)
            if not dense:
                tau[-1] -= 1e-6 * h  # it ends on sample b's step, whatever the round-off of its length
            s, n_steps = steps(tau, a)
            status, got, y_end = run(tau, prof_om[a:b + 1], float(self.theta_prof[a] + shift), s)
            self.kernel_steps += n_steps
            if status == K.STATUS_DIVERGED or got < b - a:
                a += got
                return False
            a, y = b, y_end
            return True

        shift = theta0 - float(self.theta_prof[0])
        a, y = 0, np.asarray(y0, float)
        # the samples go into one buffer, each segment's after the last; a simulation's is kept
        # between simulations (40 s at 25.6 kHz: 9 MB that were allocated, touched and copied at each)
        buf = self._samples if kept else None

        def run(tau, om, theta, s):
            """The kernel over ``tau`` into the buffer from sample ``a``: status, rows written, end state."""
            nonlocal buf
            rows = a + K.profile_rows(s, tau)
            if buf is None or len(buf) < rows:
                grown = np.empty((max(rows, (len(self.t_rel) if kept else end) + 8), K.N_COLS_PROFILE))
                if buf is not None:
                    grown[:a] = buf[:a]
                buf = grown
                if kept:
                    self._samples = grown
            status, got, y_end, _ = K.run_profile_into(buf[a:], p, y, s, tau, om, theta,
                                                        K.writable(self.theta_prof[a:a + len(tau)]))
            return status, got, y_end

        for c, (j, revs, rate) in enumerate(self.compared.joins):
            if j >= end - 1:
                break
            if fine_at is not None and a < fine_at < j - 1 and not upto(fine_at):  # the coarse steps end there
                return buf[:a]
            # to the last kept sample before the cut (j - 1), then over the rest of the dwell: the part
            # of a revolution between the two kept samples on either side of the cut (its own angle, so
            # the unbalance does not jump), and the whole revolutions left out (shooting.carry)
            h = stepping(a)[0]
            if not upto(j - 1):
                return buf[:a]
            y_end = y
            buf[j - 1] = 0.0  # sample j - 1 is the state at the cut
            buf[j - 1, K.C_X], buf[j - 1, K.C_Y] = y_end[0], y_end[1]
            win = self.windows.get(c) if feats is not None else None
            rev = Revolution(p, rate / w0, float(self.theta_prof[j] + shift), h, r_div, feats if win else None)
            y_end = rev.lead_in(y_end, float(self.theta_prof[j] - self.theta_prof[j - 1]))  # at its own angle: no kick
            # (a start state's runs, n_samples before the first cut, never get here)
            # (where no orbit is found, the map is integrated for the time a transient is given to
            # settle, compared.settling_s, before the motion is taken as stationary)
            settle = max(1, int(math.ceil(settling_s(rig) * rate / (2.0 * math.pi))))
            y, how, f = carry(rev, y_end, revs, m.R0, None if win is None else win[1],
                              chord=self.orbits.get(c) if self.chord else None, settle=settle, step=self.chord != "near")
            if not self.chord:
                self.orbits[c] = (rev.orbit.jacobian, rev.orbit.gradient) if rev.orbit is not None else None
            if win is not None and f is not None:
                self.cut_features[win[0]] = (f, (revs - max(win[1], 0)) * 2.0 * math.pi / rate)
            self.kernel_steps += rev.steps
            self.carried[how] += 1
            a = j
        if fine_at is not None and a < fine_at < end - 1 and not upto(fine_at):
            return buf[:a]
        s, n_steps = steps(prof_tau[a:], a)
        _, got, _ = run(prof_tau[a:], prof_om[a:], float(self.theta_prof[a] + shift), s)
        self.kernel_steps += n_steps
        return buf[:a + got]

    def _prepared(self, rig, m: Model, end: int):
        """What a run of model ``m`` over the first ``end`` profile points needs besides its start:
        the profile (tau, Omega dimensionless), the sample spacing, the step and how samples are
        taken, the divergence radius and the packed model, once per simulation (it runs the kernel
        six times: its start window's five runs, then the record). The profile goes into buffers
        kept between simulations: a first version kept each run's own arrays instead, and the
        next simulation's samples then paged fresh memory in (the short recording's evaluation
        3.7 -> 4.8 ms)."""
        w0 = rig.omega0
        if self._profile is None or self._profile[0] != w0:
            if self._profile is None:
                self._profile = [None, np.empty(len(self.t_rel)), np.empty(len(self.speed))]
            self._profile[0] = w0
            np.multiply(self.t_rel, w0, out=self._profile[1])
            np.divide(self.speed, w0, out=self._profile[2])
        prof_tau, prof_om = self._profile[1][:end], self._profile[2][:end]
        kept = self._prep
        if kept is not None and kept[0] is m and kept[1] == w0 and kept[2] == end:
            return (prof_tau, prof_om) + kept[3]
        om_max = float(np.max(prof_om))
        dt = self.ts * w0
        # samples closer than the physics' step are taken between the steps (dense output); and the
        # finer steps past the ramp into a dwell near its Hopf point (_fine_from)
        h0 = profile_step(m, om_max, self.cfg.solver)[0]
        coarse, fine = sample_step(h0, dt, dense=True), sample_step(h0 / FINE_STEPS, dt, dense=True)
        out = (dt, coarse, fine, divergence_radius(m, om_max), pack(m, float(prof_om[0])))
        self._prep = (m, w0, end, out)
        return (prof_tau, prof_om) + out

    # what stays in the process that read the recording: the recording as given, at its full rate,
    # and its shaft angle (the setup's two windows, the friction and discovery read them; a fit on a
    # worker reads only the compared part). A 40 s recording at 25.6 kHz pickled 55 MB into every
    # screen and fit sent to a worker, and its screens took 4x the short recording's time.
    LOCAL = ("original", "theta_original", "_samples", "_prep", "_profile")  # (and the buffers: each process has its own)

    def __getstate__(self):
        return {k: (None if k in self.LOCAL else v) for k, v in self.__dict__.items()}

    @contextmanager
    def perturbing(self):
        """Evaluations a parameter's step from the last one (a fit's finite-difference Jacobian
        columns): each cut's carry starts Newton from that evaluation's orbit (shooting's chord
        steps), two runs of a revolution instead of seven. The result is a function of this
        evaluation and the one it perturbs only, whatever ran before: a fit is as repeatable as
        without it."""
        self.chord = True
        try:
            yield
        finally:
            self.chord = False

    @contextmanager
    def near(self):
        """Evaluations of other models near the last one (a fit's other starts, a screen's): each
        cut's carry starts Newton from that evaluation's orbit, as in :meth:`perturbing`, and falls
        back to the finite differences where that does not converge; the features' gradient, where
        a window reads it, is each model's own. A function of this evaluation and that one only."""
        self.chord = "near"
        try:
            yield
        finally:
            self.chord = False

    def start_state(self, rig, m: Model, chain=(), dphase: float = 0.0) -> np.ndarray:
        """The rotor state (dimensionless) the recording starts in, for this model: the initial state
        whose response over the start window best fits the recorded samples there (least squares on
        the response's linear dependence on the state, which is exact out of contact), the
        measuring chain's own change of the samples taken out. A recording that starts in contact
        gives its start from a local cubic fit instead."""
        e, w0 = rig.eccentricity_m, rig.omega0
        if self.start_poly is not None:
            p = self.start_poly
            return np.array([p[0] / e, p[1] / e, p[2] / (e * w0), p[3] / (e * w0)])
        n = self.n_start
        theta0 = float(self.theta[0] + dphase)
        base = self._run(rig, m, np.zeros(4), theta0, n)[:n]
        x0, y0 = base[:, K.C_X], base[:, K.C_Y]
        target_x, target_y = self.run.x[:n] / e, self.run.y[:n] / e
        for effect, params in chain:  # the chain's change at the response from rest, in units of e
            cx, cy = effect.measure(x0 * e, y0 * e, self.theta[:n] + dphase, params)
            target_x = target_x - (cx / e - x0)
            target_y = target_y - (cy / e - y0)
        d = START_DELTA * m.R0
        cols = []
        for i in range(4):
            s0 = np.zeros(4)
            s0[i] = d
            r = self._run(rig, m, s0, theta0, n)[:n]
            cols.append(np.concatenate([r[:, K.C_X] - x0, r[:, K.C_Y] - y0]) / d)
        A = np.column_stack(cols)
        b = np.concatenate([target_x - x0, target_y - y0])
        s, *_ = np.linalg.lstsq(A, b, rcond=None)
        return s

    def simulate(self, rig, m: Model, chain=(), dphase: float = 0.0, noise=None, n_end: int | None = None,
                 clean: bool = False):
        """x, y (m) of model ``m`` of ``rig`` at the recording's samples, noise-free or with ``noise``
        (x and y arrays, m) added before the measuring ``chain`` ((effect, parameters) pairs of the
        catalogue's measurement effects); ``dphase`` (rad) turns the unbalance. ``n_end``: simulate
        the first n_end samples only (the rest are zeros, for a fit of the early plateaus).
        ``clean``: also the noise-free x, y through the chain (x, y, x_clean, y_clean), and the
        model's features over the left-out revolutions of each trimmed dwell (``cut_features``)."""
        self.evaluations += 1
        y0 = self.start_state(rig, m, chain, dphase)
        e = rig.eccentricity_m
        self.cut_features = {}

        def measured(xd, yd, th):  # the AVERAGED features of the model's samples of a left-out revolution, measured
            xs, ys = xd * e, yd * e
            for effect, params in chain:
                xs, ys = effect.measure(xs, ys, th, params)
            return averaged(xs, ys, th, self.noise)

        # (read as the recording's noise would leave them on average: its mean radius, features.rice_mean)
        feats = measured if chain else AveragedFeatures(e, self.noise)

        samples = self._run(rig, m, y0, float(self.theta[0] + dphase), n_end, feats if clean and self.windows else None,
                            kept=True)
        n = self.n
        x, y = samples[:n, K.C_X] * e, samples[:n, K.C_Y] * e
        if len(x) < n:
            short = n_end is not None and len(x) >= min(n_end, n)
            x = np.concatenate([x, np.full(n - len(x), 0.0 if short else np.nan)])
            y = np.concatenate([y, np.full(n - len(y), 0.0 if short else np.nan)])
        xc, yc = x, y
        if noise is not None:
            x, y = x + noise[0], y + noise[1]
        th = self.theta + dphase
        for effect, params in chain:
            x, y = effect.measure(x, y, th, params)
            if clean:
                xc, yc = effect.measure(xc, yc, th, params)
        return (x, y, xc, yc) if clean else (x, y)

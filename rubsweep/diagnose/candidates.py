"""The models a diagnosis fits to a recording: the calibrated nominal one, and the calibrated
nominal one with one or two effects of the catalogue.

Every model is a :class:`~rubsweep.diagnose.fit.Problem` over named coordinates:

* ``cal.<key>``: ln(value / nominal) of each calibrated ``[rig]`` quantity
  (:mod:`rubsweep.calibration`), with a Gaussian prior of the rig's relative uncertainty;
* ``<effect>.<coordinate>``: each effect's own coordinates (its object says which, with its
  bounds, starts and the map to its catalogue parameters);
* ``mu`` (unless an effect's friction law owns it) and ``dphase``, a small correction of the
  keyphasor's unbalance angle, which every model refits so that neither can pass for an effect.

Its cost is the MAP objective chi^2 + prior chi^2; it is ranked by BIC (cost + k ln n, with k the
coordinates without a prior); it is adequate when its chi^2 reaches the noise (:data:`ADEQUATE_SIGMAS`).
"""

from __future__ import annotations

import functools
import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from ..calibration import MAX_LOG, calibrated, prior
from ..config import Config, Model
from ..catalogue import lookup
from ..effects import Coord, Effect, free_receptance, measuring_order
from ..errors import InputError
from ..integrate import writable
from .features import (AVERAGED, SATURATED, TSTD, UNLOCKED, J, FeatureTable, angle_means, carries_1x, clip_level,
                       expected_spreads, motion_power, radius_spread, sigmas, unlocked_share)
from .costs import charge, counted
from .fit import N_POLISH, STUCK_ABOVE, Problem, Solution, fit, profile_sigmas
from .forward import Simulator

MU_SCAN = (0.02, 0.05, 0.08, 0.11, 0.14, 0.18, 0.24, 0.32, 0.45)  # nominal mu starts
CAL_SCAN = (-2.0, -1.0, -0.5, 0.5, 1.0, 2.0)  # calibration starts, one quantity at a time, in prior sigmas
RESCAN_SHARE = 0.9  # a runout whose fit takes this share of the nominal fit's excess over the noise and misses the noise: searched again (Diagnosis.candidate)
STAGE_SCAN = (-1.0, -0.5, 0.5, 1.0)  # ... around a stage's point, for the next stage
STAGE_KEEP = 4  # the starts a stage ranked best that the next one evaluates again
NOISE_SEED = 20250447  # the measuring noise of simulations: fixed, so a diagnosis is repeatable
MU = Coord("mu", 0.0, 1.0, 0.1)
DPHASE = Coord("dphase", -0.3, 0.3, 0.01, nuisance=True)  # rad: what a keyphasor sampled at ts leaves open
CAL = "cal"
# a model is adequate when chi^2 <= dof + ADEQUATE_SIGMAS sqrt(2 dof): within 3 sigma of what
# noise alone gives. dof is measured, not counted: the chi^2 that two independent noise
# realisations of the recording's level give on the model's own simulation (NOISE_REALISATIONS
# pairs), times the share (n - k) / n the fitted coordinates leave of it. Counting the features instead would overstate it: the
# discrete ones (contact fraction, saturation, whirl frequency) match exactly, and the model floor
# of every length feature lowers the others' share of noise.
ADEQUATE_SIGMAS = 3.0
NOISE_REALISATIONS = 12
NOISE_REFERENCE_SEED = 4471
SIGNIFICANT = 3.0  # a calibrated value this many posterior sigmas from the config's differs from it ...
CHANGE_MIN = 0.05  # ... and by at least this much: no rig value is known better, and a 3% zeta shift at 3 sigma
# was seen on an exact rig (an ingested 12.8 kHz recording), where the posterior sigma is optimistic
DETERMINED = 0.5  # ... and is determined by the recording when its posterior sigma is under this share of its prior's
LINEAR_SHARE = 0.7  # plateaus whose recorded radius stays under this share of the clearance: the rotor alone
# a window of a run-up holds the linear response at its speed where the speed moves by at most this
# share of the resonance's half-width (the free decay rate s = zeta omega0, 1/s) within one decay time
# 1/s: |dw/dt| <= QUASI_STEADY s^2. The paper's rig run up at 33 rad/s^2 sits at 0.06 of it, and its
# free windows give e within 0.2% and zeta within 1.5% of the truth (blind seed 32 case 12)
QUASI_STEADY = 0.25
OFFSET_WINDOWS = 4  # a run-up's windows below contact from which the linear response is fitted with a constant 1X
# beside it (a probe runout's: two complex numbers more than the response's e, ks, zeta and phase)
TRANSIENT = ("transient_r_std", "transient_r_max")
WHIP_RATIO = 0.5  # a backward whirl faster than this share of the speed: dry whip, at the coupled natural frequency
PARTIAL = 0.05  # a plateau in contact for more than 1 - this of its samples is in contact throughout
RAMP_KNOWN = 0.005  # the relative speed error under which the ramp into a plateau is known well enough for its transient


@dataclass
class Fit:
    """A fitted model: its effects (none: the nominal model), their catalogue parameters and
    1-sigma, mu, the phase correction, the calibration, chi^2 of the data and of the priors, the
    coordinate counts, the residuals (full feature table, 0 where a feature is not compared) and
    the simulated (x, y) at the best point, and its coordinate values (to start other fits from)."""

    effects: tuple[str, ...]
    parameters: dict = field(default_factory=dict)  # effect -> catalogue parameters (SI)
    sigma: dict = field(default_factory=dict)  # effect -> their 1-sigma
    mu: float = math.nan
    mu_sigma: float = math.nan
    dphase: float = 0.0
    calibration: dict = field(default_factory=dict)  # [rig] key -> nominal, fitted, sigma, prior_rel, ...
    chi2: float = math.inf
    prior_chi2: float = 0.0
    k: int = 0  # coordinates without a prior (the BIC's parameters)
    n_coords: int = 0
    n: int = 0  # residuals compared
    z: np.ndarray = field(repr=False, default=None)
    sim: tuple = field(repr=False, default=None)
    values: dict = field(repr=False, default_factory=dict)
    extra: dict = field(default_factory=dict)  # what the test determines where the parameters are not
    start_cost: float | None = None  # the cost at the nested start (the nominal fit it contains)
    error: str | None = None
    noise_chi2: float | None = None  # the chi^2 noise alone gives on these features (Diagnosis.noise_reference)
    solution: Solution | None = field(repr=False, default=None)  # the fitter's own result
    abandoned: int = 0  # least-squares runs abandoned as stuck far above a better model (fit.STUCK_EVALS)
    nominal_cost: float | None = None  # the cost of the nominal fit it was fitted beside (its starts came from it)
    parts: tuple = ()  # the effects of the fits it started from (a pair: its singles' fits)

    @property
    def name(self) -> str:
        return "+".join(self.effects) if self.effects else "none"

    @property
    def cost(self) -> float:
        """The MAP objective: chi^2 of the data plus chi^2 of the calibration priors."""
        return self.chi2 + self.prior_chi2

    def bic(self, n: int) -> float:
        return self.cost + self.k * math.log(n)

    @property
    def dof(self) -> float:
        """What noise alone leaves of chi^2 after the fit: the measured noise chi^2 times
        (n - k) / n, the share the k fitted coordinates do not absorb of n compared residuals (the
        residuals less the coordinates, where the noise was not measured)."""
        if self.noise_chi2 is None:
            return max(self.n - self.n_coords, 1.0)
        return max(self.noise_chi2 * (self.n - self.n_coords) / max(self.n, 1), 1.0)

    @property
    def reduced_chi2(self) -> float:
        return self.chi2 / self.dof

    @property
    def adequate(self) -> bool:
        """chi^2 within ADEQUATE_SIGMAS of what noise alone gives."""
        return not self.strained(ADEQUATE_SIGMAS)

    def strained(self, sigmas: float) -> bool:
        """chi^2 beyond ``sigmas`` standard deviations of what noise alone gives (or not finite)."""
        return not (math.isfinite(self.chi2) and self.chi2 <= self.dof + sigmas * math.sqrt(2.0 * self.dof))

    @property
    def indistinct(self) -> str | None:
        """Why one of its effects is at its null within SIGNIFICANT of its own sigma (None: none is)."""
        for e in self.effects:
            why = lookup(e).indistinct(self.extra, SIGNIFICANT)
            if why:
                return f"{e}: {why}"
        return None

    @property
    def flat_parameters(self) -> dict:
        """The parameters of one effect as they are; of two, as ``<effect>.<parameter>``."""
        # (a fit that failed, reported with its error, has none)
        if len(self.effects) == 1:
            return dict(self.parameters.get(self.effects[0], {}))
        return {f"{e}.{k}": v for e in self.effects for k, v in self.parameters.get(e, {}).items()}

    @property
    def flat_sigma(self) -> dict:
        if len(self.effects) == 1:
            return {**self.sigma.get(self.effects[0], {}), "mu": self.mu_sigma}
        return {**{f"{e}.{k}": v for e in self.effects for k, v in self.sigma.get(e, {}).items()}, "mu": self.mu_sigma}


@dataclass
class FitContext:
    """What an effect's coordinates and starts may read of the recording and the nominal fit
    (lengths m, speeds m/s)."""

    rig: object  # the config's (nominal) rig: the scale of bounds and grids
    mu0: float  # the rig's friction
    mu_fit: float  # the nominal fit's
    mus: list[float]  # friction starts: the nominal fit's and the rig's
    vsurf: float  # a typical sliding speed of the test: the surface speed at the median plateau
    sliding_speeds: tuple[float, float]  # the lowest and highest sliding speed of the test
    friction: object  # the friction identified from the recording's contact forces, or None
    orbit_centre: complex  # the mean orbit centre over the plateaus
    fwd1x_excess: complex  # recorded minus nominal forward 1X at the slowest plateau
    peak: float  # the largest |x| or |y| of the recording
    free_plateaus: list = field(default_factory=list)  # no contact, the rotor alone: w (rad/s), f1, b1, dc (complex, m)
    estimates: dict = field(default_factory=dict)  # library term -> parameters the residual force's regression gave
    calibration_start: dict = field(default_factory=dict)  # ... and the calibration beside them (fit coordinates)
    nominal_calibration: dict = field(default_factory=dict)  # [rig] key -> ln(fitted / config) of the nominal fit
    linear_offset: complex | None = None  # the constant forward 1X beside the free rotor's response (m; Diagnosis.linear_offset)

    @property
    def force_scale(self) -> float:
        """The force (N) that deflects the shaft by its clearance, ks x clearance: what a static or
        shaft-locked force is measured in (8.6 N on the paper's rig, 9,300 N on a 46 kg rig of
        844 um, whose side load a fixed 0-100 N range could not fit: wide study seed 100, case 10)."""
        return self.rig.ks_N_per_m * self.rig.clearance_m


def _samples(theta: np.ndarray, window: tuple[int, int]) -> int:
    """Samples of a window (first sample, whole revolutions) of the angle ``theta`` (rad)."""
    a, revs = window
    return int(np.searchsorted(theta, theta[a] + 2.0 * math.pi * revs)) - a


def measured_friction(run, cfg):
    """The friction identified from the recording's contact forces (``identify friction``), or
    None where it has too little sliding contact: a start for mu, and the curve against sliding
    speed for a Stribeck law."""
    from ..identify import identify_friction

    try:
        return identify_friction(run, cfg, bootstrap=0)
    except InputError:
        return None


def under(values: dict, prefix: str) -> dict:
    """The coordinates of ``values`` named ``prefix.<name>``, by their names (an effect's own, or
    the calibration's)."""
    return {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith(prefix + ".")}


def own_fit(fits, name: str) -> dict:
    """Effect ``name``'s coordinates from those of ``fits`` that contain it."""
    return {k: v for f in fits if name in f.effects for k, v in under(f.values, name).items()}


def part_context(ctx: FitContext, part: Fit) -> FitContext:
    """``ctx`` with the friction of ``part`` (a fit with a mu of its own) as the fitted one: the
    starts of a friction law beside the part's effect sit at the part's friction level."""
    if "mu" not in part.values or not math.isfinite(part.mu):
        return ctx
    return replace(ctx, mu_fit=part.mu, mus=sorted({part.mu, ctx.mu0}))


def unbent(values: dict, effect: Effect) -> dict | None:
    """``values`` with the calibration a model without ``effect`` bends to imitate it
    (``Effect.imitated``) set back to the config's; None where none of it is bent."""
    reset = {f"{CAL}.{k}": 0.0 for k in effect.imitated if values.get(f"{CAL}.{k}", 0.0)
             and effect.imitates(k, values[f"{CAL}.{k}"])}
    return dict(values, **reset) if reset else None


def as_base(f: Fit) -> dict:
    """A fit's coordinate values as the base of another model's start, with its Coulomb level as
    mu where a friction law of its own replaced mu (a pair with a Stribeck law at its null, refitted
    as its other effect alone, started at the nominal fit's mu, 11% off the rig's, and missed the
    basin: blind seed 12 case 8, a runout left at reduced chi^2 9.1 beside the pair's 1.12)."""
    return f.values if "mu" in f.values or not math.isfinite(f.mu) else dict(f.values, mu=f.mu)


class Diagnosis:
    """A recording's features, noise and uncertainties, and the fits of models to it."""

    @property
    def original(self):
        """The recording as given (the friction and discovery read it whole): the simulator's, so
        that it stays where it was read when a fit is sent to a worker (Simulator.LOCAL)."""
        return self.sim.original

    def __init__(self, run, cfg: Config, *, max_nfev: int = 40, whole: bool = False):
        for name in ("x", "y"):  # a file's reader checks this; a recording handed over in memory may not be
            bad = int(np.sum(~np.isfinite(getattr(run, name))))
            if bad:
                raise InputError(f"{name} has {bad} NaN or infinite samples (an orbit that escaped, or a dropped channel)",
                                 run.path)
        with ThreadPoolExecutor(1) as beside:
            # the friction from the contact forces on a thread beside the rest of the setup: it is
            # numpy and scipy on every sample (0.3 s of 40 s at 25.6 kHz), which let go of the GIL
            friction = beside.submit(measured_friction, run, cfg)
            self._setup(run, cfg, max_nfev, whole)
            self.friction = friction.result()
        # the lowest and highest sliding speed of the test (m/s): the surface speed at the slowest
        # and fastest plateau in contact (or of all plateaus, if none is)
        touch = [p.speed for p, f in zip(self.sim.pls, self.rec[:, J["contact_fraction"]]) if f > 0.5] or [p.speed for p in self.sim.pls]
        rd = self.rig.contact_radius_m
        self.sliding_speeds = (min(touch) * rd, max(max(touch) * rd, 1.2 * min(touch) * rd))
        # a typical sliding speed of the test (m/s): the surface speed at the median plateau
        self.vsurf = float(np.median([p.speed for p in self.sim.pls])) * rd
        self.mu0 = cfg.rig.mu if cfg.rig.mu is not None else cfg.model.mu
        # the kernel's finer steps near the Hopf point, at the larger of the config's friction and
        # the recording's own (a rig's mu is often a guess in its config)
        measured = self.friction.mu if self.friction is not None and math.isfinite(self.friction.mu) else 0.0
        self.sim.refine(self.rig.model(max(self.mu0, measured)))
        self.quantities = calibrated(self.rig)
        self.n = int(self.active.sum())
        self.noise_chi2: float | None = None  # set by noise_reference()
        self.noise_chi2_sd: float | None = None
        self.n_end: int | None = None  # during a stage of a fit: the samples its plateaus need
        # set by the search outside the catalogue before it verifies library terms
        self.term_estimates: dict = {}
        self.calibration_start: dict = {}

    def _setup(self, run, cfg: Config, max_nfev: int, whole: bool) -> None:
        """The compared record, its features, noise and uncertainties."""
        self.sim = Simulator(run, cfg, whole)
        self.cfg = cfg
        self.rig = cfg.rig
        self.max_nfev = max_nfev
        self._check_units(run)  # before anything is computed from the samples
        r0 = self.rig.clearance_m
        self.noise = self.sim.noise  # at the full rate: the compared samples keep each their noise
        run = self.run = self.sim.run  # what is compared: decimated, long dwells trimmed (diagnose.compared)
        self.features = FeatureTable(run.t, self.sim.theta, r0, self.rig.contact_radius_m, self.sim.pls, self.noise)
        self.rec = self.features(run.x, run.y)
        self._two_windows(r0)
        self._full_rate_spreads()
        # what is compared: every feature of every plateau, but a speed window's transient (it has none)
        self.active = np.ones(self.rec.shape, bool)
        ss = run.extra.get("speed_sigma")
        for k, p in enumerate(self.sim.pls):
            if p.start >= p.i0:
                self.active[k, [J[f] for f in TRANSIENT]] = False
            elif ss is not None:
                # the ramp into the plateau, as well as its speed is known: the transient after it is
                # compared only where the speed history is known to RAMP_KNOWN
                a = self.sim.pls[k - 1].i1 if k else 0
                if a < p.i0 and np.max(ss[a:p.i0] / np.maximum(run.speed[a:p.i0], 1e-9)) > RAMP_KNOWN:
                    self.active[k, [J[f] for f in TRANSIENT]] = False
        # one fixed realisation of the recording's noise level measures every simulation: the noise
        # bias of maxima and ripple is the recording's, and the cost stays smooth in the parameters
        rng = np.random.default_rng(NOISE_SEED)
        self.noise_xy = self.noise * rng.standard_normal((2, len(run.t)))
        self.unlocked = unlocked_share(run.x, run.y, self.sim.theta, self.sim.pls, self.noise)
        self.motion = motion_power(run.x, run.y, self.sim.pls, self.noise)  # about each orbit's centre
        self.sig = sigmas(self.sim.pls, self.noise, r0, self.sim.ts, self.rec, self.unlocked,
                          run.extra.get("phase_sigma"), self.long_n, self.features.rivals(run.x, run.y), self.motion,
                          self.spread_n)

    def _two_windows(self, r0: float) -> None:
        """The trimmed dwells' AVERAGED features over two windows (compared.Compared.long; every
        segment's where the compared record is decimated): the recording's over its whole steady
        half at the full rate (they replace those of the kept part in ``rec``), and the model's
        over the kept part, noise-free (``long_features``)."""
        self.long = {k: w for k, w in enumerate(self.sim.compared.long) if w is not None}
        self.long_rows = np.array(sorted(self.long), dtype=int)
        self.long_features, self.long_n = None, {}
        if not self.long:
            return
        rows = list(self.long_rows)
        orig = self.original

        rec = angle_means(orig.x, orig.y, self.sim.theta_original, [self.long[k][0] for k in rows])
        self.long_n = {k: _samples(self.sim.theta_original, self.long[k][0]) for k in rows}
        self.rec[np.ix_(rows, AVERAGED)] = rec
        kept = [self.long[k][1] for k in rows]
        cs = (self.features.cos, self.features.sin)  # of the compared samples' shaft angle, kept once
        # the model's noise-free samples, read as the recording's noise would leave them on average
        # (sigma = 0: a noisy realisation of them, the noise reference's, read as it is)
        self.long_features = lambda x, y, sigma=self.noise: angle_means(x, y, self.sim.theta, kept, cs, sigma)
        self.long_kept_s = np.array([n * 2.0 * math.pi / self.sim.pls[k].speed for k, (_, n) in zip(rows, kept)])
        # compared samples against recorded ones: the noise reference scales the kept part's noise by it
        n_kept = [_samples(self.sim.theta, w) for w in kept]
        self.long_share = np.sqrt(np.array(n_kept) / np.array([self.long_n[k] for k in rows]))

    def _full_rate_spreads(self) -> None:
        """Where the compared record is decimated (:attr:`.compared.Compared.full_rate`), each
        transient's spread as the recording shows it at its full rate (it replaces the compared
        samples' in ``rec``; ``spread_n``: plateau -> the samples it is read over), against the
        model's noise-free with the noise's share added (:meth:`_spreads`): one realisation of noise
        over all the recording's samples, where two over the compared ones had set its sigma."""
        tr = self.sim.compared.transients if self.sim.compared.full_rate else []
        self.spread_rows = np.array([k for k, w in enumerate(tr) if w is not None], dtype=int)
        self.spread_n = {}
        self._spread_a = np.array([self.sim.pls[k].start for k in self.spread_rows], dtype=np.int64)  # compared samples
        self._spread_b = np.array([self.sim.pls[k].i0 for k in self.spread_rows], dtype=np.int64)
        # (a read-only recording, a file's columns, copied once, not once a transient)
        x, y = (writable(c) for c in (self.original.x, self.original.y)) if len(self.spread_rows) else (None, None)
        for k in self.spread_rows:
            a, b = tr[k]
            self.rec[k, TSTD] = radius_spread(x, y, a, b)
            self.spread_n[int(k)] = b - a

    def _spreads(self, xc: np.ndarray, yc: np.ndarray) -> np.ndarray:
        """The model's transient spreads (``spread_rows``) from its noise-free x, y (m, through the
        measuring chain) as the recording's noise would leave them (:func:`.features.expected_spread`)."""
        xc, yc = writable(np.ascontiguousarray(xc, float)), writable(np.ascontiguousarray(yc, float))
        return expected_spreads(xc, yc, self._spread_a, self._spread_b, self.noise)

    def _long(self, xc: np.ndarray, yc: np.ndarray, carried: bool = True) -> np.ndarray:
        """The model's AVERAGED features of the trimmed dwells over the recording's steady window:
        its noise-free x, y (m, through the measuring chain) over the kept part, and the left-out
        revolutions inside the window as the simulator carried them (Simulator.cut_features),
        weighted by their seconds; as the recording's noise would leave them on average: each
        sample's radius is its Rice mean (:func:`.features.rice_mean`; r + noise^2 / (2 r) far from
        the centre, which an orbit held off the centre comes near: the mean of noise^2 / (2 r) over
        its revolution, not noise^2 / (2 r_mean), is its mean radius' bias, 5 sigma more on a side
        load's dwell of wide seed 118 case 2). ``carried=False``: the kept part alone."""
        f = self.long_features(xc, yc)
        for i, k in enumerate(self.long_rows if carried else ()):
            cut = self.sim.cut_features.get(int(k))
            if cut is not None:
                fc, t_cut = cut
                f[i] = (t_cut * fc + self.long_kept_s[i] * f[i]) / (t_cut + self.long_kept_s[i])
        return f

    def stages(self, effects=()) -> list[np.ndarray]:
        """The plateaus a fit takes on before all of them (row masks): the free ones (the rotor
        without contact: the linear response, where side load, anisotropy, eccentricity, shaft
        stiffness and damping show alone), then, for a model that clips, the synchronous unclipped
        ones, then the synchronous ones (no regime jump in their cost), each where they are fewer than all and
        enough. (A stage of every plateau but the partial rubs, tried for a Stribeck recording it did
        not turn, cost a third of a diagnosis' time: it was taken out.)"""
        n = len(self.sim.pls)
        free = np.zeros(n, bool)
        free[self.free()] = True
        sync = self.synchronous()
        # ... and, for a model that clips, the unclipped ones of these first: its limit shows only
        # on the clipped plateaus, and it needs the calibration the others give
        clean = sync & ~self.clipped() if any(e.clips for e in effects) else sync
        out = []
        for mask, least in ((free, 2), (clean, 3), (sync, 3)):
            if least <= mask.sum() < n and not any(np.array_equal(mask, o) for o in out):
                out.append(mask)
        return out

    def _unseen(self, name: str, effects, rows: np.ndarray) -> bool:
        """A coordinate the plateaus ``rows`` cannot see: on the free plateaus, what acts only in
        contact (mu, the stator's stiffness, the clearance, the contact radius, the coordinates of
        effects that act only in contact); on plateaus that are not clipped, a clipping's."""
        own = [e for e in effects if name.startswith(e.name + ".")]
        if self._is_free(rows) and (name in ("mu", f"{CAL}.kb_N_per_m", f"{CAL}.clearance_m", f"{CAL}.contact_radius_m")
                                    or any(not e.acts_free for e in own)):
            return True
        return any(e.clips for e in own) and not np.any(rows & self.clipped())

    def _is_free(self, rows: np.ndarray) -> bool:
        free = np.zeros(len(self.sim.pls), bool)
        free[self.free()] = True
        return bool(np.array_equal(rows, free))

    def _restrict(self, rows: np.ndarray | None) -> None:
        """Compare only the plateaus of ``rows`` (None: all again), simulating no further than they need."""
        if rows is None:
            self.active, self.n, self.n_end = self._active_all, int(self._active_all.sum()), None
            return
        self._active_all = getattr(self, "_active_all", self.active)
        self.active = self._active_all & rows[:, None]
        self.n = int(self.active.sum())
        self.n_end = max(p.i1 for p, r in zip(self.sim.pls, rows) if r) + 1

    def noise_reference(self, fit: "Fit") -> None:
        """The chi^2 that noise alone gives on the compared features: the model of ``fit``
        simulated without noise, measured with two independent noise realisations of the
        recording's level, NOISE_REALISATIONS times; its mean and standard deviation."""
        effects = tuple(lookup(n) for n in fit.effects)
        rig, m, chain, dphase, _ = self.build(effects, fit.values, None)
        x, y = self.sim.simulate(rig, m, (), dphase)
        th = self.sim.theta + dphase

        def measured(xn, yn):
            for effect, params in chain:
                xn, yn = effect.measure(xn, yn, th, params)
            return xn, yn

        # the noise of a realisation over the kept part, against the same part noise-free, scaled to
        # the recording's steady window
        xm, ym = measured(x, y)
        clean = self._long(xm, ym, carried=False) if self.long else None
        clean_spread = self._spreads(xm, ym)
        rows = np.ix_(self.long_rows, AVERAGED)
        # the compared samples against the recording's: a realisation's spread over the first, scaled to the second
        spread_share = np.sqrt([(self.sim.pls[k].i0 - self.sim.pls[k].start) / self.spread_n[int(k)]
                                for k in self.spread_rows])
        rng = np.random.default_rng(NOISE_REFERENCE_SEED)
        chis = []
        for _ in range(NOISE_REALISATIONS):
            fs, noisy = [], []
            for _ in range(2):
                xn, yn = measured(x + self.noise * rng.standard_normal(len(x)), y + self.noise * rng.standard_normal(len(y)))
                fs.append(self.features(xn, yn))
                noisy.append((xn, yn))
            diff = fs[0] - fs[1]
            if self.long:  # one realisation over the recording's long window, against the noise-free model
                diff[rows] = (self.long_features(*noisy[0], 0.0) - clean) * self.long_share[:, None]
            if len(self.spread_rows):  # and over the recording's whole transient, at its full rate
                diff[self.spread_rows, TSTD] = (fs[0][self.spread_rows, TSTD] - clean_spread) * spread_share
            chis.append(float(np.sum(((diff / self.sig)[self.active]) ** 2)))
        self.noise_chi2, self.noise_chi2_sd = float(np.mean(chis)), float(np.std(chis))

    def _check_units(self, run) -> None:
        r = np.hypot(run.x, run.y)
        if np.median(r) > 50 * self.rig.clearance_m:
            raise InputError(f"radii are {np.median(r) / self.rig.clearance_m:.0f}x the clearance: are the displacements "
                             "in mm where m are expected? (convert x, y to metres)", run.path)
        if not np.any(r > 0.5 * self.rig.clearance_m):
            raise InputError("never comes within half the clearance of the stator: there is no rub to diagnose "
                             "(the speed never reaches contact)", run.path)

    # -- the model at coordinate values --------------------------------------------------

    def cal_coords(self) -> list[Coord]:
        """ln(value / nominal) of each calibrated quantity, with its prior."""
        out = []
        for q in self.quantities:
            s = prior(self.rig, q.key)
            out.append(Coord(f"{CAL}.{q.key}", -min(5 * s, MAX_LOG), min(5 * s, MAX_LOG), s, prior=s))
        return out

    def calibrated_rig(self, v: dict[str, float]):
        """The rig at calibration coordinates ``v`` (the damping set last: a cs gives zeta with kb)."""
        rig = self.rig
        for q in sorted(self.quantities, key=lambda q: q.key in ("zeta", "cs_Ns_per_m")):
            c = v.get(f"{CAL}.{q.key}", 0.0)
            if c:
                rig = q.set(rig, q.value(self.rig) * math.exp(c))
        return rig

    def build(self, effects: tuple[Effect, ...], v: dict[str, float], ctx):
        """The rig, model, measuring chain and phase correction at coordinate values ``v``."""
        rig = self.calibrated_rig(v)
        params = {e.name: e.parameters(under(v, e.name), ctx, rig) for e in effects}
        owner = next((e for e in effects if e.owns_mu), None)
        mu = params[owner.name].pop("mu") if owner is not None else v["mu"]
        m = rig.model(mu)
        chain = []
        for e in effects:
            if e.kind == "measurement":
                chain.append((e, params[e.name]))
            else:
                m = e.apply(m, rig, params[e.name])
        # whatever order the model names them in (a pair named clipping first had added the runout
        # after the clip, and ended at reduced chi^2 35 where in the physical order it reaches 0.85,
        # blind seed 12 case 11)
        return rig, m, measuring_order(chain), v["dphase"], params

    def residual(self, rig, m: Model, chain=(), dphase: float = 0.0):
        """Normalised feature residuals of model ``m`` (measured through ``chain``), over the
        compared features, and its (x, y)."""
        if self.long or len(self.spread_rows):
            x, y, xc, yc = self.sim.simulate(rig, m, chain, dphase, self.noise_xy, self.n_end, clean=True)
        else:
            x, y = self.sim.simulate(rig, m, chain, dphase, self.noise_xy, self.n_end)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            return np.full(self.n, 1e6), (x, y)
        f = self.features(x, y, self.long_rows)
        if self.long:  # a trimmed dwell's steady averages (every segment's, decimated): the model's noise-free (two windows)
            f[np.ix_(self.long_rows, AVERAGED)] = self._long(xc, yc)
        if len(self.spread_rows):  # and, decimated, the transients' spreads
            f[self.spread_rows, TSTD] = self._spreads(xc, yc)
        return ((f - self.rec) / self.sig)[self.active], (x, y)

    def table(self, z: np.ndarray) -> np.ndarray:
        """Residuals back into the (plateau, feature) table, 0 where not compared."""
        out = np.zeros(self.rec.shape)
        out[self.active] = z
        return out

    def context(self, nominal: "Fit") -> FitContext:
        """What the effects' starts read: the recording's features and the nominal fit's."""
        f0 = self.features(*nominal.sim)
        fwd = [J["fwd1_re"], J["fwd1_im"]]
        return FitContext(
            rig=self.rig, mu0=self.mu0, mu_fit=nominal.mu, mus=sorted({nominal.mu, self.mu0}), vsurf=self.vsurf,
            sliding_speeds=self.sliding_speeds, friction=self.friction,
            orbit_centre=complex(np.mean(self.rec[:, J["dc_x"]]), np.mean(self.rec[:, J["dc_y"]])),
            fwd1x_excess=complex(*(self.rec[0, fwd] - f0[0, fwd])), peak=clip_level(self.run.x, self.run.y),
            free_plateaus=[{"w": self.sim.pls[k].speed,
                            "f1": complex(self.rec[k, J["fwd1_re"]], self.rec[k, J["fwd1_im"]]),
                            "b1": complex(self.rec[k, J["bwd1_re"]], self.rec[k, J["bwd1_im"]]),
                            "dc": complex(self.rec[k, J["dc_x"]], self.rec[k, J["dc_y"]])} for k in self.free()],
            estimates=dict(self.term_estimates), calibration_start=dict(self.calibration_start),
            linear_offset=None if self.linear_offset is None else self.linear_offset[1],
            nominal_calibration=under(nominal.values, CAL))

    def free(self) -> list[int]:
        """The plateaus where the rotor runs free: recorded radius under LINEAR_SHARE of the
        clearance, and steady (a plateau, not a window of a run-up)."""
        return [k for k in self._below_contact() if self.active[k, J["transient_r_max"]]]

    def _below_contact(self) -> list[int]:
        """The plateaus and windows whose recorded radius stays under LINEAR_SHARE of the clearance."""
        return [k for k in range(len(self.sim.pls)) if self.rec[k, J["r_max"]] < LINEAR_SHARE * self.rig.clearance_m]

    def linear_windows(self) -> list[int]:
        """The plateaus and run-up windows whose forward 1X is the free rotor's steady response: the
        recorded radius under LINEAR_SHARE of the clearance, and the speed steady or moving slowly
        against the rotor's decay (QUASI_STEADY). A run-up has no plateau, but its slow windows below
        contact give the linear start as well as plateaus do."""
        t, w = self.run.t, self.run.speed
        decay = self.rig.zeta * self.rig.omega0  # 1/s: c / 2m
        out = []
        for k in self._below_contact():
            a, b = self.sim.pls[k].i0, max(self.sim.pls[k].i1 - 1, self.sim.pls[k].i0 + 1)
            if abs(w[b] - w[a]) / max(t[b] - t[a], 1e-12) <= QUASI_STEADY * decay**2:  # rad/s^2
                out.append(k)
        return out

    # -- problems and fits ---------------------------------------------------------------

    def coordinates(self, effects: tuple[Effect, ...], ctx) -> list[Coord]:
        coords = self.cal_coords()
        for e in effects:
            coords += [c.named(e.name) for c in e.coordinates(ctx)]
        if not any(e.owns_mu for e in effects):
            coords.append(MU)
        return coords + [DPHASE]

    def problem(self, effects: tuple[Effect, ...], ctx, starts: list[dict]) -> Problem:
        """The fit problem of a model with ``effects`` (none: the nominal model) from ``starts``."""

        def residual(v):
            rig, m, chain, dphase, _ = self.build(effects, v, ctx)
            return self.residual(rig, m, chain, dphase)

        def report(v):
            rig, _, _, _, params = self.build(effects, v, ctx)
            out = {f"{e.name}.{k}": x for e in effects for k, x in params[e.name].items()}
            owner = next((e for e in effects if e.owns_mu), None)
            out["mu"] = params[owner.name]["mu_kinetic"] if owner is not None else v["mu"]
            for q in self.quantities:
                out[f"{CAL}.{q.key}"] = q.value(rig)
            return out

        nfev = min([e.max_nfev for e in effects if e.max_nfev] or [self.max_nfev])
        profile = next((f"{e.name}.{e.profile}" for e in effects if e.profile), None)
        n_polish = max([e.n_polish for e in effects if e.n_polish] or [N_POLISH])
        return Problem(self.coordinates(effects, ctx), residual, report, starts, max_nfev=nfev, profile=profile,
                       n_polish=n_polish, perturbing=self.sim.perturbing, near=self.sim.near, counter=self.sim)

    def _fit(self, names: tuple[str, ...], ctx, starts: list[dict], nested: int | None = None, staged: bool = True,
             pinned: tuple[int, ...] = (), beat: float | None = None, wide: bool = False,
             contains: tuple[int, ...] = (), held: frozenset = frozenset()) -> Fit:
        """Fit the model with effects ``names`` from ``starts`` (``nested``: the index of the start
        that is the nominal fit it contains; ``pinned``: starts polished and carried through every
        stage whatever their cost, an effect's estimate at the config's calibration). Staged: the plateaus of :meth:`stages` first, each stage's best point
        a start of the next, then all plateaus. ``beat``: the cost the fit must come near to matter
        (:data:`.fit.STUCK_EVALS`; a stage's cost, over fewer plateaus, is below the whole's; a stage
        that ends over STUCK_ABOVE times above it ends the fit). ``wide``:
        its end polished again across the ripple of partial rub (:data:`.fit.FD_WIDE`); ``contains``:
        the starts that are other models this one contains (a pair's singles' fits), seen again as
        given by the last fit, as the nested one is; ``held``: coordinates held at the starts' values
        in the last fit)."""
        effects = tuple(lookup(n) for n in names)
        carried, abandoned, far = False, 0, False
        # the nested start as given: the stages move every start, so the last fit evaluates it
        # again as it was, and the model never ends above the one it contains; and so are the
        # starts from the fits of a pair's singles, which it contains too (blind seed 32 case 11: a
        # Stribeck law beside clipping ended at 93, the clipping alone at 30.6)
        contained = [dict(starts[i]) for i in ([] if nested is None else [nested]) + list(contains)]
        nests = nested is not None
        # ... and so are the pinned starts, each as given: a stage of few plateaus can move them far
        # (two free plateaus do not separate a runout from the unbalance, and the stage's point,
        # which every start takes, had it at nothing: blind seed 12 case 8, 106,458 staged
        # against 27.8 from its estimate as given)
        given = [dict(starts[i]) for i in pinned] if staged else []
        if staged:
            stages = self.stages(effects)
            if effects and not any(e.acts_free for e in effects) and stages and self._is_free(stages[0]):
                stages = stages[1:]  # effects only in contact: the free plateaus hold nothing of them
            for rows in stages:
                self._restrict(rows)
                try:
                    prob = self.problem(effects, ctx, starts)
                    prob.carried, prob.pinned, prob.beat = carried, tuple(pinned), beat
                    # what these plateaus cannot see is held at each start's values
                    prob.hold = frozenset(c.name for c in prob.coords if self._unseen(c.name, effects, rows)) | held
                    sol = fit(prob)
                finally:
                    self._restrict(None)
                abandoned += prob.abandoned
                if prob.hold:
                    # every start takes what these plateaus determined, and keeps its own held coordinates
                    starts = [dict(s0, **{k: v for k, v in sol.values.items() if k not in prob.hold}) for s0 in starts]
                    order = list(np.argsort(sol.start_costs))
                    starts = [starts[i] for i in order]
                    nested = None if nested is None else order.index(nested)
                    pinned = [order.index(i) for i in pinned]
                    continue
                if beat is not None and sol.cost > STUCK_ABOVE * max(beat, 1.0):
                    # far above the model it must beat on these plateaus alone, so further above it on
                    # all of them at every start this stage ranked: the fit ends at this stage's point
                    # (or the model it contains, if that is lower), without a polish (blind seed 31
                    # case 11: six fallback singles 2e5 times above a pair at the noise, 30 s)
                    far, starts, nested, pinned, given = True, [sol.values], None, [], []
                    abandoned += 1
                    break
                # the next stage from this one's point, from it with each calibrated quantity moved
                # across its prior (a regime change the next plateaus bring makes the cost jump),
                # and from the STAGE_KEEP starts this stage ranked best (and the nested one)
                scan = [dict(sol.values, **{c.name: float(np.clip(sol.values[c.name] + f * c.prior, c.lo, c.hi))})
                        for c in self.cal_coords() if c.name not in held for f in STAGE_SCAN]
                order = list(np.argsort(sol.start_costs))
                keep = order[:STAGE_KEEP]
                keep += [i for i in ([nested] if nested is not None else []) + list(pinned) if i not in keep]
                if nested is not None:
                    nested = 1 + len(scan) + keep.index(nested)
                pinned = [1 + len(scan) + keep.index(i) for i in pinned]
                starts = [sol.values] + scan + [starts[i] for i in keep]
                carried = True
        starts = starts + [g for g in contained if g not in starts]
        if nests:
            nested = starts.index(contained[0])
        for g in given:
            if g not in starts:
                pinned, starts = list(pinned) + [len(starts)], starts + [g]
        prob = self.problem(effects, ctx, starts)
        prob.carried, prob.pinned, prob.beat, prob.wide = carried and not far, tuple(pinned), beat, wide
        prob.hold = frozenset(held)
        if far:
            prob.n_polish = 0
        sol = fit(prob)
        out = self._result(names, effects, ctx, prob, sol, nested)
        out.abandoned = abandoned + prob.abandoned
        return out

    def _result(self, names, effects, ctx, prob: Problem, sol: Solution, nested) -> Fit:
        rep, sd = sol.reported, sol.sigma
        parameters = {e.name: {k: rep[f"{e.name}.{k}"] for k in e.param_names} for e in effects}
        sigma = {e.name: {k: sd[f"{e.name}.{k}"] for k in e.param_names} for e in effects}
        extra = {}
        for e in effects:
            extra.update(e.extra(under(sol.values, e.name), under(sol.coord_sigma, e.name), ctx))
        cal = {}
        for q in self.quantities:
            c, sc = sol.values[f"{CAL}.{q.key}"], sol.coord_sigma[f"{CAL}.{q.key}"]
            s0 = prior(self.rig, q.key)
            fitted = rep[f"{CAL}.{q.key}"]
            cal[q.key] = {"nominal": q.value(self.rig), "fitted": fitted, "sigma": fitted * sc, "prior_rel": s0,
                          "change": math.exp(c) - 1.0, "z": c / sc if sc > 0 else 0.0,
                          "determined": bool(sc < DETERMINED * s0)}
        cal["mass_kg"] = {"nominal": self.rig.mass_kg, "fitted": self.rig.mass_kg, "sigma": prior(self.rig, "mass_kg") * self.rig.mass_kg,
                          "prior_rel": prior(self.rig, "mass_kg"), "change": 0.0, "z": 0.0, "determined": False,
                          "note": "not determined by a displacement recording under unbalance forcing: ks, kb and "
                                  "the damping are calibrated at this mass"}
        cal["mu"] = {"nominal": self.mu0, "fitted": rep["mu"], "sigma": sd["mu"], "prior_rel": None}
        cal["unbalance_phase_deg"] = {"nominal": self.rig.unbalance_phase_deg,
                                      "fitted": self.rig.unbalance_phase_deg + math.degrees(sol.values["dphase"]),
                                      "sigma": None, "prior_rel": None}
        start_cost = sol.start_costs[nested] if nested is not None else None
        return Fit(tuple(names), parameters, sigma, rep["mu"], sd["mu"], sol.values["dphase"], cal, sol.chi2,
                   sol.prior_chi2, prob.free, len(prob.coords), self.n, self.table(sol.z), sol.sim, sol.values,
                   extra, start_cost, noise_chi2=self.noise_chi2, solution=sol)

    def widen(self, f: Fit, nominal: Fit) -> Fit:
        """The fit with its sigmas widened by the profile its effects ask for (Stribeck's speed),
        for a verdict's model: the profile costs some hundred evaluations."""
        effects = tuple(lookup(n) for n in f.effects)
        if f.solution is None or not any(e.profile for e in effects):
            return f
        ctx = self.context(nominal)
        prob = self.problem(effects, ctx, [])
        sol = f.solution
        sol.sigma = profile_sigmas(prob, sol)
        return self._result(f.effects, effects, ctx, prob, sol, None)

    def clipped(self) -> np.ndarray:
        """The plateaus where the recording saturates (SATURATED of their samples at its extreme)."""
        return self.rec[:, J["saturated"]] >= SATURATED

    def synchronous(self) -> np.ndarray:
        """The plateaus whose recorded orbit is synchronous (forward 1X carries the power)."""
        f1sq = self.rec[:, J["fwd1_re"]] ** 2 + self.rec[:, J["fwd1_im"]] ** 2
        return carries_1x(f1sq, self.rec[:, J["r_mean"]], self.motion) & (self.unlocked <= UNLOCKED)

    @functools.cached_property
    def linear_start(self) -> dict[str, float] | None:
        """Calibration coordinates from the plateaus where the rotor runs free (recorded radius
        under LINEAR_SHARE of the clearance; :meth:`linear_windows`): their forward 1X is the linear response
        e w^2 e^(i dphase) / (ks/m - w^2 + i (c/m) w), which gives e, ks and zeta (and the phase)
        in closed form but for a small least squares. None with fewer than two such plateaus.
        Computed once: the nominal fit and every single candidate start there."""
        fit = self._linear_response(offset=False)
        return None if fit is None else fit[0]

    @functools.cached_property
    def linear_offset(self) -> tuple[dict[str, float], complex] | None:
        """The linear response of :attr:`linear_start` plus a constant forward 1X (m, complex): a
        probe runout's, and the calibration beside it. Without it the response's e, zeta and phase
        bend to take the runout up: on a run-up with a 5.7 um runout (blind seed 42 case 12)
        the runout's fit from those ended at reduced chi^2 10, the diagnosis `unexplained`
        after 273 s, where this fit gives e -7.3% (the truth's -8.2%), the runout 5.82 um at
        -121.7 deg (5.70 at -121.9), and the runout's fit from there alone ends at chi^2 221 (the
        truth's 203; the diagnosis names it at reduced chi^2 1.27). Only for a recording without a
        free plateau (a run-up) and with OFFSET_WINDOWS windows below contact (the constant and
        the response's four numbers need them): a stepped test's free plateaus give the runout's
        own estimate at the config's ks and zeta (:class:`~rubsweep.effects.ProbeRunout`), and
        this start beside it cost wide seed 116's runout 14% more evaluations for the same fit."""
        if self.free() or len(self.linear_windows()) < OFFSET_WINDOWS:
            return None
        return self._linear_response(offset=True)

    def _linear_response(self, offset: bool):
        """(calibration coordinates, the constant forward 1X (m, complex; 0 without ``offset``)) of
        the linear response's least squares over :meth:`linear_windows`; None with fewer than two."""
        from scipy.optimize import least_squares

        rig = self.rig
        free = self.linear_windows()
        if len(free) < 2:
            return None
        w = np.array([self.sim.pls[k].speed for k in free])
        f1 = self.rec[free, J["fwd1_re"]] + 1j * self.rec[free, J["fwd1_im"]]
        scale = rig.clearance_m  # the constant's coordinates in units of the clearance

        def resid(u):
            e, ks, zeta, ph = rig.eccentricity_m * math.exp(u[0]), rig.ks_N_per_m * math.exp(u[1]), rig.zeta * math.exp(u[2]), u[3]
            a = e * np.exp(1j * ph) * free_receptance(rig, w, ks, zeta)
            if offset:
                a = a + scale * (u[4] + 1j * u[5])
            r = (a - f1) / (self.sig[free, J["fwd1_re"]])
            return np.concatenate([r.real, r.imag, [u[0] / 0.3, u[1] / 0.1, u[2] / 0.5, u[3] / 0.3]])

        lo, hi = [-1.5, -1.0, -2.0, -0.3], [1.5, 1.0, 2.0, 0.3]
        if offset:
            lo, hi = lo + [-1.0, -1.0], hi + [1.0, 1.0]
        res = least_squares(resid, np.zeros(len(lo)), bounds=(lo, hi))
        out = {f"{CAL}.eccentricity_m": float(res.x[0]), f"{CAL}.ks_N_per_m": float(res.x[1]), "dphase": float(res.x[3])}
        if rig.damping_key == "zeta":
            out[f"{CAL}.zeta"] = float(res.x[2])
        out = {k: v for k, v in out.items() if k in {c.name for c in self.cal_coords()} | {"dphase"}}
        return out, (complex(scale * res.x[4], scale * res.x[5]) if offset else 0j)

    def whip_start(self) -> dict[str, float] | None:
        """The stator's stiffness from a plateau in dry whip (in contact throughout, whirling
        backward faster than -WHIP_RATIO of the speed): the rotor then whirls at the natural
        frequency of shaft and stator together, so kb = m w_whirl^2 - ks. A model at another kb
        whirls at another frequency, a discrete jump of the cost least squares cannot cross. None
        without such a plateau."""
        cf, wf = self.rec[:, J["contact_fraction"]], self.rec[:, J["whirl_frequency"]]
        whip = [k for k in range(len(self.sim.pls)) if cf[k] >= 1.0 - PARTIAL and wf[k] < -WHIP_RATIO]
        c = next((c for c in self.cal_coords() if c.name == f"{CAL}.kb_N_per_m"), None)
        rig = self.rig
        kb = np.median([rig.mass_kg * (wf[k] * self.sim.pls[k].speed) ** 2 for k in whip]) - rig.ks_N_per_m if whip else 0.0
        if c is None or kb <= 0:
            return None
        return {c.name: float(np.clip(math.log(kb / rig.kb_N_per_m), c.lo, c.hi))}

    def scan_starts(self) -> list[dict]:
        """The nominal fit's starts (calibration coordinates, mu, phase): the config's calibration
        and the free plateaus' linear response (and the dry whip's kb), each at every mu of MU_SCAN,
        the rig's and the friction identified from the recording; and one calibration quantity at a
        time across its prior (CAL_SCAN), at the rig's mu and the identified one."""
        mus = sorted({self.mu0, *MU_SCAN} | ({self.friction.mu} if self.friction else set()))
        cal0 = {c.name: 0.0 for c in self.cal_coords()}
        cals = [dict(cal0, dphase=0.0)]
        lin = self.linear_start
        if lin is not None:
            cals.append({**cal0, **lin})
        whip = self.whip_start()
        if whip is not None:
            cals += [{**c, **whip} for c in cals]
        starts = [dict(c, mu=mu) for c in cals for mu in mus]
        # one quantity at a time across its prior: a regime change (backward whirl entered at a
        # lower damping, contact at a smaller clearance) makes the cost jump, and least squares
        # cannot cross a jump
        for c in self.cal_coords():
            for f in CAL_SCAN:
                for mu in sorted({self.mu0} | ({self.friction.mu} if self.friction else set())):
                    starts.append(dict(cal0, **{c.name: float(np.clip(f * c.prior, c.lo, c.hi))}, mu=mu, dphase=0.0))
        return starts

    def nominal(self, jobs: int = 1) -> Fit:
        """The calibrated Eq. (1) with mu and the unbalance phase: the calibration starts at the
        config's values and at the rotor's linear response on the free plateaus; mu from a scan of
        MU_SCAN (the recording may be in another regime than the rig's mu gives, e.g. backward
        whirl) and the friction identified from the recording's contact forces. ``jobs`` > 1: its
        staged and its flat fit side by side."""
        starts = self.scan_starts()
        # staged, and every start on every plateau at once: the staged fit ranks its starts on a
        # subset of the plateaus first, and a narrow basin in mu (a regime that only the plateaus
        # left out show) can be lost there. The two side by side where there are two jobs: nothing
        # else runs while the nominal fit does
        from joblib import Parallel, delayed

        # (each end polished again across the ripple of partial rub: every candidate's gain is counted
        # against this fit, so a fit stopped short of its own floor makes any effect look like evidence)
        done = Parallel(n_jobs=min(jobs, 2))(delayed(counted)(self.sim, self._fit, (), None, starts, staged=staged,
                                                              wide=True) for staged in (True, False))
        for _, evals, steps in done:  # on this simulator's count, wherever they ran (diagnose.costs)
            charge(self.sim, evals, steps)
        (fit, *_), (flat, *_) = done
        if flat.cost < fit.cost:
            fit = flat
        self.noise_reference(fit)
        fit.noise_chi2 = self.noise_chi2
        return fit

    def candidate(self, names: tuple[str, ...], nominal: Fit, parts: list[Fit] = (), grid: bool = True,
                  beat: float | None = None, only_parts: bool = False, wide: bool = False,
                  held: frozenset = frozenset()) -> Fit:
        """A model with one or two effects, calibrated, with mu and the phase. The starts: the
        nested one (the nominal fit, or a part's fit, with the other effect vanishing), the parts'
        own fits, and each effect's grid (over its physical range, or an estimate read off the
        recording) with the nominal fit's calibration and its mu or the rig's, so that a broken
        nominal fit cannot drag every candidate with it (``grid=False``: the nested start and the
        parts only, to refit from a better nominal fit; ``beat``: the cost it must come near to
        matter, :meth:`_fit`; ``only_parts``: from the parts' points alone, a refit whose other starts
        a fit beside the same nominal fit polished already; ``wide``: its end polished across the
        ripple, :meth:`_fit`; ``held``: calibration coordinates held at the config's values, the
        check of a calibration claim, diagnose._imitations)."""
        effects = tuple(lookup(n) for n in names)
        ctx = self.context(nominal)
        at = {k: 0.0 for k in held}  # every start with the held coordinates at the config's
        from_parts = [s for s in (self._from_part(effects, ctx, nominal, p) for p in parts) if s is not None]
        if only_parts and from_parts:
            out = self._fit(names, ctx, [dict(s, **at) for s in from_parts], staged=False, beat=beat, wide=wide,
                            held=held)
            out.nominal_cost = nominal.cost
            return out
        base = {k: v for k, v in nominal.values.items()}
        owns_mu = any(e.owns_mu for e in effects)
        starts, nested = [], None
        start = self._starter(effects, ctx, nominal)
        nulls = {e.name: e.nested(ctx) for e in effects}
        if all(v is not None for v in nulls.values()):
            nested = len(starts)
            starts.append(start(base, nulls))
        contains = tuple(range(len(starts), len(starts) + len(from_parts)))
        starts += from_parts  # each fit of a model with one of these effects: from it, the other vanishing
        # the calibration, mu and phase of the nominal fit, and the config's own calibration: a
        # nominal fit may have bent the calibration to imitate an effect
        config_cal = dict({k: 0.0 for k in base if k.startswith(CAL)}, mu=nominal.mu, dphase=nominal.dphase)
        cal_est = ctx.calibration_start
        if cal_est and grid and all(e.name in ctx.estimates for e in effects):
            # library terms: from the calibration and the terms the residual force's regression gave
            fill = {e.name: e.starts(ctx)[0] for e in effects}
            starts.append(start(dict(config_cal, **cal_est), fill))
            # and the config's rig as it is, with the rig's mu and no phase correction: the nominal fit
            # may sit in a basin the missing term pushed it into (a phase correction at its bound)
            starts.append(start(dict(config_cal, mu=ctx.mu0, dphase=0.0), fill))
        pinned = []
        estimates = {e.name: e.estimate(ctx) for e in effects} if grid or len(effects) == 1 else {}
        if any(v is not None for v in estimates.values()):
            # the effects' estimates read off the recording at the config's calibration (and at the
            # free plateaus' linear response), each polished whatever its start cost: a nominal fit
            # that bent its calibration to imitate the effect ranks every start near itself first
            # (a 3.5 N side load: 38,400 from the ranked starts, 17.7 from its estimate). A pair
            # starts there with both effects' estimates together (an effect without one from its
            # own single fit, or its first start): a side load's fit bends the calibration to take
            # up a runout beside it, and from there the pair had ended at reduced chi^2 79.8 where
            # from the two estimates together it reaches 1.37 (blind seed 17 case 11)
            fill = {}
            for e in effects:
                fill[e.name] = estimates[e.name] if estimates[e.name] is not None else (own_fit(parts, e.name) or e.starts(ctx)[0])
            lin = self.linear_start
            bases = [dict(config_cal, mu=ctx.mu0, dphase=0.0)] + ([dict(config_cal, mu=ctx.mu0, **lin)] if lin else [])
            if self.linear_offset is not None and any(e.offsets_1x for e in effects):
                # ... and the calibration the response gives beside the effect's constant 1X
                bases.append(dict(config_cal, mu=ctx.mu0, **self.linear_offset[0]))
            for b in bases:
                pinned.append(len(starts))
                starts.append(start(b, fill))
        if not grid:
            pass
        elif len(effects) == 1:
            e = effects[0]
            bases = [base]
            lin = self.linear_start
            if lin is not None:
                # the nominal fit's calibration with e, ks, zeta and the phase the free plateaus give
                # alone: the nominal fit may have bent them to imitate an effect in contact
                bases.append(dict(base, **lin))
            if unbent(base, e) is not None:
                # ... and with what it bent to imitate the effect at the config's values
                bases += [unbent(b, e) or b for b in bases]
            for b in bases + [config_cal]:
                for g in e.starts(ctx):
                    for mu in ([None] if owns_mu else ctx.mus):
                        s = start(b, {e.name: g})
                        if mu is not None:
                            s["mu"] = mu
                        starts.append(s)
        elif len(effects) == 2 and parts and all(sum(e.name in p.effects for e in effects) == 1 for p in parts):
            # a pair from the fits of its singles: both, or one (the screen left the other unfitted alone)
            fill = {e.name: own_fit(parts, e.name) for e in effects if any(e.name in p.effects for p in parts)}
            if len(fill) == 2:  # each effect from its own single fit, together
                # calibration, mu and phase from each part's fit or from the nominal fit (a single effect
                # may have bent the calibration to imitate the other one)
                bases = [as_base(p) for p in parts] + [base, config_cal]
                for b in bases:
                    starts.append(start(b, fill))
                    # each effect at its own first start (its estimate from the recording)
                    starts.append(start(b, {e.name: e.starts(ctx)[0] for e in effects}))
            # each part's effect with the other effect across its own grid (and its estimate, where it
            # has no fit of its own)
            for p in parts:
                (mine,) = [e for e in effects if e.name in p.effects]
                (other,) = [e for e in effects if e.name not in p.effects]
                own = part_context(ctx, p)  # the other effect's starts at the part's friction
                est = other.estimate(own) if other.name not in fill else None
                grid = ([est] if est is not None else []) + list(other.starts(own))
                for b in (as_base(p), base, config_cal):
                    for g in grid:
                        starts.append(start(b, {mine.name: fill[mine.name], other.name: g}))
                # ... and from the part's fit with what it bent to imitate the other effect at the
                # config's values, the other effect at its null and its first start: a runout's fit
                # took a contact radius 13% short for a Stribeck law beside it, and from there the pair
                # ended at chi^2 811 where from the config's radius it reached 37 (blind seed 36 case 11)
                bent = unbent(as_base(p), other)
                if bent is not None:
                    for g in [other.nested(own)] + grid[:1]:
                        if g is not None:
                            starts.append(start(bent, {mine.name: fill[mine.name], other.name: g}))
        elif len(parts) < 2:  # several effects (library terms) at once, each from its own first start
            for b in (base, config_cal):
                starts.append(start(b, {e.name: e.starts(ctx)[0] for e in effects}))
        starts = [dict(s, **at) for s in starts] if held else starts
        out = self._fit(names, ctx, starts, nested, staged=grid, pinned=tuple(pinned), beat=beat, contains=contains,
                        wide=wide, held=held)
        if (grid and not held and len(effects) == 1 and effects[0].offsets_1x and not out.adequate
                and nominal.cost - out.cost >= RESCAN_SHARE * (nominal.cost - out.dof)):
            # a constant 1X (a runout) bends the nominal fit's calibration to take it up, and the
            # free plateaus' linear response with it, so neither start is near this model's basin,
            # nor is the config's calibration where the clearance is some percent off: the
            # calibration is searched again as the nominal fit searches it, the effect at its
            # estimate, every start on every plateau, the end polished across the ripple (blind
            # seed 53 case 8, a 7.9 um runout: its fit ended at chi^2 1,390, the runout estimated
            # to 0.2 um and 0.6 deg, the clearance 9% over the config's; this scan, 350
            # evaluations, ends at 44.6 against the noise's 33.8, the truth's own fit at 30.9, and
            # the diagnosis had gone on to 13,060 evaluations of pairs, 201 s, to say
            # `unexplained`. On the kernel's own recording of that rig the scan ended at reduced
            # chi^2 4.17 without the polish across the ripple, 1.34 with it). Only where the runout
            # took away RESCAN_SHARE of what the nominal fit left over the noise: a runout that is
            # there, its calibration missed (98.5% on that case; 45% on seed 53 case 5, a mount,
            # where the runout is not the story and the scan would buy nothing)
            est = estimates[effects[0].name]  # (read for every single's fit above)
            if est is not None:
                again = self._fit(names, ctx, [start(s, {effects[0].name: est}) for s in self.scan_starts()],
                                  staged=False, beat=beat, wide=True)
                if again.cost < out.cost:
                    out = again
        out.nominal_cost = nominal.cost
        return out

    def _starter(self, effects: tuple[Effect, ...], ctx, nominal: Fit):
        """start(values, fill): a start of the model with ``effects``: the calibration and phase of
        ``values`` (mu too, where no effect owns it), each effect's coordinates from ``fill``
        (effect -> tuple or dict)."""
        own = {e.name: [c.name for c in e.coordinates(ctx)] for e in effects}
        owns_mu = any(e.owns_mu for e in effects)

        def start(values: dict, fill: dict) -> dict:
            s = {k: v for k, v in values.items() if k.startswith(CAL) or k == "dphase"}
            if not owns_mu:
                s["mu"] = values.get("mu", nominal.mu)
            for e in effects:
                f = fill[e.name]
                for i, c in enumerate(own[e.name]):
                    s[f"{e.name}.{c}"] = f[c] if isinstance(f, dict) else f[i]
            return s

        return start

    def _from_part(self, effects: tuple[Effect, ...], ctx, nominal: Fit, part: Fit) -> dict | None:
        """The start of the model with ``effects`` at the point of ``part`` (a fit of a model that
        shares effects with it), the effects ``part`` lacks at their null (None: one has none). A
        friction law's null is Coulomb's at the part's own mu, not the nominal fit's: a runout's fit
        at mu 0.121 beside a broken nominal fit at 0.257 gave its pair with a Stribeck law a start
        at chi^2 1.7e8 in place of the runout's 821 (blind seed 36 case 11)."""
        own = part_context(ctx, part)
        fill = {e.name: under(part.values, e.name) if e.name in part.effects else e.nested(own) for e in effects}
        if any(v is None for v in fill.values()):
            return None
        return self._starter(effects, ctx, nominal)(as_base(part), fill)

    def renominal(self, nominal: Fit, fits: list[Fit]) -> Fit | None:
        """The nominal model refitted from the calibration, mu and phase that the fits of models
        containing it reached (their effects switched off): each such model contains the nominal
        one, so where one of them found a basin the nominal fit missed, the nominal fit can start
        there. The better nominal fit, or None if none is better."""
        starts = [{k: v for k, v in nominal.values.items()}]
        for f in fits:
            if f.error or not f.values:
                continue
            s = {k: v for k, v in f.values.items() if k.startswith(CAL) or k == "dphase"}
            s["mu"] = f.values.get("mu", f.mu)
            starts.append(s)
        refit = self._fit((), None, starts, staged=False)
        if refit.cost < nominal.cost - 0.5:
            refit.noise_chi2 = self.noise_chi2
            return refit
        return None

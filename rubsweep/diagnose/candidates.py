"""The models a diagnosis fits to a recording: the nominal one, and the nominal one with each
effect of the catalogue. A model is a :class:`~rubsweep.diagnose.fit.Problem` built from an
effect object (its coordinates, starts and parameter map) plus the coordinates every model
refits (mu and a small unbalance-phase correction), so that neither can pass for an effect.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..config import Config, Model
from ..effects import CATALOGUE, Coord, Effect
from ..errors import InputError
from .features import J, FeatureTable, clip_level, noise_sigma, sigmas
from .fit import Problem, Solution, fit
from .forward import Simulator

MU_SCAN = (0.02, 0.05, 0.08, 0.11, 0.14, 0.18, 0.24, 0.32, 0.45)  # nominal mu starts
NOISE_SEED = 20250447  # the measuring noise of simulations: fixed, so a diagnosis is repeatable
MU = Coord("mu", 0.0, 1.0, 0.1)
DPHASE = Coord("dphase", -0.3, 0.3, 0.01, nuisance=True)  # rad: what a keyphasor sampled at ts leaves open


@dataclass
class Fit:
    """A fitted model: the effect (or "none"), its catalogue parameters and their 1-sigma, mu,
    the phase correction, chi^2 and the number of fitted coordinates, the residuals and the
    simulated (x, y) at the best point."""

    effect: str
    parameters: dict
    mu: float
    dphase: float
    chi2: float
    k: int  # fitted coordinates
    z: np.ndarray = field(repr=False, default=None)
    sim: tuple = field(repr=False, default=None)
    sigma: dict = field(default_factory=dict)  # 1-sigma of each parameter (and mu), SI
    extra: dict = field(default_factory=dict)  # what the test determines where the parameters are not

    def bic(self, n: int) -> float:
        return self.chi2 + self.k * math.log(n)


@dataclass
class FitContext:
    """What an effect's coordinates and starts may read of the recording and the nominal fit
    (lengths m, speeds m/s)."""

    rig: object
    mu0: float  # the rig's friction
    mus: list[float]  # friction starts: the nominal fit's and the rig's
    vsurf: float  # a typical sliding speed of the test: the surface speed at the median plateau
    sliding_speeds: tuple[float, float]  # the lowest and highest sliding speed of the test
    friction: object  # the friction identified from the recording's contact forces, or None
    orbit_centre: complex  # the mean orbit centre over the plateaus
    fwd1x_excess: complex  # recorded minus nominal forward 1X at the slowest plateau
    peak: float  # the largest |x| or |y| of the recording


def measured_friction(run, cfg):
    """The friction identified from the recording's contact forces (``identify friction``), or
    None where it has too little sliding contact: a start for mu, and the curve against sliding
    speed for a Stribeck law."""
    from ..identify import identify_friction

    try:
        return identify_friction(run, cfg, bootstrap=0)
    except InputError:
        return None


class Diagnosis:
    """A recording's features, noise and uncertainties, and the fits of models to it."""

    def __init__(self, run, cfg: Config, *, max_nfev: int = 40):
        self.sim = Simulator(run, cfg)
        self.run = run
        self.cfg = cfg
        self.rig = cfg.rig
        self.max_nfev = max_nfev
        self._check_units(run)  # before anything is computed from the samples
        r0 = self.rig.clearance_m
        self.noise = noise_sigma(run.x, run.y)
        self.features = FeatureTable(run.t, self.sim.theta, r0, self.rig.contact_radius_m, self.sim.pls, self.noise)
        self.rec = self.features(run.x, run.y)
        # one fixed realisation of the recording's noise level measures every simulation: the noise
        # bias of maxima and ripple is the recording's, and the cost stays smooth in the parameters
        rng = np.random.default_rng(NOISE_SEED)
        self.noise_xy = self.noise * rng.standard_normal((2, len(run.t)))
        self.sig = sigmas(self.sim.pls, self.noise, r0, self.sim.ts, self.rec)
        self.friction = measured_friction(run, cfg)
        # the lowest and highest sliding speed of the test (m/s): the surface speed at the slowest
        # and fastest plateau in contact (or of all plateaus, if none is)
        touch = [p.speed for p, f in zip(self.sim.pls, self.rec[:, J["contact_fraction"]]) if f > 0.5] or [p.speed for p in self.sim.pls]
        rd = self.rig.contact_radius_m
        self.sliding_speeds = (min(touch) * rd, max(max(touch) * rd, 1.2 * min(touch) * rd))
        # a typical sliding speed of the test (m/s): the surface speed at the median plateau
        self.vsurf = float(np.median([p.speed for p in self.sim.pls])) * rd
        self.base_model = cfg.rig.model(cfg.rig.mu if cfg.rig.mu is not None else cfg.model.mu)
        self.n = self.rec.size

    def _check_units(self, run) -> None:
        r = np.hypot(run.x, run.y)
        if np.median(r) > 50 * self.rig.clearance_m:
            raise InputError(f"radii are {np.median(r) / self.rig.clearance_m:.0f}x the clearance: are the displacements "
                             "in mm where m are expected? (convert x, y to metres)", run.path)
        if not np.any(r > 0.5 * self.rig.clearance_m):
            raise InputError("never comes within half the clearance of the stator: there is no rub to diagnose "
                             "(the speed never reaches contact)", run.path)

    def residual(self, m: Model, chain=(), dphase: float = 0.0):
        """Normalised feature residuals of model ``m`` (measured through ``chain``), and its (x, y)."""
        x, y = self.sim.simulate(m, chain, dphase, self.noise_xy)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            return np.full(self.n, 1e6), (x, y)
        f = self.features(x, y)
        return ((f - self.rec) / self.sig).ravel(), (x, y)

    def context(self, nominal: "Fit") -> FitContext:
        """What the effects' starts read: the recording's features and the nominal fit's."""
        f0 = self.features(*nominal.sim)
        fwd = [J["fwd1_re"], J["fwd1_im"]]
        return FitContext(
            rig=self.rig, mu0=self.base_model.mu, mus=sorted({nominal.mu, self.base_model.mu}), vsurf=self.vsurf,
            sliding_speeds=self.sliding_speeds, friction=self.friction,
            orbit_centre=complex(np.mean(self.rec[:, J["dc_x"]]), np.mean(self.rec[:, J["dc_y"]])),
            fwd1x_excess=complex(*(self.rec[0, fwd] - f0[0, fwd])), peak=clip_level(self.run.x, self.run.y))

    # -- the models --------------------------------------------------------------------

    def model(self, effect: Effect | None, v: dict[str, float], ctx: FitContext | None):
        """The model, its measuring chain and the phase correction at coordinate values ``v``."""
        params = effect.parameters(v, ctx) if effect is not None else {}
        mu = params.pop("mu") if effect is not None and effect.owns_mu else v["mu"]
        m0 = replace(self.base_model, mu=mu)
        if effect is None:
            return m0, (), v["dphase"]
        if effect.kind == "measurement":
            return m0, ((effect, params),), v["dphase"]
        return effect.apply(m0, self.rig, params), (), v["dphase"]

    def problem(self, effect: Effect | None, ctx: FitContext | None, starts: list[dict]) -> Problem:
        """The fit problem of ``effect`` (None: the nominal model) from ``starts``."""
        coords = (effect.coordinates(ctx) if effect is not None else []) + \
                 ([] if effect is not None and effect.owns_mu else [MU]) + [DPHASE]

        def residual(v):
            m, chain, dphase = self.model(effect, v, ctx)
            return self.residual(m, chain, dphase)

        def report(v):
            if effect is None:
                return {"mu": v["mu"]}
            params = effect.parameters(v, ctx)
            if not effect.owns_mu:
                params["mu"] = v["mu"]
            return params

        return Problem(coords, residual, report, starts, max_nfev=(effect.max_nfev if effect is not None and
                                                                    effect.max_nfev else self.max_nfev),
                       profile=effect.profile if effect is not None else None)

    def _result(self, name: str, effect: Effect | None, ctx, sol: Solution, k: int) -> Fit:
        params = dict(sol.reported)
        mu = params.pop("mu")
        extra = effect.extra(sol.values, sol.coord_sigma, ctx) if effect is not None else {}
        return Fit(name, params, mu, sol.values["dphase"], sol.chi2, k, sol.z, sol.sim, sol.sigma, extra)

    def nominal(self) -> Fit:
        """Eq. (1) with only mu and the unbalance phase refitted; mu from a scan of MU_SCAN (the
        recording may be in another regime than the rig's mu gives, e.g. backward whirl) and the
        friction identified from the recording's contact forces."""
        mus = sorted({self.base_model.mu, *MU_SCAN} | ({self.friction.mu} if self.friction else set()))
        prob = self.problem(None, None, [{"mu": mu, "dphase": 0.0} for mu in mus])
        return self._result("none", None, None, fit(prob), len(prob.coords))

    def candidate(self, name: str, start: Fit) -> Fit:
        """One effect fitted with mu and the phase. The starts: the effect's own (a grid over its
        physical range, or an estimate read off the recording), each with the nominal fit's mu and
        the rig's, so that a broken nominal fit cannot drag every candidate with it."""
        effect = CATALOGUE[name]
        ctx = self.context(start)
        names = [c.name for c in effect.coordinates(ctx)]
        grid = [dict(zip(names, g)) for g in effect.starts(ctx)]
        if effect.owns_mu:
            starts = [dict(g, dphase=start.dphase) for g in grid]
        else:
            starts = [dict(g, mu=mu, dphase=start.dphase) for g in grid for mu in ctx.mus]
        prob = self.problem(effect, ctx, starts)
        return self._result(name, effect, ctx, fit(prob), len(prob.coords))

"""Where a recording and the model differ, which physics the model left out, and how much better
the fit gets with it (``rubsweep diagnose``).

1. The nominal model (the config's ``[rig]``) is simulated through the recording's own speed
   history, sampled at the recording's sample times, its unbalance angle anchored on the keyphasor,
   and measured like the recording: a fixed realisation of noise at the recording's level (probe
   noise estimated from 4th differences) is added before the measuring chain's own effects.
2. Both are reduced to the same features on every constant-speed plateau of the test (the steady
   second half): forward and backward 1X and 2X (complex, along the keyphasor angle), the orbit
   centre (DC), contact fraction, mean and maximum radius, and the share of saturated samples.
   The transient after each ramp (the plateau's first half: its radius ripple and maximum) is
   compared too: contact damping shows mostly there. Each residual is divided by its uncertainty:
   the noise of two realisations over the plateau's samples, plus a small model floor; on plateaus
   whose orbit is not synchronous (partial rub, backward whirl), a share of the radius. The
   largest residuals are the ``mismatch`` list.
3. Each effect of the catalogue is added to the model and its parameters fitted (with mu and the
   unbalance phase, which every model refits) by least squares on the normalised residuals, after
   a coarse global search over physics-based starts (a regime change makes the cost jump; least
   squares cannot cross a jump). Candidates are ranked by the gain in BIC (chi^2 + k ln n); the
   verdict is the best, or ``none`` if no candidate gains more than BIC_SIGNIFICANT. Every fitted
   parameter comes with its 1-sigma from the fit's covariance.
"""

from __future__ import annotations

import math
import time
from itertools import product
from dataclasses import dataclass, field, replace

import numpy as np

from . import effects as E
from .config import Config, Model
from .errors import InputError
from .spectrum import full_spectrum, relative_velocity

BIC_SIGNIFICANT = 6.0  # "strong" evidence (Kass & Raftery): a 1-parameter effect needs chi^2 down by 6 + ln n
N_POLISH = 2  # least-squares runs per candidate, from its best starts
MU_SCAN = (0.02, 0.05, 0.08, 0.11, 0.14, 0.18, 0.24, 0.32, 0.45)  # nominal mu starts
MU_MAX = 1.5  # no dry friction coefficient is larger
PROFILE = (0.25, 0.4, 0.6, 0.8, 1.25, 1.6, 2.5, 4.0)  # multiples of a profiled coordinate's best value
PROFILE_CHI2 = 4.0  # a profile point this close to the best cost is within 2 sigma
PROFILE_NFEV = 10
MOUNT_RIGID = 50.0  # stator-mount stiffness bound, in contact stiffnesses
AMBIGUOUS = 2.0  # candidates within this BIC of the best explain the data equally
FLOOR = 2e-4  # model floor of each length feature, as a fraction of the clearance
PLATEAU_TOL = 0.003  # relative speed variation within a plateau
MIN_PLATEAU_S = 0.1
NOISE_SEED = 20250447  # the measuring noise of simulations: fixed, so a diagnosis is repeatable
FEATURES = ("fwd1_re", "fwd1_im", "bwd1_re", "bwd1_im", "fwd2_re", "fwd2_im", "bwd2_re", "bwd2_im",
            "dc_x", "dc_y", "r_mean", "r_max", "contact_fraction", "transient_r_std", "transient_r_max", "saturated",
            "whirl_frequency", "vrel_ratio")
J = {name: j for j, name in enumerate(FEATURES)}
SATURATION_TOL = 0.05  # probe noise sigmas: how near a signal's extreme a sample counts as saturated


@dataclass
class Plateau:
    i0: int  # the steady second half: i0 .. i1
    i1: int
    speed: float  # rad/s
    start: int = 0  # the plateau's first sample (its first half holds the transient after the ramp)


def plateaus(t: np.ndarray, speed: np.ndarray) -> list[Plateau]:
    """Constant-speed stretches of at least MIN_PLATEAU_S; their steady second halves."""
    out = []
    n = len(t)
    i = 0
    while i < n:
        j = i
        ref = speed[i]
        while j + 1 < n and abs(speed[j + 1] - ref) <= PLATEAU_TOL * max(abs(ref), 1e-9):
            j += 1
        if t[j] - t[i] >= MIN_PLATEAU_S and abs(ref) > 0:
            mid = i + (j - i) // 2
            out.append(Plateau(mid, j + 1, float(np.mean(speed[mid:j + 1])), i))
        i = j + 1
    return out


NOISE_WINDOW = 1024  # samples per window of the noise estimate


def noise_sigma(x: np.ndarray, y: np.ndarray) -> float:
    """Probe noise (m) from 4th differences, which take out motion that is smooth at the sampling
    rate. The median over windows of NOISE_WINDOW samples: stretches of fast whirl (dry whip), whose
    own 4th differences are not small, or of a saturated probe, whose are zero, do not bias it."""
    d = np.stack([np.diff(x, 4), np.diff(y, 4)])
    nw = d.shape[1] // NOISE_WINDOW
    if nw < 3:
        return float(np.std(d) / math.sqrt(70.0))
    w = d[:, :nw * NOISE_WINDOW].reshape(2, nw, NOISE_WINDOW)
    return float(np.median(np.sqrt(np.mean(w**2, axis=(0, 2)))) / math.sqrt(70.0))


SMOOTH = 15  # samples of the moving average under the radius maxima (noise would bias a raw maximum)


def _smooth(r: np.ndarray) -> np.ndarray:
    if len(r) < SMOOTH:
        return r
    return np.convolve(r, np.ones(SMOOTH) / SMOOTH, mode="valid")


class FeatureTable:
    """The features of every plateau of one recording, for the recording and for any simulation
    of it: (n_plateaus, len(FEATURES)). The shaft-locked phasors are computed once.

    The radius maxima, ripple and saturation carry the probe noise, so a simulation is compared
    with noise of the recording's level added (:meth:`Diagnosis.residual`). ``saturated`` is the
    share of a plateau's samples within SATURATION_TOL noise of the signal's own extreme |x| or
    |y|: a saturated DAQ repeats its full-scale value exactly, so it is near 0 for a signal that
    is not clipped and the clipped share for one that is. ``whirl_frequency`` is the strongest line
    of the full spectrum in multiples of the speed (+1 synchronous, negative for backward whirl);
    ``vrel_ratio`` the mean sliding speed in contact over the surface speed (Eq. 19: 0 when the
    rotor rolls on the stator, about 1 when it slides; 1 without contact).
    """

    def __init__(self, t: np.ndarray, theta: np.ndarray, r0: float, rd: float, pls: list[Plateau], noise: float):
        self.t, self.r0, self.rd, self.pls, self.tol = t, r0, rd, pls, SATURATION_TOL * noise
        self.e1 = [np.exp(-1j * theta[p.i0:p.i1]) for p in pls]

    def __call__(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        out = np.zeros((len(self.pls), len(FEATURES)))
        top = max(float(np.max(np.abs(x))), float(np.max(np.abs(y)))) - self.tol
        for k, (p, e1) in enumerate(zip(self.pls, self.e1)):
            z = x[p.i0:p.i1] + 1j * y[p.i0:p.i1]
            f1 = np.mean(z * e1)
            b1 = np.mean(z * e1.conj())
            f2 = np.mean(z * e1 * e1)
            b2 = np.mean(z * (e1 * e1).conj())
            dc = np.mean(z)
            r = np.abs(z)
            rt = np.hypot(x[p.start:p.i0], y[p.start:p.i0])  # the transient after the ramp into the plateau
            ripple = float(np.std(rt)) if len(rt) else 0.0
            sat = float(np.mean((np.abs(x[p.start:p.i1]) >= top) | (np.abs(y[p.start:p.i1]) >= top)))
            t = self.t[p.i0:p.i1]
            freq, amp = full_spectrum(t, z)
            whirl = float(freq[np.argmax(amp)] / p.speed) if len(amp) else 1.0
            touch = r > self.r0
            if touch.any():
                vx, vy = np.gradient(z.real, t), np.gradient(z.imag, t)
                vrel = relative_velocity(z.real[touch], z.imag[touch], vx[touch], vy[touch], p.speed, self.rd)
                vratio = float(np.mean(vrel)) / (p.speed * self.rd)
            else:
                vratio = 1.0
            out[k] = [f1.real, f1.imag, b1.real, b1.imag, f2.real, f2.imag, b2.real, b2.imag, dc.real, dc.imag,
                      r.mean(), _smooth(r).max(), float(np.mean(touch)), ripple,
                      _smooth(rt).max() if len(rt) else 0.0, sat, whirl, vratio]
        return out


QUASI_PERIODIC = 0.9  # forward-1X power share below which a plateau's orbit is not synchronous
QP_SIGMA = 0.03  # uncertainty of every length feature there, as a fraction of the mean radius
QP_CONTACT = 0.05  # and of the contact fraction
LENGTHS = [j for j, f in enumerate(FEATURES)
           if f not in ("contact_fraction", "saturated", "whirl_frequency", "vrel_ratio")]
SAT_SIGMA = 0.003  # uncertainty floor of the saturated share
VREL_SIGMA = 0.01  # of the sliding-speed ratio (its noise from differentiated displacements is far smaller)


def sigmas(pls: list[Plateau], noise: float, r0: float, ts: float, rec: np.ndarray) -> np.ndarray:
    """Uncertainty of each feature: the noise of two independent realisations (the recording's and
    the one the simulation is measured with) over the plateau's samples, plus the model floor.
    On a plateau whose recorded orbit is not synchronous (partial rub, backward whirl, dry whip),
    the averages over a finite window depend on where in its beat or whirl the window falls, which
    a tiny parameter change moves: every length feature there gets QP_SIGMA of the mean radius, and
    the plateau counts by its regime and rough size rather than sample by sample."""
    out = np.zeros((len(pls), len(FEATURES)))
    noise = math.sqrt(2.0) * noise
    for k, p in enumerate(pls):
        n = max(p.i1 - p.i0, 1)
        s = math.hypot(noise / math.sqrt(n), FLOOR * r0)
        out[k, :J["r_max"]] = s  # the phasors, orbit centre and mean radius
        out[k, J["r_max"]] = math.hypot(noise / math.sqrt(SMOOTH), FLOOR * r0)  # a maximum of the smoothed radius
        out[k, J["contact_fraction"]] = 0.02 + 1.0 / math.sqrt(n)
        out[k, J["transient_r_std"]] = math.hypot(noise / math.sqrt(max(p.i0 - p.start, 1) / 2.0), FLOOR * r0)
        out[k, J["transient_r_max"]] = out[k, J["r_max"]]
        n_all = max(p.i1 - p.start, 1)
        out[k, J["saturated"]] = SAT_SIGMA + 3.0 * math.sqrt(rec[k, J["saturated"]] / n_all)
        out[k, J["whirl_frequency"]] = 2 * math.pi / (ts * n * p.speed)  # one bin of the full spectrum, in multiples of the speed
        out[k, J["vrel_ratio"]] = VREL_SIGMA
        f1sq = rec[k, J["fwd1_re"]] ** 2 + rec[k, J["fwd1_im"]] ** 2
        if f1sq < QUASI_PERIODIC * rec[k, J["r_mean"]] ** 2:
            out[k, LENGTHS] = np.maximum(out[k, LENGTHS], QP_SIGMA * rec[k, J["r_mean"]])
            out[k, J["contact_fraction"]] = max(out[k, J["contact_fraction"]], QP_CONTACT)
    return out


class Simulator:
    """The model through a recording's speed history, at its sample times, measured like it."""

    def __init__(self, run, cfg: Config):
        from .identify import unbalance_angle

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

    def simulate(self, m: Model, meas: tuple[str | None, dict] = (None, {}), dphase: float = 0.0, noise=None):
        """x, y (m) of model ``m`` at the recording's samples, noise-free or with ``noise`` (x and y
        arrays, m) added before the measuring chain's own effect, as a DAQ adds it; ``dphase`` (rad)
        turns the unbalance."""
        from .io import run_columns, to_si
        from .speedrun import profile_run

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
        return E.apply_measurement(x, y, th, *meas)

    def _start(self, m: Model, theta0: float) -> np.ndarray:
        """The steady state at the first speed, at shaft angle theta0 (as the recording starts)."""
        from . import integrate as K
        from .initial import initial_state
        from .simulate import pack_params, plan_steps
        from .speedrun import profile_run

        om = float(self.prof_om[0])
        if om <= 0:
            return np.zeros(4)
        plan = plan_steps(m, om, self.cfg.solver)
        _, _, _, blocks = K.run_steady(pack_params(m, om), initial_state(m, om, 0), plan.settings(m, om))
        s = blocks[-1, K.B_PX:K.B_PVY + 1].copy()  # at shaft angle 0
        extra = (theta0 % (2 * math.pi)) / om
        if extra < 1e-9:
            return s
        r = profile_run(m, np.array([0.0, extra]), np.array([om, om]), self.cfg.solver, y0=s, settle=False)
        return r.y_end


@dataclass
class Fit:
    effect: str
    parameters: dict
    mu: float
    dphase: float
    chi2: float
    k: int  # fitted parameters
    z: np.ndarray = field(repr=False, default=None)
    sim: tuple = field(repr=False, default=None)
    sigma: dict = field(default_factory=dict)  # 1-sigma of each parameter (and mu), SI
    extra: dict = field(default_factory=dict)  # what the test determines where the parameters are not

    def bic(self, n: int) -> float:
        return self.chi2 + self.k * math.log(n)


class Diagnosis:
    """Fits the nominal model and every candidate effect to a recording."""

    def __init__(self, run, cfg: Config, *, max_nfev: int = 40):
        self.sim = Simulator(run, cfg)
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

    def residual(self, m: Model, meas=(None, {}), dphase: float = 0.0):
        x, y = self.sim.simulate(m, meas, dphase, self.noise_xy)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            return np.full(self.n, 1e6), (x, y)
        f = self.features(x, y)
        return ((f - self.rec) / self.sig).ravel(), (x, y)

    # -- fitting -----------------------------------------------------------------------

    def _fit(self, effect: str, x0s: list[np.ndarray], lo, hi, scale, max_nfev=None, profile: int | None = None) -> Fit:
        """Least squares over the effect's fit coordinates, mu and dphase (see :meth:`catalogue`):
        the cost at every start (a coarse global search: a regime change makes the cost jump, and
        least squares cannot cross a jump), then least squares from the N_POLISH best starts.

        ``profile``: a coordinate whose cost is not one quadratic valley (Stribeck's speed: curves
        that agree over the tested sliding speeds and part beyond them). It is held at PROFILE
        multiples of its best value while the others are refitted; every point within
        PROFILE_CHI2 of the best widens the parameters' sigmas to cover it.

        The optimiser works on v / scale (each parameter in its natural size: metres of a clearance,
        newtons, N/m of the shaft), so that its finite-difference steps mean the same everywhere.
        """
        from scipy.optimize import least_squares

        lo, hi, scale = (np.asarray(a, float) for a in (lo, hi, scale))

        def fun(u):
            v = u * scale
            return self.residual(*self.model(effect, v[:-1]), float(v[-1]))[0]

        tried = []
        for x0 in x0s:
            u0 = np.clip(x0, lo, hi) / scale
            tried.append((float(np.sum(fun(u0) ** 2)), u0))
        tried.sort(key=lambda cu: cu[0])
        best = None
        for _, u0 in tried[:N_POLISH]:
            fd = ForwardDifferences(fun, hi / scale)
            res = least_squares(fd.residual, u0, jac=fd.jacobian, bounds=(lo / scale, hi / scale),
                                max_nfev=max_nfev or self.max_nfev)
            if best is None or res.cost < best.cost:
                best = res
        v = best.x * scale
        z, sim = self.residual(*self.model(effect, v[:-1]), float(v[-1]))
        chi2 = float(np.sum(z**2))
        params, mu = self.catalogue(effect, v[:-1])
        # 1-sigma of the catalogue parameters and mu: the fit's covariance through the map's Jacobian
        cov = parameter_covariance(best.jac, chi2, len(z))[:-1, :-1] * np.outer(scale[:-1], scale[:-1])

        def flat(w):
            p_w, mu_w = self.catalogue(effect, w)
            return np.array([*p_w.values(), mu_w])

        T = _map_jacobian(flat, v[:-1], scale[:-1])
        sd = np.sqrt(np.maximum(np.diag(T @ cov @ T.T), 0.0))
        if profile is not None:
            ref = flat(v[:-1])
            free = [j for j in range(len(v)) if j != profile]
            for f in PROFILE:
                vi = float(np.clip(v[profile] * f, lo[profile], hi[profile]))

                def fun_i(w, vi=vi):
                    u = np.insert(w, profile, vi / scale[profile])
                    return fun(u)

                fd = ForwardDifferences(fun_i, hi[free] / scale[free])
                r = least_squares(fd.residual, best.x[free], jac=fd.jacobian,
                                  bounds=(lo[free] / scale[free], hi[free] / scale[free]), max_nfev=PROFILE_NFEV)
                if 2 * r.cost - chi2 <= PROFILE_CHI2:
                    w = np.insert(r.x, profile, vi / scale[profile]) * scale
                    sd = np.maximum(sd, np.abs(flat(w[:-1]) - ref) / 2.0)
        extra = {}
        if effect == "stribeck_friction":  # the friction the test slides at, whatever the law beyond it
            sc = np.sqrt(np.maximum(np.diag(cov), 0.0))
            extra["friction_at_tested_speeds"] = {"v_m_per_s": list(self.sliding_speeds), "mu": [float(v[0]), float(v[2])],
                                                  "mu_sigma": [float(sc[0]), float(sc[2])]}
        return Fit(effect, params, mu, float(v[-1]), chi2, len(v), z, sim,
                   dict(zip([*params, "mu"], map(float, sd))), extra)

    def catalogue(self, effect: str, v) -> tuple[dict, float]:
        """The catalogue's SI parameters and mu (kinetic) of fit coordinates ``v``: the effect's
        parameters in catalogue order, then mu; for Stribeck (mu at the test's lowest and highest
        sliding speed v_a, v_b, and v_stribeck), mu(v) = mu_k + (mu_s - mu_k) exp(-v / v_s) solved
        for mu_s and mu_k. Friction at the speeds the test slides at is what a recording fixes, so
        those coordinates are nearly independent where (mu_s, mu_k, v_s) are not."""
        v = [float(x) for x in v]
        if effect == "none":
            return {}, v[-1]
        if effect == "stribeck_friction":
            mua, vs, mub = v
            va, vb = self.sliding_speeds
            ea, eb = math.exp(-va / vs), math.exp(-vb / vs)
            drop = (mua - mub) / (ea - eb) if abs(ea - eb) > 1e-12 else 0.0
            mk = min(max(mub - drop * eb, 0.0), MU_MAX)
            return {"mu_static": min(max(mk + drop, 0.0), MU_MAX), "mu_kinetic": mk, "v_stribeck_m_per_s": vs}, mk
        return dict(zip(E.CATALOGUE[effect].params, v[:-1])), v[-1]

    def model(self, effect: str, v) -> tuple[Model, tuple]:
        """The model and measuring chain of ``effect`` at fit coordinates ``v`` (without dphase)."""
        params, mu = self.catalogue(effect, v)
        m0 = replace(self.base_model, mu=mu)
        if effect == "none":
            return m0, (None, {})
        if E.CATALOGUE[effect].kind == "measurement":
            return m0, (effect, params)
        return E.apply_dynamic(m0, self.rig, effect, params), (None, {})

    def nominal(self) -> Fit:
        """Eq. (1) with only mu and the unbalance phase refitted; mu from a scan of MU_SCAN (the
        recording may be in another regime than the rig's mu gives, e.g. backward whirl) and the
        friction identified from the recording's contact forces."""
        mus = sorted({self.base_model.mu, *MU_SCAN} | ({self.friction.mu} if self.friction else set()))
        return self._fit("none", [np.array([mu, 0.0]) for mu in mus], [0.0, -0.3], [1.0, 0.3], [0.1, 0.01])

    def candidate(self, effect: str, start: Fit) -> Fit:
        """One effect fitted with mu and the phase. The starts: a grid over the effect's physical
        range (or an estimate read off the recording), each with the nominal fit's mu and the
        rig's, so that a broken nominal fit cannot drag every candidate with it."""
        rig, m0 = self.rig, self.base_model
        ph0 = start.dphase
        mus = sorted({start.mu, m0.mu})
        ks, kb, r0 = rig.ks_N_per_m, rig.kb_N_per_m, rig.clearance_m
        ccrit = 2.0 * math.sqrt(kb * rig.mass_kg)
        vsurf = self.vsurf
        nfev = None
        if effect == "side_load":
            dc = complex(np.mean(self.rec[:, J["dc_x"]]), np.mean(self.rec[:, J["dc_y"]]))
            f0, ang = abs(dc) * ks, math.degrees(math.atan2(dc.imag, dc.real))
            grid = [(max(f0, 0.05), ang)] + list(product((max(f0, 0.05), 1.0, 3.0), range(-180, 180, 45)))
            lo, hi, size = [0.0, -360.0], [100.0, 360.0], [1.0, 10.0]
        elif effect == "stator_offset":
            grid = [(0.0, 0.0)] + [(f * r0 * math.cos(a), f * r0 * math.sin(a))
                                   for f, a in product((0.1, 0.2, 0.35), np.linspace(0, 2 * math.pi, 8, endpoint=False))]
            lo, hi, size = [-r0, -r0], [r0, r0], [0.1 * r0, 0.1 * r0]
        elif effect == "anisotropic_support":
            grid = [(ks * m * (1 + a), ks * m * (1 - a)) for m, a in product((0.97, 1.0, 1.03), np.linspace(-0.2, 0.2, 9))]
            lo, hi, size = [0.3 * ks, 0.3 * ks], [3 * ks, 3 * ks], [0.05 * ks, 0.05 * ks]
        elif effect == "stribeck_friction":
            # fit coordinates (mu at v_a, v_stribeck, mu at v_b: see catalogue). Starts: the
            # friction curve measured from the recording's contact forces, and a grid
            lo, hi, size = [0.0, 0.01 * vsurf], [MU_MAX, 20 * vsurf], [0.1, vsurf]
            starts = stribeck_starts(self.friction, vsurf) + [
                (r * m0.mu, v * vsurf, k * mu) for r, v, k, mu in product((1.2, 1.6, 2.2), (0.3, 1.0, 3.0), (0.8, 1.0), mus)]
            va, vb = self.sliding_speeds
            x0s = [np.array([E.stribeck_mu(va, ms, mk, vs), vs, E.stribeck_mu(vb, ms, mk, vs), ph0])
                   for ms, vs, mk in starts]
        elif effect == "contact_damping":
            grid = [(f * ccrit,) for f in (0.0, 0.03, 0.1, 0.3, 0.8)]
            lo, hi, size = [0.0], [ccrit], [50.0]
        elif effect == "stator_mount":
            grid = list(product((0.005, 0.02), (0.3 * kb, kb, 3 * kb), (0.005 * ccrit, 0.03 * ccrit)))
            # a mount over MOUNT_RIGID x kb is the rigid stator for every purpose (and costs steps)
            lo, hi, size = [0.005, 0.05 * kb, 0.0], [0.5, MOUNT_RIGID * kb, ccrit], [0.01, kb, 10.0]
            nfev = 15  # the mounted stator's mode needs a small step: fewer evaluations for it
        elif effect == "probe_runout":
            # the recorded minus the simulated forward 1X at the slowest plateau is the runout
            f0 = self.features(*start.sim)
            d = complex(*(self.rec[0, [J["fwd1_re"], J["fwd1_im"]]] - f0[0, [J["fwd1_re"], J["fwd1_im"]]]))
            grid = [(abs(d), math.degrees(math.atan2(d.imag, d.real)))]
            lo, hi, size = [0.0, -720.0], [r0, 720.0], [0.05 * r0, 10.0]
        elif effect == "probe_clipping":
            grid = [(clip_level(self.sim.run.x, self.sim.run.y),)]
            lo, hi, size = [0.2 * grid[0][0]], [10 * grid[0][0]], [0.1 * r0]
        else:
            raise InputError(f"no fit for effect {effect}")
        if effect != "stribeck_friction":
            x0s = [np.array([*g, mu, ph0]) for g in grid for mu in mus]
        return self._fit(effect, x0s, lo + [0.0, -0.3], hi + [1.0, 0.3], size + [0.1, 0.01], nfev,
                         profile=1 if effect == "stribeck_friction" else None)


FD_STEP = 1e-3  # finite-difference step of the fits, in each coordinate's natural size


class ForwardDifferences:
    """Residuals and their Jacobian for least squares: forward differences of FD_STEP in the
    scaled coordinates (backward at an upper bound). scipy's own ``diff_step`` is relative to the
    value, so a parameter that starts at 0 (no offset, no damping) would never move. The residual
    at the point itself is kept from the call least squares has just made."""

    def __init__(self, fun, hi: np.ndarray, h: float = FD_STEP):
        self.fun, self.hi, self.h = fun, hi, h
        self._last = (None, None)

    def residual(self, u: np.ndarray) -> np.ndarray:
        if self._last[0] != u.tobytes():
            self._last = (u.tobytes(), self.fun(u))
        return self._last[1]

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        f0 = self.residual(u)
        cols = []
        for i in range(len(u)):
            step = self.h if u[i] + self.h <= self.hi[i] else -self.h
            w = u.copy()
            w[i] += step
            cols.append((self.fun(w) - f0) / step)
        return np.column_stack(cols)


def _map_jacobian(f, v: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """d f / d v by central differences of 1e-6 of each coordinate's scale."""
    cols = []
    for i in range(len(v)):
        h = 1e-6 * scale[i]
        up, dn = v.copy(), v.copy()
        up[i] += h
        dn[i] -= h
        cols.append((f(up) - f(dn)) / (2 * h))
    return np.column_stack(cols)


def parameter_covariance(jac: np.ndarray, chi2: float, n: int) -> np.ndarray:
    """Covariance of the fitted values from the Jacobian of the normalised residuals at the
    optimum, (J^T J)^-1, inflated by the reduced chi^2 where the model does not reach the noise.
    A value the test cannot determine (a flat direction) gets a sigma as large as the value or larger."""
    k = jac.shape[1]
    w, V = np.linalg.eigh(jac.T @ jac)
    w = np.maximum(w, 1e-12 * max(float(w.max()), 1e-300))  # a flat direction: a huge, not a zero, variance
    return (V / w) @ V.T * max(1.0, chi2 / max(n - k, 1))


def measured_friction(run, cfg):
    """The friction identified from the recording's contact forces (``identify friction``), or
    None where it has too little sliding contact: a start for mu, and the curve against sliding
    speed for a Stribeck law."""
    from .identify import identify_friction

    try:
        return identify_friction(run, cfg, bootstrap=0)
    except InputError:
        return None


def stribeck_starts(friction, vsurf: float) -> list[tuple[float, float, float]]:
    """(mu_static, v_stribeck, mu_kinetic) that follow a measured friction curve: for each
    v_stribeck of a grid around the test's sliding speeds, mu(v) = mu_k + (mu_s - mu_k) exp(-v/v_s)
    is linear in mu_k and mu_s, solved by least squares over the curve's bins."""
    if friction is None or len(friction.curve) < 2:
        return []
    v = np.array([b["v_mid"] for b in friction.curve])
    mu = np.array([b["mu"] for b in friction.curve])
    out = []
    for vs in (0.3, 0.6, 1.0, 1.6, 3.0):
        e = np.exp(-v / (vs * vsurf))
        (mk, ms), *_ = np.linalg.lstsq(np.column_stack([1 - e, e]), mu, rcond=None)
        out.append((float(np.clip(ms, 0.0, MU_MAX)), vs * vsurf, float(np.clip(mk, 0.0, 1.0))))
    return out


def clip_level(x: np.ndarray, y: np.ndarray) -> float:
    """Where a probe channel saturates (m): the largest |x| or |y|. A saturated DAQ repeats its
    full-scale value exactly, so that is the limit itself; without clipping it is a start."""
    return float(max(np.max(np.abs(x)), np.max(np.abs(y))))


CANDIDATES = ("side_load", "stator_offset", "anisotropic_support", "stator_mount", "stribeck_friction",
              "contact_damping", "probe_runout", "probe_clipping")


def _mismatch(d: Diagnosis, fit: Fit, top: int = 10) -> list[dict]:
    z = fit.z.reshape(d.rec.shape)
    sim = d.rec + z * d.sig
    out = []
    for k, j in sorted(np.ndindex(z.shape), key=lambda kj: -abs(z[kj])):
        if len(out) >= top or abs(z[k, j]) < 3:
            break
        p = d.sim.pls[k]
        lo_hi = [float(np.min(d.sim.run.speed[p.i0:p.i1])), float(np.max(d.sim.run.speed[p.i0:p.i1]))]
        out.append({"speed_rad_s": lo_hi, "feature": FEATURES[j], "recorded": float(d.rec[k, j]),
                    "simulated": float(sim[k, j]), "z": float(z[k, j])})
    return out


def _fit_candidate(d: Diagnosis, effect: str, nominal: Fit) -> tuple[Fit, str | None, float]:
    """One candidate's fit, its error (a candidate that cannot be fitted is reported, not fatal)
    and its seconds."""
    t0 = time.perf_counter()
    try:
        fit, err = d.candidate(effect, nominal), None
    except InputError:
        raise
    except Exception as exc:
        fit, err = Fit(effect, {}, nominal.mu, nominal.dphase, math.inf, 0), f"{type(exc).__name__}: {exc}"
    return fit, err, time.perf_counter() - t0


def diagnose(run, cfg: Config, *, candidates=CANDIDATES, progress=None, jobs: int = 1) -> dict:
    """The diagnosis report of shared/spec/interfaces.md (plus timings, the noise and ambiguities).
    ``jobs`` processes fit the candidates side by side (joblib)."""
    from joblib import Parallel, delayed

    t0 = time.perf_counter()
    d = Diagnosis(run, cfg)
    nominal = d.nominal()
    fits, errors, seconds = [], {}, {"nominal": time.perf_counter() - t0}
    # the slowest candidate (the mounted stator's small step) first, so that it does not finish last alone
    order = sorted(candidates, key=lambda e: e != "stator_mount")
    done = Parallel(n_jobs=jobs, return_as="generator_unordered")(delayed(_fit_candidate)(d, e, nominal) for e in order)
    for fit, err, sec in done:
        if progress:
            progress(fit.effect)
        fits.append(fit)
        seconds[fit.effect] = sec
        if err:
            errors[fit.effect] = err
    fits.sort(key=lambda f: order.index(f.effect))  # the finishing order is not repeatable
    n = d.n
    base_bic = nominal.bic(n)
    cands = []
    for fit in fits:
        gain = base_bic - fit.bic(n) if math.isfinite(fit.chi2) else -math.inf
        cands.append({"effect": fit.effect, "parameters": fit.parameters, "parameter_sigma": fit.sigma, "mu": fit.mu,
                      "cost_before": nominal.chi2, "cost_after": fit.chi2, "bic_gain": gain, **fit.extra})
        if fit.effect in errors:
            cands[-1]["error"] = errors[fit.effect]
    cands.sort(key=lambda c: -c["bic_gain"])
    best = cands[0] if cands else None
    if best is not None and best["bic_gain"] > BIC_SIGNIFICANT:
        verdict = {"effect": best["effect"], "parameters": best["parameters"], "parameter_sigma": best["parameter_sigma"],
                   "cost_before": nominal.chi2,
                   "cost_after": best["cost_after"]}
        close = [c["effect"] for c in cands[1:] if best["bic_gain"] - c["bic_gain"] < AMBIGUOUS]
        if close:
            verdict["equally_good"] = close
    else:
        verdict = {"effect": "none", "parameters": {}, "cost_before": nominal.chi2, "cost_after": nominal.chi2}
    chosen = next((f for f in fits if f.effect == verdict["effect"]), nominal)
    zb = nominal.z.reshape(d.rec.shape) ** 2
    za = chosen.z.reshape(d.rec.shape) ** 2 if chosen.z is not None else zb
    verdict["cost_by_feature"] = {name: {"before": float(zb[:, j].sum()), "after": float(za[:, j].sum())}
                                  for j, name in enumerate(FEATURES)}
    report = {
        "mismatch": _mismatch(d, nominal),
        "candidates": cands,
        "verdict": verdict,
        "nominal": {"mu": nominal.mu, "unbalance_phase_correction_deg": math.degrees(nominal.dphase), "chi2": nominal.chi2},
        "features": len(FEATURES),
        "plateaus": [{"speed_rad_s": p.speed, "samples": p.i1 - p.i0} for p in d.sim.pls],
        "residuals": n,
        "noise_m": d.noise,
        "seconds": time.perf_counter() - t0,
        "seconds_by_fit": seconds,
    }
    report["_fits"] = {"nominal": nominal, **{f.effect: f for f in fits}}
    report["_diagnosis"] = d
    return report


def public(report: dict) -> dict:
    """The report without the in-memory objects; infinities (a candidate that could not be
    fitted) become null, so the JSON is strict."""
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list):
            return [clean(x) for x in v]
        return v

    return {k: clean(v) for k, v in report.items() if not k.startswith("_")}

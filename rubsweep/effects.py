"""The effect catalogue (``docs/interfaces.md``): physics the nominal Eq. (1) leaves out.

Each effect is one object (as a pysindy feature library is one class) that owns everything the
rest of rubsweep needs to know about it:

* its SI parameters, with units and the constraints a config or ``--param`` is checked against;
* what it does: a *dynamic* effect switches on terms of the one kernel (:meth:`Effect.apply`,
  the term names of :data:`rubsweep.layout.TERMS`); a *measurement* effect changes what the
  probes report (:meth:`Effect.measure`);
* how the diagnosis fits it: its fit coordinates with bounds and natural sizes
  (:meth:`Effect.coordinates`), how they map to the reported parameters
  (:meth:`Effect.parameters`), and the starts of its coarse global search (:meth:`Effect.starts`);
* how the blind study draws a random truth (:meth:`Effect.draw`), the parameters at which it
  vanishes (:meth:`Effect.null`) and an example.

Adding an effect: one class here (registered with ``@register``), its kernel term in
``layout.TERMS`` / ``integrate.py`` if it is dynamic and needs a new one, and its row in the
guide's table (docs/diagnosis.md). The config reader, ``synth-recording``, the diagnosis, the blind study and the
tests loop over :data:`CATALOGUE`.

The diagnosis hands the fitting methods a context ``ctx`` with named attributes (``rig``, ``mu0``,
``vsurf``, ``sliding_speeds``, ``friction``, ``orbit_centre``, ``fwd1x_excess``, ``peak``): see
:class:`rubsweep.diagnose.candidates.FitContext`. This module imports nothing of the package but
the kernel layout and the error type.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from itertools import product
from typing import ClassVar

import numpy as np

from .errors import InputError

MU_MAX = 1.5  # no dry friction coefficient is larger
MOUNT_RIGID = 50.0  # stator-mount stiffness bound of a fit, in contact stiffnesses (stiffer is rigid)



def free_receptance(rig, w, ks: float | None = None, zeta: float | None = None):
    """The free rotor's forward 1X per unit of eccentricity at the speeds ``w`` (rad/s), off
    contact: w^2 / (ks/m - w^2 + 2i zeta w0 w), with the rig's ks (N/m) and zeta unless given (w0
    the rig's own). Dimensionless: times e e^(i phase) it is the orbit's forward 1X phasor (m)."""
    ks = rig.ks_N_per_m if ks is None else ks
    zeta = rig.zeta if zeta is None else zeta
    w = np.asarray(w, float)
    return w**2 / (ks / rig.mass_kg - w**2 + 2j * zeta * rig.omega0 * w)

@dataclass(frozen=True)
class Param:
    """An SI parameter of an effect: its name (with the unit in it), unit, and its constraint:
    ``minimum`` (None: any sign) and whether it must be strictly positive."""

    name: str
    unit: str
    minimum: float | None = None
    positive: bool = False


@dataclass(frozen=True)
class Coord:
    """A fit coordinate: its name, bounds and natural size (the scale of the optimiser's
    finite-difference steps). ``nuisance`` coordinates are fitted but not reported. ``prior``:
    the 1-sigma of a Gaussian prior centred on ``centre`` (None: a free parameter, which counts
    in the BIC)."""

    name: str
    lo: float
    hi: float
    scale: float
    nuisance: bool = False
    prior: float | None = None
    centre: float = 0.0

    def named(self, prefix: str) -> "Coord":
        return replace(self, name=f"{prefix}.{self.name}")


class Effect:
    """One effect of the catalogue; subclasses set the class attributes and override what differs."""

    name: ClassVar[str]
    kind: ClassVar[str]  # "dynamic" or "measurement"
    doc: ClassVar[str]
    params: ClassVar[tuple[Param, ...]]
    example: ClassVar[dict[str, float]]  # a clear case on the paper's rig
    # how closely the default stepped test plan determines the example (relative); None: the plan
    # sees it only weakly, and the fit's own sigma has to own up to it
    example_rtol: ClassVar[float | None] = 0.15
    owns_mu: ClassVar[bool] = False  # its coordinates replace mu (a friction law)
    max_nfev: ClassVar[int | None] = None  # a cap on the least-squares evaluations (a slow model)
    n_polish: ClassVar[int | None] = None  # least-squares runs from the best starts (default: the fitter's)
    profile: ClassVar[str | None] = None  # a coordinate profiled for its sigma (not one quadratic valley)
    needs_clean_recording: ClassVar[bool] = False  # draw() is finished from an effect-free recording
    acts_free: ClassVar[bool] = True  # it shows where the rotor runs free, out of contact (else only in contact)
    clips: ClassVar[bool] = False  # it shows only where the recording saturates
    imitated: ClassVar[tuple[str, ...]] = ()  # [rig] keys a model without the effect bends to imitate it
    offsets_1x: ClassVar[bool] = False  # it adds a constant to the free rotor's forward 1X (FitContext.linear_offset)

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    # -- what it is ---------------------------------------------------------------------

    def check(self, p: dict[str, float]) -> None:
        """Constraints among the parameters beyond each one's own (raise InputError)."""

    def apply(self, m, rig, p: dict[str, float]):
        """The model with this effect's kernel terms switched on (SI parameters made dimensionless)."""
        return m

    def measure(self, x: np.ndarray, y: np.ndarray, theta: np.ndarray, p: dict[str, float]):
        """What the probes report (SI displacements; theta the shaft angle)."""
        return x, y

    def null(self, rig, mu: float) -> dict[str, float] | None:
        """Parameters at which the effect vanishes exactly (None: only as a limit)."""
        return None

    # -- how the diagnosis fits it ------------------------------------------------------

    def coordinates(self, ctx) -> list[Coord]:
        """Fit coordinates: by default the parameters themselves."""
        raise NotImplementedError

    def parameters(self, v: dict[str, float], ctx, rig) -> dict[str, float]:
        """The catalogue parameters of fit coordinates ``v`` on the (calibrated) ``rig`` (with
        ``mu`` if the effect owns it)."""
        return {p: v[p] for p in self.param_names}

    def starts(self, ctx) -> list[tuple[float, ...]]:
        """Starts of the coarse global search, in the order of :meth:`coordinates`."""
        raise NotImplementedError

    def estimate(self, ctx) -> tuple[float, ...] | None:
        """The coordinates read off the recording (or the nominal fit's calibration) directly
        (None: no such estimate): a start the fit always polishes, at the config's calibration."""
        return None

    def imitates(self, key: str, log_change: float) -> bool:
        """Whether a model without the effect could have bent the calibrated quantity ``key`` to
        ln(fitted / config) = ``log_change`` to imitate it (of ``imitated``, and in that direction)."""
        return key in self.imitated

    def unimitated(self, own: dict[str, float], rig, key: str, log_change: float) -> dict[str, float] | None:
        """The effect's own coordinates that keep what it shows where the calibrated quantity ``key``
        (of ``imitated``), fitted at ln(fitted / config) = ``log_change``, goes back to the config's
        (None: they need not move). The start of the check of a calibration claim."""
        return None

    def nested(self, ctx) -> tuple[float, ...] | None:
        """Coordinates at which the effect vanishes (the model is then the nominal one it contains),
        in the order of :meth:`coordinates`; None where it vanishes only as a limit."""
        return None

    def extra(self, v: dict[str, float], sd: dict[str, float], ctx) -> dict:
        """Further report entries of a fit (what the test determines where the parameters are not)."""
        return {}

    def indistinct(self, extra: dict, sigmas: float) -> str | None:
        """Why a fit of this effect is its null within ``sigmas`` of its own uncertainty, so that its
        gain is not the effect's (None: it is not, or the effect has no such test); ``extra`` the
        fit's report entries."""
        return None

    # -- blind study --------------------------------------------------------------------

    def draw(self, rng: np.random.Generator, rig) -> dict[str, float]:
        """A random truth of a severity the default plan should see."""
        raise NotImplementedError

    def finish(self, p: dict[str, float], clean: dict[str, np.ndarray], u: float) -> dict[str, float]:
        """Complete a draw from an effect-free recording ``clean`` and a uniform number ``u``."""
        return p


CATALOGUE: dict[str, Effect] = {}


def measuring_order(chain):
    """(effect, parameters) pairs of the measuring chain in the order a probe and its DAQ apply them:
    the probe's own signals (a runout) first, the DAQ's saturation last, so that the recorded sample
    is clip(x + runout), never clip(x) + runout."""
    return tuple(sorted(chain, key=lambda ep: ep[0].clips))


def register(cls):
    CATALOGUE[cls.name] = cls()
    return cls


def _critical_damping(rig) -> float:
    return 2.0 * math.sqrt(rig.kb_N_per_m * rig.mass_kg)


# the least contact damping, as a share of critical (2 sqrt(kb m)), that is a rub's: a restitution
# of 0.97. Metal rub contacts lose far more at impact (restitution 0.3-0.9: 3-36% of critical);
# the catalogue's draws are 5-39%
CONTACT_DAMPING_MIN = 0.01
RUNOUT_FLOORS = 3.0  # a runout is named only over this many model floors of a length feature (ProbeRunout.indistinct)


def _restitution(ratio: float) -> float:
    """The coefficient of restitution of a contact whose damping is ``ratio`` of critical:
    exp(-pi z / sqrt(1 - z^2)) (0 at critical and over)."""
    return math.exp(-math.pi * ratio / math.sqrt(1.0 - ratio * ratio)) if 0.0 <= ratio < 1.0 else 0.0


# The paper's rig (configs/paper_rig.toml), the unit in which the stator mount's masses and the
# dampings' natural sizes were first written: on another rig they scale with it (a 5 g stator
# on a 32 kg rotor, against a 4.9e7 N/m contact, has a mode at 170,000 rad/s that the kernel's
# step must resolve, and a mount's fit there could not reach a 1 kg stator; held-out wide seed
# 110 case 7). On the paper rig itself every number is as it was, to the last bit.
PAPER_MASS_KG = 0.898
PAPER_KB_N_PER_M = 292978.0


def _in_paper_masses(rig) -> float:
    """The rig's rotor mass in units of the paper rig's."""
    return rig.mass_kg / PAPER_MASS_KG


def _in_paper_dampings(rig) -> float:
    """The rig's critical contact damping in units of the paper rig's."""
    return _critical_damping(rig) / (2.0 * math.sqrt(PAPER_KB_N_PER_M * PAPER_MASS_KG))


@register
class SideLoad(Effect):
    name, kind = "side_load", "dynamic"
    doc = "a constant radial force on the rotor, e.g. gravity on a horizontal rig"
    params = (Param("force_N", "N", minimum=0.0), Param("angle_deg", "deg"))
    example = {"force_N": 3.0, "angle_deg": -90.0}

    def apply(self, m, rig, p):
        a = math.radians(p["angle_deg"])
        f = p["force_N"] / (rig.kb_N_per_m * rig.eccentricity_m)
        return m.with_terms(force_x=f * math.cos(a), force_y=f * math.sin(a))

    def null(self, rig, mu):
        return {"force_N": 0.0, "angle_deg": 0.0}

    def coordinates(self, ctx):
        f = ctx.force_scale  # bounds and step in the rig's own force scale (0-103 N on the paper's rig)
        return [Coord("force_N", 0.0, 12.0 * f, 0.12 * f), Coord("angle_deg", -360.0, 360.0, 10.0)]

    def estimate(self, ctx):
        # the orbit centre as the static deflection F / ks: on the free plateaus (no contact, the
        # rotor alone) where there are any, else over all plateaus (the stator confines it there)
        free = ctx.free_plateaus
        dc = complex(np.mean([p["dc"] for p in free])) if free else ctx.orbit_centre
        return max(abs(dc) * ctx.rig.ks_N_per_m, 0.006 * ctx.force_scale), math.degrees(math.atan2(dc.imag, dc.real))

    def starts(self, ctx):
        f0, ang = self.estimate(ctx)
        f = ctx.force_scale
        return [(f0, ang)] + list(product((f0, 0.12 * f, 0.35 * f), range(-180, 180, 45)))

    def nested(self, ctx):
        return (0.0, 0.0)

    def draw(self, rng, rig):
        return {"force_N": rng.uniform(0.5, 5.0), "angle_deg": rng.uniform(-180, 180)}


@register
class StatorOffset(Effect):
    name, kind = "stator_offset", "dynamic"
    acts_free = False
    doc = "the stator's centre is not on the bearing line"
    params = (Param("dx_m", "m"), Param("dy_m", "m"))
    example = {"dx_m": 2e-5, "dy_m": -1e-5}

    def apply(self, m, rig, p):
        e = rig.eccentricity_m
        return m.with_terms(stator_x=p["dx_m"] / e, stator_y=p["dy_m"] / e)

    def null(self, rig, mu):
        return {"dx_m": 0.0, "dy_m": 0.0}

    def coordinates(self, ctx):
        r0 = ctx.rig.clearance_m
        return [Coord("dx_m", -r0, r0, 0.1 * r0), Coord("dy_m", -r0, r0, 0.1 * r0)]

    def starts(self, ctx):
        r0 = ctx.rig.clearance_m
        return [(0.0, 0.0)] + [(f * r0 * math.cos(a), f * r0 * math.sin(a))
                               for f, a in product((0.1, 0.2, 0.35), np.linspace(0, 2 * math.pi, 8, endpoint=False))]

    def nested(self, ctx):
        return (0.0, 0.0)

    def draw(self, rng, rig):
        a, d = rng.uniform(0, 2 * math.pi), rng.uniform(5e-6, 3e-5)
        return {"dx_m": d * math.cos(a), "dy_m": d * math.sin(a)}


@register
class AnisotropicSupport(Effect):
    """Fitted as the split a of the support stiffness around the rig's (calibrated) ks:
    ks_x = ks (1 + a), ks_y = ks (1 - a). An isotropic change of ks is calibration, not this."""

    name, kind = "anisotropic_support", "dynamic"
    doc = "different support stiffness in x and y"
    params = (Param("ks_x_N_per_m", "N/m", positive=True), Param("ks_y_N_per_m", "N/m", positive=True))
    example = {"ks_x_N_per_m": 94316.0, "ks_y_N_per_m": 77168.0}

    def apply(self, m, rig, p):
        kb = rig.kb_N_per_m
        return replace(m, beta=p["ks_x_N_per_m"] / kb).with_terms(beta_y=p["ks_y_N_per_m"] / kb)

    def null(self, rig, mu):
        return {"ks_x_N_per_m": rig.ks_N_per_m, "ks_y_N_per_m": rig.ks_N_per_m}

    def coordinates(self, ctx):
        return [Coord("anisotropy", -0.6, 0.6, 0.02)]

    def parameters(self, v, ctx, rig):
        ks, a = rig.ks_N_per_m, v["anisotropy"]
        return {"ks_x_N_per_m": ks * (1 + a), "ks_y_N_per_m": ks * (1 - a)}

    def starts(self, ctx):
        grid = [(a,) for a in np.linspace(-0.2, 0.2, 9)]
        a = self.estimate(ctx)
        return ([a] if a is not None else []) + grid

    def estimate(self, ctx) -> tuple[float] | None:
        a = self.linear_estimate(ctx)
        return None if a is None else (a,)

    @staticmethod
    def linear_estimate(ctx) -> float | None:
        """The split from the free plateaus: there z = e w^2/2 [(Hx + Hy) e^(i theta) + conj(Hx - Hy)
        e^(-i theta)] with H the axis' receptance, so f1 + conj(b1) ~ Hx and f1 - conj(b1) ~ Hy, and
        (ks_x - m w^2) / (ks_y - m w^2) = |Hy| / |Hx| (damping neglected, below resonance)."""
        rig, est, wts = ctx.rig, [], []
        for p in ctx.free_plateaus:
            rx, ry = abs(p["f1"] + np.conj(p["b1"])), abs(p["f1"] - np.conj(p["b1"]))
            if rx + ry <= 0:
                continue
            est.append((1 - rig.mass_kg * p["w"] ** 2 / rig.ks_N_per_m) * (ry - rx) / (rx + ry))
            wts.append(rx + ry)
        return float(np.clip(np.average(est, weights=wts), -0.5, 0.5)) if est else None

    def nested(self, ctx):
        return (0.0,)

    def draw(self, rng, rig):
        s = rng.uniform(0.03, 0.15)
        return {"ks_x_N_per_m": rig.ks_N_per_m * (1 + s), "ks_y_N_per_m": rig.ks_N_per_m * (1 - s)}


@register
class StatorMount(Effect):
    name, kind = "stator_mount", "dynamic"
    acts_free = False
    doc = "the stator is a mass on its own spring and damper, not rigid"
    params = (Param("mass_kg", "kg", positive=True), Param("stiffness_N_per_m", "N/m", positive=True),
              Param("damping_Ns_per_m", "N s/m", minimum=0.0))
    example = {"mass_kg": 0.01, "stiffness_N_per_m": 3e5, "damping_Ns_per_m": 20.0}
    max_nfev = 15  # the mounted stator's mode needs a small step: fewer evaluations for it
    imitated = ("kb_N_per_m",)  # below its mode, a mount is a spring in series with the contact

    def imitates(self, key, log_change):
        # a spring in series only softens the contact: a stator stiffer than the config's is no
        # mount's doing (held-out blind seed 60 case 10, kb 17% high and right, spent 84 s
        # refitting a clipping with a mount, kb held, as the claim's rival)
        return key == "kb_N_per_m" and log_change < 0.0

    def apply(self, m, rig, p):
        return m.with_terms(stator_inv_mass=rig.mass_kg / p["mass_kg"], mount_stiffness=p["stiffness_N_per_m"] / rig.kb_N_per_m,
                            mount_damping=p["damping_Ns_per_m"] / math.sqrt(rig.kb_N_per_m * rig.mass_kg))

    def coordinates(self, ctx):
        kb, cc, u = ctx.rig.kb_N_per_m, _critical_damping(ctx.rig), _in_paper_masses(ctx.rig)
        # a mount over MOUNT_RIGID x kb is the rigid stator for every purpose (and costs steps)
        return [Coord("mass_kg", 0.005 * u, 0.5 * u, 0.01 * u), Coord("stiffness_N_per_m", 0.05 * kb, MOUNT_RIGID * kb, kb),
                Coord("damping_Ns_per_m", 0.0, cc, 10.0 * _in_paper_dampings(ctx.rig))]

    def starts(self, ctx):
        kb, cc, u = ctx.rig.kb_N_per_m, _critical_damping(ctx.rig), _in_paper_masses(ctx.rig)
        grid = list(product((0.005 * u, 0.02 * u), (0.3 * kb, kb, 3 * kb), (0.005 * cc, 0.03 * cc)))
        k = self._series_stiffness(ctx)
        if k is not None:
            grid = list(product((0.005 * u, 0.015 * u, 0.04 * u), (k,), (0.005 * cc, 0.03 * cc))) + grid
        return grid

    def estimate(self, ctx):
        # the series stiffness at a middle mass and damping: from the config's calibration every
        # such start reached the noise (blind seed 7 case 5), at start costs of 1e8 that the
        # nominal fit's bent calibration beats by far
        k = self._series_stiffness(ctx)
        return None if k is None else (0.015 * _in_paper_masses(ctx.rig), k, 0.03 * _critical_damping(ctx.rig))

    def unimitated(self, own, rig, key, log_change):
        # kb back at the config's, the mount as stiff as keeps the series stiffness of the two
        # springs (1/k_series = 1/kb + 1/k_mount): below its mode that is all the contact feels
        if key != "kb_N_per_m":
            return None
        kb = rig.kb_N_per_m * math.exp(log_change)
        k = self._mount_for(1.0 / (1.0 / kb + 1.0 / own["stiffness_N_per_m"]), rig.kb_N_per_m)
        return None if k is None else {"stiffness_N_per_m": k}

    @staticmethod
    def _mount_for(series: float, kb: float) -> float | None:
        """The mount's stiffness (N/m) that, in series with a stator of stiffness ``kb``, gives
        ``series``: 1/series = 1/kb + 1/k (below its mode a mount is that spring). None where
        ``series`` is not softer than ``kb``."""
        inv = 1.0 / series - 1.0 / kb
        return 1.0 / inv if inv > 0 else None

    @classmethod
    def _series_stiffness(cls, ctx) -> float | None:
        """The mount's stiffness (N/m) that the nominal fit's softer stator gives as the contact in
        series with it; None where the nominal fit did not soften the stator (by 2% at least)."""
        soft = math.exp(ctx.nominal_calibration.get("kb_N_per_m", 0.0))
        return cls._mount_for(soft * ctx.rig.kb_N_per_m, ctx.rig.kb_N_per_m) if soft < 0.98 else None

    def draw(self, rng, rig):
        return {"mass_kg": rng.uniform(0.005, 0.05), "stiffness_N_per_m": rig.kb_N_per_m * rng.uniform(0.3, 3.0),
                "damping_Ns_per_m": rng.uniform(5.0, 50.0)}


def stribeck_mu(v, mu_static: float, mu_kinetic: float, v_stribeck: float):
    """The Stribeck law of the kernel: mu(v) = mu_k + (mu_s - mu_k) exp(-|v| / v_s) (v, v_s in the
    same units)."""
    return mu_kinetic + (mu_static - mu_kinetic) * np.exp(-np.abs(v) / v_stribeck)


@register
class StribeckFriction(Effect):
    """Fitted in the friction at the test's lowest and highest sliding speed, v_a and v_b (and
    v_stribeck): friction at the speeds the test slides at is what a recording fixes, so those
    coordinates are nearly independent where (mu_s, mu_k, v_s) are not. mu(v) = mu_k + (mu_s -
    mu_k) exp(-v / v_s) is then solved for mu_s and mu_k."""

    name, kind = "stribeck_friction", "dynamic"
    acts_free = False
    doc = "friction falls from a static to a kinetic value with sliding speed"
    params = (Param("mu_static", "-", minimum=0.0), Param("mu_kinetic", "-", minimum=0.0),
              Param("v_stribeck_m_per_s", "m/s", minimum=0.0, positive=True))
    example = {"mu_static": 0.2, "mu_kinetic": 0.1, "v_stribeck_m_per_s": 10.0}
    example_rtol = 0.5  # the plan slides at 10-18 m/s only: the law beyond is extrapolation
    owns_mu = True
    profile = "v_stribeck_m_per_s"
    # the friction level trades against the damping's calibration: the start that ranks best on cost
    # can sit in the wrong one of two basins (blind seed 6, case 19: 4.53 from the two best starts,
    # 0.87 from the four best, with zeta 15% up)
    n_polish = 4
    # a Coulomb model takes a friction that falls with speed for a stiffer stator or a smaller
    # contact radius (a slower sliding): both change where the whirl regimes part
    imitated = ("kb_N_per_m", "contact_radius_m")

    def apply(self, m, rig, p):
        return replace(m, mu=p["mu_kinetic"]).with_terms(
            mu_static=p["mu_static"], v_stribeck=p["v_stribeck_m_per_s"] / (rig.eccentricity_m * rig.omega0))

    def coordinates(self, ctx):
        vs = ctx.vsurf
        return [Coord("mu_a", 0.0, MU_MAX, 0.1), Coord("v_stribeck_m_per_s", 0.01 * vs, 20 * vs, vs),
                Coord("mu_b", 0.0, 1.0, 0.1)]

    def parameters(self, v, ctx, rig):
        mua, vs, mub = v["mu_a"], v["v_stribeck_m_per_s"], v["mu_b"]
        va, vb = ctx.sliding_speeds
        ea, eb = math.exp(-va / vs), math.exp(-vb / vs)
        drop = (mua - mub) / (ea - eb) if abs(ea - eb) > 1e-12 else 0.0
        mk = min(max(mub - drop * eb, 0.0), MU_MAX)
        return {"mu_static": min(max(mk + drop, 0.0), MU_MAX), "mu_kinetic": mk, "v_stribeck_m_per_s": vs, "mu": mk}

    def starts(self, ctx):
        # the friction curve measured from the recording's contact forces, and a grid
        mus = ctx.mus
        laws = stribeck_starts(ctx.friction, ctx.vsurf) + [
            (r * ctx.mu0, v * ctx.vsurf, k * mu) for r, v, k, mu in product((1.2, 1.6, 2.2), (0.3, 1.0, 3.0), (0.8, 1.0), mus)]
        va, vb = ctx.sliding_speeds
        out = [(stribeck_mu(va, ms, mk, vs), vs, stribeck_mu(vb, ms, mk, vs)) for ms, vs, mk in laws]
        # a falling friction at the nominal fit's level: the Coulomb mu it found is the mean over
        # the test, and the measured curve's fall from v_a to v_b is biased less than its level
        mf = ctx.mu_fit
        falls = [mf * f for f in (0.05, 0.15, 0.3)]
        if ctx.friction is not None and len(ctx.friction.curve) >= 2:
            curve = [b["mu"] for b in sorted(ctx.friction.curve, key=lambda b: b["v_mid"])]
            falls.append(max(curve[0] - curve[-1], 0.0))
        for fall in falls:
            out += [(mf + fall, ctx.vsurf, mf), (mf + fall / 2, ctx.vsurf, mf - fall / 2)]
        return out

    def estimate(self, ctx):
        # the nominal fit's Coulomb level (the mean over the test) falling by 30% of it over the test's
        # sliding speeds: from the config's calibration such starts reached the noise on a Stribeck
        # run-up where the cheapest starts, at the nominal fit's calibration, ended at 7.2 (blind seed
        # 7, case 38; the measured curve's slowest bin, at the onset of contact, read 0.03)
        mf = ctx.mu_fit
        return (1.15 * mf, ctx.vsurf, 0.85 * mf)

    def nested(self, ctx):
        return (ctx.mu_fit, ctx.vsurf, ctx.mu_fit)  # the same friction at every sliding speed: Coulomb

    def extra(self, v, sd, ctx):
        return {"friction_at_tested_speeds": {"v_m_per_s": list(ctx.sliding_speeds), "mu": [v["mu_a"], v["mu_b"]],
                                              "mu_sigma": [sd["mu_a"], sd["mu_b"]]}}

    def indistinct(self, extra, sigmas):
        # a law whose friction at the slowest and fastest tested sliding speed is the same within its
        # sigma is Coulomb's: its gain comes from elsewhere (an e 28% up, nothing else: 18.6 BIC from a
        # law of 0.1357 -> 0.1361, blind seed 8 case 27, all of it one plateau's maximum radius)
        f = extra.get("friction_at_tested_speeds")
        if not f:
            return None
        (a, b), (sa, sb) = f["mu"], f["mu_sigma"]
        sd = math.hypot(sa, sb)
        if abs(a - b) <= sigmas * sd:
            return (f"the friction does not change over the tested sliding speeds ({a:.4g} -> {b:.4g}, "
                    f"+-{sd:.2g}): a Coulomb law, so its gain is not a Stribeck law's")
        return None

    def draw(self, rng, rig):
        return {"mu_static": rig.mu * rng.uniform(1.3, 2.0), "mu_kinetic": rig.mu * rng.uniform(0.7, 0.95),
                "v_stribeck_m_per_s": rng.uniform(5.0, 20.0)}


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


@register
class ContactDamping(Effect):
    name, kind = "contact_damping", "dynamic"
    acts_free = False
    doc = "the normal contact force has a damping part"
    params = (Param("damping_Ns_per_m", "N s/m", minimum=0.0),)
    example = {"damping_Ns_per_m": 200.0}
    example_rtol = None  # the default plan sees it in the transients after the ramps only

    def apply(self, m, rig, p):
        return m.with_terms(contact_damping=p["damping_Ns_per_m"] / math.sqrt(rig.kb_N_per_m * rig.mass_kg))

    def null(self, rig, mu):
        return {"damping_Ns_per_m": 0.0}

    def coordinates(self, ctx):
        return [Coord("damping_Ns_per_m", 0.0, _critical_damping(ctx.rig), 50.0 * _in_paper_dampings(ctx.rig))]

    def starts(self, ctx):
        cc = _critical_damping(ctx.rig)
        return [(f * cc,) for f in (0.0, 0.03, 0.1, 0.3, 0.8)]

    def nested(self, ctx):
        return (0.0,)

    def extra(self, v, sd, ctx):
        cc = _critical_damping(ctx.rig)
        return {"contact_damping_ratio": {"ratio": v["damping_Ns_per_m"] / cc,
                                          "sigma": sd.get("damping_Ns_per_m", math.nan) / cc}}

    def indistinct(self, extra, sigmas):
        # a damping under CONTACT_DAMPING_MIN of the contact's critical damping leaves a restitution
        # over 0.97: no rub's contact dissipates so little at impact, and a fit that asks for one
        # is taking up a mismatch elsewhere, the model's with the rig at its floor (wide seed 118
        # case 1: an eccentricity 30% high, calibrated to 0.05%, then 10 Ns/m on a 20 kg rig, 3e-4
        # of critical, took chi^2 from 64 to 26 in three plateaus' 1X phasors, and was named)
        f = extra.get("contact_damping_ratio")
        if not f or not math.isfinite(f["ratio"]) or f["ratio"] >= CONTACT_DAMPING_MIN:
            return None
        return (f"a damping of {f['ratio']:.2g} of the contact's critical one (a restitution of "
                f"{_restitution(f['ratio']):.3f}) dissipates less than any rub contact: its gain is a "
                f"mismatch elsewhere, not a contact damping")

    def draw(self, rng, rig):
        return {"damping_Ns_per_m": rng.uniform(50.0, 400.0)}


@register
class ProbeRunout(Effect):
    name, kind = "probe_runout", "measurement"
    doc = "a once-per-revolution signal locked to the shaft (electrical or mechanical runout)"
    params = (Param("amplitude_m", "m", minimum=0.0), Param("phase_deg", "deg"))
    example = {"amplitude_m": 5e-6, "phase_deg": 30.0}
    offsets_1x = True

    def measure(self, x, y, theta, p):
        a, ph = p["amplitude_m"], math.radians(p["phase_deg"])
        return x + a * np.cos(theta + ph), y + a * np.sin(theta + ph)

    def null(self, rig, mu):
        return {"amplitude_m": 0.0, "phase_deg": 0.0}

    def coordinates(self, ctx):
        r0 = ctx.rig.clearance_m
        return [Coord("amplitude_m", 0.0, r0, 0.05 * r0), Coord("phase_deg", -720.0, 720.0, 10.0)]

    def estimate(self, ctx):
        # on the free plateaus the forward 1X is the unbalance response U free_receptance(w) plus
        # the runout, a constant: both by linear least squares at the config's ks and zeta. The
        # excess over the nominal fit at the slowest plateau (the grid's start) is biased by the
        # unbalance that fit bent to take up the runout: 5.08 um against this 5.70 and the truth's
        # 5.81 (blind seed 12 case 8). As an estimate it is polished as given, at the config's
        # calibration, whatever the early stages do (Diagnosis._fit)
        # (a run-up has no free plateau: there its windows below contact give the constant beside
        # the response's own e, ks, zeta and phase, Diagnosis.linear_offset)
        if ctx.linear_offset is not None:
            r = ctx.linear_offset
            return abs(r), math.degrees(math.atan2(r.imag, r.real))
        free = ctx.free_plateaus
        if len(free) < 2:
            return None
        g = free_receptance(ctx.rig, [p["w"] for p in free])
        A = np.column_stack([g, np.ones_like(g)])
        (_, r), *_ = np.linalg.lstsq(A, np.array([p["f1"] for p in free]), rcond=None)
        return abs(r), math.degrees(math.atan2(r.imag, r.real))

    def starts(self, ctx):
        # the recorded minus the simulated forward 1X at the slowest plateau is the runout
        d = ctx.fwd1x_excess
        return [(abs(d), math.degrees(math.atan2(d.imag, d.real)))]

    def nested(self, ctx):
        return (0.0, 0.0)

    def extra(self, v, sd, ctx):
        from .diagnose.features import FLOOR

        return {"runout_over_floor": {"amplitude_m": v["amplitude_m"], "floor_m": FLOOR * ctx.rig.clearance_m}}

    def indistinct(self, extra, sigmas):
        # a runout moves every plateau's forward 1X by its amplitude; one under RUNOUT_FLOORS model
        # floors of a length feature (features.FLOOR of the clearance) moves each by less than the
        # model is known to, and its gain is a mismatch the floor allows summed over the plateaus
        # (held-out blind seed 56 case 1: a kb 24% high, calibrated to 0.1%, then a 0.044 um runout,
        # 2.2 floors, took chi^2 from 59.5 to 41.5 and was named)
        f = extra.get("runout_over_floor")
        if not f or f["amplitude_m"] >= RUNOUT_FLOORS * f["floor_m"]:
            return None
        return (f"a runout of {f['amplitude_m'] * 1e6:.2g} um is under {RUNOUT_FLOORS:g} times the model's own floor on "
                f"a 1X phasor ({f['floor_m'] * 1e6:.2g} um): it moves each plateau's 1X by less than the model is known "
                f"to, so its gain is a mismatch elsewhere, not a runout")

    def draw(self, rng, rig):
        return {"amplitude_m": rng.uniform(2e-6, 1e-5), "phase_deg": rng.uniform(-180, 180)}


@register
class ProbeClipping(Effect):
    name, kind = "probe_clipping", "measurement"
    doc = "the measuring chain saturates (e.g. a DAQ range without the voltage divider)"
    params = (Param("limit_m", "m", positive=True),)
    example = {"limit_m": 1.4e-4}
    needs_clean_recording = True
    # it shows only where the signal reaches the limit, above the free plateaus' radii: on plateaus
    # that are not clipped the limit is held at its start (the recording's own full-scale value),
    # not left to wander where it clips nothing
    clips = True
    acts_free = False

    def measure(self, x, y, theta, p):
        lim = p["limit_m"]
        return np.clip(x, -lim, lim), np.clip(y, -lim, lim)

    def coordinates(self, ctx):
        g = ctx.peak
        return [Coord("limit_m", 0.2 * g, 10 * g, 0.1 * ctx.rig.clearance_m)]

    def starts(self, ctx):
        # a saturated DAQ repeats its full-scale value: the largest sample is the limit itself
        return [(ctx.peak,)]

    def nested(self, ctx):
        return (10 * ctx.peak,)  # far above every sample: nothing is clipped

    def draw(self, rng, rig):
        return {"limit_m": math.nan}  # set by finish(), as a share of the recording's peak

    def finish(self, p, clean, u):
        return {"limit_m": u * float(np.max(np.abs(np.concatenate([clean["x"], clean["y"]]))))}


def parse_params(items: list[str]) -> dict:
    """--param key=value pairs."""
    out = {}
    for it in items:
        if "=" not in it:
            raise InputError(f"expected key=value (got {it!r})", key="--param")
        k, v = it.split("=", 1)
        try:
            out[k.strip()] = float(v)
        except ValueError:
            raise InputError(f"{k.strip()} must be a number (got {v!r})", key="--param") from None
    return out

"""The term library (``docs/interfaces.md``): physics outside the catalogue, for a ``discovered``
verdict.

Each term is one object, as a catalogue effect is, and owns:

* its SI parameters and a formula in words and symbols (:meth:`LibraryTerm.formula`);
* its *regressors*: the force it adds per unit of its linear coefficients, evaluated on a
  recording's reconstructed state (:class:`rubsweep.diagnose.residual.ForceState`), to fit
  linearly against the residual force f(t) (:meth:`LibraryTerm.regressors`), and the map from those
  coefficients to its parameters (:meth:`LibraryTerm.from_coefficients`);
* its kernel slot, to simulate it: terms that have one are :class:`~rubsweep.effects.Effect` objects
  as well (``kernel = True``), so the diagnosis fits them through the full simulation exactly as it
  fits catalogue effects, and a corrected config's ``[effects]`` switches them on for ``map``.

Every term of the library has a kernel slot. A term without one (``kernel = False``) could be
selected by the regression but not verified by simulation: the report would list it as a lead,
never as a discovery.

Forces are complex (x + i y), in N; the state's lengths in m, speeds in m/s, angles in rad.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from .effects import Coord, Effect, Param

LIBRARY: dict[str, "LibraryTerm"] = {}


def register(cls):
    LIBRARY[cls.name] = cls()
    return cls


class LibraryTerm(Effect):
    """One term of the library. ``family`` groups terms for the blind study's scoring;
    ``coefficients`` names the linear coefficients of :meth:`regressors` (real numbers)."""

    kind = "dynamic"
    family: ClassVar[str]
    kernel: ClassVar[bool] = False
    coefficients: ClassVar[tuple[str, ...]]
    example_rtol = 0.15

    def regressors(self, st) -> np.ndarray:
        """(n, len(coefficients)) complex forces (N) per unit coefficient on the state ``st``."""
        raise NotImplementedError

    def from_coefficients(self, c: np.ndarray, st) -> dict[str, float]:
        """The term's SI parameters from its regression coefficients."""
        raise NotImplementedError

    def variable(self, st) -> tuple[str, np.ndarray]:
        """The variable the term's force depends on (its label with unit, values), for figures."""
        return "orbit radius |r| (um)", np.abs(st.r) * 1e6

    def formula(self, p: dict[str, float], st=None) -> str:
        """The term in words and symbols, with its size where the recording has it."""
        raise NotImplementedError

    def sigma_from_coefficients(self, c: np.ndarray, cov: np.ndarray, st) -> dict[str, float]:
        """1-sigma of the parameters from the coefficients' covariance, by finite differences."""
        p0 = self.from_coefficients(c, st)
        jac = {}
        for j in range(len(c)):
            dc = np.zeros(len(c))
            dc[j] = 1e-6 * max(abs(c[j]), 1e-12) + 1e-12
            p1 = self.from_coefficients(c + dc, st)
            jac[j] = {k: (p1[k] - p0[k]) / dc[j] for k in p0}
        out = {}
        for k in p0:
            g = np.array([jac[j][k] for j in range(len(c))])
            out[k] = float(math.sqrt(max(g @ cov @ g, 0.0)))
        return out


# -- terms with a kernel slot ------------------------------------------------------------------

class CubicTerm(LibraryTerm):
    """A force -k |s|^2 s cubic in one state vector s (the displacement or the velocity): its one
    coefficient is k; the fit's coordinate is k itself, bounded by ``bounds`` (in units of
    :meth:`_scale`, the k that doubles the linear term at the clearance), starting from the
    regression's estimate and then from ``grid``."""

    kernel = True
    state: ClassVar[str]  # "r" or "v"
    bounds: ClassVar[tuple[float, float]]
    grid: ClassVar[tuple[float, ...]]

    @property
    def key(self) -> str:
        return self.params[0].name

    slot: ClassVar[str]  # its kernel term (rubsweep.layout.TERMS)

    def _scale(self, rig) -> float:
        raise NotImplementedError

    def _dimensionless(self, rig) -> float:
        """The kernel's k per SI k: lengths in e, forces in kb e, time in 1 / omega0."""
        e = rig.eccentricity_m
        return e * e / rig.kb_N_per_m * (rig.omega0**3 if self.state == "v" else 1.0)

    def apply(self, m, rig, p):
        return m.with_terms(**{self.slot: p[self.key] * self._dimensionless(rig)})

    def regressors(self, st):
        s = getattr(st, self.state)
        return (-(np.abs(s) ** 2) * s)[:, None]

    def from_coefficients(self, c, st):
        return {self.key: float(c[0])}

    def null(self, rig, mu):
        return {self.key: 0.0}

    def coordinates(self, ctx):
        s = self._scale(ctx.rig)
        return [Coord(self.key, self.bounds[0] * s, self.bounds[1] * s, 0.01 * s)]

    def starts(self, ctx):
        est = ctx.estimates.get(self.name)
        s = self._scale(ctx.rig)
        return ([(est[self.key],)] if est else []) + [(g * s,) for g in self.grid]

    def nested(self, ctx):
        return (0.0,)


@register
class SupportCubic(CubicTerm):
    name, family, state, slot = "support_cubic", "support", "r", "support_k3"
    doc = "isotropic cubic (hardening or softening) support, F = -k3 |r|^2 r"
    params = (Param("k3_N_per_m3", "N/m^3"),)
    coefficients = ("k3",)
    example = {"k3_N_per_m3": 1.3e12}
    bounds, grid = (-0.9, 20.0), (0.05, 0.2, -0.05)

    def _scale(self, rig) -> float:
        return rig.ks_N_per_m / rig.clearance_m**2  # k3 that doubles ks at the clearance

    def formula(self, p, st=None):
        k3 = p["k3_N_per_m3"]
        words = "support stiffness hardens" if k3 >= 0 else "support stiffness softens"
        s = f"{words}: F = -k3 |r|^2 r with k3 = {k3:.3g} N/m^3"
        if st is not None and st.ks:
            rmax = float(np.percentile(np.abs(st.r), 99))
            s += f"; at the largest orbit radius {rmax * 1e6:.0f} um this adds {100 * k3 * rmax**2 / st.ks:+.0f}% to ks"
        return s

    def draw(self, rng, rig):
        return {"k3_N_per_m3": float(rng.uniform(0.1, 0.5)) * self._scale(rig) * rng.choice([1.0, 1.0, -0.5])}


@register
class DampingCubic(CubicTerm):
    name, family, state, slot = "damping_cubic", "velocity", "v", "damping_c3"
    doc = "nonlinear support damping, F = -c3 |v|^2 v"
    params = (Param("c3_Ns3_per_m3", "N s^3/m^3", minimum=0.0),)
    coefficients = ("c3",)
    example = {"c3_Ns3_per_m3": 2.0e3}
    bounds, grid = (0.0, 50.0), (0.3, 1.0, 3.0)  # c3 < 0 feeds energy in: the run diverges

    def _scale(self, rig) -> float:
        c = 2.0 * rig.zeta * math.sqrt(rig.kb_N_per_m * rig.mass_kg)
        v = rig.clearance_m * rig.omega0  # a typical orbit speed near contact
        return c / v**2  # c3 that doubles the damping at that speed

    def variable(self, st):
        return "orbit speed |v| (m/s)", np.abs(st.v)

    def formula(self, p, st=None):
        c3 = p["c3_Ns3_per_m3"]
        s = f"support damping grows with speed: F = -c3 |v|^2 v with c3 = {c3:.3g} N s^3/m^3"
        if st is not None and st.c:
            vmax = float(np.percentile(np.abs(st.v), 99))
            s += f"; at the largest orbit speed {vmax:.3g} m/s this adds {100 * c3 * vmax**2 / st.c:+.0f}% to the damping"
        return s

    def draw(self, rng, rig):
        return {"c3_Ns3_per_m3": float(rng.uniform(0.5, 3.0)) * self._scale(rig)}


@register
class ShaftForce1X(LibraryTerm):
    name, family, kernel = "shaft_force_1x", "shaft_1x", True
    doc = "a shaft-locked force of constant amplitude, e.g. a bowed shaft (ks x bow)"
    params = (Param("force_N", "N", minimum=0.0), Param("phase_deg", "deg"))
    coefficients = ("in_phase", "quadrature")
    example = {"force_N": 2.0, "phase_deg": 90.0}

    def regressors(self, st):
        u = np.exp(1j * st.theta)
        return np.column_stack([u, 1j * u])

    def from_coefficients(self, c, st):
        return {"force_N": float(math.hypot(c[0], c[1])), "phase_deg": math.degrees(math.atan2(c[1], c[0]))}

    def variable(self, st):
        return "rotor speed (rad/s)", st.omega

    def formula(self, p, st=None):
        s = (f"a shaft-locked force of constant amplitude (a bow): F = F1 e^(i (theta + phi)) with F1 = "
             f"{p['force_N']:.3g} N, phi = {p['phase_deg']:.0f} deg ahead of the unbalance")
        if st is not None and st.ks:
            s += f"; as a bow, F1 / ks = {p['force_N'] / st.ks * 1e6:.3g} um"
        return s

    def apply(self, m, rig, p):
        a = math.radians(p["phase_deg"])
        f = p["force_N"] / (rig.kb_N_per_m * rig.eccentricity_m)
        return m.with_terms(shaft_force_c=f * math.cos(a), shaft_force_s=f * math.sin(a))

    def null(self, rig, mu):
        return {"force_N": 0.0, "phase_deg": 0.0}

    def coordinates(self, ctx):
        f = ctx.force_scale  # the rig's own force scale, as the side load's (0-103 N on the paper's rig)
        return [Coord("force_N", 0.0, 12.0 * f, 0.012 * f), Coord("phase_deg", -360.0, 360.0, 10.0)]

    def starts(self, ctx):
        est = ctx.estimates.get(self.name)
        f = ctx.force_scale
        grid = [(g * f, a) for g in (0.058, 0.23) for a in range(-180, 180, 90)]  # 0.5 and 2 N on the paper's rig
        return ([(est["force_N"], est["phase_deg"])] if est else []) + grid

    def nested(self, ctx):
        return (0.0, 0.0)

    def draw(self, rng, rig):
        return {"force_N": float(rng.uniform(1.0, 4.0)), "phase_deg": float(rng.uniform(-180, 180))}


@register
class ShaftStiffness2X(LibraryTerm):
    """A stiffness that turns with the shaft: ks + dk along one shaft-fixed axis and ks - dk across
    it (a crack held open, a slot), F = -dk e^(2i (theta + phi)) conj(r). Fitted in (dk cos 2 phi,
    dk sin 2 phi), which move smoothly where dk and phi do not (phi is lost at dk = 0)."""

    name, family, kernel = "shaft_stiffness_2x", "shaft_2x", True
    doc = "stiffness that rotates with the shaft (cracked or slotted shaft)"
    params = (Param("dk_N_per_m", "N/m", minimum=0.0), Param("phase_deg", "deg"))
    coefficients = ("in_phase", "quadrature")
    example = {"dk_N_per_m": 6.0e3, "phase_deg": 30.0}

    def regressors(self, st):
        u2 = np.exp(2j * st.theta) * np.conj(st.r)
        return np.column_stack([-u2, -1j * u2])

    def from_coefficients(self, c, st):
        return self._polar(float(c[0]), float(c[1]))

    @staticmethod
    def _polar(c: float, s: float) -> dict[str, float]:
        return {"dk_N_per_m": math.hypot(c, s), "phase_deg": 0.5 * math.degrees(math.atan2(s, c))}

    def variable(self, st):
        return "shaft angle (deg)", np.degrees(st.theta) % 360.0

    def formula(self, p, st=None):
        s = (f"a stiffness that turns with the shaft (a crack or a slot): F = -dk e^(2i (theta + phi)) conj(r) with "
             f"dk = {p['dk_N_per_m']:.3g} N/m, phi = {p['phase_deg']:.0f} deg")
        if st is not None and st.ks:
            s += f" ({100 * p['dk_N_per_m'] / st.ks:.1f}% of ks)"
        return s

    def apply(self, m, rig, p):
        a = 2.0 * math.radians(p["phase_deg"])
        k = p["dk_N_per_m"] / rig.kb_N_per_m
        return m.with_terms(shaft_k2_c=k * math.cos(a), shaft_k2_s=k * math.sin(a))

    def null(self, rig, mu):
        return {"dk_N_per_m": 0.0, "phase_deg": 0.0}

    def coordinates(self, ctx):
        ks = ctx.rig.ks_N_per_m
        return [Coord("dk_cos", -0.3 * ks, 0.3 * ks, 1e-3 * ks), Coord("dk_sin", -0.3 * ks, 0.3 * ks, 1e-3 * ks)]

    def parameters(self, v, ctx, rig):
        return self._polar(v["dk_cos"], v["dk_sin"])

    def starts(self, ctx):
        est = ctx.estimates.get(self.name)
        ks = ctx.rig.ks_N_per_m
        return _ring_starts(est and (est["dk_N_per_m"], 2.0 * math.radians(est["phase_deg"])), (0.03 * ks, 0.1 * ks))

    def nested(self, ctx):
        return (0.0, 0.0)

    def draw(self, rng, rig):
        # up to 12% of ks: below the parametric instability of the critical speed at this damping
        return {"dk_N_per_m": float(rng.uniform(0.04, 0.12)) * rig.ks_N_per_m, "phase_deg": float(rng.uniform(-90, 90))}


def _ring_starts(est: tuple[float, float] | None, sizes: tuple[float, ...]) -> list[tuple[float, float]]:
    """Starts of a size A at a k-fold angle fitted in (A cos k phi, A sin k phi): the regression's
    estimate (A, k phi) if there is one, then each of ``sizes`` at four angles."""
    own = [(est[0] * math.cos(est[1]), est[0] * math.sin(est[1]))] if est else []
    return own + [(a * math.cos(t), a * math.sin(t)) for a in sizes for t in np.linspace(0, 2 * math.pi, 4, endpoint=False)]


def _contact_direction(st) -> np.ndarray:
    """The direction of a change of the normal contact force, with the friction it brings: n (1 + i mu sgn vrel)."""
    return st.normal * (1.0 + 1j * st.mu * st.sliding_sign)


class BoreHarmonic(LibraryTerm):
    """The clearance r0 (1 + a cos(k (psi - psi_k))) at the contact angle psi (the normal stays
    radial: to first order in a). Fitted in (a cos(k psi_k), a sin(k psi_k)), which move smoothly
    where the amplitude and angle do not (the angle is lost at a = 0)."""

    family, kernel = "bore", True
    acts_free = False
    params = (Param("order", "-"), Param("amplitude", "-"), Param("angle_deg", "deg"))
    coefficients = ("cos", "sin")
    order: ClassVar[int]

    def regressors(self, st):
        g = st.contact * st.kb * st.r0 * _contact_direction(st)
        k = self.order
        return np.column_stack([g * np.cos(k * st.psi), g * np.sin(k * st.psi)])

    def from_coefficients(self, c, st):
        return self._polar(float(c[0]), float(c[1]))

    def _polar(self, c: float, s: float) -> dict[str, float]:
        k = self.order
        return {"order": float(k), "amplitude": math.hypot(c, s), "angle_deg": math.degrees(math.atan2(s, c)) / k}

    def variable(self, st):
        return "contact angle psi (deg)", np.degrees(st.psi) % 360.0

    def formula(self, p, st=None):
        shape = {2: "elliptical", 3: "three-lobed"}.get(self.order, f"{self.order}-lobed")
        return (f"the bore is not round ({shape}): clearance r0 (1 + a cos({self.order} (psi - psi_k))) with a = "
                f"{p['amplitude']:.3g}, psi_k = {p['angle_deg']:.0f} deg (psi the contact angle)")

    def apply(self, m, rig, p):
        a, ang = p["amplitude"], self.order * math.radians(p["angle_deg"])
        return m.with_terms(bore_order=float(self.order), bore_c=a * math.cos(ang), bore_s=a * math.sin(ang))

    def null(self, rig, mu):
        return {"order": float(self.order), "amplitude": 0.0, "angle_deg": 0.0}

    def coordinates(self, ctx):
        return [Coord("a_cos", -0.5, 0.5, 0.01), Coord("a_sin", -0.5, 0.5, 0.01)]

    def parameters(self, v, ctx, rig):
        return self._polar(v["a_cos"], v["a_sin"])

    def starts(self, ctx):
        est = ctx.estimates.get(self.name)
        return _ring_starts(est and (est["amplitude"], self.order * math.radians(est["angle_deg"])), (0.05, 0.15))

    def nested(self, ctx):
        return (0.0, 0.0)

    def draw(self, rng, rig):
        return {"order": float(self.order), "amplitude": float(rng.uniform(0.05, 0.15)),
                "angle_deg": float(rng.uniform(-180, 180) / self.order)}


@register
class BoreHarmonic2(BoreHarmonic):
    name, order = "bore_harmonic", 2
    doc = "a bore that is not round: clearance r0 (1 + a cos(k (psi - psi_k))), psi the contact angle (k = 2)"
    example = {"order": 2.0, "amplitude": 0.1, "angle_deg": 30.0}


@register
class BoreHarmonic3(BoreHarmonic):
    name, order = "bore_harmonic_3", 3
    doc = "a three-lobed bore: clearance r0 (1 + a cos(3 (psi - psi_k)))"
    example = {"order": 3.0, "amplitude": 0.1, "angle_deg": 10.0}


@register
class ContactPower(LibraryTerm):
    """A contact force that is not linear in the penetration, Fn = kb r0 (pen / r0)^p (p > 1:
    Hertzian-like, soft at first touch; p < 1: stiff at first touch); p = 1 is Eq. (1)'s law."""

    name, family, kernel = "contact_power", "contact_law", True
    acts_free = False
    doc = "a contact force that is not linear in the penetration, kb r0 (pen / r0)^p"
    params = (Param("exponent", "-", minimum=0.0),)
    coefficients = ("p_minus_1",)
    example = {"exponent": 1.3}

    def regressors(self, st):
        pen = np.maximum(st.pen, 1e-12)
        # kb r0 (pen/r0)^p = kb pen (1 + (p - 1) ln(pen / r0) + ...): the force grows by (p - 1) kb pen ln(pen / r0)
        return (-st.contact * st.kb * pen * np.log(pen / st.r0) * _contact_direction(st))[:, None]

    def from_coefficients(self, c, st):
        return {"exponent": 1.0 + float(c[0])}

    def variable(self, st):
        return "penetration (um)", st.pen * 1e6

    def formula(self, p, st=None):
        s = (f"the contact force is not linear in the penetration: Fn = kb r0 (pen / r0)^p with p = {p['exponent']:.3g}"
             + (" (Hertzian-like)" if p["exponent"] > 1 else ""))
        if st is not None and np.any(st.contact > 0):
            pen = float(np.percentile(st.pen[st.contact > 0], 90))
            s += (f"; at a penetration of {pen * 1e6:.2g} um the contact is {100 * ((pen / st.r0) ** (p['exponent'] - 1) - 1):+.0f}% "
                  f"as stiff as kb")
        return s

    def apply(self, m, rig, p):
        return m.with_terms(contact_exponent=p["exponent"])

    def null(self, rig, mu):
        return {"exponent": 1.0}

    def coordinates(self, ctx):
        return [Coord("exponent", 0.5, 2.5, 0.01)]

    def starts(self, ctx):
        est = ctx.estimates.get(self.name)
        return ([(float(np.clip(est["exponent"], 0.5, 2.5)),)] if est else []) + [(0.9,), (1.1,), (1.3,)]

    def nested(self, ctx):
        return (1.0,)

    def draw(self, rng, rig):
        return {"exponent": float(rng.choice([rng.uniform(1.1, 1.4), rng.uniform(0.8, 0.92)]))}


class FrictionTerm(LibraryTerm):
    """Friction whose coefficient changes linearly with a variable q of the contact: mu + k q / q_ref,
    so its force is the Coulomb friction's direction times Fn q / q_ref. q_ref is a fixed
    reference of the test (:meth:`reference`), so that k is the change of mu across it."""

    family, kernel = "friction", True
    acts_free = False
    coefficients = ("k",)
    slot: ClassVar[str]  # its kernel term: the slope of mu per kernel unit of q
    grid: ClassVar[tuple[float, ...]]  # starts of the slope

    def quantity(self, st) -> tuple[np.ndarray, float]:
        """q at the samples and its reference q_ref (a typical value of the test)."""
        raise NotImplementedError

    def reference(self, ctx) -> float:
        """q_ref of a fit, from the test and the config's rig (SI)."""
        raise NotImplementedError

    def unit(self, rig) -> float:
        """q's kernel unit in SI (e omega0 for a speed, kb e for a force)."""
        raise NotImplementedError

    def regressors(self, st):
        q, ref = self.quantity(st)
        return (-st.contact * st.fn * (q / ref) * st.sliding_sign * 1j * st.normal)[:, None]

    def from_coefficients(self, c, st):
        k, ref = self.param_names
        return {k: float(c[0]), ref: float(self.quantity(st)[1])}

    def apply(self, m, rig, p):
        k, ref = self.param_names
        return m.with_terms(**{self.slot: p[k] * self.unit(rig) / p[ref]})

    def null(self, rig, mu):
        k, ref = self.param_names
        return {k: 0.0, ref: 1.0}

    def coordinates(self, ctx):
        return [Coord(self.param_names[0], -0.3, 0.5, 0.005)]

    def parameters(self, v, ctx, rig):
        k, ref = self.param_names
        return {k: v[k], ref: self.reference(ctx)}

    def starts(self, ctx):
        k, ref = self.param_names
        est = ctx.estimates.get(self.name)
        # the regression's slope, moved to this fit's reference
        own = [(float(np.clip(est[k] * self.reference(ctx) / est[ref], -0.3, 0.5)),)] if est else []
        return own + [(g,) for g in self.grid]

    def nested(self, ctx):
        return (0.0,)


@register
class FrictionSpeed(FrictionTerm):
    name, slot, grid = "friction_speed", "mu_speed", (0.004, 0.015, -0.03)
    doc = "friction that grows or falls linearly with the sliding speed: mu(v) = mu + mu1 |v| / v_ref"
    params = (Param("mu1", "-"), Param("v_ref_m_per_s", "m/s", minimum=0.0))
    example = {"mu1": 0.004, "v_ref_m_per_s": 11.0}

    def quantity(self, st):
        return np.abs(st.vrel), st.vref

    def reference(self, ctx):
        return float(ctx.vsurf)

    def unit(self, rig):
        return rig.eccentricity_m * rig.omega0

    def variable(self, st):
        return "sliding speed |vrel| (m/s)", np.abs(st.vrel)

    def formula(self, p, st=None):
        return (f"friction depends on the sliding speed: mu(v) = mu + mu1 |v| / v_ref with mu1 = {p['mu1']:.3g}, "
                f"v_ref = {p['v_ref_m_per_s']:.3g} m/s")

    def draw(self, rng, rig):
        # friction that rises with the sliding speed (a falling one is the catalogue's Stribeck law);
        # gently: on the paper's rig a mu above about 0.135 carries the dry whip of the default plan
        # at 485 rad/s on to an unbounded orbit (a constant mu of 0.15 does it too)
        return {"mu1": float(rng.uniform(0.005, 0.009)), "v_ref_m_per_s": 300.0 * rig.contact_radius_m}


@register
class FrictionLoad(FrictionTerm):
    name, slot, grid = "friction_load", "mu_load", (-0.04, -0.1, 0.01)
    doc = "friction that depends on the normal force: mu(Fn) = mu + mu2 Fn / F_ref"
    params = (Param("mu2", "-"), Param("f_ref_N", "N", minimum=0.0))
    example = {"mu2": -0.05, "f_ref_N": 30.0}

    def quantity(self, st):
        return st.fn, st.fref

    def reference(self, ctx):
        # the normal force at a penetration of one clearance, on the config's rig
        return ctx.rig.kb_N_per_m * ctx.rig.clearance_m

    def unit(self, rig):
        return rig.kb_N_per_m * rig.eccentricity_m

    def variable(self, st):
        return "normal force (N)", st.fn

    def formula(self, p, st=None):
        return (f"friction depends on the normal force: mu(Fn) = mu + mu2 Fn / F_ref with mu2 = {p['mu2']:.3g}, "
                f"F_ref = {p['f_ref_N']:.3g} N")

    def draw(self, rng, rig):
        # friction that falls with the load, as an elastic asperity contact's does (mu ~ Fn^(-1/3));
        # a rising one carries the default plan's dry whip to an unbounded orbit (see friction_speed)
        return {"mu2": float(rng.uniform(-0.08, -0.02)), "f_ref_N": rig.kb_N_per_m * rig.clearance_m}


# -- what the calibration and the catalogue already give: always in the regression -------------

def residue_columns(st) -> dict[str, np.ndarray]:
    """Forces (N per unit coefficient) that a calibration change or a catalogue effect would add:
    the regression always carries them, so that a library term is selected only for what neither
    explains (names: ``calibration.*`` and catalogue effect names)."""
    cd = _contact_direction(st)
    u = np.exp(1j * st.theta)
    cols = {
        "calibration.ks": -st.r,
        "calibration.damping": -st.v,
        "calibration.eccentricity": st.m * st.omega**2 * u,
        "calibration.unbalance_phase": 1j * st.m * st.omega**2 * u,
        "calibration.kb": -st.contact * st.pen * cd,
        "calibration.clearance": st.contact * st.kb * cd,
        "calibration.mu": -st.contact * st.fn * st.sliding_sign * 1j * st.normal,
        "side_load.x": np.ones(len(st.r), complex),
        "side_load.y": np.full(len(st.r), 1j),
        "anisotropic_support": -st.r.real.astype(complex),
        "stator_offset.x": st.contact * st.kb * cd * np.cos(st.psi),
        "stator_offset.y": st.contact * st.kb * cd * np.sin(st.psi),
        "contact_damping": -st.contact * st.pen_rate * cd,
    }
    return cols

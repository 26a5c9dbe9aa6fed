"""Branches of synchronous (period-1) responses and their stability, for any rig: `rubsweep branches`.

A regime map says what simulations find from a few starts; this follows every period-1 response
as the speed Omega (or the friction mu) changes, stable or not, by pseudo-arclength continuation
(:mod:`rubsweep.continuation`) on one of two formulations:

* **shooting** (any rig): a fixed point y of the once-per-revolution map P of the project's own
  kernel (:class:`rubsweep.shooting.Revolution`), G = P(y) - y; its Jacobian by finite
  differences, the Floquet multipliers the eigenvalues of dP/dy. A real multiplier through +1 is
  a fold (the tangent turns in Omega), through -1 a period doubling, a complex pair through the
  unit circle a Neimark-Sacker point.
* **frame** (an isotropic rig: no side load, offset, anisotropy, mount or bore shape): in the
  frame turning with the shaft a synchronous whirl Z = W e^(i Omega tau) is an equilibrium W of
  W'' = a(W, W' + i Omega W) - 2 i Omega W' + Omega^2 W (a the kernel's acceleration at shaft angle
  0); its stability is that of the 4 x 4 Jacobian there, and a complex pair through the
  imaginary axis is a Hopf point (the multipliers are exp(lambda 2 pi / Omega)).

Both also locate where the orbit first touches the stator (contact onset) and leaves it (contact
loss), where the branch has a corner: a turn in Omega or a jump of stability there is reported on
that contact event, not as a smooth fold or Hopf point.

Dimensionless throughout: lengths in units of e, time tau = omega0 t; the unknowns are scaled by R0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import integrate as K
from . import theory
from .config import Model, Solver
from .continuation import TOL, Steps, first_point, follow
from .errors import InputError
from .initial import initial_state
from .layout import P_B1C, P_B1S, divergence_radius, pack
from .shooting import Revolution
from .simulate import plan_steps

DELTA = 1e-6  # finite-difference step of the Jacobian (of R0 for the state, absolute for Omega or mu)
KINK = 1e-5  # an event within this (of R0) of the stator is at the contact's corner
COMPLEX = 1e-9  # a multiplier (eigenvalue) with a relative imaginary part above this is one of a pair
R_LIMIT = 50.0  # a branch ends where its orbit's largest radius passes this many clearances
PERIODIC_GUESS = 0.05  # a simulated steady state that repeats to this (of R0) after a revolution starts Newton
SAME = 0.02  # a start within this (of R0) of a known branch's state at its parameter lies on it
PARAMS = ("omega", "mu")
EVENTS = ("fold", "neimark_sacker", "hopf", "period_doubling", "contact_onset", "contact_loss")
METHODS = ("auto", "frame", "shooting")


def isotropic(m: Model) -> bool:
    """Whether a synchronous whirl of the model is an equilibrium of the frame turning with the
    shaft: nothing in the stationary frame breaks the rotor's rotational symmetry."""
    t = m.terms
    return (m.term("beta_y") == m.beta and not t.get("stator_x") and not t.get("stator_y") and not t.get("force_x")
            and not t.get("force_y") and not t.get("stator_inv_mass") and not t.get("bore_order"))


class _Rig:
    """What both formulations share: the model, the continued parameter, the window."""

    method = ""
    stability_event = ""

    def __init__(self, m: Model, param: str, fixed: float, bounds: tuple[float, float], solver: Solver):
        self.m, self.param, self.fixed, self.solver = m, param, float(fixed), solver
        self.bounds = (float(bounds[0]), float(bounds[1]))
        self.R0 = m.R0
        self.r_limit = R_LIMIT  # clearances: a larger orbit leaves the window

    def speed_friction(self, lam: float) -> tuple[float, float]:
        return (lam, self.fixed) if self.param == "omega" else (self.fixed, lam)

    def model(self, lam: float) -> Model:
        return self.m.with_mu(self.speed_friction(lam)[1])

    def edge_reason(self, lam: float) -> str:
        return f"reached {'Omega' if self.param == 'omega' else 'mu'} = {lam:g} (the window's edge)"

    def stop(self, u: np.ndarray) -> str | None:
        r = self.describe(u)["r_max"]
        if not math.isfinite(r) or r > self.r_limit * self.R0:
            return f"left the window: the orbit's radius passed {self.r_limit:g} R0"
        return None

    def _fd(self, u: np.ndarray, G: np.ndarray, f) -> np.ndarray:
        """Forward differences, with a step under a tenth of the orbit's distance from the stator's
        corner (down to 1e-10): near contact onset a column must not straddle it."""
        d = self._step(u)
        cols = []
        for i in range(len(u)):
            ui = u.copy()
            ui[i] += d
            cols.append((f(ui) - G) / d)
        return np.column_stack(cols)

    def _step(self, u: np.ndarray) -> float:
        return float(np.clip(0.1 * abs(self.gap(u)), 1e-10, DELTA))

    def gap(self, u: np.ndarray) -> float:
        """The orbit's largest overlap of the stator, of R0 (negative: clear of it)."""
        return self.describe(u)["gap"] / self.R0


class Frame(_Rig):
    """Synchronous whirl as an equilibrium W of the frame turning with the shaft (isotropic rigs)."""

    method = "frame"
    stability_event = "hopf"
    n = 2

    def _accel(self, lam: float, w: np.ndarray, wv: np.ndarray) -> np.ndarray:
        om, _ = self.speed_friction(lam)
        p = pack(self.model(lam), om)
        z = np.array([w[0], w[1], wv[0] - om * w[1], wv[1] + om * w[0]])
        ax, ay = K.acceleration(p, z, om * om + p[P_B1C], p[P_B1S], om, False, 1.0, 0.0)
        return np.array([ax, ay])

    def residual(self, u: np.ndarray) -> np.ndarray:
        om, _ = self.speed_friction(u[-1])
        w = u[:2] * self.R0
        return (self._accel(u[-1], w, np.zeros(2)) + om * om * w) / self.R0

    def jacobian(self, u: np.ndarray, G: np.ndarray) -> np.ndarray:
        return self._fd(u, G, self.residual)

    def eigenvalues(self, u: np.ndarray) -> np.ndarray:
        """Eigenvalues of the turning frame's 4 x 4 Jacobian at the equilibrium (tau units)."""
        om, _ = self.speed_friction(u[-1])

        def g(v):
            a = self._accel(u[-1], v[:2], v[2:])
            return np.array([v[2], v[3], a[0] + 2 * om * v[3] + om * om * v[0], a[1] - 2 * om * v[2] + om * om * v[1]])

        v0 = np.r_[u[:2] * self.R0, 0.0, 0.0]
        g0 = g(v0)
        d = self._step(u) * self.R0
        A = np.column_stack([(g(v0 + d * e) - g0) / d for e in np.eye(4)])
        return np.linalg.eigvals(A)

    def tests(self, u: np.ndarray, J: np.ndarray) -> dict[str, float]:
        lam = self.eigenvalues(u)
        # the bialternate product's determinant, prod (l_i + l_j), i < j: zero where a pair crosses the
        # imaginary axis (or at a neutral saddle, which confirm() tells apart); smooth through collisions
        return {"hopf": float(np.prod([a + b for i, a in enumerate(lam) for b in lam[i + 1:]]).real),
                "contact": self.gap(u)}

    def confirm(self, u: np.ndarray, J: np.ndarray) -> bool:
        """A Hopf point, not a neutral saddle: a complex pair on the imaginary axis."""
        return any(abs(x.real) < 1e-4 * abs(x) and abs(x.imag) > COMPLEX * abs(x) for x in self.eigenvalues(u))

    def multipliers(self, u: np.ndarray, J: np.ndarray) -> np.ndarray:
        om, _ = self.speed_friction(u[-1])
        return np.exp(self.eigenvalues(u) * 2.0 * math.pi / om)

    def state(self, u: np.ndarray) -> np.ndarray:
        om, _ = self.speed_friction(u[-1])
        x, y = u[:2] * self.R0
        return np.array([x, y, -om * y, om * x])

    def unknowns(self, lam: float, y: np.ndarray) -> np.ndarray:
        return np.r_[np.asarray(y[:2], float) / self.R0, lam]

    def describe(self, u: np.ndarray) -> dict:
        r = float(np.hypot(*u[:2])) * self.R0
        return {"r_max": r, "r_min": r, "fwd1": r, "bwd1": 0.0, "gap": r - self.R0}


def _orbit_measures(R0: float, sx: float, sy: float, k: int, bc: float, bs: float):
    """The features of a revolution's samples (X, Y, shaft angle): r_max, r_min (refined between
    samples by a parabola through the extreme sample and its neighbours), the forward and
    backward 1X amplitudes, and the largest overlap of the stator (the clearance of a bore of k lobes)."""

    def peak(r2: np.ndarray, i: int, sign: float) -> float:
        a, b, c = r2[i - 1], r2[i], r2[(i + 1) % len(r2)]
        den = a - 2 * b + c
        return float(math.sqrt(max(b - 0.125 * (a - c) ** 2 / den, 0.0))) if sign * den < 0 else float(math.sqrt(b))

    def f(x, y, th):
        z = x + 1j * y
        r2 = np.abs(z) ** 2
        d = z - complex(sx, sy)
        if k:
            psi = np.angle(d)
            clear = R0 * (1 + bc * np.cos(k * psi) + bs * np.sin(k * psi))
        else:
            clear = R0
        return np.array([peak(r2, int(np.argmax(r2)), 1.0), peak(r2, int(np.argmin(r2)), -1.0),
                         abs(np.mean(z * np.exp(-1j * th))), abs(np.mean(z * np.exp(1j * th))),
                         float(np.max(np.abs(d) - clear))])

    return f


class Shooting(_Rig):
    """Period-1 responses as fixed points of the once-per-revolution map (any rig)."""

    method = "shooting"
    stability_event = "neimark_sacker"

    def __init__(self, *args):
        super().__init__(*args)
        self.n = 8 if self.m.term("stator_inv_mass") > 0 else 4
        m = self.m
        self._described: dict = {}
        self._measure = _orbit_measures(m.R0, m.term("stator_x"), m.term("stator_y"), int(m.term("bore_order")),
                                        m.term("bore_c"), m.term("bore_s"))

    def revolution(self, lam: float, steps: int | None = None, feats=None) -> Revolution:
        om, mu = self.speed_friction(lam)
        m = self.model(lam)
        h = theory.max_step(m, om, self.solver.steps_per_whirl)
        n = steps or max(int(math.ceil(2 * math.pi / om / h - 1e-9)), self.solver.min_steps_per_period)
        return Revolution(pack(m, om), om, 0.0, h, divergence_radius(m, om), feats, n=n)

    def _residual(self, u: np.ndarray, steps: int | None) -> np.ndarray:
        if u[-1] <= 0.0 and self.param == "omega":
            return np.full(self.n, np.nan)
        y = u[:-1] * self.R0
        return (self.revolution(u[-1], steps)(y) - y) / self.R0

    def residual(self, u: np.ndarray) -> np.ndarray:
        return self._residual(u, None)

    def jacobian(self, u: np.ndarray, G: np.ndarray) -> np.ndarray:
        steps = self.revolution(u[-1]).n  # the parameter's column with the same steps, stretched: smooth
        return self._fd(u, G, lambda ui: self._residual(ui, steps))

    def multipliers(self, u: np.ndarray, J: np.ndarray) -> np.ndarray:
        return np.linalg.eigvals(J[:, :self.n] + np.eye(self.n))

    def tests(self, u: np.ndarray, J: np.ndarray) -> dict[str, float]:
        mu = self.multipliers(u, J)
        # the bialternate product of the map, prod (m_i m_j - 1), i < j: zero where a complex pair crosses
        # the unit circle (or at a neutral saddle, real m_i m_j = 1, which confirm() tells apart)
        return {"neimark_sacker": float(np.prod([a * b - 1.0 for i, a in enumerate(mu) for b in mu[i + 1:]]).real),
                "period_doubling": float(np.prod(mu + 1.0).real),
                "contact": self.gap(u)}

    def confirm(self, u: np.ndarray, J: np.ndarray) -> bool:
        """A Neimark-Sacker point, not a neutral saddle: a complex pair on the unit circle."""
        return any(abs(abs(x) - 1.0) < 1e-4 and abs(x.imag) > COMPLEX * abs(x) for x in self.multipliers(u, J))

    def state(self, u: np.ndarray) -> np.ndarray:
        return u[:-1] * self.R0

    def unknowns(self, lam: float, y: np.ndarray) -> np.ndarray:
        y = np.asarray(y, float)
        if len(y) < self.n:
            y = np.r_[y, np.zeros(self.n - len(y))]
        return np.r_[y[:self.n] / self.R0, lam]

    def describe(self, u: np.ndarray) -> dict:
        key = u.tobytes()
        if key not in self._described:
            if len(self._described) > 64:
                self._described.clear()
            self._described[key] = self._describe(u)
        return self._described[key]

    def _describe(self, u: np.ndarray) -> dict:
        _, f = self.revolution(u[-1], feats=self._measure).run(u[:-1] * self.R0, 1, 0)
        if f is None:
            return {"r_max": math.nan, "r_min": math.nan, "fwd1": math.nan, "bwd1": math.nan, "gap": math.nan}
        return dict(zip(("r_max", "r_min", "fwd1", "bwd1", "gap"), (float(v) for v in f)))


# ---------------------------------------------------------------------------------------
# starts, branches, the table


@dataclass
class Start:
    """Where a branch was started: its parameter, how (``linear`` response or ``simulated`` steady
    state from a start of the map's cell), and what became of it."""

    lam: float
    kind: str
    outcome: str = ""


@dataclass
class BranchResult:
    index: int
    points: list  # continuation Points, in order along the branch
    end: str
    start: Start


@dataclass
class Result:
    problem: _Rig
    branches: list = field(default_factory=list)
    starts: list = field(default_factory=list)
    seconds: float = 0.0


def formulation(m: Model, param: str, fixed: float, bounds, solver: Solver, method: str = "auto") -> _Rig:
    """The problem for the method asked: ``frame`` only where the rig is isotropic."""
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; use one of {', '.join(METHODS)}", key="--method")
    if method == "frame" and not isotropic(m):
        raise InputError("the frame turning with the shaft needs an isotropic rig (no side load, stator offset, "
                         "anisotropic support, mount or bore shape); use --method shooting", key="--method")
    cls = Frame if method == "frame" or (method == "auto" and isotropic(m)) else Shooting
    return cls(m, param, fixed, bounds, solver)


def linear_guess(prob: _Rig, lam: float) -> np.ndarray:
    """The free rotor's synchronous response at the parameter, with a side load's static deflection."""
    om, _ = prob.speed_friction(lam)
    m = prob.model(lam)
    A = theory.linear_response(m, om)
    sx, sy = m.term("force_x") / m.beta, m.term("force_y") / m.term("beta_y")
    return np.array([A.real + sx, A.imag + sy, -om * A.imag, om * A.real])


def simulated_guess(prob: _Rig, lam: float, ic: int, seed: int = 0) -> np.ndarray | None:
    """The state at shaft angle 0 of the steady state a simulation reaches from start ``ic`` of
    the cell, if it repeats itself after a revolution to within PERIODIC_GUESS of R0 (else None:
    not a synchronous response, e.g. backward whirl or partial rub)."""
    om, _ = prob.speed_friction(lam)
    m = prob.model(lam)
    plan = plan_steps(m, om, prob.solver)
    status, _, _, blocks = K.run_steady(pack(m, om), np.ascontiguousarray(initial_state(m, om, ic, seed), float),
                                        plan.settings(m, om))
    if status == K.STATUS_DIVERGED or len(blocks) < 2:
        return None
    a, b = blocks[-2, K.B_PX:K.B_PVY + 1], blocks[-1, K.B_PX:K.B_PVY + 1]
    if np.max(np.abs(b - a)) > PERIODIC_GUESS * m.R0:
        return None
    return b.copy()


def known(prob: _Rig, branches: list, u: np.ndarray) -> bool:
    """Whether the point u lies on a branch already followed: within SAME of its state, linearly
    interpolated at u's parameter between consecutive points."""
    for br in branches:
        for a, b in zip(br.points, br.points[1:]):
            la, lb = a.u[-1], b.u[-1]
            if min(la, lb) - 1e-12 <= u[-1] <= max(la, lb) + 1e-12:
                w = 0.5 if lb == la else (u[-1] - la) / (lb - la)
                if np.max(np.abs(a.u[:-1] + w * (b.u[:-1] - a.u[:-1]) - u[:-1])) < SAME:
                    return True
    return False


def continue_branches(prob: _Rig, *, starts: int = 4, ics: tuple[int, ...] = (0, 2), steps: Steps = Steps(),
                      echo=None, guess=None) -> Result:
    """Every period-1 branch the starts reach: from the linear response at the window's low end,
    (or ``guess``, a state at shaft angle 0), then from the steady states simulated from ``ics`` at
    ``starts`` parameters across the window (each continued both ways), skipping those on a branch
    already followed."""
    import time

    t0 = time.perf_counter()
    res = Result(prob)
    lo, hi = prob.bounds
    seeds = [(lo, "linear", None)]
    inner = np.linspace(lo, hi, starts + 2)[1:-1] if starts > 0 else []
    seeds += [(float(lam), f"simulated (start {ic})", ic) for lam in inner for ic in ics]
    for lam, kind, ic in seeds:
        st = Start(lam, kind)
        res.starts.append(st)
        if ic is None:
            y = linear_guess(prob, lam) if guess is None else np.asarray(guess, float)
        else:
            y = simulated_guess(prob, lam, ic)
        if y is None:
            st.outcome = "not period-1 (no synchronous steady state from this start)"
            continue
        u0 = prob.unknowns(lam, y)
        fwd = first_point(prob, u0, +1.0)
        if isinstance(fwd, str):
            st.outcome = fwd
            continue
        if known(prob, res.branches, fwd.u):
            st.outcome = "on a branch already followed"
            continue
        one = follow(prob, fwd, steps)
        if ic is None:  # the window's low end: one way
            pts, end = one.points, one.end
        else:
            back = first_point(prob, fwd.u, -1.0)
            other = follow(prob, back, steps) if not isinstance(back, str) else None
            pts = (other.points[::-1] if other else []) + one.points[1 if other else 0:]
            end = f"{other.end if other else back}; {one.end}"
        br = BranchResult(len(res.branches), pts, end, st)
        st.outcome = f"branch {br.index}"
        res.branches.append(br)
        if echo:
            echo(br)
    res.seconds = time.perf_counter() - t0
    return res


def _labels(prob: _Rig, pts: list, rows: list[dict]) -> None:
    """Name the contact events by the order of the points (onset: into contact) and fold a turn
    or a stability change at a contact's corner into its contact event."""
    for i, (p, row) in enumerate(zip(pts, rows)):
        if p.event == "contact":
            before = rows[i - 1]["gap"] if i > 0 else -row["gap"]
            after = rows[i + 1]["gap"] if i + 1 < len(rows) else -before
            row["event"] = "contact_onset" if before < after else "contact_loss"
    corners = [i for i, r in enumerate(rows) if r["event"] in ("contact_onset", "contact_loss")]
    for i in corners:  # at the corner itself the Jacobian is that of neither side: the side after it
        j = next((k for k in range(i + 1, len(rows)) if not rows[k]["event"]), None)
        if j is not None:
            for key in ("stable", "multiplier_abs", "multiplier_arg"):
                rows[i][key] = rows[j][key]
    for i, (p, r) in enumerate(zip(pts, rows)):
        if r["event"] in ("fold", prob.stability_event, "period_doubling") and abs(r["gap"]) < KINK * prob.R0:
            near = min(corners, key=lambda j: abs(j - i)) if corners else None
            if near is not None:
                what = ("a turn in " + ("Omega" if prob.param == "omega" else "mu") if r["event"] == "fold"
                        else "a change of stability")
                rows[near]["detail"] = "; ".join(x for x in (rows[near]["detail"], f"{what} at the contact's corner") if x)
                r["event"] = ""
                continue
        if r["event"] == prob.stability_event and not prob.confirm(p.u, p.J):
            r["event"] = ""  # a neutral saddle: two real multipliers (eigenvalues) with product 1 (sum 0)


def rows(res: Result) -> list[dict]:
    """One row per point of every branch, in order (the columns of docs/interfaces.md)."""
    prob = res.problem
    out = []
    for br in res.branches:
        rs = []
        for k, p in enumerate(br.points):
            om, mu = prob.speed_friction(float(p.u[-1]))
            d = p.info or prob.describe(p.u)
            mult = prob.multipliers(p.u, p.J)
            top = mult[int(np.argmax(np.abs(mult)))]
            y = prob.state(p.u)
            rs.append({"branch": br.index, "point": k, "omega": om, "mu": mu, "r_max": d["r_max"], "r_min": d["r_min"],
                       "fwd1": d["fwd1"], "bwd1": d["bwd1"], "gap": d["gap"], "contact": bool(d["gap"] > 0.0),
                       "stable": bool(np.max(np.abs(mult)) < 1.0), "multiplier_abs": float(abs(top)),
                       "multiplier_arg": float(np.angle(top)), "event": p.event, "detail": "",
                       "end": "", "method": prob.method, "x": y[0], "y": y[1], "vx": y[2], "vy": y[3]})
        _labels(prob, br.points, rs)
        if rs:
            rs[-1]["end"] = br.end
        out += rs
    return out


def events(rs: list[dict]) -> list[dict]:
    return [r for r in rs if r["event"]]


COLUMNS = ("branch", "point", "omega", "mu", "r_max", "r_min", "fwd1", "bwd1", "gap", "contact", "stable",
           "multiplier_abs", "multiplier_arg", "event", "detail", "end", "method", "x", "y", "vx", "vy")


def table(results: list[Result], cfg) -> tuple:
    """The branches file: a row per point of every branch of every result (branches numbered
    across them), and its metadata (config, continuation settings, each start and each branch's end).
    With a [rig], the speed in rad/s and rpm and the radius in um as well."""
    import pyarrow as pa

    from .io import versions

    out, starts, ends = [], [], []
    k = 0
    for res in results:
        rs = rows(res)
        renum = {}
        for r in rs:
            r["branch"] = renum.setdefault(r["branch"], k + len(renum))
        for br in res.branches:
            ends.append({"branch": renum.get(br.index, k + br.index), "start": br.start.kind,
                         "start_at": br.start.lam, "points": len(br.points), "end": br.end})
        k += len(res.branches)
        prob = res.problem
        starts += [{"param": prob.param, "fixed": prob.fixed, "at": s.lam, "kind": s.kind, "outcome": s.outcome}
                   for s in res.starts]
        out += rs
    cols = {c: [r[c] for r in out] for c in COLUMNS}
    if cfg.rig is not None:
        w0, e = cfg.rig.omega0, cfg.rig.eccentricity_m
        cols["speed_rad_s"] = [o * w0 for o in cols["omega"]]
        cols["speed_rpm"] = [o * w0 * 30.0 / math.pi for o in cols["omega"]]
        cols["r_max_um"] = [r * e * 1e6 for r in cols["r_max"]]
    tab = pa.table(cols)
    prob = results[0].problem if results else None
    meta = {"kind": "branches", "config": cfg.to_dict(), "versions": versions(),
            "continuation": {"parameter": prob.param if prob else "", "method": prob.method if prob else "",
                             "fixed": [r.problem.fixed for r in results], "window": list(prob.bounds) if prob else [],
                             "scheme": "pseudo-arclength, tangent predictor, Broyden-updated Newton corrector; "
                                       "events by regula falsi in the arclength",
                             "finite_difference": DELTA, "tolerance": TOL, "steps": vars(Steps()),
                             "seconds": sum(r.seconds for r in results)},
            "branches": ends, "starts": starts}
    return tab, meta

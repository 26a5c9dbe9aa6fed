"""Periodic responses by shooting: Newton on the once-per-revolution map of the profile kernel.

At a constant speed the unbalance forcing repeats every revolution, so a synchronous (period-1)
response is a fixed point y* of the map P that integrates one revolution, P(y*) = y*, and its
stability is that of the Floquet multipliers, the eigenvalues of P's Jacobian there. Near y* a
state z is carried by N revolutions to y* + J^N (z - y*): a transient that would take seconds of
simulation to die is settled in a few revolutions of work, exactly to first order in its size.
This is what lets a diagnosis leave out the middle of a long dwell and still start its steady part
from the state the rig had there, and read the model over the revolutions it left out
(:mod:`rubsweep.diagnose.forward`).

Dimensionless, as the kernels are: time tau = omega0 t, lengths in units of e. The state is the
rotor's (X, Y, X', Y'), with a mounted stator's (U, V, U', V') after it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import integrate as K
from .layout import C_THETA, C_X, C_Y, N_COLS_PROFILE, P_INV_MR, STATUS_DIVERGED, settings

NEWTON_ITER = 8  # Newton steps before a fixed point counts as not found
NEWTON_TOL = 1e-6  # |P(y) - y| (of the clearance R0) at which a fixed point is found (1e-4 um in 100 um)
FD_DELTA = 1e-6  # the finite-difference step of the Jacobian columns (of R0, and of Omega R0 for velocities)
MARGINAL = 0.98  # an orbit whose largest multiplier (from Broyden's Jacobian) is past this gets its Jacobian
# at the orbit itself before it is called stable: near a Hopf point a first-order error could call it either
EXACT_J = 2e-4  # ... and so does one that leaves more than this (of R0) of the transient after the cut: Broyden's
# Jacobian carries it to some 10%, which would then be over a tenth of the model floor (2e-4 of the clearance)
CHORD_ITER = 3  # chord steps from a nearby model's Jacobian before the finite differences after all ...
CHORD_TOL = 1e-9  # ... to this |P(y) - y| (of R0): tighter than Newton's, as chord steps converge linearly ...
NEAR_ITER, NEAR_SHRINK = 4, 0.5  # (another model's orbit as the chord: to Newton's tolerance)
CHORD_SHRINK = 0.3  # ... and each cuts it to this share at least, else the model is too far for the chord
GONE_SHARE = 1e-14  # a transient that lam^n leaves under this share of R0 is not carried (its powers skipped)
LINEAR = 0.02  # a transient of at most this share of R0 is carried by the linear map; a larger one is
# integrated until it is this small. Its second-order error, measured in full annular rub over 60
# revolutions: 2e-6 R0 for 4% at 0.59 omega0, 1.8e-5 at 0.67 (slow decay), 1.6e-4 for 12% there


class Revolution:
    """The once-per-revolution map of a packed model ``p`` at dimensionless speed ``om``, started
    at shaft angle ``theta0`` (rad), with at most ``h`` per step (a whole number of steps per
    revolution, so that the map is exactly periodic), or exactly ``n`` steps (a continuation's
    derivative in the speed: the same steps, stretched). ``steps`` counts the kernel steps taken.
    ``feats``: a function of the samples of a revolution (X, Y dimensionless, shaft angle rad) to
    a vector of means over them; the map then also gives it for each revolution it integrates."""

    def __init__(self, p: np.ndarray, om: float, theta0: float, h: float, r_diverge: float, feats=None,
                 n: int | None = None):
        self.p, self.om, self.theta0 = p, float(om), float(theta0)
        self.period = 2.0 * math.pi / self.om
        self.n = int(n) if n else max(1, int(math.ceil(self.period / h - 1e-9)))
        self.h = self.period / self.n * (1.0 + 1e-12)  # n steps exactly, whatever the round-off of n h
        self.r_diverge = r_diverge
        self.dim = 8 if p[P_INV_MR] > 0.0 else 4
        self.feats = feats
        self.steps = 0
        self.orbit = None  # the orbit a carry went by (shooting.carry)
        self._tau1 = np.array([0.0, self.period])
        self._om = np.array([self.om, self.om])
        self._th1 = np.array([self.theta0, self.theta0 + 2.0 * math.pi])
        self._s: dict = {}  # (sampled, revolutions) -> the kernel's settings
        self._buf: dict = {}  # (runs, rows) -> the sample buffer of that many runs side by side

    def run(self, y: np.ndarray, revs: int = 1, first: int | None = None):
        """The state after ``revs`` revolutions from ``y`` (NaN where the run diverged) and, with
        ``feats`` and ``first`` < revs, the mean of the features over revolutions first .. revs-1."""
        sampled = self.feats is not None and first is not None and first < revs
        ends, buf = self._go(np.ascontiguousarray(y, float)[None, :self.dim], revs, sampled)
        if not _finite(ends[0]):
            return ends[0], None
        return ends[0], (self._features(buf[0], max(first, 0) * self.n, self.n * revs) if sampled else None)

    def runs(self, Y: np.ndarray, first: int | None = None):
        """The states after one revolution from each row of ``Y`` (rows of NaN where a run diverged)
        and, with ``feats`` and ``first`` = 0, the features of each revolution (rows; else None):
        a Jacobian's columns, through one buffer (:meth:`_go`)."""
        sampled = self.feats is not None and first == 0
        ends, buf = self._go(Y, 1, sampled)
        if not sampled:
            return ends, None
        fs = [self._features(b, 0, self.n) if _finite(e) else None for b, e in zip(buf, ends)]
        width = next((len(f) for f in fs if f is not None), 0)
        return ends, np.array([f if f is not None else np.full(width, np.nan) for f in fs]).reshape(len(Y), width)

    def _go(self, Y: np.ndarray, revs: int, sampled: bool):
        """Each row of ``Y`` through ``revs`` revolutions: the end states (rows of NaN where a run
        diverged, or wrote fewer samples than a sampled run needs) and the sample buffer, a run's
        samples a row. The kernel is called from here, not from another compiled function: a
        compiled caller carries a copy of it, optimised with its own fast-math arithmetic, and
        which copy ran set the last bits (a Jacobian spread over processes then differed from
        the one computed here, after another map had run in this process)."""
        s, tau, th, buf = self._kernel(sampled, revs, len(Y))
        need = self.n * revs if sampled else 0
        ends = np.empty((len(Y), self.dim))
        for k, y in enumerate(np.ascontiguousarray(Y, float)):
            status, got, y_end, _ = K.run_profile_into(buf[k], self.p, y.copy(), s, tau, self._om, self.theta0, th)
            ends[k] = np.nan if status == STATUS_DIVERGED or got < need else y_end[:self.dim]
        self.steps += self.n * revs * len(Y)
        return ends, buf

    def _features(self, samples: np.ndarray, a: int, b: int) -> np.ndarray:
        """``feats`` of samples a .. b - 1 of a run (read in place where ``feats`` can: ``of_samples``)."""
        if hasattr(self.feats, "of_samples"):
            return self.feats.of_samples(samples, a, b)
        smp = samples[a:b]
        return np.asarray(self.feats(smp[:, C_X], smp[:, C_Y], smp[:, C_THETA]), float)

    def _kernel(self, sampled: bool, revs: int, runs: int):
        """The kernel's settings, times, angles and a sample buffer for ``runs`` runs side by side of
        ``revs`` revolutions each, sampled at every step or only at their ends."""
        key = (sampled, revs)
        if key not in self._s:
            self._s[key] = settings(self.h, 1 if sampled else self.n * revs + 1, self.r_diverge)
        s = self._s[key]
        if revs == 1:
            tau, th = self._tau1, self._th1
        else:
            tau = np.array([0.0, revs * self.period])
            th = np.array([self.theta0, self.theta0 + 2.0 * math.pi * revs])
        rows = int(K.profile_rows(s, tau))
        if (runs, rows) not in self._buf:
            self._buf[(runs, rows)] = np.empty((runs, rows, N_COLS_PROFILE))
        return s, tau, th, self._buf[(runs, rows)]

    def lead_in(self, y: np.ndarray, turn: float) -> np.ndarray:
        """The state at the map's start angle from ``y`` a ``turn`` (rad, under a revolution) before
        it, at the map's speed: the part of a revolution that leads into whole ones (a cut of the
        compared record: its kept samples on either side are not whole revolutions apart)."""
        t = turn / self.om
        n = max(1, int(math.ceil(t / (self.period / self.n) - 1e-9)))  # steps no longer than the map's
        th0 = self.theta0 - turn
        _, _, y_end, _ = K.run_profile(self.p, np.ascontiguousarray(y, float), settings(t / n * (1.0 + 1e-12), n + 1, self.r_diverge),
                                       np.array([0.0, t]), self._om, th0, np.array([th0, self.theta0]))
        self.steps += n
        return y_end[:self.dim]

    def __call__(self, y: np.ndarray, revs: int = 1) -> np.ndarray:
        """The state after ``revs`` revolutions from ``y`` (NaN where the run diverged)."""
        return self.run(y, revs)[0]


@dataclass
class Orbit:
    """A fixed point of the once-per-revolution map: ``state`` at the map's start angle, the map's
    Jacobian there, its Floquet multipliers, whether Newton found it, and (with the map's
    ``feats``) the features over its revolution and their gradient in the state."""

    state: np.ndarray
    jacobian: np.ndarray
    multipliers: np.ndarray
    found: bool
    iterations: int
    features: np.ndarray | None = None
    gradient: np.ndarray | None = None
    image: np.ndarray | None = None  # P(state), within NEWTON_TOL of it

    @property
    def stable(self) -> bool:
        return self.found and float(np.max(np.abs(self.multipliers))) < 1.0


def _scales(P: Revolution, R0: float) -> np.ndarray:
    """The finite-difference steps of the state's components: positions by R0, velocities by Omega R0."""
    pos, vel = FD_DELTA * R0, FD_DELTA * R0 * max(P.om, 0.1)
    return np.array([pos, pos, vel, vel, pos, pos, vel, vel][:P.dim])


def jacobian(P: Revolution, y: np.ndarray, Py: np.ndarray, R0: float, fy: np.ndarray | None = None):
    """The map's Jacobian at ``y`` (whose image is ``Py``) by forward differences, and with the
    features ``fy`` of y's revolution their gradient (else None)."""
    d = _scales(P, R0)
    ends, fs = P.runs(y[None, :] + np.diag(d), 0 if fy is not None else None)
    J = ((ends - Py[None, :]) / d[:, None]).T
    if fy is None:
        return J, None
    if fs.shape[1] != len(fy):  # every run diverged
        fs = np.full((P.dim, len(fy)), np.nan)
    return J, ((fs - fy[None, :]) / d[:, None]).T


def at_orbit(P: Revolution, orbit: Orbit, R0: float) -> Orbit:
    """The orbit with its Jacobian (and the features' gradient) by finite differences at the orbit
    itself: its multipliers exact to the finite differences, not to first order."""
    J, grad = jacobian(P, orbit.state, orbit.image, R0, orbit.features)
    return Orbit(orbit.state, J, multipliers(J), True, orbit.iterations, orbit.features,
                 grad if grad is not None else orbit.gradient, orbit.image)


def periodic_orbit(P: Revolution, guess: np.ndarray, R0: float, exact: bool = False, chord=None,
                   near: bool = False) -> Orbit:
    """The period-1 response near ``guess``: Newton on G(y) = P(y) - y = 0, its Jacobian by
    finite differences once, at the guess, and then kept up to date by Broyden's update (each new
    one would cost dim more revolutions; the guess is near the orbit, where it changes little).
    The multipliers are those of that Jacobian: exact where the map is linear (off contact), and to
    first order in the distance from guess to orbit in contact. With the map's ``feats``, every
    revolution is sampled: the orbit's features are those of its own revolution, their gradient
    that at the guess. ``exact``: the Jacobian at the found orbit (:func:`at_orbit`). Not found
    where Newton does not converge to NEWTON_TOL R0 in NEWTON_ITER steps, or the run diverges.

    ``chord``: the (Jacobian, features' gradient) of a nearby model's orbit (the point a
    finite-difference Jacobian of a fit is taken about, a parameter's step away): Newton's matrix
    is that one, Broyden-updated, for CHORD_ITER steps to CHORD_TOL (one or two runs instead of a
    Jacobian's dim), and the finite differences are taken only where that does not converge."""
    want = 0 if P.feats is not None else None
    y = np.asarray(guess, float)[:P.dim].copy()
    chorded = chord is not None and chord[0].shape == (P.dim, P.dim)
    # with a chord, Newton steps from the guess (every one of a long recording's carries did) and
    # the features are read from the last run: the guess's own revolution is run without its
    # samples (its end is the same to the last bit) and sampled again only where they are needed
    Py, fy = P.run(y, 1, None if chorded else want)
    if chorded:
        tol, steps, shrink = (NEWTON_TOL, NEAR_ITER, NEAR_SHRINK) if near else (CHORD_TOL, CHORD_ITER, CHORD_SHRINK)
        found, yc, Pyc, fyc, J, it = _broyden(P, y, Py, fy, chord[0], tol * R0, steps, want, shrink)
        if found:
            if fyc is None and want is not None:  # found at the guess itself: its revolution's features
                fyc = P.run(y, 1, want)[1]
            return Orbit(yc, J, multipliers(J), True, it, fyc, chord[1], Pyc)
        # (not converging: the finite differences from the guess, as without a chord)
        if want is not None:
            Py, fy = P.run(y, 1, want)
    Jp, grad = jacobian(P, y, Py, R0, fy)
    found, y, Py, fy, J, it = _broyden(P, y, Py, fy, Jp, NEWTON_TOL * R0, NEWTON_ITER - 1, want)
    if found:
        orbit = Orbit(y, J, multipliers(J), True, it + 1, fy, grad, Py)
        return at_orbit(P, orbit, R0) if exact else orbit
    return Orbit(y, J, multipliers(J) if np.all(np.isfinite(J)) else np.full(P.dim, np.nan), False, NEWTON_ITER)


def _broyden(P: Revolution, y, Py, fy, J, tol: float, steps: int, want, shrink: float = math.inf):
    """Newton on P(y) - y = 0 from y (image Py, features fy) with the map's Jacobian J, kept up to
    date by Broyden's update, at most ``steps`` steps: (found within ``tol``, y, P(y), its
    features, the Jacobian, the steps taken); given up where a step leaves more than ``shrink``
    of the residual before it. The features are read once, from the samples of the last run.
    (Its arithmetic is compiled, :func:`_newton_step` and :func:`_broyden_update`, the runs are
    the kernel called from here: a dwell's carry had spent two thirds of its time in numpy's
    calls on 4-vectors.)"""
    sampled = P.feats is not None and want is not None
    G = J - np.eye(P.dim)
    F = Py - y
    found, it, ran, buf = False, steps, 0, None
    for i in range(steps + 1):
        try:
            code, dy = _newton_step(G, F, tol, i == steps)
        except np.linalg.LinAlgError:  # a singular Newton matrix
            break
        if code == 1:
            found, it = True, i
            break
        if code == 2:  # not finite, or no steps left
            break
        y = y + dy
        ends, buf = P._go(y[None, :], 1, sampled)
        Py, ran = ends[0], ran + 1
        F_new = Py - y
        ok, G = _broyden_update(G, F, F_new, dy, shrink)
        if not ok:
            break
        F = F_new
    if ran:
        fy = P._features(buf[0], 0, P.n) if sampled and _finite(Py) else None
    return found, y, Py, fy, G + np.eye(P.dim), it


@njit(cache=True)
def _finite(v: np.ndarray) -> bool:
    """Every element of ``v`` finite."""
    for x in v.ravel():
        if not math.isfinite(x):
            return False
    return True


@njit(cache=True)
def _max_abs(v: np.ndarray) -> float:
    """max |v| (NaN where any is: as numpy's), without numpy's calls on a few numbers."""
    out = 0.0
    for x in v.ravel():
        a = abs(x)
        if a != a:
            return math.nan
        if a > out:
            out = a
    return out


@njit(cache=True)
def _newton_step(G: np.ndarray, F: np.ndarray, tol: float, last: bool):
    """Newton's step on the residual F with the matrix G (= J - I): (0, -G^-1 F); (1, F) where
    max |F| is under ``tol`` already; (2, F) where F or G is not finite, or ``last`` (no step left)."""
    if not (_finite(F) and _finite(G)):
        return 2, F
    if _max_abs(F) < tol:
        return 1, F
    if last:
        return 2, F
    return 0, -np.linalg.solve(G, F)


@njit(cache=True)
def _broyden_update(G: np.ndarray, F: np.ndarray, F_new: np.ndarray, dy: np.ndarray, shrink: float):
    """Broyden's update of G after the step dy took the residual from F to F_new (G dy = F_new - F,
    as G dy = -F): (whether max |F_new| is at most ``shrink`` of max |F|, the updated G); G unchanged
    where it is not."""
    if _max_abs(F_new) > shrink * _max_abs(F):
        return False, G
    dd = 0.0
    for k in range(len(dy)):
        dd += dy[k] * dy[k]
    out = G.copy()
    for a in range(G.shape[0]):
        for b in range(G.shape[1]):
            out[a, b] += F_new[a] * dy[b] / dd
    return True, out


@njit(cache=True)
def multipliers(J: np.ndarray) -> np.ndarray:
    """The eigenvalues of a map's Jacobian ``J`` (complex): its Floquet multipliers."""
    return np.linalg.eigvals(J.astype(np.complex128))


@njit(cache=True)
def _power(J: np.ndarray, n: int) -> np.ndarray:
    """J^n (n >= 0) by repeated squaring."""
    out, b = np.eye(J.shape[0]), J.copy()
    while n > 0:
        if n & 1:
            out = out @ b
        b = b @ b
        n >>= 1
    return out


@njit(cache=True)
def _geometric_mean(J: np.ndarray, a: int, b: int) -> np.ndarray:
    """(J^a + J^(a+1) + ... + J^(b-1)) / (b - a), for J with no eigenvalue at 1: (I - J)^-1 (J^a - J^b)."""
    return np.linalg.solve(np.eye(J.shape[0]) - J, _power(J, a) - _power(J, b)) / (b - a)


def carry(P: Revolution, z: np.ndarray, revs: int, R0: float, first: int | None = None, chord=None,
          settle: int | None = None, step: bool = True):
    """The state ``revs`` revolutions after ``z``, how it was found, and (with the map's ``feats``
    and ``first`` < revs) the features' mean over revolutions first .. revs-1, as the whole dwell
    would have given them (else None). "linear": y* + J^revs (z - y*) about the period-1 orbit,
    while the transient is under LINEAR R0 (integrating the revolutions it takes to get there,
    where it decays); the features f(y*) + G (mean of J^r) (z - y*), G their gradient: exact to
    first order in the transient, like the state. An unstable orbit (past a Hopf point) is carried
    the same way while its transient, growing, stays under LINEAR R0. "integrated": every
    revolution, where no orbit is found near z or its transient does not stay small, the map
    itself as the dwell would have run, the features from its samples. ``chord``: a nearby model's
    orbit's (Jacobian, gradient) for Newton (:func:`periodic_orbit`). ``step``: that model is a
    parameter's step away (a fit's Jacobian column), and its features' gradient stands for this
    one's; else (another start of a fit) the gradient is taken at the orbit wherever the
    window's features read it (but where what is left of the transient there is under NEWTON_TOL
    R0). The orbit gone by is left in ``P.orbit`` (None: none).

    ``settle`` (revolutions): where no orbit is found near z, the map is integrated this many
    revolutions (the time a recording's transient is given to settle) and the orbit looked for
    again; carried by it if found, else "stationary": the motion, of a regime without a period-1
    orbit there, is taken to go on as it is over the rest (not integrated: over a dwell of
    seconds that cost as much as the whole recording, for models the recording, settled and
    synchronous there, already rules out). ``settle`` = 0: taken so at once."""
    z = np.asarray(z, float)[:P.dim]
    P.orbit = None
    if revs <= 0:
        return z, "linear", None
    want = P.feats is not None and first is not None and first < revs
    first = first if want else None

    def integrated():
        y_end, f = P.run(z, revs, first)
        return y_end, "integrated", f

    orbit = periodic_orbit(P, z, R0, chord=chord, near=not step)
    if not orbit.found:
        if settle == 0:  # (none after settling either) a motion of another regime, going on as it is
            return z, "stationary", None
        if settle is None or revs <= 2 * settle:
            return integrated()
        z1, f1 = P.run(z, settle, first if want and first < settle else None)
        if not _finite(z1):
            return z1, "integrated", None
        y, how, f2 = carry(P, z1, revs - settle, R0, max(first - settle, 0) if want else None, settle=0)
        if f1 is None or f2 is None:
            return y, how, f2
        n1, n2 = settle - first, revs - settle
        return y, how, (n1 * f1 + n2 * f2) / (n1 + n2)
    d = z - orbit.state
    size = _max_abs(d[:2])
    lam = _max_abs(orbit.multipliers)
    # the Jacobian at the orbit itself (also after chord steps: the decay over the cut depends on the
    # model, and where it matters, a nearby model's Jacobian would lose that derivative)
    exact = lam > MARGINAL or lam**revs * size > EXACT_J * R0
    if exact:
        orbit = at_orbit(P, orbit, R0)
        lam = _max_abs(orbit.multipliers)
    P.orbit = orbit
    k, f_int = 0, None
    if lam >= 1.0:
        # past a Hopf point the transient grows, slowly near it: linear while it stays small (a
        # settled recording there holds still for seconds), integrated where it would not
        if size * lam**revs > LINEAR * R0:
            return integrated()
    elif size > LINEAR * R0:  # integrate the revolutions the transient needs to shrink under LINEAR R0
        k = int(math.ceil(math.log(LINEAR * R0 / size) / math.log(lam))) if lam > 0 else 1
        if k >= revs:
            return integrated()
        z, f_int = P.run(z, k, first if want and first < k else None)
        d = z - orbit.state
    size = _max_abs(d)

    def under(n: int, share: float) -> bool:  # the transient after n more revolutions under share R0 (spectral radius lam)
        return lam < 1.0 and n * math.log(max(lam, 1e-300)) + math.log(max(size, 1e-300) / R0) < math.log(share)

    def gone(n: int) -> bool:  # ... nothing
        return under(n, GONE_SHARE)

    # the window reads the features' gradient: this model's own, unless what is left of the
    # transient when the window starts is under Newton's tolerance, below which the orbit itself
    # is not known (another model's gradient errs there by less than the term it weighs)
    if want and chord is not None and not step and not exact and not under(max(first, k) - k, NEWTON_TOL):
        orbit = P.orbit = at_orbit(P, orbit, R0)
        lam = _max_abs(orbit.multipliers)

    carried = orbit.state if gone(revs - k) else orbit.state + _power(orbit.jacobian, revs - k) @ d
    if not want or orbit.features is None or orbit.gradient is None or not _finite(orbit.gradient):
        return carried, "linear", None
    a = max(first, k)  # the revolutions of the window carried linearly: a .. revs-1
    f_lin = orbit.features if gone(a - k) else orbit.features + orbit.gradient @ (
        _geometric_mean(orbit.jacobian, a - k, revs - k) @ d)
    if f_int is None:
        return carried, "linear", f_lin
    n_int, n_lin = k - max(first, 0), revs - a
    return carried, "linear", (n_int * f_int + n_lin * f_lin) / (n_int + n_lin)

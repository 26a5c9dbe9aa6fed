"""Which candidates can still win, found before any is fitted in full.

A full fit of a candidate costs some hundreds of simulations through the recording (its grid of
starts on each stage of plateaus, least squares from the best ones, a Jacobian of a dozen
simulations per iteration), and most candidates explain nothing of a given recording. The screen
costs a few dozen simulations per candidate, the cost of one stage's starts:

1. each start of the candidate's own grid (:meth:`~rubsweep.effects.Effect.starts`, with its
   estimate read off the recording) is simulated once, added to the model it extends (the
   nominal fit, or the best single for a second effect), at that model's calibration, mu and
   phase, and at the calibration that model bent to imitate the effect set back;
2. each start's cost is recalibrated to first order, without a simulation: the linearised refit
   of the extended model's own coordinates (calibration, mu, phase, its effects) about its
   optimum, from the Jacobian its fit ended with;
3. from the best start so recalibrated, one Gauss-Newton step in every coordinate (the added
   effect's own Jacobian columns by forward differences), simulated.

Two costs come out. ``achieved`` is that of a model the screen simulated: a fit from there ends
no higher, so the gain it gives is one the full fit reaches at least (to its basin). ``predicted``
is what the linearised step promised: optimistic where the cost curves up, as it does away from
the start. :func:`survivors` keeps for a full fit every candidate that can still win or come
close: the SCREEN_MIN best by predicted gain, and every one whose achieved gain reaches SCREEN_SHARE
of the best achieved one (and SCREEN_FLOOR).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..catalogue import lookup, slow
from .candidates import unbent
from .costs import counted
from .fit import forward_columns, scaled

SCREEN_MIN = 2  # candidates always fitted in full: the best by the screen's predicted gain
SCREEN_SHARE = 0.2  # ... and every one whose achieved gain reaches this share of the best achieved gain
# what a full fit has cost over its screen (seconds), for the ETA a diagnosis shows: the median
# over the held-out blind seed 10's 29 full fits, which spread from 5 to 90 times their screen
FIT_OVER_SCREEN = 16.0
SCREEN_FLOOR = 6.0  # ... and this much chi^2 (BIC_SIGNIFICANT: a smaller gain could never name the effect)
# an evaluation of a slow model (the mounted stator's small step) against one of the rotor alone: 161k
# kernel steps against 62k on the bench's long recording (the stator mount's and the side load's screens)
SLOW_EVALUATION = 2.5


@dataclass
class Screened:
    """A candidate as the screen saw it: the model (``effects``, the added one last), the cost
    at the best point simulated, the cost the linearised step promised, and what it cost."""

    effects: tuple[str, ...]
    achieved: float
    predicted: float
    starts: int
    base_cost: float = math.nan  # the cost of the model it extends, when it was screened
    evaluations: int = 0
    kernel_steps: int = 0
    seconds: float = 0.0
    fitted: bool = False
    error: str | None = None

    @property
    def name(self) -> str:
        return "+".join(self.effects)

    def gains(self) -> tuple[float, float]:
        """(achieved, predicted) drop of the cost from the model it extends (>= 0)."""
        return max(self.base_cost - self.achieved, 0.0), max(self.base_cost - self.predicted, 0.0)

    def to_dict(self) -> dict:
        a, p = self.gains()
        out = {"effect": self.name, "achieved_gain": a, "predicted_gain": p, "fitted": self.fitted,
               "starts": self.starts, "evaluations": self.evaluations, "seconds": self.seconds}
        if self.error:
            out["error"] = self.error
        return out


def _starts(base, effect, ctx) -> list[dict]:
    """The added effect's grid and estimate, at the base model's coordinates, and at them with the
    calibration the base model bent to imitate the effect set back to the config's."""
    own = [c.name for c in effect.coordinates(ctx)]
    grid = list(effect.starts(ctx))
    est = effect.estimate(ctx)
    if est is not None:
        grid = [tuple(est)] + grid
    bases = [dict(base.values)] + [b for b in [unbent(base.values, effect)] if b is not None]
    out = []
    for b in bases:
        for g in grid:
            s = dict(b)
            if effect.owns_mu:
                s.pop("mu", None)
            s.update({f"{effect.name}.{c}": float(g[i]) for i, c in enumerate(own)})
            out.append(s)
    return out


def screen(d, base, added: str, nominal) -> Screened:
    """The screen of the model ``base`` (a Fit with its solution) with the effect ``added``."""
    names = tuple(base.effects) + (added,)
    effects = tuple(lookup(n) for n in names)
    ctx = d.context(nominal)
    starts = _starts(base, lookup(added), ctx)
    prob = d.problem(effects, ctx, starts)
    fun, lo, hi, scale = scaled(prob)
    sol = base.solution
    cols = [sol.names.index(n) for n in prob.names if n in sol.names]
    J0 = sol.jac[:, cols]
    at = [i for i, n in enumerate(prob.names) if n in sol.names]  # J0's columns among the problem's coordinates
    new = [i for i, n in enumerate(prob.names) if n not in sol.names]  # the added effect's own

    def u_of(s):
        return np.clip(np.array([s[n] for n in prob.names], float), lo, hi) / scale

    def cost(r):
        return float(r @ r) if np.all(np.isfinite(r)) else math.inf

    us = [u_of(s) for s in starts]
    rs = [fun(us[0])] if us else []
    best = (math.inf, None, None)
    achieved = base.cost
    # all after the first start from its periodic orbits: the other starts, the added columns, the step
    with d.sim.near():
        rs += [fun(u) for u in us[1:]]
        for u, r in zip(us, rs):
            raw = cost(r)
            achieved = min(achieved, raw)
            if not math.isfinite(raw):
                continue
            step, *_ = np.linalg.lstsq(J0, -r, rcond=None)
            lin = cost(r + J0 @ step)
            if lin < best[0]:
                best = (lin, u, r)
        predicted = min(best[0], achieved)
        if best[1] is not None and new:
            _, u, r = best
            J = np.column_stack([J0, forward_columns(fun, u, r, new, hi / scale)])
            step, *_ = np.linalg.lstsq(J, -r, rcond=None)
            if np.all(np.isfinite(step)):
                predicted = min(predicted, cost(r + J @ step))
                du = np.zeros(len(u))
                du[at] = step[:len(at)]
                du[new] = step[len(at):]
                achieved = min(achieved, cost(fun(np.clip(u + du, lo / scale, hi / scale))))
    return Screened(names, achieved, min(predicted, achieved), len(starts), base.cost)


def _screen(d, base, added, nominal) -> Screened:
    """One screen (run on a worker), with its evaluations and kernel steps; a failure is reported."""
    t0 = time.perf_counter()
    try:
        s, evals, steps = counted(d.sim, screen, d, base, added, nominal)
    except Exception as exc:  # a candidate the screen cannot simulate is fitted in full, not dropped
        s, evals, steps = Screened(tuple(base.effects) + (added,), math.inf, -math.inf, 0, base.cost,
                                   error=f"{type(exc).__name__}: {exc}"), 0, 0
    s.evaluations, s.kernel_steps, s.seconds = evals, steps, time.perf_counter() - t0
    return s


def expected_cost(base, added: str, ctx) -> float:
    """What the screen of ``base`` with ``added`` costs, in evaluations of the rotor alone: one a
    start, one a Jacobian column of the added effect, one for the step; SLOW_EVALUATION each
    where the model is slow to simulate (:func:`~rubsweep.catalogue.slow`)."""
    effect = lookup(added)
    n = len(_starts(base, effect, ctx)) + len(effect.coordinates(ctx)) + 1
    return n * (SLOW_EVALUATION if slow(tuple(base.effects) + (added,)) else 1.0)


def screen_all(d, tasks: list[tuple], nominal, jobs: int) -> list[Screened]:
    """The screens of ``tasks`` ((base fit, added effect) pairs), side by side on ``jobs``
    processes, in their order. The costliest are dispatched first, so that no process idles at
    the end while another runs a long one (Stribeck's grid of 104 starts dispatched after the
    mounted stator's: the bench's long recording's screens took 1.6 s on two processes where the
    costliest alone takes 1.2)."""
    from joblib import Parallel, delayed

    ctx = d.context(nominal)
    cost = [expected_cost(base, added, ctx) for base, added in tasks]
    order = sorted(range(len(tasks)), key=lambda i: -cost[i])
    done = Parallel(n_jobs=jobs)(delayed(_screen)(d, *tasks[i], nominal) for i in order)
    out = [None] * len(tasks)
    for i, s in zip(order, done):
        out[i] = s
    return out


def survivors(screens: list[Screened], keep_min: int = SCREEN_MIN, share: float = SCREEN_SHARE,
              floor: float = SCREEN_FLOOR) -> list[Screened]:
    """The screened candidates that can still win or come close (marked ``fitted``): the
    ``keep_min`` best by predicted gain, and every one whose achieved gain reaches ``share`` of
    the best achieved gain and ``floor`` (a smaller gain is no evidence of anything); a screen
    that failed always. (A predicted gain is not compared across candidates beyond the ranking:
    far from the recording, where the nominal model misses by 10^5 chi^2 and more, the linearised
    step promises most of that to every candidate, and a clipped probe's promise was twice what
    its screen achieved, a Stribeck law's 10^5 times, blind seed 11.)"""
    ok = [s for s in screens if not s.error]
    ranked = sorted(ok, key=lambda s: -s.gains()[1])
    bar = gain_bar(ok, share, floor)
    keep = [s for s in screens if s.error] + [s for i, s in enumerate(ranked) if i < keep_min or s.gains()[0] >= bar]
    for s in keep:
        s.fitted = True
    return keep


def gain_bar(screens: list[Screened], share: float = SCREEN_SHARE, floor: float = SCREEN_FLOOR) -> float:
    """The gain a candidate must reach to be fitted for it: ``share`` of the best gain any of
    ``screens`` achieved, and ``floor``."""
    return max(share * max((s.gains()[0] for s in screens), default=0.0), floor)


def promising(screens: list[Screened], floor: float = SCREEN_FLOOR) -> list[Screened]:
    """The screens whose linearised step promised a gain of ``floor`` or more, and those that
    failed: the candidates worth a full fit where nothing fitted reaches the noise
    (diagnose._pairs). One promised less could not be named on the gain it would bring, and
    the promise is the optimistic bound of the two."""
    return [s for s in screens if s.error is not None or s.gains()[1] >= floor]


def _singles(screens: list[Screened]) -> list[Screened]:
    """The screens of one effect added to the nominal fit that ran without error."""
    return [s for s in screens if len(s.effects) == 1 and not s.error]


def strongest(rest: list[str], screens: list[Screened]) -> list[str]:
    """The candidate of ``rest`` whose screen achieved the largest gain (at least SCREEN_FLOOR),
    as a list (empty: none). A simulated gain is one its full fit reaches at least, where a
    promise is only a linearised step's; so it is fitted beside the most promising single even
    once that one reaches the noise (diagnose._singles). Held-out wide seed 130 case 6, a 336 Ns/m
    contact damping on a 4 kg rig: a stator mount promised 1,254 and achieved nothing, the contact
    damping achieved 489; the mount, fitted first, reached the noise as a 1 kg stator on 1.4e6
    N/m, and the contact damping was left out and the mount named. Over 228 stored study cases
    the strongest screen was left unfitted in 20, all right but this one."""
    best = max((s for s in _singles(screens) if s.effects[0] in rest), key=lambda s: s.gains()[0], default=None)
    return [best.effects[0]] if best is not None and best.gains()[0] >= SCREEN_FLOOR else []


def promised(rest: list[str], screens: list[Screened]) -> list[str]:
    """The candidates of ``rest`` the screen promised much and left out all the same: a predicted
    gain of the single effects' :func:`gain_bar`, ranked below the SCREEN_MIN that promised most.
    Before a pair is named over the best single, each is fitted: one effect that explains the
    recording as well is named over two (held-out blind seed 53 case 5: a light, stiff stator
    mount promised 506 from its screen's one linearised step, ranked third and was never fitted; a
    Stribeck law, alone at reduced chi^2 1.64, asked for a second effect, and with a contact
    damping was named at 1.16; fitted in full, the mount reaches 1.04, gaining 2,270). The promise
    is a loose bound (diagnose._could_beat asks a screen's predicted cost to come within reach of
    a model's, and the mount's stood at 1,792 against the pair's 31), so it is not a reason to
    leave such a single out beside a pair."""
    singles = _singles(screens)
    bar = gain_bar(singles)
    promise = {s.effects[0]: s for s in singles}
    return [e for e in rest if e in promise and promise[e].gains()[1] >= bar]


def screened(report: dict) -> tuple[list[dict], list[dict], dict | None]:
    """The screen of a report's single effects (its ``to_dict()``): those fitted in full, those
    left out, and the one that gained most in the screen (None: nothing was screened)."""
    singles = [s for s in report.get("screen", []) if "+" not in s["effect"]]
    best = max(singles, key=lambda s: s["achieved_gain"]) if singles else None
    return [s for s in singles if s["fitted"]], [s for s in singles if not s["fitted"]], best

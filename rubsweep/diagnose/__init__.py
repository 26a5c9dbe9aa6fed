"""Where a recording and the model differ, which physics the model left out, and how much better
the fit gets with it (``rubsweep diagnose``).

1. The nominal model (the config's ``[rig]``) is simulated through the recording's own speed
   history, started from the state the recording shows (:mod:`.forward`), and both are reduced
   to the same features on every constant-speed plateau (or speed window of a run-up), each
   residual divided by its uncertainty (:mod:`.features`).
2. Calibration before explanation: every model fits the rig's uncertain quantities with their
   priors (:mod:`rubsweep.calibration`), mu and the unbalance phase. The calibrated nominal model
   comes first; its largest residuals are the ``mismatch`` list.
3. Each effect of the catalogue is screened (:mod:`.screen`) and those that can still win are
   added and fitted (:mod:`.candidates`, through the generic fitter :mod:`.fit`), starting from
   the calibrated nominal fit among its starts, so that it never ends above the model it
   contains. A second effect is added (forward selection) where one is not enough, only when the
   best single effect does not reach the noise or reaches it only in the tail of the test (beyond
   STRAINED_SIGMAS): every other effect is screened beside the best one, and the pairs of the
   next best beside each other, and the pairs that can still win are fitted (:func:`_pairs`).
   Models are ranked by BIC gain; an effect is named on strong evidence
   (BIC_SIGNIFICANT), a second one only on strong evidence over the first.
4. Adequacy: the verdict's model must reach the noise (chi^2 within ADEQUATE_SIGMAS of its degrees
   of freedom). The verdict is ``none`` when the calibrated nominal model does, the effect(s) when
   they do, and ``unexplained`` when no model does, with where the remaining mismatch sits.
5. The report (:mod:`.report`) is plain data with ``to_dict()``.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from ..calibration import NAMES, QUANTITIES
from ..config import Config
from ..catalogue import lookup, slow
from ..effects import CATALOGUE
from ..errors import InputError
from .candidates import ADEQUATE_SIGMAS, CAL, CHANGE_MIN, SIGNIFICANT, Diagnosis, Fit, under
from .features import FEATURES, FeatureTable, Plateau, noise_sigma, plateaus  # noqa: F401
from .costs import Costs, charge, counted
from .report import Figures, Orbit, Report, cost_by_feature, mismatch
from .spread import spreading

BIC_SIGNIFICANT = 6.0  # "strong" evidence (Kass & Raftery): a 1-parameter effect needs chi^2 down by 6 + ln n
AMBIGUOUS = BIC_SIGNIFICANT  # an adequate candidate this close (BIC) to the verdict is not excluded by strong evidence
PAIR_TOP = 3  # pairs are built from the best singles
RIPPLE_TOP = 2  # where no fitted single reaches the noise well, the best ones are polished across the ripple
RIPPLE_GAIN = 1.0  # ... those at least this far (chi^2) below the nominal fit
RIPPLE_REACH = 10.0  # ... and within this reduced chi^2 (the ripple fixes had started at 1.9-2.9, and at 7.0: blind 62 case 6)
PAIR_KEEP = 1  # beside the best single: the second effects fitted in full whatever they achieved in the screen (by promise)
STRAINED_SIGMAS = 2.0  # a best single beyond this many sigma of the noise chi^2 is tried with a second effect
REFIT_BELOW = 2.0  # a pair this far (chi^2) below a single it contains: the single is refitted from the pair
FIT_ERROR = 10.0  # a model this far (BIC) above the nominal model it contains is a fitter failure
# a verified library term that does not reach the noise is still `discovered` (labelled not adequate)
# where it leaves at most this share of the excess chi^2 (chi^2 - dof) of the best catalogue model,
# with strong evidence (BIC) over it: "far better than any catalogue effect" (a recording so
# sensitive to the term, a bow of a thousand sigmas, that no fit reaches its exact basin)
FAR_BETTER = 0.01
CANDIDATES = tuple(CATALOGUE)
ORBIT_PLATEAUS = 3  # orbits drawn: the worst-fitting plateaus of the nominal model
ORBIT_SAMPLES = 3000
ADEQUACY_TEST = (f"chi^2 <= dof + {ADEQUATE_SIGMAS:g} sqrt(2 dof), dof = noise_chi2 (n - k) / n (k fitted coordinates, n compared residuals): the "
                 f"residuals are within {ADEQUATE_SIGMAS:g} sigma of what noise alone gives; noise_chi2 is measured by "
                 "adding two independent noise realisations of the recording's level to the model's own simulation")


def _fit(d: Diagnosis, names: tuple[str, ...], nominal: Fit, parts: list[Fit], grid: bool = True,
         beat: float | None = None, only_parts: bool = False, wide: bool = False,
         held: frozenset = frozenset()) -> tuple[Fit, float]:
    """One candidate's fit (a candidate that cannot be fitted is reported, not fatal), its seconds,
    evaluations and kernel steps."""
    t0 = time.perf_counter()
    try:
        fit, evals, steps = counted(d.sim, d.candidate, names, nominal, parts, grid, beat, only_parts, wide, held)
        fit.parts = tuple(p.effects for p in parts)
    except InputError:
        raise
    except Exception as exc:
        fit, evals, steps = Fit(names, mu=nominal.mu, dphase=nominal.dphase, error=f"{type(exc).__name__}: {exc}"), 0, 0
    return fit, time.perf_counter() - t0, evals, steps


def _fit_all(d, jobs, tasks, nominal, progress, costs: Costs, grid: bool = True, beat=None,
             only_parts=frozenset(), wide: bool = False, held=None) -> list[Fit]:
    """The fits of ``tasks`` ((effects, parts) pairs) side by side on ``jobs`` processes, their costs
    added to ``costs`` under its current stage. ``beat``: the cost each must come near to matter
    (a number, or effects -> number; :data:`.fit.STUCK_EVALS`); ``only_parts``: the effects whose
    fits start from their parts alone; ``wide``: each end polished across the ripple; ``held``:
    effects -> the calibration coordinates its fit holds at the config's (:meth:`.Diagnosis.candidate`)."""
    bar = beat.get if isinstance(beat, dict) else (lambda names: beat)
    held = held or {}
    from joblib import Parallel, delayed

    tasks = sorted(tasks, key=lambda t: not slow(t[0]))  # the slowest first
    t0 = time.perf_counter()
    if len(tasks) == 1 and jobs > 1:
        # one fit: here, its starts and Jacobian columns spread over the processes (diagnose.spread),
        # rather than on one worker while the others wait
        (names, parts), = tasks
        with spreading(jobs):
            done = [_fit(d, names, nominal, parts, grid, bar(names), names in only_parts, wide,
                         held.get(names, frozenset()))]
    else:
        done = Parallel(n_jobs=jobs, return_as="generator_unordered")(delayed(_fit)(d, names, nominal, parts, grid,
                                                                                    bar(names), names in only_parts, wide,
                                                                                    held.get(names, frozenset()))
                                                                       for names, parts in tasks)
    fits = []
    for fit, sec, evals, steps in done:
        if progress:
            progress(fit.name)
        fits.append(fit)
        costs.add(fit.name, sec, evals, steps)
        charge(d.sim, evals, steps)  # this simulator counts everything, wherever the fit ran
    costs.wall(costs.stage, time.perf_counter() - t0)  # side by side: less than the fits' seconds
    order = [t[0] for t in tasks]
    return sorted(fits, key=lambda f: order.index(f.effects))  # the finishing order is not repeatable


def _fit_until_adequate(d, jobs, tasks, nominal, progress, costs: Costs,
                        best: float = math.inf) -> tuple[list[Fit], list]:
    """The fits of ``tasks`` (in order of promise, the most promising first) in rounds, until a
    round brings a model that reaches the noise: the fits, and the tasks left. The first round has
    one fit per process, each next one twice the last (so that where nothing reaches the noise, the
    rounds cost little more than one: the processes idle only at each round's end).

    The fallbacks' order. Where nothing the screen chose reaches the noise, the screen's ranking
    was wrong for this recording, but it is still the best guess of where the truth is: the right
    pair of blind seed 21 case 11 came first in promise of the seven it had left, and every one was
    fitted (58 s) where a round of two had found it.

    ``best``: the cost of the best model fitted before (here it has not reached the noise). A
    fit's run stuck far above the best model so far is abandoned (:data:`.fit.STUCK_EVALS`): such
    a model cannot reach the noise from there."""
    fits, i, step = [], 0, max(jobs, 1)
    while i < len(tasks):
        best = min([best] + [f.cost for f in fits if not f.error])
        fits += _fit_all(d, jobs, tasks[i:i + step], nominal, progress, costs, beat=best)
        i, step = i + step, 2 * step
        if any(f.adequate for f in fits if not f.error):
            break
    return fits, tasks[i:]


def _ripple_refits(d, jobs, singles: list[Fit], nominal: Fit, progress, costs: Costs, say) -> list[Fit]:
    """``singles`` with the RIPPLE_TOP best (BIC) polished again across the ripple of partial rub
    (:data:`.fit.FD_WIDE`), as the nominal fit is, where none reaches the noise or the best one
    asks for a second effect (:func:`_asks_for_pairs`); each refit replaces its single where it is
    lower. Those go on to every other candidate or to the pairs, and a friction law ripples at each
    sliding speed it is fitted at: blind seed 32 case 6, a Stribeck law, chi^2 31.5 from its fit,
    19.5 from there across the ripple (the verdict `unexplained` -> the law); held-out seed 34 case
    6, a Stribeck law adequate only in its upper tail at 30.7, whose six pairs (93 s) all ended
    above 14.1, which the law alone reached refitted from one of them; held-out seed 62 case 6, a
    Stribeck law at reduced chi^2 7.0 (chi^2 75.2, the truth's 11.4), 14.1 across the ripple (the
    verdict `unexplained` -> the law). A single that stands within
    RIPPLE_GAIN of the nominal fit is the nominal fit again, polished across the ripple already; one
    beyond RIPPLE_REACH is not held above the noise by a ripple of lines under one sigma (held-out
    seed 35 case 11: a side load and a clipping alone, each at reduced chi^2 1e4 beside their pair
    at 0.76, had been refitted for 11 s)."""
    ranked = _ranked(nominal, singles, d.n)
    if nominal.adequate or not ranked:
        return singles
    if any(f.adequate for f in ranked) and not _asks_for_pairs(nominal, ranked[0], d.n):
        return singles
    top = [f for f in ranked[:RIPPLE_TOP] if f.cost < nominal.cost - RIPPLE_GAIN and f.reduced_chi2 <= RIPPLE_REACH]
    if not top:
        return singles
    costs.stage = "refits"
    say(f"{ranked[0].name} leaves more than the noise: polishing {', '.join(f.name for f in top)} across the ripple")
    return _lower(singles, _fit_all(d, jobs, [(f.effects, [f]) for f in top], nominal, progress, costs, grid=False,
                                    only_parts=frozenset(f.effects for f in top), wide=True))


def _lower(fits: list[Fit], refits: list[Fit]) -> list[Fit]:
    """``fits`` with each replaced by its refit (the same effects) where that went lower (a failed
    refit's chi^2 is infinite)."""
    again = {f.effects: f for f in refits}
    return [again[f.effects] if f.effects in again and again[f.effects].cost < f.cost else f for f in fits]


def _promise(s) -> tuple:
    """The fallbacks' order of a screen (None: not screened): failed screens first (they are always
    fitted), then by the cost the screen predicted, lowest first."""
    return (False, -math.inf) if s is None else (s.error is None, s.predicted)


def _other_singles(d, jobs, rest, screens, nominal, progress, costs: Costs, say, best: float = math.inf) -> list[Fit]:
    """The fits of the candidates ``rest`` the screen left out, where none it chose reaches the
    noise: the most promising first (:func:`_fit_until_adequate`), and, where one reaches it, those
    whose promise could still tie with it or beat it (:func:`_could_beat`); the screens of those
    fitted are marked so. ``best``: the cost of the best model fitted so far."""
    promise = {s.effects[-1]: s for s in screens}
    rest = sorted(rest, key=lambda e: _promise(promise.get(e)))
    fits, left = _fit_until_adequate(d, jobs, [((e,), []) for e in rest], nominal, progress, costs, best)
    if left:
        reached = min((f for f in fits if not f.error and f.adequate), key=lambda f: f.cost)
        close = _could_beat(reached, [names[0] for names, _ in left], screens)
        if close:
            say(f"{len(close)} more candidates could still win: fitting them in full")
            fits += _fit_all(d, jobs, [((e,), []) for e in close], nominal, progress, costs, beat=reached.cost)
    done = {f.effects[0] for f in fits}
    for s in screens:
        s.fitted = s.fitted or s.effects[-1] in done
    return fits


def _singles(d, jobs, fitted, screens, nominal: Fit, progress, costs: Costs, say, every: bool = False) -> list[Fit]:
    """The single-effect fits of the candidates ``fitted`` the screen let through, asked only what
    could still change the verdict (``every``: all of them, side by side; a thorough diagnosis).

    * Where the nominal model reaches the noise, an effect is named only on strong evidence over
      it (BIC_SIGNIFICANT): a candidate is fitted where its screen promises a cost that far below
      the nominal fit's (a failed screen always), and none otherwise (blind seed 39 case 12, a
      run-up the nominal model fits at reduced chi^2 0.90: a Stribeck law promising 0.6 took 25 s).
    * Else the most promising (the lowest cost its screen predicted) is fitted first, alone (its
      Jacobians spread over the processes); where it reaches the noise and does not ask for a
      second effect (:func:`_asks_for_pairs`), the others only where their screens promise a cost
      from which they could be named over it or tie with it (:func:`_could_beat`), as the screen's
      fallback does once a single reaches the noise (:func:`_other_singles`). A blind seed 40 run-up
      with a clipped probe fitted a stator mount and a Stribeck law beside the clipping (74 and 40
      s of CPU, ending at reduced chi^2 6,663 and 4,352) where the clipping reached 0.84.
    Returns the fits in the order of ``fitted``."""
    if every or not fitted:
        return _fit_all(d, jobs, [((e,), []) for e in fitted], nominal, progress, costs)
    promise = {s.effects[-1]: s for s in screens}
    if nominal.adequate:
        bar = nominal.cost - BIC_SIGNIFICANT
        chosen = [e for e in fitted if e not in promise or promise[e].error is not None or promise[e].predicted < bar]
        fits = _fit_all(d, jobs, [((e,), []) for e in chosen], nominal, progress, costs) if chosen else []
    else:
        first, *rest = sorted(fitted, key=lambda e: _promise(promise.get(e)))
        fits = _fit_all(d, jobs, [((first,), [])], nominal, progress, costs)
        if not fits[0].error and fits[0].adequate and not _asks_for_pairs(nominal, fits[0], fits[0].n):
            from .screen import strongest

            close = _could_beat(fits[0], rest, screens)
            rest = close + [e for e in strongest(rest, screens) if e not in close]
        chosen = [first] + rest
        fits += _fit_all(d, jobs, [((e,), []) for e in rest], nominal, progress, costs) if rest else []
    left = [e for e in fitted if e not in chosen]
    if left:
        say(f"{'the nominal model' if nominal.adequate else fits[0].name} reaches the noise: "
            f"{', '.join(left)} cannot be named beside it, and are not fitted")
    for s in screens:
        if s.effects[-1] in left:
            s.fitted = False
    return sorted(fits, key=lambda f: fitted.index(f.effects[0]))


def _could_beat(best: Fit, rest: list[str], screens) -> list[str]:
    """The candidates of ``rest`` still worth a fit of their own beside ``best``, a model that
    reaches the noise: each of its own effects (beside a pair, one alone may be the whole story,
    and the pair is named only on strong evidence over it), and every other whose screen promises
    a cost from which it could be named over ``best`` or tie with it (its cost, AMBIGUOUS and its
    free parameters' ln n, n its residuals; a failed screen always). The others cannot be named beside it: the rule
    :func:`_other_singles` applies once a single reaches the noise (held-out blind seed 35 case 11:
    a side load with a clipping, their pair at reduced chi^2 0.76; the five other singles took 36 s
    and the pair they led to refit 21 s, all ending 1e4 times above it)."""
    promise = {s.effects[-1]: s for s in screens}
    bar = best.cost + AMBIGUOUS + best.k * math.log(best.n)
    return [e for e in rest if e in best.effects or e not in promise or promise[e].error is not None
            or promise[e].predicted < bar]


def _best_pair(pairs: list[Fit], n: int) -> Fit | None:
    """The pair a verdict may name: the lowest BIC of those fitted without error whose effects are
    all distinct from their nulls (None: no such pair)."""
    return max((p for p in pairs if not p.error and not p.indistinct), key=lambda p: -p.bic(n), default=None)


def _imitators(fit: Fit, rest: list[str]) -> list[str]:
    """The effects of ``rest`` that imitate a calibrated quantity ``fit`` names (``Effect.imitated``):
    one of them alone could explain what the fit bent its calibration for. A light, stiff stator
    mount is a spring in series with the contact and a damper: the nominal fit bends kb to the
    series stiffness (blind seed 58 case 5: 174 kN/m, the config's 293 kN/m in series with the
    truth's 430 kN/m mount), the mount's screen, started from that bent point and from the
    config's kb, achieved nothing, and a Stribeck law with a contact damping was named at reduced
    chi^2 1.13 with kb 41% low. Fitted in full the mount alone reaches 0.71 with kb at the
    config's. Over 200 stored study cases, 13 named a pair, and this finds an unfitted imitator
    of the pair's calibration in two: both this mount case."""
    named, _ = calibration_changes(fit)
    return [e for e in rest if any(lookup(e).imitates(q, _log_change(fit, q)) for q in named)]


def _log_change(fit: Fit, key: str) -> float:
    """ln(fitted / config) of a calibrated quantity of ``fit``: its fit coordinate."""
    return fit.values.get(f"{CAL}.{key}", 0.0)


def _named(ranked: list[Fit], n: int) -> Fit | None:
    """The single a verdict may name (``ranked``: best first): the best whose effect is not at its
    null within its sigma (:attr:`Fit.indistinct`), and none where a model whose gain is not its
    effect's explains the recording better on strong evidence (BIC_SIGNIFICANT): the mismatch is
    then one the named effect takes up less of, and its gain is no evidence of it either (held-out
    wide seed 128 case 5: a Stribeck law on 0.34 s dwells at 5 kHz gained 38 BIC with its friction
    undetermined, +-5, and a 0.43 um runout, gaining 6.5, was named)."""
    named = next((f for f in ranked if not f.indistinct), None)
    if named is not None and any(f.indistinct and _gain(named, f, n) > BIC_SIGNIFICANT for f in ranked):
        return None
    return named


def _gain(base: Fit, fit: Fit, n: int) -> float:
    return base.bic(n) - fit.bic(n) if math.isfinite(fit.chi2) else -math.inf


def _candidate_row(fit: Fit, nominal: Fit, n: int) -> dict:
    row = {"effect": fit.name, "parameters": fit.flat_parameters, "parameter_sigma": fit.flat_sigma, "mu": fit.mu,
           "cost_before": nominal.cost, "cost_after": fit.cost, "chi2": fit.chi2, "bic_gain": _gain(nominal, fit, n),
           "reduced_chi2": fit.reduced_chi2, "adequate": fit.adequate, **fit.extra}
    if len(fit.effects) > 1:
        row["effects"] = [{"effect": e, "parameters": fit.parameters.get(e, {}), "parameter_sigma": fit.sigma.get(e, {})}
                          for e in fit.effects]
    if fit.indistinct:
        row["indistinct"] = fit.indistinct
    if fit.abandoned:  # runs cut short far above a better model: this row's cost is where they stood
        row["runs_abandoned"] = fit.abandoned
    if fit.error:
        row["error"] = fit.error
    elif row["bic_gain"] < -(FIT_ERROR + (fit.k - nominal.k) * math.log(n)):
        row["error"] = (f"fitter failure: ended at cost {fit.cost:.4g}, above the nominal model it contains "
                        f"({nominal.cost:.4g}); this is not evidence against the effect")
    return row


def calibration_changes(fit: Fit) -> tuple[dict, list[str]]:
    """The calibrated quantities that differ significantly from the config (values as fitted), and
    each in words: "eccentricity 8.3e-5 m, 25% above the config"."""
    named, words = {}, []
    for key, c in fit.calibration.items():
        if key not in QUANTITIES or not c.get("determined") or abs(c["z"]) < SIGNIFICANT or abs(c["change"]) < CHANGE_MIN:
            continue
        named[key] = c["fitted"]
        q = QUANTITIES[key]
        unit = "" if q.unit == "-" else f" {q.unit}"
        words.append(f"{NAMES[key]} {c['fitted']:.4g}{unit}, {100 * abs(c['change']):.0f}% "
                     f"{'above' if c['change'] > 0 else 'below'} the config ({c['nominal']:.4g}{unit})")
    order = sorted(named, key=lambda k: -abs(fit.calibration[k]["change"]))
    return {k: named[k] for k in order}, [w for _, w in sorted(zip([abs(fit.calibration[k]["change"]) for k in named], words),
                                                              key=lambda t: -t[0])]


def _imitations(d: Diagnosis, jobs: int, chosen: Fit, nominal: Fit, candidates, progress, costs: Costs,
                say) -> tuple[list[dict], list[dict]]:
    """Whether the verdict's calibration claims are its only explanation. An effect can imitate a
    calibrated quantity (``Effect.imitated``): below its mode a stator mount is a spring in series
    with the contact, so its stiffness trades against kb; a Stribeck law's friction falling with speed
    looks like a stiffer stator. And calibration costs a fit only its prior, not BIC's ln n: a mount
    beside a Stribeck law, kb as the config's, was named as the mount alone with kb 26% high at
    reduced chi^2 1.40 (blind seed 34 case 11); the pair of the two, named, with kb 22% high (seed
    38 case 11): in both the mount's stiffness fell so that the series stiffness stayed the truth's.
    So for a verdict that names such a quantity, each model that could explain the recording without
    it is refitted with it held at the config's: the verdict's own model where one of its effects
    imitates it (from the verdict's point), and, beside a one-effect verdict, its effect with each
    catalogue effect that imitates it (from the verdict's point across the added effect's starts).
    One that reaches the noise is the claim's rival. Returns the rivals
    [{quantity, model, reduced_chi2}] and every check made [{model, held (quantity -> its value, the
    config's), adequate, reduced_chi2}]."""
    named, _ = calibration_changes(chosen)
    if not chosen.adequate or not chosen.effects or not named:
        return [], []
    rivals, checks = [], []

    # each model that could explain the recording without a claimed quantity, with it held at the
    # config's: the verdict's own (where one of its effects imitates it), and, beside a one-effect
    # verdict, its effect with each catalogue effect that does
    tasks = {}
    for q in named:
        # (the verdict's own effect trades against the quantity either way, a mount's stiffness
        # against kb; an effect added to it stands only for the bend it imitates, Effect.imitates)
        own = any(q in lookup(e).imitated for e in chosen.effects)
        added = [e for e in candidates if e not in chosen.effects and lookup(e).imitates(q, _log_change(chosen, q))] \
            if len(chosen.effects) == 1 else []
        for names in [chosen.effects] * own + [chosen.effects + (e,) for e in added]:
            tasks.setdefault(names, []).append(q)
    if not tasks:
        return [], []
    costs.stage = "imitations"
    say(f"{chosen.name} names {', '.join(NAMES[q] for q in named)}: refitting "
        f"{', '.join('+'.join(n) for n in tasks)} with what each could imitate at the config's")
    # side by side: the verdict's own model from its point alone (and from it with its effects'
    # coordinates moved to keep what they imitated: a mount as stiff as keeps the series stiffness
    # with the config's kb), a pair across the added effect's starts
    held = {names: frozenset(f"{CAL}.{q}" for q in asked) for names, asked in tasks.items()}
    parts = [chosen]
    moved = dict(chosen.values)
    for e in chosen.effects:
        for q in tasks.get(chosen.effects, []):
            own = lookup(e).unimitated(under(moved, e), d.rig, q, moved.get(f"{CAL}.{q}", 0.0))
            moved.update({f"{e}.{k}": v for k, v in (own or {}).items()})
    if moved != chosen.values:
        parts.append(replace(chosen, values=moved))
    fits = _fit_all(d, jobs, [(names, parts if names == chosen.effects else [chosen]) for names in tasks], nominal,
                    progress, costs, only_parts=frozenset({chosen.effects}), held=held)
    for f in fits:
        if f.error:
            continue
        asked = tasks[f.effects]
        checks.append({"model": f.name, "held": {q: f.calibration[q]["fitted"] for q in asked}, "adequate": f.adequate,
                       "reduced_chi2": f.reduced_chi2})
        if f.adequate:
            rivals += [{"quantity": q, "model": f.name, "reduced_chi2": f.reduced_chi2} for q in asked]
    return rivals, checks


def _remaining(d: Diagnosis, fit: Fit, nominal: Fit) -> dict:
    """Where the mismatch of the best model sits: features and plateaus by their share of chi^2,
    and the share of the nominal model's excess chi^2 that it removed."""
    z2 = fit.z**2
    by_feature = sorted(((FEATURES[j], float(z2[:, j].sum())) for j in range(len(FEATURES))), key=lambda t: -t[1])
    by_plateau = sorted(((k, float(z2[k].sum())) for k in range(len(d.sim.pls))), key=lambda t: -t[1])
    total = float(z2.sum()) or 1.0
    excess = nominal.chi2 - nominal.dof
    return {
        "features": [{"feature": f, "chi2": c, "share": c / total} for f, c in by_feature[:5]],
        "speed_ranges": [{"speed_rad_s": [float(np.min(d.run.speed[d.sim.pls[k].i0:d.sim.pls[k].i1])),
                                          float(np.max(d.run.speed[d.sim.pls[k].i0:d.sim.pls[k].i1]))],
                          "chi2": c, "share": c / total} for k, c in by_plateau[:4]],
        "best_model": fit.name,
        "removed": (nominal.chi2 - fit.chi2) / excess if excess > 0 else 0.0,
    }


def _screened(d, tasks, nominal, jobs, costs: Costs, stage: str):
    """The screens of ``tasks`` ((base fit, added effect) pairs, :mod:`.screen`), their costs added."""
    from .screen import screen_all

    t0 = time.perf_counter()
    out = screen_all(d, list(tasks), nominal, jobs)
    for s in out:
        costs.add(f"{s.name} (screen)", s.seconds, s.evaluations, s.kernel_steps, stage=stage)
        charge(d.sim, s.evaluations, s.kernel_steps)
    costs.wall(stage, time.perf_counter() - t0)
    return out


def _eta(screens, jobs: int) -> float:
    """Seconds the full fits of the models ``screens`` screened should take on ``jobs``
    processes: their screens' seconds times what a full fit has cost over a screen
    (FIT_OVER_SCREEN)."""
    from .screen import FIT_OVER_SCREEN

    return FIT_OVER_SCREEN * sum(s.seconds for s in screens) / max(min(jobs, len(screens)), 1)


def _ranked(nominal: Fit, fits: list[Fit], n: int) -> list[Fit]:
    """The fits that did not fail, by BIC gain over the nominal model, the best first."""
    return sorted((f for f in fits if not f.error), key=lambda f: -_gain(nominal, f, n))


def _asks_for_pairs(nominal: Fit, best1: Fit, n: int) -> bool:
    """Whether the best single ``best1`` is evidence of an effect (BIC_SIGNIFICANT) and leaves more
    than the noise (beyond STRAINED_SIGMAS of the adequacy test): then a second effect is tried."""
    return _gain(nominal, best1, n) > BIC_SIGNIFICANT and best1.strained(STRAINED_SIGMAS)


def _pairs(d: Diagnosis, best1: Fit, top: list[Fit], ranked: list[Fit], candidates, nominal: Fit, jobs: int, progress,
           costs: Costs, say, thorough: bool = False, fitted=(), screened=None,
           rounds: bool = True) -> tuple[list[Fit], list]:
    """The pairs fitted where the best single ``best1`` is not enough (forward selection).

    Every other effect is screened as a second effect beside the best single (a second effect
    whose single fit ranks low, because alone it explains little of what the first one leaves, can
    still be the one that is missing), and each pair of the other ``top`` singles beside the
    better of the two (the best single may be the wrong effect, the truth two others). Fitted in
    full, each from the fits of its singles:

    1. beside the best single, the pairs :func:`.screen.survivors` lets through (the PAIR_KEEP
       that promise most, and those that achieved a share of the best gain);
    2. then every other pair whose promise could still win: BIC_SIGNIFICANT below the best single,
       and within AMBIGUOUS of the best pair fitted (a tie is reported; a runout with a 19-sigma
       contact damping was named runout + Stribeck at 1.13 when the pair with the contact damping
       was not fitted, blind seed 7 case 24), and, where no pair of step 1 reaches the noise, each
       pair of the other top singles that promises to beat the best single (where one does, such
       a pair matters only if it could tie with it: a pair of two other effects that could, is the
       question step 1 has answered; blind seed 28 case 11, a stator mount with a runout, 44 s
       of work that ended above the mount alone beside a pair at reduced chi^2 0.89);
    3. where no model fitted reaches the noise, the other pairs whose screen promised a gain of
       SCREEN_FLOOR or failed, the most promising first, in rounds, until one does
       (:func:`_fit_until_adequate`; those that could tie with it passed step 2's bar already):
       where none does, every such pair is fitted. A pair promised less is not: its gain over the
       best single could never name it (BIC_SIGNIFICANT), and the promise is the optimistic one of
       a linearised step. Over 250 stored study cases, 22 such pairs had been fitted and none
       gained SCREEN_FLOOR over its single, and every right pair verdict had been promised 16 or
       more; on wide seed 129 case 4, where not even the truth reaches the noise (an anisotropy on
       53 um of clearance whose dry whip reaches 9 mm), the four such pairs, a stator mount's
       among them, were half of its 279 s of pairs.

    ``thorough`` fits every pair, those promised nothing too. ``fitted``: pairs fitted before the fallback singles, each taken as
    it is where it reached the noise or would be fitted from the same singles again; ``screened``:
    their pair screens by effects, where the best single is still the same (a screen is linearised
    about the fit of its pair's first effect); ``rounds``:
    step 3 too (not before the fallback singles: where one of them reaches the noise, no pair is
    needed). Returns the pairs fitted and the pair screens."""
    from .screen import promising, survivors

    alone = {f.effects[0]: f for f in ranked}
    inner = [(a, b) for i, a in enumerate(top) for b in top[i + 1:] if best1 not in (a, b)]
    tasks = [(best1, e) for e in candidates if e != best1.effects[0]] + [(a, b.effects[0]) for a, b in inner]
    # every fit ranked has its solution; a pair screened before is not screened again
    screened = screened or {}
    missing = [t for t in tasks if t[0].effects + (t[1],) not in screened]
    new = _screened(d, missing, nominal, jobs, costs, "pair screen") if missing else []
    second = [screened.get(base.effects + (e,)) or new.pop(0) for base, e in tasks]
    beside, within = second[:len(tasks) - len(inner)], second[len(tasks) - len(inner):]
    survivors(beside, keep_min=PAIR_KEEP)
    if thorough:
        for s in second:
            s.fitted = True

    def reused(names, parts):
        """A pair fitted before that stands: it reached the noise, or came from these singles' fits."""
        f = next((f for f in fitted if f.effects == names), None)
        return f if f is not None and (f.adequate or f.parts == tuple(p.effects for p in parts)) else None

    def fit_in_full(chosen):
        for s in chosen:
            s.fitted = True
        tasks = [(s.effects, [alone[e] for e in s.effects if e in alone]) for s in chosen]
        new = [t for t in tasks if reused(*t) is None]
        done = {f.effects: f for f in _fit_all(d, jobs, new, nominal, progress, costs)} if new else {}
        return [done.get(names) or reused(names, parts) for names, parts in tasks]

    first = [s for s in second if s.fitted]
    if not screened:
        say(f"screened {len(second)} pairs: fitting {', '.join(s.name for s in first)} in full "
            f"(about {_eta(first, jobs):.0f} s)")
    pairs = fit_in_full(first)
    # a pair can be named only on strong evidence over the best single, and matters beside a pair
    # fitted only where it comes within AMBIGUOUS of it (a tie is reported)
    bar = min([best1.cost - BIC_SIGNIFICANT] + [p.cost + AMBIGUOUS for p in pairs if not p.error])
    close = [s for s in second if not s.fitted and s.predicted < bar]
    reached = any(p.adequate for p in pairs if not p.error)
    close += [s for s in within if not s.fitted and s not in close and (s.error is not None
                                                                        or (not reached and s.predicted < best1.cost))]
    if close:
        say(f"{len(close)} more pairs could still win: fitting them in full")
        pairs += fit_in_full(close)
    rest = sorted((s for s in promising(second) if not s.fitted), key=_promise)
    if rounds and rest and not best1.adequate and not any(p.adequate for p in pairs if not p.error):
        say(f"no pair fitted reaches the noise: fitting the other {len(rest)} pairs that promise a gain in full, "
            f"the most promising first, until one does")
        for s in rest:
            s.fitted = True
        so_far = min([best1.cost] + [p.cost for p in pairs if not p.error])
        more, left = _fit_until_adequate(d, jobs, [(s.effects, [alone[e] for e in s.effects if e in alone]) for s in rest],
                                         nominal, progress, costs, so_far)
        pairs += more
        for s in rest[len(rest) - len(left):]:  # (those that could tie with a pair were fitted above)
            s.fitted = False
    return pairs, second


def diagnose(run, cfg: Config, *, candidates=CANDIDATES, progress=None, jobs: int = 1, whole: bool = False,
             thorough: bool = False, stage=None) -> Report:
    """The diagnosis report of docs/interfaces.md (plus timings, the noise and ambiguities).
    ``jobs`` processes fit the candidates side by side (joblib). The part of the recording
    compared is decimated and its long dwells trimmed (:mod:`.compared`); ``whole`` compares
    every sample (slower in proportion to the samples; the baseline of scripts/bench_diagnose.py).
    The candidates are screened first (:mod:`.screen`) and only those that can still win are
    fitted in full; ``thorough`` fits every one (the screen is still reported). ``progress`` is
    called with each fitted model's name, ``stage`` with a line on each stage (what it does next,
    and how long that should take)."""
    from .screen import SCREEN_MIN, promised, survivors
    t0 = time.perf_counter()
    d = Diagnosis(run, cfg, whole=whole)
    costs = Costs()  # by stage and by fit (diagnose.costs)
    costs.add("setup", time.perf_counter() - t0, d.sim.evaluations, d.sim.kernel_steps, stage="setup")
    costs.wall("setup", time.perf_counter() - t0)
    with costs.measure("none", "nominal", d.sim):
        nominal = d.nominal(jobs)
    if progress:
        progress("none")
    say = stage or (lambda line: None)
    n = d.n
    screens = []
    fitted = list(candidates)
    if len(candidates) > SCREEN_MIN:
        say(f"nominal model fitted ({time.perf_counter() - t0:.0f} s); screening {len(candidates)} candidates")
        screens = _screened(d, [(nominal, e) for e in candidates], nominal, jobs, costs, "screen")
        kept = {s.effects[-1] for s in survivors(screens)}
        if thorough:
            for s in screens:
                s.fitted = True
        else:
            fitted = [e for e in candidates if e in kept]
        say(f"screened ({costs.by_stage['screen']['wall_seconds']:.0f} s): fitting {', '.join(fitted)} in full "
            f"(about {_eta([s for s in screens if s.effects[-1] in fitted], jobs):.0f} s); the others gain too little to win")
    costs.stage = "singles"
    singles = _singles(d, jobs, fitted, screens, nominal, progress, costs, say, thorough or not screens)
    costs.stage = "refits"
    with costs.measure("none (refit)", "refits", d.sim), spreading(jobs):
        # where a model containing the nominal one found a better basin
        better = d.renominal(nominal, singles) if singles else None
    if better is not None:
        nominal = better
        # the candidates that ended above the better nominal fit, again from it
        redo = [f for f in singles if not f.error and f.cost > nominal.cost]
        if redo:
            again = {f.effects: f for f in _fit_all(d, jobs, [(f.effects, [f]) for f in redo], nominal, progress,
                                                   costs, grid=False)}
            singles = [again.get(f.effects, f) for f in singles]
    singles = _ripple_refits(d, jobs, singles, nominal, progress, costs, say)
    rest = [e for e in candidates if e not in fitted]  # what the screen left unfitted
    early = None  # the pairs fitted before the fallback singles: (best single, pairs, pair screens)
    if rest and not nominal.adequate and not any(f.adequate for f in singles if not f.error):
        # the screen is a shortcut only to a model that reaches the noise: where none of the fitted
        # ones does, the other candidates are fitted in full before anything else is tried, until
        # one does (and then those that could tie with it), so that the verdict is the one a
        # thorough diagnosis gives (held-out blind seed 12: a stator mount the screen ranked third,
        # and a runout beside clipping, were otherwise never fitted)
        # (the pairs beside the best single first, where it asks for them: a run of a fallback single
        # stuck far above the best model so far is abandoned, and a pair that reaches the noise is a
        # far lower bar than the single it contains: blind seed 29 case 11, a runout with clipping, had
        # fitted five fallback singles for 59 s against the runout alone at reduced chi^2 85, where
        # the pair reached 0.59. Where a fallback single then changes the best single or the top
        # ones, the pairs are chosen again as if they had come after it, and a pair already fitted
        # from the same singles is not fitted again)
        ranked = _ranked(nominal, singles, n)
        if ranked and _asks_for_pairs(nominal, ranked[0], n):
            costs.stage = "pairs"
            say(f"{ranked[0].name} alone leaves more than the noise: screening a second effect beside it")
            early = (ranked[0].effects, *_pairs(d, ranked[0], ranked[:PAIR_TOP], ranked, candidates, nominal, jobs,
                                                progress, costs, say, thorough, rounds=False))
        reached = [p for p in (early[1] if early else []) if not p.error and p.adequate]
        if reached:
            rest = _could_beat(min(reached, key=lambda p: p.cost), rest, screens)
        if rest:
            say(f"no screened single reaches the noise: fitting the other {len(rest)} candidates in full, the "
                f"most promising first, until one does")
        costs.stage = "singles"
        so_far = [nominal.cost] + [f.cost for f in singles + (early[1] if early else []) if not f.error]
        singles += _other_singles(d, jobs, rest, screens, nominal, progress, costs, say, min(so_far)) if rest else []
        singles.sort(key=lambda f: list(candidates).index(f.effects[0]))
    ranked = _ranked(nominal, singles, n)
    best1 = ranked[0] if ranked else None
    pairs = []
    # a second effect only where one is not enough: a single effect that reaches the noise well
    # leaves nothing a second one could be evidence of; one that passes the adequacy test only in its
    # upper tail (beyond STRAINED_SIGMAS) can still leave a weak second effect (a contact damping of
    # 9 sigma beside a mount, the mount alone at 1.53), which then needs strong evidence over it
    if best1 is not None and _asks_for_pairs(nominal, best1, n):
        top = ranked[:PAIR_TOP]
        same = early is not None and early[0] == best1.effects
        costs.stage = "pairs"
        if not same:
            say(f"{best1.name} alone leaves more than the noise: screening a second effect beside it")
        pairs, second = _pairs(d, best1, top, ranked, candidates, nominal, jobs, progress, costs, say, thorough,
                               fitted=early[1] if early else (),
                               screened={s.effects: s for s in early[2]} if same else None)
        screens += second
        # reverse nesting: a pair contains each of its singles, so where a pair ended well below one
        # of them (its other effect near null, typically), that single is refitted from the pair's
        # point: the single's own fit had missed the basin
        # (every single, not only the top ones: a runout whose own fit failed ranked below a
        # Stribeck law, and the pair of the two, near the runout alone, was named; a single outside
        # the top is refitted where its pair also beats the best single)
        # (even where the pair's point, its other effect switched off, costs the single more than
        # its own fit: least squares descends from there into the basin the pair found, as a
        # runout's did from a pair with a Stribeck law, blind seed 21 case 8, which a rule
        # refitting only from a cheaper point left `unexplained`)
        # (a run of such a refit stuck far above the pair is abandoned, fit.STUCK_EVALS: the single
        # cannot come near the pair from there)
        # (from the pair's point alone, where the single was fitted from this nominal fit: its own fit
        # polished the other starts already, and a polish is a function of its start alone; seeds 28 and
        # 29 case 11 polished their refits' estimates again, 17 s each)
        redo, near, fresh = [], {}, set()
        for a in ranked:
            bar = a.cost if a in top else min(a.cost, best1.cost)
            below = [p for p in pairs if not p.error and a.effects[0] in p.effects and p.cost < bar - REFIT_BELOW]
            if below:
                pair = min(below, key=lambda p: p.cost)
                redo.append((a.effects, [pair]))
                near[a.effects] = pair.cost
                if a.nominal_cost == nominal.cost:
                    fresh.add(a.effects)
        if redo:
            costs.stage = "refits"
            singles = _lower(singles, _fit_all(d, jobs, redo, nominal, progress, costs, grid=False, beat=near,
                                               only_parts=frozenset(fresh)))
            ranked = _ranked(nominal, singles, n)
            best1 = ranked[0]
    # a pair is named only over every single the screen promised much (screen.promised) and every
    # single that could stand for what the pair's calibration bends (_imitators)
    best2 = _best_pair(pairs, n)
    if best1 is not None and best2 is not None and _gain(best1, best2, n) > BIC_SIGNIFICANT:
        rest = [e for e in candidates if e not in {f.effects[0] for f in singles}]
        more = promised(rest, screens)
        more += [e for e in _imitators(best2, rest) if e not in more]
        if more:
            costs.stage = "singles"
            say(f"{best2.name} explains more than {best1.name} alone: first fitting {', '.join(more)} in full, "
                f"which the screen promised much or which could stand for its calibration")
            singles = sorted(singles + _fit_all(d, jobs, [((e,), []) for e in more], nominal, progress, costs,
                                                beat=best2.cost), key=lambda f: list(candidates).index(f.effects[0]))
            for s in screens:
                s.fitted = s.fitted or (len(s.effects) == 1 and s.effects[0] in more)
            ranked = _ranked(nominal, singles, n)
            best1 = ranked[0]
    chosen = nominal
    # an effect is named only where its fit is not its null within its own sigma (a friction law
    # that does not fall): the gain of such a fit is not the effect's
    named = _named(ranked, n)
    if named is not None and _gain(nominal, named, n) > BIC_SIGNIFICANT:
        chosen = named
        if best2 is not None and _gain(named, best2, n) > BIC_SIGNIFICANT:
            chosen = best2
    if chosen is not nominal:  # the sigmas a profile widens, for the verdict's model
        with costs.measure(f"{chosen.name} (profile)", "profile", d.sim), spreading(jobs):
            widened = d.widen(chosen, nominal)
        singles = [widened if f is chosen else f for f in singles]
        pairs = [widened if f is chosen else f for f in pairs]
        chosen = widened
    discovery = None
    if not chosen.adequate:  # outside the catalogue: the residual force, the library, a verification fit
        from .discovery import discover

        costs.stage = "discovery"
        say("no catalogue model reaches the noise: searching outside the catalogue (the residual force)")
        with costs.measure("discovery (search)", "discovery", d.sim):  # the regression, less the fits it runs
            discovery = discover(d, nominal, _fit_all, jobs, progress, costs)
        v = discovery.verified
        if v is not None and not v.error and _gain(nominal, v, n) > BIC_SIGNIFICANT:
            best = _best(nominal, singles + pairs, n)
            if v.adequate or (_gain(best, v, n) > BIC_SIGNIFICANT and _excess(v) <= FAR_BETTER * _excess(best)):
                chosen = v
        if v is not None:
            pairs = pairs + [v]
    found = discovery is not None and chosen is discovery.verified
    rivals, checks = [], []
    if not found:
        rivals, checks = _imitations(d, jobs, chosen, nominal, candidates, progress, costs, say)
    cands = sorted((_candidate_row(f, nominal, n) for f in singles + pairs), key=lambda c: -c["bic_gain"])
    named, words = calibration_changes(chosen)
    adequate = chosen.adequate
    if found:
        effect = "discovered"
    elif not adequate:
        effect = "unexplained"
    else:
        effect = chosen.effects[0] if chosen.effects else "none"
    verdict = {
        "effect": effect,
        "effects": [{"effect": e, "parameters": chosen.parameters[e], "parameter_sigma": chosen.sigma[e]}
                    for e in chosen.effects] if adequate and not found else [],
        "parameters": chosen.flat_parameters if adequate and chosen.effects else {},
        "parameter_sigma": chosen.flat_sigma if adequate and chosen.effects else {},
        "calibration": named,
        "calibration_in_words": words,
        "adequate": adequate,
        "reduced_chi2": chosen.reduced_chi2,
        "chi2": chosen.chi2,
        "dof": chosen.dof,
        "noise_chi2": d.noise_chi2,
        "adequacy_test": ADEQUACY_TEST,
        "model": chosen.name,
        "cost_before": nominal.cost,
        "cost_after": chosen.cost,
    }
    if found:
        from .discovery import term_rows

        verdict["terms"] = term_rows(chosen, discovery)
    if adequate and chosen.effects:
        # other models that also reach the noise, without strong evidence against them (a model that
        # contains the verdict's, its extra effect near null, is not another explanation)
        close = [c for c in cands if c["effect"] != chosen.name and "error" not in c and "indistinct" not in c and c["adequate"]
                 and not set(chosen.effects) <= set(c["effect"].split("+"))
                 and _gain(nominal, chosen, n) - c["bic_gain"] < AMBIGUOUS]
        if close:
            verdict["equally_good"] = [c["effect"] for c in close]
            from .separate import separation

            fits = {f.name: f for f in singles + pairs}
            ctx = d.context(nominal)
            verdict["separation"] = [separation(d, chosen, fits[c["effect"]], ctx) for c in close if c["effect"] in fits]
    if found and not adequate:
        catalogue = _best(nominal, [f for f in singles + pairs if f is not chosen], n)
        verdict["remaining"] = _remaining(d, chosen, nominal)
        verdict["sentence"] = _sentence_discovered_short(chosen, catalogue, verdict["terms"], verdict["remaining"], words)
    elif not adequate:
        best = _best(nominal, singles + pairs, n)
        verdict["unexplained"] = _remaining(d, best, nominal)
        # (where the best reaches the noise and is not named, the sentence says where the nominal model's mismatch sits)
        rem = _remaining(d, nominal, nominal) if best.adequate and best is not nominal else verdict["unexplained"]
        verdict["sentence"] = _sentence_unexplained(best, nominal, rem)
        if discovery is not None:
            verdict["unexplained"]["leads"] = discovery.leads
            verdict["sentence"] += _sentence_leads(discovery)
    elif found:
        verdict["sentence"] = _sentence_discovered(chosen, verdict["terms"], words)
    else:
        verdict["sentence"] = _sentence(chosen, words)
    if checks:
        verdict["calibration_checks"] = checks
    if rivals:
        # the calibration claim has a rival: kept (the verdict's model needs it), but not alone
        verdict["calibration_rivals"] = rivals
        verdict["sentence"] += (" Its calibration is not the only explanation: " + "; ".join(
            f"{'the same model' if r['model'] == chosen.name else r['model']} reaches the noise as well (reduced chi^2 "
            f"{r['reduced_chi2']:.2f}) with the {NAMES[r['quantity']]} at the config's" for r in rivals)
            + ". The recording does not tell whether that quantity changed.")
    if verdict.get("equally_good"):
        others = [c for c in cands if c["effect"] in verdict["equally_good"]]
        verdict["sentence"] += (" It is not the only explanation: " + ", ".join(
            f"{c['effect']} (reduced chi^2 {c['reduced_chi2']:.2f}, {_gain(nominal, chosen, n) - c['bic_gain']:.1f} BIC behind)"
            for c in others) + " also reach the noise, without strong evidence (6 BIC) between them. To separate them: "
            + "; ".join(s["advice"] for s in verdict.get("separation", [])) + ".")
    for extra in chosen.extra.items() if adequate else ():
        verdict[extra[0]] = extra[1]
    verdict["cost_by_feature"] = cost_by_feature(d.rec.shape, nominal.z, chosen.z)
    return Report(
        mismatch=mismatch(d.rec, d.sig, nominal.z, d.sim.pls, run.speed),
        candidates=cands,
        verdict=verdict,
        nominal={"mu": nominal.mu, "unbalance_phase_correction_deg": math.degrees(nominal.dphase), "chi2": nominal.chi2,
                 "prior_chi2": nominal.prior_chi2, "cost": nominal.cost, "reduced_chi2": nominal.reduced_chi2,
                 "adequate": nominal.adequate},
        calibration=chosen.calibration,
        segments=d.sim.kind,
        plateaus=[{"speed_rad_s": p.speed, "samples": p.i1 - p.i0} for p in d.sim.pls],
        residuals=n,
        noise_m=d.noise,
        seconds=time.perf_counter() - t0,
        seconds_by_fit=costs.seconds_by_fit,
        cost_by_stage=costs.by_stage,
        cost_by_fit=costs.by_fit,
        figure_data=_figures(d, nominal, chosen, verdict["model"], discovery, verdict.get("separation", [])),
        corrected=_corrected(d, chosen) if adequate else None,
        discovery=discovery.to_dict() if discovery is not None else None,
        compared=d.sim.compared.to_dict(),
        screen=[s.to_dict() for s in screens],
    )


def _sentence(fit: Fit, words: list[str]) -> str:
    cal = ("; calibrated: " + "; ".join(words)) if words else "; the config's rig needs no significant change"
    if not fit.effects:
        return f"The calibrated nominal model explains the recording to the noise (reduced chi^2 {fit.reduced_chi2:.2f}){cal}."
    eff = " and ".join(f"{e} ({', '.join(f'{k} = {v:.4g}' for k, v in fit.parameters[e].items())})" for e in fit.effects)
    return f"The recording shows {eff}; with it the model reaches the noise (reduced chi^2 {fit.reduced_chi2:.2f}){cal}."


def _sentence_discovered(fit: Fit, terms: list[dict], words: list[str]) -> str:
    cal = ("; calibrated: " + "; ".join(words)) if words else ""
    what = "; ".join(t["formula"] for t in terms)
    return (f"No catalogue effect explains the recording, but a term outside the catalogue does: {what}. Fitted "
            f"through the full simulation, the model reaches the noise (reduced chi^2 {fit.reduced_chi2:.2f}){cal}.")


def _best(nominal: Fit, fits: list[Fit], n: int) -> Fit:
    """The model of lowest BIC among the nominal one and the fits that did not fail."""
    return min([nominal] + [f for f in fits if not f.error], key=lambda f: f.bic(n))


def _excess(fit: Fit) -> float:
    """chi^2 beyond what noise alone gives (0 at the noise)."""
    return max(fit.chi2 - fit.dof, 0.0)


def _sentence_discovered_short(fit: Fit, catalogue: Fit, terms: list[dict], rem: dict, words: list[str]) -> str:
    cal = ("; calibrated: " + "; ".join(words)) if words else ""
    what = "; ".join(t["formula"] for t in terms)
    feats = ", ".join(f["feature"] for f in rem["features"][:3])
    share = _excess(fit) / _excess(catalogue) if _excess(catalogue) > 0 else 0.0
    return (f"No catalogue effect explains the recording; a term outside the catalogue explains most of it: {what}. "
            f"Fitted through the full simulation, the model does NOT reach the noise (reduced chi^2 {fit.reduced_chi2:.3g}), "
            f"but it leaves {100 * share:.2g}% of the excess chi^2 of the best catalogue model ({catalogue.name}, reduced "
            f"chi^2 {catalogue.reduced_chi2:.3g}); the remaining mismatch sits in {feats}{cal}. The term is the finding; "
            f"its parameters are those of a model short of the noise.")


def _sentence_leads(disc) -> str:
    if disc.reason:
        return f" The residual force could not be reconstructed: {disc.reason}."
    if not disc.leads:
        return " The residual force points to no term of the library."
    lead = disc.leads[0]
    return (f" The residual force points to {lead['term']} ({lead['formula']}), not verified: {lead['why']}.")


def _speed_range(lo: float, hi: float) -> str:
    """A stretch of speeds (rad/s) in words: "121 rad/s" for a dwell, "300-420 rad/s" for a run-up's window."""
    a, b = f"{lo:.0f}", f"{hi:.0f}"
    return f"{a} rad/s" if a == b else f"{a}-{b} rad/s"


def _sentence_unexplained(best: Fit, nominal: Fit, rem: dict) -> str:
    feats = ", ".join(f["feature"] for f in rem["features"][:3])
    sp = ", ".join(_speed_range(*s["speed_rad_s"]) for s in rem["speed_ranges"][:2])
    if best.adequate and best is not nominal:  # it reaches the noise, and is still not named: say why
        why = best.indistinct or "its gain over the nominal model is not strong evidence (BIC)"
        return (f"The nominal model does not explain the recording to the noise (reduced chi^2 "
                f"{nominal.reduced_chi2:.3g}); the best model that does ({best.name}, reduced chi^2 "
                f"{best.reduced_chi2:.3g}) is not named: {why}. The nominal model's mismatch sits in {feats}, at {sp}.")
    return (f"No model the tool can fit explains the recording to the noise: the best ({best.name}) leaves a reduced "
            f"chi^2 of {best.reduced_chi2:.3g} (it removed {100 * rem['removed']:.0f}% of the nominal model's excess); "
            f"the remaining mismatch sits in {feats}, at {sp}.")


def _corrected(d: Diagnosis, fit: Fit) -> dict:
    """The calibrated rig with the verdict's effects: the data of a config (``--corrected-config``)."""
    rig = d.calibrated_rig(fit.values).to_dict()
    rig["unbalance_phase_deg"] = d.rig.unbalance_phase_deg + math.degrees(fit.dphase)
    return {"rig": rig, "effects": {e: fit.parameters[e] for e in fit.effects if lookup(e).kind == "dynamic"},
            "mu": fit.mu, "measurement_effects": {e: fit.parameters[e] for e in fit.effects if lookup(e).kind != "dynamic"}}


def _figures(d: Diagnosis, nominal: Fit, best: Fit, effect: str, discovery=None, separation=()) -> Figures:
    """Features of the recording, the nominal and the chosen model per plateau, and the orbits at
    the nominal model's worst plateaus."""
    if best.sim is None:
        best = nominal
    z = nominal.z
    worst = sorted(range(len(d.sim.pls)), key=lambda k: -float(np.max(np.abs(z[k]))))[:ORBIT_PLATEAUS]
    orbits = []
    for k in sorted(worst):
        p = d.sim.pls[k]
        sl = slice(p.i0, min(p.i1, p.i0 + ORBIT_SAMPLES))
        orbits.append(Orbit(p.speed, (d.run.x[sl], d.run.y[sl]), (nominal.sim[0][sl], nominal.sim[1][sl]),
                            (best.sim[0][sl], best.sim[1][sl]), d.rig.clearance_m))
    sel = discovery.selection if discovery is not None else None
    curves = sel.curves if sel is not None else {}
    if discovery is not None and best is discovery.verified:
        curves = {k: c for k, c in curves.items() if k in best.effects}  # the verified terms, not the leads
    else:
        curves = {k: dict(c, lead=True) for k, c in curves.items()}
    return Figures([p.speed for p in d.sim.pls], FEATURES, d.rec, d.features(*nominal.sim), d.features(*best.sim),
                   orbits, effect, residual_force=curves, separation=list(separation))


def public(report: Report) -> dict:
    """The report as JSON-able data (see :meth:`Report.to_dict`)."""
    return report.to_dict()

"""Where a recording and the model differ, which physics the model left out, and how much better
the fit gets with it (``rubsweep diagnose``).

1. The nominal model (the config's ``[rig]``) is simulated through the recording's own speed
   history (:mod:`.forward`), and both are reduced to the same features on every constant-speed
   plateau, each residual divided by its uncertainty (:mod:`.features`). The largest residuals
   are the ``mismatch`` list.
2. Each effect of the catalogue is added to the model and fitted with mu and the unbalance phase,
   which every model refits (:mod:`.candidates`, through the generic fitter :mod:`.fit`).
   Candidates are ranked by the gain in BIC (chi^2 + k ln n); the verdict is the best, or
   ``none`` if no candidate gains more than BIC_SIGNIFICANT. Every fitted parameter comes with
   its 1-sigma from the fit's covariance.
3. The report (:mod:`.report`) is plain data with ``to_dict()``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..config import Config
from ..effects import CATALOGUE
from ..errors import InputError
from .candidates import Diagnosis, Fit
from .features import FEATURES, FeatureTable, Plateau, noise_sigma, plateaus  # noqa: F401
from .report import Figures, Orbit, Report, cost_by_feature, mismatch

BIC_SIGNIFICANT = 6.0  # "strong" evidence (Kass & Raftery): a 1-parameter effect needs chi^2 down by 6 + ln n
AMBIGUOUS = 2.0  # candidates within this BIC of the best explain the data equally
CANDIDATES = tuple(CATALOGUE)
ORBIT_PLATEAUS = 3  # orbits drawn: the worst-fitting plateaus of the nominal model
ORBIT_SAMPLES = 3000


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


def diagnose(run, cfg: Config, *, candidates=CANDIDATES, progress=None, jobs: int = 1) -> Report:
    """The diagnosis report of docs/interfaces.md (plus timings, the noise and ambiguities).
    ``jobs`` processes fit the candidates side by side (joblib)."""
    from joblib import Parallel, delayed

    t0 = time.perf_counter()
    d = Diagnosis(run, cfg)
    nominal = d.nominal()
    fits, errors, seconds = [], {}, {"nominal": time.perf_counter() - t0}
    # the slowest candidate (the mounted stator's small step) first, so that it does not finish last alone
    order = sorted(candidates, key=lambda e: CATALOGUE[e].max_nfev is None)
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
                   "cost_before": nominal.chi2, "cost_after": best["cost_after"]}
        close = [c["effect"] for c in cands[1:] if best["bic_gain"] - c["bic_gain"] < AMBIGUOUS]
        if close:
            verdict["equally_good"] = close
    else:
        verdict = {"effect": "none", "parameters": {}, "cost_before": nominal.chi2, "cost_after": nominal.chi2}
    chosen = next((f for f in fits if f.effect == verdict["effect"]), nominal)
    verdict["cost_by_feature"] = cost_by_feature(d.rec.shape, nominal.z, chosen.z)
    return Report(
        mismatch=mismatch(d.rec, d.sig, nominal.z, d.sim.pls, run.speed),
        candidates=cands,
        verdict=verdict,
        nominal={"mu": nominal.mu, "unbalance_phase_correction_deg": math.degrees(nominal.dphase), "chi2": nominal.chi2},
        plateaus=[{"speed_rad_s": p.speed, "samples": p.i1 - p.i0} for p in d.sim.pls],
        residuals=n,
        noise_m=d.noise,
        seconds=time.perf_counter() - t0,
        seconds_by_fit=seconds,
        figures=_figures(d, nominal, chosen if chosen.sim is not None else nominal, verdict["effect"]),
    )


def _figures(d: Diagnosis, nominal: Fit, best: Fit, effect: str) -> Figures:
    """Features of the recording, the nominal and the chosen model per plateau, and the orbits at
    the nominal model's worst plateaus."""
    z = nominal.z.reshape(d.rec.shape)
    worst = sorted(range(len(d.sim.pls)), key=lambda k: -float(np.max(np.abs(z[k]))))[:ORBIT_PLATEAUS]
    orbits = []
    for k in sorted(worst):
        p = d.sim.pls[k]
        sl = slice(p.i0, min(p.i1, p.i0 + ORBIT_SAMPLES))
        orbits.append(Orbit(p.speed, (d.run.x[sl], d.run.y[sl]), (nominal.sim[0][sl], nominal.sim[1][sl]),
                            (best.sim[0][sl], best.sim[1][sl]), d.rig.clearance_m))
    return Figures([p.speed for p in d.sim.pls], FEATURES, d.rec, d.features(*nominal.sim), d.features(*best.sim),
                   orbits, effect)


def public(report: Report) -> dict:
    """The report as JSON-able data (see :meth:`Report.to_dict`)."""
    return report.to_dict()

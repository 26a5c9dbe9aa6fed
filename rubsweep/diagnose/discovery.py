"""Physics outside the catalogue: when no calibrated catalogue model reaches the noise, the
residual force is reconstructed sample by sample, library terms are selected by sparse regression
(:mod:`.residual`), and the stable ones that the kernel can simulate are fitted through the full
simulation as candidates are. Only that fit can make a ``discovered`` verdict: the regression
proposes, the simulation decides."""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from ..terms import LIBRARY
from .features import J
from .residual import STABLE, NotReconstructable, select_terms

POLISH_NFEV = 150  # evaluations of the verification fit's second least squares, from its own end point
PRUNE_BIC = 6.0  # a term stays in the verified model only on this much evidence (BIC) over the model without it
NEAR_TRIES = 2  # near misses of the regression fitted through the simulation (side by side)


@dataclass
class Discovery:
    """What the search outside the catalogue found: why the force could not be reconstructed, or
    the regression's selection (every term, with stability and share), and the verification fit of
    the stable terms with a kernel slot (None if there were none)."""

    reason: str | None = None
    selection: object = None
    verified: object = None  # a Fit of the calibrated model with the stable kernel terms
    leads: list = field(default_factory=list)  # selected terms that are not verified (why in each)
    near_miss: str | None = None  # the verified term, where it was a near miss of the regression
    stability: dict = field(default_factory=dict)  # a near miss's plateau-resample stability

    def to_dict(self) -> dict:
        out = {"reconstructed": self.reason is None}
        if self.reason:
            out["why_not"] = self.reason
        if self.selection is not None:
            out["residual_force"] = self.selection.to_dict()
        if self.verified is not None:
            out["verified_model"] = self.verified.name
        if self.near_miss:
            out["near_miss"] = self.near_miss
            out["plateau_stability"] = self.stability
        out["leads"] = self.leads
        return out


def discover(d, nominal, fit_all, jobs: int, progress, seconds: dict) -> Discovery:
    """Reconstruct, select, and verify (``fit_all`` fits a list of (effects, parts) tasks)."""
    sat = float(d.rec[:, J["saturated"]].max()) if len(d.rec) else 0.0
    try:
        import sklearn  # noqa: F401
    except ImportError:
        return Discovery(reason="the sparse regression needs scikit-learn: pip install 'rubsweep[discovery]'")
    from .residual import CLIPPED_MAX

    if sat > CLIPPED_MAX:
        return Discovery(reason=f"{100 * sat:.1f}% of a plateau's samples are saturated: a clipped probe hides the force")
    try:
        sel = select_terms(d.original, d.sim.theta_original, d.rig, nominal.mu, noise_m=getattr(d, "noise", None))
    except NotReconstructable as exc:
        return Discovery(reason=str(exc))
    out = Discovery(selection=sel)
    stable = [t for t in sel.terms if t["stability"] >= STABLE]
    for t in sel.terms:
        if t["stability"] < STABLE:
            out.leads.append(dict(t, why=f"selected in {100 * t['stability']:.0f}% of the resamples only (needs "
                                         f"{100 * STABLE:.0f}%)"))
        elif not t["kernel"]:
            out.leads.append(dict(t, why="no kernel slot yet: the regression's estimate cannot be verified by simulation"))
    names = tuple(t["term"] for t in stable if t["kernel"])
    d.calibration_start = _calibration_start(d, nominal, sel)
    if not names:
        _near_miss(d, out, sel, nominal, fit_all, jobs, progress, seconds)
        return out
    # the regression's estimates: of the verified terms together where they are all it selected, of
    # each alone otherwise (an unstable partner regressed beside a term can bend its estimate by
    # hundreds of N: a bow's 2.86 N came out as 167 N beside a turning stiffness)
    together = len(names) > 1 and set(names) == {t["term"] for t in sel.terms}
    d.term_estimates = {t["term"]: t["parameters"] if together else t.get("parameters_alone", t["parameters"])
                        for t in stable if t["kernel"]}
    fit = _fit_polished(d, [(names, [])], nominal, fit_all, jobs, progress, seconds)[0]
    fit, dropped = _prune(d, fit, nominal, fit_all, jobs, progress, seconds)
    if len(names) > 1 and not fit.adequate:
        alone = {t["term"]: t.get("parameters_alone", t["parameters"]) for t in stable if t["kernel"]}
        fit, dropped = _alone(d, fit, names, dropped, alone, nominal, fit_all, jobs, progress, seconds)
    for t in stable:
        if t["term"] in dropped:
            out.leads.append(dict(t, why=dropped[t["term"]]))
    out.verified = fit
    if not out.verified.adequate:
        for t in stable:
            if t["term"] in names:
                out.leads.append(dict(t, why=f"the simulation with it does not reach the noise (reduced chi^2 "
                                             f"{out.verified.reduced_chi2:.3g})"))
        _near_miss(d, out, sel, nominal, fit_all, jobs, progress, seconds, skip=names)
    return out


def _near_miss(d, out: Discovery, sel, nominal, fit_all, jobs: int, progress, seconds: dict, skip=()) -> None:
    """Where the selection took no stable term with a kernel slot, or what it took does not reach
    the noise through the simulation: the NEAR_TRIES near misses with the strongest evidence alone
    (a term the probe noise swamps sample by sample, or one collinear with the term taken: two
    friction laws come within 1% of each other's evidence) are fitted through the simulation, side
    by side. One becomes ``out.verified`` only with strong evidence over the nominal model that is
    stable under resampling of the plateaus (:func:`plateau_stability`; the regression's own
    bootstrap cannot vouch for a term it barely sees), and over what was verified before (it
    reaches the noise where that did not, or sits 6 BIC below it); the diagnosis then names it only
    where it reaches the noise (or is far better than any catalogue model)."""
    near = [t for t in sel.near if t["term"] not in skip][:NEAR_TRIES]
    if not near:
        return
    with _swapped(d, term_estimates={t["term"]: t["parameters"] for t in near}):
        fits = _fit_polished(d, [((t["term"],), []) for t in near], nominal, fit_all, jobs, progress, seconds)
    n = d.n
    for t, fit in zip(near, fits):
        lead = dict(t, stability=None)
        if fit.error:
            out.leads.append(dict(lead, why=f"a near miss of the regression (evidence {t['evidence']:.0f}); its fit failed: {fit.error}"))
            continue
        stab = plateau_stability(nominal, fit, n)
        lead["stability"] = stab
        prev = out.verified
        over = prev is None or prev.error or (fit.adequate and not prev.adequate) or fit.bic(n) < prev.bic(n) - PRUNE_BIC
        if stab >= STABLE and nominal.bic(n) - fit.bic(n) > PRUNE_BIC and over:
            if prev is not None and not prev.error:
                for other in out.leads:
                    if other["term"] in prev.effects:
                        other["why"] += f"; the near miss {t['term']} fits better (reduced chi^2 {fit.reduced_chi2:.3g})"
                if out.near_miss in prev.effects:
                    first = next(x for x in near if x["term"] == out.near_miss)
                    out.leads.append(dict(first, stability=out.stability.get(out.near_miss), why=(
                        f"a near miss of the regression; through the simulation: reduced chi^2 {prev.reduced_chi2:.3g}, "
                        f"where the near miss {t['term']} reaches {fit.reduced_chi2:.3g}")))
            out.verified, out.near_miss = fit, t["term"]
            out.stability = {t["term"]: stab}
            continue
        why = (f"a near miss of the regression (evidence {t['evidence']:.0f}, {100 * t['share_removed']:.2g}% of the residual "
               f"power); through the simulation: reduced chi^2 {fit.reduced_chi2:.3g}, evidence stable in {100 * stab:.0f}% of the "
               f"plateau resamples")
        out.leads.append(dict(lead, why=why))


PLATEAU_RESAMPLES = 200


def plateau_stability(base, fit, n: int, seed: int = 0) -> float:
    """The share of bootstrap resamples of the plateaus (with replacement) in which ``fit`` keeps
    strong evidence (PRUNE_BIC, with its extra coordinates' ln n) over ``base``: the chi^2 each
    plateau gains, reweighted."""
    gain = np.sum(base.z**2 - fit.z**2, axis=1)  # per plateau
    need = PRUNE_BIC + (fit.k - base.k) * math.log(n) - (base.prior_chi2 - fit.prior_chi2)
    rng = np.random.default_rng(seed)
    m = len(gain)
    w = np.stack([np.bincount(rng.integers(0, m, m), minlength=m) for _ in range(PLATEAU_RESAMPLES)])
    return float(np.mean(w @ gain > need))


@contextmanager
def _swapped(d, **values):
    """The diagnosis's attributes set to ``values`` for the fits inside, then restored (the fits
    are pickled with the diagnosis to the worker processes, so they read what it holds)."""
    old = {k: getattr(d, k) for k in values}
    for k, v in values.items():
        setattr(d, k, v)
    try:
        yield
    finally:
        for k, v in old.items():
            setattr(d, k, v)


def _fit_polished(d, tasks: list, nominal, fit_all, jobs: int, progress, seconds: dict) -> list:
    """The verification fits of ``tasks`` ((terms, parts) each), and each that does not reach the
    noise once more from its own end point: a large shaft-locked force leaves a narrow valley in
    the phase, eccentricity and force that one capped least squares does not reach the floor of."""
    fits = fit_all(d, jobs, tasks, nominal, progress, seconds)
    direct = [(names, [part]) for names, parts in tasks if not parts for part in _estimate_parts(d, names, nominal)]
    if direct:
        for f in fit_all(d, jobs, direct, nominal, progress, seconds, grid=False):
            i = next(i for i, g in enumerate(fits) if g.effects == f.effects)
            if not f.error and (fits[i].error or f.cost < fits[i].cost):
                fits[i] = f
    redo = [(f.effects, [f]) for f in fits if not f.error and not f.adequate]
    if redo:
        with _swapped(d, max_nfev=POLISH_NFEV):
            again = {f.effects: f for f in fit_all(d, jobs, redo, nominal, progress, seconds, grid=False)}
        fits = [again[f.effects] if f.effects in again and not again[f.effects].error and again[f.effects].cost < f.cost
                else f for f in fits]
    return fits


def _estimate_parts(d, names: tuple, nominal) -> list:
    """Starts for a fit on every plateau at once: the regression's estimate of the terms with the
    config's calibration (at the rig's mu and the nominal fit's), and with the calibration the
    regression fitted beside it. A staged fit ranks its starts on the first plateaus, where the
    nominal fit's bent calibration can look better than the estimate's: a turning stiffness of 8%
    of ks was lost so, and found from the config's calibration."""
    from ..catalogue import lookup
    from .candidates import CAL, Fit

    ctx = d.context(nominal)
    if not all(n in ctx.estimates for n in names):
        return []
    fill = {}
    for n in names:
        e = lookup(n)
        fill.update({f"{n}.{c.name}": x for c, x in zip(e.coordinates(ctx), e.starts(ctx)[0])})
    zero = {k: 0.0 for k in nominal.values if k.startswith(CAL)}
    bases = [dict(zero, mu=ctx.mu0, dphase=0.0), dict(zero, mu=nominal.mu, dphase=nominal.dphase)]
    if d.calibration_start:
        bases.append(dict(zero, **d.calibration_start))
    return [Fit(tuple(names), values=dict(b, **fill)) for b in bases]


def _prune(d, fit, nominal, fit_all, jobs: int, progress, seconds: dict):
    """Backward elimination, as a second catalogue effect needs strong evidence over the first:
    each term of a verified model with several is taken out in turn (the rest refitted from the
    model's point), and the best smaller model replaces it where the term brought less than
    PRUNE_BIC (and the smaller model reaches the noise wherever the larger one did). Returns the
    model and the terms taken out, each with why."""
    n, dropped = d.n, {}
    while len(fit.effects) > 1 and not fit.error:
        tasks = [(tuple(e for e in fit.effects if e != t), [fit]) for t in fit.effects]
        subs = [f for f in fit_all(d, jobs, tasks, nominal, progress, seconds, grid=False) if not f.error]
        if not subs:
            break
        best = min(subs, key=lambda f: f.bic(n))
        gain = best.bic(n) - fit.bic(n)
        if gain >= PRUNE_BIC or (fit.adequate and not best.adequate):
            break
        (gone,) = set(fit.effects) - set(best.effects)
        dropped[gone] = (f"the simulation does not need it: without it the model is {gain:+.1f} BIC from the one with it "
                         f"(a term needs {PRUNE_BIC:g})")
        fit = best
    return fit, dropped


def _alone(d, fit, names: tuple, dropped: dict, estimates: dict, nominal, fit_all, jobs: int, progress, seconds: dict):
    """Each selected term (``names``) of a model that does not reach the noise, fitted alone from its own
    starts: the regression's estimate of the term alone (``estimates``; two collinear terms
    regressed together can take opposite coefficients of hundreds of N) and its grid, not the
    larger model's point, whose basin a spurious partner can have bent. A selection of a real
    term and a spurious one is not lost with the pair. An adequate single replaces the pair; the
    others are kept only on lower BIC."""
    n = d.n
    with _swapped(d, term_estimates=dict(estimates)):
        singles = [f for f in _fit_polished(d, [((t,), []) for t in names], nominal, fit_all, jobs, progress, seconds)
                   if not f.error]
    ok = [f for f in singles if f.adequate]
    best = min(ok or singles, key=lambda f: f.bic(n), default=None)
    if best is None or not (best.adequate or best.bic(n) < fit.bic(n)):
        return fit, dropped
    for t in names:
        if t not in best.effects:
            dropped[t] = (f"fitted alone, {best.effects[0]} reaches reduced chi^2 {best.reduced_chi2:.3g}, against "
                          f"{fit.reduced_chi2:.3g} with {t} beside it")
    return best, dropped


def _calibration_start(d, nominal, sel) -> dict:
    """The calibration the regression fitted beside the terms (its residue coefficients), as fit
    coordinates: a start for the verification fit near the basin the regression saw (the nominal
    fit may have bent the calibration to imitate the term)."""
    res, rig, out = sel.residue, d.rig, {}
    coords = {c.name for c in d.cal_coords()}
    c = 2.0 * rig.zeta * math.sqrt(rig.kb_N_per_m * rig.mass_kg)
    pairs = {"eccentricity_m": (res["calibration.eccentricity"], rig.eccentricity_m),
             "ks_N_per_m": (res["calibration.ks"], rig.ks_N_per_m), "kb_N_per_m": (res["calibration.kb"], rig.kb_N_per_m),
             "clearance_m": (res["calibration.clearance"], rig.clearance_m), rig.damping_key: (res["calibration.damping"], c)}
    for key, (delta, value) in pairs.items():
        name = f"cal.{key}"
        if name in coords and value > 0:
            out[name] = math.log(min(max(1.0 + delta / value, 0.2), 5.0))
    out["mu"] = float(min(max(nominal.mu + res["calibration.mu"], 0.0), 1.0))
    out["dphase"] = float(min(max(res["calibration.unbalance_phase"] / rig.eccentricity_m, -0.3), 0.3))
    return out


def term_rows(fit, disc: Discovery) -> list[dict]:
    """verdict.terms: each verified term's family, parameters, 1-sigma and formula (at the fitted
    values), and its stability: in the regression's block bootstrap, or for a near miss of the
    regression, of its simulated evidence under resampling of the plateaus."""
    rows, sel = [], disc.selection
    st = getattr(sel, "state", None)
    boot = {t["term"]: t["stability"] for t in getattr(sel, "terms", [])}
    for name in fit.effects:
        term = LIBRARY[name]
        p = fit.parameters[name]
        row = {"term": name, "family": term.family, "parameters": p, "parameter_sigma": fit.sigma[name],
               "formula": term.formula(p, st)}
        if name in disc.stability:
            row["stability"], row["stability_test"] = disc.stability[name], "plateau resamples of the simulated evidence"
        elif name in boot:
            row["stability"], row["stability_test"] = boot[name], "block bootstrap of the residual-force regression"
        rows.append(row)
    return rows


def summary(disc: dict) -> str:
    """The report's discovery section in one sentence (for the CLI and the HTML page)."""
    if not disc["reconstructed"]:
        return f"The residual force was not reconstructed ({disc['why_not']}); the diagnosis rests on the features alone."
    rf = disc["residual_force"]
    picked = "; ".join(f"{t['term']} (stable in {100 * t['stability']:.0f}% of the resamples, {100 * t['share_removed']:.1f}% "
                       f"of the residual power)" for t in rf["terms"]) or "nothing"
    return (f"Residual force RMS {rf['rms_N']:.3g} N ({rf['rms_in_contact_N']:.3g} N in contact, "
            f"{rf['rms_out_of_contact_N']:.3g} N out of contact); the sparse regression selects: {picked}.")

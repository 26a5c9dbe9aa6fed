"""Physics outside the catalogue: when no calibrated catalogue model reaches the noise, the
residual force is reconstructed sample by sample, library terms are selected by sparse regression
(:mod:`.residual`), and the stable ones that the kernel can simulate are fitted through the full
simulation as candidates are. Only that fit can make a ``discovered`` verdict: the regression
proposes, the simulation decides."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..terms import LIBRARY
from .features import J
from .residual import STABLE, NotReconstructable, select_terms

POLISH_NFEV = 150  # evaluations of the verification fit's second least squares, from its own end point
PRUNE_BIC = 6.0  # a term stays in the verified model only on this much evidence (BIC) over the model without it


@dataclass
class Discovery:
    """What the search outside the catalogue found: why the force could not be reconstructed, or
    the regression's selection (every term, with stability and share), and the verification fit of
    the stable terms with a kernel slot (None if there were none)."""

    reason: str | None = None
    selection: object = None
    verified: object = None  # a Fit of the calibrated model with the stable kernel terms
    leads: list = field(default_factory=list)  # selected terms that are not verified (why in each)

    def to_dict(self) -> dict:
        out = {"reconstructed": self.reason is None}
        if self.reason:
            out["why_not"] = self.reason
        if self.selection is not None:
            out["residual_force"] = self.selection.to_dict()
        if self.verified is not None:
            out["verified_model"] = self.verified.name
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
        sel = select_terms(d.run, d.sim.theta, d.rig, nominal.mu, noise_m=getattr(d, "noise", None))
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
    if not names:
        return out
    d.term_estimates = {t["term"]: t["parameters"] for t in stable if t["kernel"]}
    d.calibration_start = _calibration_start(d, nominal, sel)
    fit = fit_all(d, jobs, [(names, [])], nominal, progress, seconds)[0]
    if not fit.error and not fit.adequate:
        # once more from its own end point: a large shaft-locked force leaves a narrow valley in the
        # phase, eccentricity and force that one capped least squares does not reach the floor of
        cap, d.max_nfev = d.max_nfev, POLISH_NFEV
        try:
            again = fit_all(d, jobs, [(names, [fit])], nominal, progress, seconds, grid=False)[0]
        finally:
            d.max_nfev = cap
        if not again.error and again.cost < fit.cost:
            fit = again
    fit, dropped = _prune(d, fit, nominal, fit_all, jobs, progress, seconds)
    for t in stable:
        if t["term"] in dropped:
            out.leads.append(dict(t, why=dropped[t["term"]]))
    out.verified = fit
    if not out.verified.adequate:
        for t in stable:
            if t["term"] in names:
                out.leads.append(dict(t, why=f"the simulation with it does not reach the noise (reduced chi^2 "
                                             f"{out.verified.reduced_chi2:.3g})"))
    return out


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


def _calibration_start(d, nominal, sel) -> dict:
    """The calibration the regression fitted beside the terms (its residue coefficients), as fit
    coordinates: a start for the verification fit near the basin the regression saw (the nominal
    fit may have bent the calibration to imitate the term)."""
    import math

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


def term_rows(fit, sel) -> list[dict]:
    """verdict.terms: each verified term's family, parameters, 1-sigma and formula (at the fitted values)."""
    rows = []
    for name in fit.effects:
        term = LIBRARY[name]
        p = fit.parameters[name]
        st = getattr(sel, "state", None)
        rows.append({"term": name, "family": term.family, "parameters": p, "parameter_sigma": fit.sigma[name],
                     "formula": term.formula(p, st)})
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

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
        sel = select_terms(d.run, d.sim.theta, d.rig, nominal.mu)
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
    fits = fit_all(d, jobs, [(names, [])], nominal, progress, seconds)
    out.verified = fits[0]
    if not out.verified.adequate:
        for t in stable:
            if t["term"] in names:
                out.leads.append(dict(t, why=f"the simulation with it does not reach the noise (reduced chi^2 "
                                             f"{out.verified.reduced_chi2:.3g})"))
    return out


def term_rows(fit, sel) -> list[dict]:
    """verdict.terms: each verified term's family, parameters, 1-sigma and formula (at the fitted values)."""
    from .residual import ForceState  # noqa: F401  (the formula reads the reconstructed state)

    rows = []
    for name in fit.effects:
        term = LIBRARY[name]
        p = fit.parameters[name]
        st = getattr(sel, "state", None)
        rows.append({"term": name, "family": term.family, "parameters": p, "parameter_sigma": fit.sigma[name],
                     "formula": term.formula(p, st)})
    return rows

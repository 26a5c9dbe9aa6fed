"""The diagnosis report: plain data with ``to_dict()`` (the JSON of ``docs/interfaces.md``), and
the arrays its figures draw, so that neither the CLI nor a plot digs into live fit objects."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .features import FEATURES, LENGTHS


@dataclass
class Orbit:
    """A stretch of one plateau: recorded, nominal and corrected orbits (m)."""

    speed: float  # rad/s
    recorded: tuple[np.ndarray, np.ndarray]
    nominal: tuple[np.ndarray, np.ndarray]
    corrected: tuple[np.ndarray, np.ndarray]
    clearance: float


@dataclass
class Figures:
    """What the diagnosis figures draw: features per plateau (recorded, nominal, corrected) and
    the orbits at the worst-fitting plateaus."""

    speeds: list[float]
    names: tuple[str, ...]
    recorded: np.ndarray
    nominal: np.ndarray
    corrected: np.ndarray
    orbits: list[Orbit]
    effect: str
    residual_force: dict = field(default_factory=dict)  # term -> the residual force against its variable, before/after
    separation: list = field(default_factory=list)  # verdict.separation: where equally good models part


class Verdict(dict):
    """The verdict: the JSON's dict, with its keys as attributes too (``verdict.effect``,
    ``verdict.adequate``, ``verdict.parameters``, ``verdict.reduced_chi2``, ...)."""

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None


@dataclass
class Report:
    """A diagnosis: the mismatch of the nominal model, the candidates, the verdict and context."""

    mismatch: list[dict]
    candidates: list[dict]
    verdict: dict
    nominal: dict
    calibration: dict  # every [rig] quantity of the verdict's model: nominal, fitted, sigma, prior_rel
    segments: str  # "plateaus" (a stepped test) or "windows" (a run-up)
    plateaus: list[dict]
    residuals: int
    noise_m: float
    seconds: float
    seconds_by_fit: dict
    figure_data: Figures | None = field(default=None, repr=False)
    corrected: dict | None = field(default=None, repr=False)  # the calibrated rig and the verdict's effects
    discovery: dict | None = None  # the search outside the catalogue (when no catalogue model reaches the noise)
    compared: dict | None = None  # what of the recording is compared: decimation, seconds kept, dwells trimmed
    cost_by_stage: dict = field(default_factory=dict)  # stage -> seconds, evaluations, kernel_steps (diagnose.costs)
    cost_by_fit: dict = field(default_factory=dict)  # fit -> the same
    config: object = field(default=None, repr=False)  # the Config it was diagnosed with (set by rubsweep.diagnose)
    source: str = ""  # the recording's file
    # the screen of the candidates before the full fits (diagnose.screen): each model's achieved and
    # predicted gain over the model it extends, and whether it was fitted in full
    screen: list = field(default_factory=list)
    _page: tuple | None = field(default=None, init=False, repr=False, compare=False)  # (name, html): drawn once

    def __post_init__(self):
        if not isinstance(self.verdict, Verdict):
            self.verdict = Verdict(self.verdict)

    def corrected_config(self) -> str | None:
        """The calibrated rig with the verdict's effects, as config TOML (``--corrected-config``);
        None where no calibrated model reaches the noise."""
        if self.corrected is None or self.config is None:
            return None
        return corrected_config_text(self, self.config, self.source or "the recording")

    def figures(self, outdir=None, title: str | None = None) -> list:
        """The diagnosis figures (features per plateau, orbits, residual force): written as PNG
        files into ``outdir`` (their paths), or without it matplotlib Figures."""
        from pathlib import Path

        from .. import plot

        if self.figure_data is None:
            return []
        title = f"{Path(self.source).name}: verdict {self.verdict['effect']}" if title is None else title
        if outdir is not None:
            Path(outdir).mkdir(parents=True, exist_ok=True)
        return plot.diagnosis_figures(self.figure_data, None if outdir is None else Path(outdir), title=title)

    def html(self) -> str:
        """The report page of ``--html``: one self-contained HTML document. Drawn once (its
        figures take seconds) and kept: a notebook shows it, and saving it draws nothing again."""
        from ..report_html import render
        from pathlib import Path

        name = Path(self.source).name if self.source else "recording"
        if self._page is None or self._page[0] != name:
            self._page = (name, render(self, name))
        return self._page[1]

    def _repr_html_(self) -> str:
        """Jupyter: the same page, in a frame of its own so that its styles stay in it."""
        import html

        return (f'<iframe srcdoc="{html.escape(self.html(), quote=True)}" style="width:100%;height:900px;'
                'border:1px solid #ccc"></iframe>')

    def to_dict(self) -> dict:
        """The report as JSON-able data; infinities (a candidate that could not be fitted) become
        null, so the JSON is strict."""
        d = {"mismatch": self.mismatch, "candidates": self.candidates, "verdict": self.verdict,
             "calibration": self.calibration, "nominal": self.nominal, "features": len(FEATURES),
             "segments": self.segments, "plateaus": self.plateaus, "residuals": self.residuals,
             "noise_m": self.noise_m, "seconds": self.seconds, "seconds_by_fit": self.seconds_by_fit,
             "cost_by_stage": self.cost_by_stage, "cost_by_fit": self.cost_by_fit, "screen": self.screen}
        if self.compared is not None:
            d["compared"] = self.compared
        if self.discovery is not None:
            d["discovery"] = self.discovery
        return _clean(d)


def _clean(v):
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    return v


def mismatch(rec: np.ndarray, sig: np.ndarray, z: np.ndarray, pls, speed: np.ndarray, top: int = 10) -> list[dict]:
    """The largest normalised residuals (|z| >= 3; z: the (plateau, feature) table) with the
    plateau's speed range, the feature, and the recorded and simulated values."""
    sim = rec + z * sig
    out = []
    for k, j in sorted(np.ndindex(z.shape), key=lambda kj: -abs(z[kj])):
        if len(out) >= top or abs(z[k, j]) < 3:
            break
        p = pls[k]
        lo_hi = [float(np.min(speed[p.i0:p.i1])), float(np.max(speed[p.i0:p.i1]))]
        out.append({"speed_rad_s": lo_hi, "feature": FEATURES[j], "recorded": float(rec[k, j]),
                    "simulated": float(sim[k, j]), "unit": "m" if j in LENGTHS else "1", "z": float(z[k, j])})
    return out


def cost_by_feature(shape, before: np.ndarray, after: np.ndarray | None) -> dict:
    """chi^2 of each feature over the plateaus, before and after."""
    zb = before ** 2
    za = after ** 2 if after is not None else zb
    return {name: {"before": float(zb[:, j].sum()), "after": float(za[:, j].sum())} for j, name in enumerate(FEATURES)}


def corrected_config_text(report: Report, cfg, source: str) -> str:
    """The calibrated rig with the verdict's dynamic effects as a config (TOML) that ``rubsweep
    map`` and ``sweep-speed`` take; the input config's sweep (or the paper's grid)."""
    from ..config import PAPER_SWEEP, toml_text

    c = report.corrected
    v = report.verdict
    rig = dict(c["rig"])
    rig.pop("uncertainty", None)
    rig["mu"] = c["mu"]
    header = [f"the rig as `rubsweep diagnose {source}` calibrated it: verdict {v['effect']} "
              f"(reduced chi^2 {v['reduced_chi2']:.3g}, adequate)"]
    header += [f"calibrated: {w}" for w in v.get("calibration_in_words", [])]
    for name, p in c["measurement_effects"].items():
        header.append(f"measurement effect {name} {p}: it changes what the probes report, not the rotor, so it is not in [effects]")
    tables = {"rig": rig}
    if c["effects"]:
        tables["effects"] = {name: p for name, p in c["effects"].items()}
    sw = cfg.sweep
    tables["sweep"] = PAPER_SWEEP if sw is None else {"omega": list(sw.omega), "mu": list(sw.mu),
                                                      "initial_conditions": sw.initial_conditions, "seed": sw.seed}
    return toml_text(tables, header)

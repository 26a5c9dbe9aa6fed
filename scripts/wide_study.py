"""Blind study on the recordings users bring, not the ones that are quick to make.

scripts/blind_study.py draws every recording from the paper's rig, at 10 kHz, 1 um of noise and
dwells of at most 2 s. Here each case draws its own rig, test and DAQ, over the ranges of the
rigs and tests rubsweep is meant for, and the diagnosis gets the rig's nominal values (its
config, with the default priors of [rig.uncertainty], as an engineer would write it), never the
truth:

* rig: mass 0.5-50 kg, first critical speed sqrt(ks/m) 100-1000 rad/s, beta = ks/kb 0.15-0.6,
  clearance 50 um-1 mm, eccentricity 0.35-0.75 of the clearance, zeta 0.02-0.08, mu 0.08-0.2,
  contact radius 10-100 mm (all but beta and zeta log-uniform);
* test: ten dwells at 0.4-1.4 times the first critical speed, each dwell 0.3-5 s (one length a
  case), ramps of 50 ms;
* DAQ: 5, 10, 12.8, 25.6 or 51.2 kHz, probe noise 0.3-5 um RMS (log-uniform), keyphasor.

Classes: none (the nominal rig), parameter (one [rig] value 8-30% off), and the catalogue effects
the independent simulator (tests/rigsim.py) knows, on a rig varied as real ones are; each
effect's severity is its paper-rig draw scaled to the case's rig (forces by ks x clearance,
lengths by the clearance, dampings by sqrt(kb m), surface speeds by rd x the critical speed).
Right and wrong as in blind_study.py; the table is also given by each axis (sample rate, dwell,
noise, mass, clearance, critical speed), with seconds per diagnosis (``--fit-jobs`` processes
each, ``--jobs`` cases side by side).

    python scripts/wide_study.py --seed 100 --per-class 2 --jobs 2 [--json out.json] [--markdown] [--cache DIR]

Keep a held-out seed: tune on one seed, report another.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "scripts"))

import blind_study as B  # noqa: E402
import rigsim  # noqa: E402
from rubsweep import config  # noqa: E402
from rubsweep.config import Rig  # noqa: E402
from rubsweep.effects import CATALOGUE  # noqa: E402
from rubsweep.errors import InputError  # noqa: E402

EFFECTS = tuple(e for e in CATALOGUE if e in rigsim.DYNAMIC | rigsim.MEASUREMENT and e != "probe_clipping")
CLASSES = ("none", "parameter", *EFFECTS)
RATES = (5_000.0, 10_000.0, 12_800.0, 25_600.0, 51_200.0)
SPEEDS = tuple(np.linspace(0.4, 1.4, 10))  # multiples of the first critical speed
PAPER = config.load(ROOT / "configs" / "paper_rig.toml").rig


def _log(rng, lo, hi) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def draw_rig(rng) -> Rig:
    """A rig's nominal values (its config)."""
    m = _log(rng, 0.5, 50.0)
    w1 = _log(rng, 100.0, 1000.0)
    beta = float(rng.uniform(0.15, 0.6))
    ks = m * w1**2
    c = _log(rng, 50e-6, 1e-3)
    return Rig(mass_kg=m, ks_N_per_m=ks, kb_N_per_m=ks / beta, eccentricity_m=c * float(rng.uniform(0.35, 0.75)),
               clearance_m=c, contact_radius_m=_log(rng, 0.01, 0.1), zeta=float(rng.uniform(0.02, 0.08)),
               mu=float(rng.uniform(0.08, 0.2)))


def scaled(effect: str, rng, rig: Rig) -> dict:
    """The effect's paper-rig draw, scaled to ``rig`` by the quantity each parameter is."""
    p = CATALOGUE[effect].draw(rng, PAPER)
    w_p, w_r = math.sqrt(PAPER.ks_N_per_m / PAPER.mass_kg), math.sqrt(rig.ks_N_per_m / rig.mass_kg)
    out = {}
    for k, v in p.items():
        if k.endswith("_N"):
            v *= rig.ks_N_per_m * rig.clearance_m / (PAPER.ks_N_per_m * PAPER.clearance_m)
        elif k.startswith("ks_"):
            v *= rig.ks_N_per_m / PAPER.ks_N_per_m
        elif k.endswith("_N_per_m"):
            v *= rig.kb_N_per_m / PAPER.kb_N_per_m
        elif k.endswith("_Ns_per_m"):
            v *= math.sqrt(rig.kb_N_per_m * rig.mass_kg / (PAPER.kb_N_per_m * PAPER.mass_kg))
        elif k.endswith("_m_per_s"):
            v *= rig.contact_radius_m * w_r / (PAPER.contact_radius_m * w_p)
        elif k.endswith("_m"):
            v *= rig.clearance_m / PAPER.clearance_m
        elif k == "mass_kg":
            v *= rig.mass_kg / PAPER.mass_kg
        out[k] = float(v)
    return out


def draw_case(rng, k: int, klass: str) -> dict:
    nominal = draw_rig(rng)
    effects, key, factor = {}, None, None
    if klass == "none":
        rig = nominal
    elif klass == "parameter":
        rig, key, factor = B.offset(rng, nominal)
        rig = replace(rig, mu=nominal.mu)
    else:
        rig = replace(B.varied(rng, nominal), mu=float(nominal.mu * rng.uniform(0.85, 1.15)))
        effects[klass] = scaled(klass, rng, rig)
    return {"k": k, "class": klass, "nominal": nominal, "rig": rig, "effects": effects, "key": key, "factor": factor,
            "fs": float(RATES[int(rng.integers(len(RATES)))]), "dwell": float(rng.uniform(0.3, 5.0)),
            "noise": _log(rng, 0.3e-6, 5e-6), "seed": int(rng.integers(1 << 30))}


def _config(rig: Rig) -> config.Config:
    """The engineer's config: the rig's nominal values, the default priors."""
    return config.from_dict({"rig": {k: v for k, v in rig.to_dict().items() if v is not None}}, "<wide study>")


def _recording(case: dict, plan) -> dict:
    """The case's recording by the independent simulator, kept in ``case["cache"]`` (a folder) where
    given: a 30 s test at 51.2 kHz takes rigsim half an hour, and a comparison of two codes on the
    same seed need not make it twice. Keyed by everything the recording depends on."""
    import hashlib

    def make():
        return rigsim.record(rigsim.from_config_rig(case["rig"], case["effects"]), *plan, fs_hz=case["fs"],
                             seed=case["seed"], noise_m=case["noise"])

    if not case.get("cache"):
        return make()
    key = repr((case["rig"], case["effects"], case["fs"], case["dwell"], case["noise"], case["seed"],
                [np.asarray(p).tolist() for p in plan]))
    f = Path(case["cache"]) / f"wide_{hashlib.sha1(key.encode()).hexdigest()[:16]}.npz"
    if not f.exists():
        cols = make()
        f.parent.mkdir(parents=True, exist_ok=True)
        part = f.with_suffix(".part.npz")
        np.savez(part, **cols)
        part.replace(f)  # whole or not at all: an interrupted study leaves no half-written recording
    with np.load(f) as c:
        return {k: c[k] for k in c.files}


def run_case(case: dict, jobs: int = 1) -> dict:
    from rubsweep.diagnose import Diagnosis, diagnose
    from rubsweep.io import RunData

    rig, w1 = case["rig"], math.sqrt(case["nominal"].ks_N_per_m / case["nominal"].mass_kg)
    plan = rigsim.stepped_plan_si(w1, speeds=SPEEDS, holds=(case["dwell"],) * len(SPEEDS))
    t0 = time.perf_counter()
    cols = _recording(case, plan)
    made = time.perf_counter() - t0
    cfg = _config(case["nominal"])  # the engineer's config: never the truth
    run = RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta={"units": "SI"}, path="<wide>", speed=cols["speed"],
                  keyphasor=cols["keyphasor"])
    out = {"case": case["k"], "class": case["class"], "effects": case["effects"], "key": case["key"],
           "factor": case["factor"], "fs": case["fs"], "dwell": case["dwell"], "noise": case["noise"],
           "mass": rig.mass_kg, "clearance": rig.clearance_m, "critical": math.sqrt(rig.ks_N_per_m / rig.mass_kg),
           "samples": len(cols["t"]), "record_s": made}
    t0 = time.perf_counter()
    try:
        rep = diagnose(run, cfg, jobs=jobs, thorough=case.get("thorough", False)).to_dict()
    except InputError as exc:  # refused, in one line: not a wrong verdict, and said so
        out.update(verdict="refused", named=[], right=False, counted=True, refused=str(exc), seconds=time.perf_counter() - t0,
                   reduced_chi2=math.nan, adequate=False)
        return out
    except Exception as exc:  # a crash is a bug to report, not a reason to lose the other cases
        out.update(verdict="error", named=[], right=False, counted=True, refused=f"{type(exc).__name__}: {exc}",
                   seconds=time.perf_counter() - t0, reduced_chi2=math.nan, adequate=False)
        return out
    out["seconds"] = time.perf_counter() - t0
    v = rep["verdict"]
    d = Diagnosis(run, cfg)
    vis = B.visibility(d, rig, case["effects"])
    named = [e["effect"] for e in v["effects"]]
    visible = sorted(e for e, s in vis.items() if s > 3)
    out.update(verdict=v["effect"], named=named, adequate=v["adequate"], reduced_chi2=v["reduced_chi2"],
               calibration_named=list(v["calibration"]), visibility=vis, compared=rep["compared"],
               fitted={e["effect"]: e["parameters"] for e in v["effects"]}, screen=rep["screen"],
               candidates=[{k: c.get(k) for k in ("effect", "bic_gain", "cost_after", "error", "indistinct")} for c in rep["candidates"]],
               nominal_cost=rep["nominal"]["cost"], cost_by_stage=rep["cost_by_stage"])
    if case["class"] in ("none", "parameter"):
        right = v["effect"] == "none"
        if case["class"] == "parameter":
            right = right and bool(v["calibration"]) and next(iter(v["calibration"])) == case["key"]
        out["counted"] = True
    else:
        out["counted"] = bool(visible)
        right = v["effect"] != "unexplained" and sorted(named) == visible
    out["right"] = bool(right)
    return out


AXES = {
    "sample rate (kHz)": ("fs", [(0, 7e3), (7e3, 2e4), (2e4, 6e4)], 1e-3),
    "dwell (s)": ("dwell", [(0, 1.0), (1.0, 2.5), (2.5, 6.0)], 1.0),
    "noise (um)": ("noise", [(0, 1e-6), (1e-6, 2.5e-6), (2.5e-6, 1e-5)], 1e6),
    "mass (kg)": ("mass", [(0, 3.0), (3.0, 15.0), (15.0, 100.0)], 1.0),
    "clearance (um)": ("clearance", [(0, 1.5e-4), (1.5e-4, 4e-4), (4e-4, 2e-3)], 1e6),
    "first critical (rad/s)": ("critical", [(0, 250.0), (250.0, 500.0), (500.0, 2000.0)], 1.0),
}


def report(results: list[dict], seed: int, wall: float, markdown: bool) -> str:
    counted = [r for r in results if r["counted"]]
    lines = [f"wide study, seed {seed}: {len(results)} recordings ({len(counted)} counted: an effect that moves no "
             f"feature by 3 sigma is not), {sum(r['right'] for r in counted)} right, "
             f"{sum(r['verdict'] == 'refused' for r in results)} refused; {wall:.0f} s", ""]
    lines += ["| class | right | verdicts |", "|---|---|---|"]
    by = defaultdict(list)
    for r in results:
        by[r["class"]].append(r)
    for klass in CLASSES:
        rs = by.get(klass, [])
        if rs:
            c = [r for r in rs if r["counted"]]
            verdicts = defaultdict(int)
            for r in rs:
                verdicts["+".join(r["named"]) or r["verdict"]] += 1
            lines.append(f"| {klass} | {sum(r['right'] for r in c)} of {len(c)} | "
                         + ", ".join(f"{k} {n}" for k, n in sorted(verdicts.items(), key=lambda t: -t[1])) + " |")
    lines += ["", "| axis | range | right | seconds (median, max) |", "|---|---|---|---|"]
    for name, (key, bins, scale) in AXES.items():
        for lo, hi in bins:
            rs = [r for r in counted if lo <= r[key] < hi]
            if rs:
                s = [r["seconds"] for r in rs]
                lines.append(f"| {name} | {lo * scale:g}-{hi * scale:g} | {sum(r['right'] for r in rs)} of {len(rs)} | "
                             f"{np.median(s):.0f}, {max(s):.0f} |")
    lines += ["", "| case | class | truth | kHz | dwell s | noise um | mass kg | clearance um | critical rad/s | samples | "
              "verdict | reduced chi^2 | right | seconds |", "|" + "---|" * 14]
    for r in sorted(results, key=lambda r: r["case"]):
        truth = ", ".join(f"{e} {{{', '.join(f'{k}={v:.3g}' for k, v in p.items())}}}" for e, p in r["effects"].items())
        if r["key"]:
            truth = f"{r['key']} x{r['factor']:.2f}"
        lines.append(f"| {r['case']} | {r['class']} | {truth or '-'} | {r['fs'] / 1e3:g} | {r['dwell']:.2f} | {r['noise'] * 1e6:.2f} | "
                     f"{r['mass']:.3g} | {r['clearance'] * 1e6:.0f} | {r['critical']:.0f} | {r['samples']:,} | "
                     f"{'+'.join(r['named']) or r['verdict']} | {r['reduced_chi2']:.2f} | "
                     f"{'yes' if r['right'] else ('no' if r['counted'] else 'not counted')} | {r['seconds']:.0f} |")
    for r in results:
        if r.get("refused"):
            lines.append(f"\ncase {r['case']} {r['verdict']}: {r['refused']}")
    text = "\n".join(lines)
    return text if markdown else text.replace("|", " ")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--per-class", type=int, default=2)
    ap.add_argument("--jobs", type=int, default=2, help="cases side by side")
    ap.add_argument("--fit-jobs", type=int, default=1, help="processes of each diagnosis (its --jobs)")
    ap.add_argument("--cases", default="", help="comma-separated case numbers to run (of the same draw)")
    ap.add_argument("--json", default="")
    ap.add_argument("--thorough", action="store_true", help="fit every candidate in full: what the screen would have dropped")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--cache", default="", help="a folder to keep the recordings in between runs (rigsim is slow at 51.2 kHz)")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    cases = [draw_case(rng, k, c) for k, c in enumerate(c for _ in range(args.per_class) for c in CLASSES)]
    for c in cases:
        c["thorough"] = args.thorough
        c["cache"] = args.cache
    results, wall = B.run_all(cases, run_case, args)
    print(report(results, args.seed, wall, args.markdown))


if __name__ == "__main__":
    main()

"""Blind study of the search outside the catalogue (`discovered` verdicts) on recordings whose truth
the diagnosis is not told; it always gets the nominal rig of configs/paper_rig.toml.

Classes:

* none              the nominal rig, nothing else (no `discovered` verdict may come)
* support_cubic     a hardening (or softening) support, random k3   } made by rubsweep's kernel with
* damping_cubic     nonlinear support damping, random c3            } the library term switched on,
* shaft_force_1x    a bow: a shaft-locked force, random size/phase  } one family at a time
* shaft_stiffness_2x  a stiffness turning with the shaft (a crack), random dk/phase  } the same, drawn
* contact_power     a contact law kb r0 (pen/r0)^p, random p                          } from a second
* friction_speed    friction rising with the sliding speed, random slope              } generator, so
* friction_load     friction rising with the normal force, random slope               } the cases above
                                                                                        stay as they were
* bore_harmonic     an elliptical bore (random a, angle), by the independent simulator (the kernel's
                    bore slot is not what made it)
* support_deadband  a support with a clearance of its own (piecewise linear beyond a gap), by the
                    independent simulator: no library term expresses it exactly

    python scripts/discovery_study.py [--seed 0] [--per-class 2] [--jobs 2] [--json out.json]

A kernel class counts only where its term changes the recording by more than 3 sigma (against
the same rig without it; a friction term against the closest constant mu); the others are listed
apart. "Right": a kernel class: the verdict is `discovered` with the right term, and its parameters come
with the error against the truth (a bore's angle modulo 360/k deg, a turning stiffness' phase modulo
180 deg, a friction's slope as mu1 / v_ref or mu2 / F_ref, since the fit picks its own reference);
bore_harmonic: the same;
support_deadband: `unexplained`, or `discovered` support_cubic as a labelled proxy (counted apart);
none: verdict none (never `discovered`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import rigsim  # noqa: E402
from rubsweep import config  # noqa: E402
from rubsweep.diagnose import diagnose  # noqa: E402
from rubsweep.errors import InputError  # noqa: E402
from rubsweep.io import RunData  # noqa: E402
from rubsweep.synth import recording, stepped_plan  # noqa: E402
from rubsweep.terms import LIBRARY  # noqa: E402

NEW = ("shaft_stiffness_2x", "contact_power", "friction_speed", "friction_load")
KERNEL = ("support_cubic", "damping_cubic", "shaft_force_1x", *NEW)
CLASSES = ("none", "support_cubic", "damping_cubic", "shaft_force_1x", "bore_harmonic", "support_deadband")
SLOPES = {"mu1": "v_ref_m_per_s", "mu2": "f_ref_N"}  # a friction's slope and its reference
VISIBLE = 3.0  # sigmas: a term that changes the recording by less is not counted (the rule)


def draw_case(rng, k: int, klass: str, rig) -> dict:
    p = {}
    if klass in KERNEL:
        p = LIBRARY[klass].draw(rng, rig)
    elif klass == "bore_harmonic":
        p = {"order": 2, "amplitude": float(rng.uniform(0.05, 0.15)), "angle_deg": float(rng.uniform(-90, 90))}
    elif klass == "support_deadband":
        p = {"gap_m": float(rng.uniform(0.3, 0.6)) * rig.clearance_m, "stiffness_N_per_m": float(rng.uniform(0.2, 0.5)) * rig.ks_N_per_m}
    return {"k": k, "class": klass, "params": p, "seed": int(rng.integers(1 << 30))}


def make_recording(case: dict, rig):
    klass, p = case["class"], case["params"]
    if klass in ("bore_harmonic", "support_deadband"):
        cols = rigsim.record(rigsim.from_config_rig(rig, {klass: p}), *rigsim.stepped_plan_si(rig.omega0), seed=case["seed"])
        return cols, "rigsim"
    cols, _ = recording(rig.model(rig.mu), rig, *stepped_plan(rig), effect=None if klass == "none" else klass,
                        params=p, seed=case["seed"])
    return cols, "kernel"


def visibility(d, rig, klass: str, p: dict) -> float:
    """How much the term alone changes the recording's features, in their sigmas (noise-free, the
    kernel through the recording's speed history); a friction term against the constant friction
    that comes closest (mu is always fitted: what a constant mu gives is not the term's to show)."""
    term = LIBRARY[klass]
    m0 = rig.model(rig.mu)
    ft = d.features(*d.sim.simulate(rig, term.apply(m0, rig, p)))

    def sigmas(m):
        return float(np.max(np.abs(((ft - d.features(*d.sim.simulate(rig, m))) / d.sig)[d.active])))

    out = sigmas(m0)
    if term.family == "friction":
        for mu in np.linspace(0.5 * rig.mu, 1.5 * rig.mu, 41):
            out = min(out, sigmas(rig.model(float(mu))))
    return out


def run_case(case: dict) -> dict:
    cfg = config.load(ROOT / "configs" / "paper_rig.toml")
    rig = cfg.rig
    cols, source = make_recording(case, rig)
    run = RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta={"units": "SI"}, path="<blind>", speed=cols["speed"],
                  keyphasor=cols["keyphasor"])
    t0 = time.perf_counter()
    try:
        rep = diagnose(run, cfg, jobs=1).to_dict()
    except InputError as exc:  # a draw whose recording is not one (a softening support the orbit escapes)
        return {"case": case["k"], "class": case["class"], "params": case["params"], "rejected": str(exc)}
    seconds = time.perf_counter() - t0
    vis = None
    if case["class"] in KERNEL:
        from rubsweep.diagnose.candidates import Diagnosis

        vis = visibility(Diagnosis(run, cfg), rig, case["class"], case["params"])
    v = rep["verdict"]
    disc = rep.get("discovery") or {}
    leads = [lead["term"] for lead in (v.get("unexplained") or {}).get("leads", [])]
    selected = [t["term"] for t in (disc.get("residual_force") or {}).get("terms", [])]
    terms = {t["term"]: t for t in v.get("terms", [])}
    klass = case["class"]
    proxy = False
    if klass == "none":
        right = v["effect"] == "none"
    elif klass in KERNEL:
        right = v["effect"] == "discovered" and list(terms) == [klass]
    elif klass == "bore_harmonic":
        right = v["effect"] == "discovered" and list(terms) == ["bore_harmonic"]
    else:  # support_deadband: no exact term
        proxy = v["effect"] == "discovered" and list(terms) == ["support_cubic"]
        right = v["effect"] == "unexplained" or proxy
    errors = {}
    if klass in KERNEL + ("bore_harmonic",) and klass in terms:
        # an angle modulo its period: 360 deg, 360 / k for a bore of k lobes, 180 for a turning stiffness
        period = {"bore_harmonic": 360.0 / case["params"].get("order", 1), "shaft_stiffness_2x": 180.0}.get(klass, 360.0)
        got_p = terms[klass]["parameters"]
        for key, truth in case["params"].items():
            if key == "order" or key in SLOPES.values():
                continue
            got = got_p[key]
            if key in SLOPES:  # the slope per unit of the variable, whatever reference each side took
                ref = SLOPES[key]
                got, truth = got / got_p[ref], truth / case["params"][ref]
            errors[key] = abs((got - truth + period / 2) % period - period / 2) if key.endswith("_deg") else abs(got / truth - 1)
    return {"case": case["k"], "class": klass, "source": source, "params": case["params"], "visibility": vis, "verdict": v["effect"],
            "model": v["model"], "adequate": v["adequate"], "reduced_chi2": v["reduced_chi2"], "terms": terms,
            "selected": selected, "leads": leads, "why_not": disc.get("why_not"), "right": bool(right), "proxy": proxy,
            "errors": errors, "seconds": seconds, "sentence": v.get("sentence", "")}


def report(results: list[dict], seed: int, wall: float) -> None:
    print(f"discovery study: {len(results)} recordings (seed {seed}), {wall:.0f} s")
    for r in results:
        if "rejected" in r:
            print(f"  not counted, the diagnosis rejected the recording: case {r['case']} ({r['class']}, {r['params']}): {r['rejected']}")
    results = [r for r in results if "rejected" not in r]
    by = defaultdict(list)
    for r in results:
        by[r["class"]].append(r)
    for klass in CLASSES + NEW:
        rs = by.get(klass, [])
        if not rs:
            continue
        right = sum(r["right"] for r in rs)
        print(f"  {klass:18s} right {right}/{len(rs)}" + (f" (proxies {sum(r['proxy'] for r in rs)})" if any(r["proxy"] for r in rs) else ""))
        for r in rs:
            err = ", ".join(f"{k} {v:.3f}" for k, v in r["errors"].items())
            seen = "" if r.get("visibility") is None else f" [{r['visibility']:.1f} sigma]"
            print(f"      case {r['case']:2d}{seen}: {r['verdict']:12s} model {r['model']:20s} rchi2 {r['reduced_chi2']:.3g}"
                  f"{'' if r['adequate'] else ' (not adequate)'}; "
                  f"selected {r['selected']}; leads {r['leads']}" + (f"; errors {err}" if err else "")
                  + (f"; not reconstructed: {r['why_not']}" if r["why_not"] else ""))
    kern = [r for r in results if r["class"] in KERNEL + ("bore_harmonic",)]
    hidden = [r for r in kern if r.get("visibility") is not None and r["visibility"] <= VISIBLE]
    kern = [r for r in kern if r not in hidden]
    if hidden:
        print(f"  not counted, the term changes the recording by {VISIBLE:g} sigma or less: "
              + ", ".join(f"case {r['case']} ({r['class']}, {r['visibility']:.1f} sigma, verdict {r['verdict']})" for r in hidden))
    if kern:
        print(f"  right family on the kernel classes where the term shows (> {VISIBLE:g} sigma; the bore always): "
              f"{sum(r['right'] for r in kern)} of {len(kern)}")
        errs = [e for r in kern if r["right"] for k, e in r["errors"].items() if not k.endswith("_deg")]
        if errs:
            print(f"  parameter errors (relative): median {np.median(errs):.3f}, max {np.max(errs):.3f}")
    none = by.get("none", [])
    print(f"  discovered on no-effect recordings: {sum(r['verdict'] == 'discovered' for r in none)} of {len(none)}")
    secs = [r["seconds"] for r in results]
    print(f"  time per diagnosis (one core): median {np.median(secs):.0f} s, max {np.max(secs):.0f} s; "
          f"discovered: median {np.median([r['seconds'] for r in results if r['verdict'] == 'discovered'] or [math.nan]):.0f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--per-class", type=int, default=2)
    ap.add_argument("--classes", default="")
    ap.add_argument("--jobs", type=int, default=2, help="cases side by side")
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    rig = config.load(ROOT / "configs" / "paper_rig.toml").rig
    rng = np.random.default_rng(1000 + args.seed)
    cases = [draw_case(rng, k, c, rig) for k, c in enumerate(c for _ in range(args.per_class) for c in CLASSES)]
    rng_new = np.random.default_rng(2000 + args.seed)  # the classes added later, from their own stream
    cases += [draw_case(rng_new, len(cases) + k, c, rig) for k, c in enumerate(c for _ in range(args.per_class) for c in NEW)]
    if args.classes:
        cases = [c for c in cases if c["class"] in args.classes.split(",")]
    from joblib import Parallel, delayed

    t0 = time.perf_counter()
    results = Parallel(n_jobs=args.jobs)(delayed(run_case)(c) for c in cases)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float))
    report(results, args.seed, time.perf_counter() - t0)


if __name__ == "__main__":
    main()

"""Blind study of `rubsweep diagnose`: recordings with one hidden effect each (or none), random
severity, random rig variations and noise seeds; the diagnosis sees only the recording and the
nominal rig. Prints the confusion matrix, parameter errors and the time per diagnosis.

    python scripts/blind_study.py [--n 36] [--jobs 2] [--seed 0] [--cases 6,17] [--json out.json]

``--cases`` reruns chosen cases of the same draw (the case numbers are stable for a seed);
``--json`` keeps every case's truth, verdict and candidate table for a closer look.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter, defaultdict
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rubsweep import config  # noqa: E402
from rubsweep.diagnose import CANDIDATES, Diagnosis, diagnose  # noqa: E402
from rubsweep.effects import CATALOGUE, stribeck_mu  # noqa: E402
from rubsweep.io import RunData  # noqa: E402
from rubsweep.synth import recording, stepped_plan  # noqa: E402

CLASSES = ("none",) + CANDIDATES


def draw_case(rng: np.random.Generator, k: int) -> dict:
    """Case k: effect by turns (so every class appears), severity and rig drawn at random."""
    effect = CLASSES[k % len(CLASSES)]
    base = config.load(ROOT / "configs" / "paper_rig.toml").rig
    rig = replace(base, mu=float(rng.uniform(0.10, 0.14)), zeta=float(base.zeta * rng.uniform(0.8, 1.2)),
                  clearance_m=float(base.clearance_m * rng.uniform(0.9, 1.1)),
                  eccentricity_m=float(base.eccentricity_m * rng.uniform(0.9, 1.1)))
    p = CATALOGUE[effect].draw(rng, rig) if effect != "none" else {}
    return {"k": k, "effect": effect, "params": {k2: float(v) for k2, v in p.items()}, "rig": rig, "seed": int(rng.integers(1 << 30)),
            "u": float(rng.uniform(0.6, 0.95))}


def run_case(case: dict) -> dict:
    rig = case["rig"]
    cfg = config.Config(model=rig.model(rig.mu), rig=rig)
    effect = None if case["effect"] == "none" else case["effect"]
    eff = CATALOGUE.get(effect)
    params = dict(case["params"])
    plan = stepped_plan(rig)
    if eff is not None and eff.needs_clean_recording:
        clean, _ = recording(rig.model(rig.mu), rig, *plan, seed=case["seed"], noise_m=0.0)
        params = eff.finish(params, clean, case["u"])
    cols, meta = recording(rig.model(rig.mu), rig, *plan, seed=case["seed"], effect=effect, params=params)
    meta.pop("noise_m", None)
    run = RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta=meta, path="<blind>", speed=cols["speed"],
                  keyphasor=cols["keyphasor"])
    t0 = time.perf_counter()
    rep = diagnose(run, cfg).to_dict()
    seconds = time.perf_counter() - t0
    # how much the effect changes the recording, in noise sigmas (noise-free, same measuring chain)
    d = Diagnosis(run, cfg)
    m0 = rig.model(rig.mu)
    xn, yn = d.sim.simulate(m0)
    if eff is None:
        xt, yt = xn, yn
    else:
        chain = ((eff, params),) if eff.kind == "measurement" else ()
        xt, yt = d.sim.simulate(eff.apply(m0, rig, params), chain)
    fn, ft = d.features(xn, yn), d.features(xt, yt)
    visible = float(np.max(np.abs((ft - fn) / d.sig)))
    curve_error = None
    if case["effect"] == "stribeck_friction" == rep["verdict"]["effect"]:
        # what the test can fix: the friction law over the sliding speeds it runs at
        v = np.linspace(*d.sliding_speeds, 20)
        law = lambda p: stribeck_mu(v, p["mu_static"], p["mu_kinetic"], p["v_stribeck_m_per_s"])  # noqa: E731
        curve_error = float(np.max(np.abs(law(rep["verdict"]["parameters"]) / law(params) - 1)))
    return {"case": case["k"], "truth": case["effect"], "params": params, "verdict": rep["verdict"]["effect"],
            "fitted": rep["verdict"]["parameters"], "sigma": rep["verdict"].get("parameter_sigma", {}), "seconds": seconds, "visibility_sigma": visible, "curve_error": curve_error,
            "candidates": rep["candidates"], "nominal": rep["nominal"]}


def param_error(truth: dict, fitted: dict) -> dict:
    out = {}
    for k, v in truth.items():
        if k not in fitted:
            continue
        if k.endswith("_deg"):
            out[k] = abs((fitted[k] - v + 180) % 360 - 180)  # degrees
        elif k in ("dx_m", "dy_m"):
            norm = math.hypot(truth["dx_m"], truth["dy_m"])
            out[k] = abs(fitted[k] - v) / norm
        else:
            out[k] = abs(fitted[k] / v - 1) if v else abs(fitted[k])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=36)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cases", default="", help="comma-separated case numbers to run (of the same draw)")
    ap.add_argument("--json", default="", help="write every case's result here")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    cases = [draw_case(rng, k) for k in range(args.n)]
    if args.cases:
        cases = [cases[int(k)] for k in args.cases.split(",")]
    from joblib import Parallel, delayed

    t0 = time.perf_counter()
    results = Parallel(n_jobs=args.jobs)(delayed(run_case)(c) for c in cases)
    wall = time.perf_counter() - t0
    conf = defaultdict(Counter)
    for r in results:
        conf[r["truth"]][r["verdict"]] += 1
    labels = list(CLASSES)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float))
    print(f"blind study: {len(results)} recordings (seed {args.seed}), {wall:.0f} s on {args.jobs} jobs")
    print("confusion matrix (rows: hidden effect, columns: verdict)")
    short = {c: c[:8] for c in labels}
    print(f"{'':20s}" + "".join(f"{short[c]:>9s}" for c in labels))
    for t in labels:
        print(f"{t:20s}" + "".join(f"{conf[t][v]:9d}" for v in labels))
    vis = [r for r in results if r["truth"] == "none" or r["visibility_sigma"] > 3]
    right = sum(r["verdict"] == r["truth"] for r in vis)
    false_pos = sum(r["verdict"] != "none" for r in results if r["truth"] == "none")
    n_none = sum(r["truth"] == "none" for r in results)
    print(f"right effect (or none) where the effect changes the recording by > 3 sigma: {right} of {len(vis)} "
          f"({100 * right / max(len(vis), 1):.0f}%)")
    print(f"false effects on the no-effect recordings: {false_pos} of {n_none}")
    missed = [r for r in vis if r["verdict"] != r["truth"]]
    if missed:
        print("missed: " + ", ".join(f"case {r['case']} {r['truth']} ({r['visibility_sigma']:.0f} sigma) -> {r['verdict']}"
                                     for r in missed))
    hidden = [r for r in results if r["truth"] != "none" and r["visibility_sigma"] <= 3]
    if hidden:
        print(f"effects below 3 sigma (not counted): {len(hidden)}: " + ", ".join(
            f"{r['truth']} ({r['visibility_sigma']:.1f} sigma -> {r['verdict']})" for r in hidden))
    print("parameter errors of correct verdicts (relative; angles in degrees; offsets relative to |d|):")
    errs = defaultdict(list)
    for r in results:
        if r["verdict"] == r["truth"] != "none":
            for k, e in param_error(r["params"], r["fitted"]).items():
                sg = (r.get("sigma") or {}).get(k)
                v = r["params"][k]
                # determined: the fit's own 1-sigma is under 15% of the value (angles: 10 deg)
                rel = None if sg is None else (sg if k.endswith("_deg") else sg / max(abs(v), 1e-300))
                det = rel is not None and rel < (10.0 if k.endswith("_deg") else 0.15)
                miss = e if k.endswith("_deg") else abs(r["fitted"][k] - v)
                covered = sg is not None and miss <= 2 * sg
                errs[(r["truth"], k)].append((e, det, covered))
    for (eff, k), es in sorted(errs.items()):
        e = np.array([x[0] for x in es])
        nd = sum(x[1] for x in es)
        nc = sum(x[2] for x in es)
        print(f"  {eff:20s} {k:22s} median {np.median(e):.3f}  max {np.max(e):.3f}  (n = {len(es)}; "
              f"determined {nd}, truth within 2 sigma {nc})")
    ce = [r["curve_error"] for r in results if r.get("curve_error") is not None]
    if ce:
        print(f"  stribeck_friction    mu(v) over the test's sliding speeds: median {np.median(ce):.3f}  max {np.max(ce):.3f}"
              f"  (n = {len(ce)})")
    secs = [r["seconds"] for r in results]
    print(f"time per diagnosis: median {np.median(secs):.1f} s, max {np.max(secs):.1f} s (one core each)")


if __name__ == "__main__":
    main()

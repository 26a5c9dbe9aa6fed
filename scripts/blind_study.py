"""Blind study of `rubsweep diagnose` on recordings whose truth it is not told.

The diagnosis always gets the nominal rig of configs/paper_rig.toml, never the truth. Recordings
come from the independent simulator of tests/rigsim.py (scipy solve_ivp on the SI equations,
regularised friction, started from rest) wherever it knows the physics, else from rubsweep's own
kernel (a stator mount). Classes:

* none            the nominal rig, nothing else
* parameter       one [rig] value (e, zeta, ks, kb, R0) off by 8-30%, nothing else
* <effect>        each catalogue effect, on a rig varied at random as a real one is (mu 0.10-0.14,
                  zeta +-20%, clearance and eccentricity +-10%)
* offset+effect   a catalogue effect on top of a parameter offset of 8-30%
* two_effects     two catalogue effects at once, on a varied rig
* run_up          a continuous run-up 100 -> 500 rad/s over 12 s (no plateau), none or one effect

    python scripts/blind_study.py [--seed 0] [--per-class 3] [--classes none,parameter] [--jobs 2] [--json out.json]
                                  [--hold-s 1.4]   # every dwell 1.4 s: the 12 s stepped test of a user

"Right": none/parameter: the verdict is none (and for a parameter draw the offset quantity is the
largest change of verdict.calibration); an effect class: the verdict names exactly the effects that
change the recording by more than 3 sigma (the others are not counted, as before). Times are per
diagnosis on one core (cases run side by side); `--jobs 1 --fit-jobs 2` runs the cases one at a
time, each with two processes, as `rubsweep diagnose --jobs 2` does: the time a user sees.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter, defaultdict
from dataclasses import replace
from itertools import combinations
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import rigsim  # noqa: E402
from rubsweep import config  # noqa: E402
from rubsweep.diagnose import Diagnosis, diagnose  # noqa: E402
from rubsweep.effects import CATALOGUE, measuring_order, stribeck_mu  # noqa: E402
from rubsweep.io import RunData  # noqa: E402
from rubsweep.synth import recording  # noqa: E402

PARAMETERS = ("eccentricity_m", "zeta", "ks_N_per_m", "kb_N_per_m", "clearance_m")
CLASSES = ("none", "parameter", *CATALOGUE, "offset+effect", "two_effects", "run_up")
RUN_UP = (100.0, 500.0, 12.0)  # rad/s from, to, s


def nominal_rig():
    return config.load(ROOT / "configs" / "paper_rig.toml").rig


def varied(rng, base):
    """A rig as real ones differ from their nominal values (as the earlier study drew them)."""
    return replace(base, mu=float(rng.uniform(0.10, 0.14)), zeta=float(base.zeta * rng.uniform(0.8, 1.2)),
                   clearance_m=float(base.clearance_m * rng.uniform(0.9, 1.1)),
                   eccentricity_m=float(base.eccentricity_m * rng.uniform(0.9, 1.1)))


def offset(rng, base):
    """One [rig] value off by 8-30% either way, mu 0.10-0.14."""
    key = PARAMETERS[int(rng.integers(len(PARAMETERS)))]
    f = 1.0 + float(rng.choice([-1, 1])) * float(rng.uniform(0.08, 0.30))
    return replace(base, **{key: getattr(base, key) * f}, mu=float(rng.uniform(0.10, 0.14))), key, f


def draw_case(rng: np.random.Generator, k: int, klass: str) -> dict:
    base = nominal_rig()
    effects, key, factor, plan = {}, None, None, "stepped"
    if klass == "none":
        rig = base
    elif klass == "parameter":
        rig, key, factor = offset(rng, base)
    elif klass in CATALOGUE:
        rig = varied(rng, base)
        effects[klass] = CATALOGUE[klass].draw(rng, rig)
    elif klass == "offset+effect":
        rig, key, factor = offset(rng, base)
        e = list(CATALOGUE)[int(rng.integers(len(CATALOGUE)))]
        effects[e] = CATALOGUE[e].draw(rng, rig)
    elif klass == "two_effects":
        rig = varied(rng, base)
        pairs = list(combinations(CATALOGUE, 2))
        for e in pairs[int(rng.integers(len(pairs)))]:
            effects[e] = CATALOGUE[e].draw(rng, rig)
    elif klass == "run_up":
        rig = varied(rng, base)
        plan = "run_up"
        names = ["none", *[e for e in CATALOGUE if e != "stator_mount"]]
        e = names[int(rng.integers(len(names)))]
        if e != "none":
            effects[e] = CATALOGUE[e].draw(rng, rig)
    else:
        raise ValueError(klass)
    return {"k": k, "class": klass, "rig": rig, "effects": {e: {a: float(b) for a, b in p.items()} for e, p in effects.items()},
            "key": key, "factor": factor, "plan": plan, "seed": int(rng.integers(1 << 30)), "u": float(rng.uniform(0.6, 0.95))}


def make_recording(case: dict):
    """The recording (and the effects' final parameters), by the independent simulator where it
    knows every effect, else by the kernel."""
    rig, effects = case["rig"], dict(case["effects"])
    for e, p in list(effects.items()):
        if CATALOGUE[e].needs_clean_recording:  # clipping: a share of the clean recording's peak
            clean = _record(rig, {k: v for k, v in effects.items() if k != e}, case, noise=0.0)
            effects[e] = CATALOGUE[e].finish(p, clean, case["u"])
    return _record(rig, effects, case), effects


def _record(rig, effects, case, noise=1e-6):
    independent = all(e in rigsim.DYNAMIC | rigsim.MEASUREMENT for e in effects)
    if case["plan"] == "run_up":
        prof = rigsim.run_up_si(*RUN_UP)
    elif case.get("hold_s"):  # every dwell held this long (--hold-s)
        prof = rigsim.stepped_plan_si(rig.omega0, holds=(case["hold_s"],) * 8)
    else:
        prof = rigsim.stepped_plan_si(rig.omega0)
    if independent:
        cols = rigsim.record(rigsim.from_config_rig(rig, effects), *prof, seed=case["seed"], noise_m=noise)
        cols["source"] = "rigsim"
        return cols
    # the kernel (the stator mount's own degrees of freedom): effects stacked on the model
    m = rig.model(rig.mu)
    dyn = [(CATALOGUE[e], p) for e, p in effects.items() if CATALOGUE[e].kind == "dynamic"]
    for eff, p in dyn:
        m = eff.apply(m, rig, p)
    meas = measuring_order((CATALOGUE[e], p) for e, p in effects.items() if CATALOGUE[e].kind == "measurement")
    tau, om = (prof[0] * rig.omega0, prof[1] / rig.omega0)
    cols, _ = recording(m, rig, tau, om, seed=case["seed"], noise_m=noise)
    theta = None
    for e, p in meas:
        if theta is None:
            from rubsweep.identify import unbalance_angle

            run = RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta={"units": "SI"}, path="", speed=cols["speed"],
                          keyphasor=cols["keyphasor"])
            theta = unbalance_angle(run, rig.unbalance_phase_deg)[0]
        cols["x"], cols["y"] = e.measure(cols["x"], cols["y"], theta, p)
    cols["source"] = "kernel"
    return cols


def visibility(d: Diagnosis, rig, effects: dict) -> dict:
    """How much each effect alone changes the recording's features, in their sigmas (noise-free,
    the kernel through the recording's speed history, on the true rig); a friction law, against
    the constant friction between its static and kinetic values that comes closest."""
    m0 = rig.model(rig.mu)
    xn, yn = d.sim.simulate(rig, m0)
    fn = d.features(xn, yn)
    out = {}
    for e, p in effects.items():
        eff = CATALOGUE[e]
        chain = ((eff, p),) if eff.kind == "measurement" else ()
        xt, yt = d.sim.simulate(rig, eff.apply(m0, rig, p), chain)
        ft = d.features(xt, yt)
        out[e] = float(np.max(np.abs(((ft - fn) / d.sig)[d.active])))
        if eff.owns_mu:
            # a friction law against the Coulomb friction that imitates it best: mu is always
            # fitted, so only what no constant mu gives is the law's to show
            for mu in np.linspace(p["mu_kinetic"], p["mu_static"], 41):
                xc, yc = d.sim.simulate(rig, rig.model(float(mu)))
                out[e] = min(out[e], float(np.max(np.abs(((ft - d.features(xc, yc)) / d.sig)[d.active]))))
    return out


def run_case(case: dict, jobs: int = 1) -> dict:
    cfg = config.load(ROOT / "configs" / "paper_rig.toml")  # the nominal rig: never the truth
    cols, effects = make_recording(case)
    run = RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta={"units": "SI"}, path="<blind>", speed=cols["speed"],
                  keyphasor=cols["keyphasor"])
    t0 = time.perf_counter()
    rep = diagnose(run, cfg, jobs=jobs, thorough=case.get("thorough", False)).to_dict()
    seconds = time.perf_counter() - t0
    d = Diagnosis(run, cfg)
    vis = visibility(d, case["rig"], effects)
    v = rep["verdict"]
    named = [e["effect"] for e in v["effects"]]
    visible = sorted(e for e, s in vis.items() if s > 3)
    out = {"case": case["k"], "class": case["class"], "source": cols["source"], "effects": effects, "visibility": vis,
           "key": case["key"], "factor": case["factor"], "verdict": v["effect"], "named": named, "model": v["model"],
           "adequate": v["adequate"], "reduced_chi2": v["reduced_chi2"], "calibration_named": v["calibration"],
           "calibration_rivals": v.get("calibration_rivals", []), "calibration": rep["calibration"], "fitted": {e["effect"]: e["parameters"] for e in v["effects"]},
           "sigma": {e["effect"]: e["parameter_sigma"] for e in v["effects"]}, "seconds": seconds,
           "candidates": [{k: c.get(k) for k in ("effect", "bic_gain", "reduced_chi2", "error", "cost_after", "indistinct")} for c in rep["candidates"]],
           "screen": rep["screen"],
           "nominal": rep["nominal"], "cost_by_stage": rep["cost_by_stage"], "seconds_by_fit": rep["seconds_by_fit"]}
    truth_rig = case["rig"]
    out["truth_rig"] = {k: getattr(truth_rig, k) for k in PARAMETERS + ("mu",)}
    if case["class"] in ("none", "parameter"):
        right = v["effect"] == "none"
        if case["class"] == "parameter":
            cal = v["calibration"]
            right = right and bool(cal) and next(iter(cal)) == case["key"]
        out["counted"] = True
    else:
        out["counted"] = bool(visible) or not effects
        right = (v["effect"] == "none" and not visible) if not effects else (v["effect"] != "unexplained"
                                                                            and sorted(named) == visible)
    out["right"] = bool(right)
    st = effects.get("stribeck_friction")
    if st and "stribeck_friction" in out["fitted"]:
        vv = np.linspace(*d.sliding_speeds, 20)
        law = lambda p: stribeck_mu(vv, p["mu_static"], p["mu_kinetic"], p["v_stribeck_m_per_s"])  # noqa: E731
        out["curve_error"] = float(np.max(np.abs(law(out["fitted"]["stribeck_friction"]) / law(st) - 1)))
    return out


def param_error(k: str, truth: dict, fitted: dict) -> float:
    v = truth[k]
    if k.endswith("_deg"):
        return abs((fitted[k] - v + 180) % 360 - 180)
    if k in ("dx_m", "dy_m"):
        return abs(fitted[k] - v) / math.hypot(truth["dx_m"], truth["dy_m"])
    return abs(fitted[k] / v - 1) if v else abs(fitted[k])


def report(results: list[dict], seed: int, wall: float, jobs: int, fit_jobs: int = 1, markdown: bool = False) -> None:
    print(f"blind study: {len(results)} recordings (seed {seed}), {wall:.0f} s on {jobs} jobs; "
          f"{sum(r['source'] == 'rigsim' for r in results)} by the independent simulator")
    by = defaultdict(list)
    for r in results:
        by[r["class"]].append(r)
    if markdown:  # the table for the docs, as the study prints it: never edited by hand
        print("\n| class | right | verdicts | median s |\n|---|---|---|---|")
    else:
        print(f"{'class':22s} {'right':>9s}  verdicts")
    for klass in CLASSES:
        rs = by.get(klass)
        if not rs:
            continue
        counted = [r for r in rs if r["counted"]]
        right = sum(r["right"] for r in counted)
        verdicts = Counter("+".join(sorted(r["named"])) or r["verdict"] for r in rs)
        said = ", ".join(f"{k} {n}" for k, n in verdicts.most_common())
        if markdown:
            print(f"| {klass} | {right} of {len(counted)} | {said} | {np.median([r['seconds'] for r in rs]):.1f} |")
        else:
            print(f"{klass:22s} {right:3d} of {len(counted):2d}  " + said)
    counted = [r for r in results if r["counted"]]
    print(f"all classes: {sum(r['right'] for r in counted)} of {len(counted)} right "
          f"({100 * sum(r['right'] for r in counted) / max(len(counted), 1):.0f}%)")
    par = [r for r in results if r["class"] == "parameter"]
    conf = [r for r in par if r["named"]]
    print(f"parameter-only recordings with a catalogue verdict: {len(conf)} of {len(par)}")
    noeff = [r for r in results if not r["effects"]]
    print(f"recordings without an effect that pass the adequacy test: {sum(r['adequate'] for r in noeff)} of {len(noeff)}")
    wrong = [r for r in counted if not r["right"]]
    for r in wrong:
        print(f"  miss: case {r['case']} {r['class']} {list(r['effects']) or ''} key {r['key']} x{r['factor'] or 1:.2f} -> "
              f"{r['verdict']} named {r['named']} cal {list(r['calibration_named'])} rchi2 {r['reduced_chi2']:.2f} "
              f"vis {{{', '.join(f'{e}: {s:.1f}' for e, s in r['visibility'].items())}}}")
    # calibration: the truth's quantities against the fit where the recording determines them
    errs = defaultdict(list)
    for r in results:
        for k in PARAMETERS:
            c = r["calibration"].get(k)
            if c and c.get("determined"):
                errs[k].append(abs(c["fitted"] / r["truth_rig"][k] - 1))
    print("calibrated values where determined, against the truth (relative error):")
    for k, e in errs.items():
        e = np.array(e)
        print(f"  {k:18s} median {np.median(e):.3f}  max {np.max(e):.3f}  within 15%: {np.sum(e < 0.15)} of {len(e)}")
    perrs = defaultdict(list)
    for r in results:
        for e, fitted in r["fitted"].items():
            if e in r["effects"]:
                for k in fitted:
                    if k in r["effects"][e]:
                        sg = r["sigma"][e].get(k)
                        v = r["effects"][e][k]
                        rel = None if sg is None else (sg if k.endswith("_deg") else sg / max(abs(v), 1e-300))
                        det = rel is not None and rel < (10.0 if k.endswith("_deg") else 0.15)
                        perrs[(e, k)].append((param_error(k, r["effects"][e], fitted), det))
    print("effect parameters of named effects (relative; angles in degrees; offsets relative to |d|):")
    for (e, k), es in sorted(perrs.items()):
        a = np.array([x[0] for x in es])
        det = [x[0] for x in es if x[1]]
        print(f"  {e:20s} {k:20s} median {np.median(a):.3f} max {np.max(a):.3f} (n = {len(a)}; determined {len(det)}"
              + (f", of those within 15%: {sum(x < (10 if k.endswith('_deg') else 0.15) for x in det)})" if det else ")"))
    ce = [r["curve_error"] for r in results if r.get("curve_error") is not None]
    if ce:
        print(f"  stribeck_friction    mu(v) over the test's sliding speeds: median {np.median(ce):.3f} max {np.max(ce):.3f}")
    secs = np.array([r["seconds"] for r in results])
    print(f"time per diagnosis ({'one core' if fit_jobs == 1 else f'--jobs {fit_jobs}'}, {jobs} side by side): median {np.median(secs):.1f} s, max {np.max(secs):.1f} s; "
          f"run-ups median {np.median([r['seconds'] for r in by.get('run_up', [])] or [0]):.1f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--per-class", type=int, default=3)
    ap.add_argument("--classes", default="", help="comma-separated classes (default: all)")
    ap.add_argument("--cases", default="", help="comma-separated case numbers to run (of the same draw)")
    ap.add_argument("--jobs", type=int, default=2, help="cases side by side")
    ap.add_argument("--fit-jobs", type=int, default=1,
                    help="processes of each diagnosis (its --jobs): --jobs 1 --fit-jobs 2 times each as a user runs it")
    ap.add_argument("--json", default="", help="write every case's result here")
    ap.add_argument("--markdown", action="store_true", help="print the class table as Markdown, for the docs")
    ap.add_argument("--from-json", default="", help="print the report of a study's --json file again (no run)")
    ap.add_argument("--thorough", action="store_true",
                    help="fit every candidate in full (diagnose(thorough=True)): what the screen would have dropped")
    ap.add_argument("--hold-s", type=float, default=0.0,
                    help="hold every dwell of the stepped plan this long (1.4: a 12 s test; default 0.5 s and 2 s at the top)")
    args = ap.parse_args()
    if args.from_json:
        saved = json.loads(Path(args.from_json).read_text())
        results = saved["results"] if isinstance(saved, dict) else saved
        report(results, args.seed, saved.get("wall", 0.0) if isinstance(saved, dict) else 0.0, args.jobs,
               args.fit_jobs, args.markdown)
        return
    rng = np.random.default_rng(args.seed)
    classes = args.classes.split(",") if args.classes else list(CLASSES)
    schedule = [c for _ in range(args.per_class) for c in CLASSES]
    cases = [draw_case(rng, k, c) for k, c in enumerate(schedule)]  # every class drawn: stable case numbers
    cases = [c for c in cases if c["class"] in classes]
    for c in cases:
        c["hold_s"] = args.hold_s
        c["thorough"] = args.thorough
    results, wall = run_all(cases, run_case, args)
    report(results, args.seed, wall, args.jobs, args.fit_jobs, args.markdown)


def run_all(cases: list[dict], run_case, args) -> tuple[list[dict], float]:
    """The cases of ``args.cases`` (all if empty) side by side on ``args.jobs`` processes, each
    diagnosis with ``args.fit_jobs``; a line on stderr as each one ends (a long study shows its
    progress); the results in case order, written to ``args.json`` if given; and the wall time."""
    from joblib import Parallel, delayed

    if args.cases:
        keep = {int(k) for k in args.cases.split(",")}
        cases = [c for c in cases if c["k"] in keep]
    t0 = time.perf_counter()
    results = []
    for r in Parallel(n_jobs=args.jobs, return_as="generator_unordered")(delayed(run_case)(c, args.fit_jobs) for c in cases):
        results.append(r)
        print(f"  [{len(results)}/{len(cases)}, {time.perf_counter() - t0:.0f} s] case {r['case']} {r['class']}: "
              f"{'+'.join(r['named']) or r['verdict']} ({'right' if r['right'] else 'wrong'}), {r['seconds']:.0f} s",
              file=sys.stderr, flush=True)
    results.sort(key=lambda r: r["case"])
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float))
    return results, time.perf_counter() - t0


if __name__ == "__main__":
    main()

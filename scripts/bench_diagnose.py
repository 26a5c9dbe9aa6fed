"""Benchmark: what a diagnosis costs as a recording gets longer and faster-sampled.

The paper's rig (configs/paper_rig.toml, the truth: no effect) in a stepped test of ten speeds,
recorded by the independent simulator of tests/rigsim.py (scipy solve_ivp on the SI equations,
1 um probe noise) in three forms:

* short: 10 dwells of 0.4 s at 10 kHz (45k samples);
* stepped 12 s: 10 dwells of 1 s at 10 kHz (105k samples), the test a user first tried;
* long: 10 dwells of 4 s at 25.6 kHz (1.04M samples), a real rig's DAQ and dwells.

Two plans: 0.2-0.75 omega0, where every dwell settles within a few tenths of a second, and
0.2-0.9 omega0, whose top dwells lie past the Hopf point of full annular rub: there the orbit
grows for seconds and jumps into backward whirl, and those dwells (and the ones before them) are
compared whole, so the long recording costs what its physics takes.

Each is diagnosed with ``--jobs 2`` as `rubsweep diagnose` runs it, side by side in one run with
the baseline: the same diagnosis comparing every sample (``diagnose(..., whole=True)``, the code
before the compared record). Prints the verdict, the seconds (and by stage), what was compared,
and the ratios; ``--markdown`` prints the table for the docs.

    python scripts/bench_diagnose.py                 # reduced and baseline on short and 12 s; long reduced only
    python scripts/bench_diagnose.py --long-baseline # the long one's baseline too (some ten minutes)
    python scripts/bench_diagnose.py --no-baseline --repeat 3   # the compared record only, each the fastest of 3
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import rigsim  # noqa: E402
from rubsweep import config  # noqa: E402
from rubsweep.diagnose import diagnose  # noqa: E402
from rubsweep.io import RunData  # noqa: E402

CASES = {"short": (0.4, 10_000.0), "stepped 12 s": (1.0, 10_000.0), "long": (4.0, 25_600.0)}
PLANS = {"0.2-0.75": 0.75, "0.2-0.9": 0.9}  # top speed / omega0


def recording(name: str, plan_name: str, cache: Path) -> RunData:
    dwell, fs = CASES[name]
    top = PLANS[plan_name]
    f = cache / f"paper_rig_{top:g}_{dwell:g}s_{fs:g}Hz.npz"
    if not f.exists():
        rig = config.load(ROOT / "configs" / "paper_rig.toml").rig
        speeds = tuple(np.linspace(0.2, top, 10))
        plan = rigsim.stepped_plan_si(rig.omega0, speeds=speeds, holds=(dwell,) * len(speeds))
        cols = rigsim.record(rigsim.from_config_rig(rig, {}), *plan, fs_hz=fs, seed=1, noise_m=1e-6)
        cache.mkdir(parents=True, exist_ok=True)
        np.savez(f, **cols)
    c = np.load(f)
    return RunData(t=c["t"], x=c["x"], y=c["y"], meta={"units": "SI"}, path=f"{plan_name} {name}",
                   speed=c["speed"], keyphasor=c["keyphasor"])


def run(name: str, rec: RunData, whole: bool, jobs: int) -> dict:
    cfg = config.load(ROOT / "configs" / "paper_rig.toml")
    t0 = time.perf_counter()
    rep = diagnose(rec, cfg, jobs=jobs, whole=whole).to_dict()
    sec = time.perf_counter() - t0
    v = rep["verdict"]
    by = rep["seconds_by_fit"]
    return {"case": rec.path, "path": "whole record" if whole else "compared", "samples": len(rec.t),
            "compared_s": rep["compared"]["compared_s"], "recorded_s": rep["compared"]["recorded_s"],
            "decimation": rep["compared"]["decimation"], "verdict": v["effect"], "rchi2": v["reduced_chi2"],
            "seconds": sec, "nominal_s": by.get("none", 0.0),
            "evaluations": sum(v["evaluations"] for v in rep["cost_by_stage"].values()),
            "steps": sum(v["kernel_steps"] for v in rep["cost_by_stage"].values())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cache", default="/tmp/rubsweep-bench", help="where the recordings are kept between runs")
    ap.add_argument("--long-baseline", action="store_true", help="also the long recording on every sample")
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--repeat", type=int, default=1,
                    help="diagnose each recording this many times, in turns, and keep each one's fastest "
                         "(this machine's speed varies by 30-40%% from hour to hour, and by 10-20%% minute to minute)")
    args = ap.parse_args()
    cache = Path(args.cache)
    from rubsweep.simulate import warm

    warm("profile")  # compiled (or loaded from numba's cache) before anything is timed
    from joblib import Parallel, delayed

    # and the worker processes started, with the kernel loaded: the first diagnosis would pay it
    Parallel(n_jobs=args.jobs)(delayed(warm)("profile") for _ in range(args.jobs))
    todo = []
    for plan_name in PLANS:
        for name in CASES:
            if plan_name != "0.2-0.75" and name == "stepped 12 s":
                continue
            todo.append((name, plan_name, False))
            if not args.no_baseline and (name != "long" or args.long_baseline) and plan_name == "0.2-0.75":
                todo.append((name, plan_name, True))
    fastest: dict = {}
    for _ in range(max(args.repeat, 1)):  # in turns: a slow minute of the machine slows every recording a little
        for name, plan_name, whole in todo:
            r = run(name, recording(name, plan_name, cache), whole, args.jobs)
            key = (name, plan_name, whole)
            if key not in fastest or r["seconds"] < fastest[key]["seconds"]:
                fastest[key] = r
            print(f"  {r}", file=sys.stderr)
    rows = [fastest[k] for k in todo]
    head = ["recording", "samples", "compared", "compared s / recorded s", "decimation", "verdict", "reduced chi^2",
            "seconds (--jobs %d%s)" % (args.jobs, f", fastest of {args.repeat}" if args.repeat > 1 else ""), "nominal fit s", "evaluations", "kernel steps (M)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lines.append(f"| {r['case']} | {r['samples']:,} | {r['path']} | {r['compared_s']:.1f} / {r['recorded_s']:.1f} | "
                     f"{r['decimation']} | {r['verdict']} | {r['rchi2']:.2f} | {r['seconds']:.1f} | {r['nominal_s']:.1f} | "
                     f"{r['evaluations']:,} | {r['steps'] / 1e6:.0f} |")
    print("\n".join(lines) if args.markdown else "\n".join(line.replace("|", " ") for line in lines))
    red = {r["case"]: r for r in rows if r["path"] == "compared"}
    base = {r["case"]: r for r in rows if r["path"] != "compared"}
    for plan_name in PLANS:
        lo, sh = red[f"{plan_name} long"], red[f"{plan_name} short"]
        print(f"plan {plan_name}: long / short (compared) {lo['seconds'] / sh['seconds']:.2f}x the time, "
              f"{lo['samples'] / sh['samples']:.0f}x the samples; verdicts {sh['verdict']} / {lo['verdict']}")
    for k in base:
        print(f"{k}: the whole record takes {base[k]['seconds'] / red[k]['seconds']:.2f}x the compared record's time "
              f"(verdicts {red[k]['verdict']} / {base[k]['verdict']})")


if __name__ == "__main__":
    main()

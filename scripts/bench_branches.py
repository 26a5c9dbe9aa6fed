"""Benchmark: every period-1 branch of a rig by continuation, against finding them by simulation.

The paper's rig (configs/paper.toml) at one mu over Omega 0.05-1.3, on one core, side by side in
one run:

* continuation, turning frame (the isotropic rig's default) and shooting on the once-per-revolution
  map (what any rig gets), with the simulated starts `rubsweep branches` makes (--starts 4);
* the baseline: the response simulated to steady state at the same number of speeds as the
  shooting branch has points, each from the last one's state (a slow quasi-static sweep, the way
  one finds a branch by simulation). It finds only the stable parts, and no event is located;
  the ratio is seconds per point.

Prints the events found, seconds, points, and the ratios; ``--markdown`` the table for the docs.

    python scripts/bench_branches.py [--mu 0.12] [--markdown]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rubsweep import periodic as B  # noqa: E402
from rubsweep import config, theory  # noqa: E402
from rubsweep.simulate import simulate  # noqa: E402


def continuation(m, method: str, starts: int):
    prob = B.formulation(m, "omega", m.mu, (0.05, 1.3), config.Solver(), method)
    t0 = time.perf_counter()
    res = B.continue_branches(prob, starts=starts)
    rows = B.rows(res)
    sec = time.perf_counter() - t0
    return sec, rows, res


def baseline(m, n: int):
    """The response at n speeds, each simulated to steady state from the last one's final state."""
    oms = np.linspace(0.05, 1.3, n)
    t0 = time.perf_counter()
    y0 = None
    radii = []
    for om in oms:
        run = simulate(m, float(om), y0=y0)
        radii.append(run.features.get("r_max", np.nan))
        last = run.samples[-1]
        y0 = last[1:5].copy()
    return time.perf_counter() - t0, oms, np.array(radii)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mu", type=float, default=0.12)
    ap.add_argument("--starts", type=int, default=4)
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args()
    m = config.load(ROOT / "configs" / "paper.toml").model.with_mu(a.mu)
    continuation(m, "frame", 0)  # compile / load the kernels first
    continuation(m, "shooting", 0)
    simulate(m, 0.7)
    t = theory.transition_speeds(m)
    out = []
    for method in ("frame", "shooting"):
        sec, rows, res = continuation(m, method, a.starts)
        ev = ", ".join(f"{r['event']} {r['omega']:.5f}" for r in rows if r["event"])
        out.append((method, sec, len(rows), len(res.branches), ev))
        print(f"{method:9s} {sec:6.2f} s  {len(rows)} points, {len(res.branches)} branch(es): {ev}")
    n = out[1][2]
    sec_b, oms, radii = baseline(m, n)
    print(f"baseline  {sec_b:6.2f} s  {n} speeds simulated to steady state (stable responses only, no events)")
    print(f"theory: {', '.join(f'{k} {v:.5f}' for k, v in sorted(t.items(), key=lambda kv: kv[1]))}")
    for method, sec, pts, _, _ in out:
        print(f"{method}: {sec_b / n / (sec / pts):.1f}x faster per point than the baseline, {sec_b / sec:.1f}x for the whole")
    if a.markdown:
        print("\n| method | seconds (one core) | points | branches | events |\n|---|---|---|---|---|")
        for method, sec, pts, nb, ev in out:
            print(f"| {method} | {sec:.2f} | {pts} | {nb} | {ev} |")
        print(f"| baseline: simulate at {n} speeds | {sec_b:.2f} | {n} | stable parts only | none |")


if __name__ == "__main__":
    main()

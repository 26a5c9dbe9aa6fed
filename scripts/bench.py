"""Benchmark: rubsweep's kernel against a plain numba RK4 kernel and scipy solve_ivp, side by side.

All three integrate the same problem (Eq. 4, Omega = 0.7, mu = 0.12, from rest: full annular rub)
in one process:
* rubsweep: the production kernel (phasor forcing, switch-model friction, steady-state stop);
* plain numba RK4: the same step, cos/sin per stage, a fixed 500 forcing periods as the paper
  integrates (the "earlier kernel" baseline);
* scipy solve_ivp (RK45, rtol 1e-8) over rubsweep's time span.
It checks that the steady radii agree within 0.5% and prints runs/s, RK steps/s per core,
floating-point work per step and the ratios (timings are the best of several repeats, since
these machines are noisy). Then it times sweeps of the paper's grid on --jobs cores:
configs/paper.toml (27 x 9 x 4) and the fine 100 x 41 x 8 grid.

    python scripts/bench.py             # everything
    python scripts/bench.py --no-grid   # single-cell comparison only
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rubsweep import config  # noqa: E402
from rubsweep.config import Model  # noqa: E402
from rubsweep.simulate import simulate  # noqa: E402
from rubsweep.sweep import run_map  # noqa: E402


def rhs(m: Model, om: float):
    """Eq. (4) as a plain Python right-hand side (sgn(vrel) as np.sign: fine where vrel > 0)."""

    def f(t, s):
        x, y, vx, vy = s
        r = math.hypot(x, y)
        ax = -2 * m.zeta * vx - m.beta * x + om * om * math.cos(om * t)
        ay = -2 * m.zeta * vy - m.beta * y + om * om * math.sin(om * t)
        if r > m.R0:
            k = 1 - m.R0 / r
            sg = np.sign(om * m.Rd + (x * vy - y * vx) / r)
            ax -= k * (x - m.mu * sg * y)
            ay -= k * (m.mu * sg * x + y)
        return [vx, vy, ax, ay]

    return f


@njit(cache=True)
def plain_rk4(zeta, beta, R0, Rd, mu, om, y0, h, n_steps):
    """The straightforward kernel: RK4 with cos/sin of the forcing at every stage, sgn(vrel)."""
    x, y, vx, vy = y0[0], y0[1], y0[2], y0[3]
    t = 0.0
    rsum = 0.0
    for _ in range(n_steps):
        s = np.array([x, y, vx, vy])
        k = np.zeros((4, 4))
        for j in range(4):
            c = 0.0 if j == 0 else (0.5 if j < 3 else 1.0)
            st = s + c * h * (k[j - 1] if j > 0 else np.zeros(4))
            r = math.sqrt(st[0] ** 2 + st[1] ** 2)
            ax = -2 * zeta * st[2] - beta * st[0] + om * om * math.cos(om * (t + c * h))
            ay = -2 * zeta * st[3] - beta * st[1] + om * om * math.sin(om * (t + c * h))
            if r > R0:
                kk = 1 - R0 / r
                sg = 1.0 if om * Rd + (st[0] * st[3] - st[1] * st[2]) / r >= 0 else -1.0
                ax -= kk * (st[0] - mu * sg * st[1])
                ay -= kk * (mu * sg * st[0] + st[1])
            k[j, 0] = st[2]
            k[j, 1] = st[3]
            k[j, 2] = ax
            k[j, 3] = ay
        s = s + h / 6 * (k[0] + 2 * k[1] + 2 * k[2] + k[3])
        x, y, vx, vy = s[0], s[1], s[2], s[3]
        t += h
        rsum += math.sqrt(x * x + y * y)
    return x, y, vx, vy, rsum / n_steps


def best(f, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


# floating-point operations per RK4 step of the production kernel, counted from the source
# (contact, sliding): 5 evaluations of the non-friction force (12 flops + sqrt + div each),
# 5 of the friction/stick force (~24), the RK4 combination (32) and the phasor recurrence (12)
FLOPS_PER_STEP = 5 * 14 + 5 * 24 + 32 + 12


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-grid", action="store_true")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()

    from rubsweep import integrate as K
    from rubsweep.layout import pack as pack_params

    m = Model(mu=0.12)
    om = 0.7
    run = simulate(m, om)  # compile / load cache
    p, s = pack_params(m, om), run.plan.settings(m, om)
    t_kernel, _ = best(lambda: [K.run_steady(p, np.zeros(4), s) for _ in range(20)], args.repeat)
    t_kernel /= 20
    t_ours, run = best(lambda: [simulate(m, om) for _ in range(20)][-1], args.repeat)
    t_ours /= 20
    tau_end = (run.periods + run.plan.record_periods) * run.plan.period
    r_ours = run.features["r_mean"]
    steps = run.steps

    n_plain = 500 * run.plan.steps_per_period
    plain_rk4(m.zeta, m.beta, m.R0, m.Rd, m.mu, om, np.zeros(4), run.plan.h, 10)
    t_plain, out = best(lambda: plain_rk4(m.zeta, m.beta, m.R0, m.Rd, m.mu, om, np.zeros(4), run.plan.h, n_plain), args.repeat)

    t_eval = np.arange(run.steady_start, tau_end, run.plan.period / 64)
    t_scipy, sol = best(lambda: solve_ivp(rhs(m, om), (0.0, tau_end), [0.0, 0.0, 0.0, 0.0], method="RK45",
                                          rtol=1e-8, atol=1e-10, t_eval=t_eval), min(args.repeat, 3))
    r_scipy = float(np.mean(np.hypot(sol.y[0], sol.y[1])))
    agree = abs(r_ours - r_scipy) / r_scipy

    print(f"single cell: Omega = {om}, mu = {m.mu}, from rest (full annular rub); best of {args.repeat} repeats")
    print(f"  rubsweep kernel        {t_kernel * 1e3:8.2f} ms/run  {steps / t_kernel / 1e6:6.1f} M RK4 steps/s per core  "
          f"({steps} steps = {run.periods} transient + {run.plan.record_periods} recorded periods, h = {run.plan.h:.4f})")
    print(f"    work per step: 5 force evaluations (4 RK stages + the mode decision), ~{FLOPS_PER_STEP} flops "
          f"-> {FLOPS_PER_STEP * steps / t_kernel / 1e9:.1f} GFLOP/s per core")
    print(f"  rubsweep run, classified {t_ours * 1e3:6.2f} ms/run  {1 / t_ours:8.1f} runs/s")
    print(f"  plain numba RK4, 500 periods {t_plain * 1e3:6.2f} ms/run  {n_plain / t_plain / 1e6:6.1f} M RK4 steps/s per core ({n_plain} steps)")
    print(f"  scipy solve_ivp RK45   {t_scipy * 1e3:8.1f} ms/run  {1 / t_scipy:8.2f} runs/s  ({sol.nfev} RHS evaluations)")
    print(f"  steady mean radius: rubsweep {r_ours:.6f}, plain {out[4]:.6f} (whole run), solve_ivp {r_scipy:.6f}; "
          f"rubsweep vs solve_ivp {agree * 100:.4f}% (limit 0.5%)")
    print(f"  ratios per run: {t_scipy / t_ours:.0f}x solve_ivp; {t_plain / t_ours:.1f}x the plain kernel "
          f"({t_plain / n_plain / (t_kernel / steps):.1f}x per step, {n_plain / steps:.1f}x fewer steps)")
    if agree > 0.005:
        print("  FAIL: the integrators disagree")
        sys.exit(1)

    if not args.no_grid:
        cfg = config.load(ROOT / "configs" / "paper.toml")
        for label, cfgx in [("paper grid", cfg), ("fine paper grid", _fine(cfg))]:
            sw = cfgx.sweep
            with tempfile.TemporaryDirectory() as d:
                s = run_map(cfgx, Path(d) / "map.parquet", jobs=args.jobs)
            per_run = s.seconds * args.jobs / s.runs
            print(f"{label}: {len(sw.omega)} Omega x {len(sw.mu)} mu x {sw.initial_conditions} starts = {s.runs} runs "
                  f"in {s.seconds:.1f} s on {args.jobs} jobs ({s.runs / s.seconds:.0f} runs/s, {per_run * 1e3:.2f} core-ms per run)")
        print(f"  => 10^6 runs: {1e6 * per_run / 3600:.1f} core-hours; on N workers about {1e6 * per_run / 60:.0f}/N minutes")


def _fine(cfg):
    from dataclasses import replace

    return replace(cfg, sweep=replace(cfg.sweep, omega=tuple(np.linspace(0.013, 1.3, 100)),
                                      mu=tuple(np.linspace(0.0, 0.4, 41)), initial_conditions=8))


if __name__ == "__main__":
    main()

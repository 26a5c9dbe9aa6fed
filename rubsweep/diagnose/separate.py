"""Which test would separate two models that explain a recording equally well.

Two fitted models (a stator mount and a Stribeck law, say, or a bore harmonic and a stator
offset) can both reach the noise on the recording's own test plan. They part elsewhere: at
speeds the test did not hold, or on the way down, where regimes coexist and the rotor stays in
the one it came from. Each model, with its own calibrated rig, is simulated through one proposed
plan (stepped speeds from SPAN[0] x the slowest tested to SPAN[1] x the fastest, up and then
down), from rest, noise-free; both are reduced to the diagnosis' features; the plateau and
feature where they differ most, in the sigmas the recording's noise gives, is the measurement
that separates them.
"""

from __future__ import annotations

import math
import numpy as np

from ..catalogue import lookup
from ..io import RunData
from ..speedrun import shaft_angle
from .features import FEATURES, LENGTHS, J, FeatureTable, sigmas
from .forward import Simulator

SPAN = (0.6, 1.3)  # the proposed plan's speeds, as shares of the slowest and the fastest tested speed
STEPS = 9  # plateaus on the way up (and as many down)
HOLD_S = 0.6  # s per plateau ...
HOLD_REVS = 40  # ... or this many revolutions, if longer
RAMP_S = 0.05
SEPARATES = 3.0  # sigmas: a difference this large on one plateau's feature separates the models
IGNORED = ("transient_r_std", "transient_r_max")  # they depend on how the ramp is run, not on the rig alone


def plan(speeds_tested: list[float], fs_hz: float) -> tuple[np.ndarray, np.ndarray, list[tuple[float, str]]]:
    """The proposed test: t (s) and speed (rad/s) at the recording's sampling rate, and each
    plateau's (speed, 'up' or 'down')."""
    lo, hi = SPAN[0] * min(speeds_tested), SPAN[1] * max(speeds_tested)
    up = list(np.linspace(lo, hi, STEPS))
    steps = [(w, "up") for w in up] + [(w, "down") for w in up[-2::-1]]
    ts = 1.0 / fs_hz
    t, w = [0.0], [steps[0][0]]
    for k, (s, _) in enumerate(steps):
        if k:
            t.append(t[-1] + RAMP_S)
            w.append(s)
        t.append(t[-1] + max(HOLD_S, 2 * math.pi * HOLD_REVS / s))
        w.append(s)
    tt = np.arange(0.0, t[-1], ts)
    return tt, np.interp(tt, t, w), steps


def separation(d, a, b, ctx) -> dict:
    """Where fits ``a`` and ``b`` of diagnosis ``d`` (fitted in context ``ctx``) part on the proposed plan: the plateau, its
    direction, the feature, both values and the difference in sigmas, with the advice in words;
    and the largest difference on the recording's own plan, for comparison."""
    tested = [p.speed for p in d.sim.pls]
    fs = 1.0 / d.sim.ts
    t, speed, steps = plan(tested, fs)
    theta = shaft_angle(t, speed)
    run = RunData(t=t, x=np.zeros_like(t), y=np.zeros_like(t), meta={"units": "SI"}, path="<proposed plan>",
                  speed=speed, extra={"theta": theta})
    sim = Simulator(run, d.cfg)
    table = FeatureTable(t, sim.theta, d.rig.clearance_m, d.rig.contact_radius_m, sim.pls, d.noise)
    feats = []
    for f in (a, b):
        effects = tuple(lookup(n) for n in f.effects)
        rig, m, chain, dphase, _ = d.build(effects, f.values, ctx)
        x, y = sim.simulate(rig, m, chain, dphase)
        feats.append(table(x, y))
    fa, fb = feats
    sig = sigmas(sim.pls, d.noise, d.rig.clearance_m, sim.ts, fa)
    z = (fa - fb) / sig
    z[:, [J[f] for f in IGNORED]] = 0.0
    z[~np.isfinite(z)] = 0.0
    k, j = np.unravel_index(int(np.argmax(np.abs(z))), z.shape)
    # a plateau is on the way down once the plan has left its top speed
    top_end = int(np.flatnonzero(speed >= speed.max())[-1])
    ways = ["down" if pl.i0 > top_end else "up" for pl in sim.pls]
    direction = ways[k]
    feature = FEATURES[j]
    length = j in LENGTHS
    kept = [i for i, f in enumerate(FEATURES) if f not in IGNORED]
    own = float(np.max(np.abs((a.z - b.z)[:, kept]))) if a.z is not None and b.z is not None else None
    w = sim.pls[k].speed
    out = {"models": [a.name, b.name], "speed_rad_s": w, "direction": direction, "feature": feature, "length": length,
           "values": [float(fa[k, j]), float(fb[k, j])], "sigma": float(abs(z[k, j])), "separates": bool(abs(z[k, j]) >= SEPARATES),
           "on_the_recording_sigma": own,
           # the separating feature along the proposed plan, for the figure
           "curve": {"speed_rad_s": [pl.speed for pl in sim.pls], "direction": ways,
                     "a": [float(v) for v in fa[:, j]], "b": [float(v) for v in fb[:, j]], "sigma": [float(v) for v in sig[:, j]]},
           "plan": {"speeds_rad_s": [s for s, _ in steps], "hold_s": HOLD_S, "revolutions_at_least": HOLD_REVS}}
    if out["separates"]:
        out["advice"] = (f"a plateau at {w:.0f} rad/s ({w * 30 / math.pi:.0f} rpm) on the way {direction} separates "
                         f"{a.name} from {b.name}: {feature} {_fmt(length, fa[k, j])} against {_fmt(length, fb[k, j])}, "
                         f"{abs(z[k, j]):.0f} sigma at this noise")
    else:
        out["advice"] = (f"no stepped test from {steps[0][0]:.0f} to {max(s for s, _ in steps):.0f} rad/s, up and down, "
                         f"separates {a.name} from {b.name} (at most {abs(z[k, j]):.1f} sigma, in {feature} at {w:.0f} "
                         f"rad/s): another measurement is needed (a probe on the stator, a contact force)")
    return out


def _fmt(length: bool, v: float) -> str:
    return f"{v * 1e6:.1f} um" if length else f"{v:.3g}"

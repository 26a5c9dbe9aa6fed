"""Recordings as they come off a rig (``rubsweep ingest RAW --channels channels.toml``): a DAQ's
file in volts or lengths, probes at any two orthogonal angles, either turning direction, a pulse
keyphasor and perhaps no speed channel, made into the recording format of ``docs/interfaces.md``
(t in s, x and y in m in the frame of the channel description, turned counter-clockwise, speed in
rad/s, a 0/1 keyphasor), with every transform recorded in its metadata.

The steps (each in its own module): the file's channels (:mod:`.readers`), the description
(:mod:`.channels`), the keyphasor's revolutions and speed (:mod:`.keyphasor`), then here the
probes: readings to metres towards each probe, the gap removed as a reference (a reading, or the
slow-roll mean, never the file's own mean, which would also remove the static displacement of a
side load), the two probe directions solved for x and y, a clockwise rotation mirrored (y -> -y),
and the slow-roll runout vector subtracted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .channels import SPEED_UNITS, Channels, read_channels
from .keyphasor import Revolutions, angle_and_speed, clean, detect
from .readers import RawFile, read_raw

PROBE_RANGE_M = 1.5e-3  # no proximity probe reads this far from its gap (an 80 mil range, the gap set mid-way)
PROBE_LEAST_M = 5e-6  # a recording whose readings vary by less than this (peak to peak) is no rub test (units?)
RPM = 60.0 / (2 * math.pi)


@dataclass
class Ingested:
    """The recording (columns and metadata) and the lines that say what was done."""

    columns: dict[str, np.ndarray]
    meta: dict
    report: list[str] = field(default_factory=list)


def ingest(raw_path, channels_path) -> Ingested:
    """A rig file made into a rubsweep recording."""
    ch = read_channels(channels_path)
    raw = read_raw(raw_path, ch.file)
    return convert(raw, ch)


def _time(raw: RawFile, ch: Channels) -> tuple[np.ndarray, float]:
    n = len(next(iter(raw.columns.values())))
    if ch.file.time_column is not None:
        t = raw.column(ch.file.time_column, "[file] time_column")
        _finite(t, raw, "[file] time_column")
        d = np.diff(t)
        if len(d) == 0 or np.any(d <= 0):
            raise InputError("the time channel must increase", raw.path, "[file] time_column")
        if np.max(d) > 1.01 * np.min(d):
            raise InputError("the time channel is not uniformly sampled", raw.path, "[file] time_column")
        return t - t[0], 1.0 / float(np.mean(d))
    fs = ch.file.sample_rate_hz or raw.sample_rate_hz
    if fs is None:
        raise InputError("the file does not give its sample rate: give [file] sample_rate_hz or time_column", ch.path, "[file]")
    return np.arange(n) / fs, float(fs)


def _finite(v: np.ndarray, raw: RawFile, what: str) -> None:
    bad = ~np.isfinite(v)
    if bad.any():
        raise InputError(f"has {int(bad.sum())} NaN or infinite values of {len(v)}" + (" (the whole channel)" if bad.all() else ""),
                         raw.path, what)


def convert(raw: RawFile, ch: Channels) -> Ingested:
    """The recording of a rig file read with its channel description."""
    t, fs = _time(raw, ch)
    rep = [f"{raw.path}: {raw.format}, {len(t)} samples at {fs:g} Hz ({t[-1]:.3g} s)"]
    meta = {"units": "SI", "kind": "recording", "source": raw.path, "channels": ch.path, "format": raw.format,
            "sampling_hz": fs, "transforms": {}}
    tr = meta["transforms"]

    # the keyphasor: revolutions, the shaft angle and the speed
    rev: Revolutions | None = None
    kp = np.zeros(len(t))
    theta = None
    if ch.keyphasor is not None:
        kv = raw.column(ch.keyphasor.column, "[keyphasor] column")
        _finite(kv, raw, f"[keyphasor] column {ch.keyphasor.column!r}")
        pulses = detect(t, kv, ch.keyphasor.threshold_V, ch.keyphasor.hysteresis_V, ch.keyphasor.edge)
        if len(pulses) == 0:
            raise InputError(f"has no keyphasor pulses crossing {ch.keyphasor.threshold_V:g} V on a {ch.keyphasor.edge} edge "
                             f"(the channel spans {np.min(kv):.4g} .. {np.max(kv):.4g})", raw.path,
                             f"[keyphasor] column {ch.keyphasor.column!r}")
        rev = clean(pulses, raw.path, f"[keyphasor] column {ch.keyphasor.column!r}")
        theta, speed_kp, phase_sigma, speed_sigma = angle_and_speed(t, rev)
        # 1 on the first sample at or after each mark (the recording's convention)
        idx = np.searchsorted(t, rev.times)
        kp[idx[idx < len(t)]] = 1.0
        tr["keyphasor"] = {"revolutions": rev.count, "missed_pulses_inserted_s": rev.missed,
                           "doubled_pulses_removed_s": rev.doubled, "implausible_revolutions": rev.implausible,
                           "edge": ch.keyphasor.edge, "threshold_V": ch.keyphasor.threshold_V,
                           "hysteresis_V": ch.keyphasor.hysteresis_V}
        rep.append(f"keyphasor: {rev.count} revolutions; {len(rev.missed)} missed pulse(s) inserted"
                   + (f" at {', '.join(f'{x:.4f}' for x in rev.missed)} s" if rev.missed else "")
                   + f"; {len(rev.doubled)} doubled pulse(s) removed"
                   + (f" at {', '.join(f'{x:.4f}' for x in rev.doubled)} s" if rev.doubled else "")
                   + f"; {rev.implausible} implausible")
    if ch.speed is not None:
        sv = raw.column(ch.speed.column, "[speed] column")
        _finite(sv, raw, f"[speed] column {ch.speed.column!r}")
        speed = sv * SPEED_UNITS[ch.speed.units]
        tr["speed"] = {"source": f"column {ch.speed.column!r} in {ch.speed.units}"}
    else:
        speed = speed_kp
        tr["speed"] = {"source": "the keyphasor: derivative of a smoothing spline of the marks' angle"}
    if np.any(speed < 0):
        raise InputError("the speed is negative somewhere: give the turning direction in [rotation], not a sign",
                         raw.path, "[speed] column")
    rep.append(f"speed: {np.min(speed):.1f} .. {np.max(speed):.1f} rad/s ({np.min(speed) * RPM:.0f} .. "
               f"{np.max(speed) * RPM:.0f} rpm), from {tr['speed']['source']}")
    tr["speed"]["range_rad_s"] = [float(np.min(speed)), float(np.max(speed))]

    # the probes: metres towards each probe, less the gap
    slow = None
    if ch.slow_roll is not None:
        slow = (speed >= ch.slow_roll[0]) & (speed <= ch.slow_roll[1])
        if slow.sum() < 2 * fs * 2 * math.pi / max(ch.slow_roll[1], 1e-9):
            raise InputError(f"the recording spends {slow.sum() / fs:.3g} s within the slow-roll speeds {list(ch.slow_roll)} "
                             "rad/s: too little for a slow-roll vector (two revolutions at least)", raw.path, "[slow_roll]")
    d = []
    gaps = {}
    for pb in ch.probes:
        v = raw.column(pb.column, f"[probes.{pb.name}] column")
        _finite(v, raw, f"[probes.{pb.name}] column {pb.column!r}")
        said = raw.units.get(pb.column) if isinstance(pb.column, str) else None
        if said is not None and said != pb.units:
            rep.append(f"note: the file says {pb.column!r} is in {said}; the description says {pb.units}")
        if pb.gap == "slow_roll":
            gap = float(np.mean(v[slow]))
        elif pb.gap == "none":
            gap = 0.0
        else:
            gap = float(pb.gap)
        m = pb.to_metres(v - gap)
        span = float(np.max(np.abs(m)))
        if span > PROBE_RANGE_M:
            raise InputError(f"after the gap of {gap:g} {pb.units} the readings reach {span * 1e3:.3g} mm, beyond any "
                             f"proximity probe's range: are the units ({pb.units}) or the gap right (volts declared as um?)",
                             raw.path, f"[probes.{pb.name}] column {pb.column!r}")
        if np.max(m) - np.min(m) < PROBE_LEAST_M:
            raise InputError(f"the readings vary by {1e6 * (np.max(m) - np.min(m)):.3g} um: too little for a rotor's "
                             f"orbit; are the units ({pb.units}) right?", raw.path, f"[probes.{pb.name}] column {pb.column!r}")
        gaps[pb.name] = {"gap": gap, "units": pb.units, "source": pb.gap if isinstance(pb.gap, str) else "given"}
        d.append(m)
    tr["gap_removed"] = gaps
    rep.append("gap removed: " + "; ".join(f"{k} {g['gap']:.6g} {g['units']} ({g['source']})" for k, g in gaps.items()))

    # the frame: the displacement whose projections on the two probe directions are the readings
    u = np.array([[math.cos(math.radians(pb.angle_deg)), math.sin(math.radians(pb.angle_deg))] for pb in ch.probes])
    x, y = np.linalg.solve(u, np.vstack(d))
    mark = ch.keyphasor.mark_angle_deg if ch.keyphasor is not None else 0.0
    tr["frame"] = {"probe_angles_deg": [pb.angle_deg for pb in ch.probes], "direction": ch.direction,
                   "mirrored": ch.direction == "cw"}
    if ch.direction == "cw":  # the model turns counter-clockwise: mirror the frame (y -> -y), angles too
        y = -y
        mark = -mark
    rep.append(f"frame: probes at {ch.probes[0].angle_deg:g} and {ch.probes[1].angle_deg:g} deg solved for x, y"
               + ("; the shaft turns clockwise: y mirrored, so the recording turns counter-clockwise" if ch.direction == "cw" else ""))
    meta["keyphasor_angle_deg"] = mark

    # slow-roll runout: the 1X vector over the slow-roll window, subtracted at every speed
    if slow is not None and theta is not None:
        z = x + 1j * y
        e = np.exp(1j * (theta + math.radians(mark)))
        r = complex(np.mean((z[slow] - z[slow].mean()) * np.conj(e[slow])))
        z = z - r * e
        x, y = z.real, z.imag
        tr["runout_subtracted"] = {"amplitude_m": abs(r), "phase_deg": math.degrees(math.atan2(r.imag, r.real)),
                                   "speeds_rad_s": list(ch.slow_roll)}
        rep.append(f"runout: {abs(r) * 1e6:.3g} um at {math.degrees(math.atan2(r.imag, r.real)):.1f} deg (1X at slow roll "
                   f"{ch.slow_roll[0]:g}-{ch.slow_roll[1]:g} rad/s) subtracted")
    if rev is None:
        rep.append("note: no keyphasor: the unbalance phase is unknown; diagnose needs one")
    cols = {"t": t, "x": x, "y": y, "speed": speed}
    if rev is not None:
        cols["keyphasor"] = kp
        cols["theta"] = theta  # rad: the shaft angle through the marks (0 at the first), see keyphasor.angle_and_speed
        cols["phase_sigma"] = phase_sigma  # rad: how well the keyphasor fixes the shaft angle there
        if ch.speed is None:
            cols["speed_sigma"] = speed_sigma  # rad/s: how well it fixes the speed
        rep.append(f"shaft angle from the keyphasor: 1-sigma {np.degrees(np.median(phase_sigma)):.3g} deg (median; "
                   f"{np.degrees(np.max(phase_sigma)):.3g} deg at most), kept as the column phase_sigma")
    meta["report"] = rep
    return Ingested(cols, meta, rep)


def as_run(ing: Ingested, path: str):
    """The ingested recording as a :class:`rubsweep.io.RunData`, as if read from its file."""
    from ..io import RunData

    c = ing.columns
    run = RunData(t=c["t"], x=c["x"], y=c["y"], meta=ing.meta, path=str(path), speed=c["speed"],
                  keyphasor=c.get("keyphasor"))
    for name in ("theta", "phase_sigma", "speed_sigma"):
        if name in c:
            run.extra[name] = c[name]
    return run

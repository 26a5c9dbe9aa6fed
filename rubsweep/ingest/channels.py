"""The channel description of a rig file (``channels.toml``, keys of ``docs/interfaces.md``):
which columns hold the probes and the keyphasor, in which units, at which angles, and how the
file is laid out. Read into frozen dataclasses; every problem names the file and the key."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError

FORMATS = ("csv", "tdms", "mat", "vendor_text")
SUFFIX_FORMATS = {".csv": "csv", ".tsv": "csv", ".txt": "csv", ".tdms": "tdms", ".mat": "mat"}
UNITS_LENGTH = {"um": 1e-6, "m": 1.0, "mil": 25.4e-6, "mm": 1e-3}  # metres per unit
UNITS_VOLT = {"V": 1.0, "mV": 1e-3}  # volts per unit
SPEED_UNITS = {"rpm": 2 * math.pi / 60.0, "Hz": 2 * math.pi, "rad_s": 1.0}  # rad/s per unit
ORTHOGONAL_TOL = 1.0  # degrees: two probes must be 90 degrees apart within this


@dataclass(frozen=True)
class FileSpec:
    format: str | None  # None: by the suffix (or the vendor text's BEGIN_INFO block)
    sample_rate_hz: float | None
    time_column: str | int | None
    delimiter: str | None = None
    decimal: str = "."
    encoding: str = "utf-8"
    skip_rows: int = 0


@dataclass(frozen=True)
class Probe:
    name: str  # "x" or "y"
    column: str | int
    units: str  # V | mV | um | m | mil | mm
    sensitivity_V_per_m: float | None  # for V, mV
    angle_deg: float  # the probe's axis, counter-clockwise from the frame's x axis
    gap: float | str  # a reading (the probe's units), "slow_roll" or "none"

    def to_metres(self, v):
        """Readings in the probe's units to metres towards the probe (the gap not yet removed)."""
        if self.units in UNITS_VOLT:
            return v * UNITS_VOLT[self.units] / self.sensitivity_V_per_m
        return v * UNITS_LENGTH[self.units]


@dataclass(frozen=True)
class Keyphasor:
    column: str | int
    threshold_V: float
    edge: str  # falling | rising
    hysteresis_V: float
    mark_angle_deg: float


@dataclass(frozen=True)
class Speed:
    column: str | int
    units: str


@dataclass(frozen=True)
class Channels:
    path: str
    file: FileSpec
    probes: tuple[Probe, Probe]
    direction: str  # ccw | cw
    keyphasor: Keyphasor | None
    speed: Speed | None
    slow_roll: tuple[float, float] | None  # speeds (rad/s) treated as slow roll
    extra: dict = field(default_factory=dict)


class _T:
    """One table of the description, with typed getters that name the file and key."""

    def __init__(self, path, name: str, data):
        if not isinstance(data, dict):
            raise InputError("must be a table", path, f"[{name}]")
        self.path, self.name, self.data, self.used = path, name, data, set()

    def fail(self, key: str, msg: str) -> InputError:
        return InputError(msg, self.path, f"[{self.name}] {key}")

    def get(self, key, default=None, required=False):
        if key not in self.data:
            if required:
                raise self.fail(key, "is required")
            return default
        self.used.add(key)
        return self.data[key]

    def number(self, key, default=None, required=False, positive=False):
        v = self.get(key, default, required)
        if v is None or v is default and key not in self.data:
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise self.fail(key, f"must be a number (got {v!r})")
        if positive and v <= 0:
            raise self.fail(key, f"must be > 0 (got {v!r})")
        return float(v)

    def choice(self, key, options, default=None, required=False):
        v = self.get(key, default, required)
        if v is not None and v not in options:
            raise self.fail(key, f"must be one of {', '.join(options)} (got {v!r})")
        return v

    def column(self, key="column", required=True):
        v = self.get(key, None, required)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, (str, int)) or (isinstance(v, int) and v < 0):
            raise self.fail(key, f"must be a column name or an index from 0 (got {v!r})")
        return v

    def finish(self):
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise InputError(f"unknown key {unknown[0]!r}", self.path, f"[{self.name}]")


def read_channels(path: str | Path) -> Channels:
    """A channels.toml, validated."""
    from ..config import read_toml

    p = str(path)
    data = read_toml(path)
    unknown = sorted(set(data) - {"file", "probes", "rotation", "keyphasor", "speed", "slow_roll"})
    if unknown:
        raise InputError(f"unknown table [{unknown[0]}]", p)
    f = _T(p, "file", data.get("file", {}))
    fmt = f.choice("format", FORMATS)
    fs = f.number("sample_rate_hz", positive=True)  # else the file's own (TDMS, .mat, vendor text), else an error
    tcol = f.column("time_column", required=False)
    delim = f.get("delimiter")
    if delim is not None and (not isinstance(delim, str) or len(delim) != 1):
        raise f.fail("delimiter", f"must be one character, e.g. \";\" or \"\\t\" (got {delim!r})")
    dec = f.choice("decimal", (".", ","), ".")
    enc = f.get("encoding", "utf-8")
    if not isinstance(enc, str):
        raise f.fail("encoding", f"must be a text encoding name (got {enc!r})")
    try:
        "".encode(enc)
    except LookupError:
        raise f.fail("encoding", f"unknown text encoding {enc!r}") from None
    skip = f.get("skip_rows", 0)
    if isinstance(skip, bool) or not isinstance(skip, int) or skip < 0:
        raise f.fail("skip_rows", f"must be a whole number >= 0 (got {skip!r})")
    f.finish()
    file = FileSpec(fmt, fs, tcol, delim, dec, enc, skip)

    pr = data.get("probes")
    if not isinstance(pr, dict) or set(pr) != {"x", "y"}:
        raise InputError("needs [probes.x] and [probes.y]", p, "[probes]")
    probes = []
    for name in ("x", "y"):
        t = _T(p, f"probes.{name}", pr[name])
        col = t.column()
        units = t.choice("units", tuple(UNITS_VOLT) + tuple(UNITS_LENGTH), required=True)
        sens = t.number("sensitivity_V_per_m")
        if units in UNITS_VOLT:
            if sens is None:
                raise t.fail("sensitivity_V_per_m", f"is required for readings in {units} (e.g. 7874 V/m = 200 mV/mil)")
            if sens <= 0:
                raise t.fail("sensitivity_V_per_m", f"must be > 0 (got {sens:g}): a probe of sensitivity 0 measures nothing")
        angle = t.number("angle_deg", required=True)
        gap = t.get("gap", required=True)
        if isinstance(gap, str):
            if gap not in ("slow_roll", "none"):
                raise t.fail("gap", f"must be a reading in {units}, \"slow_roll\" or \"none\" (got {gap!r})")
        elif isinstance(gap, bool) or not isinstance(gap, (int, float)) or not math.isfinite(float(gap)):
            raise t.fail("gap", f"must be a reading in {units}, \"slow_roll\" or \"none\" (got {gap!r})")
        else:
            gap = float(gap)
        t.finish()
        probes.append(Probe(name, col, units, sens, angle, gap))
    apart = abs(((probes[1].angle_deg - probes[0].angle_deg) + 180.0) % 360.0 - 180.0)
    if abs(apart - 90.0) > ORTHOGONAL_TOL:
        raise InputError(f"the probes are {apart:g} degrees apart, not 90: x and y cannot be told apart from them",
                         p, "[probes] angle_deg")

    r = _T(p, "rotation", data.get("rotation", {}))
    direction = r.choice("direction", ("ccw", "cw"), "ccw")
    r.finish()

    key = None
    if "keyphasor" in data:
        k = _T(p, "keyphasor", data["keyphasor"])
        col = k.column()
        thr = k.number("threshold_V", required=True)
        edge = k.choice("edge", ("falling", "rising"), "falling")
        hyst = k.number("hysteresis_V", 0.0)
        if hyst < 0:
            raise k.fail("hysteresis_V", f"must be >= 0 (got {hyst:g})")
        mark = k.number("mark_angle_deg", 0.0)
        k.finish()
        key = Keyphasor(col, thr, edge, hyst, mark)

    speed = None
    if "speed" in data:
        s = _T(p, "speed", data["speed"])
        speed = Speed(s.column(), s.choice("units", tuple(SPEED_UNITS), required=True))
        s.finish()
    if key is None and speed is None:
        raise InputError("needs a [keyphasor] (or at least a [speed] column): the unbalance phase and the speed come from it",
                         p, "[keyphasor]")

    slow = None
    if "slow_roll" in data:
        s = _T(p, "slow_roll", data["slow_roll"])
        v = s.get("speed_rad_s", required=True)
        if (not isinstance(v, list) or len(v) != 2 or any(isinstance(a, bool) or not isinstance(a, (int, float)) for a in v)
                or not 0 <= v[0] < v[1]):
            raise s.fail("speed_rad_s", f"must be [low, high] in rad/s with 0 <= low < high (got {v!r})")
        s.finish()
        slow = (float(v[0]), float(v[1]))
    for pb in probes:
        if pb.gap == "slow_roll" and slow is None:
            raise InputError("gap = \"slow_roll\" needs a [slow_roll] window", p, f"[probes.{pb.name}] gap")
    return Channels(p, file, (probes[0], probes[1]), direction, key, speed, slow)

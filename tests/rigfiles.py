"""Rig files for the ingest tests: a recording written as a rig's DAQ would write it (the inverse of
``rubsweep ingest``): the shaft turning clockwise in the probes' frame, two eddy-current probes at
45 degrees either side of the top, readings in volts with the gap, the Y probe's column before the
X probe's, a negative-going keyphasor pulse train (baseline -10 V, pulses to -15 V) with one pulse
missed and one doubled, no speed channel; as CSV (';' and decimal commas, latin-1), NI TDMS,
MATLAB v5 and v7.3, or a vendor text export."""

from __future__ import annotations

import math

import numpy as np

SENS = 7874.0  # V/m: 200 mV/mil
GAP = {"x": -9.52, "y": -9.47}  # V
ANGLE = {"x": 45.0, "y": 135.0}  # deg: either side of the top
PULSE = 1.0 / 40.0  # share of a revolution the notch lasts

CHANNELS = """[file]
{file}

[probes.x]
column = "Mach1.P1.X"
units = "V"
sensitivity_V_per_m = 7874
angle_deg = 45
gap = -9.52

[probes.y]
column = "Mach1.P1.Y"
units = "V"
sensitivity_V_per_m = 7874
angle_deg = 135
gap = -9.47

[rotation]
direction = "{direction}"

[keyphasor]
column = "Ext. sync. 1"
threshold_V = -12.5
edge = "falling"
hysteresis_V = 0.5
mark_angle_deg = 0
"""


def rig_channels(cols: dict, *, direction: str = "cw", missed: int | None = 7, doubled: int | None = 15,
                 mark_angle_deg: float = 0.0) -> dict[str, np.ndarray]:
    """The channels a DAQ records of a recording (t, x, y m in the model's counter-clockwise frame,
    keyphasor 0/1): probe volts and the keyphasor voltage."""
    t, x, y = cols["t"], cols["x"], cols["y"]
    if direction == "cw":
        y = -y  # the rig's frame: the shaft turns clockwise there
    out = {}
    for name in ("y", "x"):  # Y before X
        a = math.radians(ANGLE[name])
        d = x * math.cos(a) + y * math.sin(a)  # towards the probe
        out[f"Mach1.P1.{name.upper()}"] = GAP[name] + SENS * d
    flags = np.flatnonzero(cols["keyphasor"] > 0.5)
    ts = t[1] - t[0]
    marks = t[flags] - 0.5 * ts  # as the recording convention has them
    period = np.append(np.diff(marks), np.diff(marks)[-1])
    kp = np.full(len(t), -10.0)
    for j, tm in enumerate(marks):
        if missed is not None and j == missed:
            continue
        kp[(t >= tm) & (t < tm + PULSE * period[j])] = -15.0
        if doubled is not None and j == doubled:  # a spurious pulse half a revolution later
            t2 = tm + 0.5 * period[j]
            kp[(t >= t2) & (t < t2 + PULSE * period[j])] = -15.0
    out["Ext. sync. 1"] = kp
    return out


def write_csv(path, t, chans):
    names = list(chans)
    with open(path, "w", encoding="latin-1") as f:
        f.write(";".join(["Zeit [s]"] + names) + "\n")
        rows = np.column_stack([t] + [chans[n] for n in names])
        for r in rows:
            f.write(";".join(f"{v:.9g}".replace(".", ",") for v in r) + "\n")


def write_tdms(path, t, chans):
    from nptdms import ChannelObject, TdmsWriter

    inc = float(t[1] - t[0])
    with TdmsWriter(str(path)) as w:
        w.write_segment([ChannelObject("Mach1", n, v, properties={"wf_increment": inc, "unit_string": "V"})
                         for n, v in chans.items()])


def write_mat(path, t, chans, v73: bool = False):
    safe = {n.replace(".", "_").replace(" ", "_"): v for n, v in chans.items()}
    if not v73:
        import scipy.io

        scipy.io.savemat(path, dict(safe, fs=1.0 / float(t[1] - t[0])))
        return safe
    import h5py

    with h5py.File(path, "w") as f:  # as MATLAB v7.3 writes a column vector: 1 x n, transposed on read
        for n, v in safe.items():
            f.create_dataset(n, data=v[None, :])
        f.create_dataset("fs", data=np.array([[1.0 / float(t[1] - t[0])]]))
    return safe


def write_vendor(path, t, chans):
    names = list(chans)
    with open(path, "w", encoding="latin-1") as f:
        f.write("BEGIN_INFO\n")
        f.write("Title = rub test rig, run 7\n")
        f.write(f"Sampling Frequency = {1.0 / float(t[1] - t[0]):g} Hz\n")
        for k, n in enumerate(names, 1):
            f.write(f"Channel{k} = {n}, V\n")
        f.write("END_INFO\nBEGIN_DATA\n")
        for r in np.column_stack([chans[n] for n in names]):
            f.write("\t".join(f"{v:.9g}" for v in r) + "\n")
        f.write("END_DATA\n")


def channels_toml(fmt: str, direction: str = "cw", mat_names: bool = False) -> str:
    file = {"csv": 'format = "csv"\ntime_column = "Zeit [s]"\ndelimiter = ";"\ndecimal = ","\nencoding = "latin-1"',
            "tdms": 'format = "tdms"', "mat": 'format = "mat"', "vendor_text": 'format = "vendor_text"'}[fmt]
    text = CHANNELS.format(file=file, direction=direction)
    if mat_names:
        text = text.replace('"Mach1.P1.X"', '"Mach1_P1_X"').replace('"Mach1.P1.Y"', '"Mach1_P1_Y"').replace(
            '"Ext. sync. 1"', '"Ext__sync__1"')
    return text

"""Write an example rig file as a DAQ would: a stepped-speed rub test of the paper's rig with a
3 N side load, as a ';'-delimited CSV with decimal commas (latin-1), two eddy-current probes at 45
degrees either side of the top in volts with their gap (7874 V/m), the Y column before the X one,
the shaft turning clockwise, a negative-going keyphasor pulse train (one pulse missed, one doubled),
no speed channel, 12.8 kHz; and the channel description that ingests it.

    python scripts/example_rig_file.py -o rig_run.csv      # also writes rig_run.channels.toml
    rubsweep ingest rig_run.csv --channels rig_run.channels.toml -o rec.parquet
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rubsweep import config  # noqa: E402
from rubsweep.synth import recording, stepped_plan  # noqa: E402
from tests import rigfiles  # noqa: E402  (the rig-file writer the ingest tests use)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--out", default="rig_run.csv")
    ap.add_argument("--force-N", type=float, default=3.0, help="the hidden side load (N), downwards")
    args = ap.parse_args()
    rig = config.load(ROOT / "configs" / "paper_rig.toml").rig
    cols, _ = recording(rig.model(0.12), rig, *stepped_plan(rig), effect="side_load",
                        params={"force_N": args.force_N, "angle_deg": -90.0}, seed=7, fs_hz=12_800.0)
    out = Path(args.out)
    rigfiles.write_csv(out, cols["t"], rigfiles.rig_channels(cols))
    ch = out.with_suffix(".channels.toml")
    ch.write_text(rigfiles.channels_toml("csv"))
    print(f"wrote {out} ({len(cols['t']):,} samples at 12.8 kHz) and {ch}")


if __name__ == "__main__":
    main()

"""The rig file the example notebook diagnoses (docs/notebooks/data/): a stepped test of the paper's
rig with a hidden 3 N side load, as a DAQ writes it (probe volts, a keyphasor voltage with one
missed and one doubled pulse, a German CSV), and its channel description. Reproducible: seed 7.

    python scripts/make_notebook_data.py
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rubsweep import config  # noqa: E402
from rubsweep.synth import recording, stepped_plan  # noqa: E402
from tests import rigfiles as R  # noqa: E402


def main() -> None:
    rig = config.load(ROOT / "configs" / "paper_rig.toml").rig
    cols, _ = recording(rig.model(0.12), rig, *stepped_plan(rig, speeds=(0.3, 0.45, 0.6, 0.7), holds_s=0.35),
                        effect="side_load", params={"force_N": 3.0, "angle_deg": -90.0}, seed=7, fs_hz=5000.0)
    out = ROOT / "docs" / "notebooks" / "data"
    out.mkdir(parents=True, exist_ok=True)
    R.write_csv(out / "rig_run.csv", cols["t"], R.rig_channels(cols))
    (out / "channels.toml").write_text(R.channels_toml("csv"))
    print(f"wrote {out / 'rig_run.csv'} ({len(cols['t'])} samples) and {out / 'channels.toml'}")


if __name__ == "__main__":
    main()

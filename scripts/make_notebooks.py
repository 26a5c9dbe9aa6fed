"""The example notebooks of docs/notebooks/, written cell by cell (un-executed: the tests run them,
tests/test_notebooks.py). Rerun after changing a cell here:

    python scripts/make_notebooks.py
"""

import os
from pathlib import Path

os.chdir(Path(__file__).resolve().parents[1])
import nbformat as nbf  # noqa: E402


rig = Path("configs/paper_rig.toml").read_text()


def nb(cells):
    n = nbf.v4.new_notebook()
    n.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    n.cells = [nbf.v4.new_markdown_cell(c[1]) if c[0] == "md" else nbf.v4.new_code_cell(c[1]) for c in cells]
    return n


paper = nb([
    ("md", "# The paper's regime map, with its boundaries and branches\n\n"
           "The rig of Wang, Li & Liu (Symmetry 2025, Table 2) on a coarse grid, so that this notebook runs in "
           "seconds (the shipped `configs/paper.toml` has the paper's 27 x 9 grid). Lengths are in units of the "
           "unbalance eccentricity e, speeds are Omega = omega / omega0."),
    ("code", "import rubsweep as rs\n\n"
             "cfg = rs.load_config('''\n[model]\nzeta = 0.042\nbeta = 0.2927\nR0 = 1.4967\nRd = 561.25\nmu = 0.12\n\n"
             "[sweep]\nomega = { start = 0.1, stop = 1.3, num = 9 }\nmu = { start = 0.0, stop = 0.3, num = 4 }\n"
             "initial_conditions = 3\nseed = 0\n''')\ncfg.model"),
    ("code", "regime_map = rs.run_map(cfg, jobs=1, progress=False)\nregime_map"),
    ("md", "Each circle is a cell, split into the regimes its starts found; the curves are the closed-form "
           "existence boundaries (Omega_l, Omega_u, saddle-node, Hopf, DF)."),
    ("code", "regime_map.plot();"),
    ("code", "counts = {}\nfor (omega, mu), regimes in sorted(regime_map.cells().items()):\n"
             "    counts[len(regimes)] = counts.get(len(regimes), 0) + 1\n"
             "print('cells by number of coexisting regimes:', counts)"),
    ("md", "Every synchronous response at mu = 0.12, stable or not, continued in Omega: the fold of full annular "
           "rub, its Hopf point, and where the orbit touches and leaves the stator."),
    ("code", "br = rs.branches(cfg, mu=0.12, starts=0)\nfor e in br.events():\n"
             "    print(f\"{e['event']:15s} Omega = {e['omega']:.5f}  r_max = {e['r_max']:.3f} e\")"),
    ("code", "from rubsweep import theory\n"
             "{k: round(v, 5) for k, v in theory.transition_speeds(cfg.model).items()}"),
])

diag = nb([
    ("md", "# A rig file ingested and diagnosed\n\n"
           "`data/rig_run.csv` is what a DAQ wrote during a stepped test of the paper's rig: two proximity "
           "probes in volts at 45 and 135 degrees, a keyphasor voltage (with one missed and one doubled pulse), "
           "a German CSV (`;`, decimal comma). `data/channels.toml` describes it. Something the nominal model "
           "does not have is hidden in it (`scripts/make_notebook_data.py` made it)."),
    ("code", "import rubsweep as rs\n\nrecording = rs.ingest('data/rig_run.csv', 'data/channels.toml')\n"
             "for line in recording.meta['ingest_report']:\n    print(line)"),
    ("code", f"rig = rs.load_config('''\n{rig}''')\nrig.rig"),
    ("md", "Calibrate the rig on the recording, then fit the candidates (here one, to keep the notebook quick; "
           "leave out `effects` for the whole catalogue: it takes a minute or two)."),
    ("code", "report = rs.diagnose(recording, rig, jobs=1, effects=['side_load'])\n"
             "report.verdict.effect, report.verdict.parameters, report.verdict.adequate"),
    ("md", "The report shows itself: the same page as `rubsweep diagnose --html`."),
    ("code", "report"),
    ("code", "print(report.corrected_config())"),
])

Path("docs/notebooks/paper_map.ipynb").write_text(nbf.writes(paper))
Path("docs/notebooks/rig_file_diagnosis.ipynb").write_text(nbf.writes(diag))

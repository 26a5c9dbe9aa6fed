"""Trustworthy under faults: SIGKILL at random moments loses nothing, bad input never crashes."""

from __future__ import annotations

import pytest

import math
import os
import random
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq

from .conftest import ROOT

pytestmark = pytest.mark.slow  # end to end: run in CI, not in the fast tier

PAPER = ROOT / "configs" / "paper.toml"


def rows(path):
    return [{k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
            for r in pq.read_table(path).to_pylist()]


def _map(cfg, out, *extra):
    return [sys.executable, "-m", "rubsweep.cli", "map", str(cfg), "-o", str(out), "--jobs", "2", "-q", *extra]


def test_sigkill_three_times_then_resume_equals_uninterrupted(tmp_path):
    cfg = tmp_path / "grid.toml"
    # 720 runs in parts of 8: the first attempt is killed within 0.8 s of its first part, the
    # others (parts already there) within 0.8 s of their start
    text = PAPER.read_text().replace("num = 27", "num = 20")
    cfg.write_text(text.replace("[sweep]", "[solver]\nchunk_size = 8\n\n[sweep]"))
    ref = tmp_path / "ref.parquet"
    r = subprocess.run(_map(cfg, ref), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "map.parquet"
    parts = tmp_path / "map.parquet.parts"
    rng = random.Random(7)
    kills = 0
    for attempt in range(3):
        p = subprocess.Popen(_map(cfg, out, *(["--resume"] if attempt else [])), stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, start_new_session=True)
        # wait until it is computing (a part appears or time passes), then kill the whole group at a random moment
        t0 = time.time()
        while time.time() - t0 < 60 and not list(parts.glob("part-*.parquet")) and p.poll() is None:
            time.sleep(0.02)
        time.sleep(rng.uniform(0.0, 0.8))
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            kills += 1
        p.wait()
    assert kills == 3, "the sweep finished before it could be killed three times; enlarge the grid"
    assert not out.exists()
    r = subprocess.run(_map(cfg, out, "--resume"), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    got = rows(out)
    assert len({(g["omega"], g["mu"], g["ic"]) for g in got}) == len(got) == 20 * 9 * 4
    assert got == rows(ref)

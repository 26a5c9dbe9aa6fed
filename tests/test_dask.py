"""A real dask.distributed LocalCluster (2 workers): the same map as a local run, row for row."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import pyarrow.parquet as pq
import pytest

from .conftest import ROOT

pytestmark = pytest.mark.slow  # end to end: run in CI, not in the fast tier

distributed = pytest.importorskip("distributed")


def rows(path):
    return [{k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
            for r in pq.read_table(path).to_pylist()]


def test_sweep_through_a_dask_scheduler(tmp_path):
    smoke = ROOT / "configs" / "smoke.toml"
    local = tmp_path / "local.parquet"
    r = subprocess.run([sys.executable, "-m", "rubsweep.cli", "map", str(smoke), "-o", str(local), "--jobs", "1"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        out = tmp_path / "dask.parquet"
        r = subprocess.run([sys.executable, "-m", "rubsweep.cli", "map", str(smoke), "-o", str(out),
                            "--backend", "dask", "--scheduler", cluster.scheduler_address],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
    assert rows(out) == rows(local)


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    smoke = ROOT / "configs" / "smoke.toml"
    r = subprocess.run([sys.executable, "-m", "rubsweep.cli", "map", str(smoke), "-o", str(tmp_path / "m.parquet"),
                        "--backend", "dask", "--scheduler", "tcp://127.0.0.1:1"], capture_output=True, text=True, timeout=600,
                       env={**os.environ, "RUBSWEEP_DASK_TIMEOUT": "2"})
    assert r.returncode == 2
    assert "scheduler" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "m.parquet.parts").exists()

"""Shared fixtures: the paper's model and reference facts (read from ../shared when present).

The end-to-end diagnoses run on one process (``jobs=1``) but for one
(test_concealed_effect_is_named, which keeps the fits side by side and the spread stages): the
suite's two workers fill the two cores already, and there a diagnosis on two processes spent
20-40% more CPU for the same numbers (the side-load CLI diagnosis: 32-38 s of CPU against 26-28 s).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from rubsweep.config import Model

ROOT = Path(__file__).resolve().parents[1]
OMEGA0 = 571.1883  # rad/s, Table 2 of the paper


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session):
    """The kernels compiled side by side before any test, two processes (a fresh clone
    has no numba cache: one after the other they take twice as long), before pytest-xdist starts
    its workers; the workers then load them from numba's cache."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        return
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    # the feature kernels (4 s) beside the profile kernel (28 s), the shorter of the two
    code = ("from rubsweep.simulate import warm; warm('steady')",
            "from rubsweep.simulate import warm; warm('profile'); from rubsweep.diagnose.features import warm; warm()")
    procs = [subprocess.Popen([sys.executable, "-c", c], env=env) for c in code]
    for p in procs:
        p.wait()


def reference_path() -> Path:
    """The paper's reference.toml: ../shared/paper beside the checkout, else the copy in tests/data."""
    env = os.environ.get("RUBSWEEP_REFERENCE")
    for p in ([Path(env)] if env else []) + [ROOT.parent / "shared" / "paper" / "reference.toml",
                                             ROOT / "tests" / "data" / "reference.toml"]:
        if p.exists():
            return p
    raise FileNotFoundError("reference.toml not found")


@pytest.fixture(scope="session")
def reference() -> dict:
    return tomllib.loads(reference_path().read_text())


@pytest.fixture(scope="session")
def paper() -> Model:
    return Model(zeta=0.042, beta=0.2927, R0=1.4967, Rd=561.25, mu=0.12)

"""rubsweep: regime maps of rotor/stator rub (Jeffcott rub model, Wang, Li & Liu, Symmetry 2025).

As a library (every CLI command is a thin layer over these)::

    import rubsweep as rs
    cfg = rs.load_config("configs/paper.toml")
    regime_map = rs.run_map(cfg, jobs=2)
    report = rs.diagnose("rec.parquet", "configs/paper_rig.toml")

See :mod:`rubsweep.api`. The names ``simulate``, ``classify``, ``boundaries``, ``diagnose`` and
``ingest`` are the API's functions; the modules of those names are reached with ``from
rubsweep.diagnose import report`` (not ``import rubsweep.diagnose.report``).
"""

__version__ = "0.1.0"

# submodules named like functions of the API: loaded first, so that the package's names below stay
# the functions (a submodule's first import sets its name on the package)
from . import boundaries as _boundaries_module  # noqa: E402,F401
from . import compare as _compare_module  # noqa: E402,F401
from . import classify as _classify_module  # noqa: E402,F401
from . import diagnose as _diagnose_package  # noqa: E402,F401
from . import ingest as _ingest_package  # noqa: E402,F401
from . import simulate as _simulate_module  # noqa: E402,F401
from .api import (  # noqa: E402
    Branches, InputError, RegimeMap, boundaries, branches, classify, compare, diagnose, identify_friction,
    identify_stiffness, info, ingest, load_config, read, run_map, simulate, sweep_speed, synth_recording,
)

__all__ = ["load_config", "run_map", "RegimeMap", "simulate", "classify", "boundaries", "branches", "Branches",
           "read", "info", "ingest", "diagnose", "compare", "sweep_speed", "synth_recording", "identify_stiffness",
           "identify_friction", "InputError", "__version__"]

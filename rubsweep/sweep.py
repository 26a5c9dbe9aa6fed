"""The Omega-mu sweep: grid x starts -> chunks -> joblib workers -> Parquet parts -> one map.

Each finished chunk is written at once, atomically, as its own part in ``<out>.parts/``, so an
interrupted sweep (Ctrl-C, a killed process) loses at most the chunks that were running.
``resume`` reads the parts, checks that they were made by the same config, and runs only the
missing (omega, mu, ic) runs. When all runs are done the parts are merged, sorted by
(omega, mu, ic), into the map file and the parts folder is removed. A run's result depends only
on (config, omega, mu, ic), never on the chunking, the number of jobs or the resume history.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .config import Config, Model, Solver
from .errors import InputError
from .initial import ic_kind
from .io import write, versions

# feature columns of the map, in order (spec "Map (Parquet)" plus ours)
FEATURES = (
    "contact_fraction", "r_min", "r_max", "r_mean", "dominant_frequency", "dominant_amplitude",
    "fwd_1x", "bwd_1x", "fwd_1x_fraction", "whirl_speed", "rolling_fraction",
    "stick_slip_transitions", "vrel_mean", "vrel_min", "vrel_max",
)
SCHEMA = pa.schema(
    [
        ("omega", pa.float64()), ("mu", pa.float64()), ("ic", pa.int64()), ("ic_kind", pa.string()),
        ("regime", pa.string()), ("contact_state", pa.string()), ("detail", pa.string()),
        ("status", pa.string()), ("periods", pa.int64()), ("steps", pa.int64()),
        ("x0", pa.float64()), ("y0", pa.float64()), ("vx0", pa.float64()), ("vy0", pa.float64()),
    ]
    + [(f, pa.float64()) for f in FEATURES]
)


class Interrupted(Exception):
    """The sweep was stopped (Ctrl-C); finished runs are saved in the parts folder."""

    def __init__(self, done: int, total: int, parts: Path):
        self.done, self.total, self.parts = done, total, parts
        super().__init__(f"interrupted: {done} of {total} runs saved in {parts}; continue with --resume")


@dataclass(frozen=True)
class Task:
    omega: float
    mu: float
    ic: int

    @property
    def key(self) -> tuple[float, float, int]:
        return (self.omega, self.mu, self.ic)


@dataclass
class MapSummary:
    path: Path
    runs: int
    ran: int  # runs computed in this invocation (the rest came from parts)
    seconds: float
    regimes: dict[str, int]
    faults: int  # runs recorded as 'other' because they diverged or failed


MAX_RUNS = 20_000_000  # one map; beyond this, split the grid into several configs


def n_runs(cfg: Config) -> int:
    """Runs in the sweep, counted without building the task list."""
    if cfg.sweep is None:
        raise InputError("has no [sweep] table; a map needs one", cfg.path)
    sw = cfg.sweep
    return len(sw.omega) * len(sw.mu) * sw.initial_conditions


def grid_tasks(cfg: Config) -> list[Task]:
    """Every (omega, mu, ic) of the sweep, in a fixed order."""
    n = n_runs(cfg)
    if n > MAX_RUNS:
        raise InputError(f"has {n:,} runs, more than one map holds ({MAX_RUNS:,}); split the grid", cfg.path, "[sweep]")
    sw = cfg.sweep
    return [Task(o, mu, i) for mu in sw.mu for o in sw.omega for i in range(sw.initial_conditions)]


def expected_cost(m: Model, task: Task) -> float:
    """Relative cost of a run, for scheduling the expensive ones first (longest-job-first).

    Runs that end in quasi-periodic or chaotic partial rub integrate to the cap; theory says
    where: in the rub range with no stable full annular state and mu below roughly DF + 0.3.
    """
    from . import theory

    lim = theory.omega_rub_limits(m)
    if lim is None or not (lim[0] < task.omega < lim[1]):
        return 1.0
    mm = m.with_mu(task.mu)
    if any(theory.full_annular_stable(mm, task.omega, R) for R in theory.full_annular_radii(mm, task.omega)):
        return 1.0
    return 20.0


def ordered_chunks(m: Model, tasks: list[Task], size: int) -> list[list[Task]]:
    """Chunks of ``size`` runs, the expensive ones first so no worker idles at the end."""
    cost: dict = {}
    for t in tasks:
        cell = (t.omega, t.mu)
        if cell not in cost:
            cost[cell] = expected_cost(m, t)
    order = sorted(tasks, key=lambda t: (-cost[(t.omega, t.mu)], t.key))
    return [order[i : i + size] for i in range(0, len(order), size)]


def run_one(m: Model, solver: Solver, seed: int, task: Task) -> dict[str, Any]:
    """One map row: simulate, classify, and keep the deciding features; faults become 'other'."""
    from .simulate import simulate

    row: dict[str, Any] = {"omega": task.omega, "mu": task.mu, "ic": task.ic, "ic_kind": ic_kind(task.ic)}
    try:
        run = simulate(m.with_mu(task.mu), task.omega, solver, ic=task.ic, seed=seed)
    except Exception as exc:  # a numerical fault is a result, not a crash
        row.update(regime="other", contact_state="none", detail=f"error: {type(exc).__name__}: {exc}",
                   status="error", periods=0, steps=0)
        return row
    row.update(
        regime=run.result.regime, contact_state=run.result.contact_state, detail=run.result.detail,
        status=run.status, periods=run.periods, steps=run.steps,
        x0=float(run.y0[0]), y0=float(run.y0[1]), vx0=float(run.y0[2]), vy0=float(run.y0[3]),
    )
    for f in FEATURES:
        v = run.features.get(f)
        row[f] = float(v) if v is not None else math.nan
    return row


def run_chunk(model: dict, solver: dict, seed: int, tasks: list[tuple[float, float, int]]) -> list[dict]:
    """A worker's job: run a chunk of tasks (plain data in, plain rows out, for any backend)."""
    m = Model.from_dict(model)
    s = Solver(**solver)
    return [run_one(m, s, seed, Task(*t)) for t in tasks]


def rows_to_table(rows: list[dict]) -> pa.Table:
    cols = {}
    for f in SCHEMA:
        vals = [r.get(f.name) for r in rows]
        if pa.types.is_floating(f.type):
            vals = [math.nan if v is None else float(v) for v in vals]
        cols[f.name] = pa.array(vals, type=f.type)
    return pa.table(cols, schema=SCHEMA)


# ---------------------------------------------------------------------------------------
# parts folder


def parts_dir(out: Path) -> Path:
    return out.with_name(out.name + ".parts")


def _identity(cfg: Config) -> dict[str, Any]:
    """What must match for parts to be resumed: everything that changes a row."""
    d = cfg.to_dict()
    d["solver"] = {k: v for k, v in d["solver"].items() if k != "chunk_size"}
    d.pop("rig", None)
    return d


def _diff(a: Any, b: Any, prefix: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += _diff(a.get(k), b.get(k), f"{prefix}{k}.")
        return out
    return [] if a == b else [f"{prefix.rstrip('.')}: {a!r} -> {b!r}"]


def _read_parts(pdir: Path, cfg: Config) -> set:
    """Keys of the runs already saved in a parts folder made by the same config."""
    manifest = pdir / "manifest.json"
    if not manifest.exists() and not any(pdir.glob("part-*.parquet")):
        _write_manifest(pdir, cfg)  # killed between creating the folder and writing the manifest
    try:
        saved = json.loads(manifest.read_text())
    except (OSError, ValueError):
        raise InputError("is not a rubsweep parts folder (no readable manifest.json); delete it", pdir) from None
    diffs = _diff(saved.get("identity"), _identity(cfg))
    if diffs:
        raise InputError(f"was made with a different config ({'; '.join(diffs[:3])}); cannot resume", pdir)
    done: set = set()
    for t in _part_tables(pdir):
        done.update(_keys(t))
    return done


def _part_tables(pdir: Path) -> list[pa.Table]:
    """Readable parts (a part that cannot be read is not complete: its runs are redone)."""
    tables = []
    for f in sorted(pdir.glob("part-*.parquet")):
        try:
            tables.append(pq.read_table(f))
        except Exception:
            continue
    return tables


def _keys(t: pa.Table) -> list[tuple[float, float, int]]:
    return list(zip(t.column("omega").to_pylist(), t.column("mu").to_pylist(), t.column("ic").to_pylist()))


def _write_manifest(pdir: Path, cfg: Config) -> None:
    tmp = pdir / ".manifest.json.tmp"
    tmp.write_text(json.dumps({"identity": _identity(cfg)}, indent=1))
    os.replace(tmp, pdir / "manifest.json")


def _next_part(pdir: Path) -> int:
    nums = [int(f.stem.split("-")[1]) for f in pdir.glob("part-*.parquet")]
    return max(nums, default=-1) + 1


def run_map(
    cfg: Config,
    out: str | Path,
    *,
    jobs: int = 2,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    backend: str | None = None,
    scheduler: str | None = None,
) -> MapSummary:
    """Sweep the config's grid and write the map Parquet to ``out``."""
    t_start = time.perf_counter()
    out = Path(out)
    if not out.parent.exists():
        raise InputError("output folder does not exist", out.parent)
    tasks = grid_tasks(cfg)
    pdir = parts_dir(out)
    done: set = set()
    if pdir.exists():
        if not resume:
            raise InputError("holds an unfinished sweep; continue it with --resume or delete the folder", pdir)
        for stale in pdir.glob(".*.tmp"):  # half-written parts of a killed run
            stale.unlink(missing_ok=True)
        done = _read_parts(pdir, cfg)
    else:
        pdir.mkdir()
        _write_manifest(pdir, cfg)
    todo = [t for t in tasks if t.key not in done]
    total = len(tasks)
    n_done = total - len(todo)
    if progress:
        progress(n_done, total)

    chunks = ordered_chunks(cfg.model, todo, cfg.solver.chunk_size)
    part = _next_part(pdir)
    model = cfg.model.to_dict()
    solver = asdict(cfg.solver)
    seed = cfg.sweep.seed
    try:
        for rows in _execute(chunks, model, solver, seed, jobs, backend, scheduler):
            write(rows_to_table(rows), None, pdir / f"part-{part:06d}.parquet")
            part += 1
            n_done += len(rows)
            if progress:
                progress(n_done, total)
    except KeyboardInterrupt:
        raise Interrupted(n_done, total, pdir) from None
    except BaseException:
        if not any(pdir.glob("part-*.parquet")):  # nothing saved: leave nothing behind
            shutil.rmtree(pdir, ignore_errors=True)
        raise

    table = merge_parts(pdir, tasks)
    meta = {
        "kind": "map",
        "config": cfg.to_dict(),
        "config_file": cfg.path,
        "solver": solver,
        "versions": versions(),
        "runs": total,
    }
    write(table, meta, out)
    shutil.rmtree(pdir, ignore_errors=True)
    regimes = {}
    for r in table.column("regime").to_pylist():
        regimes[r] = regimes.get(r, 0) + 1
    faults = int(np.sum(np.isin(table.column("status").to_numpy(zero_copy_only=False), ["diverged", "error"])))
    return MapSummary(out, total, len(todo), time.perf_counter() - t_start, regimes, faults)


def merge_parts(pdir: Path, tasks: list[Task]) -> pa.Table:
    """All parts as one table: one row per task, sorted by (omega, mu, ic)."""
    tables = _part_tables(pdir)
    table = pa.concat_tables(tables) if tables else rows_to_table([])
    keys = _keys(table)
    first: dict = {}
    for i, k in enumerate(keys):
        first.setdefault(k, i)
    missing = [t for t in tasks if t.key not in first]
    if missing:
        raise RuntimeError(f"{len(missing)} runs missing after the sweep (first: {missing[0]})")
    order = sorted((t.key for t in tasks))
    return table.take(pa.array([first[k] for k in order]))


BACKENDS = ("loky", "dask")


def _execute(chunks, model, solver, seed, jobs, backend, scheduler=None) -> Iterable[list[dict]]:
    """Yield finished chunks' rows as they complete (unordered).

    ``loky``: local worker processes. ``dask``: a dask.distributed cluster through joblib's dask
    backend, at ``scheduler`` (tcp://host:8786), or a LocalCluster of ``jobs`` workers if none.
    """
    if not chunks:
        return
    payload = [[t.key for t in c] for c in chunks]
    if jobs == 1 and backend in (None, "loky"):
        for c in payload:
            yield run_chunk(model, solver, seed, c)
        return
    from joblib import Parallel, delayed, parallel_config

    # compile (or load the cached kernel) once here so local workers find it in the cache
    run_chunk(model, solver, seed, [(0.5, 0.1, 0)])
    tasks = (delayed(run_chunk)(model, solver, seed, c) for c in payload)
    if backend == "dask":
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise InputError("needs dask.distributed: pip install 'rubsweep[dask]'", key="--backend dask") from None
        cluster = None
        if scheduler is None:
            cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None)
            scheduler = cluster.scheduler_address
        try:
            # how long to wait for a scheduler: 10 s, or RUBSWEEP_DASK_TIMEOUT (seconds)
            client = Client(scheduler, timeout=f"{float(os.environ.get('RUBSWEEP_DASK_TIMEOUT', '10')):g}s")
        except OSError as exc:
            raise InputError(f"cannot reach the dask scheduler ({exc})", key=f"--scheduler {scheduler}") from None
        try:
            with parallel_config(backend="dask", n_jobs=-1):
                yield from Parallel(return_as="generator_unordered", batch_size=1)(tasks)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        return
    with parallel_config(backend="loky", n_jobs=jobs):
        yield from Parallel(return_as="generator_unordered")(tasks)


BYTES_PER_RUN = 350.0  # compressed map row, measured on the paper grid


@dataclass
class Estimate:
    runs: int
    seconds: float  # wall time on the given jobs
    bytes: float


def estimate(cfg: Config, jobs: int, sample: int = 8) -> Estimate:
    """Time and disk a sweep will take, from a few timed runs of its own grid."""
    n = n_runs(cfg)
    sw = cfg.sweep
    sample = max(1, min(sample, n // 50))  # a small grid cannot take long: do not time many runs of it
    rng = np.random.default_rng(12345)
    picks = [Task(float(rng.choice(sw.omega)), float(rng.choice(sw.mu)), int(rng.integers(sw.initial_conditions)))
             for _ in range(sample)]
    run_one(cfg.model, cfg.solver, sw.seed, picks[0])  # compile or load the kernel outside the timing
    t0 = time.perf_counter()
    for t in picks:
        run_one(cfg.model, cfg.solver, sw.seed, t)
    per_run = (time.perf_counter() - t0) / sample
    return Estimate(n, per_run * n / max(jobs, 1), BYTES_PER_RUN * n)


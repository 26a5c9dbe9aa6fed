"""rubsweep as a library: what every ``rubsweep`` command calls, for notebooks and scripts.

    import rubsweep as rs
    cfg = rs.load_config("configs/paper.toml")
    m = rs.run_map(cfg, jobs=2)                      # a RegimeMap: m.table, m.to_pandas(), m.plot(), m.write(path)
    run = rs.simulate(cfg, omega=0.7, mu=0.12, ic="rest")
    rs.classify(run).regime                          # 'full_annular'
    rep = rs.diagnose("rec.parquet", "configs/paper_rig.toml", jobs=2)
    rep.verdict.effect, rep.corrected_config()       # a Report shows itself in Jupyter

Dimensionless quantities are those of Eq. (4) (lengths in units of the unbalance eccentricity e,
speeds Omega = omega / omega0); a recording is SI (m, s, rad/s). Bad input raises
`InputError` naming the file and the key, as the CLI prints it.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from . import config as _config
from .config import Config
from .errors import InputError
from .io import RunData

__all__ = ["load_config", "run_map", "RegimeMap", "simulate", "classify", "boundaries", "branches", "Branches",
           "read", "info", "ingest", "diagnose", "compare", "sweep_speed", "synth_recording", "identify_stiffness",
           "identify_friction", "InputError"]


def load_config(source: str | Path | Config) -> Config:
    """A validated config (the keys of docs/interfaces.md).

    Parameters
    ----------
    source : str, Path or Config
        A TOML file's path, or TOML text itself (a string holding a newline or starting with a
        ``[table]``), or a Config (returned as it is).

    Returns
    -------
    Config
        The model (with any ``[effects]`` switched on), sweep, rig and solver settings.

    Raises
    ------
    InputError
        Malformed TOML, an unknown key, a wrong type or value: the message names the file and the key.
    """
    if isinstance(source, Config):
        return source
    text = str(source)
    if isinstance(source, str) and ("\n" in text or text.lstrip().startswith("[")) and not Path(text).exists():
        import tomllib

        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"not valid TOML: {exc}", "<toml text>") from None
        return _config.from_dict(data, path="<toml text>")
    return _config.load(source)


def _within(v: float, quantity: str, key: str, positive: bool = False) -> None:
    """A speed Omega or a friction mu given by the user: finite, >= 0 (> 0 if ``positive``) and at most
    config.MAX's bound; else the one-line error naming the option."""
    import math

    from .config import MAX

    if not math.isfinite(v) or (v <= 0 if positive else v < 0) or v > MAX[quantity]:
        raise InputError(f"must be {'> 0' if positive else '>= 0'} and <= {MAX[quantity]:g} (got {v:g})", key=key)


def _outputs(path) -> list | None:
    """The files a figure goes to: one path, several, or None (the Figure itself, open)."""
    return None if path is None else ([path] if isinstance(path, (str, Path)) else list(path))


def _pandas(table):
    try:
        return table.to_pandas()
    except ImportError:
        raise ImportError("to_pandas() needs pandas: pip install pandas") from None


@dataclass
class RegimeMap:
    """A regime map: one row per (Omega, mu, start) run (``docs/interfaces.md``, "Map"), the
    config that made it and the file's metadata."""

    table: Any  # pyarrow.Table
    config: Config
    meta: dict = field(default_factory=dict)
    path: Path | None = None
    summary: Any = field(default=None, repr=False)  # of run_map: runs, computed now, seconds, regimes, faults

    def to_pandas(self):
        return _pandas(self.table)

    def cells(self) -> dict[tuple[float, float], set[str]]:
        """{(Omega, mu): the set of regimes found there from its starts}."""
        from .compare import regime_sets

        return regime_sets(self.table)

    def write(self, path: str | Path) -> Path:
        """The map as Parquet (or CSV by suffix), written atomically, with its metadata."""
        from .io import write

        write(self.table, self.meta, path)
        return Path(path)

    def layers(self, boundaries=None):
        """What a figure of the map draws: its cells' regime sets, the boundary curves (from a
        boundaries table, else the closed forms without DW) and the theory's coexistence regions."""
        from . import theory
        from .boundaries import CURVES, Window, boundaries_table, curve

        cells = self.cells()
        om_hi = max(k[0] for k in cells)
        mu_hi = max(max(k[1] for k in cells), 1e-3)
        bt = boundaries if boundaries is not None else boundaries_table(self.config.model, Window(0.0, om_hi, 0.0, mu_hi),
                                                                          dw=False)
        curves = {}
        for name in CURVES:
            o, u, _ = curve(bt, name)
            if len(o):
                curves[name] = (o, u)
        reg = theory.coexistence_regions(self.config.model, om_hi, mu_hi)
        return cells, curves, {"0": (*reg["0"], "#e41a1c"), "1": (*reg["1"], "#377eb8")}

    def plot(self, path=None, boundaries=None, observations: list[dict] | None = None):
        """The map with the theory's boundaries and coexistence regions (``rubsweep plot map``).

        Parameters
        ----------
        path : str, Path or list of them, optional
            The file (its path is returned) or files (a list) to write, PNG or SVG by suffix;
            without it a matplotlib Figure.
        boundaries : pyarrow.Table, optional
            A boundaries table (with DW) to draw instead of the closed forms alone.
        observations : list of dict, optional
            Points to overlay (omega, mu, regime, label), e.g. the paper's (``rubsweep.observations``).
        """
        from . import plot

        cells, curves, regions = self.layers(boundaries)
        m = self.config.model
        title = (f"regime map: zeta = {m.zeta:.4g}, beta = {m.beta:.4g}, R0 = {m.R0:.4g}, Rd = {m.Rd:.4g}; "
                 f"{len(self.table)} runs, {len(cells)} cells")
        if self.config.effects:  # a corrected config: the effects the map carries (the curves are the nominal theory's)
            title += "\nwith " + "; ".join(f"{e} ({', '.join(f'{k} = {v:.3g}' for k, v in p.items())})"
                                          for e, p in self.config.effects.items())
        out = plot.regime_map(cells, curves, regions, _outputs(path), observations=observations, title=title)
        return out[0] if path is None or isinstance(path, (str, Path)) else out

    def __repr__(self) -> str:
        counts: dict[str, int] = {}
        for r in self.table.column("regime").to_pylist():
            counts[r] = counts.get(r, 0) + 1
        return f"RegimeMap({len(self.table)} runs: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) + ")"


def run_map(config, jobs: int = 2, progress: bool | Callable = True, *, output: str | Path | None = None,
            resume: bool = False, backend: str = "loky", scheduler: str | None = None) -> RegimeMap:
    """Sweep the config's Omega-mu grid from several starts per cell (``rubsweep map``).

    Parameters
    ----------
    config : str, Path or Config
        A config with a ``[sweep]``.
    jobs : int
        Worker processes (joblib's loky, or dask workers).
    progress : bool or callable
        A bar on a terminal, or a function ``(done, total)`` called as runs finish.
    output : str or Path, optional
        The map's file. Finished chunks are saved beside it as they come, so an interrupted sweep
        resumes (``resume=True``) without redoing them. Without it the map is made in a temporary
        folder and only returned.
    resume : bool
        Continue an interrupted sweep from its parts folder (``rubsweep map --resume``).
    backend : {"loky", "dask"}
        Local processes, or a dask.distributed cluster.
    scheduler : str, optional
        The dask scheduler's address (default: a local cluster of ``jobs`` workers).

    Returns
    -------
    RegimeMap
        One row per (Omega, mu, start); a run's row depends only on (config, Omega, mu, start).
    """
    from .sweep import run_map as _run

    cfg = load_config(config)
    tmp = None
    if output is None:
        tmp = tempfile.TemporaryDirectory()
        output = Path(tmp.name) / "map.parquet"
    update, stop = (progress, lambda: None) if callable(progress) else _progress(not progress)
    try:
        summary = _run(cfg, Path(output), jobs=jobs, resume=resume, progress=update, backend=backend, scheduler=scheduler)
    finally:
        stop()
    m = read(output)
    m.summary = summary
    if tmp is not None:
        m.path = None
        tmp.cleanup()
    return m


def _progress(quiet: bool):
    from .progress import bar

    return bar(quiet)


def simulate(config, omega: float, mu: float | None = None, *, ic: int | str = "rest", seed: int = 0,
             transient: bool = True):
    """One run at (Omega, mu) to its steady state, classified (``rubsweep simulate``).

    Parameters
    ----------
    config : str, Path or Config
    omega : float
        Rotor speed Omega = omega / omega0 (dimensionless, > 0).
    mu : float, optional
        Friction coefficient (default: the config's).
    ic : int or str
        A start's name (``rest``, ``backward``, ``synchronous``, ``linear``, ``static``, ...) or number.
    seed : int
        Seed of the random starts.
    transient : bool
        Keep the transient's samples (else only the steady window's).

    Returns
    -------
    rubsweep.simulate.Run
        ``.result`` (regime, contact state, detail), ``.features``, ``.samples`` (tau, X, Y, X', Y',
        contact, stick; lengths in units of e) and ``.write(path)``.
    """

    from .initial import start_index
    from .simulate import simulate as _sim

    cfg = load_config(config)
    _within(omega, "omega", "--omega", positive=True)
    if mu is not None:
        _within(mu, "mu", "--mu")
    ic = start_index(ic)
    m = cfg.model if mu is None else cfg.model.with_mu(mu)
    run = _sim(m, float(omega), cfg.solver, ic=int(ic), seed=seed, keep_transient=transient)
    run.model, run.config = m, cfg
    return run


def classify(run, config=None):
    """The regime of a run or recording (``rubsweep classify``).

    Parameters
    ----------
    run : Run, RunData, str or Path
        A simulated run, a run or recording read, or its file.
    config : str, Path or Config, optional
        The ``[rig]`` of an SI recording whose metadata has none (clearance, contact radius).

    Returns
    -------
    Classification, FileClassification or SpeedAnalysis
        A simulated run's own result; a file's steady window classified (``.result.regime``,
        ``.to_dict()``); for a recording whose speed varies, window by window with its jumps.
    """
    from .recording import classify_file, speed_varies
    from .simulate import Run
    from .speedrun import analyse

    if isinstance(run, Run):
        return run.result
    cfg = load_config(config) if config is not None else None
    data = read(run) if isinstance(run, (str, Path)) else run
    if not isinstance(data, RunData):
        raise InputError("not a run or recording", getattr(data, "path", None))
    return analyse(data, cfg) if speed_varies(data) else classify_file(data, cfg)


def boundaries(config, *, dw: bool = True, jobs: int = 1):
    """The existence boundaries of the config's model in its [sweep] window (``rubsweep boundaries``).

    Parameters
    ----------
    config : str, Path or Config
    dw : bool
        Also the numerical DW curve (simulations; seconds).
    jobs : int
        Worker processes for DW.

    Returns
    -------
    (pyarrow.Table, dict)
        One row per point: curve (omega_l, omega_u, saddle_node, hopf, df, dw), omega, mu
        [, uncertainty]; and the file's metadata.
    """
    from .boundaries import DW_SCAN, DW_TOL, Window, boundaries_table
    from .io import versions

    cfg = load_config(config)
    sw = cfg.sweep
    w = Window(0.0, max(sw.omega) if sw else 1.3, 0.0, max(sw.mu) if sw else 0.4)
    table = boundaries_table(cfg.model, w, dw=dw, solver=cfg.solver, jobs=jobs)
    meta = {"kind": "boundaries", "config": cfg.to_dict(), "window": vars(w), "versions": versions(),
            "dw": {"method": "scan of mu from rest, then bisection", "scan_points": DW_SCAN, "tolerance_mu": DW_TOL,
                   "integration": "each run to its detected steady state, capped by [solver] max_periods / max_tau"}}
    return table, meta


@dataclass
class Branches:
    """Continued branches (``docs/interfaces.md``, "Branches"): the table, its metadata, and
    the continuation results behind them."""

    table: Any
    meta: dict
    results: list = field(default_factory=list, repr=False)

    def to_pandas(self):
        return _pandas(self.table)

    def events(self) -> list[dict]:
        """The located events, a dict each (event, branch, omega, mu, r_max, stable, detail)."""
        d = self.table.to_pydict()
        keys = ("event", "branch", "omega", "mu", "r_max", "stable", "detail")
        return [{k: d[k][i] for k in keys} for i in range(len(d["event"])) if d["event"][i]]

    def write(self, path: str | Path) -> Path:
        from .io import write

        write(self.table, self.meta, path)
        return Path(path)

    def plot(self, path=None, regime_map=None, others: Sequence["Branches"] = (), labels: Sequence[str] = (),
             title: str = ""):
        """Largest radius against the continued parameter, stable solid, unstable dashed, events
        marked (``rubsweep plot branches``).

        Parameters
        ----------
        path : str, Path or list of them, optional
            The file (its path is returned) or files (a list) to write; without it a matplotlib Figure.
        regime_map : RegimeMap, optional
            A map to draw below, with the events traced over mu (continue at several mu for curves).
        others : sequence of Branches
            More continuations drawn with these (e.g. a rig before and after its diagnosis).
        labels : sequence of str
            A name per continuation (this one first), for the legend.
        title : str
            What the figure's title starts with (e.g. the files' names).
        """
        from . import plot

        sets = [self, *others]
        data, methods, omega0 = [], [], set()
        cols: dict[str, list] = {}
        param = self.meta.get("continuation", {}).get("parameter", "omega")
        cfg = None
        for k, b in enumerate(sets):
            c = b.table.to_pydict()
            cont = b.meta.get("continuation", {})
            other = "mu" if param == "omega" else "omega"
            cfg_k = _config.from_dict(b.meta["config"]) if "config" in b.meta else None
            cfg = cfg or cfg_k
            methods.append(cont.get("method", ""))
            omega0.add(round(cfg_k.rig.omega0, 6) if cfg_k is not None and cfg_k.rig is not None else None)
            for br in dict.fromkeys(c["branch"]):
                idx = [i for i, v in enumerate(c["branch"]) if v == br]
                name = f"{labels[k]}: " if k < len(labels) and labels[k] else ""
                data.append({"label": f"{name}branch {br} ({'mu' if other == 'mu' else 'Omega'} = {c[other][idx[0]]:.4g})",
                             "lam": [c[param][i] for i in idx], "r_max": [c["r_max"][i] for i in idx],
                             "stable": [c["stable"][i] for i in idx],
                             "events": [(c["event"][i], c[param][i], c["r_max"][i]) for i in idx if c["event"][i]]})
            for key, v in c.items():
                cols.setdefault(key, []).extend(v)
        panel = None
        if regime_map is not None:
            cells, curves, regions = regime_map.layers()
            if param == "omega":
                for name in plot.EVENT_STYLE:
                    pts = sorted((cols["mu"][i], cols["omega"][i]) for i in range(len(cols["event"])) if cols["event"][i] == name)
                    if pts:
                        o, u = np.array([q[1] for q in pts]), np.array([q[0] for q in pts])
                        if len(set(u)) < len(u):  # several at one mu: not one curve, the points alone
                            o, u = np.c_[o, np.full(len(o), np.nan)].ravel(), np.c_[u, np.full(len(u), np.nan)].ravel()
                        curves["branch " + name] = (o, u)
            panel = dict(cells=cells, curves=curves, regions=regions,
                         title=(f"{regime_map.path.name}: " if regime_map.path else "")
                         + "the map, the theory's boundaries, and the continuation's events")
        w0s = sorted(omega0, key=lambda v: v is None)
        # one speed axis in rad/s where every continuation has a rig and their omega0 agree within 0.5%
        w0 = w0s[0] if param == "omega" and None not in omega0 and max(w0s) < 1.005 * min(w0s) else None
        title = (f"{title}: " if title else "") + f"{len(data)} branch(es), {', '.join(dict.fromkeys(methods))}"
        if cfg is not None and cfg.effects and len(sets) == 1:
            title += "; with " + ", ".join(cfg.effects)
        kw = dict(param=param, clearance=cfg.model.R0 if cfg else None, map_panel=panel, omega0=w0)
        out = plot.branches_figure(data, _outputs(path), title=title, **kw)
        return out[0] if path is None or isinstance(path, (str, Path)) else out

    def __repr__(self) -> str:
        ev = ", ".join(f"{e['event']} {e['omega']:.4g}" for e in self.events())
        return f"Branches({len(self.meta.get('branches', []))} branch(es), {len(self.table)} points; {ev})"


def branches(config, *, mu: float | Sequence[float] | None = None, omega: float | None = None,
             start: float | None = None, stop: float | None = None, method: str = "auto", starts: int = 4,
             echo: Callable | None = None) -> Branches:
    """Every synchronous response, stable or not, continued with its events (``rubsweep branches``).

    Parameters
    ----------
    config : str, Path or Config
        Any rig the kernel simulates, e.g. a diagnosis's corrected config.
    mu : float or sequence of float, optional
        Continue in Omega at this friction (or each of several); default the config's.
    omega : float, optional
        Continue in mu at this speed instead.
    start, stop : float, optional
        The window of the continued parameter (default Omega 0.05 .. the [sweep]'s top, or mu 0 .. 0.4).
    method : {"auto", "frame", "shooting"}
        The turning frame (isotropic rigs only), shooting on the once-per-revolution map, or auto.
    starts : int
        Parameters across the window where simulated steady states start more branches.
    echo : callable, optional
        ``echo(problem, branch)``: told as each continuation begins (branch None) and each branch ends.

    Returns
    -------
    Branches
        A row per point (docs/interfaces.md, "Branches"): radius, 1X, stability, Floquet
        multiplier, event (fold, hopf / neimark_sacker, period_doubling, contact_onset, contact_loss).
    """

    from . import periodic as B

    cfg = load_config(config)
    if mu is not None and omega is not None:
        raise InputError("give --mu (continue in Omega) or --omega (continue in mu), not both", key="--mu/--omega")
    param = "mu" if omega is not None else "omega"
    if omega is not None:
        fixed = [float(omega)]
    elif mu is None:
        fixed = [cfg.model.mu]
    else:
        fixed = [float(v) for v in (mu if isinstance(mu, (list, tuple, np.ndarray)) else [mu])]
    for v in fixed:  # the speed a continuation in mu holds, or the friction one in Omega holds
        _within(v, "omega", "--omega", positive=True) if param == "mu" else _within(v, "mu", "--mu")
    sw = cfg.sweep
    if param == "omega":
        lo = 0.05 if start is None else start
        hi = (max(sw.omega) if sw else 1.3) if stop is None else stop
    else:
        lo = 0.0 if start is None else start
        hi = (max(sw.mu) if sw else 0.4) if stop is None else stop
    for name, v in (("--from", lo), ("--to", hi)):
        _within(v, param, name, positive=param == "omega")
    if hi <= lo:
        raise InputError(f"must be above --from ({lo:g} >= {hi:g})", key="--to")
    results = []
    for v in fixed:
        m = cfg.model.with_mu(v) if param == "omega" else cfg.model
        prob = B.formulation(m, param, v, (lo, hi), cfg.solver, method)
        if echo:
            echo(prob, None)
        results.append(B.continue_branches(prob, starts=starts, echo=(lambda br, p=prob: echo(p, br)) if echo else None))
    table, meta = B.table(results, cfg)
    return Branches(table, meta, results)


def read(path: str | Path):
    """A file rubsweep wrote or reads, by what its metadata says it is.

    Parameters
    ----------
    path : str or Path
        Parquet (or CSV for a run or recording).

    Returns
    -------
    RegimeMap, Branches, pyarrow.Table or RunData
        A map, continued branches, boundaries, or a run or recording (t, x, y[, speed, keyphasor]).
    """
    from .io import read_run, read_table

    p = Path(path)
    if not p.exists():
        raise InputError("no such file", p)
    if p.suffix.lower() in (".parquet", ".pq"):
        table, meta = read_table(p)
        kind = meta.get("kind")
        if kind == "map":
            return RegimeMap(table, _config.from_dict(meta["config"]), meta, p)
        if kind == "branches":
            return Branches(table, meta)
        if kind == "boundaries":
            return table
    return read_run(p)


def info(path: str | Path) -> dict:
    """What made a rubsweep file (``rubsweep info``): its metadata (config, seed, solver settings,
    versions), with its number of rows and its columns as ``rows`` and ``columns``.

    Raises
    ------
    InputError
        A missing file, one that is not Parquet or CSV, or one without rubsweep metadata.
    """
    from .io import read_table

    table, meta = read_table(path)
    if not meta:
        raise InputError("has no rubsweep metadata", path)
    return {"rows": len(table), "columns": list(table.column_names), **meta}


def ingest(raw_path: str | Path, channels: str | Path) -> RunData:
    """A rig's raw file made a recording (``rubsweep ingest``).

    Parameters
    ----------
    raw_path : str or Path
        CSV/TSV, NI TDMS, MATLAB v5 or v7.3, or a vendor text export (TDMS and v7.3 need
        ``pip install 'rubsweep[rig-files]'``).
    channels : str or Path
        The channel description (TOML): columns, probe units, sensitivity, angles, gap; rotation;
        keyphasor; speed; slow roll.

    Returns
    -------
    RunData
        SI displacements at the stator plane (m), speed (rad/s), keyphasor, shaft angle; what the
        conversion did, step by step, in ``.meta["ingest_report"]``; ``.write(path)``.
    """
    from .ingest import as_run, ingest as _ingest

    ing = _ingest(raw_path, channels)
    run = as_run(ing, str(raw_path))
    run.meta.setdefault("ingest_report", list(ing.report))
    return run


def diagnose(recording, config, *, jobs: int = 2, effects: Sequence[str] | None = None,
             channels: str | Path | None = None, progress: Callable | None = None, stage: Callable | None = None,
             thorough: bool = False):
    """Calibrate the rig on a recording, then name the physics its model leaves out (``rubsweep diagnose``).

    Parameters
    ----------
    recording : str, Path or RunData
        An SI recording (t, x, y, speed, keyphasor), or a rig's raw file with ``channels``.
    config : str, Path or Config
        The rig's config with a ``[rig]`` (and optional ``[rig.uncertainty]``).
    jobs : int
        Processes that fit the candidates side by side.
    effects : sequence of str, optional
        The catalogue effects to try (default all); fewer fits, sooner.
    channels : str or Path, optional
        The channel description of a raw file.
    progress : callable, optional
        Called with each fitted model's name.
    stage : callable, optional
        Called with a line at each stage (what it does next, and about how long it takes).
    thorough : bool
        Fit every candidate in full, not only those the screen says can still win.

    Returns
    -------
    Report
        ``.verdict`` (``.effect``: a catalogue effect, ``none``, ``discovered`` or ``unexplained``;
        ``.adequate``, ``.parameters``, ``.reduced_chi2``, ...), ``.to_dict()`` (the JSON of
        docs/interfaces.md), ``.corrected_config()``, ``.figures()``, ``.html()``; in Jupyter it
        shows itself as the ``--html`` page.
    """
    from .catalogue import candidates
    from .diagnose import diagnose as _diagnose

    names = candidates(effects)  # before anything is read
    cfg = load_config(config)
    if isinstance(recording, RunData):
        run, source = recording, recording.path
    elif channels is not None:
        run, source = ingest(recording, channels), str(recording)
    else:
        run, source = read(recording), str(recording)
        if not isinstance(run, RunData):
            raise InputError("not a recording", recording)
    rep = _diagnose(run, cfg, jobs=jobs, candidates=names, progress=progress, stage=stage, thorough=thorough)
    rep.config, rep.source = cfg, source
    return rep


def compare(regime_map, boundaries=None):
    """A simulated map against the theory, cell by cell (``rubsweep compare``).

    Parameters
    ----------
    regime_map : RegimeMap, str or Path
        A map (or its file).
    boundaries : pyarrow.Table, optional
        A boundaries table whose DW curve to reuse (else DW is computed at the map's Omega).

    Returns
    -------
    rubsweep.compare.Comparison
        ``.to_dict()``: cells, agreeing, agreement (share) and the cells that differ with both regime sets.
    """
    from .compare import compare as _cmp

    m = read(regime_map) if isinstance(regime_map, (str, Path)) else regime_map
    if not isinstance(m, RegimeMap):
        raise InputError("not a map from `rubsweep map`", getattr(m, "path", None))
    return _cmp(m.table, m.config.model, m.config.solver, boundaries)


def sweep_speed(config, *, start: float | None = None, stop: float | None = None, rate: float = 1e-4,
                mu: float | None = None, ic: int | str = "rest", back: bool = False, profile: str | Path | None = None):
    """A run-up or coast-down with the state carried (``rubsweep sweep-speed``).

    Parameters
    ----------
    config : str, Path or Config
    start, stop : float
        The ramp's first and last speed Omega (or give ``profile``).
    rate : float
        |dOmega/dtau| of the ramp.
    mu : float, optional
        Friction (default: the config's).
    ic : int or str
        The start at the first speed (``rest``, ``backward``, ``synchronous``, ... or a number).
    back : bool
        Then the profile backwards from the final state and shaft angle (a hysteresis loop).
    profile : str or Path, optional
        A CSV of t and speed instead of a ramp (SI with a [rig]).

    Returns
    -------
    list of rubsweep.speedrun.SpeedRun
        The way there (and back): samples with speed and shaft angle; ``.table(model, config,
        direction)`` for a file.
    """

    from .initial import start_index
    from .speedrun import profile_runs, ramp, read_profile

    cfg = load_config(config)
    if mu is not None:
        _within(mu, "mu", "--mu")
    m = cfg.model if mu is None else cfg.model.with_mu(mu)
    if profile is not None:
        prof_tau, prof_om = read_profile(profile, cfg.rig.omega0 if cfg.rig is not None else 1.0)
    else:
        if start is None or stop is None:
            raise InputError("give --from and --to (or --profile)", key="--from/--to")
        for name, v in (("--from", start), ("--to", stop)):
            _within(v, "omega", name)
        prof_tau, prof_om = ramp(start, stop, rate)
    ic = start_index(ic)
    runs = profile_runs(m, prof_tau, prof_om, cfg.solver, ic=int(ic), back=back)
    for r in runs:
        r.model, r.config = m, cfg
    return runs


def synth_recording(config, *, effect: str | None = None, params: dict | None = None, mu: float | None = None,
                    noise_m: float = 1e-6, fs_hz: float = 10_000.0, seed: int = 0, profile: str | Path | None = None):
    """A synthetic SI recording of the config's rig, with an optional hidden effect (``rubsweep synth-recording``).

    Parameters
    ----------
    config : str, Path or Config
        A config with a ``[rig]``.
    effect : str, optional
        A catalogue effect (or a library term with a kernel slot) to hide in it.
    params : dict, optional
        Its SI parameters (``{"force_N": 3, "angle_deg": -90}``).
    mu : float, optional
        Friction (default: the rig's).
    noise_m, fs_hz, seed
        Probe noise (m RMS), sampling rate (Hz), noise seed.
    profile : str or Path, optional
        A CSV of t (s) and speed (rad/s) instead of the stepped test plan.

    Returns
    -------
    (RunData, dict)
        The recording (t, x, y m; speed rad/s; keyphasor), which does not say how noisy it is;
        and the truth (effect, parameters, mu, noise, seed, rig), to keep apart from it.
    """
    import math

    from .catalogue import check
    from .io import versions
    from .speedrun import read_profile
    from .synth import recording, stepped_plan

    cfg = load_config(config)
    if cfg.rig is None:
        raise InputError("needs a [rig] (SI parameters) to make a recording", cfg.path)
    params = dict(params or {})
    if effect is not None:
        params = check(effect, params)
    elif params:
        raise InputError("parameters given without --effect", key="--param")
    if not (math.isfinite(noise_m) and noise_m >= 0):
        raise InputError(f"must be >= 0 (got {noise_m})", key="--noise")
    if not (math.isfinite(fs_hz) and fs_hz > 0):
        raise InputError(f"must be > 0 (got {fs_hz})", key="--fs")
    m = cfg.rig.model(mu if mu is not None else (cfg.rig.mu if cfg.rig.mu is not None else cfg.model.mu))
    prof = read_profile(profile, cfg.rig.omega0) if profile is not None else stepped_plan(cfg.rig)
    cols, meta = recording(m, cfg.rig, *prof, solver=cfg.solver, seed=seed, noise_m=noise_m, fs_hz=fs_hz,
                           effect=effect, params=params)
    meta.pop("noise_m", None)  # the recording does not say how noisy it is: diagnose estimates it
    run = RunData(t=cols["t"], x=cols["x"], y=cols["y"], meta=dict(meta, versions=versions()), path="",
                  speed=cols["speed"], keyphasor=cols["keyphasor"])
    truth = {"effect": effect or "none", "parameters": params, "mu": m.mu, "noise_m": noise_m, "seed": seed,
             "rig": cfg.to_dict().get("rig")}
    return run, truth


def identify_stiffness(rig_file: str | Path):
    """Section 4 of the paper, Eqs. 5-13: equivalent mass, eccentricity, shaft, bearing and stator
    stiffness from a rig's description (``rubsweep identify stiffness``).

    Parameters
    ----------
    rig_file : str or Path
        TOML with [table1] (geometry, masses), [identification] (measured omega_s0, omega_b0; cs or
        zeta) and optionally [table2] to compare with.

    Returns
    -------
    rubsweep.identify.StiffnessResult
        ``.values`` (name, value, unit, source, reference, difference), ``.notes``, ``.rig``, and
        ``.config_text``: a config for ``rubsweep map``.
    """
    from .identify import identify_stiffness as _ident, read_rig_description, rig_toml

    t1, ident, ref = read_rig_description(rig_file)
    res = _ident(t1, ident, ref)
    res.config_text = rig_toml(res, str(rig_file))
    return res


def identify_friction(recording, config=None):
    """Section 4 of the paper, Eqs. 14-18: the friction coefficient from a recorded orbit, with a
    95% interval and mu against sliding speed (``rubsweep identify friction``).

    Parameters
    ----------
    recording : RunData, str or Path
        A recording (SI) or a simulated run.
    config : str, Path or Config, optional
        The rig's ``[rig]`` (needed for SI recordings without one in the metadata).

    Returns
    -------
    rubsweep.identify.FrictionResult
        ``.mu``, ``.ci``, ``.samples``, ``.curve`` (mu against |vrel|), ``.notes``, ``.to_dict()``.
    """
    from .identify import identify_friction as _fric
    from .io import read_run

    run = read_run(recording) if isinstance(recording, (str, Path)) else recording
    return _fric(run, load_config(config) if config is not None else None)

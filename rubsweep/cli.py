"""The ``rubsweep`` command line: thin Typer commands over the library.

Bad input ends with one line on stderr naming the file, the key and the problem, and exit
code 2; nothing is written. Set RUBSWEEP_DEBUG=1 to see a traceback for an internal error.
"""

from __future__ import annotations

import functools
import json

import os
from pathlib import Path
from typing import Optional

import typer

from .errors import InputError

app = typer.Typer(
    help=(
        "Regime maps of rotor/stator rub: simulate the Jeffcott rub model (Eq. 4 of Wang, Li & Liu, "
        "Symmetry 2025) over a speed-friction grid, classify each steady state from its orbit and "
        "full spectrum, and write Parquet maps.\n\n"
        "Example: rubsweep map configs/paper.toml -o paper_map.parquet"
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

EXIT_INPUT = 2
GUARD_SECONDS = 4 * 3600.0  # a sweep estimated longer than this needs --yes
GUARD_BYTES = 5e9  # ... or larger than this on disk


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    if seconds < 3 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"
EXIT_INTERRUPTED = 130


def _fail(msg: str, code: int = EXIT_INPUT):
    typer.echo(f"rubsweep: error: {msg}", err=True)
    raise typer.Exit(code)


def guarded(fn):
    """Turn bad input into one line and exit code 2; internal errors into one line and exit 1."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except typer.Exit:
            raise
        except InputError as exc:
            _fail(str(exc))
        except KeyboardInterrupt:
            _fail("interrupted", EXIT_INTERRUPTED)
        except Exception as exc:
            if os.environ.get("RUBSWEEP_DEBUG"):
                raise
            _fail(f"internal error: {type(exc).__name__}: {exc} (set RUBSWEEP_DEBUG=1 for a traceback)", 1)

    return wrapper


def _load_config(path: Path):
    from . import config

    cfg = config.load(path)
    if cfg.rig is not None:
        for w in config.rig_warnings(cfg.rig):
            typer.echo(f"rubsweep: warning: {path}: {w}", err=True)
    return cfg


def _check_output(path: Path) -> None:
    if path.exists() and path.is_dir():
        raise InputError("is a directory, expected an output file name", path)
    if not path.parent.exists():
        raise InputError("output folder does not exist", path.parent)


@app.command("map")
@guarded
def map_cmd(
    config: Path = typer.Argument(..., help="TOML config with [model] (or [rig]) and [sweep]."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Map Parquet to write (default: <config>_map.parquet)."),
    jobs: int = typer.Option(2, "--jobs", "-j", min=1, help="Worker processes (joblib)."),
    resume: bool = typer.Option(False, "--resume", help="Continue an interrupted sweep from its parts folder."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
    backend: str = typer.Option("loky", "--backend", help="loky (local processes) or dask (a dask.distributed cluster)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="dask scheduler address, e.g. tcp://host:8786 (default: a local cluster of --jobs workers)."),
    yes: bool = typer.Option(False, "--yes", "-y", help=f"Start even a sweep estimated at over {4} hours or 5 GB."),
):
    """Sweep the Omega-mu grid of CONFIG from several starts per cell and write the regime map.

    Example: rubsweep map configs/paper.toml -o paper_map.parquet --jobs 2

    Stop it with Ctrl-C at any time; `--resume` continues without redoing finished runs.
    On a dask cluster: rubsweep map configs/paper.toml --backend dask --scheduler tcp://host:8786
    """
    from .api import run_map
    from .sweep import BACKENDS, Interrupted, estimate, n_runs

    if backend not in BACKENDS:
        raise InputError(f"unknown backend {backend!r}; use one of {', '.join(BACKENDS)}", key="--backend")
    if scheduler is not None and backend != "dask":
        raise InputError("goes with --backend dask", key="--scheduler")
    cfg = _load_config(config)
    out = output or Path(f"{config.stem}_map.parquet")
    _check_output(out)
    n = n_runs(cfg)
    sw = cfg.sweep
    est = estimate(cfg, jobs)
    typer.echo(
        f"rubsweep map: {len(sw.omega)} Omega x {len(sw.mu)} mu x {sw.initial_conditions} starts = {n:,} runs on "
        f"{jobs} job(s); estimated {_duration(est.seconds)}, {est.bytes / 1e6:.1f} MB",
        err=True,
    )
    if (est.seconds > GUARD_SECONDS or est.bytes > GUARD_BYTES) and not yes:
        raise InputError(
            f"this sweep would take about {_duration(est.seconds)} and {est.bytes / 1e9:.2f} GB; pass --yes to start it",
            config, "[sweep]",
        )
    progress, stop = _progress_bar(quiet)
    _sigterm_as_interrupt()
    try:
        summary = run_map(cfg, jobs=jobs, progress=progress or False, output=out, resume=resume, backend=backend,
                          scheduler=scheduler).summary
    except Interrupted as exc:
        stop()
        _fail(str(exc), EXIT_INTERRUPTED)
    finally:
        stop()
    regimes = ", ".join(f"{k} {v}" for k, v in sorted(summary.regimes.items()))
    typer.echo(
        f"wrote {summary.path}: {summary.runs} runs ({summary.ran} computed now) in {summary.seconds:.1f} s; "
        f"{regimes}; {summary.faults} numerical faults"
    )


def _sigterm_as_interrupt() -> None:
    """Let SIGTERM (a scheduler's pre-emption) stop a sweep as cleanly as Ctrl-C does."""
    import signal

    def handler(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def _progress_bar(quiet: bool):
    from .progress import bar

    return bar(quiet)


@app.command()
@guarded
def simulate(
    config: Path = typer.Argument(..., help="TOML config with [model] (or [rig])."),
    omega: float = typer.Option(..., "--omega", help="Rotor speed Omega = omega/omega0 (dimensionless, > 0)."),
    mu: Optional[float] = typer.Option(None, "--mu", help="Friction coefficient (default: the config's mu)."),
    ic: str = typer.Option("rest", "--ic", help="Start: rest, backward, synchronous, linear, static, synchronous_perturbed, backward_saddle, or a start number."),
    seed: int = typer.Option(0, "--seed", help="Seed of random starts."),
    output: Path = typer.Option(..., "-o", "--output", help="Run Parquet to write."),
    transient: bool = typer.Option(True, "--transient/--steady-only", help="Keep the transient, or only the steady window."),
):
    """Simulate one run at (Omega, mu) to steady state and write it (spec "Run / recording").

    Example: rubsweep simulate configs/paper.toml --omega 0.7 --mu 0.12 --ic rest -o run.parquet
    """
    from .api import simulate as sim

    _check_output(output)
    run = sim(_load_config(config), omega, mu, ic=ic, seed=seed, transient=transient)
    run.write(output)
    r = run.result
    typer.echo(
        f"wrote {output}: {len(run.samples)} samples, {run.periods} transient periods ({run.status}); "
        f"regime {r.regime} ({r.contact_state}): {r.detail}"
    )


def _read_recording(path: Path, channels: Optional[Path]):
    """A run or recording file, or a rig's raw file read with its channel description."""
    from . import api
    from .io import read_run

    if channels is None:
        return read_run(path)
    run = api.ingest(path, channels)
    for line in run.meta.get("ingest_report", []):
        typer.echo(f"  ingest: {line}", err=True)
    return run


CHANNELS_HELP = "Read RUN as a rig's raw file (CSV, TDMS, .mat, vendor text) with this channel description (see rubsweep ingest)."


@app.command()
@guarded
def classify(
    run_file: Path = typer.Argument(..., help="Run or recording (Parquet or CSV: t, x, y[, speed, keyphasor])."),
    config: Optional[Path] = typer.Option(None, "--config", help="Config whose [rig] gives clearance and contact radius of an SI recording."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    channels: Optional[Path] = typer.Option(None, "--channels", help=CHANNELS_HELP),
):
    """Classify the steady state of a run or recording: regime, contact state and deciding features.
    A run whose speed varies is read window by window: the regime sequence with speed ranges, and jumps.

    Example: rubsweep classify run.parquet --json
    """
    from . import api
    from .speedrun import SpeedAnalysis

    cfg = _load_config(config) if config is not None else None
    run = _read_recording(run_file, channels)
    res = api.classify(run, cfg)
    if isinstance(res, SpeedAnalysis):
        a = res
        if as_json:
            typer.echo(json.dumps(a.to_dict(), indent=2))
            return
        typer.echo(f"{run_file}: speed varies ({len(a.windows)} windows)")
        _print_analysis(a, "rad/s" if run.units == "SI" else "Omega")
        return
    if as_json:
        typer.echo(json.dumps(res.to_dict(), indent=2))
        return
    d = res.to_dict()
    typer.echo(f"{run_file}: {d['regime']} ({d['contact_state']})")
    typer.echo(f"  {d['detail']}")
    unit = "Omega" if res.units == "dimensionless" else "rad/s"
    typer.echo(f"  speed {res.speed:.6g} {unit}, clearance {res.clearance:.6g}, window t = {res.window[0]:.6g} .. {res.window[1]:.6g}")
    for k, v in d["features"].items():
        typer.echo(f"  {k:24s} {v if v is None or isinstance(v, int) else f'{v:.6g}'}")


@app.command()
@guarded
def info(file: Path = typer.Argument(..., help="A map, run or boundaries Parquet written by rubsweep.")):
    """Print what made a rubsweep file: config, seed, solver settings and versions.

    Example: rubsweep info paper_map.parquet
    """
    from .api import info as file_info

    meta = file_info(file)
    rows, columns = meta.pop("rows"), meta.pop("columns")
    typer.echo(f"{file}: {rows} rows, columns: {', '.join(columns)}")
    typer.echo(json.dumps(meta, indent=2))


def _map_input(path: Path):
    """A map Parquet and the model that made it (from its metadata)."""
    from .config import from_dict
    from .io import read_table

    table, meta = read_table(path)
    for col in ("omega", "mu", "regime"):
        if col not in table.column_names:
            raise InputError(f"missing column '{col}': not a rubsweep map", path)
    if len(table) == 0:
        raise InputError("holds no runs", path)
    conf = meta.get("config")
    if not isinstance(conf, dict) or "model" not in conf:
        raise InputError("has no rubsweep config in its metadata: not a map written by `rubsweep map`", path)
    try:
        cfg = from_dict({k: v for k, v in conf.items() if k in ("model", "solver", "rig", "effects")}, str(path))
    except InputError as exc:
        raise InputError(f"metadata config is invalid ({exc.message})", path, exc.key) from None
    return table, cfg


def _boundaries_input(path: Optional[Path]):
    if path is None:
        return None
    from .io import read_table

    table, _ = read_table(path)
    for col in ("curve", "omega", "mu"):
        if col not in table.column_names:
            raise InputError(f"missing column '{col}': not a boundaries file from `rubsweep boundaries`", path)
    return table


@app.command()
@guarded
def boundaries(
    config: Path = typer.Argument(..., help="TOML config with [model] (or [rig]); its [sweep] sets the window."),
    output: Path = typer.Option(..., "-o", "--output", help="Boundaries Parquet to write."),
    dw: bool = typer.Option(True, "--dw/--no-dw", help="Also compute the numerical DW curve (a few seconds)."),
    jobs: int = typer.Option(2, "--jobs", "-j", min=1, help="Worker processes for DW."),
):
    """Existence boundaries of the regimes in the Omega-mu plane (Omega_l, Omega_u, saddle-node, Hopf, DF, DW).

    Example: rubsweep boundaries configs/paper.toml -o curves.parquet
    """
    from .api import boundaries as bounds
    from .io import write

    cfg = _load_config(config)
    _check_output(output)
    table, meta = bounds(cfg, dw=dw, jobs=jobs)
    write(table, meta, output)
    counts = {}
    for c in table.column("curve").to_pylist():
        counts[c] = counts.get(c, 0) + 1
    typer.echo(f"wrote {output}: " + ", ".join(f"{k} {v} points" for k, v in counts.items()))


def _floats(text: str, key: str) -> list[float]:
    """A comma-separated list of numbers (an option that takes one or several)."""
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"expected a number or comma-separated numbers (got {text!r})", key=key) from None
    if not vals:
        raise InputError("expected a number", key=key)
    return vals


@app.command()
@guarded
def branches(
    config: Path = typer.Argument(..., help="TOML config with [model] (or [rig]), and any [effects]: e.g. a corrected config."),
    output: Path = typer.Option(..., "-o", "--output", help="Branches Parquet to write."),
    mu: Optional[str] = typer.Option(None, "--mu", help="Continue in Omega at this friction (or several: 0.05,0.12,0.2). Default: the config's mu."),
    omega: Optional[float] = typer.Option(None, "--omega", help="Continue in mu at this speed Omega instead."),
    start: Optional[float] = typer.Option(None, "--from", help="Low end of the continued parameter (default: Omega 0.05 or mu 0)."),
    stop: Optional[float] = typer.Option(None, "--to", help="High end (default: the [sweep]'s top, else Omega 1.3 or mu 0.4)."),
    method: str = typer.Option("auto", "--method", help="frame (isotropic rigs: equilibria of the frame turning with the shaft), shooting (any rig), auto."),
    starts: int = typer.Option(4, "--starts", min=0, help="Parameters across the window where simulated steady states start more branches."),
):
    """Branches of synchronous responses, stable and unstable, with their folds, Hopf / Neimark-Sacker points and contact events.

    Pseudo-arclength continuation of the period-1 responses (shooting on the once-per-revolution map,
    or equilibria of the turning frame for an isotropic rig), Floquet multipliers for stability.

    Example: rubsweep branches configs/paper.toml --mu 0.12 --from 0.05 --to 1.3 -o branches.parquet
    """
    from . import api
    from . import periodic as B

    cfg = _load_config(config)
    _check_output(output)
    def echo(prob, br):
        name = "Omega" if prob.param == "omega" else "mu"
        if br is None:  # a continuation begins
            lo, hi = prob.bounds
            fixed_label = f"mu = {prob.fixed:g}" if prob.param == "omega" else f"Omega = {prob.fixed:g}"
            typer.echo(f"{fixed_label}: continuing in {name} from {lo:g} to {hi:g} ({prob.method})")
            return
        rs = B.rows(B.Result(prob, [br]))
        ev = ", ".join(f"{r['event']} {r[prob.param]:.5g}" for r in rs if r["event"])
        lam = [float(p.u[-1]) for p in br.points]
        typer.echo(f"  branch from {br.start.kind} at {name} {br.start.lam:g}: {len(br.points)} points, "
                   f"{name} {min(lam):.4g}..{max(lam):.4g}; ends: {br.end}" + (f"\n    events: {ev}" if ev else ""))

    res = api.branches(cfg, mu=None if mu is None else _floats(mu, "--mu"), omega=omega, start=start, stop=stop,
                       method=method, starts=starts, echo=echo)
    for r in res.results:
        other = {}
        for s_ in r.starts:
            if not s_.outcome.startswith(("branch", "on a branch")):
                other.setdefault(s_.outcome, []).append(f"{s_.lam:.4g}")
        name = "Omega" if r.problem.param == "omega" else "mu"
        for why, where in other.items():
            typer.echo(f"  {len(where)} start(s) at {name} {', '.join(dict.fromkeys(where))}: {why}")
    res.write(output)
    typer.echo(f"wrote {output}: {len(res.table)} points on {len(res.meta['branches'])} branch(es) in "
               f"{res.meta['continuation']['seconds']:.1f} s")


@app.command()
@guarded
def compare(
    map_file: Path = typer.Argument(..., help="Map Parquet from `rubsweep map`."),
    boundaries_file: Optional[Path] = typer.Option(None, "--boundaries", help="Reuse DW from a boundaries Parquet (else computed at the map's Omega)."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
):
    """Compare a simulated map with the theory: the share of cells whose regime set equals the predicted set.

    Example: rubsweep compare paper_map.parquet
    """
    from . import api

    table, cfg = _map_input(map_file)
    res = api.compare(api.RegimeMap(table, cfg), _boundaries_input(boundaries_file))
    if as_json:
        typer.echo(json.dumps(res.to_dict(), indent=2))
        return
    d = res.to_dict()
    typer.echo(f"{map_file}: {d['agreeing']} of {d['cells']} cells agree with theory ({100 * d['agreement']:.1f}%)")
    if cfg.effects:
        typer.echo(f"  note: the map's model has effects ({', '.join(cfg.effects)}); the theory is that of the nominal Eq. (4)")
    if d["disagreeing"]:
        typer.echo(f"  {'Omega':>7} {'mu':>6}  simulated | predicted")
        for c in d["disagreeing"]:
            typer.echo(f"  {c['omega']:7.4f} {c['mu']:6.3f}  {', '.join(c['simulated'])} | {', '.join(c['predicted'])}")


plot_app = typer.Typer(help="Figures: regime maps with boundaries, and runs (orbit, full spectrum, vrel).", no_args_is_help=True)
app.add_typer(plot_app, name="plot")


@plot_app.command("map")
@guarded
def plot_map(
    map_file: Path = typer.Argument(..., help="Map Parquet from `rubsweep map`."),
    output: list[Path] = typer.Option(..., "-o", "--output", help="Figure file(s); the suffix sets the format (.png, .svg)."),
    boundaries_file: Optional[Path] = typer.Option(None, "--boundaries", help="Boundaries Parquet (else computed, without DW)."),
    observations: Optional[Path] = typer.Option(None, "--observations", help="reference.toml whose [[observation]] points to overlay."),
    omega0: float = typer.Option(571.1883, "--omega0", help="rad/s, to place observations given in rad/s."),
):
    """Draw a regime map: coexisting regimes per cell, boundaries as labelled curves, regions "0" and "1" shaded.

    Example: rubsweep plot map paper_map.parquet --boundaries curves.parquet -o map.png -o map.svg
    """
    from . import api
    from .observations import read_observations

    for o in output:
        _check_output(o)
    table, cfg = _map_input(map_file)

    obs = read_observations(observations, omega0) if observations else None
    for p in api.RegimeMap(table, cfg, path=map_file).plot(output, boundaries=_boundaries_input(boundaries_file),
                                                             observations=obs):
        typer.echo(f"wrote {p}")


def _branches_input(path: Path):
    from .io import read_table

    table, meta = read_table(path)
    missing = [c for c in ("branch", "omega", "mu", "r_max", "stable", "event") if c not in table.column_names]
    if missing or meta.get("kind") != "branches":
        raise InputError(f"not a branches file from `rubsweep branches` (missing {', '.join(missing) or 'its metadata'})", path)
    return table, meta


@plot_app.command("branches")
@guarded
def plot_branches(
    branches_file: list[Path] = typer.Argument(..., help="Branches Parquet(s) from `rubsweep branches` (several: drawn together, e.g. a rig before and after its diagnosis)."),
    output: list[Path] = typer.Option(..., "-o", "--output", help="Figure file(s); the suffix sets the format."),
    map_file: Optional[Path] = typer.Option(None, "--map", help="A regime map to draw below, with the branches' events traced over mu."),
):
    """Draw continued branches: largest radius against speed (or mu), stable solid, unstable dashed, events marked.

    With --map, a second panel: the regime map with the theory's boundaries and the continuation's
    folds, Hopf / Neimark-Sacker points and contact events at each continued mu (run `branches`
    with several --mu values to trace them as curves).

    Example: rubsweep plot branches branches.parquet --map paper_map.parquet -o branches.png
    """
    from . import api

    for o in output:
        _check_output(o)
    sets = []
    for f in branches_file:
        table, meta = _branches_input(f)
        sets.append(api.Branches(table, meta))
    regime_map = None
    if map_file is not None:
        table, cfg = _map_input(map_file)
        regime_map = api.RegimeMap(table, cfg, path=map_file)
    labels = [f.stem for f in branches_file] if len(branches_file) > 1 else []
    for p in sets[0].plot(output, regime_map=regime_map, others=sets[1:], labels=labels,
                          title=", ".join(f.name for f in branches_file)):
        typer.echo(f"wrote {p}")


@plot_app.command("run")
@guarded
def plot_run(
    run_file: Path = typer.Argument(..., help="Run or recording (Parquet or CSV)."),
    output: list[Path] = typer.Option(..., "-o", "--output", help="Figure file(s); the suffix sets the format."),
    config: Optional[Path] = typer.Option(None, "--config", help="Config with a [rig] for an SI recording."),
):
    """Draw a run: orbit with the clearance circle, full spectrum, and vrel in contact (as Figs. 11, 16, 18).

    Example: rubsweep plot run run.parquet -o run.png
    """
    from . import plot
    from .io import read_run
    from .recording import run_view

    for o in output:
        _check_output(o)
    cfg = _load_config(config) if config is not None else None
    view = run_view(read_run(run_file), cfg)
    r = view.result
    unit = "Omega" if view.units == "dimensionless" else "rad/s"
    title = f"{run_file.name}: {r.regime} ({r.contact_state}) at speed {view.speed:.4g} {unit}"
    for p in plot.run_figure(view, title=title, outputs=output):
        typer.echo(f"wrote {p}")


def _print_analysis(a, unit: str) -> None:
    seq = " -> ".join(f"{s.regime} ({s.speed_from:.4g}..{s.speed_to:.4g})" for s in a.segments)
    typer.echo(f"  regime sequence [{unit}]: {seq}")
    d = a.to_dict()
    for j in d["jumps"]:
        nb = j["nearest_boundary"]
        near = f"; nearest boundary {nb['curve']} at {nb['speed']:.4g} ({nb['difference']:+.3g})" if nb else ""
        typer.echo(f"  jump at {j['speed']:.4g}: {j['from']} -> {j['to']}, mean radius {j['r_from']:.4g} -> {j['r_to']:.4g}{near}")
    if a.events:
        typer.echo("  analytic speeds: " + ", ".join(f"{k} {v:.4g}" for k, v in a.events.items()))


@app.command("sweep-speed")
@guarded
def sweep_speed(
    config: Path = typer.Argument(..., help="TOML config with [model] (or [rig])."),
    output: Path = typer.Option(..., "-o", "--output", help="Run Parquet to write (with a speed column)."),
    mu: Optional[float] = typer.Option(None, "--mu", help="Friction coefficient (default: the config's mu)."),
    start: Optional[float] = typer.Option(None, "--from", help="Start speed Omega (dimensionless)."),
    stop: Optional[float] = typer.Option(None, "--to", help="End speed Omega."),
    rate: float = typer.Option(1e-4, "--rate", help="|dOmega/dtau| of the ramp (Omega per unit tau)."),
    profile: Optional[Path] = typer.Option(None, "--profile", help="CSV of t and speed instead of a ramp (SI with a [rig])."),
    ic: str = typer.Option("rest", "--ic", help="Start at the first speed: rest, backward, synchronous, ... or a number."),
    back: bool = typer.Option(False, "--back", help="Then run the profile backwards, state carried (hysteresis loop): <out>_back.parquet."),
    si: bool = typer.Option(False, "--si", help="Write in SI units (needs a [rig])."),
    plot_out: Optional[Path] = typer.Option(None, "--plot", help="Also draw the radius envelope against speed (PNG/SVG)."),
):
    """Run-up or coast-down: the speed varies in time with the state carried along.

    Example: rubsweep sweep-speed configs/paper.toml --mu 0.05 --from 0.05 --to 1.3 --rate 1e-4 --back -o runup.parquet --plot runup.png
    """
    from . import api
    from .io import read_run, write
    from .speedrun import analyse

    cfg = _load_config(config)
    if si and cfg.rig is None:
        raise InputError("--si needs a [rig] in the config", config)
    outs = [output] + ([output.with_name(output.stem + "_back" + output.suffix)] if back else [])
    for o in outs + ([plot_out] if plot_out else []):
        _check_output(o)
    runs = api.sweep_speed(cfg, start=start, stop=stop, rate=rate, mu=mu, ic=ic, back=back, profile=profile)
    m = runs[0].model
    analyses = []
    for o, r, direction in zip(outs, runs, ("forward", "back")):
        table, meta = r.table(m, cfg, direction, si=si)
        write(table, meta, o)
        a = analyse(read_run(o), cfg)
        analyses.append(a)
        unit = "rad/s" if si else "Omega"
        typer.echo(f"wrote {o}: {len(r.samples)} samples, {r.status}")
        _print_analysis(a, unit)
    if plot_out is not None:
        from . import plot

        data = [a.plot_data(Path(a.path).stem) for a in analyses]
        for p in plot.hysteresis(data, analyses[0].events, [plot_out], title=f"{config.name}: mu = {m.mu:g}",
                                 speed_label="rad/s" if si else "Omega"):
            typer.echo(f"wrote {p}")


@app.command()
@guarded
def cascade(
    run_file: Path = typer.Argument(..., help="Run or recording with a speed column."),
    output: list[Path] = typer.Option(..., "-o", "--output", help="Figure file(s)."),
    config: Optional[Path] = typer.Option(None, "--config", help="Config with a [rig] for an SI recording."),
):
    """Full-spectrum cascade (waterfall): forward and backward components against speed.

    Example: rubsweep cascade runup.parquet -o cascade.png
    """
    from . import plot
    from .io import read_run
    from .speedrun import analyse, cascade as spectra

    for o in output:
        _check_output(o)
    cfg = _load_config(config) if config is not None else None
    run = read_run(run_file)
    a = analyse(run, cfg)
    sp = spectra(run.t, run.x, run.y, a.windows)
    unit = "rad/s" if run.units == "SI" else "Omega"
    flab = "frequency, rad/s" if run.units == "SI" else "frequency, rad per unit tau"
    for p in plot.cascade(sp, output, title=f"{run_file.name}: full-spectrum cascade", freq_label=flab + " (< 0: backward whirl)",
                          speed_label=unit):
        typer.echo(f"wrote {p}")


@app.command()
@guarded
def vrel(
    run_file: Path = typer.Argument(..., help="Run or recording."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Figure of vrel against time (as Fig. 18)."),
    config: Optional[Path] = typer.Option(None, "--config", help="Config with a [rig] for an SI recording."),
    whole: bool = typer.Option(False, "--whole", help="The whole record, not only the steady window."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
):
    """Relative velocity at the contact (Eq. 19): rolling share of contact time, stick-slip transitions per whirl period.

    Example: rubsweep vrel run.parquet -o vrel.png
    """
    from .io import read_run
    from .recording import vrel_report

    if output is not None:
        _check_output(output)
    cfg = _load_config(config) if config is not None else None
    rep = vrel_report(read_run(run_file), cfg, whole=whole)
    d = rep.to_dict()
    if as_json:
        typer.echo(json.dumps(d, indent=2))
    else:
        from .regimes import contact_state

        state = contact_state(d["rolling_fraction"]).replace("_", "-")
        typer.echo(f"{run_file}: {state}; contact {100 * d['contact_fraction']:.1f}% of the time, rolling "
                   f"{100 * d['rolling_fraction']:.1f}% of contact time, {d['transitions']} stick-slip transitions "
                   f"in {d['whirl_periods']:.1f} whirl periods ({d['transitions_per_whirl']:.3g} per whirl period)")
    if output is not None:
        from . import plot

        plot.vrel_figure(rep.t, rep.vrel, rep.surface_speed, [output], title=f"{run_file.name}: relative velocity at the contact",
                         time_label="t (s)" if read_run(run_file).units == "SI" else "tau")
        if not as_json:
            typer.echo(f"wrote {output}")


@plot_app.command("recording")
@guarded
def plot_recording(
    run_file: Path = typer.Argument(..., help="Recording or run (Parquet/CSV), or a rig's raw file with --channels."),
    output: Path = typer.Option(..., "-o", "--output", help="Folder for bode.png, polar.png, orbits.png, centreline.png, cascade.png."),
    config: Optional[Path] = typer.Option(None, "--config", help="Config with a [rig] (the clearance circle of an SI recording)."),
    channels: Optional[Path] = typer.Option(None, "--channels", help=CHANNELS_HELP),
):
    """The views an engineer reads first: Bode and polar plots of the 1X vector, orbits (direct and 1X-filtered, keyphasor dot, clearance), shaft centreline, full-spectrum cascade.

    Example: rubsweep plot recording rec.parquet --config configs/paper_rig.toml -o views/
    """
    from . import plot
    from .views import recording_views

    if output.exists() and not output.is_dir():
        raise InputError("exists and is not a folder", output)
    cfg = _load_config(config) if config is not None else None
    v = recording_views(_read_recording(run_file, channels), cfg)
    output.mkdir(parents=True, exist_ok=True)
    for p in plot.recording_figures(v, output, title=run_file.name):
        typer.echo(f"wrote {p}")


@plot_app.command("sweep")
@guarded
def plot_sweep(
    run_files: list[Path] = typer.Argument(..., help="One or more speed runs (e.g. a run-up and its way back)."),
    output: list[Path] = typer.Option(..., "-o", "--output", help="Figure file(s)."),
    config: Optional[Path] = typer.Option(None, "--config", help="Config with a [rig] for SI recordings."),
):
    """Radius envelope against speed, per direction, with the jumps and the analytic boundaries.

    Example: rubsweep plot sweep runup.parquet runup_back.parquet -o hysteresis.png
    """
    from . import plot
    from .io import read_run
    from .speedrun import analyse

    for o in output:
        _check_output(o)
    cfg = _load_config(config) if config is not None else None
    analyses = [analyse(read_run(f), cfg) for f in run_files]
    data = [a.plot_data(Path(a.path).stem) for a in analyses]
    for p in plot.hysteresis(data, analyses[0].events, output, title=", ".join(f.name for f in run_files),
                             speed_label="rad/s" if analyses[0].units == "SI" else "Omega"):
        typer.echo(f"wrote {p}")


identify_app = typer.Typer(help="Rig parameters as in Section 4 of the paper: stiffness (Eqs. 5-13), friction (Eqs. 14-18).",
                            no_args_is_help=True)
app.add_typer(identify_app, name="identify")


@identify_app.command("stiffness")
@guarded
def identify_stiffness_cmd(
    rig_file: Path = typer.Argument(..., help="TOML with [table1] (geometry, masses), [identification] (measured omega_s0, omega_b0; cs or zeta), optional [table2] to compare."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Config TOML to write ([rig], [model], [sweep]) for rubsweep map."),
    as_json: bool = typer.Option(False, "--json", help="Print the values as JSON."),
):
    """Equivalent mass, eccentricity, shaft, bearing and stator stiffness, and the model they give.

    Example: rubsweep identify stiffness ../shared/paper/reference.toml -o rig_identified.toml
    """
    from .api import identify_stiffness

    if output is not None:
        _check_output(output)
    res = identify_stiffness(rig_file)
    if as_json:
        typer.echo(json.dumps({"values": [{"name": v.name, "value": v.value, "unit": v.unit, "source": v.source,
                                           "reference": v.reference, "difference": v.difference} for v in res.values],
                               "notes": res.notes, "rig": res.rig}, indent=2))
    else:
        typer.echo(f"{'quantity':26s} {'value':>14s} {'unit':6s}  {'from':46s} {'reference':>12s} {'diff':>7s}")
        for v in res.values:
            ref_s = "" if v.reference is None else f"{v.reference:12.6g}"
            diff = "" if v.difference is None else f"{100 * v.difference:+6.1f}%"
            typer.echo(f"{v.name:26s} {v.value:14.6g} {v.unit:6s}  {v.source:46s} {ref_s:>12s} {diff:>7s}")
        for n in res.notes:
            typer.echo(f"note: {n}")
    if output is not None:
        from .io import atomic_write_text

        atomic_write_text(res.config_text, output)
        if not as_json:
            typer.echo(f"wrote {output}")


@identify_app.command("friction")
@guarded
def identify_friction_cmd(
    recording_file: Path = typer.Argument(..., help="Recording (SI: t, x, y, speed, keyphasor) or a simulated run."),
    config: Optional[Path] = typer.Option(None, "--config", help="Config with the rig's [rig] (needed for SI recordings)."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
):
    """Friction coefficient from a recorded orbit (Eqs. 14-18 on every sliding contact sample), with a 95% interval and mu against sliding speed.

    Example: rubsweep identify friction recording.parquet --config rig.toml
    """
    from .api import identify_friction

    res = identify_friction(recording_file, _load_config(config) if config is not None else None)
    if as_json:
        typer.echo(json.dumps(res.to_dict(), indent=2))
        return
    unit = "m/s" if res.units == "SI" else "e omega0"
    typer.echo(f"{recording_file}: mu = {res.mu:.4f} (95% interval {res.ci[0]:.4f} .. {res.ci[1]:.4f}) from {res.samples} sliding contact samples")
    typer.echo(f"  identified normal force / kb (r - r0) = {res.normal_force_ratio:.3f}")
    if res.paper_four_point is not None:
        typer.echo(f"  the paper's four-point estimate (contact angles 0, 90, 180, 270 deg): {res.paper_four_point:.4f}")
    typer.echo(f"  mu against sliding speed |vrel| ({unit}):")
    for b in res.curve:
        typer.echo(f"    {b['v_lo']:10.4g} .. {b['v_hi']:10.4g}: mu = {b['mu']:.4f}  ({b['samples']} samples)")
    for n in res.notes:
        typer.echo(f"  note: {n}")


@app.command("synth-recording")
@guarded
def synth_recording(
    config: Path = typer.Argument(..., help="Config with a [rig] (the rig to record)."),
    output: Path = typer.Option(..., "-o", "--output", help="Recording Parquet to write (SI: t, x, y, speed, keyphasor)."),
    effect: Optional[str] = typer.Option(None, "--effect", help="An effect of the catalogue to hide in it."),
    param: list[str] = typer.Option([], "--param", help="Effect parameter key=value (SI), repeatable."),
    mu: Optional[float] = typer.Option(None, "--mu", help="Friction (default: the rig's)."),
    noise: float = typer.Option(1e-6, "--noise", help="Probe noise, m RMS."),
    fs: float = typer.Option(10_000.0, "--fs", help="Sampling rate, Hz."),
    seed: int = typer.Option(0, "--seed", help="Noise seed."),
    profile: Optional[Path] = typer.Option(None, "--profile", help="CSV of t (s) and speed (rad/s) instead of the stepped test plan."),
):
    """A synthetic SI recording from the model with an optional hidden effect; the truth goes to <out>.truth.json only.

    Example: rubsweep synth-recording configs/paper_rig.toml --effect side_load --param force_N=3 --param angle_deg=-90 -o rec.parquet
    """
    from . import api
    from . import effects as E
    from .io import atomic_write_text

    cfg = _load_config(config)
    if cfg.rig is None:
        raise InputError("needs a [rig] (SI parameters) to make a recording", config)
    _check_output(output)
    truth_path = output.with_name(output.stem + ".truth.json")
    run, truth = api.synth_recording(cfg, effect=effect, params=E.parse_params(param), mu=mu, noise_m=noise, fs_hz=fs,
                                     seed=seed, profile=profile)
    run.write(output)
    atomic_write_text(json.dumps(truth, indent=2), truth_path)
    typer.echo(f"wrote {output} ({len(run.t)} samples at {fs:g} Hz) and the truth to {truth_path}")


def _effect_names(text: str | None) -> tuple[str, ...]:
    """The candidates of ``--effects`` (comma-separated catalogue names; None: the whole catalogue),
    checked before the recording is read."""
    from .catalogue import candidates

    return candidates(None if text is None else [n.strip() for n in text.split(",") if n.strip()])


@app.command()
@guarded
def diagnose(
    recording_file: Path = typer.Argument(..., help="SI recording with speed and keyphasor columns."),
    config: Path = typer.Option(..., "--config", help="Config with the rig's [rig] (the nominal model; [rig.uncertainty] its priors)."),
    json_out: Optional[Path] = typer.Option(None, "--json", help="Write the diagnosis report (JSON) here."),
    plots: Optional[Path] = typer.Option(None, "--plots", help="Folder for figures: features against speed, orbits."),
    corrected: Optional[Path] = typer.Option(None, "--corrected-config", help="Write the calibrated rig with the verdict's effects as a config (for rubsweep map)."),
    html_out: Optional[Path] = typer.Option(None, "--html", help="Write the diagnosis as one self-contained HTML page (figures embedded)."),
    jobs: int = typer.Option(2, "--jobs", "-j", min=1, help="Processes fitting candidates side by side."),
    channels: Optional[Path] = typer.Option(None, "--channels", help=CHANNELS_HELP),
    effects: Optional[str] = typer.Option(None, "--effects", help="Only these catalogue effects are candidates, comma-separated "
                                          "(default: all; e.g. side_load,stator_offset for a rigid, unclipped rig): fewer fits, sooner."),
    thorough: bool = typer.Option(False, "--thorough", help="Fit every candidate in full, not only those the screen says can "
                                  "still win (some times slower; the screen is reported either way)."),
):
    """Calibrate the rig, locate where the model and a recording differ, name the missing physics, fit it, show the fit improve.

    Example: rubsweep diagnose rec.parquet --config configs/paper_rig.toml --json report.json --plots diag/ --corrected-config rig_fitted.toml
    """
    from . import api
    from .io import atomic_write_text

    cfg = _load_config(config)
    for o in (json_out, corrected, html_out):
        if o is not None:
            _check_output(o)
    if plots is not None and plots.exists() and not plots.is_dir():
        raise InputError("exists and is not a folder", plots)
    candidates = _effect_names(effects)
    run = _read_recording(recording_file, channels)
    rep = api.diagnose(run, cfg, jobs=jobs, effects=candidates, progress=lambda e: typer.echo(f"  fitted {e}", err=True),
                       stage=lambda line: typer.echo(f"  {line}", err=True), thorough=thorough)
    rep.source = str(recording_file)
    pub = rep.to_dict()
    v = pub["verdict"]
    typer.echo(f"{recording_file}: verdict {v['effect']}" + (f" ({v['model']})" if len(v["effects"]) > 1 else ""))
    typer.echo(f"  {v['sentence']}")
    from . import units as U

    typer.echo(f"  adequate: {v['adequate']} (chi^2 {v['chi2']:.4g} against {v['dof']:.4g} that noise alone leaves; reduced "
               f"{v['reduced_chi2']:.3g}); cost nominal {v['cost_before']:.4g} -> {v['cost_after']:.4g}; probe noise "
               f"{pub['noise_m'] * 1e6:.2f} um; {pub['seconds']:.1f} s")
    cmp_ = pub.get("compared")
    if cmp_:
        typer.echo(f"  compared: {cmp_['compared_s']:.3g} s of the recording's {cmp_['recorded_s']:.3g} s at "
                   f"{cmp_['sample_rate_hz'] / 1e3:.3g} kHz (every {cmp_['decimation']} sample(s); "
                   f"{len(cmp_['trimmed'])} settled dwell(s) cut by whole revolutions)")
    from .diagnose.screen import screened

    kept, out, best = screened(pub)
    if best is not None:
        typer.echo(f"  screened {len(kept) + len(out)} candidates: fitted in full {', '.join(s['effect'] for s in kept)}"
                   + (f"; not {', '.join(s['effect'] for s in out)} (in the screen they gained at most "
                      f"{max(s['achieved_gain'] for s in out):.3g} chi^2, {best['effect']} {best['achieved_gain']:.4g}; "
                      "--thorough fits them too)" if out else ""))
    if v.get("equally_good"):
        typer.echo(f"  also adequate, without strong evidence against them: {', '.join(v['equally_good'])}")
    for t in v.get("terms", []):
        typer.echo(f"  term {t['term']} ({t['family']}): " + U.parameters(t["parameters"], t["parameter_sigma"]))
    if pub.get("discovery") is not None:
        from .diagnose.discovery import summary

        typer.echo(f"  {summary(pub['discovery'])}")
    typer.echo("  calibration (nominal -> fitted +- 1 sigma; prior):")
    for key, c in pub["calibration"].items():
        sig = "" if c.get("sigma") is None else f" +- {c['sigma']:.3g}"
        pr = "free" if c.get("prior_rel") is None else f"{100 * c['prior_rel']:.0f}%"
        det = "" if c.get("determined", True) else "  (not determined by this recording)"
        f, unit = U.scale(key)
        sig = "" if c.get("sigma") is None else f" +- {c['sigma'] * f:.3g}"
        typer.echo(f"    {key:20s} {c['nominal'] * f:12.5g} -> {c['fitted'] * f:12.5g}{sig:12s} {unit:5s} prior {pr}{det}")
    worst = sorted(v["cost_by_feature"].items(), key=lambda kv: -kv[1]["before"])[:5]
    typer.echo("  cost by feature (before -> after): " + "; ".join(f"{k} {c['before']:.3g} -> {c['after']:.3g}" for k, c in worst))
    typer.echo("  largest mismatches of the calibrated nominal model:")
    for mm in pub["mismatch"][:8]:
        typer.echo(f"    {U.speed_range(*mm['speed_rad_s']):34s} {mm['feature']:18s} recorded "
                   f"{U.feature_value(mm['feature'], mm['recorded']):>12s}  simulated "
                   f"{U.feature_value(mm['feature'], mm['simulated']):>12s}  z = {mm['z']:+.1f}")
    typer.echo("  candidates (BIC gain over the calibrated nominal model; reduced chi^2):")
    for c in pub["candidates"]:
        ps = U.parameters(c["parameters"], c.get("parameter_sigma") or {})
        err = f"  [{c['error']}]" if c.get("error") else ""
        typer.echo(f"    {c['effect']:36s} {c['bic_gain']:12.1f} {c['reduced_chi2']:8.3g}   {ps}{err}")
    if json_out is not None:
        atomic_write_text(json.dumps(pub, indent=2), json_out)
        typer.echo(f"wrote {json_out}")
    if html_out is not None:
        atomic_write_text(rep.html(), html_out)
        typer.echo(f"wrote {html_out}")
    if corrected is not None:
        if rep.corrected is None:
            typer.echo(f"not written: {corrected}: the verdict ({v['effect']}) does not reach the noise: no calibrated model is adequate", err=True)
        else:
            atomic_write_text(rep.corrected_config(), corrected)
            typer.echo(f"wrote {corrected}: the calibrated rig with the verdict's effects (rubsweep map {corrected})")
    if plots is not None:
        for pth in rep.figures(plots, title=f"{recording_file.name}: verdict {v['effect']}"):
            typer.echo(f"wrote {pth}")


@app.command()
@guarded
def ingest(
    raw_file: Path = typer.Argument(..., help="A rig's file: CSV/TSV, NI TDMS, MATLAB .mat (v5 or v7.3) or a vendor text export."),
    channels: Path = typer.Option(..., "--channels", help="TOML channel description: columns, probe units, sensitivity, angles, gap; rotation; keyphasor; speed; slow roll."),
    output: Path = typer.Option(..., "-o", "--output", help="Recording Parquet to write (t, x, y, speed, keyphasor; SI)."),
):
    """Make a rig's raw file a recording: volts to metres, the gap removed, probe angles to x and y,
    clockwise mirrored to counter-clockwise, keyphasor pulses to revolutions and speed, slow-roll
    runout subtracted; every step printed and kept in the metadata.

    Example: rubsweep ingest rig_run.tdms --channels channels.toml -o rec.parquet
    """
    from .api import ingest as do_ingest

    _check_output(output)
    run = do_ingest(raw_file, channels)
    for line in run.meta["ingest_report"]:
        typer.echo(line)
    run.write(output)
    typer.echo(f"wrote {output}: {len(run.t)} samples")


def main() -> None:  # pragma: no cover - entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    main()

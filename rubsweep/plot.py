"""Figures only (they compute nothing): the regime map with its boundaries, and a run's orbit,
full spectrum and relative velocity. Output format follows the file suffix (.png, .svg, .pdf)."""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

if "ipykernel" not in sys.modules:  # files only; in Jupyter its inline backend shows the figures
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PathCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.path import Path as MPath  # noqa: E402

from .regimes import REGIME_TABLE, REGIMES  # noqa: E402

REGIME_COLORS = {r.name: r.colour for r in REGIME_TABLE}
REGIME_NAMES = {r.name: r.label for r in REGIME_TABLE}
CURVE_STYLE = {
    "omega_l": dict(color="k", ls="--", label=r"$\Omega_l$, $\Omega_u$: rub starts / ends"),
    "omega_u": dict(color="k", ls="--", label=None),
    "saddle_node": dict(color="#377eb8", ls="-.", label="saddle-node: full annular rub ends (jump)"),
    "hopf": dict(color="#984ea3", ls="-", label="Hopf: full annular -> partial rub"),
    "df": dict(color="#e41a1c", ls="-", label="DF: backward whirl can exist above"),
    "dw": dict(color="#a65628", ls=":", label="DW: unbalance triggers backward whirl above (numerical)"),
}
ORDER = REGIMES
EVENT_STYLE = {  # events of a continued branch (rubsweep branches): marker, colour, legend
    "fold": dict(marker="^", color="k", label="fold (saddle-node)"),
    "hopf": dict(marker="D", color="#984ea3", label="Hopf (turning frame)"),
    "neimark_sacker": dict(marker="D", color="#984ea3", label="Neimark-Sacker"),
    "period_doubling": dict(marker="s", color="#ff7f00", label="period doubling"),
    "contact_onset": dict(marker="o", color="#4daf4a", label="contact onset"),
    "contact_loss": dict(marker="o", color="#a6d96a", label="contact loss"),
}
for _name, _st in EVENT_STYLE.items():  # the same events traced over mu, on a regime map
    CURVE_STYLE["branch " + _name] = dict(color=_st["color"], ls="-", marker=_st["marker"], ms=5,
                                          label=_st["label"] + " (continuation)")


def _wedge(k: int, n: int) -> MPath:
    """Sector k of n of a unit-diameter circle, starting at the top, clockwise."""
    if n == 1:
        return MPath.unit_circle().transformed(matplotlib.transforms.Affine2D().scale(0.5))
    a0 = 90.0 - 360.0 * (k + 1) / n
    a1 = 90.0 - 360.0 * k / n
    arc = MPath.arc(a0, a1)
    verts = np.vstack([[0.0, 0.0], arc.vertices * 0.5, [0.0, 0.0]])
    codes = np.concatenate([[MPath.MOVETO], np.full(len(arc.vertices), MPath.LINETO), [MPath.CLOSEPOLY]])
    return MPath(verts, codes)


def _save(fig, outputs) -> list:
    """Write ``fig`` to every output (format by suffix) and close it; with ``outputs`` None, the
    figure itself, open (a notebook shows it)."""
    if outputs is None:
        return [fig]
    written = []
    for out in outputs:
        out = Path(out)
        fig.savefig(out, dpi=150, bbox_inches="tight")
        written.append(out)
    plt.close(fig)
    return written


def regime_map(
    cells: dict,
    curves: dict,
    regions: dict | None,
    outputs,
    *,
    observations: list[dict] | None = None,
    title: str = "",
    marker_size: float | None = None,
    ax=None,
) -> list[Path]:
    """Draw a regime map.

    cells: {(omega, mu): set of regimes}; curves: {name: (omega array, mu array)};
    regions: {"0": (omega grid, mu grid, bool mask), "1": ...} shaded; observations: dicts with
    omega (dimensionless), mu, regime, label. ``ax``: draw into these axes (a panel of a larger
    figure, which its caller saves) instead of a figure of its own.
    """
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(10, 6.2))
    oms = sorted({k[0] for k in cells})
    mus = sorted({k[1] for k in cells})
    if marker_size is None:
        marker_size = float(np.clip(9000.0 / max(len(oms), 1) / max(len(mus), 1) * 3.0, 12.0, 160.0))
    if regions:
        for name, (og, mg, mask, color) in regions.items():
            ax.contourf(og, mg, mask.astype(float), levels=[0.5, 1.5], colors=[color], alpha=0.25, zorder=0)
            # one label per run of adjacent Omega columns holding the region
            cols = mask.any(axis=0)
            edges = np.flatnonzero(np.diff(np.concatenate([[0], cols.astype(int), [0]])))
            for a, b in zip(edges[::2], edges[1::2]):
                ys, xs = np.nonzero(mask[:, a:b])
                if len(xs) < 20:
                    continue
                cx, cy = og[ys, xs + a].mean(), mg[ys, xs + a].mean()
                ax.text(cx, cy, f'"{name}"', fontsize=15, fontweight="bold", color="0.3", ha="center", va="center",
                        zorder=4, bbox=dict(boxstyle="round,pad=0.15", fc="w", ec="none", alpha=0.7))
    for name, (o, u) in curves.items():
        style = CURVE_STYLE.get(name, dict(color="0.3", ls="-", label=name))
        if len(o):
            ax.plot(o, u, lw=1.6, zorder=2, **style)
    paths, offsets, colors = [], [], []
    for (om, mu), regs in cells.items():
        present = [r for r in ORDER if r in regs]
        for k, r in enumerate(present):
            paths.append(_wedge(k, len(present)))
            offsets.append((om, mu))
            colors.append(REGIME_COLORS[r])
    coll = PathCollection(paths, sizes=[marker_size] * len(paths), offsets=offsets, offset_transform=ax.transData,
                          facecolors=colors, edgecolors="k", linewidths=0.3, zorder=3)
    coll.set_transform(matplotlib.transforms.IdentityTransform())  # paths in points, placed at data offsets
    ax.add_collection(coll)
    if observations:
        for ob in observations:
            ax.plot(ob["omega"], ob["mu"], marker="*", ms=14, mec="k", mfc=REGIME_COLORS.get(ob["regime"], "w"), zorder=4)
            ax.annotate(ob["label"].split(")")[0] + ")", (ob["omega"], ob["mu"]), xytext=(5, 5), textcoords="offset points",
                        fontsize=9, fontweight="bold", zorder=5, bbox=dict(boxstyle="round,pad=0.1", fc="w", ec="none", alpha=0.8))
    pad_o = (oms[-1] - oms[0]) * 0.03 + 0.01 if oms else 0.05
    pad_u = (mus[-1] - mus[0]) * 0.04 + 0.005 if mus else 0.02
    if oms and mus:
        ax.set_xlim(oms[0] - pad_o, oms[-1] + pad_o)
        ax.set_ylim(mus[0] - pad_u, mus[-1] + pad_u)
    ax.set_xlabel(r"rotor speed $\Omega = \omega / \omega_0$")
    ax.set_ylabel(r"friction coefficient $\mu$")
    if title:
        ax.set_title(title, fontsize=11)
    found = {r for regs in cells.values() for r in regs}
    handles = [Patch(fc=REGIME_COLORS[r], ec="k", lw=0.3, label=REGIME_NAMES[r]) for r in ORDER if r in found]
    handles.append(Patch(fc="none", ec="none", label="(a circle split into colours: those regimes coexist,\n found from different starts in that cell)"))
    if regions:
        for name, (_, _, _, color) in regions.items():
            handles.append(Patch(fc=color, alpha=0.25, label=REGION_TEXT.get(name, name)))
    for name in curves:
        st = CURVE_STYLE.get(name)
        if st and st["label"] and len(curves[name][0]):
            handles.append(Line2D([], [], color=st["color"], ls=st["ls"], lw=1.6, marker=st.get("marker"),
                                  label=st["label"]))
    if observations:
        handles.append(Line2D([], [], marker="*", ls="none", ms=12, mec="k", mfc="w", label="paper's observations (colour = regime reported):"))
        for ob in observations:
            handles.append(Patch(fc="none", ec="none", label="   " + ob["label"]))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return _save(fig, outputs) if fig is not None else []


REGION_TEXT = {
    "0": 'region "0": no rub and backward whirl coexist (theory)',
    "1": 'region "1": full annular rub and backward whirl coexist (theory)',
}


def run_figure(view, *, title: str, outputs) -> list[Path]:
    """Orbit with the clearance circle, full spectrum, and the relative velocity in contact
    (a :class:`rubsweep.recording.RunView`)."""
    t, x, y, vrel, contact, freq, amp = view.t, view.x, view.y, view.vrel, view.contact, view.freq, view.amp
    clearance, speed, units = view.clearance, view.speed, view.units
    fig = plt.figure(figsize=(13, 4.4))
    gs = fig.add_gridspec(1, 3, width_ratios=[1.0, 1.25, 1.25])
    ax = fig.add_subplot(gs[0])
    lim = 1.15 * max(np.max(np.hypot(x, y)), clearance)
    ax.plot(x, y, lw=0.5, color="#1f4e9c", label="orbit")
    _clearance(ax, clearance, lw=1.6, zorder=3)
    ax.set_aspect("equal")
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    unit = "m" if units == "SI" else "e"
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"y ({unit})")
    ax.set_title("orbit")
    ax.legend(fontsize=7, loc="upper right")

    ax = fig.add_subplot(gs[1])
    if len(freq) and speed > 0:
        f = freq / speed
        ax.vlines(f, 0, amp, color="#1f4e9c", lw=0.8)
        ax.axvline(0, color="0.6", lw=0.6)
        k = int(np.argmax(amp))
        ax.annotate(f"{f[k]:.2f}X", (f[k], amp[k]), xytext=(4, 4), textcoords="offset points", fontsize=8)
        span = max(3.0, 1.3 * abs(f[k]))
        ax.set_xlim(-span, span)
        ax.set_ylim(0, 1.15 * amp.max())
    ax.set_xlabel("frequency / rotor speed  (< 0: backward whirl, > 0: forward)")
    ax.set_ylabel(f"amplitude ({unit})")
    ax.set_title("full spectrum of x + iy")

    ax = fig.add_subplot(gs[2])
    v = np.where(contact, vrel, np.nan)
    ax.plot(t, v, lw=0.8, color="#e41a1c")
    ax.axhline(0, color="0.5", lw=0.6)
    ax.set_xlabel("t (s)" if units == "SI" else r"$\tau$")
    ax.set_ylabel("vrel (m/s)" if units == "SI" else r"$V_{rel}$ (e $\omega_0$)")
    ax.set_title("relative velocity at the contact (gaps: no contact)")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return _save(fig, outputs)


def hysteresis(runs: list[dict], events: dict, outputs, *, title: str = "", speed_label: str = "Omega") -> list[Path]:
    """Radius envelope against speed for one or more sweeps (each a dict with label, speed,
    r_max, regime per window, jumps), with the analytic transition speeds as vertical lines."""
    fig, ax = plt.subplots(figsize=(10, 5.2))
    colors = ["#1f4e9c", "#e41a1c", "#4daf4a", "#984ea3"]
    for k, r in enumerate(runs):
        c = colors[k % len(colors)]
        ax.plot(r["speed"], r["r_max"], "-", color=c, lw=1.4, label=f"{r['label']}: max radius per window")
        for reg in ORDER:
            sel = np.array([g == reg for g in r["regime"]])
            if sel.any():
                ax.scatter(np.asarray(r["speed"])[sel], np.asarray(r["r_max"])[sel], s=10, color=REGIME_COLORS[reg],
                           zorder=3, label=REGIME_NAMES[reg] if k == 0 else None)
        for j in r["jumps"]:
            ax.annotate("", xy=(j["speed"], j["r_to"]), xytext=(j["speed"], j["r_from"]),
                        arrowprops=dict(arrowstyle="->", color=c, lw=1.6))
    ymax = ax.get_ylim()[1]
    for name, sp in events.items():
        st = CURVE_STYLE.get(name, {})
        ax.axvline(sp, color=st.get("color", "0.4"), ls=st.get("ls", ":"), lw=1.0)
        ax.text(sp, ymax, name, rotation=90, va="top", ha="right", fontsize=8, color=st.get("color", "0.4"))
    if "clearance" in runs[0]:
        ax.axhline(runs[0]["clearance"], color="r", ls="--", lw=1.0, label="clearance")
    ax.set_xlabel(f"rotor speed ({speed_label})")
    ax.set_ylabel("max radius in window")
    ax.set_yscale("log")
    ax.legend(fontsize=8, loc="best")
    if title:
        ax.set_title(title, fontsize=11)
    return _save(fig, outputs)


MAX_CASCADE_LINES = 60


def cascade(spectra: list[tuple[float, np.ndarray, np.ndarray]], outputs, *, title: str = "", freq_label: str = "",
            speed_label: str = "Omega", order_lines: bool = True) -> list[Path]:
    """Full-spectrum cascade (waterfall): one full spectrum per window, offset by its speed;
    negative frequencies are backward whirl. The +1X and -1X order lines are drawn."""
    fig, ax = plt.subplots(figsize=(10, 7))
    if len(spectra) > MAX_CASCADE_LINES:
        keep = np.unique(np.linspace(0, len(spectra) - 1, MAX_CASCADE_LINES).round().astype(int))
        spectra = [spectra[i] for i in keep]
    speeds = np.array([s for s, _, _ in spectra])
    if len(speeds) == 0:
        return _save(fig, outputs)
    span = (speeds.max() - speeds.min()) or 1.0
    amax = max(float(a.max()) if len(a) else 0.0 for _, _, a in spectra) or 1.0
    scale = 6.0 * span / len(spectra) / amax
    fmax = 0.0
    for sp, f, a in sorted(spectra, key=lambda s: -s[0]):
        if len(f) == 0:
            continue
        ax.fill_between(f, sp, sp + a * scale, color="white", zorder=2, lw=0)
        ax.plot(f, sp + a * scale, color="#1f4e9c", lw=0.6, zorder=3)
        k = int(np.argmax(a))
        fmax = max(fmax, abs(f[k]))
    lim = 1.3 * max(fmax, speeds.max())
    if order_lines:
        s_line = np.linspace(speeds.min(), speeds.max(), 2)
        ax.plot(s_line, s_line, "--", color="#4daf4a", lw=1.2, label="+1X (forward, synchronous)", zorder=4)
        ax.plot(-s_line, s_line, "--", color="#e41a1c", lw=1.2, label="-1X (backward, synchronous)", zorder=4)
    ax.axvline(0, color="0.6", lw=0.6)
    ax.set_xlim(-lim, lim)
    ax.set_xlabel(freq_label or "frequency (< 0: backward whirl, > 0: forward whirl)")
    ax.set_ylabel(f"rotor speed ({speed_label}); spectra drawn upward from their speed")
    ax.legend(fontsize=8, loc="upper right")
    if title:
        ax.set_title(title, fontsize=11)
    return _save(fig, outputs)


def vrel_figure(t, vrel, surface_speed: float, outputs, *, title: str = "", time_label: str = "tau") -> list[Path]:
    """Relative velocity at the contact against time, as the paper's Fig. 18 (gaps: no contact)."""
    fig, ax = plt.subplots(figsize=(10, 3.8))
    ax.plot(t, vrel / surface_speed, color="#e41a1c", lw=0.8)
    ax.axhline(0, color="0.4", lw=0.8, ls="--", label="vrel = 0: rolling (switching manifold)")
    ax.set_xlabel(time_label)
    ax.set_ylabel("vrel / surface speed")
    ax.legend(fontsize=8, loc="upper right")
    if title:
        ax.set_title(title, fontsize=10)
    return _save(fig, outputs)


def _clearance(ax, radius: float, lw: float = 1.0, **kw) -> None:
    """The clearance circle (radius in the axes' units), dashed red."""
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(radius * np.cos(th), radius * np.sin(th), "r--", lw=lw, label="clearance", **kw)


def _speed_path(ax, z: np.ndarray, speed: np.ndarray, clearance: float | None, unit: str, s: float = 10):
    """Complex points z in the plane coloured by speed (rpm), joined in speed order, with the
    clearance circle, equal axes and a colour bar: the polar plot and the shaft centreline."""
    sc = ax.scatter(z.real, z.imag, c=speed, s=s, cmap="viridis")
    ax.plot(z.real, z.imag, "-", color="0.6", lw=0.6, zorder=0)
    if clearance is not None:
        _clearance(ax, clearance)
        ax.legend(fontsize=8, loc="upper right")
    ax.set_aspect("equal")
    ax.figure.colorbar(sc, ax=ax, label=unit, shrink=0.8)


def diagnosis_figures(fig_data, outdir: Path | None, *, title: str = "") -> list:
    """Features against speed (recorded, nominal, corrected) and the orbits at the worst plateaus
    (a :class:`rubsweep.diagnose.report.Figures`): PNG files in ``outdir``, or with None the
    matplotlib Figures themselves."""

    def out(name):
        return None if outdir is None else [Path(outdir) / name]

    written = []
    names, speeds, effect = fig_data.names, fig_data.speeds, fig_data.effect
    rec, nominal, corrected = fig_data.recorded, fig_data.nominal, fig_data.corrected
    n = len(names)
    cols = 4
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(14, 2.6 * rows), squeeze=False)
    from .units import feature_unit

    for j, name in enumerate(names):
        ax = axes[j // cols][j % cols]
        u = 1e6 if feature_unit(name) == "m" else 1.0  # lengths in micrometres
        ax.plot(speeds, rec[:, j] * u, "ko", ms=4, label="recorded")
        ax.plot(speeds, nominal[:, j] * u, "s--", color="#ff7f00", ms=3, lw=1, label="nominal model")
        ax.plot(speeds, corrected[:, j] * u, "^-", color="#1f4e9c", ms=3, lw=1, label=f"with {effect}")
        ax.set_title(name + (" (um)" if u != 1.0 else ""), fontsize=9)
        ax.tick_params(labelsize=7)
    for j in range(n, rows * cols):
        axes[j // cols][j % cols].axis("off")
    axes[0][0].legend(fontsize=7)
    fig.suptitle((title + "\n" if title else "") + "features per plateau against speed (rad/s); lengths in um", fontsize=10)
    fig.tight_layout()
    written += _save(fig, out("features.png"))
    if fig_data.orbits:
        orbits = fig_data.orbits
        fig, axes = plt.subplots(1, len(orbits), figsize=(4.2 * len(orbits), 4.2), squeeze=False)
        for ax, o in zip(axes[0], orbits):
            u = 1e6  # micrometres
            ax.plot(o.recorded[0] * u, o.recorded[1] * u, "k.", ms=1, alpha=0.4, label="recorded")
            ax.plot(o.nominal[0] * u, o.nominal[1] * u, "-", color="#ff7f00", lw=0.9, label="nominal")
            ax.plot(o.corrected[0] * u, o.corrected[1] * u, "-", color="#1f4e9c", lw=0.9, label=f"with {effect}")
            _clearance(ax, o.clearance * u)
            ax.set_xlabel("x (um)", fontsize=8)
            ax.set_ylabel("y (um)", fontsize=8)
            ax.set_aspect("equal")
            ax.set_title(f"{o.speed:.0f} rad/s", fontsize=9)
            ax.tick_params(labelsize=7)
        axes[0][0].legend(fontsize=7)
        fig.suptitle("orbits at the worst-fitting plateaus of the nominal model", fontsize=10)
        fig.tight_layout()
        written += _save(fig, out("orbits.png"))
    if fig_data.residual_force:
        curves = fig_data.residual_force
        fig, axes = plt.subplots(1, len(curves), figsize=(5.2 * len(curves), 4.0), squeeze=False)
        for ax, (term, c) in zip(axes[0], curves.items()):
            ax.axhline(0.0, color="0.6", lw=0.8)
            ax.plot(c["x"], c["before_N"], "ko", ms=4, label="residual force, config's model")
            ax.plot(c["x"], c["term_N"], "-", color="#1f4e9c", lw=1.2, label=f"{term}, as regressed")
            ax.plot(c["x"], c["after_N"], "^", color="#4daf4a", ms=4, label=f"residual with {term} taken off")
            ax.set_xlabel(c["variable"], fontsize=8)
            ax.set_ylabel("force along the term's direction (N)", fontsize=8)
            ax.set_title(term, fontsize=9)
            ax.tick_params(labelsize=7)
            ax.legend(fontsize=7)
        what = ("the selected terms (leads: not verified by simulation)" if any(c.get("lead") for c in curves.values())
                else "the discovered term")
        fig.suptitle(f"the force the model is short of (binned means), before and after {what}; each term regressed alone",
                     fontsize=10)
        fig.tight_layout()
        written += _save(fig, out("residual_force.png"))
    if fig_data.separation:
        written += separation_figure(fig_data.separation, None if outdir is None else Path(outdir) / "separation.png")
    return written


def separation_figure(separation: list[dict], out: Path | None) -> list:
    """For each pair of equally good models: the feature that parts them along the proposed test,
    both models' values per plateau (up solid, down dashed), the noise's 3 sigma about the first,
    and the plateau that separates them most."""
    fig, axes = plt.subplots(1, len(separation), figsize=(6.0 * len(separation), 4.0), squeeze=False)
    for ax, sep in zip(axes[0], separation):
        c = sep["curve"]
        w, a, b, sg = (np.array(c[k], float) for k in ("speed_rad_s", "a", "b", "sigma"))
        length = sep["length"]
        u = 1e6 if length else 1.0
        for way, ls in (("up", "-"), ("down", "--")):
            k = np.array([d == way for d in c["direction"]])
            if not k.any():
                continue
            ax.fill_between(w[k], (a[k] - 3 * sg[k]) * u, (a[k] + 3 * sg[k]) * u, color="#1f4e9c", alpha=0.12, lw=0)
            ax.plot(w[k], a[k] * u, ls, marker="o", ms=3, color="#1f4e9c", label=f"{sep['models'][0]} ({way})")
            ax.plot(w[k], b[k] * u, ls, marker="^", ms=3, color="#e41a1c", label=f"{sep['models'][1]} ({way})")
        ax.axvline(sep["speed_rad_s"], color="0.4", lw=0.8, ls=":")
        ax.set_title(f"{sep['feature']}: {sep['sigma']:.0f} sigma apart at {sep['speed_rad_s']:.0f} rad/s "
                     f"({sep['direction']})", fontsize=9)
        ax.set_xlabel("speed of the proposed test plateau (rad/s)", fontsize=8)
        ax.set_ylabel(sep["feature"] + (" (um)" if length else ""), fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7)
    fig.suptitle("which test separates equally good models: the proposed stepped test, up and down\n"
                 "(band: 3 sigma of the recording's noise about the first model)", fontsize=10)
    fig.tight_layout()
    return _save(fig, None if out is None else [out])


def recording_figures(v, outdir: Path, *, title: str = "") -> list[Path]:
    """Bode and polar plots of the 1X vector, orbits (direct and 1X-filtered, keyphasor dot,
    clearance circle), shaft centreline and cascade of a :class:`rubsweep.views.RecordingViews`.
    Lengths in um (e for a dimensionless run), speeds in rpm and rad/s."""
    outdir = Path(outdir)
    si = v.units == "SI"
    u = 1e6 if si else 1.0
    lu = "um" if si else "e"
    rpm = 60.0 / (2 * np.pi)
    written = []
    vec = v.vectors
    # Bode
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    sp = vec.speed * rpm
    a1.plot(sp, vec.amplitude * u, "o-", ms=2.5, lw=1, color="#1f4e9c", label="forward 1X")
    a1.plot(sp, np.abs(vec.bwd) * u, "s-", ms=2, lw=0.8, color="#e41a1c", alpha=0.7, label="backward 1X")
    if v.clearance is not None:
        a1.axhline(v.clearance * u, color="r", ls="--", lw=1, label="clearance")
    a1.set_ylabel(f"1X amplitude ({lu}, peak)")
    a1.legend(fontsize=8)
    a1.set_title((title + "\n" if title else "") + "Bode plot of the 1X vector (phase from the keyphasor mark)", fontsize=10)
    a2.plot(sp, vec.lag_deg, "o", ms=2.5, color="#1f4e9c")
    a2.set_ylabel("1X phase lag (deg)")
    a2.set_ylim(0, 360)
    a2.set_yticks(range(0, 361, 90))
    top = a1.secondary_xaxis("top", functions=(lambda r: r / rpm, lambda w: w * rpm))
    top.set_xlabel("rotor speed (rad/s)", fontsize=8)
    a2.set_xlabel("rotor speed (rpm)")
    fig.tight_layout()
    written += _save(fig, [outdir / "bode.png"])
    # polar
    clear = v.clearance * u if v.clearance is not None else None
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    _speed_path(ax, vec.fwd * u, sp, clear, "rpm")
    labelled = set()
    for j in np.unique(np.linspace(0, len(sp) - 1, min(len(sp), 6)).astype(int)) if len(sp) else []:
        if round(sp[j]) in labelled:  # two windows at one speed: one label
            continue
        labelled.add(round(sp[j]))
        ax.annotate(f"{sp[j]:.0f} rpm", (vec.fwd[j].real * u, vec.fwd[j].imag * u), fontsize=7, xytext=(4, 4),
                    textcoords="offset points")
    ax.axhline(0, color="0.7", lw=0.5)
    ax.axvline(0, color="0.7", lw=0.5)
    ax.margins(0.15)
    ax.set_xlabel(f"1X, in phase with the mark ({lu})")
    ax.set_ylabel(f"1X, 90 deg ahead of the mark ({lu})")
    ax.set_title("polar plot of the forward 1X vector", fontsize=10)
    fig.tight_layout()
    written += _save(fig, [outdir / "polar.png"])
    # orbits
    if v.orbits:
        n = len(v.orbits)
        fig, axes = plt.subplots(1, n, figsize=(4.0 * n, 4.2), squeeze=False)
        for ax, o in zip(axes[0], v.orbits):
            ax.plot(o.x * u, o.y * u, "-", color="#1f4e9c", lw=0.6, label="direct")
            ax.plot(o.x1 * u, o.y1 * u, "-", color="#ff7f00", lw=1.4, label="1X filtered")
            if len(o.marks):
                ax.plot(o.x[o.marks] * u, o.y[o.marks] * u, "o", mfc="w", mec="k", ms=6, zorder=5, label="keyphasor")
            if clear is not None:
                _clearance(ax, clear)
            ax.set_aspect("equal")
            ax.set_title(f"{o.speed * rpm:.0f} rpm ({o.speed:.0f} rad/s)" if si else f"Omega {o.speed:.3g}", fontsize=9)
            ax.set_xlabel(f"x ({lu})", fontsize=8)
            ax.set_ylabel(f"y ({lu})", fontsize=8)
            ax.tick_params(labelsize=7)
        axes[0][0].legend(fontsize=7, loc="lower left")
        fig.suptitle("orbits, direct and 1X-filtered, with the keyphasor dot", fontsize=10)
        fig.tight_layout()
        written += _save(fig, [outdir / "orbits.png"])
    # shaft centreline
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    _speed_path(ax, vec.centre * u, sp, clear, "rpm", s=12)
    ax.set_xlabel(f"x ({lu})")
    ax.set_ylabel(f"y ({lu})")
    ax.set_title("shaft centreline: the orbit centre against speed", fontsize=10)
    fig.tight_layout()
    written += _save(fig, [outdir / "centreline.png"])
    if v.cascade:
        k = rpm if si else 1.0  # frequency in cycles per minute against speed in rpm: the order lines are f = +-speed
        written += cascade([(s * k, f * k, a * u) for s, f, a in v.cascade], [outdir / "cascade.png"],
                           title="full-spectrum cascade", speed_label="rpm" if si else "Omega",
                           freq_label="frequency (cpm; < 0: backward whirl)" if si else "frequency (rad per unit tau)")
    return written


def branches_figure(branches: list[dict], outputs, *, param: str = "omega", clearance: float | None = None,
                    title: str = "", map_panel: dict | None = None, omega0: float | None = None) -> list[Path]:
    """Largest orbit radius along each continued branch against the continued parameter: stable
    parts solid, unstable dashed, events marked. ``branches``: dicts with label, lam, r_max, stable
    (arrays in branch order) and events [(name, lam, r_max)]. ``map_panel``: the arguments of
    :func:`regime_map` for a second panel below (its curves carrying the events traced over mu).
    ``omega0`` (rad/s, a rig's): the speed in rad/s and rpm on a second axis above."""
    if map_panel is not None:
        fig, (ax, ax_map) = plt.subplots(2, 1, figsize=(10, 11.5), gridspec_kw=dict(height_ratios=[1, 1.15]))
    else:
        fig, ax = plt.subplots(figsize=(10, 5.6))
    colors = ["#1f4e9c", "#e41a1c", "#4daf4a", "#984ea3", "#ff7f00", "#a65628"]
    if len(branches) > len(colors):
        colors = [plt.cm.viridis(x) for x in np.linspace(0.0, 0.9, len(branches))]
    seen = set()
    for k, b in enumerate(branches):
        c = colors[k % len(colors)]
        lam, r, st = (np.asarray(b[key]) for key in ("lam", "r_max", "stable"))
        cuts = np.flatnonzero(st[1:] != st[:-1]) + 1
        for a, e in zip(np.r_[0, cuts], np.r_[cuts, len(lam)]):
            sl = slice(max(a - 1, 0), e)  # each piece starts where the last ended: no gap
            ax.plot(lam[sl], r[sl], color=c, lw=1.6, ls="-" if st[a] else "--",
                    label=b["label"] if a == 0 else None)
        for name, x, y in b["events"]:
            est = EVENT_STYLE.get(name, dict(marker="x", color="0.3", label=name))
            ax.plot(x, y, ls="none", marker=est["marker"], ms=7, mfc=est["color"], mec="k", zorder=4,
                    label=est["label"] if name not in seen else None)
            seen.add(name)
    if clearance is not None:
        ax.axhline(clearance, color="r", ls=":", lw=1.0, label="clearance R0")
    ax.plot([], [], color="0.3", ls="-", label="stable")
    ax.plot([], [], color="0.3", ls="--", label="unstable")
    ax.set_yscale("log")
    ax.set_xlabel(r"rotor speed $\Omega = \omega / \omega_0$" if param == "omega" else r"friction coefficient $\mu$")
    ax.set_ylabel("largest orbit radius (units of e)")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.grid(True, which="both", alpha=0.25)
    if omega0:
        top = ax.secondary_xaxis("top", functions=(lambda o: o * omega0, lambda w: w / omega0))
        top.set_xlabel(f"rad/s (omega0 = {omega0:.1f} rad/s; 100 rad/s = {100 * 30 / np.pi:.0f} rpm)")
    if title:
        ax.set_title(title, fontsize=11)
    if map_panel is not None:
        regime_map(**map_panel, outputs=[], ax=ax_map)
    return _save(fig, outputs)

"""The diagnosis as one self-contained HTML page a person opens (``rubsweep diagnose --html``): the
verdict in a sentence, the calibration, the mismatch table, the candidates, the features before and
after and the orbits, the figures embedded as PNG data. It reads without the JSON."""

from __future__ import annotations

import base64
import html
import tempfile
from pathlib import Path

from .units import feature_value, parameters, quantity, scale, speed_range

STYLE = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto; max-width: 1150px;
       color: #1b1b1b; line-height: 1.4; }
h1 { font-size: 1.5em; margin-bottom: 0.2em; } h2 { font-size: 1.15em; margin-top: 1.6em; border-bottom: 1px solid #ccc; }
.verdict { font-size: 1.15em; padding: 0.8em 1em; border-radius: 6px; margin: 1em 0; }
.ok { background: #e8f4ea; border-left: 6px solid #2e7d32; } .bad { background: #fdecea; border-left: 6px solid #c62828; }
table { border-collapse: collapse; font-size: 0.9em; margin: 0.5em 0; }
th, td { border-bottom: 1px solid #ddd; padding: 0.25em 0.7em; text-align: right; }
th { background: #f4f4f4; } td.l, th.l { text-align: left; }
tr.named td { font-weight: bold; } .small { color: #666; font-size: 0.85em; }
img { max-width: 100%; border: 1px solid #eee; margin: 0.5em 0; }
"""


def _png(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode()


def _f(v, fmt="{:.4g}") -> str:
    if v is None:
        return "&ndash;"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return fmt.format(v)
    return html.escape(str(v))


def _parameter_table(kind: str, rows, e) -> list[str]:
    """A table of named things (effects or terms) with their parameters and 1-sigma."""
    out = [f"<table><tr><th class='l'>{kind}</th><th class='l'>parameter</th><th>value</th><th>1-sigma</th></tr>"]
    for name, item in rows:
        for k, val in item["parameters"].items():
            f, unit = scale(k)
            sg = item["parameter_sigma"].get(k)
            out.append(f"<tr><td class='l'>{e(name)}</td><td class='l'>{e(quantity(k, val)[0])}</td>"
                       f"<td>{_f(val * f if isinstance(val, (int, float)) else val)} {e(unit)}</td>"
                       f"<td>{_f(None if sg is None else sg * f)}</td></tr>")
    out.append("</table>")
    return out


def render(report, source: str) -> str:
    """The page of a :class:`rubsweep.diagnose.report.Report`."""
    from . import plot

    d = report.to_dict()
    v = d["verdict"]
    e = html.escape
    with tempfile.TemporaryDirectory() as tmp:
        figs = plot.diagnosis_figures(report.figure_data, Path(tmp), title="") if report.figure_data is not None else []
        images = {p.stem: _png(p) for p in figs}
    ok = v["adequate"]
    out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>rubsweep diagnosis: {e(source)}</title>",
           f"<style>{STYLE}</style></head><body>",
           f"<h1>Diagnosis of {e(source)}</h1>",
           f"<p class='small'>rubsweep diagnose; {d['residuals']} compared features on {len(d['plateaus'])} "
           f"{'plateaus' if d['segments'] == 'plateaus' else 'speed windows'}; probe noise {d['noise_m'] * 1e6:.2f} um; "
           f"{d['seconds']:.0f} s</p>",
           f"<div class='verdict {'ok' if ok else 'bad'}'><b>Verdict: {e(v['effect'])}.</b> {e(v['sentence'])}</div>",
           f"<p>Adequacy: chi&sup2; {v['chi2']:.4g} against the {v['dof']:.4g} that noise alone leaves "
           f"(reduced chi&sup2; {v['reduced_chi2']:.3g}): {'the model reaches the noise' if ok else 'the model does not reach the noise'}."
           f" <span class='small'>{e(v['adequacy_test'])}</span></p>"]
    if v.get("equally_good"):
        out.append(f"<p>Also adequate, without strong evidence (6 BIC) against them: {e(', '.join(v['equally_good']))}.</p>")
        if v.get("separation"):
            out.append("<h2>Which test separates them</h2>" + "".join(f"<p>{e(x['advice'])}.</p>" for x in v["separation"])
                       + (f"<img alt='separation' src='{images['separation']}'>" if "separation" in images else ""))
    if v.get("unexplained") or v.get("remaining"):
        u = v.get("unexplained") or v["remaining"]
        out.append("<h2>Where the mismatch remains</h2><table><tr><th class='l'>feature</th><th>chi&sup2;</th><th>share</th></tr>")
        out += [f"<tr><td class='l'>{e(f['feature'])}</td><td>{f['chi2']:.4g}</td><td>{100 * f['share']:.0f}%</td></tr>" for f in u["features"]]
        out.append("</table><table><tr><th class='l'>speeds</th><th>chi&sup2;</th><th>share</th></tr>")
        out += [f"<tr><td class='l'>{speed_range(*s['speed_rad_s'])}</td><td>{s['chi2']:.4g}</td>"
                f"<td>{100 * s['share']:.0f}%</td></tr>" for s in u["speed_ranges"]]
        out.append(f"</table><p>The best model ({e(u['best_model'])}) removed {100 * u['removed']:.0f}% of the nominal model's excess chi&sup2;.</p>")
    if v.get("terms"):
        out.append("<h2>Terms discovered outside the catalogue</h2>")
        out += _parameter_table("term", [(t["term"], t) for t in v["terms"]], e)
        out += [f"<p>{e(t['formula'])}</p>" for t in v["terms"]]
    disc = d.get("discovery")
    if disc is not None:
        from .diagnose.discovery import summary

        out.append(f"<h2>The force the model is short of</h2><p>{e(summary(disc))}</p>")
        out += [f"<p>Not verified: {e(lead['term'])} ({e(lead['formula'])}): {e(lead['why'])}.</p>" for lead in disc.get("leads", [])]
        if "residual_force" in images:
            out.append(f"<img alt='residual force' src='{images['residual_force']}'>")
    if v["effects"]:
        out.append("<h2>Effects named</h2>")
        out += _parameter_table("effect", [(eff["effect"], eff) for eff in v["effects"]], e)
    out.append("<h2>Calibration of the rig</h2><table><tr><th class='l'>[rig] quantity</th><th>config</th><th>fitted</th>"
               "<th>1-sigma</th><th>prior</th><th>change</th><th class='l'>note</th></tr>")
    for key, c in d["calibration"].items():
        named = key in v["calibration"]
        prior = "free" if c.get("prior_rel") is None else f"{100 * c['prior_rel']:.0f}%"
        change = "" if c.get("change") is None else f"{100 * c['change']:+.1f}%"
        note = "differs from the config" if named else ("" if c.get("determined", True) else "not determined by this recording")
        f, unit = scale(key)
        sg = c.get("sigma")
        out.append(f"<tr class='{'named' if named else ''}'><td class='l'>{e(key)}</td><td>{_f(c['nominal'] * f)} {unit}</td>"
                   f"<td>{_f(c['fitted'] * f)} {unit}</td><td>{_f(None if sg is None else sg * f)}</td><td>{prior}</td><td>{change}</td>"
                   f"<td class='l'>{e(note)}</td></tr>")
    out.append("</table>")
    out.append("<h2>Largest mismatches of the calibrated nominal model</h2><table><tr><th class='l'>speeds</th>"
               "<th class='l'>feature</th><th>recorded</th><th>simulated</th><th>z</th></tr>")
    out += [f"<tr><td class='l'>{speed_range(*m['speed_rad_s'])}</td><td class='l'>{e(m['feature'])}</td>"
            f"<td>{feature_value(m['feature'], m['recorded'])}</td><td>{feature_value(m['feature'], m['simulated'])}</td>"
            f"<td>{m['z']:+.1f}</td></tr>" for m in d["mismatch"]]
    if not d["mismatch"]:
        out.append("<tr><td class='l' colspan='5'>none above 3 sigma</td></tr>")
    out.append("</table>")
    out.append("<h2>Candidates</h2><p class='small'>Each fitted with the calibration, mu and the phase; ranked by BIC gain "
               "over the calibrated nominal model (strong evidence above 6).</p><table><tr><th class='l'>model</th><th>BIC gain</th>"
               "<th>cost</th><th>reduced chi&sup2;</th><th>adequate</th><th class='l'>parameters</th></tr>")
    for c in d["candidates"]:
        ps = parameters({k: val for k, val in c["parameters"].items() if isinstance(val, (int, float))})
        err = f" <span class='small'>[{e(c['error'])}]</span>" if c.get("error") else ""
        out.append(f"<tr><td class='l'>{e(c['effect'])}</td><td>{_f(c['bic_gain'], '{:.1f}')}</td><td>{_f(c['cost_after'])}</td>"
                   f"<td>{_f(c['reduced_chi2'], '{:.3g}')}</td><td>{_f(c['adequate'])}</td><td class='l'>{e(ps)}{err}</td></tr>")
    out.append("</table>")
    from .diagnose.screen import screened

    _, left, best = screened(d)
    if left:  # what the screen did not fit in full, and the gain each reached there
        out.append("<p class='small'>Screened and not fitted in full, with the chi&sup2; gain each reached in the screen "
                   f"(the best, {e(best['effect'])}, reached {best['achieved_gain']:.4g}): "
                   + ", ".join(f"{e(s['effect'])} {s['achieved_gain']:.3g}" for s in left)
                   + ". <code>--thorough</code> fits them too.</p>")
    out.append("<h2>Cost by feature, before and after</h2><table><tr><th class='l'>feature</th><th>nominal</th><th>verdict's model</th></tr>")
    for name, c in sorted(v["cost_by_feature"].items(), key=lambda kv: -kv[1]["before"]):
        out.append(f"<tr><td class='l'>{e(name)}</td><td>{c['before']:.4g}</td><td>{c['after']:.4g}</td></tr>")
    out.append("</table>")
    if "features" in images:
        out.append("<h2>Features against speed</h2><p class='small'>Recorded (black), the calibrated nominal model (orange) "
                   f"and the verdict's model (blue), plateau by plateau.</p><img alt='features' src='{images['features']}'>")
    if "orbits" in images:
        out.append(f"<h2>Orbits at the worst-fitting plateaus</h2><img alt='orbits' src='{images['orbits']}'>")
    out.append("</body></html>")
    return "\n".join(out)

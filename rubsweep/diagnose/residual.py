"""The force a calibrated model leaves out, sample by sample, and the library terms that explain it.

``identify friction`` inverts the equations of motion for the contact force; here the same
inversion runs against the *calibrated* model of a diagnosis: the recording is low-passed without
phase shift (a Butterworth filter run forwards and backwards), differentiated, and

    f(t) = m a - (support + unbalance + contact and friction of the calibrated model)

is the force (N) the model is short of. Where it sits (in or out of contact, locked to the shaft
angle or to the contact angle, with displacement or with speed) is what the term library's
regressors test: a sparse regression (scikit-learn's orthogonal matching pursuit) on f(t), after
the forces a calibration change or a catalogue effect would add are projected out, selects a few
terms; a block bootstrap says how stable the choice is. The selected terms are then verified
through the full simulation by the diagnosis (they are proposals here, never a verdict).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..terms import LIBRARY, residue_columns

LOWPASS_OVER = 3.0  # the low-pass corner, in multiples of the fastest whirl or shaft frequency
LEAST_SAMPLES_PER_PERIOD = 20  # fewer samples per period of the fastest whirl: no reconstruction
CLIPPED_MAX = 0.01  # a larger share of saturated samples: no reconstruction (the clipped force is not the rotor's)
EDGE_PERIODS = 4  # filter edges dropped, in periods of the low-pass corner
MAX_TERMS = 3
SIGNIFICANT = 10.0  # a term joins when n_eff ln(RSS_k / RSS_k+1) exceeds ln(n_eff) + this
LEAST_SHARE = 0.01  # ... and it removes at least this share of the residual force's power (noise included)
BOOTSTRAP = 20
BLOCKS = 20
STABLE = 0.8  # selected in at least this share of the bootstrap resamples
NEAR_EVIDENCE = 0.0  # a near miss has positive evidence alone (the simulation, not this, decides)
STICK_SPEED = 0.05  # m/s: slower sliding is rolling or sticking, whose friction force the law does not give


class NotReconstructable(Exception):
    """The recording does not allow a sample-by-sample force (why in the message)."""


@dataclass
class ForceState:
    """The recording's state at the kept samples (SI; complex x + i y) and the calibrated rig's
    values the regressors need."""

    t: np.ndarray
    r: np.ndarray
    v: np.ndarray
    a: np.ndarray
    theta: np.ndarray  # unbalance angle (rad)
    omega: np.ndarray  # rad/s
    contact: np.ndarray  # 0/1
    pen: np.ndarray  # m (0 out of contact)
    pen_rate: np.ndarray  # m/s
    normal: np.ndarray  # unit complex, from the stator centre to the rotor
    psi: np.ndarray  # contact angle (rad)
    vrel: np.ndarray  # sliding speed (m/s)
    sliding_sign: np.ndarray  # sign of vrel where sliding, 0 where rolling or sticking
    fn: np.ndarray  # normal contact force of the calibrated model (N)
    m: float
    ks: float
    kb: float
    c: float
    r0: float
    mu: float
    vref: float  # a typical sliding speed (m/s)
    fref: float  # a typical normal force (N)
    decimate: int = 1
    fs: float = 0.0
    fc: float = 0.0
    noise_N: float = 0.0  # RMS force per component that the probe noise alone leaves in f


@dataclass
class Selection:
    """What the regression found: the residual force's size in and out of contact, the selected
    terms with their parameters, 1-sigma, stability and share of the residual power they remove,
    and the residual force against the variable of each term, before and after (for figures)."""

    rms_N: float
    rms_contact_N: float
    rms_free_N: float
    n_eff: float
    terms: list = field(default_factory=list)
    residue: dict = field(default_factory=dict)  # calibration / catalogue coefficient estimates
    curves: dict = field(default_factory=dict, repr=False)
    state: object = field(default=None, repr=False)  # the ForceState (for formulas at the recording's sizes)
    near: list = field(default_factory=list)  # kernel terms not selected stably, with positive evidence alone (best first)

    def to_dict(self) -> dict:
        return {"rms_N": self.rms_N, "rms_in_contact_N": self.rms_contact_N, "rms_out_of_contact_N": self.rms_free_N,
                "effective_samples": self.n_eff, "terms": self.terms, "near_misses": self.near}


def _lowpass(x: np.ndarray, fc: float, fs: float) -> np.ndarray:
    from scipy.signal import butter, sosfiltfilt

    sos = butter(4, fc / (0.5 * fs), output="sos")
    return sosfiltfilt(sos, x)


def noise_force(noise_m: float, m: float, fc: float, fs: float, n: int = 20_000, seed: int = 3) -> float:
    """The RMS force (N, per component) that probe noise of ``noise_m`` leaves in m a after the low-pass
    and the differentiation: white noise through the same chain."""
    rng = np.random.default_rng(seed)
    w = _lowpass(noise_m * rng.standard_normal(n), fc, fs)
    a = np.gradient(np.gradient(w, 1.0 / fs), 1.0 / fs)
    return float(m * np.std(a[n // 10: -n // 10]))


def reconstruct(run, theta: np.ndarray, rig, mu: float, saturated: float = 0.0) -> tuple[ForceState, np.ndarray]:
    """The state and the residual force f (N, complex) against the calibrated ``rig`` with friction
    ``mu``; ``theta`` the unbalance angle of the calibrated model (the keyphasor's angle turned by
    the unbalance phase). Raises NotReconstructable with the reason."""
    t = run.t
    if theta is None:
        raise NotReconstructable("no keyphasor: the unbalance force cannot be placed sample by sample")
    fs = 1.0 / float(t[1] - t[0])
    w_fast = rig.omega0 * math.sqrt(1.0 + rig.ks_N_per_m / rig.kb_N_per_m)
    w_top = max(float(np.max(run.speed)), w_fast)
    per_period = fs / (w_top / (2 * math.pi))
    if per_period < LEAST_SAMPLES_PER_PERIOD:
        raise NotReconstructable(f"{per_period:.1f} samples per period of the fastest whirl ({w_top:.0f} rad/s): "
                                 f"a force needs {LEAST_SAMPLES_PER_PERIOD} at least")
    if saturated > CLIPPED_MAX:
        raise NotReconstructable(f"{100 * saturated:.1f}% of the samples are saturated: a clipped probe hides the force")
    fc = min(LOWPASS_OVER * w_top / (2 * math.pi), 0.35 * fs)
    z = _lowpass(run.x, fc, fs) + 1j * _lowpass(run.y, fc, fs)
    dt = 1.0 / fs
    v = np.gradient(z, dt)
    a = np.gradient(v, dt)
    edge = int(EDGE_PERIODS * fs / fc) + 1
    dec = max(1, int(fs / (4.0 * fc)))
    keep = np.arange(edge, len(t) - edge, dec)
    if len(keep) < 200:
        raise NotReconstructable(f"only {len(keep)} samples left after the filter's edges: too short")
    z, v, a, th = z[keep], v[keep], a[keep], theta[keep]
    om = np.asarray(run.speed)[keep]
    dom = np.gradient(_lowpass(np.asarray(run.speed, float), fc, fs), dt)[keep]
    m, ks, kb = rig.mass_kg, rig.ks_N_per_m, rig.kb_N_per_m
    c = 2.0 * rig.zeta * math.sqrt(kb * m)
    r0, rd, e = rig.clearance_m, rig.contact_radius_m, rig.eccentricity_m
    rad = np.abs(z)
    normal = np.where(rad > 0, z / np.maximum(rad, 1e-30), 1.0)
    contact = (rad > r0).astype(float)
    pen = np.maximum(rad - r0, 0.0)
    pen_rate = np.real(np.conj(normal) * v) * contact
    vt = np.imag(np.conj(normal) * v)
    vrel = om * rd + vt
    sliding = np.where(np.abs(vrel) > STICK_SPEED, np.sign(vrel), 0.0) * contact
    fn = kb * pen
    u = np.exp(1j * th)
    support = -ks * z - c * v
    unbalance = m * e * (om**2 - 1j * dom) * u
    contact_force = -fn * normal * (1.0 + 1j * mu * sliding)
    f = m * a - (support + unbalance + contact_force)
    # rolling or sticking in contact: the friction force is whatever holds it, not a law; left out
    use = ~((contact > 0) & (sliding == 0))
    st = ForceState(t=t[keep][use], r=z[use], v=v[use], a=a[use], theta=th[use], omega=om[use], contact=contact[use],
                    pen=pen[use], pen_rate=pen_rate[use], normal=normal[use], psi=np.angle(z[use]), vrel=vrel[use],
                    sliding_sign=sliding[use], fn=fn[use], m=m, ks=ks, kb=kb, c=c, r0=r0, mu=mu,
                    vref=float(np.median(np.abs(vrel[contact > 0]))) if np.any(contact > 0) else float(np.median(om) * rd),
                    fref=float(np.median(fn[contact > 0])) if np.any(contact > 0) else kb * 0.1 * r0,
                    decimate=dec, fs=fs, fc=fc)
    if len(st.t) < 200:
        raise NotReconstructable("too few samples with a known friction law (the rotor rolls or sticks nearly everywhere)")
    return st, f[use]


def _design(st: ForceState) -> tuple[list[tuple[str, int]], np.ndarray, list[str], np.ndarray]:
    """The library's regressors (complex columns, each labelled (term, coefficient index)) and the
    residue columns (a calibration change, a catalogue effect) with their names."""
    labels, cols = [], []
    for name, term in LIBRARY.items():
        g = term.regressors(st)
        for j in range(g.shape[1]):
            labels.append((name, j))
            cols.append(g[:, j])
    res = residue_columns(st)
    return labels, np.column_stack(cols), list(res), np.column_stack(list(res.values()))


@dataclass
class Normal:
    """Normal equations of the regression per time block: Gram (B, K, K), X'y (B, K) and y'y (B)
    over the columns [library | residue], real and imaginary parts as rows."""

    gram: np.ndarray
    xy: np.ndarray
    yy: np.ndarray
    labels: list = field(default_factory=list)  # the library's columns: (term, coefficient index)
    residue: list = field(default_factory=list)  # the residue columns' names

    def total(self, weights: np.ndarray | None = None):
        w = np.ones(len(self.yy)) if weights is None else weights
        return (np.tensordot(w, self.gram, 1), w @ self.xy, float(w @ self.yy))


def _normal(st: ForceState, f: np.ndarray, blocks: int) -> Normal:
    labels, G, residue, R = _design(st)
    X = np.column_stack([G, R])
    edges = np.linspace(0, len(f), blocks + 1).astype(int)
    gram, xy, yy = [], [], []
    for b in range(blocks):
        sl = slice(edges[b], edges[b + 1])
        Xb, fb = X[sl], f[sl]
        gram.append(np.real(Xb.conj().T @ Xb))
        xy.append(np.real(Xb.conj().T @ fb))
        yy.append(float(np.sum(np.abs(fb) ** 2)))
    return Normal(np.array(gram), np.array(xy), np.array(yy), labels, residue)


def _simex(run, theta, rig, mu, noise_m: float, blocks: int, seed: int) -> tuple[ForceState, np.ndarray, Normal, Normal]:
    """The normal equations with the bias of the probe noise removed: the regressors and the force
    share the noise (m a and r are the same noisy samples), which biases every coefficient by a
    term in the noise variance. SIMEX: the normal equations again with noise of 1x and 2x the
    recording's variance added (two realisations each), extrapolated linearly back to no noise."""
    st, f = reconstruct(run, theta, rig, mu)
    n0 = _normal(st, f, blocks)
    rng = np.random.default_rng(seed)
    levels = {}
    for lam in (1.0, 2.0):
        acc = []
        for _ in range(2):
            noisy = _with_noise(run, noise_m * math.sqrt(lam), rng)
            st_l, f_l = reconstruct(noisy, theta, rig, mu)
            acc.append(_normal(_align(st_l, st), f_l[_rows(st_l, st)], blocks))
        levels[lam] = Normal(*(np.mean([getattr(a, k) for a in acc], axis=0) for k in ("gram", "xy", "yy")))
    out = []
    for k in ("gram", "xy", "yy"):
        g0, g1, g2 = getattr(n0, k), getattr(levels[1.0], k), getattr(levels[2.0], k)
        slope = (g2 - g0) / 2.0
        out.append((g0 + g1 + g2) / 3.0 - 2.0 * slope)  # the least-squares line at lambda = -1
    return st, f, Normal(*out, n0.labels, n0.residue), n0


def _with_noise(run, sigma: float, rng):
    from dataclasses import replace

    return replace(run, x=run.x + sigma * rng.standard_normal(len(run.x)), y=run.y + sigma * rng.standard_normal(len(run.y)))


def _rows(st_l: ForceState, st: ForceState) -> np.ndarray:
    """The rows of st_l at the sample times of st (added noise moves a few samples in or out of
    the kept set)."""
    idx = np.searchsorted(st_l.t, st.t)
    idx = np.clip(idx, 0, len(st_l.t) - 1)
    return idx


def _align(st_l: ForceState, st: ForceState) -> ForceState:
    from dataclasses import fields, replace

    idx = _rows(st_l, st)
    arrays = {fl.name: getattr(st_l, fl.name)[idx] for fl in fields(st_l)
              if isinstance(getattr(st_l, fl.name), np.ndarray)}
    return replace(st_l, **arrays)


def _reduce(gram, xy, yy, n_lib: int, P: np.ndarray):
    """The library's normal equations with the residue columns eliminated (Schur complement), the
    residue held by the prior diagonal P (its squares added to its Gram); and the residue's
    coefficients with no library term."""
    Gaa, Gar, Grr = gram[:n_lib, :n_lib], gram[:n_lib, n_lib:], gram[n_lib:, n_lib:] + np.diag(P**2)
    ba, br = xy[:n_lib], xy[n_lib:]
    inv = _inverse(Grr)
    return Gaa - Gar @ inv @ Gar.T, ba - Gar @ inv @ br, yy - br @ inv @ br, inv @ br


def _inverse(G: np.ndarray) -> np.ndarray:
    """The (pseudo-)inverse of a Gram whose columns differ in scale by many decades: scaled to a
    unit diagonal first."""
    d = np.sqrt(np.maximum(np.diag(G), 1e-300))
    return np.linalg.pinv(G / np.outer(d, d), rcond=1e-12) / np.outer(d, d)


def _rss(G, b, yy, idx) -> tuple[float, np.ndarray]:
    if not idx:
        return yy, np.zeros(0)
    c = _inverse(G[np.ix_(idx, idx)]) @ b[idx]
    return float(yy - b[idx] @ c), c


def _select(G, b, yy, labels, n_eff: float, rows: float, noise: float) -> list[str]:
    """Terms (names) taken by OMP (on the normal equations) while each adds strong evidence (BIC on
    n_eff effective samples) and removes a share of the residual power. The normal equations are
    noise-corrected: ``noise`` (the noise's share of y'y) is added back to every residual sum."""
    from sklearn.linear_model import orthogonal_mp_gram

    d = np.sqrt(np.maximum(np.diag(G), 1e-300))
    Gn, bn = G / np.outer(d, d), b / d
    # the noise correction can leave the Gram slightly indefinite: the nearest positive one
    w, V = np.linalg.eigh(0.5 * (Gn + Gn.T))
    Gn = (V * np.maximum(w, 1e-9 * max(w.max(), 1e-300))) @ V.T
    import warnings

    with warnings.catch_warnings():  # OMP stops early where the library's columns are dependent: fine here
        warnings.simplefilter("ignore", RuntimeWarning)
        path = orthogonal_mp_gram(Gn, bn, n_nonzero_coefs=min(2 * MAX_TERMS, len(bn)), return_path=True, copy_Gram=True)
    coefs = path if path.ndim == 2 else path[:, None]
    order = []
    for k in range(coefs.shape[1]):
        for j in np.flatnonzero(coefs[:, k]):
            if j not in order:
                order.append(j)
    chosen: list[str] = []
    rss = _rss(G, b, yy, [])[0] + noise
    total = rss
    for j in order:
        name = labels[j][0]
        if name in chosen:
            continue
        trial = chosen + [name]
        idx = [i for i, lab in enumerate(labels) if lab[0] in trial]
        rss_new = _rss(G, b, yy, idx)[0] + noise
        k_new = sum(1 for i in idx if labels[i][0] == name)
        if rss_new <= 0 or _evidence(rss, rss_new, k_new, n_eff) < SIGNIFICANT or (rss - rss_new) < LEAST_SHARE * total:
            break
        chosen, rss = trial, rss_new
        if len(chosen) >= MAX_TERMS:
            break
    return chosen


def _evidence_alone(G, b, yy, labels, n_eff: float, noise: float, skip=()) -> dict:
    """Each library term regressed alone (beside the eliminated residue): its evidence (BIC on
    n_eff effective samples, as :func:`_select` counts it), the share of the residual power it
    removes and its coefficients; ``skip``: names left out."""
    rss0 = _rss(G, b, yy, [])[0] + noise
    out = {}
    for name in dict.fromkeys(lab[0] for lab in labels):
        if name in skip:
            continue
        idx = [i for i, lab in enumerate(labels) if lab[0] == name]
        rss1, c = _rss(G, b, yy, idx)
        rss1 += noise
        if rss1 <= 0:
            continue
        out[name] = (_evidence(rss0, rss1, len(idx), n_eff), (rss0 - rss1) / rss0, c)
    return out


def _evidence(rss: float, rss_new: float, k: int, n_eff: float) -> float:
    """BIC evidence for k more coefficients that take the residual power from rss to rss_new, on
    n_eff independent samples (the rows are correlated by the low-pass)."""
    return n_eff * math.log(rss / rss_new) - k * math.log(n_eff)


def _priors(st: ForceState, rig, names: list[str], rows: int, n_eff: float) -> np.ndarray:
    """The prior of each residue column, as the square root of what it adds to the Gram diagonal:
    a calibration change has the rig's prior (relative 1-sigma of [rig.uncertainty] or the default);
    mu and the catalogue's effects are free (0). The data rows count n_eff independent samples, not
    their number: the prior is scaled so."""
    from ..calibration import prior

    sig = {"calibration.ks": prior(rig, "ks_N_per_m") * st.ks,
           "calibration.damping": prior(rig, rig.damping_key) * st.c,
           "calibration.eccentricity": prior(rig, "eccentricity_m") * rig.eccentricity_m,
           "calibration.unbalance_phase": 0.3 * rig.eccentricity_m,  # the phase correction's range (rad) times e
           "calibration.kb": prior(rig, "kb_N_per_m") * st.kb,
           "calibration.clearance": prior(rig, "clearance_m") * st.r0}
    noise = max(st.noise_N, 1e-12) * math.sqrt(rows / n_eff)
    return np.array([noise / sig[n] if sig.get(n, 0) > 0 else 0.0 for n in names])


def select_terms(run, theta, rig, mu: float, seed: int = 0, noise_m: float | None = None) -> Selection:
    """Reconstruct the residual force against ``rig`` (the config's, with friction ``mu``) and
    select library terms by sparse regression, with the forces of a calibration change (held by the
    rig's priors) and of the catalogue's effects (free) eliminated first and the probe noise's bias
    removed (SIMEX); stability by a block bootstrap over time. ``noise_m``: the probe noise (m RMS),
    estimated from the recording when not given."""
    if noise_m is None:
        from .features import noise_sigma

        noise_m = noise_sigma(run.x, run.y)
    st, f, ne, raw = _simex(run, theta, rig, mu, noise_m, BLOCKS, seed)
    st.noise_N = noise_force(noise_m, st.m, st.fc, st.fs)
    noise = max(float(raw.yy.sum() - ne.yy.sum()), 0.0)  # the probe noise's share of y'y
    labels, res_names = ne.labels, ne.residue
    n_lib = len(labels)
    rows = 2.0 * len(f)
    # the effective number of independent samples: the low-pass band holds 2 fc per second
    n_eff = max(10.0, rows * min(1.0, 2.0 * st.fc / (st.fs / st.decimate)))
    P = _priors(st, rig, res_names, int(rows), n_eff)
    gram, xy, yy = ne.total()
    G, b, yyr, res_coef = _reduce(gram, xy, yy, n_lib, P)
    chosen = _select(G, b, yyr, labels, n_eff, rows, noise)
    rng = np.random.default_rng(seed)
    counts = {name: 0 for name in LIBRARY}
    for _ in range(BOOTSTRAP):
        w = np.bincount(rng.integers(0, BLOCKS, BLOCKS), minlength=BLOCKS).astype(float)
        Gb, bb, yb, _ = _reduce(*ne.total(w), n_lib, P)
        for name in _select(Gb, bb, yb, labels, n_eff, rows, noise * w.sum() / BLOCKS):
            counts[name] += 1
    terms, curves = [], {}
    if chosen:
        idx = [i for i, lab in enumerate(labels) if lab[0] in chosen]
        rss, coef = _rss(G, b, yyr, idx)
        s2 = (rss + noise) / max(rows - len(idx), 1.0)
        cov = s2 * _inverse(G[np.ix_(idx, idx)]) * (rows / n_eff)
        pos = 0
        for name in chosen:
            term = LIBRARY[name]
            k = len(term.coefficients)
            cj, covj = coef[pos:pos + k], cov[pos:pos + k, pos:pos + k]
            alone = [i for i, lab in enumerate(labels) if lab[0] == name]
            rss_alone, c_alone = _rss(G, b, yyr, alone)
            gain = yyr - rss_alone  # of the residual power beyond the noise
            p = term.from_coefficients(cj, st)
            terms.append({"term": name, "family": term.family, "kernel": term.kernel, "parameters": p,
                          "parameters_alone": term.from_coefficients(c_alone, st),
                          "parameter_sigma": term.sigma_from_coefficients(cj, covj, st),
                          "formula": term.formula(p, st), "stability": counts[name] / BOOTSTRAP,
                          "share_removed": gain / (yyr + noise) if yyr + noise > 0 else 0.0})
            # the figure: the term regressed alone (with the calibration and catalogue forces), so
            # that two collinear terms' opposite coefficients do not draw as forces of thousands of N
            curves[name] = _curve(term, st, f, c_alone)
            pos += k
    # near misses: the terms not selected stably, with positive evidence alone (a share of the residual power
    # below LEAST_SHARE: a force the probe noise's acceleration swamps sample by sample, a turning
    # stiffness's, can still be hundreds of sigmas in the plateau features; or a term collinear
    # with the one selected: a friction rising with the load, beside one rising with the speed)
    near = []
    taken = [name for name in chosen if counts[name] >= STABLE * BOOTSTRAP]
    for name, (ev, share, c) in _evidence_alone(G, b, yyr, labels, n_eff, noise, skip=taken).items():
        term = LIBRARY[name]
        if ev > NEAR_EVIDENCE and term.kernel:
            near.append({"term": name, "family": term.family, "kernel": term.kernel, "evidence": float(ev),
                         "share_removed": float(share), "parameters": term.from_coefficients(c, st),
                         "formula": term.formula(term.from_coefficients(c, st), st)})
    near.sort(key=lambda t: -t["evidence"])
    contact = st.contact > 0
    rms = float(np.sqrt(np.mean(np.abs(f) ** 2)))
    return Selection(rms_N=rms, rms_contact_N=float(np.sqrt(np.mean(np.abs(f[contact]) ** 2))) if contact.any() else 0.0,
                     rms_free_N=float(np.sqrt(np.mean(np.abs(f[~contact]) ** 2))) if (~contact).any() else 0.0,
                     n_eff=n_eff, terms=terms, residue=dict(zip(res_names, map(float, res_coef))), curves=curves, state=st,
                     near=near)


CURVE_BINS = 24


def _curve(term, st: ForceState, f: np.ndarray, coef: np.ndarray) -> dict:
    """The residual force along the fitted term's own force, binned against the term's variable,
    before and after the term is taken off (N): the figure of what the term explains."""
    g = term.regressors(st) @ coef
    u = g / np.maximum(np.abs(g), 1e-30)
    label, x = term.variable(st)
    before = np.real(np.conj(u) * f)
    after = np.real(np.conj(u) * (f - g))
    edges = np.quantile(x, np.linspace(0, 1, CURVE_BINS + 1))
    k = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, CURVE_BINS - 1)
    mid, b, a, model = [], [], [], []
    for j in range(CURVE_BINS):
        sel = k == j
        if sel.sum() < 5:
            continue
        mid.append(float(np.mean(x[sel])))
        b.append(float(np.mean(before[sel])))
        a.append(float(np.mean(after[sel])))
        model.append(float(np.mean(np.abs(g[sel]))))
    return {"variable": label, "x": mid, "before_N": b, "after_N": a, "term_N": model}


def stable_terms(sel: Selection) -> list[dict]:
    """The selected terms stable under resampling."""
    return [t for t in sel.terms if t["stability"] >= STABLE]

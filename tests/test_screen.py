"""The screen of the candidates (diagnose.screen): which ones are fitted in full."""

from __future__ import annotations

import importlib
import math

import pytest

from rubsweep.diagnose import AMBIGUOUS
from rubsweep.diagnose.screen import SCREEN_FLOOR, SCREEN_MIN, SCREEN_SHARE, Screened, promised, screened, strongest, survivors


def _s(name: str, achieved: float, predicted: float, error: str | None = None, base: float = 1000.0) -> Screened:
    return Screened((name,), achieved, predicted, 10, base, error=error)


def test_the_best_promises_and_a_share_of_the_best_achieved_gain_are_fitted():
    """Base cost 1000. The best achieved gain is 900 (a); b achieved 300 (over SCREEN_SHARE of
    900), c 100 (under it) but promises more than b and d; the SCREEN_MIN best by promise (a, c)
    are kept whatever they achieved, and b for what it achieved; d promises much, achieved nothing."""
    base = 1000.0
    screens = [_s("a", 100.0, 50.0), _s("b", 700.0, 650.0), _s("c", 900.0, 100.0), _s("d", 1000.0, 600.0)]
    kept = {s.effects[0] for s in survivors(screens)}
    assert SCREEN_SHARE * 900 < 300 and 100 < SCREEN_SHARE * 900 and SCREEN_FLOOR < 100 and SCREEN_MIN == 2
    assert kept == {"a", "b", "c"}
    assert {s.effects[0] for s in screens if s.fitted} == kept


def test_without_gains_the_best_promises_are_fitted_and_a_failed_screen_always():
    """Nothing explains much (a recording the nominal model already fits: every gain under
    SCREEN_FLOOR): the SCREEN_MIN that promise most are fitted; a candidate whose screen failed is
    fitted, not dropped."""
    base = 100.0
    screens = [_s("a", 99.5, 99.0, base=base), _s("b", 100.0, 97.0, base=base), _s("c", 99.0, 98.0, base=base),
               _s("d", 100.0, 96.5, base=base), _s("e", math.inf, -math.inf, "boom", base=base)]
    assert 100.0 - 96.5 < SCREEN_FLOOR
    kept = {s.effects[0] for s in survivors(screens)}
    assert SCREEN_MIN == 2 and kept == {"d", "b", "e"}


def test_gains_are_never_negative():
    s = _s("a", 120.0, 130.0, base=100.0)
    assert s.gains() == (0.0, 0.0)
    assert s.to_dict()["achieved_gain"] == 0.0


def test_a_report_s_screen_splits_into_fitted_and_left_out():
    rep = {"screen": [{"effect": "a", "achieved_gain": 5.0, "fitted": True},
                      {"effect": "b", "achieved_gain": 9.0, "fitted": False},
                      {"effect": "a+b", "achieved_gain": 50.0, "fitted": True}]}
    kept, left, best = screened(rep)
    assert [s["effect"] for s in kept] == ["a"] and [s["effect"] for s in left] == ["b"] and best["effect"] == "b"
    assert screened({}) == ([], [], None)


def _pair_stage(monkeypatch, screens: dict, fitted_costs: dict, best1_cost: float = 100.0, adequate_at: float = 0.0,
                candidates=("a", "b", "c", "d", "e"), **kw):
    """_pairs with the screens and the full fits replaced by tables (name -> (achieved, predicted)
    cost, name -> cost after a full fit; a model is adequate below ``adequate_at``): the order
    in which the pairs are fitted in full, stage by stage."""
    dg = importlib.import_module("rubsweep.diagnose")  # the package (rubsweep.diagnose is also a function name)
    from rubsweep.diagnose.candidates import Fit

    def fit(names, cost):
        return Fit(tuple(names), chi2=cost, n=100, noise_chi2=adequate_at or 1e-9, solution=object())

    best1, b, c = fit(("a",), best1_cost), fit(("b",), 500.0), fit(("c",), 600.0)
    waves = []

    def fake_screened(d, tasks, nominal, jobs, costs, stage):
        return [Screened(base.effects + (e,), *screens[(base.effects[0], e)], 5, base.cost) for base, e in tasks]

    def fake_fit_all(d, jobs, tasks, nominal, progress, costs, grid=True, beat=None):
        waves.append(sorted("+".join(names) for names, _ in tasks))
        return [fit(names, fitted_costs["+".join(names)]) for names, _ in tasks]

    monkeypatch.setattr(dg, "_screened", fake_screened)
    monkeypatch.setattr(dg, "_fit_all", fake_fit_all)
    _, screened_pairs = dg._pairs(None, best1, [best1, b, c], [best1, b, c], candidates, best1, 1, None,
                                  None, lambda line: None, **kw)
    fitted = sorted(name for wave in waves for name in wave)
    marked = sorted(s.name for s in screened_pairs if s.fitted)  # each pair fitted is marked so
    assert set(fitted) <= set(marked) if kw.get("fitted") else marked == fitted
    return waves


def test_pairs_the_screen_lets_through_are_fitted_first_then_those_that_could_still_win(monkeypatch):
    """Beside the best single a (cost 100): a+b promises most, a+c achieved a share of its gain,
    a+d and a+e promise nothing over a. The inner pair b+c promises 95, not below a's 100: left
    out. a+b is fitted to 60, so a+d, whose promise (63) comes within AMBIGUOUS of it, is fitted
    next; a+e (promise 97) could never be named over a: never fitted (a+b reaches the noise)."""
    screens = {("a", "b"): (80.0, 50.0), ("a", "c"): (90.0, 88.0), ("a", "d"): (99.0, 63.0), ("a", "e"): (99.0, 97.0),
               ("b", "c"): (400.0, 95.0 + 300.0)}
    costs = {"a+b": 60.0, "a+c": 85.0, "a+d": 70.0, "a+e": 96.0, "b+c": 300.0}
    waves = _pair_stage(monkeypatch, screens, costs, adequate_at=61.0)
    assert 63.0 < 60.0 + AMBIGUOUS and waves == [["a+b", "a+c"], ["a+d"]]


def test_where_no_pair_reaches_the_noise_every_pair_that_promises_a_gain_is_fitted(monkeypatch):
    """The same screens, but nothing reaches the noise (adequate only below 10): after the
    screened pairs and those that could still win, every other pair whose screen promised a gain of
    SCREEN_FLOOR over the best single is fitted too (a+f); the inner pair that promises to beat the
    best single is fitted beside those that could still win, as soon as the screened pairs beside
    the best single leave more than the noise. a+e promised a gain of 3: it could never be named
    over a on that, and is not fitted (the four such pairs of wide seed 129 case 4, a stator
    mount's among them, were half of its 279 s of pairs); a thorough diagnosis fits it."""
    screens = {("a", "b"): (80.0, 50.0), ("a", "c"): (90.0, 88.0), ("a", "d"): (99.0, 63.0), ("a", "e"): (99.0, 97.0),
               ("a", "f"): (99.0, 93.0), ("b", "c"): (400.0, 40.0)}
    costs = {"a+b": 60.0, "a+c": 85.0, "a+d": 70.0, "a+e": 96.0, "a+f": 95.0, "b+c": 300.0}
    assert 100.0 - 97.0 < SCREEN_FLOOR <= 100.0 - 93.0
    waves = _pair_stage(monkeypatch, screens, costs, adequate_at=10.0, candidates=tuple("abcdef"))
    assert waves == [["a+b", "a+c"], ["a+d", "b+c"], ["a+f"]]
    waves = _pair_stage(monkeypatch, screens, costs, adequate_at=10.0, candidates=tuple("abcdef"), thorough=True)
    assert sorted(name for wave in waves for name in wave) == ["a+b", "a+c", "a+d", "a+e", "a+f", "b+c"]


def test_an_inner_pair_is_fitted_beside_a_pair_that_reaches_the_noise_only_if_it_could_tie_with_it(monkeypatch):
    """a+b reaches the noise at 60. The inner pair b+c promises 80, below the best single a (100)
    but not within AMBIGUOUS of a+b: it could never be named over a+b, and is not fitted. Where it
    promises 62, it could tie, and it is."""
    screens = {("a", "b"): (80.0, 50.0), ("a", "c"): (90.0, 88.0), ("a", "d"): (99.0, 99.0), ("a", "e"): (99.0, 97.0),
               ("b", "c"): (400.0, 80.0)}
    costs = {"a+b": 60.0, "a+c": 85.0, "a+d": 99.0, "a+e": 96.0, "b+c": 300.0}
    assert 60.0 + AMBIGUOUS < 80.0 < 100.0
    assert _pair_stage(monkeypatch, screens, costs, adequate_at=61.0) == [["a+b", "a+c"]]
    screens[("b", "c")] = (400.0, 62.0)
    assert _pair_stage(monkeypatch, screens, costs, adequate_at=61.0) == [["a+b", "a+c"], ["b+c"]]


def test_before_the_fallback_singles_no_pair_is_fitted_in_rounds_and_a_pair_that_stands_is_not_fitted_again(monkeypatch):
    """Before the fallback singles the pairs stop after those that could win (a fallback single may
    reach the noise, and then no pair is needed): nothing reaches the noise, yet a+e is not fitted.
    After them, the same stage again fits only what is new: a pair that reached the noise (a+b,
    fitted from a alone, now that b has a single fit too) and one from the same singles (a+d) stand;
    one that did not, from fewer singles than now (a+c), is fitted again."""
    from rubsweep.diagnose.candidates import Fit

    screens = {("a", "b"): (80.0, 50.0), ("a", "c"): (90.0, 88.0), ("a", "d"): (99.0, 63.0), ("a", "e"): (99.0, 97.0),
               ("b", "c"): (400.0, 40.0)}
    costs = {"a+b": 60.0, "a+c": 85.0, "a+d": 70.0, "a+e": 96.0, "b+c": 300.0}
    assert _pair_stage(monkeypatch, screens, costs, adequate_at=10.0, rounds=False) == [["a+b", "a+c"], ["a+d", "b+c"]]
    noise = {"noise_chi2": 61.0, "n": 100, "solution": object()}
    before = [Fit(("a", "b"), chi2=60.0, parts=(("a",),), **noise), Fit(("a", "c"), chi2=200.0, parts=(("a",),), **noise),
              Fit(("a", "d"), chi2=70.0, parts=(("a",),), **noise)]
    # a+c did not reach the noise and came from a alone: fitted again from both singles (c has one
    # now); a+d came from the same singles (d has none); b+c, which could tie with a+b, is new
    waves = _pair_stage(monkeypatch, screens, costs, adequate_at=61.0, fitted=before)
    assert waves == [["a+c"], ["b+c"]]


def test_a_fit_whose_friction_law_replaced_mu_gives_its_coulomb_level_as_a_start():
    """A model without a friction law started from a Stribeck fit takes the law's kinetic level
    as mu (its values hold no mu), not the nominal fit's; a fit with mu of its own gives it as it is."""
    from rubsweep.diagnose.candidates import Fit, as_base

    law = Fit(("stribeck_friction",), mu=0.111, values={"cal.zeta": 0.1, "stribeck_friction.mu_kinetic": 0.111})
    assert as_base(law)["mu"] == 0.111 and as_base(law)["cal.zeta"] == 0.1
    coulomb = Fit(("side_load",), mu=0.12, values={"mu": 0.125, "cal.zeta": 0.1})
    assert as_base(coulomb)["mu"] == 0.125


def test_where_no_screened_pair_reaches_the_noise_the_others_are_fitted_most_promising_first(monkeypatch):
    """The pairs the screen chose (a+b, a+c) leave more than the noise (adequate only below about
    23), and none of the others promises to come within AMBIGUOUS of them. Of those, a+f promises
    most, and reaches the noise: the fallback stops there, on one process after one fit. a+g, a+e,
    a+d (promises 92-99.5) and b+c are never fitted, and are marked so."""
    screens = {("a", "b"): (80.0, 50.0), ("a", "c"): (90.0, 88.0), ("a", "d"): (99.0, 99.5), ("a", "e"): (99.0, 97.0),
               ("a", "f"): (99.0, 90.0), ("a", "g"): (99.0, 92.0), ("b", "c"): (400.0, 400.0)}
    costs = {"a+b": 75.0, "a+c": 85.0, "a+d": 99.0, "a+e": 96.0, "a+f": 20.0, "a+g": 21.0, "b+c": 300.0}
    waves = _pair_stage(monkeypatch, screens, costs, adequate_at=10.0, candidates=tuple("abcdefg"))
    assert 75.0 + AMBIGUOUS < 90.0
    assert waves == [["a+b", "a+c"], ["a+f"]]


def test_the_fallback_fits_in_rounds_that_double_until_one_reaches_the_noise(monkeypatch):
    """Seven models in order of promise, on two processes: rounds of 2, 4, ... The fifth reaches
    the noise: the rounds are [1, 2], [3, 4, 5, 6], and the seventh is left."""
    dg = importlib.import_module("rubsweep.diagnose")
    from rubsweep.diagnose.candidates import Fit

    rounds = []

    def fake_fit_all(d, jobs, tasks, nominal, progress, costs, grid=True, beat=None):
        rounds.append([names[0] for names, _ in tasks])
        return [Fit(names, chi2=10.0 if names[0] == "m5" else 1000.0, n=100, noise_chi2=20.0, solution=object())
                for names, _ in tasks]

    monkeypatch.setattr(dg, "_fit_all", fake_fit_all)
    tasks = [((f"m{i}",), []) for i in range(1, 8)]
    fits, left = dg._fit_until_adequate(None, 2, tasks, None, None, None)
    assert rounds == [["m1", "m2"], ["m3", "m4", "m5", "m6"]]
    assert [t[0][0] for t in left] == ["m7"] and len(fits) == 6
    rounds.clear()
    fits, left = dg._fit_until_adequate(None, 2, tasks[:4] + tasks[5:], None, None, None)  # none reaches the noise
    assert rounds == [["m1", "m2"], ["m3", "m4", "m6", "m7"]] and left == [] and len(fits) == 6


def test_the_candidates_the_screen_left_out_are_fitted_most_promising_first_then_those_that_could_tie(monkeypatch):
    """Nothing the screen chose (a, b) reached the noise. Of the four it left out, c promises most
    and reaches the noise (cost 20, adequate below about 23): on one process the fallback stops
    there. e's promise (25) comes within AMBIGUOUS of c: fitted after it, as it could still tie or
    win; d and f (promises 40 and 500) never are, and are not marked fitted."""
    dg = importlib.import_module("rubsweep.diagnose")
    from rubsweep.diagnose.candidates import Fit

    rounds = []
    costs = {"c": 20.0, "d": 30.0, "e": 22.0, "f": 900.0}

    def fake_fit_all(d, jobs, tasks, nominal, progress, costs_, grid=True, beat=None):
        rounds.append([names[0] for names, _ in tasks])
        return [Fit(names, chi2=costs[names[0]], n=100, noise_chi2=10.0, solution=object()) for names, _ in tasks]

    monkeypatch.setattr(dg, "_fit_all", fake_fit_all)
    screens = [_s("a", 900.0, 50.0), _s("b", 950.0, 60.0), _s("c", 990.0, 24.0), _s("d", 990.0, 40.0),
               _s("e", 995.0, 25.0), _s("f", 999.0, 500.0)]
    for s in screens[:2]:
        s.fitted = True
    fits = dg._other_singles(None, 1, ["d", "f", "c", "e"], screens, None, None, None, lambda line: None)
    assert 25.0 < 20.0 + AMBIGUOUS < 40.0
    assert rounds == [["c"], ["e"]] and [f.effects[0] for f in fits] == ["c", "e"]
    assert [s.effects[0] for s in screens if s.fitted] == ["a", "b", "c", "e"]


def test_where_no_fitted_model_reaches_the_noise_well_the_best_singles_are_polished_across_the_ripple(monkeypatch):
    """Nothing reaches the noise (adequate only below about 39): the RIPPLE_TOP best singles by
    BIC (a, b; not c, nor d, the nominal fit again, nor e, far above the noise) are refitted from their own points across the
    ripple, each kept where it went lower (a) and not where it went higher (b). Where a single
    reaches the noise well nothing is refitted; where it does so only in its upper tail (and is
    evidence of an effect), it is refitted, as a second effect would be tried beside it."""
    from types import SimpleNamespace

    from rubsweep.diagnose.candidates import Fit

    dg = importlib.import_module("rubsweep.diagnose")
    noise = {"noise_chi2": 20.0, "n": 100, "solution": object()}
    nominal = Fit((), chi2=500.0, **noise)
    singles = [Fit(("c",), chi2=400.0, **noise), Fit(("a",), chi2=90.0, **noise), Fit(("b",), chi2=95.0, **noise)]
    calls, starts = [], []

    def fake_fit_all(d, jobs, tasks, nominal, progress, costs, grid=True, beat=None, only_parts=frozenset(), wide=False):
        calls.append(([names for names, _ in tasks], [parts[0].effects for _, parts in tasks], grid, wide,
                      set(only_parts)))
        return [Fit(names, chi2={"a": 30.0, "b": 100.0, "d": 1.0, "e": 1.0}[names[0]], **noise) for names, _ in tasks]

    monkeypatch.setattr(dg, "_fit_all", fake_fit_all)
    assert dg.RIPPLE_TOP == 2
    d, costs, say = SimpleNamespace(n=100), SimpleNamespace(stage=None), (lambda line: None)
    out = dg._ripple_refits(d, 2, singles, nominal, None, costs, say)
    assert calls == [([("a",), ("b",)], [("a",), ("b",)], False, True, {("a",), ("b",)})]
    assert [f.cost for f in out] == [400.0, 30.0, 95.0] and out[1].adequate
    calls.clear()
    assert dg._ripple_refits(d, 2, out, nominal, None, costs, say) is out and not calls  # a reaches it well
    # d is the nominal fit again (within RIPPLE_GAIN): not refitted; a, adequate only beyond
    # STRAINED_SIGMAS (20 + 2 sqrt(40) = 32.6 < 35 <= 39), is
    tail = [Fit(("a",), chi2=35.0, **noise), Fit(("d",), chi2=500.0 - dg.RIPPLE_GAIN / 2, **noise)]
    assert tail[0].adequate and tail[0].strained(dg.STRAINED_SIGMAS)
    out = dg._ripple_refits(d, 2, tail, nominal, None, costs, say)
    assert calls == [([("a",)], [("a",)], False, True, {("a",)})] and out[0].cost == 30.0
    # e, second by BIC but beyond RIPPLE_REACH (reduced chi^2 15), is not refitted
    calls.clear()
    far = [Fit(("a",), chi2=35.0, **noise), Fit(("e",), chi2=300.0, **noise)]
    assert far[1].reduced_chi2 > dg.RIPPLE_REACH
    dg._ripple_refits(d, 2, far, nominal, None, costs, say)
    assert calls == [([("a",)], [("a",)], False, True, {("a",)})]
    # at reduced chi^2 7.5 it is (held-out blind seed 62 case 6: a Stribeck law at 7.0, 1.27 across the ripple)
    calls.clear()
    near = [Fit(("a",), chi2=35.0, **noise), Fit(("e",), chi2=150.0, **noise)]
    assert 5.0 < near[1].reduced_chi2 <= dg.RIPPLE_REACH
    out = dg._ripple_refits(d, 2, near, nominal, None, costs, say)
    assert calls == [([("a",), ("e",)], [("a",), ("e",)], False, True, {("a",), ("e",)})] and out[1].cost == 1.0


def test_a_calibration_claim_an_effect_can_imitate_is_checked_with_the_quantity_at_the_configs(monkeypatch):
    """A stator mount named with kb 26% high (kb is what a mount imitates below its mode, and a
    Stribeck law imitates it too; the eccentricity is imitated by neither). The check refits the
    mount alone, and the mount with a Stribeck law, each with kb held at the config's and nothing
    else held; one that reaches the noise there is the claim's rival. A pair verdict's claim is
    checked on its own model alone (no model has three effects)."""
    from types import SimpleNamespace

    from rubsweep.diagnose.candidates import Fit

    dg = importlib.import_module("rubsweep.diagnose")
    noise = {"noise_chi2": 20.0, "n": 100, "solution": object()}
    claim = {"nominal": 3e5, "fitted": 3.78e5, "sigma": 1.6e4, "change": 0.26, "z": 5.3, "determined": True}
    e_claim = {"nominal": 6.7e-5, "fitted": 7.3e-5, "sigma": 3e-8, "change": 0.095, "z": 200.0, "determined": True}
    values = {"cal.kb_N_per_m": math.log(1.26), "stator_mount.stiffness_N_per_m": 1.8e5}
    chosen = Fit(("stator_mount",), chi2=25.0, calibration={"kb_N_per_m": claim, "eccentricity_m": e_claim},
                 values=values, **noise)
    calls, starts = [], []

    def fake_fit_all(d, jobs, tasks, nominal, progress, costs, grid=True, beat=None, only_parts=frozenset(), wide=False,
                     held=None):
        calls.append(sorted((names, held[names], names in only_parts, parts[0].effects) for names, parts in tasks))
        starts.append({names: [p.values.get("stator_mount.stiffness_N_per_m") for p in parts] for names, parts in tasks})
        at = {"kb_N_per_m": dict(claim, fitted=claim["nominal"], change=0.0, z=0.0)}
        return [Fit(names, chi2={1: 60.0, 2: 22.0}[len(names)], calibration=at, **noise)  # the pair reaches the noise
                for names, _ in tasks]

    monkeypatch.setattr(dg, "_fit_all", fake_fit_all)
    kb0 = 3e5
    d, costs, say = SimpleNamespace(rig=SimpleNamespace(kb_N_per_m=kb0)), SimpleNamespace(stage=None), (lambda line: None)
    rivals, checks = dg._imitations(d, 2, chosen, Fit((), chi2=500.0, **noise), dg.CANDIDATES, None, costs, say)
    kb = frozenset({"cal.kb_N_per_m"})
    mount = ("stator_mount",)
    assert calls == [[(mount, kb, True, mount), (("stator_mount", "stribeck_friction"), kb, False, mount)]]
    assert [c["adequate"] for c in checks] == [False, True] and all(c["held"] == {"kb_N_per_m": 3e5} for c in checks)
    # the mount alone starts from its point as fitted, and with the mount as stiff as keeps the series
    # stiffness of the two springs at the config's kb; the pair from its point as fitted
    (k_fit, k_kept), = [starts[0][mount]]
    assert k_fit == 1.8e5 and starts[0][("stator_mount", "stribeck_friction")] == [1.8e5]
    series = 1 / (1 / (1.26 * kb0) + 1 / 1.8e5)
    assert 1 / (1 / kb0 + 1 / k_kept) == pytest.approx(series, rel=1e-12) and k_kept > 1.8e5  # kb down, the mount stiffer
    assert rivals == [{"quantity": "kb_N_per_m", "model": "stator_mount+stribeck_friction", "reduced_chi2": checks[1]["reduced_chi2"]}]
    # a pair verdict: its own model with kb held, and no third effect
    calls.clear()
    pair = Fit(("stator_mount", "stribeck_friction"), chi2=25.0, calibration={"kb_N_per_m": claim}, values=values, **noise)
    rivals, checks = dg._imitations(d, 2, pair, Fit((), chi2=500.0, **noise), dg.CANDIDATES, None, costs, say)
    assert calls == [[(pair.effects, kb, True, pair.effects)]]
    assert rivals == [{"quantity": "kb_N_per_m", "model": "stator_mount+stribeck_friction", "reduced_chi2": checks[0]["reduced_chi2"]}]
    # an eccentricity claim alone: nothing imitates it, nothing is refitted
    calls.clear()
    alone = Fit(("stator_mount",), chi2=25.0, calibration={"eccentricity_m": e_claim}, **noise)
    assert dg._imitations(d, 1, alone, Fit((), chi2=500.0, **noise), dg.CANDIDATES, None, costs, say) == ([], []) and not calls


def test_beside_a_pair_at_the_noise_a_left_out_single_is_fitted_only_where_it_could_be_named_or_tie():
    """A pair (a, d) reaches the noise at cost 40 with 4 free parameters, n = 1000: a single can be
    named over it (or tie) only from below 40 + AMBIGUOUS + 4 ln n (about 73.6). Of the singles the
    screen left out, d is the pair's own effect (fitted whatever it promised: it may be the whole
    story), e promises 60 (fitted), f 500 (not), g's screen failed (fitted)."""
    dg = importlib.import_module("rubsweep.diagnose")
    from rubsweep.diagnose.candidates import Fit

    pair = Fit(("a", "d"), chi2=40.0, k=4, n=1000, noise_chi2=45.0, solution=object())
    screens = [_s("d", 900.0, 900.0), _s("e", 990.0, 60.0), _s("f", 999.0, 500.0), _s("g", math.inf, -math.inf, "boom")]
    bar = 40.0 + AMBIGUOUS + 4 * math.log(1000)
    assert 60.0 < bar < 500.0
    assert dg._could_beat(pair, ["d", "e", "f", "g"], screens) == ["d", "e", "g"]


def test_beside_a_pair_at_the_noise_a_single_the_screen_promised_much_is_fitted_though_its_step_failed():
    """Blind seed 53 case 5, its screen as reported (base cost 2,298.5): a runout achieved 951, a
    Stribeck law 114 (promising 2,063), a contact damping 274; the stator mount, the truth,
    achieved nothing from its one linearised step but promised 506, ranked third by promise and
    was left out (SCREEN_MIN = 2). Beside a pair at the noise (cost 31) its promised cost, 1,792,
    is far out of the pair's reach, so only the rule of a large promise keeps it: 506 is over
    SCREEN_SHARE of the best achieved gain. An anisotropy that achieved and promised 18.5 (under
    that share) and a stator offset promising 2.7 (under SCREEN_FLOOR) stay out."""
    dg = importlib.import_module("rubsweep.diagnose")
    from rubsweep.diagnose.candidates import Fit

    base = 2298.5
    screens = [_s("probe_runout", base - 951.0, base - 1045.0, base=base),
               _s("stribeck_friction", base - 114.0, base - 2063.0, base=base),
               _s("contact_damping", base - 274.0, base - 274.0, base=base),
               _s("stator_mount", base, base - 506.0, base=base),
               _s("anisotropic_support", base - 18.5, base - 18.5, base=base),
               _s("stator_offset", base, base - 2.7, base=base)]
    kept = {s.effects[0] for s in survivors(screens)}
    assert "stator_mount" not in kept and {"probe_runout", "stribeck_friction", "contact_damping"} <= kept
    left = ["stator_mount", "anisotropic_support", "stator_offset"]
    pair = Fit(("stribeck_friction", "contact_damping"), chi2=30.8, k=4, n=1000, noise_chi2=27.0, solution=object())
    assert dg._could_beat(pair, left, screens) == []
    assert SCREEN_SHARE * 951.0 < 506.0 and 18.5 < SCREEN_SHARE * 951.0 and 2.7 < SCREEN_FLOOR
    assert promised(left, screens) == ["stator_mount"]
    # a failed screen is not a promise (it is fitted anyway, by _could_beat), nor is a pair's screen
    assert promised(["x"], screens + [_s("x", math.inf, -math.inf, "boom")]) == []


def test_before_a_pair_is_named_a_left_out_single_that_imitates_its_calibration_is_fitted():
    """Held-out blind seed 58 case 5: a light, stiff stator mount (0.017 kg on 430 kN/m, the
    config's kb 293 kN/m). The pair named, a Stribeck law with a contact damping, bent kb to
    174 kN/m: the two springs in series, which is what a mount imitates below its mode. So the
    mount, left out by the screen, is fitted before the pair can be named, and so is nothing that
    imitates neither kb nor anything else the pair bends; a pair that bends only the eccentricity
    (which no effect imitates) asks for no single."""
    dg = importlib.import_module("rubsweep.diagnose")
    from rubsweep.diagnose.candidates import Fit

    kb = {"nominal": 292978.0, "fitted": 173814.5, "sigma": 60.4, "change": -0.407, "z": -1504.0, "determined": True}
    e = {"nominal": 6.68e-5, "fitted": 6.18e-5, "sigma": 5.8e-8, "change": -0.075, "z": -83.0, "determined": True}
    pair = Fit(("stribeck_friction", "contact_damping"), chi2=32.9, k=12, n=144, calibration={"kb_N_per_m": kb, "eccentricity_m": e},
               values={"cal.kb_N_per_m": math.log(173814.5 / 292978.0), "cal.eccentricity_m": math.log(6.18 / 6.68)})
    rest = ["side_load", "stator_offset", "anisotropic_support", "stator_mount", "probe_clipping"]
    assert dg._imitators(pair, rest) == ["stator_mount"]
    # a kb within its sigma of the config's is no claim, and nothing stands for it
    quiet = Fit(pair.effects, chi2=32.9, k=12, n=144, calibration={"kb_N_per_m": dict(kb, fitted=292978.0, change=0.0, z=0.0),
                                                                   "eccentricity_m": e})
    assert dg._imitators(quiet, rest) == []
    # a stator stiffer than the config's: a spring in series only softens the contact, so no mount
    stiff = Fit(pair.effects, chi2=32.9, k=12, n=144, calibration={"kb_N_per_m": dict(kb, fitted=343525.0, change=0.173, z=307.0)},
                values={"cal.kb_N_per_m": math.log(343525.0 / 292978.0)})
    assert dg._imitators(stiff, rest) == [] and dg._imitators(stiff, rest + ["stribeck_friction"]) == ["stribeck_friction"]


def test_the_single_whose_screen_achieved_most_is_fitted_beside_one_that_reaches_the_noise():
    """Held-out wide seed 130 case 6, its screen as reported (base cost 2,296.9): a stator mount
    promised 1,254 and achieved nothing, a runout promised 1,176, a contact damping (the truth)
    achieved and promised 489. The mount, fitted first, reached the noise, and none of the others
    promised a cost from which it could tie; but the contact damping's gain was simulated, one its
    full fit reaches at least, so it is fitted beside the mount. A screen that achieved under
    SCREEN_FLOOR is no such evidence."""
    dg = importlib.import_module("rubsweep.diagnose")

    base = 2296.9
    screens = [_s("stator_mount", base, base - 1254.0, base=base), _s("probe_runout", base - 461.4, base - 1175.7, base=base),
               _s("stribeck_friction", base - 251.9, base - 729.7, base=base),
               _s("contact_damping", base - 488.8, base - 488.8, base=base)]
    assert strongest(["probe_runout", "stribeck_friction", "contact_damping"], screens) == ["contact_damping"]
    assert strongest(["stribeck_friction"], screens) == ["stribeck_friction"]
    weak = [_s("side_load", base - 4.0, base - 40.0, base=base)]
    assert strongest(["side_load"], weak) == [] and strongest([], screens) == []


def test_no_effect_is_named_below_a_far_better_model_whose_gain_is_not_its_effects():
    """Held-out wide seed 128 case 5 (a Stribeck law on 0.34 s dwells at 5 kHz): the law's fit
    ended at cost 86.1 with its friction undetermined (0.161 -> 0.112, +-5 at the tested sliding
    speeds: indistinct from Coulomb's), a runout's at 117.9 (a BIC gain of 6.5 over the nominal
    fit's 134.7). The runout explains less of a mismatch another model takes up on strong evidence
    (BIC 31 better), so it is not named. Where the indistinct model is not that much better, the
    distinct one is still the one named."""
    dg = importlib.import_module("rubsweep.diagnose")
    from rubsweep.diagnose.candidates import Fit

    n = 100
    law = Fit(("stribeck_friction",), chi2=86.1, k=12, n=n,
              extra={"friction_at_tested_speeds": {"v_m_per_s": [1.0, 3.0], "mu": [0.1608, 0.1119], "mu_sigma": [5.0, 5.0]}})
    runout = Fit(("probe_runout",), chi2=117.9, k=11, n=n)
    assert law.indistinct and not runout.indistinct
    assert dg._gain(runout, law, n) > dg.BIC_SIGNIFICANT
    assert dg._named([law, runout], n) is None
    close = Fit(("stribeck_friction",), chi2=114.0, k=12, n=n, extra=law.extra)
    assert dg._gain(runout, close, n) < dg.BIC_SIGNIFICANT
    assert dg._named([close, runout], n) is runout
    assert dg._named([runout, law], n) is None  # whatever the order it is handed


def _singles_waves(monkeypatch, nominal_cost: float, costs: dict, predicted: dict, noise: float = 20.0):
    """diagnose._singles with the full fits replaced by a table (effect -> cost; n = 100, adequate
    below about noise + 3 sqrt(2 noise)): the waves of fits, and the screens marked fitted."""
    from types import SimpleNamespace

    dg = importlib.import_module("rubsweep.diagnose")
    from rubsweep.diagnose.candidates import Fit

    waves = []

    def fake_fit_all(d, jobs, tasks, nominal, progress, costs_, grid=True, beat=None):
        waves.append([names[0] for names, _ in tasks])
        return [Fit(names, chi2=costs[names[0]], k=2, n=100, noise_chi2=noise, solution=object()) for names, _ in tasks]

    monkeypatch.setattr(dg, "_fit_all", fake_fit_all)
    nominal = Fit((), chi2=nominal_cost, k=0, n=100, noise_chi2=noise, solution=object())
    screens = [_s(e, nominal_cost, p, base=nominal_cost) for e, p in predicted.items()]
    for s in screens:
        s.fitted = True
    fits = dg._singles(SimpleNamespace(n=100), 2, list(predicted), screens, nominal, None, None, lambda line: None)
    assert [f.effects[0] for f in fits] == [e for e in predicted if any(e in w for w in waves)]
    return waves, sorted(s.effects[0] for s in screens if s.fitted)


def test_beside_a_nominal_fit_at_the_noise_only_a_candidate_that_could_be_named_is_fitted(monkeypatch):
    """The nominal model reaches the noise (cost 25, adequate below about 39). a promises 23 and b
    20.5: neither could be named (6 BIC below 25 is 19); c promises 12 and is fitted."""
    waves, marked = _singles_waves(monkeypatch, 25.0, {"a": 24.0, "b": 20.0, "c": 13.0}, {"a": 23.0, "b": 20.5, "c": 12.0})
    assert 25.0 - 6.0 == 19.0 and waves == [["c"]] and marked == ["c"]


def test_the_most_promising_single_goes_first_and_where_it_reaches_the_noise_only_those_that_could_tie_follow(monkeypatch):
    """The nominal model misses (cost 5000). b promises most (a cost of 20) and is fitted alone
    first; it reaches the noise at 18 (not in its upper tail). a promises 30: it could tie or win,
    and is fitted; c (3000) could not (18 + 6 + 2 ln 100 is about 33): never fitted. Where b ends
    at 400, above the noise, every one is."""
    pred = {"a": 30.0, "b": 20.0, "c": 3000.0}
    waves, marked = _singles_waves(monkeypatch, 5000.0, {"a": 25.0, "b": 18.0, "c": 2000.0}, pred)
    assert 18.0 + AMBIGUOUS + 2 * math.log(100) < 3000.0 and waves == [["b"], ["a"]] and marked == ["a", "b"]
    waves, marked = _singles_waves(monkeypatch, 5000.0, {"a": 25.0, "b": 400.0, "c": 2000.0}, pred)
    assert waves == [["b"], ["a", "c"]] and marked == ["a", "b", "c"]

"""The screen of the candidates (diagnose.screen): which ones are fitted in full."""

from __future__ import annotations

import math

from rubsweep.diagnose.screen import SCREEN_FLOOR, SCREEN_MIN, SCREEN_SHARE, Screened, screened, survivors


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

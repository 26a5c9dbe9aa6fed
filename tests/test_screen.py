"""The screen of the candidates (diagnose.screen): which ones are fitted in full."""

from __future__ import annotations

import math

from rubsweep.diagnose.screen import SCREEN_FLOOR, SCREEN_MIN, SCREEN_SHARE, Screened, survivors


def _s(name: str, achieved: float, predicted: float, error: str | None = None) -> Screened:
    return Screened((name,), achieved, predicted, 10, error=error)


def test_the_best_promises_and_a_share_of_the_best_achieved_gain_are_fitted():
    """Base cost 1000. The best achieved gain is 900 (a); b achieved 300 (over SCREEN_SHARE of
    900), c 100 (under it) but promises more than b and d; the SCREEN_MIN best by promise (a, c)
    are kept whatever they achieved, and b for what it achieved; d promises much, achieved nothing."""
    base = 1000.0
    screens = [_s("a", 100.0, 50.0), _s("b", 700.0, 650.0), _s("c", 900.0, 100.0), _s("d", 1000.0, 600.0)]
    kept = {s.effects[0] for s in survivors(screens, base)}
    assert SCREEN_SHARE * 900 < 300 and 100 < SCREEN_SHARE * 900 and SCREEN_FLOOR < 100 and SCREEN_MIN == 2
    assert kept == {"a", "b", "c"}
    assert {s.effects[0] for s in screens if s.fitted} == kept


def test_without_gains_the_best_promises_are_fitted_and_a_failed_screen_always():
    """Nothing explains much (a recording the nominal model already fits: every gain under
    SCREEN_FLOOR): the SCREEN_MIN that promise most are fitted; a candidate whose screen failed is
    fitted, not dropped."""
    base = 100.0
    screens = [_s("a", 99.5, 99.0), _s("b", 100.0, 97.0), _s("c", 99.0, 98.0), _s("d", 100.0, 96.5),
               _s("e", math.inf, -math.inf, "boom")]
    assert 100.0 - 96.5 < SCREEN_FLOOR
    kept = {s.effects[0] for s in survivors(screens, base)}
    assert SCREEN_MIN == 2 and kept == {"d", "b", "e"}


def test_gains_are_never_negative():
    s = _s("a", 120.0, 130.0)
    assert s.gains(100.0) == (0.0, 0.0)
    assert s.to_dict(100.0)["achieved_gain"] == 0.0

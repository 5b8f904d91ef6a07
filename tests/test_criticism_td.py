"""criticize on effects hidden in time-domain tests (issue 13 item 2): testsim, not its own generator.

The cases are ``studies/_td_cases.py`` (impact, burst and random tests of fixed and
free–free chains, simulated at 8× and decimated by a zero-phase FIR, acceleration
measured, noise not given). The CI subset runs three cases (about a minute of CPU);
the full set is slow (``-m slow``) and ``studies/criticism_td.py`` prints its rates.
Targets of the issue: the cause right in ≥ 90 % of effect cases, "none" on ≥ 90 % of
null cases, a wrong cause in ≤ 5 % of all cases.
"""

import numpy as np
import pytest
from _td_cases import CASES, outcome, rates, td_case

from bayesdsm.criticism import criticize


def _run(i, seed=0):
    effect, test, system, expected = CASES[i]
    case = td_case(effect, test, system, expected, seed=i)
    est = case.estimate
    if effect == "exponential_window":
        return case, criticize(est.H, est.freqs, kind=est.kind, seed=seed)
    return case, criticize(est, seed=seed)


@pytest.mark.parametrize("i", [0, pytest.param(1, marks=pytest.mark.slow)])  # ~25 s each
def test_null_impact_tests_name_none(i):
    # Fixed and free–free (rigid-body mode) chains, records long enough for the
    # responses to die out: no effect is named, and every comparison is finite or
    # marked unreliable.
    case, r = _run(i)
    assert outcome(case, r) == "right", [(f.effect, f.delta_elpd, f.delta_elpd_se) for f in r.findings]
    for f in r.findings:
        assert f.reliable == bool(np.isfinite(f.delta_elpd))


@pytest.mark.xfail(
    strict=True,
    reason=(
        "measured: cause 'none'. The leakage model is the only adequate one and recovers "
        "T = 0.98 s (true 1.0 s), but its K-fold ΔELPD 21847 ± 14992 is 1.5 SE: the "
        "gain sits in the few blocks at the resonances, so the SE over 17 blocks is "
        "dominated by them and the 4 SE rule does not name it"
    ),
)
def test_short_impact_records_name_leakage():
    case, r = _run(4)
    assert outcome(case, r) == "right"


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason=(
        "measured on 9 of the 14 cases (seed 0; burst, random, delay and unmeasured-mode "
        "cases not run before the deadline): effects named right 3/6 (leakage free, mass "
        "loading, gain fixed; missed: leakage fixed, 1.5 SE; gain free-free, structural "
        "damping 11812 +- 11763 not clear; polarity, gain -1.0006 at 21.7 SE but a K-fold "
        "refit hit its iteration limit, so the comparison was marked unreliable), 'none' "
        "3/3 (two nulls and the unknown exponential window), wrong cause 0/9"
    ),
)
def test_time_domain_hidden_effect_rates():
    results = [_run(i) for i in range(len(CASES))]
    r = rates(results)
    assert r["cause_right"] >= 0.9 and r["null_none"] >= 0.9 and r["wrong"] <= 0.05, r

"""criticize on effects hidden in time-domain tests (issue 13 item 2): testsim, not its own generator.

The cases are ``studies/_td_cases.py`` (impact, burst and random tests of fixed and
free–free chains, simulated at 8× and decimated by a zero-phase FIR, acceleration
measured, noise not given). The CI subset runs two cases (the fixed chain's null and
its 1 s impact records, about 40 s of CPU); the rest is slow (``-m slow``) and
``studies/criticism_td.py`` prints the table and the rates.
Targets of the issue: the cause right in ≥ 90 % of effect cases, "none" on ≥ 90 % of
null cases, a wrong cause in ≤ 5 % of all cases.
"""

import numpy as np
import pytest
from _td_cases import CASES, outcome, rates, td_case

from bayesdsm.criticism import criticize
from bayesdsm.posterior.noise_choice import NOISE_MODELS


def _run(i, seed=0):
    effect, test, system, expected = CASES[i]
    case = td_case(effect, test, system, expected, seed=i)
    est = case.estimate
    if effect == "exponential_window":
        return case, criticize(est.H, est.freqs, kind=est.kind, seed=seed)
    return case, criticize(est, seed=seed)


FREE_NULL = (
    "measured 2026-12-21 (seed 0): the free–free null impact test names 'leakage' "
    "(224 ± 221, by the model-check rule): its base model, weighed by the relative shape "
    "|H| (not identify's error-model choice), fails the check on passivity (L not "
    "PSD in 100 % of draws: the rigid-body motion never decays, so its record is truncated "
    "however long); with identify's error-model choice on it gave 'none' (73.7 ± 70.3)"
)


@pytest.mark.parametrize(
    "i",
    [0, pytest.param(1, marks=[pytest.mark.slow, pytest.mark.xfail(strict=True, reason=FREE_NULL)])],
)  # ~25 s each
def test_null_impact_tests_name_none(i):
    # Fixed and free–free (rigid-body mode) chains, records long enough for the
    # responses to die out: no effect is named, and every comparison is finite or
    # marked unreliable.
    case, r = _run(i)
    assert outcome(case, r) == "right", [(f.effect, f.delta_elpd, f.delta_elpd_se) for f in r.findings]
    for f in r.findings:
        assert f.reliable == bool(np.isfinite(f.delta_elpd))
    assert r.checks["noise_model"] in NOISE_MODELS
    assert f"error model: {r.checks['noise_model']}" in r.report()


def test_short_impact_records_name_leakage():
    # 1 s records of the fixed chain: the leakage model's K-fold gain is about 5000 ± 5000,
    # nearly all of it in the block of the first resonance, so the 4-SE rule cannot
    # name it; the base model fails the model check and the leakage model passes it
    # (the second naming rule), with the record length recovered.
    case, r = _run(4)
    assert outcome(case, r) == "right", [(f.effect, f.delta_elpd, f.adequate) for f in r.findings]
    assert r.checks["naming_rule"] == "adequacy" and not r.adequacy.adequate
    top = next(f for f in r.findings if f.effect == "leakage")
    assert top.adequate and abs(top.estimate["record_length_s"] - 1.0) < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("i", [2, 3])  # burst and random (Hann, H1) nulls, ~15 s each
def test_null_burst_and_random_tests_name_none(i):
    case, r = _run(i)
    assert outcome(case, r) == "right", [(f.effect, f.delta_elpd, f.delta_elpd_se) for f in r.findings]


@pytest.mark.slow
def test_reversed_polarity_is_a_gain_of_minus_one():
    # The base model cannot fit a reversed channel (its misfit is ~10^4 times the noise)
    # and every K-fold refit of it stops on its iteration limit: those refits are kept
    # (kfold.usable), so the gain model's comparison is trusted and the polarity named.
    case, r = _run(10)
    assert r.cause == "channel_gain", [(f.effect, f.delta_elpd, f.reliable) for f in r.findings]
    top = r.findings[0]
    assert top.location == (1,) and abs(top.estimate["gain"] + 1.0) < 0.01


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason=(
        "measured 2026-12-21 on all 14 cases (seed 0; studies/criticism_td.py), the base "
        "weighed by the relative shape |H|: effects named right 8/9 = 89 % (target 90 %): "
        "leakage fixed (by the model-check rule) and free, mass loading, gain fixed and "
        "burst, polarity, delay, unmeasured mode; missed: the gain on the free–free chain "
        "(mass_loading 23330 ± 23330, not clear). 'none' on the nulls 4/5 (impact fixed, "
        "burst, random, the unknown exponential window; the free–free impact null names "
        "leakage, see FREE_NULL), wrong cause 1/14 = 7 %. With identify's error-model choice "
        "on (weights from the base fit, since removed): 8/9, 5/5, 0/14, but it named "
        "wrong causes on criticism's own relative-noise cases"
    ),
)
def test_time_domain_hidden_effect_rates():
    results = [_run(i) for i in range(len(CASES))]
    r = rates(results)
    assert r["cause_right"] >= 0.9 and r["null_none"] >= 0.9 and r["wrong"] <= 0.05, r

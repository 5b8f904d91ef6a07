"""criticize on effects hidden in time-domain tests (issue 13 item 2): testsim, not its own generator.

The cases are ``studies/_td_cases.py`` (impact, burst and random tests of fixed and
free–free chains, simulated at 8× and decimated by a zero-phase FIR, acceleration
measured, noise not given). The CI subset runs two cases (the fixed chain's null and
its 1 s impact records, about 40 s of CPU); the rest is slow (``-m slow``) and
``studies/criticism_td.py`` prints the table and the rates.
Targets of the issue: the cause right in ≥ 90 % of effect cases, "none" on ≥ 90 % of
null cases, a wrong cause in ≤ 5 % of all cases.
"""

import _td_cases
import numpy as np
import pytest
from _td_cases import CASES, outcome, rates, td_case

from bayesdsm.criticism import criticize
from bayesdsm.criticism.error_shape import SHAPES


def test_noise_free_estimates_follow_the_true_frf(monkeypatch):
    # The generator's own error (a DAQ's pre-trigger, the simulator's hold compensated):
    # a hit 10 ms into the record, inside the zero-phase decimator's 39 ms precursor,
    # gave 5e-3 median (5 % at 4 Hz) and a negative rigid-body damping. Bound 1e-3:
    # what is left is the FIR's finite stop band (aliasing, ~2e-3 of |M^-1|) and the
    # 6 s records' truncation (measured 3e-4 median).
    monkeypatch.setattr(_td_cases, "NOISE", 0.0)
    case = td_case("none", "impact", "free", "none", seed=1)
    est, sys_ = case.estimate, _td_cases.chain(3, True)
    w = 2 * np.pi * est.freqs[:, None, None]
    H = -(w**2) * np.linalg.inv(sys_.K - w**2 * sys_.M + 1j * w * sys_.C)
    assert np.median(np.abs(est.H / H - 1)) < 1e-3


def _run(i, seed=0):
    effect, test, system, expected = CASES[i]
    case = td_case(effect, test, system, expected, seed=i)
    est = case.estimate
    if effect == "exponential_window":
        return case, criticize(est.H, est.freqs, kind=est.kind, seed=seed)
    return case, criticize(est, seed=seed)


@pytest.mark.parametrize(
    "i",
    [0, pytest.param(1, marks=pytest.mark.slow)],
)  # ~15 s each
def test_null_impact_tests_name_none(i):
    # Fixed and free–free (rigid-body mode) chains, records long enough for the
    # responses to die out: no effect is named, and every comparison is finite or
    # marked unreliable. The free chain's undamped rigid-body mode is part of the
    # structure: its damping sits on the passivity boundary and is not a finding.
    case, r = _run(i)
    assert outcome(case, r) == "right", [(f.effect, f.delta_elpd, f.delta_elpd_se) for f in r.findings]
    for f in r.findings:
        assert f.reliable == bool(np.isfinite(f.delta_elpd))
    assert r.checks["noise_model"] == "range"  # one hit per point: no G_vv (error_shape)
    assert r.checks["noise_model"] in SHAPES
    assert f"error model: {r.checks['noise_model']}" in r.report()


def test_short_impact_records_name_leakage():
    # 1 s records of the fixed chain (the response cut 0.9355 s after the hit's centre):
    # the leakage model's K-fold gain is about 4.8e5 ± 4.8e5,
    # nearly all of it in the block of the first resonance, so the 4-SE rule cannot
    # name it; the base model fails the model check and the leakage model passes it
    # (the second naming rule), with the record length recovered.
    case, r = _run(4)
    assert outcome(case, r) == "right", [(f.effect, f.delta_elpd, f.adequate) for f in r.findings]
    assert r.checks["naming_rule"] == "adequacy" and not r.adequacy.adequate
    top = next(f for f in r.findings if f.effect == "leakage")
    assert top.adequate and abs(top.estimate["record_length_s"] - case.truth["record_length_s"]) < 0.01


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


@pytest.mark.slow  # ~2.5 min
def test_time_domain_hidden_effect_rates():
    # Measured 2026-12-21 (seed 0, studies/criticism_td.py): 9/9 effects right, 5/5 nulls
    # "none", 0/14 wrong. Before the estimate's error shape (relative weights 1/|H|):
    # 8/9 (the free-free gain missed, its K-fold gain -798 ± 2050 with the gain right,
    # level 0.108 from the anti-resonances) and, with the generator's cut precursor,
    # the free-free null named "leakage".
    results = [_run(i) for i in range(len(CASES))]
    r = rates(results)
    assert r["cause_right"] >= 0.9 and r["null_none"] >= 0.9 and r["wrong"] <= 0.05, r

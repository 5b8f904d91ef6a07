"""The model check under the ``"leakage"`` error model: rule (e), a response channel's gain.

``leakage``'s plug-in ``σ`` absorbs a systematic residual of one row into that row's
``σ_i`` or ``r_i``: on the demo's H1 random test (seed 0) a 5 % gain on response
channel 0 raised C's largest error from 0.029 to 0.045 N s/m and passed every other
rule. Rule (e) regresses each row's residual on the row's model, ``t_i`` is ``N(0, 1)``
for independent errors and fails beyond the two-sided ``1e-3/n`` quantile (3.48 for 4
rows). The data are a time-domain simulation (``testsim.acquire``), not the model.
"""

import warnings

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm.posterior.adequacy import GAIN_MIN, _row_gain, _row_gain_statistic
from bayesdsm.testsim import acquire, channel_gain


def _h1(seed: int):
    # the demo's test: MIMO random, 8x oversampled and decimated, 0.1 % sensor noise,
    # Hann H1, 31 averages; accelerance on every second line of 2-120 Hz
    est = acquire(bd.seed_4dof(), test="random", n_averages=31, output_noise=1e-3, seed=seed)
    sub = est.select(np.flatnonzero((est.freqs >= 2) & (est.freqs <= 120))[::2])
    return sub.H, sub.freqs


def _identify(H, f):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bd.ConvergenceWarning)
        warnings.simplefilter("ignore", bd.ModelInadequacyWarning)
        return bd.identify(H, f, kind="accelerance", noise=None, method="laplace", seed=0)


@pytest.fixture(scope="module")
def h1():
    return _h1(0)


def _gain_reasons(res):
    return [r for r in res.adequacy.reasons if "calibration or sensitivity" in r]


def test_clean_h1_under_leakage_passes_rule_e(h1):
    # false alarm: under independent errors rule (e) fails with probability <= 1e-3; the
    # check as a whole must pass on this correct model (no missing effect in the data)
    res = _identify(*h1)
    assert res.noise_model == "leakage"
    assert res.adequate, res.adequacy.reasons


def test_five_percent_channel_gain_under_leakage_is_inadequate(h1):
    # detection: before rule (e) this fit passed (C's error 0.045 against 0.029 clean);
    # a 5 % gain leaves a residual coherent over the row's ~950 line-element cells, far
    # beyond the 3.48 of independent errors
    H, f = h1
    res = _identify(channel_gain(H, 0, 1.05), f)
    assert res.noise_model == "leakage"
    assert not res.adequate
    hits = _gain_reasons(res)
    assert hits and "row 0" in hits[0], res.adequacy.reasons


def test_row_gain_statistic_is_standard_normal_on_independent_errors():
    # the rule's null: e ~ CN(0, 1) independent, any model rows h; t must be N(0, 1)
    # (a wrong factor of 2 in its variance gives sd 0.5 or 2): 8000 values, the sample
    # sd's own sd is 1/sqrt(16000) = 0.008, so +-0.04 is 5 of them; KS at 1e-3
    from scipy.stats import kstest

    rng = np.random.default_rng(1)
    h = rng.normal(size=(60, 4, 4)) + 1j * rng.normal(size=(60, 4, 4))
    t = []
    for _ in range(2000):
        e = (rng.normal(size=h.shape) + 1j * rng.normal(size=h.shape)) / np.sqrt(2)
        t.append(_row_gain_statistic(e, h)[1])
    t = np.concatenate(t)
    assert abs(t.std() - 1.0) < 0.04, t.std()
    assert kstest(t, "norm").pvalue > 1e-3


def test_row_gain_needs_both_significance_and_size():
    # a 1 % gain on row 2 with unit noise and |h| ~ 1 over 60 x 4 cells is t ~ 0.3,
    # not significant; with h 100x larger it is (t ~ 31 > 3.48) and above GAIN_MIN;
    # a gain of GAIN_MIN/2 is refused on size alone however significant
    rng = np.random.default_rng(2)
    h = rng.normal(size=(60, 4, 4)) + 1j * rng.normal(size=(60, 4, 4))
    e = (rng.normal(size=h.shape) + 1j * rng.normal(size=h.shape)) / np.sqrt(2)
    for scale, gain, fails in ((1.0, 0.01, False), (100.0, 0.01, True), (1e4, GAIN_MIN / 2, False)):
        x = e.copy()
        x[:, 2] += gain * scale * h[:, 2]
        reasons = _row_gain(x, scale * h)
        assert bool(reasons) is fails, (scale, gain, reasons)
        assert not fails or "row 2" in reasons[0]


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_channel_gain_is_caught_on_every_channel(seed):
    # detection over seeds and channels: a 5 % gain on any response channel is refused
    # (by rule e when leakage is chosen, by another rule under another error model);
    # measured on seeds 0-7: |t| 23-42 on the gained row, at most 10 on another
    H, f = _h1(seed)
    assert _identify(H, f).adequate
    for ch in range(4):
        res = _identify(channel_gain(H, ch, 1.05), f)
        assert not res.adequate, (seed, ch)
        if res.noise_model == "leakage":  # then rule (e) names the channel's own row
            hits = _gain_reasons(res)
            assert hits and f"row {ch} " in hits[0], (seed, ch, res.adequacy.reasons)

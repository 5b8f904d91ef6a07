"""Simulation-based calibration of ``identify(FRFEstimate, prior=...)`` (studies/sbc_realistic.py).

Truths drawn from the prior (``bayesdsm.Prior``: Wishart, ν = 30, around a grounded
3-dof chain), MIMO random tests simulated in the time domain by ``testsim.acquire``
(decimated, Hann, H1, accelerations), identified with the same prior and the
estimate's own error statistics; ranks of the true C (upper triangle) among 99
posterior draws. See the study's docstring.

The CI part checks the rank statistics on ranks of known shape and the generator's
draws (< 1 s); one dataset takes 7–15 s, so every identification is in the slow set.

Slow-set bounds (``N_SLOW`` = 100 datasets, the issue's minimum; each takes 7–15 s on
one core, so 100 is what fits in a session on the shared machine):

* per element, 100 ranks in 10 bins (10 expected per bin, enough for the chi-square
  approximation): chi-square p > 0.01/6 for each of the 6 elements (Bonferroni, a 1 %
  family-wise false alarm for calibrated ranks);
* the share of ranks in the two outer bins, one share per dataset (its six elements
  are correlated), within 3 SE of 0.2 (SE of the mean of 100 independent shares: a
  0.3 % false alarm for calibrated ranks); a too-narrow posterior raises it;
* pooled 90 % coverage of the 600 indicators in 0.85–0.95 (the issue's band): binomial
  sd √(0.09/600) = 1.2 % for independent elements, at most √(0.09/100) = 3 % if the six
  elements of a dataset were fully correlated, so ±5 % is 4.1 to 1.7 sd.
"""

import numpy as np
import pytest
from sbc_realistic import N_DOF, N_RANK, draw, rank_statistics, run_dataset, summarise

N_SLOW = 100


def test_rank_statistics_pass_uniform_and_flag_narrow_and_biased_ranks():
    rng = np.random.default_rng(0)
    uniform = rank_statistics(rng.integers(0, N_RANK + 1, (400, 6)))
    assert min(s["chi2_p"] for s in uniform.values()) > 1e-3
    assert abs(uniform["pooled"]["mean_u"] - 0.5) < 0.02
    # too narrow: the truth beyond every draw in 40 % of the datasets
    narrow = rng.integers(0, N_RANK + 1, (400, 6))
    narrow[:160] = rng.choice([0, N_RANK], (160, 6))
    s = rank_statistics(narrow)
    assert s["pooled"]["outer_share"] > 0.4 and s["pooled"]["chi2_p"] < 1e-6
    # biased low: the truth above most draws
    biased = np.minimum(rng.integers(0, N_RANK + 1, (400, 6)) + 30, N_RANK)
    s = rank_statistics(biased)
    assert s["pooled"]["mean_u"] > 0.6 and s["pooled"]["ks_p"] < 1e-6


def test_generator_draws_physical_systems_from_the_prior_deterministically():
    a, cfg_a = draw(7)
    b, cfg_b = draw(7)
    np.testing.assert_array_equal(a.C, b.C)
    assert cfg_a == cfg_b
    for i in range(20):
        s, _ = draw(i)
        for X in (s.M, s.K, s.C):
            assert np.linalg.eigvalsh(X)[0] > 0
        assert s.n == N_DOF


@pytest.fixture(scope="module")
def sbc_rows(pmap):
    return pmap(run_dataset, [(i,) for i in range(N_SLOW)])


#: The slow set's numbers: ``python studies/sbc_realistic.py --out DIR --n 100`` (the slow
#: set's own datasets), 2026-12-21, after identify(estimate) whitens each line by its full
#: error covariance (rows correlated): pooled 90 % coverage 0.852 (8 averages 0.758, 16:
#: 0.887, 31: 0.950), outer-bin share 0.248 ± 0.021 (2.3 SE above 0.2), smallest
#: per-element chi-square p 0.059, sd of z 1.18. Before that change (row blocks
#: independent): 0.817, 0.302 ± 0.022, p 0.0089 on the same datasets. The coverage bound
#: holds by 0.002 and the outer-bin one by 0.7 SE: thin margins, from the few-average
#: datasets (8 averages: heavy H1 tails, the Gaussian's approximation).


@pytest.mark.slow
def test_ranks_of_c_are_uniform_per_element(sbc_rows):
    """Chi-square on 10 bins per element (100 ranks each), Bonferroni over 6 at 1 %.

    Passes on the slow set (smallest p 0.059; 0.0089 before the full error covariance);
    it has little power against a posterior too narrow by ~20 %, which the outer-bin
    test sees.
    """
    summary = summarise(sbc_rows)
    p = [s["chi2_p"] for name, s in summary["ranks"].items() if name != "pooled"]
    assert min(p) > 0.01 / len(p), summary["ranks"]


@pytest.mark.slow
def test_ranks_not_piled_in_the_outer_bins(sbc_rows):
    """Share of ranks in the two outer bins (0.2 if calibrated) within 3 SE of 0.2.

    One share per dataset (its 6 elements: correlated, so not pooled as 600 independent
    ranks); the SE is that of the mean of the 100 independent per-dataset shares.
    A posterior too narrow puts the truth beyond most draws: the share rises.
    """
    ranks = np.array([r["ranks"] for r in sbc_rows])
    bins = ranks * 10 // (N_RANK + 1)
    share = np.mean((bins == 0) | (bins == 9), axis=1)
    se = share.std(ddof=1) / np.sqrt(share.size)
    assert abs(share.mean() - 0.2) <= 3 * se, (share.mean(), se)


@pytest.mark.slow
def test_pooled_90_percent_coverage(sbc_rows):
    cov = summarise(sbc_rows)["coverage_90_pooled"]
    assert 0.85 <= cov <= 0.95, cov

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


#: The slow set's numbers (the xfail reasons below): ``python studies/sbc_realistic.py
#: --out DIR --n 200`` on this code, first 100 datasets (the slow set's own), 2026-12-21.
MEASURED = (
    "measured on the slow set's 100 datasets: pooled 90 % coverage 0.817 (8 averages 0.829, "
    "16: 0.768, 31: 0.844); sd of (posterior mean - truth)/posterior sd 1.20; ranks in the "
    "two outer bins 0.302 (expected 0.20): U-shaped, the posterior too narrow by about 20 %, "
    "not biased (mean rank/99 0.503). On 200 datasets: coverage 0.841, outer share "
    "0.283 +- 0.015, z sd 1.16"
)


@pytest.mark.slow
def test_ranks_of_c_are_uniform_per_element(sbc_rows):
    """Chi-square on 10 bins per element (100 ranks each), Bonferroni over 6 at 1 %.

    Passes on the slow set (smallest p 0.0089, C[12]) but has little power against the
    ~20 % too narrow posterior that the outer-bin test sees: on the study's 200 datasets
    C[00] gives p = 0.00092, below 0.01/6.
    """
    summary = summarise(sbc_rows)
    p = [s["chi2_p"] for name, s in summary["ranks"].items() if name != "pooled"]
    assert min(p) > 0.01 / len(p), summary["ranks"]


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=MEASURED)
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
@pytest.mark.xfail(strict=True, reason=MEASURED)
def test_pooled_90_percent_coverage(sbc_rows):
    cov = summarise(sbc_rows)["coverage_90_pooled"]
    assert 0.85 <= cov <= 0.95, cov

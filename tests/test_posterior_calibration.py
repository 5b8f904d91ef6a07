"""Calibration of bayesdsm.identify: coverage of 90 % intervals, and SBC ranks.

Datasets are simulated from the model (random chains of ``random_system``, complex noise
of std ``r·|H|``), so the intervals must cover the true elements 90 % of the time.
Coverage is pooled over the upper-triangle elements of every dataset. The emcee runs
take the ``pmap`` fixture: ``pytest -m slow tests/test_posterior_calibration.py
--workers 2`` (or ``--scheduler ADDRESS``) runs the datasets on a Dask cluster, with the
same seeds and so the same numbers as the serial run. Elements of one
dataset are correlated, so the binomial standard error ``√(0.09/N)`` is inflated by at
most ``√(elements per dataset)``; each bound states the margin it leaves.
"""

import numpy as np
import pytest
from scipy import stats

import bayesdsm
from bayesdsm.posterior.exact import exact_posterior
from bayesdsm.propagation import dsm_data
from bayesdsm.systems import random_system


def dataset(i, n, r_range=(1e-4, 1e-2), n_freq=120):
    """Random system, its noisy receptance and the noise level of dataset ``i``."""
    rng = np.random.default_rng([2026, i])
    s = random_system(n, rng)
    fn = s.natural_frequencies()
    f = np.linspace(0.5 * fn[0], 1.3 * fn[-1], n_freq)
    r = float(np.exp(rng.uniform(*np.log(r_range))))
    H0 = s.frf(f)
    e = rng.standard_normal(H0.shape) + 1j * rng.standard_normal(H0.shape)
    return s, f, H0 + r * np.abs(H0) / np.sqrt(2) * e, r


def emcee_hits(i, n, likelihood, known, prob=0.9):
    """Coverage indicators of one emcee run (upper triangles of C, and K, M for frf)."""
    s, f, H, r = dataset(i, n)
    res = bayesdsm.identify(H, f, likelihood=likelihood, noise=r if known else None, seed=i)
    assert res.converged
    iu = np.triu_indices(n)
    names = {"C": s.C} if likelihood == "dsm" else {"C": s.C, "K": s.K, "M": s.M}
    hits = []
    for name, truth in names.items():
        lo, hi = res.interval(name, prob)
        hits.append(((lo <= truth) & (truth <= hi))[iu])
    return np.concatenate(hits)


def sbc_ranks(i, L):
    """Ranks of the true upper-triangle C, K, M elements among L draws of dataset ``i``."""
    iu = np.triu_indices(2)
    s, f, H, r = dataset(5000 + i, 2, r_range=(1e-3, 1.0001e-3))
    res = bayesdsm.identify(H, f, noise=r, seed=i)
    pick = np.random.default_rng(i).choice(res.draws("C").shape[0], L, replace=False)
    row = []
    for name, truth in (("C", s.C), ("K", s.K), ("M", s.M)):
        d = res.draws(name)[pick][:, iu[0], iu[1]]
        row.append(np.sum(d < truth[iu][None], axis=0))
    return np.concatenate(row)


@pytest.mark.parametrize("known", [True, False])
def test_exact_dsm_posterior_covers_the_truth_90_percent(known):
    # 200 datasets × 6 elements = 1200 indicators: binomial SE 0.87 %, at most 2.1 %
    # with full correlation inside a dataset; 85–95 % leaves ≥ 2.4 SE either way.
    hits = []
    for i in range(200):
        s, f, H, r = dataset(i, 3)
        y, var = dsm_data(H, r * np.abs(H) if known else np.abs(H))
        ex = exact_posterior(2 * np.pi * f[:, None], y, var, known)
        lo, hi = ex.interval(0.9)
        c = s.C[np.triu_indices(3)]
        hits.append((lo[0] <= c) & (c <= hi[0]))
    cover = np.mean(hits)
    assert 0.85 <= cover <= 0.95, cover


def test_emcee_intervals_cover_the_truth_ci_subset(pmap):
    # 12 frf runs (6 known noise, 6 unknown) × 9 elements = 108 indicators plus 12 dsm
    # runs × 3 = 36: binomial SE 2.5 %; the band 0.80–0.98 is −4 / +3.2 SE wide.
    runs = [(i, 2, "frf", i % 2 == 0) for i in range(12)]
    runs += [(100 + i, 2, "dsm", i % 2 == 0) for i in range(12)]
    cover = np.mean(np.concatenate(pmap(emcee_hits, runs)))
    assert 0.80 <= cover <= 0.98, cover


@pytest.mark.slow
@pytest.mark.parametrize("likelihood", ["frf", "dsm"])
@pytest.mark.parametrize("known", [True, False])
def test_emcee_intervals_cover_the_truth_full(likelihood, known, pmap):
    # 100 datasets × 6 (dsm) or 18 (frf) elements: SE ≤ 1.2 % (dsm, fully correlated
    # within a dataset: 2.1 %); 85–95 % leaves ≥ 2.4 SE.
    hits = np.concatenate(pmap(emcee_hits, [(1000 + i, 3, likelihood, known) for i in range(100)]))
    assert 0.85 <= hits.mean() <= 0.95, hits.mean()


@pytest.mark.slow
def test_simulation_based_calibration_ranks_are_uniform(pmap):
    """SBC (Talts et al. 2018): rank of the truth among L posterior draws is uniform.

    identify's prior is flat (improper), so it cannot be sampled. Truths are drawn
    instead from the physical distribution of ``random_system`` (2-dof chains). With a
    flat prior and a near-Gaussian likelihood (0.1 % noise) the posterior quantiles are
    calibrated for every fixed truth, so the ranks are uniform whatever distribution the
    truths come from; a sampler or likelihood error shows as non-uniform ranks.
    """
    n_rep, L, n_bins = 100, 99, 10
    ranks = np.array(pmap(sbc_ranks, [(i, L) for i in range(n_rep)]))  # (n_rep, 9), 0..L
    counts = np.stack([np.bincount(r * n_bins // (L + 1), minlength=n_bins) for r in ranks.T])
    p = stats.chisquare(counts, axis=1).pvalue
    # Bonferroni over 9 elements at 1 %.
    assert p.min() > 0.01 / ranks.shape[1], p

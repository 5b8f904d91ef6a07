"""Leave-one-block-out ELPD (``bayesdsm.criticism.compare.block_elpd``), the scorer of the
cross-test comparison: against a fold-by-fold recomputation and the analytic N log(s_b²/s_a²).
"""

import numpy as np
import pytest

from bayesdsm.criticism.compare import block_elpd, delta


def _loeo_by_hand(R):
    """Per-element LOEO ELPD written out fold by fold (complex Gaussian, ML scale per fold)."""
    n_fold, n_line, n_el = R.shape
    out = np.empty(n_el)
    for k in range(n_el):
        Rk = R[k if n_fold > 1 else 0]
        s2 = np.mean(np.abs(np.delete(Rk, k, axis=1)) ** 2)
        out[k] = np.sum(-np.log(np.pi * s2) - np.abs(Rk[:, k]) ** 2 / s2)
    return out


def _cgauss(rng, shape):
    """Standard complex Gaussian, E|z|² = 1."""
    return (rng.normal(size=shape) + 1j * rng.normal(size=shape)) / np.sqrt(2)


def test_block_elpd_against_hand_computation():
    rng = np.random.default_rng(5)
    R = _cgauss(rng, (7, 11, 7)) * rng.uniform(0.5, 2.0, size=(7, 1, 7))  # fold-dependent residuals
    np.testing.assert_allclose(block_elpd(R), _loeo_by_hand(R), rtol=1e-12)
    np.testing.assert_allclose(block_elpd(R[:1]), _loeo_by_hand(R[:1]), rtol=1e-12)


def test_block_delta_for_known_variances():
    rng = np.random.default_rng(11)
    n_el, n_line = 30, 200
    N = n_el * n_line
    sa2, sb2 = 1.0, 1.5
    z = _cgauss(rng, (1, n_line, n_el))
    # the same draws scaled: every fold's scale and every |r|²/s² scale together, so
    # ΔELPD = N log(sb²/sa²) exactly, and each element's difference is n_line log(sb²/sa²)
    d, se = delta(block_elpd(np.sqrt(sa2) * z), block_elpd(np.sqrt(sb2) * z))
    assert d == pytest.approx(N * np.log(sb2 / sa2), rel=1e-10)
    assert se < 1e-6 * d
    # independent draws: ΔELPD − N log(sb²/sa²) ≈ N (ε_b − ε_a), ε the relative error of each
    # model's ML scale (|z|² ~ Exp(1): var ε = 1/N), so its sd is √(2N) ≈ 110 (the O(1) LOO
    # penalty is the same for both models); 5 sd. The SE estimates the same √(2N): elements
    # differ by n_line log(ratio) plus Gamma(n_line) fluctuations of variance 2 n_line each;
    # a 30-sample sd is within ±40 % (3 × its relative sd 1/√58) of the truth.
    ea = block_elpd(np.sqrt(sa2) * _cgauss(rng, (1, n_line, n_el)))
    eb = block_elpd(np.sqrt(sb2) * _cgauss(rng, (1, n_line, n_el)))
    d, se = delta(ea, eb)
    assert abs(d - N * np.log(sb2 / sa2)) < 5 * np.sqrt(2 * N)
    assert 0.6 * np.sqrt(2 * N) < se < 1.4 * np.sqrt(2 * N)


def test_block_elpd_validation():
    with pytest.raises(ValueError, match="R must have shape"):
        block_elpd(np.ones((3, 4, 5)))
    with pytest.raises(ValueError, match="R must be finite"):
        block_elpd(np.full((1, 4, 5), np.nan))

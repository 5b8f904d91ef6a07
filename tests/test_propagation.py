"""First-order propagation of FRF noise through H⁻¹ (bayesdsm.propagation)."""

import numpy as np

from bayesdsm.propagation import dsm_sym_var, dsm_var


def _complex(rng, shape):
    return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)


def test_symmetric_variance_is_the_sum_over_its_weights(rng):
    # Var(Imag Σ d_ab δH_ab) = ½ Σ |d_ab|² σ_ab², d_ab = ½(S_ia S_bj + S_ja S_bi), by loops
    n = 3
    S = _complex(rng, (2, n, n))
    var = rng.uniform(0.5, 1.5, (2, n, n))
    ref = np.zeros((2, n, n))
    for k in range(2):
        for i in range(n):
            for j in range(n):
                d = 0.5 * (np.outer(S[k, i], S[k, :, j]) + np.outer(S[k, j], S[k, :, i]))
                ref[k, i, j] = 0.5 * np.sum(np.abs(d) ** 2 * var[k])
    np.testing.assert_allclose(dsm_sym_var(S, var), ref, rtol=1e-13)
    # on the diagonal the symmetric part is the element itself
    np.testing.assert_allclose(
        np.diagonal(dsm_sym_var(S, var), axis1=1, axis2=2),
        np.diagonal(dsm_var(S, var), axis1=1, axis2=2),
        rtol=1e-13,
    )


def test_symmetric_variance_matches_monte_carlo_at_small_noise(rng):
    # 20000 draws: the sample variance has relative sd sqrt(2/20000) = 1 %; 5 % is 5 sd.
    # At noise 1e-6 relative, second-order terms are ~1e-6 of the first-order ones.
    n, N = 3, 20000
    H = _complex(rng, (n, n)) + 3 * np.eye(n)
    sigma = 1e-6 * np.abs(H)
    S = np.linalg.inv(H)
    e = sigma * (_complex(rng, (N, n, n)) / np.sqrt(2))
    Sn = np.linalg.inv(H + e)
    L = lambda A: 0.5 * (A + np.swapaxes(A, -1, -2)).imag  # noqa: E731
    mc = np.var(L(Sn) - L(S), axis=0)
    np.testing.assert_allclose(mc, dsm_sym_var(S, sigma**2), rtol=0.05)

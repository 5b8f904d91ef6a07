"""Model comparison by PSIS-LOO on the per-line log-likelihood, and the naming rule.

Threshold: an effect is named only when its model beats the base model by
``ΔELPD > max(4·SE, 4)``. Four standard errors make a false call per comparison rare
(one-sided normal tail ≈ 3·10⁻⁵, so ≈ 3·10⁻⁴ over the ~10 candidate models of one call),
and the absolute floor of 4 follows Sivula, Magnusson & Vehtari (2022, "Uncertainty in
Bayesian leave-one-out cross-validation based model comparison"): below |ΔELPD| ≈ 4 the
normal approximation of the difference is unreliable and its SE is underestimated.
Two models are tied when their own pointwise difference fails the same test; a tie
between a model and a simpler one it nests goes to the simpler one. For the records of
a roving test (``compare_tests``, ``criticize`` of a measured row or column) an effect
of every record is also clear by :func:`clear_by_records`: its per-record gains' t
statistic above the Student-t quantile of the same tail.

Units of the comparison: blocks of ``BLOCK_LINES`` adjacent lines, not single lines. A
Hann window correlates the errors of lines up to two apart (and a smooth model error
correlates many), so the per-line SE of a ΔELPD would count correlated lines as
independent evidence. PSIS-LOO leaves out one block at a time (:func:`loo_blocks`);
where its Pareto k exceeds ``K_MAX`` (0.7, Vehtari et al. 2024) or its ELPD is not
finite, the comparison is recomputed by exact K-fold over the same blocks
(:mod:`bayesdsm.criticism.kfold`), and where that fails too it is not made.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np

#: Number of standard errors, and absolute ELPD floor, for a clear difference.
N_SE = 4.0
ELPD_FLOOR = 4.0
#: Adjacent lines per block of the comparison (see the module docstring).
BLOCK_LINES = 5
#: Largest Pareto k of a reliable PSIS-LOO estimate.
K_MAX = 0.7
#: Largest credible |ΔELPD| per complex element and line (nats): a model that gains
#: 2·ln(r_base/r_ext) per element would need residuals e^25 times smaller than the
#: base's; a larger value means a fit or its draws failed (seen: ΔELPD = −1.99e46).
ABSURD_PER_ELEMENT = 50.0


def block_starts(n_freq: int, size: int = BLOCK_LINES) -> np.ndarray:
    """First line of each block of ``size`` adjacent lines (the last may be longer)."""
    n_b = max(1, n_freq // size)
    return np.array([ix[0] for ix in np.array_split(np.arange(n_freq), n_b)])


def loo_blocks(ll: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """PSIS-LOO ELPD and Pareto k of each block of lines.

    Parameters
    ----------
    ll : ndarray, shape (n_chain, n_draw, n_freq)
        Per-line log-likelihood draws.
    starts : ndarray of int, shape (n_block,)
        First line of each block (:func:`block_starts`).

    Returns
    -------
    elpd_b, k_b : ndarray, shape (n_block,)
        Leave-one-block-out ELPD of each block (its lines' log-likelihoods summed per
        draw) and the Pareto shape of its importance weights.
    """
    llb = np.add.reduceat(ll, starts, axis=-1)
    elpd, k = _psis(llb)
    return elpd, k


def absurd(d: float, n_freq: int, n_el: int, gain_in: float = 0.0) -> bool:
    """Whether a ΔELPD is non-finite or beyond what the fits can explain.

    The limit is ``ABSURD_PER_ELEMENT`` per element and line, or twice the in-sample gain
    ``|Δlppd|`` where that is larger: with a known noise level a real effect can score far
    more than 50 per element (its misfit is not absorbed by an estimated level), but an
    out-of-sample gain is never far beyond the in-sample one.
    """
    lim = ABSURD_PER_ELEMENT * n_freq * n_el
    if np.isfinite(gain_in):
        lim = max(lim, 2.0 * abs(gain_in))
    return not np.isfinite(d) or abs(d) > lim


def loo_pointwise(ll: np.ndarray) -> tuple[np.ndarray, float]:
    """PSIS-LOO ELPD of each line and the largest Pareto k.

    Parameters
    ----------
    ll : ndarray, shape (n_chain, n_draw, n_freq)
        Per-line log-likelihood draws.

    Returns
    -------
    elpd_i : ndarray, shape (n_freq,)
    k_max : float
        Largest Pareto shape; above 0.7 the line's estimate is unreliable (ArviZ's
        warning about it is recorded here instead of raised).
    """
    elpd, k = _psis(ll)
    return elpd, float(np.max(k))


def _psis(ll: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ArviZ's PSIS-LOO of each point of ``ll`` ``(n_chain, n_draw, n_point)``.

    ArviZ's warning about large k is not raised: the caller reads k and acts on it.
    """
    import arviz as az

    tree = az.from_dict(
        {"posterior": {"_": np.zeros(ll.shape[:2])}, "log_likelihood": {"H": ll}}, dims={"H": ["freq"]}
    )
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.filterwarnings("ignore", message="Estimated shape parameter of Pareto")
        res = az.loo(tree, pointwise=True, var_name="H")
    return np.asarray(res.elpd_i, dtype=float).ravel(), np.asarray(res.pareto_k, dtype=float).ravel()


def delta(elpd_a: np.ndarray, elpd_b: np.ndarray) -> tuple[float, float]:
    """``ΔELPD = Σ (a − b)`` and its standard error ``√(N var(a − b))``."""
    d = elpd_a - elpd_b
    return float(d.sum()), float(np.sqrt(d.size * np.var(d, ddof=1)))


def clear(d: float, se: float) -> bool:
    """Whether a difference ``d ± se`` is clear by the rule of this module."""
    return d > max(N_SE * se, ELPD_FLOOR)


def records_t(gain: np.ndarray) -> tuple[float, float]:
    """Student-t statistic of per-record ΔELPDs and its threshold (the false calls of 4 SE).

    Parameters
    ----------
    gain : ndarray, shape (n_records,)
        ΔELPD of each record (one FRF element of a roving test: its own measurement),
        summed over its lines.

    Returns
    -------
    t, t_crit : float
        ``mean / (sd / √n)`` and the one-sided Student-t quantile (n − 1 degrees of
        freedom) of the tail of ``N_SE`` normal standard errors (3.2e-5): the same false
        call rate as :func:`clear` (``t_crit`` 6.24 for 12 records, 4.67 for 30).
    """
    g = np.asarray(gain, dtype=float)
    n = g.size
    if n < 3:
        return float("nan"), float("inf")
    sd = g.std(ddof=1)
    t = g.mean() / (sd / np.sqrt(n)) if sd > 0 else float(np.sign(g.mean())) * np.inf
    return float(t), _t_crit(n - 1)


@functools.lru_cache(maxsize=64)
def _t_crit(dof: int) -> float:
    from scipy.stats import norm
    from scipy.stats import t as student_t

    return float(student_t.isf(norm.sf(N_SE), dof))


def clear_by_records(gain: np.ndarray) -> bool:
    """Whether an effect repeated in every record is clear (the second rule of a roving test).

    The units of a roving-sensor or roving-hammer test are its records. A global effect
    of the records' processing (an exponential window applied to every record) gains
    in few blocks of lines (the resonances) but in every record: the SE over block ×
    element cells, dominated by those few blocks, stays near the gain itself (the
    UFSC column with a tau = 0.48 s window injected: ΔELPD 88 ± 34, 2.6 SE), while its
    12 records all gain (t = 6.8; the uninjected records' window candidate: 0 of 12,
    t = −5.7). Clear when ``Σ gain > ELPD_FLOOR`` and the records' t exceeds the
    threshold of :func:`records_t` (the false-call rate of the 4-SE rule).
    """
    g = np.asarray(gain, dtype=float)
    t, t_crit = records_t(g)
    return bool(g.sum() > ELPD_FLOOR and t > t_crit)


def block_elpd(R: np.ndarray) -> np.ndarray:
    """Leave-one-block-out ELPD of each block under complex Gaussian residuals.

    A block is what one fold holds out (e.g. one FRF element of a measured row or column:
    leave-one-element-out). Likelihood of one line ℓ of block ``k``: the residual ``r`` is
    complex Gaussian of variance ``s²``, ``log p = −log(π s²) − |r|²/s²``, with one ML
    scale per model and fold. Compare two models with :func:`delta` on the result (blocks
    as the units of the SE: correlation within a block is accounted for, between blocks
    it is not).

    Parameters
    ----------
    R : ndarray, complex, shape (n_fold, n_line, n_block)
        Residuals (weighted as the model's likelihood weighs them) of every block;
        ``R[k]`` is the model fitted without block ``k`` (``n_fold == n_block``).
        ``n_fold == 1``: a model whose only fitted quantity is the scale (the same
        residuals in every fold).

    Returns
    -------
    elpd : ndarray, shape (n_block,)
        ``elpd_k = Σ_ℓ [−log(π s_k²) − |R[k, ℓ, k]|²/s_k²]``, ``s_k²`` the ML scale of
        fold ``k``: the mean of ``|R[k]|²`` over the lines and the other blocks.
    """
    R = np.asarray(R)
    if R.ndim != 3 or R.shape[2] < 2 or R.shape[0] not in (1, R.shape[2]):
        raise ValueError(
            "R must have shape (n_fold, n_line, n_block) with n_block >= 2 and n_fold 1 or "
            f"n_block; received {R.shape}"
        )
    if not np.all(np.isfinite(R)):
        raise ValueError("R must be finite; received non-finite residuals")
    n_line, n_el = R.shape[1:]
    a2 = np.broadcast_to(np.abs(R) ** 2, (n_el, n_line, n_el))
    k = np.arange(n_el)
    own = a2[k, :, k].sum(axis=1)  # (n_block,): the held-out block's Σ_ℓ |r|²
    s2 = (a2.sum(axis=(1, 2)) - own) / (n_line * (n_el - 1))
    return -n_line * np.log(np.pi * s2) - own / s2

"""The error model of criticism's base fit when the noise is not given: ``identify``'s choice.

``identify(noise=None)`` fits every error model of
:data:`bayesdsm.posterior.noise_choice.NOISE_MODELS` to the viscous model and chooses
one by block PSIS-LOO (:func:`bayesdsm.posterior.noise_choice.select`). Criticism
makes the same choice on the same data (:data:`CHOICES`) and weighs every model (base and extended)
by the chosen ``σ`` (:attr:`~bayesdsm.posterior.noise_choice.Candidate.sigma`, at the
base model's mode) as the *shape* of the noise, its overall level still estimated in
each model. So a noise that the relative model ``r·|H|`` mis-models (an output noise
constant in frequency, a floor at the anti-resonances) is absorbed by the error model,
as in ``identify``, and is not named as an effect of the structure or the test.

Cost: the candidates' fits and their 400 Laplace draws each, a few seconds for a
3-dof matrix of a few hundred lines.
"""

from __future__ import annotations

import numpy as np

from ..model import damping
from ..model.layout import Layout
from ..posterior.likelihood import FRFLikelihood
from ..posterior.noise_choice import NOISE_MODELS, Candidate, error_mode, frf_fit, local_mode, select

__all__ = ["chosen_sigma", "CHOICES"]

#: The error models criticism chooses among: all of ``identify``'s. Measured on the
#: time-domain set (``studies/_td_cases.py``, seed 0): without ``"local"`` (whose
#: ``σ²``, the local mean of the base model's own squared residuals, can follow a model
#: error at a resonance) the null impact test of the fixed chain chose ``"mixture"``
#: and named frequency-dependent damping at 4.1 SE (a 0.3 % systematic error of the
#: simulated estimate near the resonances), and a gain on the free–free chain was
#: missed (513 ± 787); with it, ``"local"`` was chosen, the null gave ``"none"`` and the
#: gain was named (1183 ± 72). The 1 s impact test's leakage was missed either way
#: (ΔELPD ≈ 5000 ± 5000: its gain sits in one resonance block).
CHOICES = NOISE_MODELS


def chosen_sigma(
    H: np.ndarray,
    freqs: np.ndarray,
    omega: np.ndarray,
    start: dict[str, np.ndarray],
    seed: np.random.Generator,
    decay: float = 0.0,
) -> tuple[np.ndarray, str, str]:
    """``σ`` of the error model ``identify(noise=None)`` chooses among :data:`CHOICES`.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex
        Receptance (m/N) (windowed by ``decay`` where a known exponential window was
        applied: the data as measured, in receptance units).
    freqs, omega : ndarray, shape (n_freq,)
        Lines in Hz and rad/s.
    start : dict
        ``"M"``, ``"K"``, ``"C"`` (n, n): the viscous start of the fit (the structure's,
        unwindowed).
    seed : numpy.random.Generator
        Seeds the choice's Laplace draws.
    decay : float
        ``1/τ`` of a known exponential window (1/s), else 0.

    Returns
    -------
    sigma : ndarray, shape (n_freq, n, n)
        Noise standard deviation of every element and line at the chosen model's mode
        (receptance, m/N).
    name : str
        The chosen error model (one of :data:`CHOICES`).
    reason : str
        The comparison that chose it.
    """
    dm = damping.get("viscous")
    n = H.shape[-1]
    blocks = (("K", 1), ("M", 1), *dm.blocks(None))
    layout = Layout(n, blocks, True)
    sigma0 = np.abs(H)
    lik = FRFLikelihood(H, omega, sigma0, layout, dm.psd_lines(omega), decay)
    theta_hat, root = frf_fit(lik, layout, dm, omega, [dict(start)])
    rel = Candidate("relative", lik, theta_hat, root)
    plain = Layout(n, blocks, False)
    theta0 = theta_hat[: plain.n_par]
    cands, failed = [rel], []
    for name in CHOICES:
        if name == "relative":
            continue
        try:
            if name == "local":
                cands.append(local_mode(H, freqs, omega, plain, dm, theta0, decay))
            else:
                cands.append(error_mode(H, freqs, omega, plain, dm, name, theta0, decay))
        except (ValueError, np.linalg.LinAlgError) as exc:
            failed.append(f"{name} not fitted ({str(exc)[:80]})")
    seedseq = np.random.SeedSequence(int(seed.integers(0, 2**63)))
    chosen, reason = select(cands, seedseq)
    sigma = np.broadcast_to(np.asarray(chosen.sigma, dtype=float), H.shape).copy()
    return sigma, chosen.name, reason + "".join(f"; {x}" for x in failed)

"""Error models of a measured receptance whose noise is unknown: ``σ_ij(f; η)``.

Each model gives the complex variance ``σ²_ij(f) = E|e_ij(f)|²`` of the residual
``e = H − Ĥ(θ)`` of every element and line as a function of a few noise parameters
``η`` (logs of standard deviations), for an independent circular complex Gaussian
error (real and imaginary parts ``σ²/2`` each):

- :class:`Relative` (``"relative"``): ``σ_ij = s·|H_ij|``; ``η = log s``.
- :class:`Absolute` (``"absolute"``): ``σ_ij = a_ij``, constant in frequency, one level
  per element, shared by the symmetric pair ``(i, j), (j, i)`` (the reading of noise
  given as a fraction of each element's range, the seed paper's); ``η = log a`` on the
  upper triangle (``numpy.triu_indices`` order).
- :class:`Smooth` (``"smooth"``): ``log σ_ij(f) = Σ_p b_ip P_p(x(f))``, a level per
  output channel ``i`` (row), varying smoothly with frequency: Legendre polynomials
  ``P_0..P_{SMOOTH_DEGREE}`` of ``x``, ``log f`` mapped onto ``[−1, 1]`` over the lines.
  It matches an H1 estimate with output noise, ``σ_ij ≈ √(G_vv,i [G_xx⁻¹]_jj / d)``,
  which in receptance falls like ``1/ω²`` for white acceleration noise; ``η = b``
  channel-major.
- :class:`Mixture` (``"mixture"``): ``σ²_ij(f) = σ_i(f)² + r²|H_ij|²``, the smooth
  level plus a relative part with one common ``r``; ``η = (b, log r)``. It nests the
  relative and the smooth models. On an H1 estimate the relative part takes the error
  near resonances that the window's kernel (leakage, bias) adds to the output noise.
- :class:`Row` (``"row"``): ``σ²_ij(f) = σ_i(f)² + r_i² D_i(f)``, with
  ``D_i = mean_l |Δf ∂H_il/∂f|²`` the power of output row ``i``'s slope (``Δf`` the
  finest line spacing, the data's complex ``H`` differentiated along the lines): the
  smooth level plus the leakage of a windowed random test, one ``r_i`` per output;
  ``η = (b, log r_1..log r_n)``. This is the shape of an H1 estimate's error from a
  MIMO random test with uncorrelated forces of equal spectra: ``σ²_ij = G_vv,i
  [G_xx⁻¹]_jj / d`` is nearly the same for every input ``j`` of a row (measured: within
  0.82–1.18 of the row's mean, 5–95 %), and the leaked transient of a record is
  proportional to the slope of the FRF (Schoukens, Pintelon & Rolain), so near a
  resonance the whole row's error rises with ``|∂H/∂f|``, which peaks where the phase
  turns, not with ``|H_ij|``: an element with a node of the mode still has the row's
  error. Measured on the realistic suite's dataset 60 (random, 31 averages): the H1
  std over a fit of ``a·[G_xx⁻¹]/ω⁴ + c·D_i`` spans 0.83–2.8 (5–95 %), against
  1.0–21 for ``a·[G_xx⁻¹]/ω⁴ + c·mean_l |H_il|²``.
  The window's bias itself is small there: on the 16 random tests where
  ``noise=None`` lost to the DSM regression it is below 0.9 of the H1 std on every
  cell (its squares sum to 1–22 over 1100–1500 cells), while ``identify`` given the
  diagonal H1 std was 1.2–5 times better than the DSM on the six tried.

``|H|`` is the *data's* magnitude (not the model's), so that for fixed ``η`` the
likelihood is an ordinary weighted least squares in ``θ`` (Gaussian in ``H(θ)``) and the
fit's whitening does not move with ``θ``.

Prior (all models): flat on every ``η`` inside a wide box, zero outside (proper, so
that a level the data do not bound, ``a`` of a mixture on relative noise, stays
finite): a log level between ``1e-9`` and ``10`` times its scale (``|H|`` for ``s`` and
``r``; the largest ``|H|`` of the element, or of the row, for ``a`` and ``b_i0``),
the smooth model's shape coefficients in ``[−30, 30]``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "ErrorModel",
    "Relative",
    "Absolute",
    "Mixture",
    "Smooth",
    "Row",
    "ERROR_MODELS",
    "SMOOTH_DEGREE",
    "make",
    "fit_eta",
    "fisher",
    "complex_normal_loglik",
]

#: Names of the error models, simplest first (the order in which ties are broken).
ERROR_MODELS = ("relative", "absolute", "smooth", "mixture", "row")
#: Degree of the smooth model's polynomial in ``log f``.
SMOOTH_DEGREE = 2
_LOG_PI = np.log(np.pi)
_LO, _HI = np.log(1e-9), np.log(10.0)  # box of a log level about its scale
_SHAPE = 30.0  # box of the smooth model's shape coefficients


def complex_normal_loglik(e2: np.ndarray, log_var: np.ndarray) -> np.ndarray:
    """``log p = −log π − log σ² − |e|²/σ²`` of circular complex Gaussian residuals.

    ``e2 = |e|²`` and ``log_var = log σ²`` broadcast together; elementwise result.
    """
    with np.errstate(over="ignore"):
        return -_LOG_PI - log_var - e2 * np.exp(-log_var)


class ErrorModel:
    """A family ``log σ²_ij(f; η)`` (see the module docstring).

    Parameters
    ----------
    A : ndarray, shape (n_freq, n, n)
        ``|H|`` of the data (receptance), > 0.
    freqs : ndarray, shape (n_freq,)
        Lines (Hz).

    Attributes
    ----------
    name : str
    k : int
        Number of noise parameters.
    lo, hi : ndarray, shape (k,)
        The prior's box.
    """

    name = ""

    def __init__(self, A: np.ndarray, freqs: np.ndarray) -> None:
        self.A = A
        self.logA2 = np.log(A**2)
        self.F, self.n = A.shape[0], A.shape[-1]
        self.iu = np.triu_indices(self.n)
        pair = np.zeros((self.n, self.n), dtype=int)
        pair[self.iu] = np.arange(self.iu[0].size)
        pair[self.iu[1], self.iu[0]] = np.arange(self.iu[0].size)
        self.pair = pair  # (n, n): upper-triangle index of each element
        top = np.maximum(A.max(axis=0), A.max(axis=0).T)
        self.top_pair = np.log(top[self.iu])  # (T,)
        self.top_row = np.log(A.max(axis=(0, 2)))  # (n,)
        lf = np.log(np.asarray(freqs, dtype=float))
        self.x = 2.0 * (lf - lf[0]) / (lf[-1] - lf[0]) - 1.0

    @property
    def k(self) -> int:
        """Number of noise parameters."""
        return int(self.lo.size)

    def log_var(self, eta: np.ndarray) -> np.ndarray:
        """``log σ²`` of every element and line: ``eta (..., k)`` → ``(..., n_freq, n, n)``."""
        raise NotImplementedError

    def jac(self, eta: np.ndarray) -> np.ndarray:
        """``∂ log σ² / ∂η`` at one ``eta (k,)``: shape (n_freq, n, n, k)."""
        raise NotImplementedError

    def start(self, e2: np.ndarray) -> np.ndarray:
        """A starting ``η`` from squared residuals ``e2`` (n_freq, n, n)."""
        raise NotImplementedError

    def inside(self, eta: np.ndarray) -> np.ndarray:
        """Boolean ``(...)``: ``eta (..., k)`` inside the prior's box."""
        return np.all((eta >= self.lo) & (eta <= self.hi), axis=-1)

    def sigma(self, eta: np.ndarray) -> np.ndarray:
        """``σ`` of every element and line (absolute, receptance units)."""
        return np.exp(0.5 * self.log_var(eta))


class Relative(ErrorModel):
    """``σ_ij = s·|H_ij|``; ``η = (log s,)``."""

    name = "relative"

    def __init__(self, A, freqs) -> None:
        super().__init__(A, freqs)
        self.lo, self.hi = np.array([_LO]), np.array([_HI])

    def log_var(self, eta):
        """See :meth:`ErrorModel.log_var`."""
        eta = np.asarray(eta)
        return 2.0 * eta[..., 0, None, None, None] + self.logA2

    def jac(self, eta):
        """See :meth:`ErrorModel.jac`."""
        return np.full((self.F, self.n, self.n, 1), 2.0)

    def start(self, e2):
        """See :meth:`ErrorModel.start`."""
        return np.array([0.5 * np.log(np.mean(e2 / self.A**2))])


class Absolute(ErrorModel):
    """``σ_ij = a_ij`` constant in frequency, pair-shared; ``η = log a`` (upper triangle)."""

    name = "absolute"

    def __init__(self, A, freqs) -> None:
        super().__init__(A, freqs)
        self.lo, self.hi = self.top_pair + _LO, self.top_pair + _HI

    def log_var(self, eta):
        """See :meth:`ErrorModel.log_var`."""
        eta = np.asarray(eta)
        lv = 2.0 * eta[..., self.pair]  # (..., n, n)
        return np.broadcast_to(lv[..., None, :, :], (*eta.shape[:-1], self.F, self.n, self.n))

    def jac(self, eta):
        """See :meth:`ErrorModel.jac`."""
        J = np.zeros((self.n, self.n, self.k))
        J[np.arange(self.n)[:, None], np.arange(self.n)[None, :], self.pair] = 2.0
        return np.broadcast_to(J, (self.F, *J.shape))

    def start(self, e2):
        """See :meth:`ErrorModel.start`."""
        m = e2.mean(axis=0)
        m = 0.5 * (m + m.T)
        return 0.5 * np.log(m[self.iu])


class Smooth(ErrorModel):
    """``log σ_ij(f) = Σ_p b_ip P_p(x(f))`` per output channel ``i``; ``η = b`` (n, degree+1)."""

    name = "smooth"

    def __init__(self, A, freqs, degree: int = SMOOTH_DEGREE) -> None:
        super().__init__(A, freqs)
        self.P = np.polynomial.legendre.legvander(self.x, degree)  # (F, p)
        p = degree + 1
        lo = np.full((self.n, p), -_SHAPE)
        hi = np.full((self.n, p), _SHAPE)
        lo[:, 0], hi[:, 0] = self.top_row + _LO, self.top_row + _HI
        self.lo, self.hi = lo.ravel(), hi.ravel()
        self.p = p

    def log_var(self, eta):
        """See :meth:`ErrorModel.log_var`."""
        eta = np.asarray(eta)
        b = eta.reshape(*eta.shape[:-1], self.n, self.p)
        lv = 2.0 * np.einsum("fp,...ip->...fi", self.P, b)  # (..., F, n)
        return np.broadcast_to(lv[..., None], (*lv.shape, self.n))

    def jac(self, eta):
        """See :meth:`ErrorModel.jac`."""
        J = np.zeros((self.F, self.n, self.n, self.n, self.p))
        for i in range(self.n):  # over channels, not lines
            J[:, i, :, i, :] = 2.0 * self.P[:, None, :]
        return J.reshape(self.F, self.n, self.n, self.n * self.p)

    def start(self, e2):
        """See :meth:`ErrorModel.start`."""
        y = np.log(e2.mean(axis=2))  # (F, n): log of each channel's mean |e|²
        coef, *_ = np.linalg.lstsq(self.P, 0.5 * y, rcond=None)  # (p, n)
        return coef.T.ravel()


class Mixture(Smooth):
    """``σ²_ij(f) = σ_i(f)² + r²|H_ij|²``: the smooth level plus a relative part.

    ``η = (b (n, degree+1) as :class:`Smooth`, log r)``.
    """

    name = "mixture"

    def __init__(self, A, freqs, degree: int = SMOOTH_DEGREE) -> None:
        super().__init__(A, freqs, degree)
        self.lo, self.hi = np.append(self.lo, _LO), np.append(self.hi, _HI)

    def log_var(self, eta):
        """See :meth:`ErrorModel.log_var`."""
        eta = np.asarray(eta)
        smooth = Smooth.log_var(self, eta[..., :-1])
        rel = 2.0 * eta[..., -1, None, None, None] + self.logA2
        return np.logaddexp(smooth, rel)

    def jac(self, eta):
        """See :meth:`ErrorModel.jac`."""
        share = np.exp(Smooth.log_var(self, eta[:-1]) - self.log_var(eta))  # smooth part's
        J = np.empty((self.F, self.n, self.n, self.k))
        J[..., :-1] = Smooth.jac(self, eta[:-1]) * share[..., None]
        J[..., -1] = 2.0 * (1.0 - share)
        return J

    def start(self, e2):
        """See :meth:`ErrorModel.start`."""
        b = Smooth.start(self, e2)
        b[:: self.p] -= 0.5 * np.log(2.0)
        return np.append(b, Relative.start(self, e2)[0] - 0.5 * np.log(2.0))


class Row(Smooth):
    """``σ²_ij(f) = σ_i(f)² + r_i² D_i(f)``, ``D_i = mean_l |Δf ∂H_il/∂f|²`` (module docstring).

    ``η = (b (n, degree+1) as :class:`Smooth`, log r (n,))``; the box of ``log r_i`` is
    that of a relative level. ``H``: the data's complex receptance (n_freq, n, n),
    differentiated along the lines (``numpy.gradient``); default ``A`` (the slope of
    ``|H|``, which vanishes at a peak: pass ``H``).
    """

    name = "row"

    def __init__(self, A, freqs, degree: int = SMOOTH_DEGREE, H: np.ndarray | None = None) -> None:
        super().__init__(A, freqs, degree)
        f = np.asarray(freqs, dtype=float)
        slope = np.gradient(A if H is None else H, f, axis=0) * np.min(np.diff(f))
        D = np.mean(np.abs(slope) ** 2, axis=2)  # (F, n): each row's slope power
        self.logP = np.log(np.maximum(D, np.finfo(float).tiny))
        self.lo = np.append(self.lo, np.full(self.n, _LO))
        self.hi = np.append(self.hi, np.full(self.n, _HI))

    def _rel(self, eta):
        lr = eta[..., -self.n :]  # (..., n)
        return 2.0 * lr[..., None, :, None] + self.logP[:, :, None]  # (..., F, n, 1)

    def log_var(self, eta):
        """See :meth:`ErrorModel.log_var`."""
        eta = np.asarray(eta)
        smooth = Smooth.log_var(self, eta[..., : -self.n])
        return np.logaddexp(smooth, self._rel(eta))

    def jac(self, eta):
        """See :meth:`ErrorModel.jac`."""
        eta = np.asarray(eta)
        m = self.n * self.p
        share = np.exp(Smooth.log_var(self, eta[:m]) - self.log_var(eta))
        J = np.zeros((self.F, self.n, self.n, self.k))
        J[..., :m] = Smooth.jac(self, eta[:m]) * share[..., None]
        for i in range(self.n):  # over rows, not lines
            J[:, i, :, m + i] = 2.0 * (1.0 - share[:, i, :])
        return J

    def start(self, e2):
        """See :meth:`ErrorModel.start`."""
        b = Smooth.start(self, e2)
        b[:: self.p] -= 0.5 * np.log(2.0)
        r = 0.5 * np.log(np.mean(e2.mean(axis=2) / np.exp(self.logP), axis=0)) - 0.5 * np.log(2.0)
        return np.append(b, r)


_CLASSES = {c.name: c for c in (Relative, Absolute, Mixture, Smooth, Row)}


def make(name: str, A: np.ndarray, freqs: np.ndarray, H: np.ndarray | None = None) -> ErrorModel:
    """The error model ``name`` (one of :data:`ERROR_MODELS`) on data ``|H| = A``.

    ``H``: the complex data, read by the ``"row"`` model only.
    """
    if name == "row":
        return Row(A, freqs, H=H)
    return _CLASSES[name](A, freqs)


def fit_eta(model: ErrorModel, e2: np.ndarray, eta0: np.ndarray | None = None) -> np.ndarray:
    """Maximum-likelihood ``η`` inside the prior's box, given squared residuals ``e2``.

    Minimises ``Σ [log σ² + e2/σ²]`` over all elements and lines (L-BFGS-B with the
    analytic gradient) from ``eta0`` (default :meth:`ErrorModel.start`).
    """
    from scipy.optimize import minimize

    x0 = model.start(e2) if eta0 is None else np.asarray(eta0, dtype=float)
    x0 = np.clip(np.nan_to_num(x0, nan=0.0), model.lo, model.hi)
    n_obs = e2.size

    def obj(eta):
        lv = model.log_var(eta)
        with np.errstate(over="ignore"):
            q = e2 * np.exp(-lv)
        g = np.tensordot(1.0 - q, model.jac(eta), axes=3)
        return float(np.sum(lv + q)) / n_obs, g / n_obs

    res = minimize(
        obj, x0, jac=True, method="L-BFGS-B", bounds=list(zip(model.lo, model.hi, strict=True))
    )
    return np.clip(res.x, model.lo, model.hi)


def fisher(model: ErrorModel, eta: np.ndarray) -> np.ndarray:
    """Expected information of ``η``: ``Σ_obs g gᵀ`` with ``g = ∂ log σ²/∂η`` (k, k).

    For a circular complex Gaussian of variance ``σ²(η)``, ``E[−∂² log p] = g gᵀ`` per
    complex observation; the mean parameters ``θ`` and ``η`` are orthogonal.
    """
    J = model.jac(eta).reshape(-1, model.k)
    return J.T @ J

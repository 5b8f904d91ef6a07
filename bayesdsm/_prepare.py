"""One preparation step for a measured FRF matrix, shared by every entry point.

:func:`prepare` checks ``H``, ``freqs``, ``kind`` and ``noise``, converts the data and
its noise to receptance, checks that there are enough lines for the model fitted and
(where the caller inverts ``H``) that no line is singular, and returns a
:class:`Measurement`. :func:`bayesdsm.dsm`, :func:`bayesdsm.identify`,
:func:`bayesdsm.criticize`, :func:`bayesdsm.diagnose` and :func:`bayesdsm.advise_dofs`
call it first, so that they reject the same bad input with the same message, before
any work. Every check raises ``ValueError`` or ``TypeError`` naming the argument and
what was received.

``H`` may be an :class:`bayesdsm.io.FRFData`: ``freqs``, ``kind`` and the point ids come
from it; or an H1 :class:`bayesdsm.testsim.FRFEstimate`: ``freqs``, ``kind`` and its error
statistics (the row covariance, thinned lines, the Hann bias kernel) come from it.
``dsm``, ``diagnose`` and ``advise_dofs`` take ``freqs`` as optional for that;
``identify`` and ``criticize`` pass their arguments through unchanged, so they accept
``identify(data, None)`` now (``freqs`` becomes optional in their signatures with the
new posterior engine).

Scale: the returned :class:`Measurement` carries the power-of-two exponents of
``max |H_receptance|`` and ``max ω`` (:meth:`Measurement.scaled`), so that callers can
invert and regress on exactly rescaled data and results do not depend on units; scales
whose ``ω²`` or inverse cannot be represented are refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _validate as v
from ._convention import warn_convention
from ._linalg import ldexp
from .types import basis

__all__ = ["Measurement", "prepare", "min_lines", "damping_count", "MAX_EXP"]

#: Largest ``|e|`` of a receptance whose magnitudes reach ``2^e`` (2^1000 ≈ 1e301): its
#: inverse, and ``K``, ``M``, ``C`` derived from it, must stay inside float64's range
#: (2^±1022) with room for the matrix's condition number.
MAX_EXP = 1000


@dataclass(frozen=True, eq=False)
class Measurement:
    """A validated FRF matrix, its receptance and its noise (see :func:`prepare`).

    Attributes
    ----------
    H : ndarray, shape (n_freq, n_out, n_in), complex128
        The measured FRF in the units of ``kind``, as given (validated, not copied when
        already complex128).
    receptance : ndarray, shape (n_freq, n_out, n_in), complex128
        ``H / (jω)^p`` in m/N (``H`` itself for ``kind="receptance"``).
    freqs : ndarray, shape (n_freq,)
        Lines in Hz, strictly increasing, > 0.
    omega : ndarray, shape (n_freq,)
        ``2π·freqs`` in rad/s.
    kind : {"receptance", "mobility", "accelerance"}
        Units of ``H``.
    power : int
        ``p`` of ``H = (jω)^p · H_receptance``: 0, 1 or 2.
    noise_std : ndarray, shape (n_freq, n_out, n_in), or None
        Absolute complex standard deviation of each element of the receptance (m/N):
        the given standard deviations divided by ``ω^p``. ``None`` when ``noise=None``
        (unknown; the entry point estimates or samples it).
    noise_level : float or None
        The relative level ``r`` when ``noise`` was a float (then
        ``noise_std = r·|H| / ω^p = r·|H_receptance|``), else ``None``.
    h_exp : int
        Exponent ``e`` of the power of two ``2^e`` nearest above ``max |H_receptance|``:
        ``H_receptance · 2^−e`` has magnitudes ≤ 1 and is exact (a power-of-two scaling),
        the form the callers invert and regress, so that results do not depend on the
        units of ``H``.
    f_exp : int
        The same exponent for ``max ω``.
    dofs : tuple or None
        Point ids (``Dof``) of the rows when ``H`` was an :class:`bayesdsm.io.FRFData`
        (rows equal columns for a square matrix), else ``None``.
    row_cov : ndarray, shape (n_freq, n_out, n_in, n_out, n_in), complex, or None
        When ``H`` was an H1 :class:`bayesdsm.testsim.FRFEstimate`: the covariance of
        the receptance errors of all elements (rows correlated),
        ``estimate_likelihood.error_covariance(est) / ω^{2p}``
        on the kept lines (``noise_std`` is the square root of its diagonal). With
        ``prepare(..., coherence=True)`` and an ``FRFData`` carrying coherence: the
        diagonal covariance of :func:`bayesdsm._coherence_noise.coherence_variance`.
    row_dof : float or None
        With an estimate: ``n_eff − n_in``, the complex degrees of freedom of its noise
        spectrum (the matrix-t likelihood's ``ν``).
    kernel : (ndarray, ndarray, float), LineCorrelation or None
        With an estimate of the Hann window: offsets (Hz) and weights of its power kernel
        (:func:`bayesdsm.posterior.estimate_likelihood.window_kernel`), the window's bias;
        of an exponential response window (impact): the lines' correlation
        (:func:`bayesdsm.posterior.estimate_likelihood.bias_kernel`).
    line_step : int
        With an estimate: every ``line_step``-th of its lines is kept (1 otherwise), so
        that the kept lines' errors are nearly uncorrelated
        (:func:`bayesdsm.posterior.estimate_likelihood.line_step`).
    cov_source : str
        Where ``row_cov`` came from (``""`` without one): an ``FRFEstimate``, or an
        ``FRFData``'s coherence (diagonal, uncorrelated references of equal spectra
        assumed: :mod:`bayesdsm._coherence_noise`).
    """

    H: np.ndarray
    receptance: np.ndarray
    freqs: np.ndarray
    omega: np.ndarray
    kind: str
    power: int
    noise_std: np.ndarray | None
    noise_level: float | None
    h_exp: int = 0
    f_exp: int = 0
    dofs: tuple | None = None
    row_cov: np.ndarray | None = None
    row_dof: float | None = None
    kernel: object = None  # (nu, weights, T), LineCorrelation or None
    line_step: int = 1
    cov_source: str = ""

    def scaled(self) -> tuple[np.ndarray, np.ndarray]:
        """``(H_receptance · 2^−h_exp, ω · 2^−f_exp)``: exact, magnitudes ≤ 1."""
        return ldexp(self.receptance, -self.h_exp), ldexp(self.omega, -self.f_exp)

    @property
    def n_freq(self) -> int:
        """Number of lines."""
        return int(self.freqs.size)

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(n_freq, n_out, n_in)``."""
        return self.H.shape

    def noise_template(self) -> np.ndarray:
        """The noise's standard deviations, or ``|H_receptance|`` when they are unknown.

        ``|H_receptance|`` is the shape of a relative noise ``s·|H|`` of unknown level
        ``s``, the reading of ``noise=None`` by :func:`bayesdsm.identify`.

        Raises
        ------
        ValueError
            If the noise is unknown and ``H`` has exactly zero elements (a relative
            noise there would have zero variance).
        """
        if self.noise_std is not None:
            return self.noise_std
        if np.any(self.receptance == 0):
            raise ValueError("H has exactly zero elements: pass noise explicitly (an array)")
        return np.abs(self.receptance)

    def describe_noise(self) -> str:
        """One line saying how the noise was given (for provenance attributes)."""
        if self.row_cov is not None:
            step = f", every {self.line_step}th line" if self.line_step > 1 else ""
            return (
                f"{self.cov_source} times noise_scale^2"
                f"{step}{_KERNEL_NAME.get(type(self.kernel).__name__, '')}"
            )
        if self.noise_std is None:
            return "estimated: std = noise_scale * |H|"
        if self.noise_level is not None:
            return f"relative: std = {self.noise_level!r} * |H|"
        return "absolute standard deviations (array)"


def damping_count(model: str, order: int | None) -> int:
    """Number ``P`` of damping coefficients per element of a (validated) damping model.

    ``viscous`` and ``structural`` 1, ``viscous+structural`` 2, ``poly`` ``order + 1``.
    """
    return int(basis(np.ones(1), model, order).shape[1])


def min_lines(n_damping: int) -> int:
    """Fewest lines a model with ``n_damping`` damping coefficients per element needs.

    ``n_damping + 2``: the number of real coefficients of one element of
    ``S(ω) = K − ω²M + jL(ω)`` (``K``, ``M`` and the ``P`` coefficients of ``L``). With
    that many lines both per-element regressions of the seed's pipeline keep residual
    degrees of freedom, ``n_freq − P ≥ 2`` for ``Imag S`` on the damping basis (Eq. 4)
    and ``n_freq − 2 ≥ P ≥ 1`` for ``Real S`` on ``1, −ω²`` (Eq. 14), so that the
    residual variance behind ``DSMResult.coef_cov`` and a likelihood's noise level are
    estimable rather than fitted to zero.
    """
    return int(n_damping) + 2


def _exp2(x: np.ndarray) -> int:
    """``e`` with ``max|x| ≤ 2^e`` (0 for an all-zero ``x``)."""
    top = float(np.max(np.abs(x)))
    return int(np.frexp(top)[1]) if top > 0 else 0


_KERNEL_NAME = {"tuple": ", Hann bias kernel", "LineCorrelation": ", lines correlated (impact)"}


def _from_estimate(est, freqs: object, kind: object, noise: object) -> tuple:
    """``H, freqs, kind, row_cov, kernel, step`` of an H1 :class:`~bayesdsm.testsim.FRFEstimate`.

    Kind: the estimate's unless another is given (the default ``"receptance"`` counts as
    not given). Every ``step``-th line is kept; ``row_cov`` in the units of ``kind``.
    """
    from .posterior.estimate_likelihood import bias_kernel, error_covariance, line_step

    if est.method != "H1":
        raise ValueError(
            f"H: an FRFEstimate of method {est.method!r}: identify uses the H1 error "
            "statistics only; estimate with method='H1'"
        )
    if freqs is not None and not np.array_equal(np.asarray(freqs), est.freqs):
        raise ValueError("freqs must be None (or FRFEstimate.freqs) when H is an FRFEstimate")
    if noise is not None:
        raise ValueError(
            f"noise must be None when H is an FRFEstimate (its error covariance comes from "
            f"the estimate, with a sampled scale); received {noise!r}"
        )
    kind = est.kind if kind in (None, "receptance") else kind
    step = line_step(est)
    sub = est.select(slice(None, None, step))
    dof = float(est.n_effective - est.H.shape[2])  # complex dof of the noise spectrum
    return sub.H, sub.freqs, kind, (error_covariance(sub), dof), bias_kernel(est), step


def _has_coherence(data) -> bool:
    """An FRFData whose coherence applies to every element (none filled by reciprocity)."""
    from .io.records import FRFData

    return isinstance(data, FRFData) and data.coherence is not None and not data.reciprocal.any()


def _coherence_cov(data) -> np.ndarray:
    """Diagonal ``row_cov`` (n_freq, n_out, n_in, n_out, n_in) of an FRFData's coherence."""
    from ._coherence_noise import coherence_variance

    var = coherence_variance(data.H, data.coherence, data.n_averages or 1)
    n_f, n_o, n_i = var.shape
    cov = np.zeros((n_f, n_o * n_i, n_o * n_i), dtype=complex)
    idx = np.arange(n_o * n_i)
    cov[:, idx, idx] = var.reshape(n_f, -1)
    return cov.reshape(n_f, n_o, n_i, n_o, n_i)


def _unpack(H: object, freqs: object, kind: object, square: bool) -> tuple:
    """``H, freqs, kind, dofs`` from an :class:`bayesdsm.io.FRFData` or as given."""
    from .io.records import FRFData

    if not isinstance(H, FRFData):
        if freqs is None:
            raise TypeError("freqs must be given (1-D, Hz) unless H is an FRFData; received None")
        return H, freqs, kind, None
    data = H
    if freqs is not None and not np.array_equal(np.asarray(freqs), data.freqs):
        raise ValueError("freqs must be None (or FRFData.freqs) when H is an FRFData")
    if kind not in ("receptance", data.kind):
        raise ValueError(
            f"kind={kind!r} disagrees with FRFData.kind={data.kind!r}; convert with "
            f"FRFData.to({kind!r}) or leave kind at its default"
        )
    rows, cols = tuple(data.rows), tuple(data.cols)
    if square and rows != cols:
        shape = "a row" if len(rows) == 1 else "a column" if len(cols) == 1 else "a block"
        raise ValueError(
            f"H must be a square FRF matrix with the same points as rows and columns; the "
            f"FRFData is {shape} ({len(rows)} x {len(cols)}: rows "
            f"{', '.join(map(str, rows))}; cols {', '.join(map(str, cols))}). Assemble it "
            f"with rows == cols (io.assemble(records, points, points, reciprocity=...))"
        )
    return data.H, data.freqs, data.kind, rows


def prepare(
    H: object,
    freqs: object = None,
    *,
    kind: object = "receptance",
    noise: object = None,
    n_damping: int | None = 1,
    square: bool = True,
    nonsingular: bool = True,
    coherence: bool = False,
) -> Measurement:
    """Validate a measured FRF matrix and its noise; convert both to receptance.

    Parameters
    ----------
    H : array_like, shape (n_freq, n_out, n_in), complex, or FRFData
        Measured FRF, ``H[k, i, j]`` the response at dof ``i`` to a unit force at dof
        ``j`` on line ``k``, convention ``exp(+jωt)``. An :class:`bayesdsm.io.FRFData`
        gives ``H``, ``freqs``, ``kind`` and the point ids; a square matrix is then
        one with the same points as rows and columns. An H1
        :class:`bayesdsm.testsim.FRFEstimate` gives ``H``, ``freqs``, ``kind`` (its own
        unless another is given; the default ``"receptance"`` counts as not given) and
        its error statistics: every ``line_step``-th line is kept, with the row
        covariance (``row_cov``, receptance) and, for the Hann window, the bias kernel;
        ``noise`` must then be ``None`` (``noise_std`` is the covariance's diagonal).
        Another ``method`` raises ``ValueError`` naming it.
    freqs : array_like, shape (n_freq,), or None
        Lines in Hz, strictly increasing, > 0. ``None`` (only) with an ``FRFData``.
    kind : {"receptance", "mobility", "accelerance"}
        Units of ``H``: m/N, (m/s)/N, (m/s²)/N; ``H_receptance = H / (jω)^p``, p = 0, 1, 2.
        With an ``FRFData``: its kind (the default ``"receptance"`` or the same kind).
    noise : None, float or array_like
        ``None``: unknown. A float ``r``: complex noise of standard deviation ``r·|H|``
        on every line and element (real and imaginary parts each ``r·|H|/√2``). An
        array broadcastable to ``H``: absolute standard deviations in the units of
        ``kind``. Converted to receptance by dividing by ``ω^p``.
    n_damping : int or None
        Damping coefficients per element of the richest model the caller fits
        (:func:`damping_count`); at least :func:`min_lines` ``(n_damping)`` lines are
        required. ``None``: no model is fitted, no line count is required.
    square : bool
        Require ``n_out == n_in``.
    nonsingular : bool
        Reject a receptance that is singular on some line (for callers that invert it).
        Then (square matrices) the sign and unit test of :mod:`bayesdsm._convention`
        runs too and warns when the data look conjugated or of another kind.
    coherence : bool
        With an ``FRFData`` that carries ``coherence`` (and no element filled by
        reciprocity) and ``noise=None``: its H1 error variances
        (:func:`bayesdsm._coherence_noise.coherence_variance`, ``n_averages`` or 1)
        become ``row_cov`` (diagonal), as an estimate's covariance does.

    Returns
    -------
    Measurement

    Raises
    ------
    TypeError
        ``H`` not a complex array, ``freqs`` not real, ``kind`` or ``noise`` of a wrong
        type.
    ValueError
        ``H`` not 3-D, empty, not square (where required) or not finite; ``freqs`` not
        1-D, not finite, not > 0, not strictly increasing or not one per line; an
        unknown ``kind``; ``noise`` not finite and > 0 or not broadcastable to ``H``;
        fewer lines than :func:`min_lines`; a singular line (where rejected); ``freqs``
        whose ``ω²`` (or ``H`` whose receptance or inverse) is not representable in
        floating point.

    Warns
    -----
    ConventionWarning
        Where ``nonsingular`` and square: the data fail the passivity or light-damping
        vote of :func:`bayesdsm._convention.convention`.
    """
    from .testsim import FRFEstimate

    cov, dof, kernel, step, source = None, None, None, 1, ""
    if isinstance(H, FRFEstimate):
        H, freqs, kind, (cov, dof), kernel, step = _from_estimate(H, freqs, kind, noise)
        dofs, source = None, "FRFEstimate: its H1 row covariance"
    else:
        if coherence and noise is None and _has_coherence(H):
            cov, dof = _coherence_cov(H), float(H.n_averages or 1)
            source = "FRFData: H1 variances from its coherence and averages"
        H, freqs, kind, dofs = _unpack(H, freqs, kind, square)
    Hm = v.frf(H, square=square)
    f = v.freqs(freqs, Hm.shape[0])
    kind = v.choice("kind", kind, v.KINDS)
    p = v.KIND_POWER[kind]
    sd = v.noise_spec(noise, Hm)
    level = float(noise) if sd is not None and np.ndim(noise) == 0 else None
    if n_damping is not None and f.size < min_lines(n_damping):
        need = min_lines(n_damping)
        raise ValueError(
            f"freqs has {f.size} line(s): too few; a model with {n_damping} damping "
            f"coefficient(s) per element and K, M needs at least {need}"
        )
    w = v.omega(f)
    tiny = np.finfo(float).tiny
    with np.errstate(over="ignore", under="ignore"):
        representable = bool(np.isfinite(w[-1] ** 2) and w[0] ** 2 >= tiny)
    if not representable:
        raise ValueError(
            f"freqs spans {f[0]:.3g} to {f[-1]:.3g} Hz: ω² is not representable in "
            f"floating point; give freqs in Hz (rescale the data)"
        )
    Hr = v.to_receptance(Hm, f, kind)
    e = _exp2(Hr)
    if not np.all(np.isfinite(Hr)) or abs(e) > MAX_EXP:
        raise ValueError(
            f"H as receptance has magnitudes up to 2^{e} (limit 2^±{MAX_EXP}): its inverse "
            f"is not representable in floating point; rescale H (other units)"
        )
    if nonsingular:
        v.nonsingular(ldexp(Hr, -e), f)
    if cov is not None:  # the same (jω)^-p on every element of a line
        sd = np.sqrt(np.einsum("kojoj->koj", cov).real)
        cov = cov / (w ** (2 * p))[:, None, None, None, None]
    if sd is not None:
        sd = sd / (w**p)[:, None, None]
    if nonsingular and Hr.shape[1] == Hr.shape[2]:
        Sn = np.linalg.inv(ldexp(Hr, -e))
        warn_convention(Sn, None if sd is None else ldexp(sd, -e), kind, stacklevel=4)
    return Measurement(
        H=Hm,
        receptance=Hr,
        freqs=f,
        omega=w,
        kind=kind,
        power=p,
        noise_std=sd,
        noise_level=level,
        h_exp=e,
        f_exp=_exp2(w),
        dofs=dofs,
        row_cov=cov,
        row_dof=dof,
        kernel=kernel,
        line_step=step,
        cov_source=source,
    )

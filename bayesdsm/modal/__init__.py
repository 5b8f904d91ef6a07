"""Modal models of measured rows, columns and matrices.

Fit shared poles and real residues to what a test measured (:func:`fit_modes`, started
at :func:`peaks`), mass-normalise a row or column at its driving point
(:func:`mass_normalise`), synthesise any element of the result (:func:`synthesise`),
predict a second test of the structure with what differs between the tests
(:func:`predict_column`, with its analytic Jacobian), and the Hann-window leakage bias of
a random test's poles (:func:`hanning_table`). The state-space pole–residue
decomposition of ``M s² + C s + K (+ jD)`` (:func:`pole_residue`) is the one every part
of the package uses; :func:`conventional_damping` is the seed's Eq. 13 damping matrix
from modal parameters, the baseline a test engineer would use.

Conventions
-----------
- ``exp(+jωt)``; frequencies in Hz; ``kind`` is ``"receptance"`` (m/N), ``"mobility"``
  or ``"accelerance"``, the model of a kind being ``(jω)^p`` times the receptance
  (p = 0, 1, 2).
- Data of a row or column are ``(n_freq, n_points)`` (a row ``H(i, j)`` of fixed
  response point ``i`` over the excitation points ``j``, or a column over the response
  points); ``(n_freq, n_out, n_in)`` arrays (a matrix, or a row ``(n_freq, 1, n)``) are
  accepted by the fit, and its residues take their shape.
- Real (classically damped) modes: ``H_ij = Σ_r ψ_r(i, j) / (Ω_r² − ω² + 2jζ_rΩ_rω)``
  with real residues ``ψ`` in 1/kg, and ``ψ_r(i, j) = φ_r(i) φ_r(j)`` for mass-normalised
  shapes ``φ``. In pole–residue form a mode is ``A_r/(jω − λ_r) + c.c.`` with
  ``λ_r = −ζ_rΩ_r + jΩ_r√(1 − ζ_r²)`` and ``A_r = ψ_r / (2j Im λ_r)`` (:class:`ModalFit`).

Limits: residues are real (a delay or a gain error with a phase is not absorbed by them);
:func:`local_poles` and the Levy equation behind it take accelerance.
"""

from .conventional import conventional_damping, conventional_from_frf
from .crosstest import CROSSTEST_PARAMS, NEUTRAL, fit_column, predict_column, predict_column_jac
from .decomposition import PoleResidue, pole_residue
from .fit import fit_modes, peaks
from .model import ModalFit, ModalModel
from .normalise import mass_normalise
from .poles import local_poles, pair_modes, parabolic_peaks
from .synthesis import modal_terms, synthesise
from .window_bias import hanning_bias, hanning_kernel, hanning_table

__all__ = [
    "ModalFit",
    "ModalModel",
    "peaks",
    "fit_modes",
    "mass_normalise",
    "modal_terms",
    "synthesise",
    "local_poles",
    "pair_modes",
    "parabolic_peaks",
    "CROSSTEST_PARAMS",
    "NEUTRAL",
    "predict_column",
    "predict_column_jac",
    "fit_column",
    "hanning_kernel",
    "hanning_bias",
    "hanning_table",
    "PoleResidue",
    "pole_residue",
    "conventional_damping",
    "conventional_from_frf",
]

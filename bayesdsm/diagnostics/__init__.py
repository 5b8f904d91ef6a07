"""Singular-value diagnostics of a measured FRF matrix before DSM identification.

The seed (Ozgen & Kim) shows that the inversion ``S = H⁻¹`` is dominated by the weakest
singular values of ``H``; where they sink into the noise, ``L(ω) = Imag S`` is noise.
:func:`diagnose` reports the singular values of ``H`` and of ``S``, a noise floor, and
flags what a test engineer should look at before identifying damping.

Modules: :mod:`~bayesdsm.diagnostics.types` (:class:`Flag`, :class:`Diagnosis`),
:mod:`~bayesdsm.diagnostics.noise_estimate` (:func:`estimate_noise`, the noise floor),
:mod:`~bayesdsm.diagnostics.detectors` (one function per flag kind) and
:mod:`~bayesdsm.diagnostics.diagnose` (the driver). The plot is
:func:`bayesdsm.plotting.plot_diagnosis`.
"""

from .detectors import limiting_frequency
from .diagnose import diagnose
from .noise_estimate import (
    MIN_LINES_FOR_NOISE,
    NoiseEstimate,
    estimate_noise,
    floor_from_var,
    noise_floor,
    receptance_noise,
)
from .types import FLAG_KINDS, Diagnosis, Flag, describe_noise

__all__ = [
    "Diagnosis",
    "Flag",
    "FLAG_KINDS",
    "NoiseEstimate",
    "MIN_LINES_FOR_NOISE",
    "diagnose",
    "estimate_noise",
    "receptance_noise",
    "noise_floor",
    "floor_from_var",
    "limiting_frequency",
    "describe_noise",
]

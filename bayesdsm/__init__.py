"""bayesdsm: damping-matrix identification from measured FRF matrices, with uncertainty.

Convention: ``exp(+jωt)``, receptance ``H(ω) = (K − ω²M + jωC + jD)⁻¹``, so that
``L(ω) = Imag H⁻¹`` is positive semidefinite for a passive structure. ``H`` has shape
``(n_freq, n_out, n_in)``; frequencies are in Hz.
"""

from . import io
from . import modal as modal  # bayesdsm.modal: modal fits of measured rows and columns
from . import plotting as plotting  # matplotlib is imported lazily, inside its functions
from .advisor import Advice, Candidate, advise_dofs
from .batch import criticize_many, identify_many
from .beam import FEBeam, fe_beam
from .criticism import Critique, compare_tests, criticize
from .diagnostics import Diagnosis, Flag, diagnose
from .dsm import dsm
from .errors import (
    BayesDSMWarning,
    ConventionWarning,
    ConvergenceWarning,
    IllConditionedWarning,
    ModelInadequacyWarning,
    SamplerError,
)
from .noise import add_noise, monte_carlo, noise_std
from .posterior import Identification, Prior, identify, load
from .systems import System, chain, modal_damping, proportional_damping, seed_4dof, seed_6dof
from .testsim import FRFEstimate, estimate_frf
from .types import DSMResult, Failure, MonteCarloResult

__version__ = "0.1.0"

__all__ = [
    "dsm",
    "compare_tests",
    "estimate_frf",
    "FRFEstimate",
    "noise_std",
    "add_noise",
    "monte_carlo",
    "identify",
    "load",
    "Identification",
    "Prior",
    "identify_many",
    "criticize_many",
    "Failure",
    "diagnose",
    "Diagnosis",
    "Flag",
    "advise_dofs",
    "Advice",
    "Candidate",
    "criticize",
    "Critique",
    "System",
    "chain",
    "modal_damping",
    "proportional_damping",
    "seed_4dof",
    "seed_6dof",
    "fe_beam",
    "FEBeam",
    "DSMResult",
    "MonteCarloResult",
    "BayesDSMWarning",
    "ConventionWarning",
    "ModelInadequacyWarning",
    "ConvergenceWarning",
    "IllConditionedWarning",
    "SamplerError",
    "io",
    "modal",
    "__version__",
]

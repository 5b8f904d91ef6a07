"""bayesdsm: damping-matrix identification from measured FRF matrices, with uncertainty.

Convention: ``exp(+jωt)``, receptance ``H(ω) = (K − ω²M + jωC + jD)⁻¹``, so that
``L(ω) = Imag H⁻¹`` is positive semidefinite for a passive structure. ``H`` has shape
``(n_freq, n_out, n_in)``; frequencies are in Hz.
"""

from .criticism import Critique, criticize
from .dsm import dsm
from .errors import BayesDSMWarning, ConventionWarning, ConvergenceWarning, IllConditionedWarning
from .posterior import Identification, identify, load
from .systems import System, chain, modal_damping, proportional_damping, seed_4dof, seed_6dof
from .types import DSMResult, MonteCarloResult

__version__ = "0.1.0"

__all__ = [
    "dsm",
    "identify",
    "load",
    "Identification",
    "criticize",
    "Critique",
    "System",
    "chain",
    "modal_damping",
    "proportional_damping",
    "seed_4dof",
    "seed_6dof",
    "DSMResult",
    "MonteCarloResult",
    "BayesDSMWarning",
    "ConventionWarning",
    "ConvergenceWarning",
    "IllConditionedWarning",
    "__version__",
]

"""Time-domain test simulation: excitation, exact responses, windows, FRF estimation, leakage.

Everything follows the package convention ``exp(+jωt)`` and the array layout
``(n_blocks, n_samples, n_channels)`` for time data.
"""

from .estimate import FRFEstimate, estimate_frf
from .excitation import TIPS, burst_random, impact, pseudo_random, random
from .leakage import LeakageFRF, impulse_response, leakage_model, seed_leakage, truncated_frf
from .response import blocks, discrete_frf, periodic_response, simulate
from .windows import exponential_window_damping, window

__all__ = [
    "estimate_frf",
    "FRFEstimate",
    "impact",
    "random",
    "burst_random",
    "pseudo_random",
    "TIPS",
    "simulate",
    "periodic_response",
    "discrete_frf",
    "blocks",
    "window",
    "exponential_window_damping",
    "seed_leakage",
    "truncated_frf",
    "leakage_model",
    "impulse_response",
    "LeakageFRF",
]

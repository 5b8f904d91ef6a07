"""Test simulation: excitation, exact responses, windows, FRF estimation, leakage, effects.

Everything follows the package convention ``exp(+jωt)``; time data have the layout
``(n_blocks, n_samples, n_channels)``; FRFs ``(..., n_freq, n_out, n_in)`` with freqs in Hz.
"""

from .acquire import TESTS, acquire, true_frf
from .effects import (
    add_dynamic_stiffness,
    channel_delay,
    channel_gain,
    exponential_window,
    mass_loading,
    remove_exponential_window,
    roving_sensor_mass,
)
from .estimate import FRFEstimate, estimate_frf
from .excitation import TIPS, burst_random, impact, pseudo_random, random
from .incompleteness import add_unmeasured_mode, measured_subset, unmeasured_mode
from .leakage import LeakageFRF, impulse_response, leakage_model, seed_leakage, truncated_frf
from .response import blocks, discrete_frf, periodic_response, simulate
from .windows import exponential_window_damping, window

__all__ = [
    "acquire",
    "true_frf",
    "TESTS",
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
    "add_dynamic_stiffness",
    "add_unmeasured_mode",
    "channel_delay",
    "channel_gain",
    "exponential_window",
    "mass_loading",
    "measured_subset",
    "remove_exponential_window",
    "roving_sensor_mass",
    "unmeasured_mode",
]

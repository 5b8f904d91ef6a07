"""Test simulation: measurement effects (and, from the testsim branch, time-domain tests).

Convention: ``exp(+jωt)``; ``H`` of shape ``(..., n_freq, n_out, n_in)``; freqs in Hz.
"""

from .effects import (
    add_dynamic_stiffness,
    add_unmeasured_mode,
    channel_delay,
    channel_gain,
    exponential_window,
    mass_loading,
    measured_subset,
    remove_exponential_window,
    roving_sensor_mass,
    unmeasured_mode,
)

__all__ = [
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

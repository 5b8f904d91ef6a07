"""Bayesian identification: likelihoods, priors, emcee runner and the result type."""

from .identification import Identification, load
from .identify import identify
from .prior import Prior

__all__ = ["identify", "load", "Identification", "Prior"]

"""Bayesian identification: likelihoods, priors, emcee runner and the result type."""

from .identification import Identification, load
from .identify import identify

__all__ = ["identify", "load", "Identification"]

"""Warning and error classes of bayesdsm.

Every warning the package emits is a subclass of :class:`BayesDSMWarning`, so a user
can silence or escalate all of them with one filter. Bad input raises ``ValueError`` or
``TypeError``; a sampler that fails on valid input raises :class:`SamplerError`.
"""

__all__ = [
    "BayesDSMWarning",
    "ConvergenceWarning",
    "IllConditionedWarning",
    "ConventionWarning",
    "ModelInadequacyWarning",
    "SamplerError",
]


class BayesDSMWarning(UserWarning):
    """Base class of every warning emitted by bayesdsm."""


class ConvergenceWarning(BayesDSMWarning):
    """An MCMC run did not reach the convergence criteria (R-hat, ESS)."""


class IllConditionedWarning(BayesDSMWarning):
    """An FRF matrix is close to singular: its inverse amplifies noise strongly."""


class ConventionWarning(BayesDSMWarning):
    """The data look like they follow another sign or unit convention."""


class ModelInadequacyWarning(BayesDSMWarning):
    """The identified model does not explain the data: its estimates are not credible."""


class SamplerError(RuntimeError):
    """The posterior sampler failed on valid input; the message says why and what to do.

    Raised by :func:`bayesdsm.identify`, e.g. when the walkers run off to infinity (an
    improper posterior: the data do not bound some parameters), instead of an error
    from inside emcee.
    """

"""What :func:`~bayesdsm.criticize` returns: :class:`Finding` and :class:`Critique`."""

from __future__ import annotations

from dataclasses import dataclass, field

#: What H alone cannot tell apart; stated in every report.
LIMITS = (
    "An exponential window exp(-t/tau) on the records is exactly a passive viscous system: "
    "H_w(w) = H(jw + 1/tau) is the FRF of M, C + 2M/tau, K + C/tau + M/tau^2, so every tau "
    "explains H as well as the base model (the finding 'exponential_window' gives only the "
    "bound tau >= tau_min that a passive structure, C >= 0, allows). A known tau removes "
    "it: settings={'exponential_window_tau_s': tau}, or an FRFEstimate whose response "
    "window was exponential.",
    "A gain (or delay) common to every channel rescales M, K, C (or mimics damping); only "
    "a single channel's gain or delay is seen, through the broken reciprocity.",
    "An exciter mass attached at every dof during every measurement is M + m_a I; only a "
    "roving exciter (one column per attachment) is seen.",
    "Structural and viscous damping are told apart only by the frequency dependence of "
    "L(w) over the band: a band narrower than about an octave leaves them tied.",
    "A hidden dof whose frequency (measured dofs held fixed) lies far above the band is a "
    "quasi-static stiffness correction absorbed by K and M; it is found only in or near "
    "the band.",
)


@dataclass(frozen=True, eq=False)
class Finding:
    """One candidate explanation.

    Attributes
    ----------
    effect : str
    location : tuple of int or of Dof
        Channel of a channel effect (a point id for ``FRFData`` input), else ``()``.
    estimate : dict of str to float
        The contract's keys for the effect (MAP value), in SI units.
    interval : dict of str to (float, float)
        90 % equal-tailed posterior interval of each estimate.
    delta_elpd, delta_elpd_se : float
        ELPD of the extended model minus the base model's and its SE, over blocks of
        adjacent lines (``comparison`` says how). NaN when the comparison failed.
    gain : dict of str to float
        ``residual_ratio`` (fitted noise level extended/base), ``C_change`` and
        ``L_change`` (relative Frobenius change of ``C`` and of ``L(ω)`` over the band).
    pareto_k_max : float
        Largest PSIS Pareto k of the leave-one-block-out comparison of this model and
        the base model (above 0.7: PSIS unreliable, recomputed by K-fold).
    comparison : str
        ``"psis-loo"``, ``"k-fold"`` (exact, by refits), ``"bound"`` (PSIS unreliable but
        the in-sample gain bounds ΔELPD below the naming floor) or ``"exact"`` (the same
        predictive distribution as the base model by construction).
    reliable : bool
        The comparison is trustworthy. An unreliable finding is never ranked or named.
    note : str
        Why a comparison is unreliable or failed (empty otherwise).
    adequate : bool or None
        Whether this model passes the model check of ``identify``
        (:func:`bayesdsm.posterior.adequacy.check`); ``None`` where not checked.
    """

    effect: str
    location: tuple
    estimate: dict
    interval: dict
    delta_elpd: float
    delta_elpd_se: float
    gain: dict
    pareto_k_max: float = float("nan")
    comparison: str = "psis-loo"
    reliable: bool = True
    note: str = ""
    adequate: bool | None = None


@dataclass(frozen=True, eq=False)
class Critique:
    """Result of :func:`criticize`.

    Attributes
    ----------
    cause : str
        The named effect, or ``"none"`` when no extended model is clearly better.
    findings : list of Finding
        Every model fitted: reliable comparisons best ELPD first, then the unreliable.
    base, extended : Identification
        Posterior of the base viscous model and of the named cause's model (the base
        model again when ``cause == "none"``).
    tied : tuple of str
        Effects not clearly worse than the cause (empty when the evidence is clear).
    checks : dict
        Posterior predictive checks of the base fit (see ``criticism.checks``), the
        models not fitted (``failed_models``) and the time the comparisons took
        (``comparison_seconds``, ``kfold_seconds``).
    settings : dict
        Known test settings used.
    limits : tuple of str
        Effects that cannot be told apart from H alone.
    curves : dict
        What the plots show: ``freqs`` (Hz), ``elpd_gain`` (effect name → per-line
        ELPD of its model minus the base's, ``(n_freq,)``), ``L_data`` (diagonal of
        ``Imag H⁻¹``, ``(n_freq, n)``), ``L_base`` and ``L_extended`` (the fitted
        structures' ``L(ω)`` diagonals).
    adequacy : Adequacy or None
        The base model's check, the same as ``identify``'s
        (:class:`bayesdsm.posterior.adequacy.Adequacy`).
    """

    cause: str
    findings: list
    base: object
    extended: object
    tied: tuple = ()
    checks: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    limits: tuple = LIMITS
    curves: dict = field(default_factory=dict)
    adequacy: object = None

    def report(self) -> str:
        """Markdown report: model check, cause, findings table, checks, limits."""
        from .report import markdown

        return markdown(self)

    def save(self, directory) -> list:
        """Write ``criticism.md`` and its plots (PNG) to ``directory``; return the paths."""
        if self.checks.get("model") == "modal":  # compare_tests, criticize of a row/column
            from .modal_report import save as modal_save

            return modal_save(self, directory)
        from .report import save

        return save(self, directory)

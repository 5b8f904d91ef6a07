"""Model criticism: find what the viscous model gets wrong, name the cause, measure the gain.

One small module per effect, each a forward model ``H(ω; θ)`` of the viscous base
``(K − ω²M + jωC)⁻¹`` plus the effect's few parameters: ``structural`` (a symmetric
``D``), ``freqdep`` (``L(ω) = ωC + A₀ + ω̄(ω/ω̄)²A₂``), ``leakage`` (the impulse response
truncated at the record length ``T``), ``mass_loading`` (a roving exciter's mass at the
excited dof of each column), ``gain`` and ``delay`` (one response channel scaled or
delayed), ``unmeasured`` (a hidden dof condensed onto the measured ones), ``expwindow``
(an unknown exponential window: only a bound on τ). Leakage truncates the measured
quantity (``kind``). Then the posterior predictive checks (``checks``), the comparison
over blocks of lines and its naming rule (``compare``), exact K-fold where PSIS is
unreliable (``kfold``), the honest scoring and ``identify``'s model check of each model
(``honest``), the orchestrator (``critique``), its result (``result``), the report
(``report``) and a generator of hidden-effect test cases (``simulate``).

Limits: what H alone cannot tell apart
--------------------------------------
- An exponential window ``e^{−t/τ}`` on the records gives ``H(jω + 1/τ)``, exactly the
  FRF of ``(M, C + 2M/τ, K + C/τ + M/τ²)``: mass-proportional viscous damping. Pass
  ``settings={"exponential_window_tau_s": τ}`` and the models are evaluated at
  ``s = 1/τ + jω``, so the identified ``M, K, C`` are the structure's own.
- A gain or delay common to every channel (or every exciter) rescales ``M, K, C`` or
  passes for damping; only a single channel's gain or delay is seen, through the
  broken reciprocity of a square FRF matrix.
- An exciter attached at every dof during every measurement is ``M + m_a I``; only a
  roving exciter (one column per attachment) is seen.
- Structural and viscous damping separate only through the frequency dependence of
  ``L(ω)`` over the band; over a narrow band they tie (and the tie goes to the simpler
  model).
- A hidden dof whose clamped frequency lies far above the band acts as a quasi-static
  stiffness correction, absorbed by ``K`` and ``M``: it is found only when its frequency
  is in (or near) the band.
"""

from .critique import EFFECTS, SETTINGS, Critique, Finding, criticize
from .crosstests import CROSS_EFFECTS, compare_tests
from .simulate import SIMULATED_EFFECTS, HiddenCase, case_list, hidden_case, score

__all__ = [
    "criticize",
    "compare_tests",
    "CROSS_EFFECTS",
    "Critique",
    "Finding",
    "EFFECTS",
    "SETTINGS",
    "hidden_case",
    "HiddenCase",
    "SIMULATED_EFFECTS",
    "case_list",
    "score",
]

"""Model criticism: find what the viscous model gets wrong, name the cause, measure the gain.

One small module per effect (``structural``, ``mass_loading``, ``gain``, ...), each a
forward model ``H(ω; θ)`` of the viscous base plus the effect's few parameters; the
posterior predictive checks (``checks``), the LOO comparison and its naming rule
(``compare``), the orchestrator (``critique``), the markdown report (``report``) and a
generator of hidden-effect test cases (``simulate``).
"""

from .critique import EFFECTS, SETTINGS, Critique, Finding, criticize
from .simulate import SIMULATED_EFFECTS, HiddenCase, case_list, hidden_case, score

__all__ = ["criticize", "Critique", "Finding", "EFFECTS", "SETTINGS",
           "hidden_case", "HiddenCase", "SIMULATED_EFFECTS", "case_list", "score"]

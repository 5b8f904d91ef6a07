"""The identify chain's band and its verdict: is the main result credible, and what to do.

:func:`choose_band` picks the lines the chain fits. An explicit band (``--band``) is
used as given, and checked like any other by the model check. Without one the band is
where the dof set is valid: the lines below the limiting frequency of
:func:`bayesdsm.diagnose` (the lowest anti-resonance of the smallest singular value of
H, a pole of the reduced dynamic stiffness above which constant K and M cannot
represent the structure). Where fewer than :data:`MIN_LINES` lines lie below it, the
set is valid nowhere: every line is kept and the verdict says so.

:func:`verdict` judges the main result:

- the posterior (:func:`bayesdsm.identify`) when it was asked for: its model check
  (:attr:`bayesdsm.Identification.adequacy`), adequate or not, with the reasons;
- the deterministic DSM when the posterior was skipped: only what can be checked
  without a noise model, the net damping's sign (rule (c) of
  :mod:`bayesdsm.posterior.adequacy`) and the diagnosis's limiting frequency inside
  the band (rule (d));
- nothing when the posterior was asked for and failed (exit status 3).

It also says what to do: a band below the limiting frequency, more dofs
(``bayesdsm advise``), or the effect the criticism names.
"""

from __future__ import annotations

import numpy as np

__all__ = ["choose_band", "verdict", "MIN_LINES"]

#: Fewest lines below the limiting frequency for the default band to be used.
MIN_LINES = 8


def choose_band(
    f: np.ndarray, requested: tuple[float, float] | None, diagnosis: object, why_none: str = ""
) -> tuple[np.ndarray, dict]:
    """The lines to fit and a record of the choice.

    Parameters
    ----------
    f : ndarray, shape (n_freq,)
        The assembled lines (Hz), already cut to ``requested`` when it was given.
    requested : (float, float) or None
        The explicit band (Hz), or ``None`` for the default.
    diagnosis : Diagnosis or None
        :func:`bayesdsm.diagnose` of the assembled lines (``None``: not available).
    why_none : str
        Why ``diagnosis`` is ``None`` (e.g. ``"diagnose was skipped"``).

    Returns
    -------
    keep : ndarray of bool, shape (n_freq,)
        The lines fitted.
    record : dict
        ``hz`` (first and last line kept), ``lines``, ``source`` (``"--band"``,
        ``"limiting frequency"`` or ``"all lines"``), ``limiting_frequency`` (Hz or
        ``None``) and ``reason`` (one sentence).
    """
    keep = np.ones(f.size, dtype=bool)
    f_lim = None if diagnosis is None else diagnosis.limiting_frequency
    if requested is not None:
        source = "--band"
        reason = f"the band asked for (--band {requested[0]:g} {requested[1]:g})"
        if f_lim is not None and f_lim <= f[-1]:
            reason += (
                f"; it contains the limiting frequency {f_lim:.4g} Hz of these dofs, so the "
                f"model check will find the result inadequate"
            )
    elif diagnosis is None:
        source = "all lines"
        reason = f"all lines: {why_none or 'no diagnosis'}, so the dof set's valid band is unknown"
    elif f_lim is None:
        source = "all lines"
        reason = (
            "all lines: the diagnosis finds no limiting frequency (the dof set is valid on "
            "the whole band)"
        )
    elif np.count_nonzero(f < f_lim) >= MIN_LINES:
        source = "limiting frequency"
        keep = f < f_lim
        reason = (
            f"the lines below the limiting frequency {f_lim:.4g} Hz of these dofs (diagnose), "
            f"where constant K and M can represent the structure; --band overrides it"
        )
    else:
        source = "all lines"
        reason = (
            f"all lines: only {np.count_nonzero(f < f_lim)} lines lie below the limiting "
            f"frequency {f_lim:.4g} Hz of these dofs (at least {MIN_LINES} needed), so they are "
            f"valid on no band here; measure more dofs (bayesdsm advise)"
        )
    kept = f[keep]
    record = {
        "hz": [float(kept[0]), float(kept[-1])],
        "lines": int(kept.size),
        "source": source,
        "limiting_frequency": None if f_lim is None else float(f_lim),
        "reason": reason,
    }
    return keep, record


def verdict(results: dict, asked: bool, failed: dict, band: dict) -> dict:
    """Whether the main result is credible, why, and what to do.

    Parameters
    ----------
    results : dict
        The chain's results by step (``"dsm"`` always; ``"diagnose"``, ``"identify"``,
        ``"criticize"`` where they ran).
    asked : bool
        Whether the posterior (``identify``) was asked for (not skipped).
    failed : dict
        Step → message of the steps that failed.
    band : dict
        The record of :func:`choose_band`.

    Returns
    -------
    dict
        ``adequate`` (bool, ``None`` when there is no main result), ``result``
        (``"posterior"``, ``"dsm"`` or ``None``), ``text`` (the verdict, one paragraph),
        ``reasons`` (list of str) and ``todo`` (what to do, list of str).
    """
    todo: list[str] = []
    if asked and "identify" not in results:
        why = failed.get("identify", "it did not run")
        out = {
            "adequate": None,
            "result": None,
            "text": f"No credible result: the posterior failed ({why}). The deterministic DSM "
            "below is not checked.",
            "reasons": [f"identify failed: {why}"],
        }
        todo.append("see the failure above; a narrower band or other dofs often help")
    elif asked:
        idn = results["identify"]
        a = idn.adequacy
        reasons = [] if a is None else list(a.reasons)
        out = {
            "adequate": bool(idn.adequate),
            "result": "posterior",
            "text": idn.verdict,
            "reasons": reasons,
        }
        if not idn.converged:
            out["text"] += " The sampler did not converge (R-hat, ESS): see the posterior section."
    else:
        reasons = _dsm_reasons(results, band)
        text = (
            "Model check (DSM only; the posterior was skipped, so the misfit against the noise "
            "was not judged): "
        )
        text += (
            "INADEQUATE, estimates not credible: " + "; ".join(reasons) + "."
            if reasons
            else "no non-passive damping"
            + (", no limiting frequency in the band." if "diagnose" in results else ".")
        )
        out = {"adequate": not reasons, "result": "dsm", "text": text, "reasons": reasons}
    if out["adequate"] is False or out["adequate"] is None:
        todo += _todo(results, band)
    out["todo"] = todo
    return out


def _dsm_reasons(results: dict, band: dict) -> list[str]:
    """The DSM-only checks: net damping ≤ 0; the limiting frequency inside the band."""
    r = results["dsm"]
    reasons = []
    net = float(np.mean(np.trace(r.L, axis1=-2, axis2=-1)))
    if net <= 0:
        reasons.append(
            f"the damping is net negative (mean trace of L(w) {net:.3g} N/m): is H "
            f"conjugated or a channel reversed? See bayesdsm diagnose"
        )
    f_lim = band["limiting_frequency"]
    if "diagnose" in results and f_lim is not None and f_lim <= band["hz"][1]:
        reasons.append(
            f"the band {band['hz'][0]:.4g}-{band['hz'][1]:.4g} Hz contains the limiting "
            f"frequency {f_lim:.4g} Hz of these dofs"
        )
    return reasons


def _todo(results: dict, band: dict) -> list[str]:
    """Concrete next steps: the valid band, more dofs, the effect the criticism names."""
    out = []
    f_lim = band["limiting_frequency"]
    lo = band["hz"][0]
    if f_lim is not None and f_lim > lo:
        out.append(
            f"fit where these dofs are valid: --band {lo:g} {f_lim / 3:.4g} (a third of the "
            f"limiting frequency {f_lim:.4g} Hz, as the seed paper does) or up to just below it"
        )
    if f_lim is not None:
        out.append(
            "measure more dofs, or choose them with `bayesdsm advise` (its predicted error "
            "and limiting frequency per subset)"
        )
    cr = results.get("criticize")
    if cr is not None and cr.cause != "none":
        out.append(f"model the effect the criticism names: {cr.cause} (see the Criticism section)")
    return out

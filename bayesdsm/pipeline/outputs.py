"""Files of ``bayesdsm diagnose`` and ``bayesdsm advise``: a plot and a JSON summary each."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..advisor import Advice, Candidate
from ..diagnostics import Diagnosis

__all__ = ["write_diagnosis", "write_advice", "load_matrix"]


def write_diagnosis(d: Diagnosis, out: Path, *, source: str, kind: str) -> dict:
    """Write ``diagnose_singular_values.png`` and ``diagnose.json``; return the summary.

    Parameters
    ----------
    d : Diagnosis
        Result of :func:`bayesdsm.diagnose`.
    out : Path
        Output directory (exists).
    source, kind : str
        The file diagnosed and the kind of its ``H`` (recorded in the JSON).

    Returns
    -------
    dict
        What ``diagnose.json`` holds.
    """
    from matplotlib.figure import Figure

    from ..plotting import plot_diagnosis

    fig = Figure(figsize=(11, 4.2), layout="constrained")
    ax_h, ax_s = fig.subplots(1, 2)
    plot_diagnosis(d, ax=ax_h)
    ax_h.set_title("singular values of H, noise floor and flagged bands", fontsize=9)
    ax_s.semilogy(d.freqs, d.dsm_singular_values, lw=1)
    ax_s.set_xlabel("frequency (Hz)")
    ax_s.set_ylabel("singular values of S = H⁻¹ (N/m)")
    ax_s.set_title("dynamic stiffness: dominated by the weakest singular values of H", fontsize=9)
    png = "diagnose_singular_values.png"
    fig.savefig(out / png, dpi=110)
    f = d.freqs
    summary = {
        "file": source,
        "kind": kind,
        "n_dofs": int(d.singular_values.shape[1]),
        "freqs_hz": [float(f[0]), float(f[-1]), int(f.size)],
        "noise_level": d.noise_level,
        "noise_model": d.noise_model,
        "limiting_frequency_hz": d.limiting_frequency,
        "ill_conditioned": d.ill_conditioned,
        "condition_max": float(np.max(d.condition)),
        "flags": [
            {"kind": fl.kind, "message": fl.message, "band_hz": fl.band, "dofs": list(fl.dofs)}
            for fl in d.flags
        ],
        "files": {"singular_values": png},
    }
    (out / "diagnose.json").write_text(json.dumps(summary, indent=2))
    return summary


def _candidate(c: Candidate) -> dict[str, object]:
    return {
        "dofs": list(c.dofs),
        "predicted_error": c.predicted_error,
        "limiting_frequency_hz": c.limiting_frequency,
        "coverage": c.coverage,
        "complete_in_band": c.complete_in_band,
        "margin": c.margin,
    }


def write_advice(adv: Advice, out: Path, *, source: str, kind: str, max_error: float) -> dict:
    """Write ``advise_tradeoff.png`` and ``advise.json``; return the summary.

    Parameters
    ----------
    adv : Advice
        Result of :func:`bayesdsm.advise_dofs`.
    out : Path
        Output directory (exists).
    source, kind : str
        The file advised on and the kind of its ``H``.
    max_error : float
        Largest predicted relative error of C accepted by the recommendation.

    Returns
    -------
    dict
        What ``advise.json`` holds.
    """
    from matplotlib.figure import Figure

    from ..plotting import plot_advice

    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    plot_advice(adv, ax=fig.subplots())
    png = "advise_tradeoff.png"
    fig.savefig(out / png, dpi=110)
    rec = adv.recommend(max_error)
    summary = {
        "file": source,
        "kind": kind,
        "band_hz": list(adv.band),
        "noise_level": adv.noise_level,
        "noise_model": adv.noise_model,
        "search": {str(k): s for k, s in adv.search.items()},
        "max_error": max_error,
        "recommended": None if rec is None else _candidate(rec),
        "best_by_size": {str(k): _candidate(adv.best(k)) for k in sorted(adv.by_size)},
        "ranking": [_candidate(c) for c in adv.ranking],
        "files": {"tradeoff": png},
    }
    (out / "advise.json").write_text(json.dumps(summary, indent=2))
    return summary


def load_matrix(path: Path) -> tuple[np.ndarray, np.ndarray, str]:
    """``H``, ``freqs`` and ``kind`` of FILE: an ``.npz`` or a bayesdsm FRF netCDF."""
    from .. import io as bio

    if not path.is_file():
        raise ValueError(f"FILE must be an existing .npz or .nc file; received {str(path)!r}")
    if path.suffix.lower() == ".nc":
        data = bio.read_netcdf(path)
        return np.asarray(data.H), np.asarray(data.freqs), str(data.kind)
    if path.suffix.lower() != ".npz":
        raise ValueError(
            f"FILE must be an .npz file with arrays H and freqs, or a bayesdsm FRF netCDF "
            f"(.nc, e.g. the frf.nc that `bayesdsm identify` writes); received {path.name!r}"
        )
    return bio.read_npz(path)

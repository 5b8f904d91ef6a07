"""The identify chain on measured files: read, assemble, diagnose, DSM, posterior, criticism.

:func:`run` is what ``bayesdsm identify`` does, callable from Python: it reads the files,
assembles the square FRF matrix of the points asked for, runs the analysis steps and
writes ``frf.nc``, ``identify.json``, ``identify.md``, the plots and (when the posterior
ran) ``identification.nc`` into the output directory. It prints nothing; progress is
reported through a callback.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from .. import _validate as v
from .. import io as bio
from ..criticism import criticize
from ..diagnostics import diagnose
from ..dsm import dsm
from ..posterior import identify
from ..types import DAMPING_MODELS
from .identify_report import markdown, plots

__all__ = ["IdentifyOptions", "run", "STEPS", "OPTIONAL_STEPS"]

#: The chain's steps, in order (the argument of the ``progress`` callback).
STEPS = ("read", "assemble", "diagnose", "dsm", "identify", "criticize", "write")
#: Analysis steps that ``skip`` may leave out (the deterministic DSM always runs).
OPTIONAL_STEPS = ("diagnose", "identify", "criticize")
#: Damping models the chain offers (``poly`` needs an order the chain does not take).
DAMPING = DAMPING_MODELS[:3]


@dataclass(frozen=True)
class IdentifyOptions:
    """Options of :func:`run` (the flags of ``bayesdsm identify``).

    Attributes
    ----------
    files : sequence of path
        FRF files or folders (Testlab ASCII, UFF 58, bayesdsm netCDF).
    points : sequence of int or str
        Point ids (``3``) or dofs (``"3:+Z"``) of the square matrix, in order.
    out : path
        Output directory (made if missing).
    reciprocity : bool
        Fill unmeasured ``H(i, j)`` from ``H(j, i)`` (an assumption).
    band : (float, float) or None
        Keep only the lines in ``[f_lo, f_hi]`` Hz.
    duplicates : {"error", "first"}
        An element measured twice: stop, or use the first file.
    damping : {"viscous", "structural", "viscous+structural"}
        Damping model of the DSM and of the posterior.
    seed : int
        Seed of the posterior and of the criticism.
    skip : sequence of str
        Steps of :data:`OPTIONAL_STEPS` not to run.
    """

    files: Sequence[str | Path]
    points: Sequence[int | str]
    out: str | Path
    reciprocity: bool = False
    band: tuple[float, float] | None = None
    duplicates: str = "error"
    damping: str = "viscous"
    seed: int = 0
    skip: Sequence[str] = ()


def _options(options: object) -> IdentifyOptions:
    """An :class:`IdentifyOptions` from itself or any object with its attributes."""
    if isinstance(options, IdentifyOptions):
        o = options
    else:
        try:
            o = IdentifyOptions(**{fd.name: getattr(options, fd.name) for fd in fields(IdentifyOptions)})
        except AttributeError as exc:
            raise TypeError(f"options must have the attributes of IdentifyOptions: {exc}") from exc
    v.choice("damping", o.damping, DAMPING)
    for step in o.skip:
        v.choice("skip", step, OPTIONAL_STEPS)
    v.path(o.out, "out")
    return o


def _json_safe(obj: object) -> object:
    return json.loads(json.dumps(obj, default=lambda x: x.tolist() if hasattr(x, "tolist") else str(x)))


def run(options: object, progress: Callable[[str], None] | None = None) -> dict:
    """Run the identify chain; write its outputs; return a JSON-friendly summary.

    Parameters
    ----------
    options : IdentifyOptions or object
        The options, or any object with their attributes (e.g. parsed arguments).
    progress : callable, optional
        Called with each step's name of :data:`STEPS` as it starts.

    Returns
    -------
    dict
        What ``identify.json`` holds: the files, points, assembled dofs, lines, band and
        kind, what the reader applied, the steps that ran (``ran``), failed (``failed``:
        step → message) or were skipped (``not_requested``), warnings (``notes``), the
        DSM matrices and, where they ran, the diagnosis, the posterior summary and the
        criticism; ``plots`` (file names). ``ran`` ends with ``"write"``.

    Raises
    ------
    ValueError, TypeError, OSError
        From reading, assembling or the deterministic DSM (the other analysis steps
        record their ``ValueError`` in ``failed`` and the chain carries on).
    """
    o = _options(options)
    step_started = progress if progress is not None else (lambda step: None)
    out = Path(o.out)
    out.mkdir(parents=True, exist_ok=True)
    summary: dict = {
        "files": [str(f) for f in o.files],
        "points": [str(p) for p in o.points],
        "ran": [],
        "failed": {},
        "not_requested": list(o.skip),
        "notes": [],
    }

    step_started("read")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        records = bio.read(o.files)
    summary["notes"] += [str(w.message) for w in caught]
    summary["n_records"] = len(records)
    summary["ran"].append("read")

    step_started("assemble")
    data = bio.assemble(
        records,
        rows=o.points,
        cols=o.points,
        reciprocity=o.reciprocity,
        band=None if o.band is None else tuple(o.band),
        duplicates=o.duplicates,
    )
    H, f, kind = data.H, data.freqs, data.kind
    md = data.metadata
    summary.update(
        kind=kind,
        dofs=[str(d) for d in data.rows],
        lines=int(f.size),
        band_hz=[float(f[0]), float(f[-1])],
        reciprocity_filled=md["reciprocity_filled"],
        differences=md["differences"],
        assembly_notes=md["notes"],
        applied=sorted({a for e in md["elements"] for a in e["applied"]}),
    )
    summary["ran"].append("assemble")
    bio.write_netcdf(data, out / "frf.nc")

    calls = {
        "diagnose": lambda: diagnose(H, f, kind=kind),
        "dsm": lambda: dsm(H, f, kind=kind, damping=o.damping),
        "identify": lambda: identify(H, f, kind=kind, model=o.damping, seed=o.seed),
        "criticize": lambda: criticize(H, f, kind=kind, seed=o.seed),
    }
    results: dict = {}
    for step, call in calls.items():
        step_started(step)
        if step in o.skip:
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                results[step] = call()
            except ValueError as exc:
                if step == "dsm":
                    raise
                # e.g. identify refusing non-passive data: the data's verdict, reported, not fatal
                summary["failed"][step] = str(exc)
                continue
            finally:
                summary["notes"] += [f"{step}: {w.message}" for w in caught]
        summary["ran"].append(step)

    step_started("write")
    summary.update(_results(results, o.damping, out))
    summary["plots"] = plots(out, f, data, results["dsm"])
    summary = _json_safe(summary)
    (out / "identify.json").write_text(json.dumps(summary, indent=2))
    (out / "identify.md").write_text(markdown(summary))
    summary["ran"].append("write")
    return summary


def _results(results: dict, damping: str, out: Path) -> dict:
    """The summary entries of the analysis results (writes ``identification.nc``)."""
    r = results["dsm"]
    Ls = 0.5 * (r.L + np.swapaxes(r.L, -1, -2))
    entries: dict = {
        "dsm": {
            "damping": r.damping,
            "C": None if r.C is None else r.C.tolist(),
            "D": None if r.D is None else r.D.tolist(),
            "K": r.K.tolist(),
            "M": r.M.tolist(),
            "fraction_lines_L_not_psd": float(np.mean(np.linalg.eigvalsh(Ls)[:, 0] < 0)),
        }
    }
    if "diagnose" in results:
        dg = results["diagnose"]
        entries["diagnose"] = {
            "ill_conditioned": bool(dg.ill_conditioned),
            "limiting_frequency": dg.limiting_frequency,
            "flags": [{"kind": x.kind, "message": x.message} for x in dg.flags],
        }
    if "identify" in results:
        idn = results["identify"]
        name = "C" if damping != "structural" else "D"
        lo, hi = idn.interval(name, 0.9)
        entries["identify"] = {
            "mean": np.asarray(idn.mean(name)).tolist(),
            "lo90": np.asarray(lo).tolist(),
            "hi90": np.asarray(hi).tolist(),
            "converged": bool(idn.converged),
        }
        idn.to_netcdf(out / "identification.nc")
    if "criticize" in results:
        cr = results["criticize"]
        entries["criticize"] = {"cause": cr.cause, "report": cr.report()}
    return entries

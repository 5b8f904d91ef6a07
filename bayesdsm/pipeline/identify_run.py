"""The identify chain on measured files: read, assemble, diagnose, DSM, posterior, criticism.

:func:`run` is what ``bayesdsm identify`` does, callable from Python: it reads the files,
assembles the square FRF matrix of the points asked for, runs the analysis steps and
writes ``frf.nc``, ``identify.json``, ``identify.md``, the plots and (when the posterior
ran) ``identification.nc`` into the output directory. It prints nothing; progress is
reported through a callback.

The band fitted (:func:`.verdict.choose_band`): ``band`` when given, else the lines
below the dof set's limiting frequency (:func:`bayesdsm.diagnose`). The summary and the
report open with the verdict on the main result (:func:`.verdict.verdict`: the
posterior's model check, or the DSM's partial one when the posterior is skipped) and
what to do.

Outputs are written into a temporary sibling folder (``.<out>.*.tmp``) and moved into
``out`` only when the run succeeds: a failed run leaves no empty or half-written folder.
Warnings are collected once per distinct message, with their counts and the steps that
raised them. The summary's ``exit_code`` is the command line's exit status: 0 when the
main result exists and is adequate, 3 when a requested analysis step failed, 4 when
the main result is inadequate (:func:`adequacy_exit`); the outputs are written in every
case.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from .. import _validate as v
from .. import io as bio
from ..criticism import criticize
from ..diagnostics import diagnose
from ..dsm import dsm
from ..errors import ModelInadequacyWarning
from ..posterior import identify
from ..types import DAMPING_MODELS
from .identify_report import markdown, plots
from .verdict import choose_band, verdict
from .warnlog import counted

__all__ = ["IdentifyOptions", "run", "STEPS", "OPTIONAL_STEPS", "UNITS", "adequacy_exit"]

#: Units of every matrix the chain reports (JSON ``units``, report, plots).
UNITS = {"C": "N s/m", "D": "N/m", "K": "N/m", "M": "kg", "L": "N/m", "freqs": "Hz"}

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
    kind : {"receptance", "mobility", "accelerance"} or None
        Convert the assembled ``H`` to this kind (``None``: the files' own).
    window_tau : float or None
        Known exponential-window time constant (s), passed to the criticism.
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
    kind: str | None = None
    window_tau: float | None = None


def _options(options: object) -> IdentifyOptions:
    """An :class:`IdentifyOptions` from itself or any object with its attributes."""
    if isinstance(options, IdentifyOptions):
        o = options
    else:
        given = {
            fd.name: getattr(options, fd.name)
            for fd in fields(IdentifyOptions)
            if hasattr(options, fd.name)
        }
        try:
            o = IdentifyOptions(**given)
        except TypeError as exc:
            raise TypeError(f"options must have the attributes of IdentifyOptions: {exc}") from exc
    v.choice("damping", o.damping, DAMPING)
    for step in o.skip:
        v.choice("skip", step, OPTIONAL_STEPS)
    if o.kind is not None:
        v.choice("kind", o.kind, v.KINDS)
    if o.window_tau is not None:
        v.real(o.window_tau, "window_tau", minimum=0.0, strict=True)
    out = Path(v.path(o.out, "out"))
    if out.exists() and not out.is_dir():
        raise ValueError(f"out: {str(out)!r} exists and is not a folder")
    return o


def _points(points: Sequence[int | str]) -> tuple[list[int | str], list[bool]]:
    """Points as :func:`bayesdsm.io.assemble` takes them, and which ones to reverse.

    ``-3`` is point 3 reversed. A dof ``"3:-Z"`` is kept as asked; :func:`_assemble`
    reverses it only when the records hold ``3:+Z`` instead.
    """
    out, flip = [], []
    for p in points:
        if isinstance(p, (int, np.integer)) and not isinstance(p, bool) and p < 0:
            out.append(-int(p))
            flip.append(True)
        elif isinstance(p, str) and p.lstrip("-").isdigit():
            out.append(abs(int(p)))
            flip.append(p.startswith("-"))
        else:
            out.append(p)
            flip.append(False)
    return out, flip


def _opposite(d: bio.Dof) -> bio.Dof:
    return bio.Dof(d.node, ("-" if d.direction.startswith("+") else "+") + d.direction[1:])


def _assemble(records: list, o: IdentifyOptions) -> bio.FRFData:
    """Assemble the square matrix of ``o.points``, reversing the points asked for.

    A reversed point's row and column of ``H`` change sign (``H_ij → s_i s_j H_ij``) and
    its dof is reported with the opposite direction; a note says so.
    """
    pts, flip = _points(o.points)
    held = {r.response for r in records} | {r.reference for r in records}
    for k, p in enumerate(pts):
        if isinstance(p, str) and not flip[k]:
            d = bio.dof(p, "points")
            if d not in held and _opposite(d) in held:
                pts[k], flip[k] = str(_opposite(d)), True
    kw = dict(reciprocity=o.reciprocity, band=None if o.band is None else tuple(o.band))
    data = bio.assemble(records, rows=pts, cols=pts, duplicates=o.duplicates, kind=o.kind, **kw)
    if not any(flip):
        return data
    s = np.where(flip, -1.0, 1.0)
    dofs = tuple(_opposite(d) if f else d for d, f in zip(data.rows, flip, strict=True))
    md = dict(data.metadata)
    md["notes"] = [
        *md.get("notes", []),
        *(
            f"{d}: direction reversed (--points): its row and column of H change sign"
            for d, f in zip(dofs, flip, strict=True)
            if f
        ),
    ]
    return replace(data, H=data.H * s[:, None] * s[None, :], rows=dofs, cols=dofs, metadata=md)


def adequacy_exit(verdict: dict) -> int | None:
    """The exit code of an inadequate main result (4), else ``None``.

    ``verdict``: the summary's ``"verdict"`` (:func:`.verdict.verdict`). ``None`` also
    when there is no main result (a failed posterior: code 3).
    """
    return 4 if verdict["adequate"] is False else None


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
        What ``identify.json`` holds: ``verdict`` (:func:`.verdict.verdict`: ``adequate``,
        ``text``, ``reasons``, ``todo``), the files, points, assembled dofs and kind,
        ``assembled`` (its lines and band), ``band`` (the band fitted and why,
        :func:`.verdict.choose_band`), ``lines`` and ``band_hz`` of the band fitted, what
        the reader applied, the steps that ran (``ran``), failed (``failed``:
        step → message) or were skipped (``not_requested``), warnings (``notes``), the
        DSM matrices and, where they ran, the diagnosis, the posterior summary and the
        criticism; ``plots`` (file names); ``exit_code``. ``ran`` ends with ``"write"``.

    Raises
    ------
    ValueError, TypeError, OSError
        From reading, assembling or the deterministic DSM (the other analysis steps
        record their ``ValueError`` in ``failed`` and the chain carries on).
    """
    o = _options(options)
    step_started = progress if progress is not None else (lambda step: None)
    out = Path(o.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        summary = _run(o, step_started, tmp)
        _publish(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return summary


def _publish(tmp: Path, out: Path) -> None:
    """Move the finished outputs of ``tmp`` into ``out`` (renamed when it is new)."""
    if not out.exists():
        tmp.rename(out)
        return
    for item in tmp.iterdir():
        item.replace(out / item.name)
    tmp.rmdir()


def _run(o: IdentifyOptions, step_started: Callable[[str], None], out: Path) -> dict:
    """The chain of :func:`run`, writing into the folder ``out``."""
    summary: dict = {
        "files": [str(f) for f in o.files],
        "points": [str(p) for p in o.points],
        "ran": [],
        "failed": {},
        "not_requested": list(o.skip),
        "notes": [],
        "units": UNITS,
    }
    notes: list[tuple[str, str]] = []  # (step, message)

    step_started("read")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        records = bio.read(o.files)
    notes += [("read", str(w.message)) for w in caught]
    summary["n_records"] = len(records)
    summary["ran"].append("read")

    step_started("assemble")
    data = _assemble(records, o)
    kind, md = data.kind, data.metadata
    summary.update(
        kind=kind,
        dofs=[str(d) for d in data.rows],
        assembled={
            "lines": int(data.freqs.size),
            "band_hz": [float(data.freqs[0]), float(data.freqs[-1])],
        },
        reciprocity_filled=md["reciprocity_filled"],
        differences=md["differences"],
        assembly_notes=md["notes"],
        applied=sorted({a for e in md["elements"] for a in e["applied"]}),
    )
    summary["ran"].append("assemble")
    bio.write_netcdf(data, out / "frf.nc")

    settings = None if o.window_tau is None else {"exponential_window_tau_s": o.window_tau}
    H, f = data.H, data.freqs
    band = None if o.band is None else tuple(o.band)
    calls = {
        "diagnose": lambda: diagnose(H, f, kind=kind),
        "dsm": lambda: dsm(H, f, kind=kind, damping=o.damping),
        "identify": lambda: identify(H, f, kind=kind, model=o.damping, seed=o.seed),
        "criticize": lambda: criticize(H, f, kind=kind, seed=o.seed, settings=settings),
    }
    results: dict = {}
    for step, call in calls.items():
        step_started(step)
        if step == "dsm":
            # the band fitted: --band, else where the dof set is valid (diagnose)
            why = "diagnose was skipped" if "diagnose" in o.skip else "diagnose failed"
            keep, summary["band"] = choose_band(f, band, results.get("diagnose"), why)
            H, f = H[keep], f[keep]
            summary.update(lines=int(f.size), band_hz=[float(f[0]), float(f[-1])])
        if step in o.skip:
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                results[step] = call()
            except Exception as exc:  # noqa: BLE001 - a failed step is reported, not hidden
                if step == "dsm":
                    raise
                # e.g. identify refusing non-passive data, or the sampler failing: the
                # step's verdict, reported in the summary and the exit status
                why = " ".join(str(exc).split()) or "no message"
                summary["failed"][step] = f"{type(exc).__name__}: {why}"
                continue
            finally:
                # the model check's warning is the verdict, which opens the report
                notes += [
                    (step, str(w.message))
                    for w in caught
                    if not issubclass(w.category, ModelInadequacyWarning)
                ]
        summary["ran"].append(step)

    step_started("write")
    summary["notes"] = counted(notes)
    summary["verdict"] = verdict(results, "identify" not in o.skip, summary["failed"], summary["band"])
    summary.update(_results(results, o.damping, out))
    fitted = replace(data, H=H, freqs=f)
    summary["plots"] = plots(out, f, fitted, results["dsm"], results.get("identify"))
    code = adequacy_exit(summary["verdict"])
    summary["exit_code"] = 3 if summary["failed"] else 0 if code is None else code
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
            "adequate": bool(idn.adequate),
        }
        a = idn.adequacy
        if a is not None:
            entries["identify"]["adequacy"] = {
                "reasons": list(a.reasons),
                "noise_level": a.noise_level,
                "limiting_frequency": a.limiting_frequency,
                "threshold": a.threshold,
                "worst_misfit_ratio": float(np.max(a.misfit) / a.reference),
            }
        idn.to_netcdf(out / "identification.nc")
    if "criticize" in results:
        cr = results["criticize"]
        entries["criticize"] = {"cause": cr.cause, "report": cr.report()}
    return entries

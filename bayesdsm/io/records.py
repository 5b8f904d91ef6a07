"""Containers of measured FRF data: one element (`FRFRecord`) or a matrix (`FRFData`).

A degree of freedom is a :class:`Dof` ``(node, direction)``, e.g. ``Dof(3, "+Z")``.
Records produced by the readers with ``directions="global"`` carry ``+`` directions:
the sign of each transducer's orientation has been multiplied into ``H``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import numpy as np

from .. import _validate as v
from .units import convert_kind

__all__ = ["Dof", "Window", "Acquisition", "FRFRecord", "FRFData", "dof"]

#: Direction codes of UFF (``1..6``; negative for the reversed sense).
AXES = ("X", "Y", "Z", "RX", "RY", "RZ")
_DOF_RE = re.compile(r"^\s*(?:[A-Za-z_]*:)?(\d+)\s*:?\s*([+-]?)\s*(RX|RY|RZ|X|Y|Z)\s*$", re.IGNORECASE)


class Dof(NamedTuple):
    """A measurement degree of freedom: a node (point id) and a signed direction.

    ``direction`` is ``"+X"``, ``"-Z"``, ``"+RZ"``, … Compares equal to the plain tuple
    ``(node, direction)``.
    """

    node: int
    direction: str

    def __str__(self) -> str:
        return f"{self.node}:{self.direction}"

    @property
    def sign(self) -> int:
        """``+1`` or ``-1``: the sense of :attr:`direction`."""
        return -1 if self.direction.startswith("-") else 1

    @property
    def axis(self) -> str:
        """The unsigned axis, ``"X"`` … ``"RZ"``."""
        return self.direction.lstrip("+-")


def dof(value: object, name: str = "dof") -> Dof:
    """Parse a degree of freedom: ``Dof``, ``(node, "+Z")``, ``"3:+Z"``, ``"Point:3:-Z"``.

    A bare axis (``"Z"``) means ``"+Z"``.
    """
    if isinstance(value, tuple) and len(value) == 2:
        node, direction = value
        if isinstance(node, (bool, np.bool_)) or not isinstance(node, (int, np.integer)):
            raise ValueError(f"{name} node must be an int; received {node!r}")
        text = f"{int(node)}:{direction}"
    elif isinstance(value, str):
        text = value
    else:
        raise TypeError(
            f"{name} must be a Dof, a (node, direction) tuple or a string; received {value!r}"
        )
    m = _DOF_RE.match(text)
    if m is None:
        raise ValueError(f"{name} must look like '3:+Z' (node, signed axis); received {value!r}")
    return Dof(int(m.group(1)), (m.group(2) or "+") + m.group(3).upper())


@dataclass(frozen=True)
class Window:
    """A time window applied to one channel before the FFT.

    Attributes
    ----------
    type : str
        As named by the source, e.g. ``"Hanning"``, ``"Exponential"``, ``"Force*Exponential"``.
    parameters : dict
        Numeric parameters in the source's terms, e.g. ``{"exponent_percent": 100.0,
        "width_percent": 5.0}`` (Testlab: exponential decay to ``exponent`` % … of the
        record; force window width as % of the record).
    correction : str or None
        Amplitude correction mode (``"amplitude"``, ``"energy"``).
    """

    type: str
    parameters: dict = field(default_factory=dict)
    correction: str | None = None


@dataclass(frozen=True)
class Acquisition:
    """How one FRF was measured, as far as the file says (``None`` where it does not).

    Attributes
    ----------
    test : str or None
        Name of the test (Testlab "Original section", e.g. ``"Hammer_modal_analysis"``).
    run : str or None
    method : str or None
        FRF estimator, e.g. ``"H1"``.
    averages : int or None
    average_type : str or None
    span_hz, resolution_hz, sample_rate_hz : float or None
        Analysis bandwidth, line spacing and sampling frequency (Hz).
    response_window, reference_window : Window or None
    response_sensitivity : float or None
        Response transducer sensitivity in V per SI unit of the response
        (V/(m/s²) for an accelerometer).
    reference_sensitivity : float or None
        Force transducer sensitivity in V/N.
    response_transducer, reference_transducer : str or None
        Serial numbers.
    response_direction, reference_direction : str or None
        Directions as written in the file (before any sign was applied), e.g. ``"-Z"``.
    driving_point : bool or None
    """

    test: str | None = None
    run: str | None = None
    method: str | None = None
    averages: int | None = None
    average_type: str | None = None
    span_hz: float | None = None
    resolution_hz: float | None = None
    sample_rate_hz: float | None = None
    response_window: Window | None = None
    reference_window: Window | None = None
    response_sensitivity: float | None = None
    reference_sensitivity: float | None = None
    response_transducer: str | None = None
    reference_transducer: str | None = None
    response_direction: str | None = None
    reference_direction: str | None = None
    driving_point: bool | None = None

    @classmethod
    def from_summary(cls, summary: dict) -> Acquisition:
        """Rebuild from :meth:`summary` (unknown keys ignored)."""
        kw = {k: val for k, val in summary.items() if k in cls.__dataclass_fields__}
        for key in ("response_window", "reference_window"):
            if isinstance(kw.get(key), dict):
                kw[key] = Window(**kw[key])
        return cls(**kw)

    def summary(self) -> dict[str, Any]:
        """The fields as a JSON-friendly dict (windows as dicts, ``None`` kept)."""
        out: dict[str, Any] = {}
        for key, val in self.__dict__.items():
            if isinstance(val, Window):
                val = {
                    "type": val.type,
                    "parameters": dict(val.parameters),
                    "correction": val.correction,
                }
            out[key] = val
        return out


@dataclass(frozen=True, eq=False)
class FRFRecord:
    """One measured FRF element ``H(response, reference)``.

    Attributes
    ----------
    freqs : ndarray, shape (n_freq,)
        Frequency lines in Hz, strictly increasing, > 0.
    H : ndarray, shape (n_freq,), complex
        The FRF in SI units of ``kind``: m/N, (m/s)/N or (m/s²)/N. Convention
        ``exp(+jωt)``.
    kind : {"receptance", "mobility", "accelerance"}
    response, reference : Dof
        Response and excitation degrees of freedom.
    source : str
        Where the record came from (a path, or ``""``).
    acquisition : Acquisition
        Typed header fields.
    header : dict of str to str
        Every header field of the source file, verbatim.
    metadata : dict
        What the reader did: ``"applied"`` (list of conversions, in order), ``"notes"``
        (dropped lines and other remarks), the factors applied
        (``"unit_factor"``, ``"direction_factor"``), the source unit and kind.
    """

    freqs: np.ndarray
    H: np.ndarray
    kind: str
    response: Dof
    reference: Dof
    source: str = ""
    acquisition: Acquisition = field(default_factory=Acquisition)
    header: dict = field(default_factory=dict)
    metadata: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        f = v.freqs(self.freqs, name="FRFRecord.freqs")
        H = np.asarray(self.H)
        if H.shape != f.shape or not np.iscomplexobj(H) or not np.all(np.isfinite(H)):
            raise ValueError(
                f"FRFRecord.H must be a finite complex array of shape {f.shape}; received "
                f"dtype {H.dtype}, shape {H.shape}"
            )
        v.choice("FRFRecord.kind", self.kind, v.KINDS)
        object.__setattr__(self, "freqs", f)
        object.__setattr__(self, "H", H.astype(np.complex128, copy=False))
        object.__setattr__(self, "response", dof(self.response, "FRFRecord.response"))
        object.__setattr__(self, "reference", dof(self.reference, "FRFRecord.reference"))

    @property
    def notes(self) -> list[str]:
        """Human-readable remarks of the reader (dropped lines, signs, passivity check)."""
        return list(self.metadata.get("notes", []))

    def to(self, kind: str) -> FRFRecord:
        """The same record converted to ``kind`` by powers of ``jω`` (recorded in metadata)."""
        v.choice("kind", kind, v.KINDS)
        if kind == self.kind:
            return self
        H = convert_kind(self.H, self.freqs, self.kind, kind)
        md = dict(self.metadata)
        md["applied"] = [*md.get("applied", []), f"converted {self.kind} -> {kind} by powers of jω"]
        return replace(self, H=H, kind=kind, metadata=md)


@dataclass(frozen=True, eq=False)
class FRFData:
    """An FRF matrix assembled from records, or read from the package's netCDF.

    Unpacks as ``H, freqs, metadata = data``.

    Attributes
    ----------
    H : ndarray, shape (n_freq, n_out, n_in), complex
        ``H[k, i, j]``: response at ``rows[i]`` to a unit force at ``cols[j]``.
    freqs : ndarray, shape (n_freq,)
        Hz, strictly increasing, > 0.
    kind : {"receptance", "mobility", "accelerance"}
    rows, cols : tuple of Dof
        Response and excitation degrees of freedom.
    reciprocal : ndarray of bool, shape (n_out, n_in)
        True where the element was filled from its transpose by reciprocity.
    metadata : dict
        JSON-compatible: ``"elements"`` (one entry per element: row, col, ``via``
        ``"measured"`` or ``"reciprocity"``, source, acquisition summary, what the reader
        applied), ``"differences"`` (acquisition fields that differ between the records
        used), ``"notes"``.
    coherence : ndarray, shape (n_freq, n_out), or None
        Multiple coherence of each response with all references, in [0, 1], where the
        file carries it (Testlab can export it; the UFSC files do not); ``None`` else.
    n_averages : int or None
        Number of averages of the estimate, where the file carries it.
    """

    H: np.ndarray
    freqs: np.ndarray
    kind: str
    rows: tuple
    cols: tuple
    reciprocal: np.ndarray
    metadata: dict = field(default_factory=dict)
    coherence: np.ndarray | None = None
    n_averages: int | None = None

    def __post_init__(self) -> None:
        H = v.frf(self.H, "FRFData.H", square=False)
        f = v.freqs(self.freqs, H.shape[0], name="FRFData.freqs")
        v.choice("FRFData.kind", self.kind, v.KINDS)
        rows = tuple(dof(r, "FRFData.rows") for r in self.rows)
        cols = tuple(dof(c, "FRFData.cols") for c in self.cols)
        if (len(rows), len(cols)) != H.shape[1:]:
            raise ValueError(
                f"FRFData needs one row Dof per output and one col Dof per input; received "
                f"{len(rows)} rows and {len(cols)} cols for H of shape {H.shape}"
            )
        rec = np.asarray(self.reciprocal, dtype=bool)
        if rec.shape != H.shape[1:]:
            raise ValueError(f"FRFData.reciprocal must have shape {H.shape[1:]}; received {rec.shape}")
        for name, val in (("H", H), ("freqs", f), ("rows", rows), ("cols", cols), ("reciprocal", rec)):
            object.__setattr__(self, name, val)
        if self.coherence is not None:
            coh = np.asarray(self.coherence, dtype=float)
            if coh.shape != H.shape[:2] or not np.all(np.isfinite(coh)):
                raise ValueError(
                    f"FRFData.coherence must be finite of shape {H.shape[:2]} (n_freq, n_out); "
                    f"received shape {coh.shape}"
                )
            if coh.min() < -1e-9 or coh.max() > 1 + 1e-9:
                raise ValueError(
                    f"FRFData.coherence must lie in [0, 1]; received values in "
                    f"[{coh.min():.6g}, {coh.max():.6g}]"
                )
            object.__setattr__(self, "coherence", coh)
        if self.n_averages is not None:
            n_avg = self.n_averages
            if isinstance(n_avg, bool) or not isinstance(n_avg, (int, np.integer)) or n_avg < 1:
                raise ValueError(f"FRFData.n_averages must be an int >= 1 or None; received {n_avg!r}")
            object.__setattr__(self, "n_averages", int(n_avg))

    def __iter__(self):
        return iter((self.H, self.freqs, self.metadata))

    def to(self, kind: str) -> FRFData:
        """The same matrix converted to ``kind`` by powers of ``jω``."""
        v.choice("kind", kind, v.KINDS)
        if kind == self.kind:
            return self
        md = dict(self.metadata)
        md["applied"] = [*md.get("applied", []), f"converted {self.kind} -> {kind} by powers of jω"]
        return replace(self, H=convert_kind(self.H, self.freqs, self.kind, kind), kind=kind, metadata=md)

    def records(self) -> list[FRFRecord]:
        """One :class:`FRFRecord` per measured element (reciprocity-filled ones omitted)."""
        elements = {(e["i"], e["j"]): e for e in self.metadata.get("elements", [])}
        out = []
        for i, r in enumerate(self.rows):
            for j, c in enumerate(self.cols):
                if self.reciprocal[i, j]:
                    continue
                md = dict(elements.get((i, j), {}))
                out.append(
                    FRFRecord(
                        self.freqs,
                        self.H[:, i, j].copy(),
                        self.kind,
                        r,
                        c,
                        source=str(md.pop("source", "")),
                        acquisition=Acquisition.from_summary(md.pop("acquisition", {})),
                        metadata=md,
                    )
                )
        return out

"""Reader of Simcenter (LMS) Testlab ASCII FRF exports.

The export is tab-separated text: header lines ``key<TAB>value``, then one line per
frequency: ``f (Hz)``, real part, imaginary part. The text is read as latin-1 (Testlab
writes the degree sign of "Cylinder offset" as the byte 0xB0).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from .. import _validate as v
from .records import Acquisition, Dof, FRFRecord, Window, dof
from .units import QUANTITY_KIND, G, convert_kind, frf_unit

__all__ = ["read_testlab", "is_testlab"]

DIRECTIONS = ("global", "as_measured")
_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")
#: Sensitivity unit "V/<x>" -> factor to V per SI unit (the V prefix handled apart).
_PER = {"n": 1.0, "g": 1.0 / G, "m/s2": 1.0, "m/s^2": 1.0, "(m/s2)": 1.0, "m/s": 1.0, "m": 1.0}
_PREFIX = {"": 1.0, "m": 1e-3, "u": 1e-6, "µ": 1e-6}
#: Keys that identify a Testlab FRF export (any one of them in the first lines).
_SIGNATURE = ("Y axis unit", "Reference DOF id", "FRF estimation method", "Function class")


def _split_number(text: str | None) -> tuple[float | None, str]:
    if text is None:
        return None, ""
    m = _NUMBER.match(text)
    if m is None:
        return None, text.strip()
    val = float(m.group(1))
    if not np.isfinite(val):
        raise ValueError(f"header value {text!r} is not a finite number")
    return val, m.group(2)


def _hz(header: dict, key: str) -> float | None:
    val, unit = _split_number(header.get(key))
    if val is None:
        return None
    scale = {"hz": 1.0, "khz": 1e3, "": 1.0}.get(unit.lower())
    if scale is None:
        raise ValueError(f"header field {key!r} must be in Hz or kHz; received {header[key]!r}")
    return val * scale


def _sensitivity(header: dict, key: str) -> float | None:
    """Sensitivity in V per SI unit (V/N, V/(m/s²)), or None if absent or unparsed."""
    val, unit = _split_number(header.get(key))
    if val is None or "/" not in unit:
        return None
    volts, _, per = unit.partition("/")
    if not volts.endswith("V") or volts[:-1] not in _PREFIX or per.lower() not in _PER:
        return None
    return val * _PREFIX[volts[:-1]] * _PER[per.lower()]


def _window(header: dict, prefix: str) -> Window | None:
    """Window fields of one channel: ``"Window …"`` or ``"Reference window …"``."""
    type_key = f"{prefix}window type" if prefix else "Window type"
    wtype = header.get(type_key)
    if not wtype:
        return None
    start = f"{prefix}window " if prefix else "Window "
    params: dict[str, float] = {}
    for key, text in header.items():
        if not key.startswith(start) or key in (type_key, f"{start}correction mode"):
            continue
        val, unit = _split_number(text)
        if val is None:
            continue
        name = key[len(start) :].strip().lower().replace(" ", "_")
        params[name + ("_percent" if unit == "%" else f"_{unit}" if unit else "")] = val
    count = header.get(f"{prefix}number of windows" if prefix else "Number of windows")
    if count is not None and _split_number(count)[0] is not None:
        params["number_of_windows"] = _split_number(count)[0]
    return Window(wtype, params, header.get(f"{start}correction mode"))


def _int(text: str | None) -> int | None:
    val, _ = _split_number(text)
    return None if val is None or val != int(val) else int(val)


def _dof_of(header: dict, prefix: str, path: str) -> Dof:
    """The (node, direction) of one channel, from ``DOF id`` or the point fields."""
    key = f"{prefix}DOF id" if prefix else "DOF id"
    if header.get(key):
        try:
            return dof(header[key], key)
        except ValueError:
            pass
    node = header.get(f"{prefix}point id node" if prefix else "Point id node")
    direction = header.get(f"{prefix}point direction" if prefix else "Point direction")
    try:
        return dof(f"{int(node)}:{direction}", key)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{path}: cannot read the {'reference' if prefix else 'response'} point: "
            f"{key}={header.get(key)!r}, node={node!r}, direction={direction!r} (need an "
            f"integer node and a direction such as '+Z')"
        ) from exc


def _parse(text: str, path: str) -> tuple[dict[str, str], np.ndarray]:
    """Header lines (until the first numeric line) to a dict; the data block to (n, 3)."""
    header: dict[str, str] = {}
    lines = text.splitlines()
    first = len(lines)
    for n, line in enumerate(lines):
        key, _, rest = line.partition("\t")
        key = key.strip()
        if not key and not rest.strip():
            continue
        if _NUMBER.match(key) and _split_number(key)[1] == "":
            first = n
            break
        k, m = key, 2
        while k in header:  # keep repeated keys, numbered
            k, m = f"{key} ({m})", m + 1
        header[k] = rest.split("\t", 1)[0].strip()
    block = [ln for ln in lines[first:] if ln.strip()]
    if not block:
        raise ValueError(f"{path}: no data lines (f, real, imag) found")
    try:
        data = np.loadtxt(block, delimiter="\t", usecols=(0, 1, 2), ndmin=2, dtype=float)
    except ValueError as exc:
        raise ValueError(
            f"{path}: data lines after line {first + 1} must be 'f<TAB>re<TAB>im' numbers ({exc})"
        ) from None
    bad = ~np.isfinite(data)
    if np.any(bad):
        row = int(np.argwhere(bad)[0][0])
        raise ValueError(
            f"{path}: data line {first + row + 1} holds a non-finite value ({block[row].strip()!r}"
            f"); fix or remove the line (it is not dropped silently)"
        )
    return header, data


def is_testlab(path: str | os.PathLike) -> bool:
    """Whether ``path`` looks like a Testlab ASCII export (by its first header lines)."""
    try:
        with open(path, encoding="latin-1") as fh:
            head = [fh.readline() for _ in range(120)]
    except (OSError, UnicodeDecodeError):
        return False
    keys = {line.split("\t", 1)[0].strip() for line in head if "\t" in line}
    return any(k in keys for k in _SIGNATURE)


def read_testlab(
    path: str | os.PathLike,
    *,
    kind: str | None = None,
    directions: str = "global",
) -> FRFRecord:
    """Read one FRF from a Simcenter Testlab ASCII export.

    Every header field is kept verbatim in ``record.header``; the fields that matter for
    identification are parsed into ``record.acquisition``. The conversions applied are
    listed, in order, in ``record.metadata["applied"]``, with their factors.

    Parameters
    ----------
    path : str or path-like
        The exported ``.txt`` file.
    kind : {"receptance", "mobility", "accelerance"}, optional
        Kind of the returned ``H``. Default: the file's own (from its Y axis unit), in SI.
    directions : {"global", "as_measured"}
        ``"global"`` multiplies ``H`` by the product of the response and reference
        direction signs of the header (e.g. ``-Z`` × ``-Z`` = +1), so that the record
        refers to ``+axis`` at both points; ``"as_measured"`` leaves the numbers as
        exported and keeps the file's signed directions in the record's Dofs.

    Returns
    -------
    FRFRecord
        ``H`` of shape (n_freq,) in SI units ((m/s²)/N for a g/N accelerance, factor
        g = 9.80665 m/s²). Only lines with ``0 < f <= span`` are kept: the 0 Hz line
        (``freqs`` must be > 0) and the lines above the analysis span (outside the
        anti-aliasing filter's pass band) are dropped, with a note in
        ``metadata["notes"]``.

    Raises
    ------
    ValueError
        If the file is malformed (a header number that is not finite, a data value
        that is NaN or infinite: the line is named, never dropped silently), its unit
        is not an FRF unit, its quantity disagrees with its unit, or no line is left in
        ``0 < f <= span``. The message starts with the file's path.

    Notes
    -----
    Convention ``exp(+jωt)`` is assumed (Testlab's H1 = G_xf / G_ff). For a driving
    point the reader checks the sign of the passive part of ``H`` (Imag > 0 for
    accelerance) and notes the fraction of lines where it holds: a low fraction points
    to a reversed sign or a conjugated FRF.
    """
    try:
        return _read_testlab(path, kind, directions)
    except ValueError as exc:
        where = os.fspath(path) if isinstance(path, (str, os.PathLike)) else None
        if where is None or str(exc).startswith((where, "path", "kind", "directions")):
            raise
        raise ValueError(f"{where}: {exc}") from None


def _read_testlab(path: str | os.PathLike, kind: str | None, directions: str) -> FRFRecord:
    """The body of :func:`read_testlab`."""
    v.choice("directions", directions, DIRECTIONS)
    if kind is not None:
        v.choice("kind", kind, v.KINDS)
    path = v.path(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(f"path: cannot read {path!r}: {exc.strerror}") from exc
    header, data = _parse(raw.decode("latin-1"), path)
    notes: list[str] = []
    applied: list[str] = []

    unit = header.get("Y axis unit", "")
    try:
        unit_factor, file_kind = frf_unit(unit)
    except ValueError as exc:
        raise ValueError(f"{path}: 'Y axis unit' {exc}") from None
    quantity = header.get("Y axis quantity", "")
    q_kind = QUANTITY_KIND.get(quantity.lower())
    if quantity and q_kind is not None and q_kind != file_kind:
        raise ValueError(f"{path}: 'Y axis quantity' {quantity!r} disagrees with 'Y axis unit' {unit!r}")
    if header.get("Value type", "Complex").lower() not in ("complex", ""):
        raise ValueError(
            f"{path}: 'Value type' must be Complex (f, real, imag columns); received "
            f"{header['Value type']!r}"
        )
    if header.get("X axis unit", "Hz").lower() not in ("hz", ""):
        raise ValueError(f"{path}: 'X axis unit' must be Hz; received {header['X axis unit']!r}")

    f_all = data[:, 0]
    H_all = data[:, 1] + 1j * data[:, 2]
    n_lines = _int(header.get("Number of lines"))
    if n_lines is not None and n_lines != f_all.size:
        notes.append(f"header says {n_lines} lines, the file has {f_all.size}")
    span = _hz(header, "Span")
    keep = f_all > 0
    if np.any(f_all <= 0):
        notes.append(f"dropped {int(np.sum(f_all <= 0))} line(s) at f <= 0 Hz (freqs must be > 0)")
    if span is not None:
        above = f_all > span * (1 + 1e-12)
        if np.any(above):
            notes.append(
                f"dropped {int(above.sum())} line(s) above the analysis span of {span:g} Hz "
                f"({f_all[above].min():g}-{f_all[above].max():g} Hz: outside the anti-aliasing "
                f"pass band)"
            )
        keep &= ~above
    else:
        notes.append("no 'Span' in the header: every line > 0 Hz kept")
    if not np.any(keep):
        raise ValueError(f"{path}: no frequency line in 0 < f <= span ({span} Hz)")
    f, H = f_all[keep], H_all[keep]
    try:
        v.freqs(f)
    except ValueError as exc:
        raise ValueError(f"{path}: frequency column: {exc}") from None
    resolution = _hz(header, "Frequency resolution") or _hz(header, "Resolution")
    if resolution is not None and f.size > 1 and not np.allclose(np.diff(f), resolution, rtol=1e-6):
        notes.append(
            f"line spacing {np.median(np.diff(f)):g} Hz differs from the header's "
            f"resolution {resolution:g} Hz"
        )

    H = H * unit_factor
    applied.append(f"unit {unit} -> SI {file_kind} x {unit_factor:.10g}")

    resp_file, ref_file = _dof_of(header, "", path), _dof_of(header, "Reference ", path)
    direction_factor = 1.0
    if directions == "global":
        direction_factor = float(resp_file.sign * ref_file.sign)
        H = H * direction_factor
        applied.append(
            f"direction signs: response {resp_file.direction}, reference {ref_file.direction} "
            f"-> x {direction_factor:+g}"
        )
        response, reference = (
            Dof(resp_file.node, "+" + resp_file.axis),
            Dof(ref_file.node, "+" + ref_file.axis),
        )
    else:
        response, reference = resp_file, ref_file

    out_kind = file_kind if kind is None else kind
    if out_kind != file_kind:
        H = convert_kind(H, f, file_kind, out_kind)
        applied.append(f"converted {file_kind} -> {out_kind} by powers of jω")

    driving = header.get("Driving point")
    is_driving = (
        (driving.strip() == "1")
        if driving
        else (resp_file.node, resp_file.axis) == (ref_file.node, ref_file.axis)
    )
    metadata: dict = {
        "format": "testlab-ascii",
        "source_unit": unit,
        "source_kind": file_kind,
        "unit_factor": unit_factor,
        "directions": directions,
        "direction_factor": direction_factor,
        "applied": applied,
        "notes": notes,
    }
    if is_driving:
        passive = {"receptance": H.imag < 0, "mobility": H.real > 0, "accelerance": H.imag > 0}[out_kind]
        frac = float(np.mean(passive))
        metadata["driving_point_passive_fraction"] = frac
        if frac < 0.5:
            notes.append(
                f"driving point looks active on {100 * (1 - frac):.0f}% of the lines (the "
                f"passive sign holds on {100 * frac:.0f}%): a reversed direction sign or a "
                f"conjugated FRF"
            )

    acq = Acquisition(
        test=header.get("Original section") or None,
        run=header.get("Original run") or None,
        method=header.get("FRF estimation method") or None,
        averages=_int(header.get("Number of averages")),
        average_type=header.get("Average type") or None,
        span_hz=span,
        resolution_hz=resolution,
        sample_rate_hz=_hz(header, "Sample frequency"),
        response_window=_window(header, ""),
        reference_window=_window(header, "Reference "),
        response_sensitivity=_sensitivity(header, "Actual sensitivity"),
        reference_sensitivity=_sensitivity(header, "Reference actual sensitivity"),
        response_transducer=header.get("Transducer sn") or None,
        reference_transducer=header.get("Reference transducer sn") or None,
        response_direction=resp_file.direction,
        reference_direction=ref_file.direction,
        driving_point=is_driving,
    )
    return FRFRecord(
        f,
        H,
        out_kind,
        response,
        reference,
        source=path,
        acquisition=acq,
        header=header,
        metadata=metadata,
    )

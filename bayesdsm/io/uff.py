"""UFF dataset 58 (function at nodal DOF) read and write, through ``pyuff``.

Only FRFs (function type 4) over a force (denominator type 13) are read; other
datasets in the file are skipped and counted in each record's notes. Values are taken
as SI unless the axis labels name a unit :func:`bayesdsm.io.units.frf_unit` knows
(e.g. ``g`` over ``N``); a dataset 164 with non-SI factors is refused rather than
guessed.
"""

from __future__ import annotations

import gc
import os
import warnings
from pathlib import Path

import numpy as np

from .. import _validate as v
from .records import AXES, Dof, FRFData, FRFRecord
from .units import frf_unit

__all__ = ["read_uff", "write_uff", "is_uff"]

_KIND_OF_TYPE = {8: "receptance", 11: "mobility", 12: "accelerance"}
_TYPE_OF_KIND = {kind: t for t, kind in _KIND_OF_TYPE.items()}
_UNITS = {"receptance": "m", "mobility": "m/s", "accelerance": "m/s^2"}
_FRF, _FORCE, _FREQUENCY = 4, 13, 18


def _dof_from_code(node: object, code: object, what: str, path: str) -> Dof:
    c = int(code)
    if not 1 <= abs(c) <= 6:
        raise ValueError(f"{path}: {what} direction code must be ±1..±6 (X..RZ); received {c}")
    return Dof(int(node), ("-" if c < 0 else "+") + AXES[abs(c) - 1])


def _code_from_dof(d: Dof) -> int:
    return (AXES.index(d.axis) + 1) * d.sign


def is_uff(path: str | os.PathLike) -> bool:
    """Whether ``path`` starts like a universal file (a ``-1`` delimiter line)."""
    try:
        with open(path, "rb") as fh:
            first = fh.read(6)
    except OSError:
        return False
    return first.strip() == b"-1"


def read_uff(path: str | os.PathLike) -> list[FRFRecord]:
    """Read every FRF of a universal file (dataset 58, ASCII or binary 58b).

    Parameters
    ----------
    path : str or path-like
        A ``.uff`` / ``.unv`` file.

    Returns
    -------
    list of FRFRecord
        One per FRF dataset, in file order. The 0 Hz line, if present, is dropped
        (``freqs`` must be > 0) with a note.

    Raises
    ------
    ValueError
        If the file cannot be parsed, holds no FRF, uses non-SI units (dataset 164), or
        a dataset has an unknown ordinate type.
    """
    import pyuff

    path = v.path(path)
    if not Path(path).is_file():
        raise ValueError(f"path: no such file {path!r}")
    try:
        uff = pyuff.UFF(path)
        types = list(uff.get_set_types())
        sets = uff.read_sets(list(range(len(types)))) if types else []
    except Exception as exc:  # noqa: BLE001 - pyuff raises bare Exception
        raise ValueError(f"{path}: not a readable universal file ({exc})") from exc
    if isinstance(sets, dict):
        sets = [sets]
    for s in sets:
        if s.get("type") == 164 and any(float(s.get(k, 1.0)) != 1.0 for k in ("length", "force")):
            raise ValueError(
                f"{path}: dataset 164 gives non-SI units (length factor {s.get('length')}, force "
                f"factor {s.get('force')}); convert the file to SI first"
            )
    frfs = [s for s in sets if s.get("type") == 58 and int(s.get("func_type", -1)) == _FRF]
    skipped = len(sets) - len(frfs)
    if not frfs:
        raise ValueError(
            f"{path}: no FRF dataset (58 with function type 4) among {len(sets)} dataset(s)"
        )
    out = []
    for n, s in enumerate(frfs):
        out.append(_record(s, path, n, skipped))
    return out


def _record(s: dict, path: str, n: int, skipped: int) -> FRFRecord:
    where = f"{path} (FRF dataset {n})"
    o_type, d_type = int(s.get("ordinate_spec_data_type", 0)), int(s.get("orddenom_spec_data_type", 0))
    if d_type not in (_FORCE, 0):
        raise ValueError(f"{where}: denominator must be a force (type 13); received type {d_type}")
    kind = _KIND_OF_TYPE.get(o_type)
    notes = []
    num = str(s.get("ordinate_axis_units_lab", "")).strip()
    labels = f"{num}/{str(s.get('orddenom_axis_units_lab', '')).strip()}"
    try:
        factor, label_kind = frf_unit(labels)
    except ValueError:
        factor, label_kind = 1.0, None
        notes.append(f"unit labels {labels!r} not recognised: values taken as SI")
    if kind is None:
        if label_kind is None:
            raise ValueError(
                f"{where}: ordinate type {o_type} is not displacement (8), velocity (11) "
                f"or acceleration (12), and the unit labels {labels!r} do not tell"
            )
        kind = label_kind
    elif label_kind is not None and label_kind != kind:
        raise ValueError(
            f"{where}: ordinate type {o_type} ({kind}) disagrees with unit labels {labels!r}"
        )
    x = np.asarray(s["x"], dtype=float)
    H = np.asarray(s["data"]).astype(np.complex128)
    declared = s.get("num_pts")
    if declared is not None and not (int(declared) == x.size == H.size):
        raise ValueError(
            f"{where}: the header (record 7) says {int(declared)} points; the dataset holds "
            f"{x.size} abscissa and {H.size} ordinate values (a truncated or edited file)"
        )
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(H))):
        raise ValueError(f"{where}: non-finite abscissa or ordinate values")
    keep = x > 0
    if not np.all(keep):
        notes.append(f"dropped {int(np.sum(~keep))} line(s) at f <= 0 Hz (freqs must be > 0)")
    if skipped:
        notes.append(f"{skipped} non-FRF dataset(s) in the file skipped")
    applied = [] if factor == 1.0 else [f"unit {labels} -> SI {kind} x {factor:.10g}"]
    metadata = {
        "format": "uff58",
        "source_kind": kind,
        "source_unit": labels,
        "unit_factor": factor,
        "directions": "as_measured",
        "direction_factor": 1.0,
        "applied": applied,
        "notes": notes,
    }
    header = {k: str(val) for k, val in s.items() if k not in ("x", "data")}
    return FRFRecord(
        x[keep],
        H[keep] * factor,
        kind,
        _dof_from_code(s["rsp_node"], s["rsp_dir"], "response", where),
        _dof_from_code(s["ref_node"], s["ref_dir"], "reference", where),
        source=path,
        header=header,
        metadata=metadata,
    )


def write_uff(
    records: list[FRFRecord] | FRFData, path: str | os.PathLike, *, binary: bool = True
) -> None:
    """Write FRFs as UFF datasets 58, one per record, to a new file.

    Parameters
    ----------
    records : list of FRFRecord, or FRFData
        What to write (an ``FRFData`` writes its measured elements).
    path : str or path-like
        Overwritten if it exists.
    binary : bool
        ``True`` (default) writes binary 58b with an explicit (uneven) abscissa in
        double precision: lossless. ``False`` writes ASCII: 12 significant digits for
        ``H`` and 6 for the frequencies (the format's ``E13.5`` abscissa).

    Notes
    -----
    Each dataset is appended to a freshly created file (pyuff's ``mode="overwrite"``
    breaks binary 58b files); units are SI, written as unit labels and exponents.
    """
    import pyuff

    recs = records.records() if isinstance(records, FRFData) else list(records)
    if not recs or not all(isinstance(r, FRFRecord) for r in recs):
        raise TypeError(
            f"records must be a non-empty list of FRFRecord or an FRFData; received {records!r:.80}"
        )
    if not isinstance(binary, bool):
        raise TypeError(f"binary must be a bool; received {binary!r}")
    path = os.fspath(path)
    target = Path(path)
    if target.exists():
        target.unlink()
    dsets = []
    for n, r in enumerate(recs):
        v.choice("kind", r.kind, v.KINDS)
        dsets.append(
            {
                "type": 58,
                "binary": int(binary),
                "func_type": _FRF,
                "func_id": n + 1,
                "id1": f"FRF {r.response}/{r.reference}"[:80],
                "id2": "bayesdsm"[:80],
                "id3": str(r.source)[-80:] or "NONE",
                "id4": r.kind,
                "id5": "NONE",
                "rsp_node": r.response.node,
                "rsp_dir": _code_from_dof(r.response),
                "ref_node": r.reference.node,
                "ref_dir": _code_from_dof(r.reference),
                "abscissa_spacing": 0,
                "x": r.freqs,
                "data": r.H,
                "abscissa_spec_data_type": _FREQUENCY,
                "abscissa_axis_lab": "Frequency",
                "abscissa_axis_units_lab": "Hz",
                "ordinate_spec_data_type": _TYPE_OF_KIND[r.kind],
                "ordinate_len_unit_exp": 1,
                "ordinate_axis_units_lab": _UNITS[r.kind],
                "orddenom_spec_data_type": _FORCE,
                "orddenom_force_unit_exp": 1,
                "orddenom_axis_units_lab": "N",
            }
        )
    with warnings.catch_warnings():
        # pyuff's binary writer reopens the file and leaves the handle to the garbage
        # collector (data complete, handle unclosed): silence that ResourceWarning only.
        warnings.simplefilter("ignore", ResourceWarning)
        try:
            pyuff.UFF(path).write_sets(dsets, mode="add")
        except Exception as exc:  # noqa: BLE001 - pyuff raises bare Exception
            raise ValueError(f"{path}: writing UFF 58 failed ({exc})") from exc
        gc.collect()

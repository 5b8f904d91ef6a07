"""Assembly of an FRF matrix from single-element records, by point ids."""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence

import numpy as np

from .. import _validate as v
from .records import Dof, FRFData, FRFRecord, dof

__all__ = ["assemble"]

DUPLICATES = ("error", "first")
#: Relative tolerance on frequency lines treated as the same line.
GRID_RTOL = 1e-9
#: Acquisition fields that differ from file to file by nature (not reported as differences).
_PER_FILE = ("run", "driving_point")


def _label(r: Dof, c: Dof) -> str:
    return f"H({r},{c})"


def _resolve(entries: object, name: str, candidates: dict[int, set[str]]) -> tuple[Dof, ...]:
    """Turn ``rows``/``cols`` entries (node ints or Dofs) into Dofs."""
    single = isinstance(entries, (str, int, np.integer)) or (
        isinstance(entries, tuple) and len(entries) == 2 and isinstance(entries[1], str)
    )
    if single:
        entries = [entries]
    try:
        items = list(entries)  # type: ignore[call-overload]
    except TypeError:
        raise TypeError(
            f"{name} must be a sequence of point ids or Dofs; received {entries!r}"
        ) from None
    if not items:
        raise ValueError(f"{name} must not be empty")
    out = []
    for item in items:
        if isinstance(item, (int, np.integer)) and not isinstance(item, bool):
            dirs = sorted(candidates.get(int(item), set()))
            if not dirs:
                raise ValueError(
                    f"{name}: point {int(item)} is in no record (as "
                    f"{'response' if name == 'rows' else 'reference'})"
                )
            if len(dirs) > 1:
                raise ValueError(
                    f"{name}: point {int(item)} appears with directions {dirs}; name the one "
                    f"you want, e.g. '{int(item)}:{dirs[0]}' (records read with "
                    f"directions='global' all carry '+' directions)"
                )
            out.append(Dof(int(item), dirs[0]))
        else:
            out.append(dof(item, name))
    if len(set(out)) != len(out):
        raise ValueError(f"{name} must not repeat a dof; received {[str(d) for d in out]}")
    return tuple(out)


def _grid(r: FRFRecord, band: tuple[float, float] | None) -> np.ndarray:
    if band is None:
        return np.ones(r.freqs.size, dtype=bool)
    return (r.freqs >= band[0]) & (r.freqs <= band[1])


def _describe(f: np.ndarray) -> str:
    if f.size == 0:
        return "no line"
    step = f"step {np.median(np.diff(f)):g} Hz" if f.size > 1 else "1 line"
    return f"{f.size} lines {f[0]:g}-{f[-1]:g} Hz, {step}"


def assemble(
    records: Sequence[FRFRecord],
    rows: Sequence[int | Dof | str],
    cols: Sequence[int | Dof | str],
    *,
    reciprocity: bool = False,
    kind: str | None = None,
    band: tuple[float, float] | None = None,
    duplicates: str = "error",
) -> FRFData:
    """Build the FRF matrix ``H[:, i, j] = H(rows[i], cols[j])`` from single-FRF records.

    Parameters
    ----------
    records : sequence of FRFRecord
        Measured elements, e.g. ``[read_testlab(p) for p in paths]``.
    rows, cols : sequence of int, Dof or str
        Response and excitation dofs of the matrix. An int is a point id (node) whose
        direction is taken from the records (it must be unique there); otherwise give a
        dof such as ``"3:+Z"`` or ``Dof(3, "+Z")``.
    reciprocity : bool
        If True, an element with no measurement is filled from its transpose,
        ``H(i, j) = H(j, i)`` (Maxwell–Betti; it assumes a linear, passive structure and
        collocated, equally oriented transducers). Off by default: reciprocity is an
        assumption about the structure, not a measurement.
    kind : {"receptance", "mobility", "accelerance"}, optional
        Convert every element to this kind. Default: the records' common kind (an error
        if they differ).
    band : (f_lo, f_hi), optional
        Keep only lines with ``f_lo <= f <= f_hi`` (Hz) of each record before the grids
        are compared; use it to combine tests with different spans on their common band.
    duplicates : {"error", "first"}
        What to do when an element is measured more than once (e.g. H(3, 2) by both a
        hammer and a shaker test): raise, or use the first record in ``records`` order
        (the others are listed under ``"alternatives"`` of the element's metadata).

    Returns
    -------
    FRFData
        ``H`` of shape (n_freq, len(rows), len(cols)); unpacks as
        ``H, freqs, metadata``. ``reciprocal`` marks the elements filled by reciprocity;
        ``metadata["elements"]`` tells where every element came from, and
        ``metadata["differences"]`` lists acquisition settings (span, windows, averages,
        sensitivities, …) that differ between the records used.

    Raises
    ------
    ValueError
        Naming the missing ``(row, col)`` elements if the matrix cannot be assembled;
        if an element is measured twice and ``duplicates="error"``; if the records used
        do not share one frequency grid (no interpolation is done: use ``band`` when
        the grids share lines); if kinds differ and ``kind`` is not given.
    """
    if isinstance(records, (str, bytes)) or not isinstance(records, (FRFRecord, Iterable)):
        raise TypeError(f"records must be a non-empty sequence of FRFRecord; received {records!r:.100}")
    recs = list(records) if not isinstance(records, FRFRecord) else [records]
    if not recs or not all(isinstance(r, FRFRecord) for r in recs):
        raise TypeError(f"records must be a non-empty sequence of FRFRecord; received {records!r:.100}")
    if not isinstance(reciprocity, bool):
        raise TypeError(f"reciprocity must be a bool; received {reciprocity!r}")
    v.choice("duplicates", duplicates, DUPLICATES)
    if kind is not None:
        v.choice("kind", kind, v.KINDS)
    if band is not None:
        try:
            lo, hi = (float(b) for b in band)
        except (TypeError, ValueError):
            raise ValueError(f"band must be (f_lo, f_hi) in Hz; received {band!r}") from None
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi):
            raise ValueError(f"band must satisfy 0 <= f_lo < f_hi; received {band!r}")
        band = (lo, hi)

    as_row: dict[int, set[str]] = {}
    as_col: dict[int, set[str]] = {}
    for r in recs:
        as_row.setdefault(r.response.node, set()).add(r.response.direction)
        as_col.setdefault(r.reference.node, set()).add(r.reference.direction)
        if reciprocity:
            as_row.setdefault(r.reference.node, set()).add(r.reference.direction)
            as_col.setdefault(r.response.node, set()).add(r.response.direction)
    R, C = _resolve(rows, "rows", as_row), _resolve(cols, "cols", as_col)

    by_element: dict[tuple[Dof, Dof], list[int]] = {}
    for n, r in enumerate(recs):
        by_element.setdefault((r.response, r.reference), []).append(n)

    chosen: dict[tuple[int, int], tuple[int, str, list[int]]] = {}
    missing, twice = [], []
    for i, r in enumerate(R):
        for j, c in enumerate(C):
            direct = by_element.get((r, c), [])
            if direct:
                if len(direct) > 1 and duplicates == "error":
                    twice.append(
                        f"{_label(r, c)} in " + ", ".join(repr(recs[n].source or n) for n in direct)
                    )
                chosen[i, j] = (direct[0], "measured", direct[1:])
                continue
            mirror = by_element.get((c, r), []) if reciprocity else []
            if mirror:
                if len(mirror) > 1 and duplicates == "error":
                    twice.append(
                        f"{_label(c, r)} in " + ", ".join(repr(recs[n].source or n) for n in mirror)
                    )
                chosen[i, j] = (mirror[0], "reciprocity", mirror[1:])
            else:
                missing.append((r, c))
    if missing:
        hint = ""
        if not reciprocity:
            fillable = [_label(r, c) for r, c in missing if (c, r) in by_element]
            if fillable:
                hint = f"; reciprocity=True would fill {', '.join(fillable)} from the transpose"
        raise ValueError(
            f"cannot assemble the {len(R)}x{len(C)} matrix: no record for "
            f"{', '.join(_label(r, c) for r, c in missing)}{hint}"
        )
    if twice:
        raise ValueError(
            "elements measured more than once: "
            + "; ".join(dict.fromkeys(twice))
            + " (pass only one record per element, or duplicates='first')"
        )

    used = sorted({n for n, _, _ in chosen.values()})
    kinds = {recs[n].kind for n in used}
    if kind is None and len(kinds) > 1:
        raise ValueError(f"records mix kinds {sorted(kinds)}; pass kind= to convert them to one")
    out_kind = kind if kind is not None else kinds.pop()
    ref_n = used[0]
    f_ref = recs[ref_n].freqs[_grid(recs[ref_n], band)]
    if f_ref.size == 0:
        raise ValueError(f"band {band} keeps no line of {recs[ref_n].source or 'record 0'}")
    for n in used[1:]:
        f = recs[n].freqs[_grid(recs[n], band)]
        if not _same(f, f_ref):
            raise ValueError(
                f"records do not share a frequency grid: {recs[ref_n].source or ref_n!r} has "
                f"{_describe(f_ref)}, {recs[n].source or n!r} has {_describe(f)}"
                f"{_common_band(f, f_ref)}; no interpolation is done"
            )

    H = np.empty((f_ref.size, len(R), len(C)), dtype=np.complex128)
    reciprocal = np.zeros((len(R), len(C)), dtype=bool)
    elements, filled = [], []
    for (i, j), (n, via, others) in sorted(chosen.items()):
        rec = recs[n].to(out_kind)
        H[:, i, j] = rec.H[_grid(rec, band)]
        reciprocal[i, j] = via == "reciprocity"
        label = _label(R[i], C[j])
        if reciprocal[i, j]:
            filled.append(f"{label} from {_label(rec.response, rec.reference)}")
        elements.append(
            {
                "i": i,
                "j": j,
                "row": str(R[i]),
                "col": str(C[j]),
                "via": via,
                "measured_as": _label(rec.response, rec.reference),
                "source": rec.source,
                "alternatives": [recs[m].source for m in others],
                "acquisition": rec.acquisition.summary(),
                "applied": list(rec.metadata.get("applied", [])),
                "notes": list(rec.metadata.get("notes", [])),
            }
        )

    differences, notes = _differences(elements), []
    for key, groups in differences.items():
        parts = "; ".join(f"{_show(g['value'])} for {', '.join(g['elements'])}" for g in groups)
        notes.append(f"the records differ in {key}: {parts}")
    for e in elements:
        notes += [f"H({e['row']},{e['col']}): {n}" for n in e["notes"] if not n.startswith("dropped")]
    if filled:
        notes.append("filled by reciprocity (assumed, not measured): " + ", ".join(filled))
    metadata = {
        "kind": out_kind,
        "band": list(band) if band is not None else None,
        "reciprocity": reciprocity,
        "reciprocity_filled": filled,
        "elements": elements,
        "differences": differences,
        "notes": notes,
    }
    metadata = json.loads(json.dumps(metadata))  # JSON types only: lossless through netCDF
    averages = {e["acquisition"].get("averages") for e in elements}  # one common count or None
    n_avg = averages.pop() if len(averages) == 1 else None
    return FRFData(H, f_ref, out_kind, R, C, reciprocal, metadata, n_averages=n_avg)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.size == b.size and bool(np.allclose(a, b, rtol=GRID_RTOL, atol=0.0))


def _common_band(a: np.ndarray, b: np.ndarray) -> str:
    """A hint naming the band where two grids share their lines, if there is one."""
    if a.size == 0 or b.size == 0:
        return ""
    lo, hi = max(a[0], b[0]), min(a[-1], b[-1])
    ina, inb = a[(a >= lo) & (a <= hi)], b[(b >= lo) & (b <= hi)]
    if lo >= hi or not _same(ina, inb):
        return ""
    return f" (their lines coincide on {lo:g}-{hi:g} Hz: pass band=({lo:g}, {hi:g}))"


def _show(value: object) -> str:
    """A window dict as ``Exponential(exponent_percent=100)``; anything else as is."""
    if isinstance(value, dict) and "type" in value:
        params = ", ".join(f"{k}={val:g}" for k, val in value.get("parameters", {}).items())
        return f"{value['type']}({params})"
    return str(value)


def _differences(elements: list[dict]) -> dict[str, list[dict]]:
    """Acquisition fields whose values differ between the elements used."""
    keys: list[str] = []
    for e in elements:
        keys += [k for k in e["acquisition"] if k not in keys]
    out: dict[str, list[dict]] = {}
    for key in keys:
        if key in _PER_FILE:
            continue
        groups: dict[str, list[str]] = {}
        for e in elements:
            value = json.dumps(e["acquisition"].get(key), sort_keys=True)
            groups.setdefault(value, []).append(f"H({e['row']},{e['col']})")
        if len(groups) > 1:
            out[key] = [{"value": json.loads(k), "elements": els} for k, els in groups.items()]
    return out

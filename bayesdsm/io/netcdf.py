"""The package's own netCDF (HDF5, via xarray + h5netcdf) for FRF matrices.

Layout (``format = "bayesdsm-frf"``, ``format_version = 1``): coordinates ``freq``
(Hz), ``row`` and ``col`` (labels ``"3:+Z"``); variables ``H_real`` and ``H_imag``
(float64, dims ``freq, row, col``), ``reciprocal`` (int8, ``row, col``), ``row_node``,
``row_direction``, ``col_node``, ``col_direction``; attributes ``kind``, ``units``,
``convention`` and ``metadata`` (JSON). Every float is stored in float64, so a round
trip is bit-exact; metadata comes back as JSON types (tuples become lists).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .. import _validate as v
from .records import Dof, FRFData

__all__ = ["write_netcdf", "read_netcdf", "is_netcdf", "FORMAT"]

FORMAT = "bayesdsm-frf"
FORMAT_VERSION = 1
_UNITS = {"receptance": "m/N", "mobility": "(m/s)/N", "accelerance": "(m/s^2)/N"}
_CONVENTION = "exp(+jwt); H[k, i, j] = response at row i / force at col j, at freq[k]"


def is_netcdf(path: str | os.PathLike) -> bool:
    """Whether ``path`` starts with the HDF5 signature (netCDF-4)."""
    try:
        with open(path, "rb") as fh:
            return fh.read(8) == b"\x89HDF\r\n\x1a\n"
    except OSError:
        return False


def write_netcdf(data: FRFData, path: str | os.PathLike) -> None:
    """Write an :class:`FRFData` to netCDF-4 (overwrites ``path``).

    Raises
    ------
    TypeError
        If ``data`` is not an ``FRFData`` or its metadata is not JSON-serialisable.
    """
    import xarray as xr

    if not isinstance(data, FRFData):
        raise TypeError(f"data must be an FRFData; received {type(data).__name__}")
    try:
        meta = json.dumps(data.metadata)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"data.metadata must be JSON-serialisable: {exc}") from exc
    from .. import __version__

    rows, cols = [str(r) for r in data.rows], [str(c) for c in data.cols]
    ds = xr.Dataset(
        {
            "H_real": (("freq", "row", "col"), np.ascontiguousarray(data.H.real)),
            "H_imag": (("freq", "row", "col"), np.ascontiguousarray(data.H.imag)),
            "reciprocal": (("row", "col"), data.reciprocal.astype(np.int8)),
            "row_node": ("row", np.array([r.node for r in data.rows], dtype=np.int64)),
            "row_direction": ("row", np.array([r.direction for r in data.rows], dtype=object)),
            "col_node": ("col", np.array([c.node for c in data.cols], dtype=np.int64)),
            "col_direction": ("col", np.array([c.direction for c in data.cols], dtype=object)),
        },
        coords={"freq": ("freq", data.freqs, {"units": "Hz"}), "row": rows, "col": cols},
        attrs={
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "kind": data.kind,
            "units": _UNITS[data.kind],
            "convention": _CONVENTION,
            "metadata": meta,
            "bayesdsm_version": __version__,
        },
    )
    if data.coherence is not None:  # optional: files without it read as None
        ds["coherence"] = (("freq", "row"), np.ascontiguousarray(data.coherence))
    if data.n_averages is not None:
        ds.attrs["n_averages"] = int(data.n_averages)
    ds.to_netcdf(os.fspath(path), engine="h5netcdf")


def read_netcdf(path: str | os.PathLike) -> FRFData:
    """Read what :func:`write_netcdf` wrote, losslessly.

    Raises
    ------
    ValueError
        If the file does not exist, is not a bayesdsm FRF netCDF, or misses or garbles a
        field (a variable, the kind, the metadata JSON); the message names the file.
    """
    import xarray as xr

    path = v.path(path)
    if not Path(path).is_file():
        raise ValueError(f"path: no such file {path!r}")
    try:
        ds = xr.load_dataset(path, engine="h5netcdf")
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable netCDF-4 file ({exc})") from exc
    if ds.attrs.get("format") != FORMAT:
        raise ValueError(
            f"{path}: not a bayesdsm FRF file (format attribute "
            f"{ds.attrs.get('format')!r}, expected {FORMAT!r})"
        )
    if int(ds.attrs.get("format_version", 0)) > FORMAT_VERSION:
        raise ValueError(
            f"{path}: format_version {ds.attrs['format_version']} is newer than "
            f"this bayesdsm reads ({FORMAT_VERSION})"
        )
    try:
        return _frfdata(ds)
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        # json.JSONDecodeError is a ValueError; FRFData's own checks raise ValueError too
        raise ValueError(
            f"{path}: a garbled or incomplete bayesdsm FRF file ({type(exc).__name__}: {str(exc)[:200]})"
        ) from exc


def _frfdata(ds: object) -> FRFData:
    """The FRFData held by a dataset that :func:`write_netcdf` wrote."""
    H = np.empty(ds["H_real"].shape, dtype=np.complex128)
    H.real, H.imag = ds["H_real"].values, ds["H_imag"].values  # exact, keeps signed zeros
    rows = tuple(
        Dof(int(n), str(d))
        for n, d in zip(ds["row_node"].values, ds["row_direction"].values, strict=True)
    )
    cols = tuple(
        Dof(int(n), str(d))
        for n, d in zip(ds["col_node"].values, ds["col_direction"].values, strict=True)
    )
    return FRFData(
        H,
        ds["freq"].values,
        str(ds.attrs["kind"]),
        rows,
        cols,
        ds["reciprocal"].values.astype(bool),
        json.loads(ds.attrs["metadata"]),
        coherence=ds["coherence"].values if "coherence" in ds else None,
        n_averages=int(ds.attrs["n_averages"]) if "n_averages" in ds.attrs else None,
    )

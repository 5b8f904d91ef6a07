"""Measured FRF data: readers, writers, unit conversion and matrix assembly.

``read`` dispatches on the file format (Simcenter Testlab ASCII export, UFF dataset 58,
the package's netCDF) and returns :class:`FRFRecord` s (one FRF element each, SI units,
direction signs applied, with every header field kept); ``assemble`` builds the FRF
matrix asked for by point ids. ``read_npz`` reads a bare matrix (``H``, ``freqs``,
``kind``) from a NumPy ``.npz``; it has no point ids, so ``read`` does not take it.
Heavy dependencies (pyuff, xarray) are imported only by the functions that need them.
"""

from .assemble import assemble
from .dispatch import read
from .netcdf import read_netcdf, write_netcdf
from .npz import read_npz
from .records import Acquisition, Dof, FRFData, FRFRecord, Window, dof
from .testlab import read_testlab
from .uff import read_uff, write_uff
from .units import G, convert_kind, frf_unit

__all__ = [
    "read",
    "read_testlab",
    "read_uff",
    "write_uff",
    "read_netcdf",
    "write_netcdf",
    "read_npz",
    "assemble",
    "convert_kind",
    "frf_unit",
    "G",
    "Dof",
    "dof",
    "Window",
    "Acquisition",
    "FRFRecord",
    "FRFData",
]

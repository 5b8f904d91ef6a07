"""Analysis pipelines behind the command line, callable from Python.

- :mod:`~bayesdsm.pipeline.identify_run`: :func:`run_identify` (files → assembled
  matrix → diagnosis, DSM, posterior, criticism → JSON, markdown, plots, netCDF).
- :mod:`~bayesdsm.pipeline.campaign`: that chain on every file group × point set, one
  folder per job and a summary, serially or on a Dask cluster.
- :mod:`~bayesdsm.pipeline.demo`: :func:`run_demo`, the seed's 4-dof chain (a simulated
  test by default, :func:`acquired_data`; idealised iid noise, :func:`demo_data`).
- :mod:`~bayesdsm.pipeline.outputs`: the JSON and plots of ``bayesdsm diagnose`` and
  ``bayesdsm advise``.

Nothing here prints; the command line (:mod:`bayesdsm.cli`) prints what they return.
"""

from .demo import acquired_data, demo_data, run_demo
from .identify_run import IdentifyOptions
from .identify_run import run as run_identify
from .outputs import write_advice, write_diagnosis

__all__ = [
    "IdentifyOptions",
    "run_identify",
    "run_demo",
    "demo_data",
    "acquired_data",
    "write_diagnosis",
    "write_advice",
]

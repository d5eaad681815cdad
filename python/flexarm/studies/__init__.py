"""Studies: many runs and what they show.

* :mod:`flexarm.studies.batch` (``flexarm.batch``) -- many configurations on all cores
  (:func:`run_batch`, threads, the GIL released);
* :mod:`flexarm.studies.sweeps` (``flexarm.sweeps``) -- parameter grids and Monte Carlo samples, locally
  or on a Dask cluster (:func:`sweep`), the engine; the specification in
  :mod:`flexarm.studies.sweep_spec`, the table and the resumable store in :mod:`flexarm.studies.sweep_store`;
* :mod:`flexarm.studies.reproduce` (``flexarm.reproduce``) -- the paper's claims, rerun and checked
  (``flexarm reproduce``).
"""
from .batch import RECORD_MODES, run_batch
from .sweeps import (DEFAULT_METRICS, DISTRIBUTIONS, STATUSES, SpecError, SweepError, SweepStore, SweepTable,
                     known_metrics, load_spec, sweep)

__all__ = ["run_batch", "RECORD_MODES", "sweep", "SweepTable", "SweepStore", "SpecError", "SweepError", "load_spec",
           "DEFAULT_METRICS", "DISTRIBUTIONS", "STATUSES", "known_metrics"]

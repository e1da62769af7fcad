"""Studies built on many runs: perturbations, sweeps, robustness reports.

- :mod:`~hedgedyn.studies.perturbations`: scenario families (disturbances, sensor models,
  parameter uncertainty, initial offsets) with their documented ranges, and the runs they
  make;
- :mod:`~hedgedyn.studies.batch`: many rows through one function in batches, on every core
  (a process pool) or on Dask;
- :mod:`~hedgedyn.studies.sweep`: controllers x scenarios into one table, resumable, in this
  process, a process pool or Dask;
- :mod:`~hedgedyn.studies.robustness`: summaries, paired comparisons and plots of a sweep;
- :mod:`~hedgedyn.studies.sensitivity`: Morris screening and Sobol indices (with bootstrap
  intervals) of the Table 1 outcome over the assumed parameters.
"""

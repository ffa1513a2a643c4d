"""Parameter sweeps: many variants of a scenario on Dask, results as a Parquet dataset.

``pathfollow sweep SWEEP.toml|NAME`` (:mod:`pathfollow.cli.sweep_cmd`). A sweep file names
a base scenario and the axes to vary (:mod:`pathfollow.sweep.definition`); variants of one
compiled structure run as vmapped batches, one Dask task each
(:mod:`pathfollow.sweep.execution`); every variant is one row of ``<out>/rows/*.parquet``
(:mod:`pathfollow.sweep.results`). Needs the ``sweep`` extra (dask, pyarrow).

Importing this package imports neither JAX nor Dask.
"""

from __future__ import annotations

from pathfollow.sweep.definition import builtin_sweeps, load_sweep, sweep_from_mapping
from pathfollow.sweep.variants import Sweep, Variant

__all__ = ["Sweep", "Variant", "builtin_sweeps", "load_sweep", "sweep_from_mapping"]

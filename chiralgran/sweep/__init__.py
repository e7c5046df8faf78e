"""Parameter sweeps: many independent scenes on a local process pool or a dask cluster,
resumable, into one HDF5 results table (docs/data.md, "Sweep files").

>>> import chiralgran as cg
>>> rep = cg.sweep.run("scene.toml", {"model.eps": [0.3, 0.6], "drive.phase": [0.0, 1.57]},
...                    "spin", "spin.h5", protocol={"equilibrate": 200, "average": 100})
>>> t = cg.sweep.load("spin.h5")                 # one row per point
>>> cg.sweep.aggregate(t, by=["model.eps"], value="Omega")   # mean +- sem over phases

Modules: :mod:`~chiralgran.sweep.grid` (axes and point ids), :mod:`~chiralgran.sweep.spec`
(checking a sweep, SWEEP.toml), :mod:`~chiralgran.sweep.point` (one point, in a worker),
:mod:`~chiralgran.sweep.executor` (where points run), :mod:`~chiralgran.sweep.store` (the
HDF5 store, atomic rewrites), :mod:`~chiralgran.sweep.table` (reading it),
:mod:`~chiralgran.sweep.driver` (the loop: skip, submit, record).
"""
from .driver import SweepInterrupted, SweepReport, execute, run
from .executor import SerialExecutor, executor_for, local_pool
from .grid import Grid, SweepError
from .point import evaluate, provenance
from .spec import Sweep, load_sweep, parse_sweep
from .store import ResultStore
from .table import Table, aggregate, load

__all__ = [
           "Grid",
           "ResultStore",
           "SerialExecutor",
           "Sweep",
           "SweepError",
           "SweepInterrupted",
           "SweepReport",
           "Table",
           "aggregate",
           "evaluate",
           "execute",
           "executor_for",
           "load",
           "load_sweep",
           "local_pool",
           "parse_sweep",
           "provenance",
           "run",
]

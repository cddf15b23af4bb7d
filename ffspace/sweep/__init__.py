"""Sweeps: families of space problems solved with multi-start on Dask.

``spec`` reads sweep files, ``points`` makes the points and tasks,
``starts`` the random initial guesses, ``tasks`` what runs on a worker,
``_solve`` the one call into the solver, ``store`` the results table,
``runner`` the Dask driver, ``plots`` the map and trade-off figures.
"""

from .points import Point, Task, sweep_points, sweep_tasks
from .runner import SweepSummary, open_client, run_sweep
from .spec import Axis, SweepSpec, apply_overrides, load_sweep, parse_sweep
from .store import ResultsStore, best_rows

__all__ = ["Axis", "SweepSpec", "load_sweep", "parse_sweep", "apply_overrides", "Point", "Task", "sweep_points",
           "sweep_tasks", "SweepSummary", "run_sweep", "open_client", "ResultsStore", "best_rows"]

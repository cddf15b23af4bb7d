"""ffspace.space: the free-floating manipulation layer, where model and optimiser meet.

Problem files (:mod:`.problem_file`), objectives (:mod:`.objectives`), the
full and reduced transcriptions of a planar servicer (:mod:`.formulation`),
the end-to-end solve and results directory (:mod:`.planner`), the
transpose-Jacobian baseline (:mod:`.baseline`), the paper's study
(:mod:`.reproduce`) and the spatial (6-DoF) base (:mod:`.spatial`).  See
``docs/space.md``.
"""

from .objectives import OBJECTIVE_TERMS, ObjectiveSpec, parse_objective
from .planner import (SpaceSolution, load_context, run_baseline, solve_space_problem,
                      write_solution_dir)
from .problem_file import SpaceProblem, load_problem

__all__ = [
    "OBJECTIVE_TERMS",
    "ObjectiveSpec",
    "parse_objective",
    "SpaceProblem",
    "load_problem",
    "SpaceSolution",
    "load_context",
    "solve_space_problem",
    "run_baseline",
    "write_solution_dir",
]

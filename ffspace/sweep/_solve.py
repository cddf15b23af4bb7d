"""The one call from a sweep into the solver: :func:`solve_point`.

Everything a sweep task needs of the planner goes through this module, so
that a change of the solver's public API (the planar and 6-DoF pipelines are
being merged) is one edit here.  It runs on a Dask worker: the problem file
arrives as text and the URDF (and meshes) as bytes, and they are written into
a fresh temporary folder, so workers need no shared filesystem.

Multi-start.  Start 0 is the solver's own guess (the straight line in joint
space).  The planar API cannot take another guess today
(``solve_space_problem(..., guess=...)`` passes ``guess`` twice to
:func:`ffspace.ocp.solve` and raises ``TypeError``), so for starts ``>= 1``
:func:`_solve_planar` builds the OCP with the public
:func:`ffspace.space.formulation.build_planar_ocp` and calls
:func:`ffspace.ocp.solve` itself with the random guess, then wraps the result
exactly as ``solve_space_problem`` does.  The spatial API takes a guess
(anything with a ``solution`` attribute that :func:`ffspace.ocp.solve`
accepts), so the spatial path needs no such detour.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from .starts import random_joint_path

__all__ = ["solve_point", "check_problem_texts", "PROBLEM_NAME"]

#: File name of the problem file inside a task's folder.
PROBLEM_NAME = "problem.toml"
#: Samples of the guess in time (as the planner's own guess).
_N_GUESS = 41


def solve_point(problem_toml_text: str, files: dict[str, bytes], start: int = 0, seed: int = 0,
                solution_files: bool = False) -> dict[str, Any]:
    """Solve one problem file from a fresh folder and summarise it as a results row.

    Parameters
    ----------
    problem_toml_text
        The problem file (TOML text) with the sweep's overrides applied; its
        ``model.urdf`` names a file of ``files``.
    files
        Relative path -> content of every other file the problem needs (the
        URDF, its meshes).
    start
        0: the solver's straight-line guess; ``k >= 1``: a random joint path
        (see :func:`ffspace.sweep.starts.random_joint_path`) drawn with ``seed``.
    seed
        Seed of start ``k``'s random path.
    solution_files
        Also return the solution directory's files (``solution.json``,
        ``trajectory.csv``) as bytes under ``"files"``.

    Returns
    -------
    dict
        ``status``, ``verified``, ``objective``, ``objective_name``,
        ``attitude_final_rad``, ``attitude_peak_rad``, ``reaction_peak_Nm``,
        ``nlp_iterations``, ``mesh_iterations``, ``build_s``, ``solve_s``,
        ``task_s`` (wall time of this call), ``cpu_s`` (its CPU time), and
        ``files`` on request.

    Raises
    ------
    FFSpaceError
        On a bad problem file or URDF (the sweep records it as the row's reason).
    """
    from ..space.problem_file import is_spatial_problem_file

    t_start = time.perf_counter()
    cpu_start = time.process_time()
    with tempfile.TemporaryDirectory(prefix="ffspace-task-") as tmp:
        folder = Path(tmp)
        for rel, content in files.items():
            target = folder / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(content)
        path = folder / PROBLEM_NAME
        path.write_text(problem_toml_text, encoding="utf-8")
        if is_spatial_problem_file(path):
            row, writer = _solve_spatial(path, start, seed)
        else:
            row, writer = _solve_planar(path, start, seed)
        if solution_files:
            out = folder / "solution"
            writer(out)
            row["files"] = {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.is_file()}
    row["task_s"] = time.perf_counter() - t_start
    # CPU seconds of this process: on a shared machine the wall time is mostly waiting for a core
    row["cpu_s"] = time.process_time() - cpu_start
    return row


def _row(rec: dict) -> dict[str, Any]:
    """The sweep's columns from a ``solution.json`` record."""
    metrics = rec.get("metrics") or {}
    # the peak reaction moment on the base at the shoulder: |tau_r| planar, |m| spatial
    reaction_peak = metrics.get("peak_abs_tau_r", metrics.get("peak_m_shoulder"))
    mesh = rec.get("mesh") or {}
    history = mesh.get("history") or []
    timing = rec.get("timing") or {}
    return {
        "status": str(rec["status"]),
        "verified": bool(rec["verified"]),
        "objective": _float(rec.get("objective")),
        "objective_name": str(rec.get("objective_name")),
        "attitude_final_rad": _float(rec["attitude"]["final_rad"]),
        "attitude_peak_rad": _float(rec["attitude"]["max_abs_rad"]),
        "reaction_peak_Nm": _float(reaction_peak),
        "nlp_iterations": int(sum(int(h.get("nlp_iterations") or 0) for h in history)),
        "mesh_iterations": int(mesh.get("iterations") or len(history)),
        "build_s": _float(timing.get("build_s")),
        "solve_s": _float(timing.get("solve_s")),
    }


def _float(value: Any) -> float:
    return float("nan") if value is None else float(value)


def _joint_guess(ocp, joints, x_line: np.ndarray, t_s: np.ndarray, qf_joint: np.ndarray,
                 seed: int) -> np.ndarray:
    """Replace the joint columns of a straight-line state guess by a random path."""
    names = list(ocp.states)
    iq = [names.index(f"q:{j}") for j in joints]
    iv = [names.index(f"v:{j}") for j in joints]
    rng = np.random.default_rng(seed)
    q, v = random_joint_path(t_s, x_line[0, iq], qf_joint, ocp.x_lb[iq], ocp.x_ub[iq], rng)
    x = x_line.copy()
    x[:, iq] = q
    x[:, iv] = np.clip(v, ocp.x_lb[iv], ocp.x_ub[iv])
    return x


def _solve_planar(path: Path, start: int, seed: int):
    from ..space.planner import load_context, solve_space_problem, write_solution_dir
    from ..space.problem_file import load_problem

    problem = load_problem(path)
    context = load_context(problem)
    if start == 0:
        result = solve_space_problem(problem, context=context)
    else:
        result = _solve_planar_guess(problem, context, seed)
    return _row(result.record()), (lambda out: write_solution_dir(out, result, plots=False))


def _solve_planar_guess(problem, context, seed: int):
    """``solve_space_problem`` with a random joint-path guess (its own ``guess=`` is broken)."""
    from ..ocp import Mesh, MeshRefinement, VerifyOptions, solve
    from ..space.formulation import build_planar_ocp
    from ..space.motion import evaluate_motion
    from ..space.planner import N_SAMPLES, SpaceSolution
    from ..space.results import contract_status

    t_begin = time.perf_counter()
    tr = build_planar_ocp(problem, context.coords, context.joint_names, context.position_limits,
                          context.effort_limits, None)
    opts = problem.solver
    t_s = np.linspace(problem.t0, problem.tf, _N_GUESS)
    x_line, u_line = tr.guess(t_s)
    qf = np.array([problem.final["joints"][j] for j in context.joint_names])
    x_g = _joint_guess(tr.ocp, context.joint_names, x_line, t_s, qf, seed)
    options: dict[str, Any] = {}
    if opts.verify_tolerance is not None:
        options["verify"] = VerifyOptions(state_tol=float(opts.verify_tolerance))
    ocp_build_s = time.perf_counter() - t_begin
    sol = solve(tr.ocp, mesh=Mesh.uniform(opts.intervals, opts.degree), solver=opts.nlp_solver,
                refine=MeshRefinement(tol=opts.tolerance, max_iterations=opts.max_mesh_iterations,
                                      switch_times=opts.switch_times),
                guess={"t": t_s, "x": x_g, "u": u_line}, **options)
    t = np.linspace(problem.t0, problem.tf, N_SAMPLES)
    q, v = tr.to_full(t, np.asarray(sol.x(t), dtype=float))
    motion = evaluate_motion(context.coords, context.ee_frame, t, q, v, np.asarray(sol.u(t), dtype=float),
                             label=problem.objective.name)
    build_s = context.build_s + ocp_build_s + float(sol.timing.get("build_s", 0.0) or 0.0)
    timing = {"build_s": build_s, "solve_s": float(sol.timing.get("solve_s", 0.0) or 0.0),
              "total_s": context.build_s + time.perf_counter() - t_begin}
    return SpaceSolution(problem=problem, context=context, transcription=tr, solution=sol, motion=motion,
                         status=contract_status(sol), timing=timing)


def _solve_spatial(path: Path, start: int, seed: int):
    from ..space.spatial import solve_spatial_file, write_spatial_solution_dir

    if start == 0:
        result = solve_spatial_file(path)
    else:
        result = _solve_spatial_guess(path, seed)
    return _row(result.record()), (lambda out: write_spatial_solution_dir(out, result))


def _solve_spatial_guess(path: Path, seed: int):
    from ..dynamics import SymbolicDynamics
    from ..model import load_servicer
    from ..space.spatial import build_spatial_ocp, load_spatial_problem, solve_spatial_problem

    problem, target, pose0 = load_spatial_problem(path)
    servicer = load_servicer(problem.urdf, base=problem.base, ee_frame=problem.ee_frame)
    dynamics = SymbolicDynamics(servicer.model)
    # built once more inside solve_spatial_problem: the guess needs its layout and bounds
    tr = build_spatial_ocp(problem, servicer, dynamics, ee_target=target, base_pose0=pose0)
    t_s = np.linspace(problem.t0, problem.tf, _N_GUESS)
    x_line, u_line = tr.guess(t_s)
    nq = servicer.model.nq
    n_arm = len(tr.joint_names)
    iq = np.arange(nq - n_arm, nq)
    iv = np.arange(nq + servicer.model.nv - n_arm, nq + servicer.model.nv)
    rng = np.random.default_rng(seed)
    ocp = tr.ocp
    q, v = random_joint_path(t_s, x_line[0, iq], x_line[-1, iq], ocp.x_lb[iq], ocp.x_ub[iq], rng)
    x_g = x_line.copy()
    x_g[:, iq] = q
    x_g[:, iv] = np.clip(v, ocp.x_lb[iv], ocp.x_ub[iv])
    guess = SimpleNamespace(solution={"t": t_s, "x": x_g, "u": u_line})
    return solve_spatial_problem(problem, servicer, dynamics, ee_target=target, base_pose0=pose0, guess=guess)


def check_problem_texts(problem_toml_texts: list[str], files: dict[str, bytes]) -> None:
    """Read each problem file as the solver would, without solving (the driver's check before submitting).

    Parameters
    ----------
    problem_toml_texts
        Problem files (TOML text), each naming files of ``files``.
    files
        Relative path -> content (the URDF and meshes).

    Raises
    ------
    FFSpaceError
        The first bad file's problem (a key the problem file format does not
        have, a value out of range, ...) as the loader words it, prefixed with
        ``"point N: "`` (N its index in ``problem_toml_texts``).
    """
    from ..errors import FFSpaceError
    from ..space.problem_file import is_spatial_problem_file, load_problem
    from ..space.spatial import load_spatial_problem

    with tempfile.TemporaryDirectory(prefix="ffspace-check-") as tmp:
        folder = Path(tmp)
        for rel, content in files.items():
            target = folder / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(content)
        path = folder / PROBLEM_NAME
        for i, text in enumerate(problem_toml_texts):
            path.write_text(text, encoding="utf-8")
            try:
                if is_spatial_problem_file(path):
                    load_spatial_problem(path)
                else:
                    load_problem(path)
            except FFSpaceError as exc:
                message = str(exc).replace(str(path), "the point's problem file")
                raise FFSpaceError(f"point {i}: {message}") from None

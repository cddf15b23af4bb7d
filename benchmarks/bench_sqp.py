"""Benchmark: ffspace's SQP on ProxQP (``sqp-proxqp``) against IPOPT, same run.

Prints medians over ``--repeat`` runs, per problem and solver: NLP time
(``solve_s``, all meshes), meshes, NLP iterations, QP solves, ProxQP
iterations, time per QP, and where the SQP's time goes (QP solves, function
and derivative evaluations, the inertia tests' sparse LUs and their count, the
rest: Python bookkeeping, line search), and
the objective (relative difference to IPOPT's).

* the paper's problem (``problems/crain_ulrich.toml``) to a verified optimum
  under its own settings (mesh refinement to 1e-6, switch times), for each
  ``--objectives``;
* ``--casadi``: the same with CasADi's ``sqpmethod`` + ``proxqp`` plugin
  (``sqpmethod-proxqp``, L-BFGS) on the paper's first mesh only (it takes
  minutes on the whole refinement);
* ``--ur5``: the UR5 on a 100 kg servicer (``examples/ur5_servicer.toml``,
  6-DoF arm on a spatial base), least effort;
* ``--resolve``: warm-started re-solves, where an SQP's warm start pays: a
  sweep of 10 targets of a path-constrained pendulum (``th(tf)`` = 1.00,
  1.01, ...; |om| <= 1; 4 x 10 LG points), each NLP started from the previous
  one's primal-dual solution (IPOPT with its warm-start options).

Run from the repository root::

    python benchmarks/bench_sqp.py [--repeat 3] [--objectives shoulder effort] [--ur5] [--casadi]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "problems" / "crain_ulrich.toml"
OBJECTIVES = ["shoulder", "base_com", "attitude", "effort", "attitude_final + 1e-5*effort"]


class _SQPStats:
    """Collects the stats of every SQP solver object made while it is active (one per mesh)."""

    def __init__(self):
        self.made = []

    def __enter__(self):
        from ffspace.ocp import solvers

        self._orig = solvers.SOLVERS["sqp-proxqp"]

        def make(nlp, options, verbose):
            fn = self._orig(nlp, options, verbose)
            self.made.append(fn)
            return fn

        solvers.SOLVERS["sqp-proxqp"] = make
        return self

    def __exit__(self, *exc):
        from ffspace.ocp import solvers

        solvers.SOLVERS["sqp-proxqp"] = self._orig

    def totals(self) -> dict:
        keys = ("n_qp", "n_qp_iter", "t_qp", "t_eval", "t_inertia", "t_wall", "n_qp_cold", "n_regularised", "n_soc",
                "n_inertia")
        out = {k: 0.0 for k in keys}
        for fn in self.made:
            st = fn.stats()
            for k in keys:
                out[k] += float(st.get(k, 0.0))
        return out


def _paper(objective: str, solver: str, **settings):
    from ffspace.space import load_problem, solve

    problem = load_problem(PAPER, objective=objective).with_solver(nlp_solver=solver, **settings)
    with _SQPStats() as rec:
        start = time.perf_counter()
        result = solve(problem)
        wall = time.perf_counter() - start
    sol = result.solution
    return _row(sol, wall, rec, result.status)


def _row(sol, wall, rec, status):
    t = rec.totals()
    return {"solve_s": float(sol.timing["solve_s"]), "wall_s": wall, "meshes": len(sol.mesh_history),
            "iters": sol.iterations, "J": float(sol.objective), "status": status, **t}


def _ur5(solver: str):
    import importlib.metadata

    from ffspace.cli import main as ffspace_main
    from ffspace.space import load_context, load_problem, solve

    out = Path("/tmp") / "ffspace_bench_sqp_ur5"
    out.mkdir(parents=True, exist_ok=True)
    urdf = out / "servicer.urdf"
    if not urdf.exists():
        dist = importlib.metadata.distribution("example-robot-data")
        arm = Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")) / "ur_description/urdf/ur5_robot.urdf"
        ffspace_main(["mount", str(arm), "--base-mass", "100", "--base-inertia", "16", "16", "16",
                      "--mount-xyz", "0", "0", "0.5", "--spatial", "-o", str(urdf)])
    problem = load_problem(ROOT / "examples" / "ur5_servicer.toml", objective="effort", urdf=urdf)
    problem = problem.with_solver(nlp_solver=solver)
    context = load_context(problem)  # model and dynamics: not the solvers' time
    with _SQPStats() as rec:
        start = time.perf_counter()
        res = solve(problem, context)
        wall = time.perf_counter() - start
    return _row(res.solution, wall, rec, res.status)


def _resolve(solver: str, n_targets: int = 10) -> dict:
    """Sweep of the pendulum's target angle, each NLP warm-started from the previous solution."""
    import casadi as ca
    import numpy as np

    from ffspace.ocp import Mesh, OptimalControlProblem
    from ffspace.ocp.solvers import make_solver, solver_outcome
    from ffspace.ocp.guess import guess_nodes
    from ffspace.ocp.transcription import Transcription

    problem = OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], -ca.sin(x[0]) + u[0]), states=["th", "om"],
        controls=["tau"], lagrange=lambda x, u, p, t: 0.5 * u[0] ** 2, tf=3.0, x0=[0, 0], xf=[1.0, 0],
        path=lambda x, u, p, t: x[1], path_ub=1.0, path_lb=-1.0)
    mesh = Mesh.uniform(4, 10)
    tr = Transcription(problem, mesh, guess_nodes(problem, mesh, None)[0])
    warm = {"ipopt": {"warm_start_init_point": "yes", "mu_init": 1e-6, "warm_start_bound_push": 1e-9,
                      "warm_start_mult_bound_push": 1e-9, "warm_start_slack_bound_push": 1e-9,
                      "warm_start_bound_frac": 1e-9, "warm_start_slack_bound_frac": 1e-9}}
    fn = make_solver(solver, dict(tr.nlp, expand=tr.expand, derivatives=tr.derivatives),
                     warm if solver == "ipopt" else None)
    lbz, ubz = tr.bounds_scaled()
    i_end = (tr.layout.n_points - 1) * problem.nx  # th(tf) in z
    res = fn(x0=tr.z0, lbx=lbz, ubx=ubz, lbg=tr.lbg, ubg=tr.ubg)
    iters, t_total, qps = 0, 0.0, 0
    for k in range(1, n_targets + 1):
        target = (1.0 + 0.01 * k - tr.z_shift[i_end]) / tr.z_scale[i_end]
        lbz[i_end] = ubz[i_end] = target
        start = time.perf_counter()
        res = fn(x0=res["x"], lbx=lbz, ubx=ubz, lbg=tr.lbg, ubg=tr.ubg, lam_x0=res["lam_x"], lam_g0=res["lam_g"])
        t_total += time.perf_counter() - start
        ok, status, it = solver_outcome(fn)
        assert ok, status
        iters += it
        qps += int(fn.stats().get("n_qp", 0))
    return {"solve_s": t_total, "iters": iters, "n_qp": qps, "J": float(res["f"]) * tr.obj_scale}


def _median(rows: list[dict]) -> dict:
    out = dict(rows[0])
    for k, v in rows[0].items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            out[k] = statistics.median(r[k] for r in rows)
    return out


def _print(label: str, solver: str, r: dict, ref: dict | None) -> None:
    rel = abs(r["J"] - ref["J"]) / max(1e-300, abs(ref["J"])) if ref else 0.0
    sqp = solver != "ipopt" and r["n_qp"] > 0
    qp = (f"{int(r['n_qp']):5d} {int(r['n_qp_iter']):7d} {1e3 * r['t_qp'] / max(1, r['n_qp']):8.1f} "
          f"{r['t_qp']:6.2f} {r['t_eval']:6.2f} {r['t_inertia']:6.2f} {int(r['n_inertia']):4d} "
          f"{max(0.0, r['t_wall'] - r['t_qp'] - r['t_eval'] - r['t_inertia']):6.2f}"
          if sqp else f"{'':5s} {'':7s} {'':8s} {'':6s} {'':6s} {'':6s} {'':4s} {'':6s}")
    ratio = f"{r['solve_s'] / ref['solve_s']:6.1f}x" if ref else f"{'':7s}"
    print(f"  {label:30s} {solver:16s} {r['solve_s']:8.2f} {ratio} {int(r['meshes']):3d} {int(r['iters']):5d} "
          f"{qp} {r['J']:18.12g} {rel:8.1e} {r['status']}", flush=True)


def _header(title: str) -> None:
    print(title)
    print(f"  {'problem':30s} {'solver':16s} {'NLP s':>8s} {'/ipopt':>7s} {'msh':>3s} {'iters':>5s} "
          f"{'QPs':>5s} {'QP its':>7s} {'ms/QP':>8s} {'QP s':>6s} {'eval s':>6s} {'LU s':>6s} {'LUs':>4s} {'rest s':>6s} "
          f"{'J':>18s} {'rel.dJ':>8s} status")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--objectives", nargs="*", default=OBJECTIVES)
    parser.add_argument("--ur5", action="store_true", help="also the UR5 on a spatial base")
    parser.add_argument("--casadi", action="store_true", help="also CasADi's sqpmethod + proxqp, first mesh")
    parser.add_argument("--resolve", action="store_true", help="also warm-started re-solves (a sweep)")
    parser.add_argument("--only-resolve", action="store_true", help="only the re-solve table")
    args = parser.parse_args(argv)
    if args.resolve or args.only_resolve:
        print("warm-started re-solves: pendulum, 10 targets, 4 x 10 LG points (sum over the sweep)")
        print(f"  {'solver':12s} {'NLP s':>8s} {'iters':>6s} {'QPs':>5s} {'J last':>18s}")
        for solver in ("ipopt", "sqp-proxqp"):
            r = _median([_resolve(solver) for _ in range(args.repeat)])
            print(f"  {solver:12s} {r['solve_s']:8.3f} {int(r['iters']):6d} {int(r['n_qp']):5d} {r['J']:18.12g}",
                  flush=True)
        if args.only_resolve:
            return 0

    _paper("shoulder", "ipopt", max_mesh_iterations=0)  # plugin loading and first imports, not timed
    _header("paper problem (problems/crain_ulrich.toml), mesh refinement to 1e-6, to a verified optimum")
    for objective in args.objectives:
        ref = _median([_paper(objective, "ipopt") for _ in range(args.repeat)])
        _print(objective, "ipopt", ref, None)
        r = _median([_paper(objective, "sqp-proxqp") for _ in range(args.repeat)])
        _print(objective, "sqp-proxqp", r, ref)
    if args.casadi:
        _header("paper problem, first mesh only (4 x 10 LG points), shoulder")
        ref = _median([_paper("shoulder", "ipopt", max_mesh_iterations=0) for _ in range(args.repeat)])
        _print("shoulder, 1 mesh", "ipopt", ref, None)
        r = _median([_paper("shoulder", "sqp-proxqp", max_mesh_iterations=0) for _ in range(args.repeat)])
        _print("shoulder, 1 mesh", "sqp-proxqp", r, ref)
        r = _median([_paper("shoulder", "sqpmethod-proxqp", max_mesh_iterations=0) for _ in range(args.repeat)])
        _print("shoulder, 1 mesh", "sqpmethod-proxqp", r, ref)
    if args.ur5:
        _header("UR5 on a 100 kg servicer (examples/ur5_servicer.toml), effort")
        ref = _median([_ur5("ipopt") for _ in range(args.repeat)])
        _print("ur5 effort", "ipopt", ref, None)
        r = _median([_ur5("sqp-proxqp") for _ in range(args.repeat)])
        _print("ur5 effort", "sqp-proxqp", r, ref)
    return 0


if __name__ == "__main__":
    sys.exit(main())

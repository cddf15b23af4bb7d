"""Benchmark: the two dynamics backends in the optimiser (issue 11, item 4).

Run from the repository root::

    python benchmarks/bench_backends.py [--repeat N] [--robots paper ur5 xarm7]

Robots: the paper's 2-link servicer (planar base, ``problems/crain_ulrich.toml``), a UR5
(6 DoF) and an xArm7 (7 DoF) on a 300 kg free-flying base (``benchmarks/problems/
{ur5,xarm7}_joint.toml``; the servicer URDFs are written by ``own_arm_servicers.py`` when
missing).  Every problem is solved for least effort (``--objective effort``), pose to pose.

Three tables of medians over ``--repeat`` runs:

1. **functions** per backend and robot: SX instructions (``n_instructions``, exact) and
   time per evaluation inside one ``Function.map`` of 200 (us) of M, nle, forward dynamics
   (own: Cholesky on SX; pinocchio: ABA), their Jacobians by CasADi's AD, and
   ``aba_derivatives`` (own: AD of forward dynamics; pinocchio: Pinocchio's analytical
   ``computeABADerivatives``);
2. **NLP** per backend and robot: model build s (``load_context``: URDF, dynamics,
   formulation; the own backend builds its expressions lazily, during the transcription,
   so they count in NLP s), NLP build s and solve s (solution.json's ``build_s``/``solve_s``,
   all meshes), the CPU s of the whole ``solve`` call (this process; less sensitive than
   wall time to other load on a shared machine), IPOPT iterations (summed over meshes),
   meshes, the optimum J, and the SX instructions and time per evaluation (one node, in a
   map of 200) of the per-node constraint Jacobian and Lagrangian Hessian the transcription differentiates
   (:mod:`ffspace.ocp._derivatives`; the NLP evaluates them once per LG point and
   iteration), and CasADi's accounting of the CPU s spent in the NLP's constraint Jacobian
   (``jac_g s``) and Lagrangian Hessian (``hess s``) callbacks of the last mesh's solve;
3. **analytical ABA derivatives in the NLP** (spatial robots): the same solve with the
   node Jacobian's forward-dynamics rows taken from the pinocchio backend's
   ``aba_derivatives`` (``jac``; for the own backend too: its dynamics, Pinocchio's
   derivatives), and also the node Hessian as the AD Jacobian of those analytical first
   derivatives (``jac+hess``), against CasADi's AD of the inlined forward dynamics (``AD``).  Each
   replacement is checked against the AD node function at random points before it is
   used (same sparsity, same values to 1e-9 relative), and the optimum must be the same.

The planar formulation does not call forward dynamics (it eliminates the base
translation and solves the reduced ``M`` itself, see ``docs/explanation/formulations.md``), so table 3 has no
planar row.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from ffspace.dynamics import SymbolicDynamics  # noqa: E402
from ffspace.ocp import _derivatives  # noqa: E402
from ffspace.space import load_context, load_problem, solve  # noqa: E402

from bench_dynamics import N_MAP, _per_eval_us  # noqa: E402  (one timing of a mapped function)

#: robot label -> problem file
ROBOTS = {
    "paper": ROOT / "problems" / "crain_ulrich.toml",
    "ur5": ROOT / "benchmarks" / "problems" / "ur5_joint.toml",
    "xarm7": ROOT / "benchmarks" / "problems" / "xarm7_joint.toml",
}
BACKENDS = ("own", "pinocchio")
_IDENTITY_POSE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


# -- table 1: the functions ----------------------------------------------------------------

def _functions(dyn: SymbolicDynamics) -> dict[str, ca.Function]:
    q, v, tau = ca.SX.sym("q", dyn.nq), ca.SX.sym("v", dyn.nv), ca.SX.sym("tau", dyn.nv)
    M = dyn.mass_matrix(q)
    nle = dyn.nonlinear_effects(q, v)
    a = dyn.forward_dynamics(q, v, tau)
    return {
        "M": dyn.mass_matrix,
        "nle": dyn.nonlinear_effects,
        "fd": dyn.forward_dynamics,
        "dM/dq": ca.Function("jac_M", [q], [ca.jacobian(ca.vec(M), q)], ["q"], ["J"]),
        "dnle/d(q,v)": ca.Function("jac_nle", [q, v], [ca.jacobian(nle, ca.vertcat(q, v))], ["q", "v"], ["J"]),
        "dfd/d(q,v,tau)": ca.Function("jac_fd", [q, v, tau], [ca.jacobian(a, ca.vertcat(q, v, tau))],
                                      ["q", "v", "tau"], ["J"]),
        "aba_derivatives": dyn.aba_derivatives,
    }


def functions_table(contexts: dict[tuple[str, str], Any], repeat: int) -> None:
    """Print table 1 for the dynamics of ``contexts[(robot, backend)]``."""
    print(f"1. Functions: n_instructions and time per evaluation in a map of {N_MAP} (median of {repeat}), us")
    header = f"{'robot':<7s} {'nq':>3s} {'nv':>3s} {'quantity':<16s}"
    for b in BACKENDS:
        header += f" {b + ' n_instr':>17s} {b + ' us':>13s}"
    print(header)
    rng = np.random.default_rng(0)
    for robot in dict.fromkeys(r for r, _ in contexts):
        dyns = {b: contexts[(robot, b)].dynamics for b in BACKENDS if (robot, b) in contexts}
        model = next(iter(dyns.values())).model
        pin.seed(0)
        q = pin.randomConfiguration(model, np.clip(model.lowerPositionLimit, -np.pi, np.pi),
                                    np.clip(model.upperPositionLimit, -np.pi, np.pi))
        values = {"q": q, "v": rng.standard_normal(model.nv), "tau": rng.standard_normal(model.nv)}
        fns = {b: _functions(d) for b, d in dyns.items()}
        for quantity in fns[next(iter(fns))]:
            row = f"{robot:<7s} {model.nq:>3d} {model.nv:>3d} {quantity:<16s}"
            for b in BACKENDS:
                if b not in fns:
                    row += f" {'-':>17s} {'-':>13s}"
                    continue
                fn = fns[b][quantity]
                t = _per_eval_us(fn, [values[n] for n in fn.name_in()], repeat)
                row += f" {fn.n_instructions():>17d} {t:>13.2f}"
            print(row, flush=True)
    print()


# -- table 3's replacement node functions -------------------------------------------------

def _analytic_node(problem: Any, dynamics: SymbolicDynamics, nf: Any, with_hessian: bool) -> dict[str, Any]:
    """Node Jacobian (and Hessian) of a spatial OCP with the forward-dynamics rows from ``aba_derivatives``.

    The spatial formulation's dynamics are ``xdot = [qdot(q, v); a]`` with ``a =
    forward_dynamics(q_dyn, v, [0; tau])`` at the identity base pose (``q_dyn = [identity;
    q[7:]]``), so ``da/dx = [0 (7 cols), da_dq[:, 6:], da_dv]`` and ``da/du = da_dtau[:, 6:]``
    (arm joints revolute or prismatic: the tangent derivative is the partial one).
    """
    nx, nu, npar = problem.nx, problem.nu, problem.np
    nq = dynamics.nq
    if problem.nc:
        raise ValueError("the replacement covers problems without path constraints")
    x, u, p = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("p", npar)
    t0, tf, s = ca.SX.sym("t0"), ca.SX.sym("tf"), ca.SX.sym("s")
    mult = ca.SX.sym("mult", nf.n_mult)
    v = ca.vertcat(x, u, p, t0, tf)
    half_T = (tf - t0) / 2
    f = problem.f_dynamics(x, u, p, t0 + (tf - t0) * s)
    q, vel = x[:nq], x[nq:]
    q_dyn = ca.vertcat(ca.DM(_IDENTITY_POSE), q[7:])
    da_dq, da_dv, da_dtau = dynamics.aba_derivatives(q_dyn, vel, ca.vertcat(ca.SX.zeros(6), u))
    j_kin = ca.jacobian(f[:nq], ca.vertcat(x, u))  # the configuration rate: kinematics only
    j_acc = ca.horzcat(ca.SX.zeros(dynamics.nv, 7), da_dq[:, 6:], da_dv, da_dtau[:, 6:])
    j_xu = half_T * ca.vertcat(j_kin, j_acc)
    j_full = ca.horzcat(j_xu, ca.SX.zeros(nx, npar), ca.jacobian(half_T * f, ca.vertcat(t0, tf)))
    j_full = ca.cse(j_full)
    r, c = nf.jac_rc
    jac = ca.Function("gpm_node_jac_aba", [v, s], [ca.cse(ca.vertcat(*[j_full[int(i), int(k)]
                                                                         for i, k in zip(r, c)]))])
    out = {"jac": jac, "check_jac": ca.Function("dense_jac", [v, s], [j_full])}
    if with_hessian:
        share_grad = ca.mtimes(j_full.T, mult[1:1 + nx])
        if problem.f_lagrange is not None:
            share_grad = share_grad + mult[0] * ca.jacobian(half_T * problem.f_lagrange(x, u, p, t0 + (tf - t0) * s),
                                                            v).T
        h_full = ca.cse(ca.jacobian(ca.cse(share_grad), v))
        r, c = nf.hess_rc
        out["hess"] = ca.Function("gpm_node_hess_aba", [v, s, mult],
                                  [ca.vertcat(*[h_full[int(i), int(k)] for i, k in zip(r, c)])])
        out["check_hess"] = ca.Function("dense_hess", [v, s, mult], [ca.triu(h_full)])
    return out


def _check_replacement(nf: Any, new: dict[str, Any], nv: int, n_mult: int) -> None:
    """The replacement equals the AD node function at random points, and has no entry off its pattern."""
    rng = np.random.default_rng(1)
    for _ in range(3):
        vv = rng.uniform(-0.5, 0.5, nv)
        vv[-2:] = (0.0, 4.0)
        ss = rng.uniform()
        mm = rng.standard_normal(n_mult)
        pairs = [("jac", (vv, ss), nf.jac, nf.jac_rc)]
        if "hess" in new:
            pairs.append(("hess", (vv, ss, mm), nf.hess, nf.hess_rc))
        for name, args, ref_fn, (r, c) in pairs:
            ref = np.asarray(ref_fn(*args), dtype=float).ravel()
            got = np.asarray(new[name](*args), dtype=float).ravel()
            scale = max(1.0, float(np.abs(ref).max()))
            if not np.allclose(got, ref, rtol=1e-9, atol=1e-9 * scale):
                raise AssertionError(f"analytical node {name} differs from AD: {np.abs(got - ref).max():.2e}")
            dense = np.asarray(new[f"check_{name}"](*args), dtype=float)
            off = dense.copy()
            off[r, c] = 0.0
            if np.abs(off).max() > 1e-9 * scale:
                raise AssertionError(f"analytical node {name} has entries off the AD pattern")


@contextmanager
def _node_functions_with(dynamics: SymbolicDynamics | None, mode: str,
                         counts: dict[str, int]) -> Iterator[None]:
    """Patch the transcription's node functions of spatial OCPs for the duration (``mode``: AD, jac, jac+hess)."""
    original = _derivatives.NodeFunctions

    class Replaced(original):  # type: ignore[misc, valid-type]
        def __init__(self, problem: Any) -> None:
            super().__init__(problem)
            if dynamics is not None and mode != "AD" and problem.name.startswith("spatial"):
                new = _analytic_node(problem, dynamics, self, with_hessian=(mode == "jac+hess"))
                _check_replacement(self, new, self.nv, self.n_mult)
                self.jac = new["jac"]
                if "hess" in new:
                    self.hess = new["hess"]
            counts["jac"] = self.jac.n_instructions()
            counts["hess"] = self.hess.n_instructions()
            counts["functions"] = (self.jac, self.hess, self.nv, self.n_mult)

    _derivatives.NodeFunctions = Replaced  # type: ignore[misc]
    _derivatives._CACHE.clear()
    try:
        yield
    finally:
        _derivatives.NodeFunctions = original  # type: ignore[misc]
        _derivatives._CACHE.clear()


# -- tables 2 and 3: the NLP ---------------------------------------------------------------

def _solve_rows(problem: Any, context: Any, repeat: int, patch: Callable[[dict[str, int]], Any]) -> dict[str, Any]:
    builds, solves, cpus, jac_cpu, hess_cpu, counts = [], [], [], [], [], {}
    rec: dict[str, Any] = {}
    for _ in range(repeat):
        with patch(counts):
            cpu0 = time.process_time()
            result = solve(problem, context)
            cpus.append(time.process_time() - cpu0)
        rec = result.record()
        # CasADi's own accounting of the last mesh's NLP: CPU s inside the constraint Jacobian
        # and the Lagrangian Hessian callbacks (the only parts table 3 changes)
        jac_cpu.append(float(result.solution.stats.get("t_proc_nlp_jac_g", float("nan"))))
        hess_cpu.append(float(result.solution.stats.get("t_proc_nlp_hess_l", float("nan"))))
        builds.append(rec["timing"]["build_s"])
        solves.append(rec["timing"]["solve_s"])
    history = rec["mesh"]["history"]
    jac, hess, nv, n_mult = counts["functions"]
    rng = np.random.default_rng(2)
    v = rng.uniform(-0.5, 0.5, nv)
    v[-2:] = (problem.t0, problem.tf)
    return {"status": rec["status"], "J": rec["objective"], "meshes": rec["mesh"]["iterations"],
            "iters": sum(int(h["nlp_iterations"]) for h in history), "build_s": statistics.median(builds),
            "solve_s": statistics.median(solves), "cpu_s": statistics.median(cpus),
            "jac_g_cpu_s": statistics.median(jac_cpu), "hess_cpu_s": statistics.median(hess_cpu),
            "jac": counts["jac"], "hess": counts["hess"],
            "jac_us": _per_eval_us(jac, [v, 0.5], max(repeat, 5)),
            "hess_us": _per_eval_us(hess, [v, 0.5, rng.standard_normal(n_mult)], max(repeat, 5))}


def _print_row(robot: str, label: str, model_s: float | None, row: dict[str, Any]) -> None:
    model = "-" if model_s is None else f"{model_s:.3f}"
    print(f"{robot:<7s} {label:<19s} {model:>8s} {row['build_s']:>8.3f} {row['solve_s']:>8.3f} {row['cpu_s']:>7.2f} "
          f"{row['iters']:>6d} "
          f"{row['meshes']:>6d} {row['J']:>19.12g} {row['jac']:>9d} {row['jac_us']:>8.1f} {row['hess']:>9d} "
          f"{row['hess_us']:>8.1f} {row['jac_g_cpu_s']:>7.3f} {row['hess_cpu_s']:>7.3f}  {row['status']}", flush=True)


NLP_HEADER = (f"{'robot':<7s} {'backend / node':<19s} {'model s':>8s} {'NLP s':>8s} {'solve s':>8s} {'CPU s':>7s} "
              f"{'iters':>6s} "
              f"{'meshes':>6s} {'J':>19s} {'jac n_in':>9s} {'jac us':>8s} {'hess n_in':>9s} {'hess us':>8s} "
              f"{'jac_g s':>7s} {'hess s':>7s}  status")


def main() -> int:
    """Run the benchmark and print its three tables; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="repetitions of each measurement (medians)")
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    args = parser.parse_args()
    spatial = [r for r in args.robots if r != "paper"]
    if spatial:
        from own_arm_servicers import write_servicers

        write_servicers(arms=tuple(spatial))

    problems = {r: load_problem(ROBOTS[r], objective="effort") for r in args.robots}
    contexts: dict[tuple[str, str], Any] = {}
    model_s: dict[tuple[str, str], float] = {}
    for robot, problem in problems.items():
        for backend in BACKENDS:
            p = replace(problem, backend=backend)
            load_context(p)  # the Pinocchio exporter's export of this model, once (then cached)
            times = []
            for _ in range(args.repeat):
                ctx = load_context(p)
                times.append(ctx.build_s)
            contexts[(robot, backend)] = ctx
            model_s[(robot, backend)] = statistics.median(times)

    functions_table(contexts, max(args.repeat, 5))

    print(f"2. NLP, least effort pose to pose (median of {args.repeat}); node jac/hess: SX instructions")
    print(NLP_HEADER)
    for robot, problem in problems.items():
        for backend in BACKENDS:
            row = _solve_rows(replace(problem, backend=backend), contexts[(robot, backend)], args.repeat,
                              lambda counts: _node_functions_with(None, "AD", counts))
            _print_row(robot, backend, model_s[(robot, backend)], row)
    print()

    if spatial:
        print(f"3. Pinocchio's analytical ABA derivatives in the node functions (median of {args.repeat})")
        print(NLP_HEADER)
        for robot in spatial:
            derivatives = contexts[(robot, "pinocchio")].dynamics
            for backend, modes in (("own", ("AD", "jac")), ("pinocchio", ("AD", "jac", "jac+hess"))):
                problem = replace(problems[robot], backend=backend)
                context = contexts[(robot, backend)]
                for mode in modes:
                    row = _solve_rows(problem, context, args.repeat,
                                      lambda counts, mode=mode: _node_functions_with(derivatives, mode, counts))
                    _print_row(robot, f"{backend} {mode}", None, row)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

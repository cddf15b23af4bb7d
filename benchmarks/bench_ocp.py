"""Benchmarks of ffspace.ocp: accuracy, size and speed of the Gauss pseudospectral method.

Run:  python benchmarks/bench_ocp.py [--repeat 5]

Tables (medians over ``--repeat`` solves):

1. GPM accuracy / time against the number of LG points (one interval) and of intervals;
2. time per NLP iteration;
3. side by side with Hermite–Simpson local collocation (written here, compressed form,
   same CasADi ``map`` construction and the same IPOPT settings) on the same smooth problems:
   the smallest NLP of each reaching a relative cost error of 1e-8;
4. hp-adaptive refinement on a bang-bang minimum-time problem against single polynomials;
5. the robot case: the paper problem (``problems/crain_ulrich.toml``, reduced formulation,
   SX dynamics of the 2-link free-floating arm) on its first 8x8 mesh, NLP derivatives
   structured (per-node SX Hessians, the default) against CasADi's AD of the whole graph
   (MX, and expanded to SX), then the paper's hp refinement to 1e-6 (``--robot-only``
   runs just this table).

Problems (analytic optima):
* ``garg``: Garg et al. 2010 (Automatica 46(11)), y' = 5/2(-y + y u - u^2), max y(2);
* ``lq``: x' = u, min 1/2 int_0^1 (x^2 + u^2), J* = tanh(1)/2;
* ``bang``: min tf, x'' = u, |u| <= 1, (1, 0.5) -> (0, 0), tf* = 0.5 + 2 sqrt(1.125).
"""

from __future__ import annotations

import argparse
import statistics
import time

import casadi as ca
import numpy as np

from ffspace.ocp import Mesh, MeshRefinement, OptimalControlProblem, solve


def garg():
    pr = OptimalControlProblem(dynamics=lambda x, u, p, t: 2.5 * (-x + x * u - u**2), states=1, controls=1,
                               mayer=lambda x0, t0, xf, tf, p: -xf, tf=2.0, x0=[1.0],
                               x_lb=-5, x_ub=5, u_lb=-5, u_ub=5)
    return pr, -4.0 / (1.0 + 3.0 * np.exp(5.0))


def lq():
    pr = OptimalControlProblem(dynamics=lambda x, u, p, t: u, states=1, controls=1,
                               lagrange=lambda x, u, p, t: 0.5 * (x**2 + u**2), tf=1.0, x0=[1.0])
    return pr, 0.5 * np.tanh(1.0)


def bang():
    pr = OptimalControlProblem(dynamics=lambda x, u, p, t: ca.vertcat(x[1], u[0]), states=2, controls=1,
                               mayer=lambda x0, t0, xf, tf, p: tf, tf=(0.1, 10.0), x0=[1.0, 0.5],
                               xf=[0.0, 0.0], u_lb=-1, u_ub=1)
    return pr, 0.5 + 2 * np.sqrt(1.125)


PROBLEMS = {"garg": garg, "lq": lq}
IPOPT = {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-10,
                                        "acceptable_tol": 1e-8, "max_iter": 1000}}


def _median(fn, repeat):
    out = [fn() for _ in range(repeat)]
    keys = out[0].keys()
    return {k: statistics.median([o[k] for o in out]) if isinstance(out[0][k], (int, float)) else out[0][k]
            for k in keys}


def run_gpm(name, mesh, repeat):
    def once():
        pr, exact = PROBLEMS[name]()
        sol = solve(pr, mesh, verify=False)
        rec = sol.mesh_history[-1]
        return {"n_var": rec.n_variables, "err": abs(sol.objective - exact) / abs(exact),
                "iters": rec.nlp_iterations, "build": rec.build_s, "solve": rec.solve_s,
                "ok": sol.success}
    return _median(once, repeat)


def _hermite_simpson(pr: OptimalControlProblem, segments: int):
    """Compressed Hermite–Simpson collocation on a uniform grid (fixed times, no path constraints)."""
    nx, nu = pr.nx, pr.nu
    t0, tf = pr.t0_box[0], pr.tf_box[0]
    h = (tf - t0) / segments
    X = ca.MX.sym("X", nx, segments + 1)
    U = ca.MX.sym("U", nu, 2 * segments + 1)  # nodes and midpoints, interleaved
    P = ca.DM.zeros(0, 2 * segments + 1)
    t_all = ca.DM(np.linspace(t0, tf, 2 * segments + 1)).T
    Uk, Um = U[:, 0::2], U[:, 1::2]
    fmap = pr.f_dynamics.map(segments + 1)
    F = fmap(X, Uk, P[:, : segments + 1], t_all[:, 0::2])
    Xm = 0.5 * (X[:, :-1] + X[:, 1:]) + (h / 8) * (F[:, :-1] - F[:, 1:])
    Fm = pr.f_dynamics.map(segments)(Xm, Um, P[:, :segments], t_all[:, 1::2])
    defect = X[:, 1:] - X[:, :-1] - (h / 6) * (F[:, :-1] + 4 * Fm + F[:, 1:])
    J = 0
    if pr.f_lagrange is not None:
        Lk = pr.f_lagrange.map(segments + 1)(X, Uk, P[:, : segments + 1], t_all[:, 0::2])
        Lm = pr.f_lagrange.map(segments)(Xm, Um, P[:, :segments], t_all[:, 1::2])
        J = J + (h / 6) * (ca.sum2(Lk[:, :-1]) + 4 * ca.sum2(Lm) + ca.sum2(Lk[:, 1:]))
    if pr.f_mayer is not None:
        J = J + pr.f_mayer(X[:, 0], t0, X[:, -1], tf, ca.DM.zeros(0, 1))
    z = ca.vertcat(ca.vec(X), ca.vec(U))
    eb = pr.endpoint_bounds()
    Xlb = np.repeat(pr.x_lb[:, None], segments + 1, axis=1)
    Xub = np.repeat(pr.x_ub[:, None], segments + 1, axis=1)
    Xlb[:, 0], Xub[:, 0], Xlb[:, -1], Xub[:, -1] = eb["x0_lb"], eb["x0_ub"], eb["xf_lb"], eb["xf_ub"]
    lbz = np.concatenate([Xlb.T.ravel(), np.tile(pr.u_lb, 2 * segments + 1)])
    ubz = np.concatenate([Xub.T.ravel(), np.tile(pr.u_ub, 2 * segments + 1)])
    x_guess = np.clip(np.where(np.isfinite(eb["x0_lb"]), eb["x0_lb"], 0.0), pr.x_lb, pr.x_ub)
    z0 = np.concatenate([np.tile(x_guess, segments + 1), np.zeros(nu * (2 * segments + 1))])
    nlp = {"x": z, "f": J, "g": ca.vec(defect)}
    return nlp, z0, lbz, ubz, int(z.numel())


def run_hs(name, segments, repeat):
    def once():
        pr, exact = PROBLEMS[name]()
        t = time.perf_counter()
        nlp, z0, lbz, ubz, n_var = _hermite_simpson(pr, segments)
        solver = ca.nlpsol("hs", "ipopt", nlp, dict(IPOPT, expand=True))
        build = time.perf_counter() - t
        t = time.perf_counter()
        res = solver(x0=z0, lbx=lbz, ubx=ubz, lbg=0, ubg=0)
        run = time.perf_counter() - t
        st = solver.stats()
        return {"n_var": n_var, "err": abs(float(res["f"]) - exact) / abs(exact),
                "iters": st["iter_count"], "build": build, "solve": run, "ok": st["success"]}
    return _median(once, repeat)


def _robot_ocp():
    """The paper problem's OCP and its initial guess (builds the servicer's dynamics)."""
    from pathlib import Path

    from ffspace.space.formulation import build_planar_ocp
    from ffspace.space.planner import load_context
    from ffspace.space.problem_file import load_problem

    space = load_problem(Path(__file__).resolve().parents[1] / "problems" / "crain_ulrich.toml")
    ctx = load_context(space)
    tr = build_planar_ocp(space, ctx.coords, ctx.joint_names, ctx.position_limits, ctx.effort_limits, None)
    t = np.linspace(space.t0, space.tf, 41)
    x, u = tr.guess(t)
    return tr.ocp, {"t": t, "x": x, "u": u}


def run_robot(repeat):
    """Rows of the robot table: one 8x8 mesh per derivative mode, then hp refinement."""
    from ffspace.ocp import VerifyOptions

    rows = []
    for label, kw in (("structured (default)", {}),
                      ("casadi AD, MX graph", {"derivatives": "casadi", "expand": False}),
                      ("casadi AD, expanded SX", {"derivatives": "casadi", "expand": True})):
        def once():
            ocp, guess = _robot_ocp()  # a fresh problem: node derivatives are built inside the timing
            sol = solve(ocp, Mesh.uniform(8, 8), guess=guess, verify=False, **kw)
            rec = sol.mesh_history[-1]
            return {"build": rec.build_s, "solve": rec.solve_s, "iters": rec.nlp_iterations, "J": sol.objective}
        r = _median(once, repeat if label.startswith("structured") else max(1, min(repeat, 3)))
        rows.append([label, "8x8", f"{r['J']:.8f}", r["iters"], f"{1e3 * r['build']:.0f}", f"{1e3 * r['solve']:.0f}",
                     f"{1e3 * r['solve'] / max(r['iters'], 1):.1f}"])

    def refined(switch_times):
        def once():
            ocp, guess = _robot_ocp()
            sol = solve(ocp, Mesh.uniform(8, 8), guess=guess,
                        refine=MeshRefinement(tol=1e-6, max_iterations=15, switch_times=switch_times),
                        verify=VerifyOptions(state_tol=1e-4))
            return {"build": sol.timing["build_s"], "solve": sol.timing["solve_s"], "iters": sol.iterations,
                    "J": sol.objective, "meshes": len(sol.mesh_history), "verified": sol.verified}
        return _median(once, max(1, min(repeat, 3)))

    for label, switch_times in (("hp to 1e-6", False), ("switch times + hp", True)):
        r = refined(switch_times)
        rows.append([f"structured, {label} ({r['meshes']} meshes, verified={r['verified']})", "8x8 ->",
                     f"{r['J']:.8f}", r["iters"], f"{1e3 * r['build']:.0f}", f"{1e3 * r['solve']:.0f}",
                     f"{1e3 * r['solve'] / max(r['iters'], 1):.1f}"])
    return rows


def _row(cells, widths):
    return "  ".join(str(c).rjust(w) for c, w in zip(cells, widths))


def _print_table(title, header, rows):
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(header)]
    print(f"\n## {title}\n")
    print(_row(header, widths))
    print(_row(["-" * w for w in widths], widths))
    for r in rows:
        print(_row(r, widths))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="solves per cell (median reported)")
    ap.add_argument("--robot-only", action="store_true", help="only the robot (paper problem) table")
    args = ap.parse_args(argv)
    rep = args.repeat
    robot_header = ["derivatives", "mesh", "J", "iters", "build_ms", "solve_ms", "ms/iter"]
    robot_title = "Robot case: paper problem (2-link free-floating arm, 6 states), IPOPT"
    if args.robot_only:
        _print_table(robot_title, robot_header, run_robot(rep))
        return 0
    header = ["problem", "mesh", "n_var", "rel_cost_err", "iters", "build_ms", "solve_ms", "ms/iter"]

    rows = []
    for name in PROBLEMS:
        for n in (4, 6, 8, 10, 12, 16, 20):
            r = run_gpm(name, Mesh.uniform(1, n), rep)
            rows.append([name, f"1x{n}", r["n_var"], f"{r['err']:.1e}", r["iters"], f"{1e3 * r['build']:.1f}",
                         f"{1e3 * r['solve']:.2f}", f"{1e3 * r['solve'] / max(r['iters'], 1):.3f}"])
    _print_table("GPM, one interval: accuracy and time against LG points", header, rows)

    rows = []
    for name in PROBLEMS:
        for k, n in ((2, 5), (4, 5), (8, 5), (2, 10), (4, 10), (16, 10)):
            r = run_gpm(name, Mesh.uniform(k, n), rep)
            rows.append([name, f"{k}x{n}", r["n_var"], f"{r['err']:.1e}", r["iters"], f"{1e3 * r['build']:.1f}",
                         f"{1e3 * r['solve']:.2f}", f"{1e3 * r['solve'] / max(r['iters'], 1):.3f}"])
    _print_table("GPM, several intervals", header, rows)

    rows = []
    for name in PROBLEMS:
        for seg in (10, 20, 40, 80, 160, 320):
            r = run_hs(name, seg, rep)
            rows.append([name, f"HS {seg}", r["n_var"], f"{r['err']:.1e}", r["iters"], f"{1e3 * r['build']:.1f}",
                         f"{1e3 * r['solve']:.2f}", f"{1e3 * r['solve'] / max(r['iters'], 1):.3f}"])
    _print_table("Hermite-Simpson (compressed), uniform segments", header, rows)

    # smallest NLP of each method reaching 1e-8 relative cost error
    rows = []
    for name in PROBLEMS:
        gpm = next((n, r) for n in range(3, 40) if (r := run_gpm(name, Mesh.uniform(1, n), 1))["err"] <= 1e-8)
        gpm_r = run_gpm(name, Mesh.uniform(1, gpm[0]), rep)
        hs = None
        for seg in (10, 20, 30, 40, 60, 80, 120, 160, 240, 320, 480, 640):
            if run_hs(name, seg, 1)["err"] <= 1e-8:
                hs = (seg, run_hs(name, seg, rep))
                break
        if hs is None:
            rows.append([name, f"GPM 1x{gpm[0]}", gpm_r["n_var"], "HS > 640 segments", "", "", ""])
            continue
        hs_r = hs[1]
        t_g = gpm_r["build"] + gpm_r["solve"]
        t_h = hs_r["build"] + hs_r["solve"]
        rows.append([name, f"GPM 1x{gpm[0]} vs HS {hs[0]}", f"{gpm_r['n_var']} vs {hs_r['n_var']}",
                     f"{hs_r['n_var'] / gpm_r['n_var']:.1f}x",
                     f"{1e3 * t_g:.1f} vs {1e3 * t_h:.1f}", f"{t_h / t_g:.1f}x",
                     f"{gpm_r['err']:.1e} / {hs_r['err']:.1e}"])
    _print_table("Equal accuracy (rel. cost error <= 1e-8): GPM against Hermite-Simpson",
                 ["problem", "meshes", "n_var", "var ratio", "build+solve ms", "time ratio", "errors"], rows)

    rows = []
    pr, tf_exact = bang()
    for n in (10, 20, 40, 80):
        sol = solve(pr, Mesh.uniform(1, n), verify=False)
        rec = sol.mesh_history[-1]
        rows.append([f"1x{n}", rec.n_variables, f"{abs(sol.tf - tf_exact):.1e}", f"{rec.error:.1e}",
                     f"{1e3 * (rec.build_s + rec.solve_s):.0f}"])
    sol = solve(pr, refine=MeshRefinement(tol=1e-6, max_iterations=12))
    for rec in sol.mesh_history:
        rows.append([f"hp it {rec.iteration}: {rec.intervals} int, max deg {max(rec.degrees)}", rec.n_variables,
                     f"{abs(rec.objective - tf_exact):.1e}", f"{rec.error:.1e}",
                     f"{1e3 * (rec.build_s + rec.solve_s):.0f}"])
    sw = solve(pr, refine=MeshRefinement(tol=1e-6, max_iterations=12, switch_times=True))
    for rec in sw.mesh_history:
        rows.append([f"switch times it {rec.iteration}: {rec.intervals} int, max deg {max(rec.degrees)}",
                     rec.n_variables, f"{abs(rec.objective - tf_exact):.1e}", f"{rec.error:.1e}",
                     f"{1e3 * (rec.build_s + rec.solve_s):.0f}"])
    _print_table("Bang-bang minimum time: single polynomials against hp refinement and switch times (tol 1e-6)",
                 ["mesh", "n_var", "|tf - tf*|", "est. error", "ms"], rows)
    print(f"\nhp result: {sol}, verified={sol.verified}")
    print(f"switch-times result: {sw}, verified={sw.verified}")

    _print_table(robot_title, robot_header, run_robot(rep))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

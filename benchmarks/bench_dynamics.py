"""Benchmark of ffspace.dynamics, both backends: expression size, build and evaluation time.

Run:  python benchmarks/bench_dynamics.py [--repeat N] [--backends own pinocchio]

Models: the paper's 2-link servicer (planar base), a UR5 and a Panda (7 arm joints and
2 prismatic fingers) mounted on a 6-DoF spatial base with ffspace.model.mount.

Prints two tables of medians:

* build: seconds to build the functions below (Python side: the own transcription, or
  loading Pinocchio's exported functions from the cache and inlining them; the exporter's
  one-time compile is not included, its time is in ``build.json`` of the cache);
* per quantity -- M, nle, forward dynamics (own: Cholesky of M on SX; pinocchio: ABA),
  their Jacobians by CasADi's AD (M w.r.t. q; nle w.r.t. (q, v); forward dynamics
  w.r.t. (q, v, tau)), and Pinocchio's analytical ABA derivatives -- the number of SX
  instructions (``n_instructions``) and the time per evaluation inside one
  ``Function.map`` of 200 evaluations (CasADi's SX virtual machine), which is what an
  optimiser that embeds the functions pays.  The numbers of instructions are exact and
  machine-independent; the times are medians on a shared machine.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import statistics
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

from ffspace.dynamics import SymbolicDynamics
from ffspace.model import load_servicer
from ffspace.model.mount import mount_arm

REPO = Path(__file__).resolve().parents[1]
PAPER_URDF = REPO / "robots" / "crain_ulrich_2dof.urdf"
N_MAP = 200


def _models(workdir: Path) -> dict[str, pin.Model]:
    models = {"paper 2-link, planar": load_servicer(PAPER_URDF).model}
    dist = importlib.metadata.distribution("example-robot-data")
    robots = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    arms = {
        "ur5, spatial": "ur_description/urdf/ur5_robot.urdf",
        "panda 7+2, spatial": "panda_description/urdf/panda.urdf",
    }
    for label, rel in arms.items():
        out = mount_arm(robots / rel, 800.0, (100.0, 120.0, 140.0), (0.4, 0.0, 0.3),
                        base_kind="spatial", out_path=workdir / f"{label.split(',')[0]}.urdf")
        models[label] = load_servicer(out).model
    return models


def _quantities(dyn: SymbolicDynamics) -> dict[str, ca.Function]:
    nq, nv = dyn.nq, dyn.nv
    q, v, tau = ca.SX.sym("q", nq), ca.SX.sym("v", nv), ca.SX.sym("tau", nv)
    M = dyn.mass_matrix(q)
    nle = dyn.nonlinear_effects(q, v)
    a = dyn.forward_dynamics(q, v, tau)
    x = ca.vertcat(q, v, tau)
    out = {
        "M": dyn.mass_matrix,
        "nle": dyn.nonlinear_effects,
        "fd": dyn.forward_dynamics,
        "dM/dq": ca.Function("jac_M", [q], [ca.jacobian(ca.vec(M), q)], ["q"], ["J"]),
        "dnle/d(q,v)": ca.Function("jac_nle", [q, v], [ca.jacobian(nle, ca.vertcat(q, v))],
                                   ["q", "v"], ["J"]),
        "dfd/d(q,v,tau)": ca.Function("jac_fd", [q, v, tau], [ca.jacobian(a, x)],
                                      ["q", "v", "tau"], ["J"]),
    }
    if dyn.backend == "pinocchio":
        out["aba_derivatives"] = dyn.aba_derivatives
    return out


def _per_eval_us(fn: ca.Function, args: list[np.ndarray], repeat: int) -> float:
    """Median over ``repeat`` runs of the time per evaluation inside one map, microseconds."""
    mapped = fn.map(N_MAP)
    stacked = [np.column_stack([np.asarray(a, dtype=float).ravel()] * N_MAP) for a in args]
    mapped(*stacked)  # warm-up
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        mapped(*stacked)
        times.append((time.perf_counter() - t0) / N_MAP)
    return 1e6 * statistics.median(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=7, help="repetitions per measurement")
    parser.add_argument("--backends", nargs="+", default=["own", "pinocchio"],
                        choices=["own", "pinocchio"], help="backends to measure")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        models = _models(Path(tmp))

    print(f"Build of the functions (median of {args.repeat}), s")
    print(f"{'model':<22s} {'nq':>3s} {'nv':>3s}" + "".join(f" {b:>10s}" for b in args.backends))
    built: dict[tuple[str, str], dict[str, ca.Function]] = {}
    for label, model in models.items():
        cells = []
        for backend in args.backends:
            SymbolicDynamics(model, backend)  # the exporter and the model's export, once
            times = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                fns = _quantities(SymbolicDynamics(model, backend))
                times.append(time.perf_counter() - t0)
            built[(label, backend)] = fns
            cells.append(f" {statistics.median(times):>10.3f}")
        print(f"{label:<22s} {model.nq:>3d} {model.nv:>3d}" + "".join(cells))

    print()
    print(f"n_instructions and time per evaluation in a map of {N_MAP} "
          f"(median of {args.repeat}), us")
    header = f"{'model':<22s} {'quantity':<16s}"
    for b in args.backends:
        header += f" {b + ' n_instr':>17s} {b + ' us':>13s}"
    print(header)
    for label, model in models.items():
        pin.seed(0)
        lower = np.clip(model.lowerPositionLimit, -np.pi, np.pi)
        upper = np.clip(model.upperPositionLimit, -np.pi, np.pi)
        q = pin.randomConfiguration(model, lower, upper)
        v, tau = rng.standard_normal(model.nv), rng.standard_normal(model.nv)
        values = {"q": q, "v": v, "tau": tau}
        names = list(built[(label, args.backends[0])])
        for b in args.backends[1:]:
            names += [n for n in built[(label, b)] if n not in names]
        for quantity in names:
            row = f"{label:<22s} {quantity:<16s}"
            for backend in args.backends:
                fn = built[(label, backend)].get(quantity)
                if fn is None:
                    row += f" {'-':>17s} {'-':>13s}"
                    continue
                fn_args = [values[name] for name in fn.name_in()]
                t = _per_eval_us(fn, fn_args, args.repeat)
                row += f" {fn.n_instructions():>17d} {t:>13.2f}"
            print(row)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

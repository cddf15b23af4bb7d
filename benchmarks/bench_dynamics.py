"""Benchmark of ffspace.dynamics: build time and evaluation time.

Run:  python benchmarks/bench_dynamics.py [--repeat N]

Prints two tables of medians:

* build time of every SymbolicDynamics function (mass matrix, nle, Coriolis, inverse and
  forward dynamics, momentum, CoM, reaction wrench, Lie maps, end-effector frame
  placement / velocity / Jacobian) for the paper robot (target < 0.3 s) and for a 7-DoF
  arm on a 6-DoF free flyer (target < 3 s);
* time per evaluation of M and nle: numeric Pinocchio, CasADi interpreted (SX virtual
  machine) and CasADi code-generated and compiled with gcc -O2 (skipped when no C
  compiler is found).  "call" is one call from Python (dominated by CasADi's Python
  overhead, ~50 us); "in map" is the cost per evaluation inside one ``Function.map`` of
  1000 evaluations, which is what an optimiser that embeds the functions pays.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

from ffspace.dynamics import SymbolicDynamics

REPO = Path(__file__).resolve().parents[1]
PAPER_URDF = REPO / "robots" / "crain_ulrich_2dof.urdf"
BUILD_TARGETS = {"paper 2-link, planar base": 0.3, "panda, free flyer": 3.0, "xarm7, free flyer": 3.0}
MEMBERS = (
    "mass_matrix", "nonlinear_effects", "coriolis_matrix", "inverse_dynamics",
    "forward_dynamics", "momentum", "com", "reaction_wrench", "integrate", "difference",
)


def _models() -> dict[str, tuple[pin.Model, str]]:
    models = {}
    paper = pin.buildModelFromUrdf(str(PAPER_URDF))
    paper.gravity.setZero()
    models["paper 2-link, planar base"] = (paper, "end_effector")
    dist = importlib.metadata.distribution("example-robot-data")
    robots = Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))
    arms = {
        "panda, free flyer": ("panda_description/urdf/panda.urdf", "panda_hand_tcp"),  # 7 + 2 fingers
        "xarm7, free flyer": ("xarm_description/urdf/xarm7.urdf", None),
    }
    for label, (rel, ee) in arms.items():
        arm = pin.buildModelFromUrdf(str(robots / rel), pin.JointModelFreeFlyer())
        arm.gravity.setZero()
        models[label] = (arm, ee or arm.frames[-1].name)
    return models


def _build_all(model, ee_frame):
    t0 = time.perf_counter()
    dyn = SymbolicDynamics(model)
    for name in MEMBERS:
        getattr(dyn, name)
    dyn.frame_placement(ee_frame)
    dyn.frame_velocity(ee_frame)
    dyn.frame_jacobian(ee_frame)
    return time.perf_counter() - t0, dyn


def _per_call(fn, n: int, repeat: int) -> float:
    """Median over ``repeat`` runs of the mean time of ``n`` calls, in microseconds."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - t0) / n)
    return 1e6 * statistics.median(times)


def _compiled(fn: ca.Function, workdir: Path) -> ca.Function | None:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        return None
    c_file = fn.generate(f"{fn.name()}.c", {"with_header": False})
    src = Path(c_file)
    target = workdir / f"{fn.name()}.c"
    shutil.move(str(src), target)
    lib = workdir / f"lib{fn.name()}.so"
    subprocess.run([cc, "-O2", "-shared", "-fPIC", str(target), "-o", str(lib)], check=True)
    return ca.external(fn.name(), str(lib))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5, help="repetitions per measurement")
    args = parser.parse_args()
    models = _models()

    print("Build time of all SymbolicDynamics functions (median of %d)" % args.repeat)
    print(f"{'model':<28s} {'nq':>3s} {'nv':>3s} {'build [s]':>10s} {'target [s]':>10s}  status")
    built = {}
    for label, (model, ee) in models.items():
        times = []
        for _ in range(args.repeat):
            elapsed, dyn = _build_all(model, ee)
            times.append(elapsed)
        built[label] = dyn
        median = statistics.median(times)
        target = BUILD_TARGETS[label]
        status = "ok" if median < target else "MISSED"
        print(f"{label:<28s} {model.nq:>3d} {model.nv:>3d} {median:>10.3f} {target:>10.1f}  {status}")

    print()
    print("Time per evaluation, microseconds (median of %d runs)" % args.repeat)
    print(
        f"{'model':<28s} {'qty':<4s} {'pinocchio':>10s} {'SX call':>9s} {'SX in map':>10s}"
        f" {'gcc call':>9s} {'gcc in map':>11s}"
    )
    rng = np.random.default_rng(0)
    n_map = 1000
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        for label, (model, _) in models.items():
            dyn = built[label]
            data = model.createData()
            pin.seed(0)
            lower = np.clip(model.lowerPositionLimit, -np.pi, np.pi)
            upper = np.clip(model.upperPositionLimit, -np.pi, np.pi)
            q = pin.randomConfiguration(model, lower, upper)
            v = rng.standard_normal(model.nv)
            Q = np.column_stack([q] * n_map)
            V = np.column_stack([v] * n_map)
            cases = {
                "M": (lambda: pin.crba(model, data, q), dyn.mass_matrix, (q,), (Q,)),
                "nle": (lambda: pin.nonLinearEffects(model, data, q, v), dyn.nonlinear_effects, (q, v), (Q, V)),
            }
            for quantity, (pin_call, fn, fn_args, map_args) in cases.items():
                n = 2000
                t_pin = _per_call(pin_call, n, args.repeat)
                t_sx = _per_call(lambda: fn(*fn_args), n, args.repeat)
                mapped = fn.map(n_map)
                t_sx_map = _per_call(lambda: mapped(*map_args), 20, args.repeat) / n_map
                try:
                    compiled = _compiled(fn, workdir)
                    compiled_map = _compiled(mapped, workdir)
                except (subprocess.CalledProcessError, OSError):
                    compiled = compiled_map = None
                if compiled is not None:
                    assert np.allclose(np.asarray(compiled(*fn_args)), np.asarray(fn(*fn_args)))
                    t_c = _per_call(lambda: compiled(*fn_args), n, args.repeat)
                    t_c_map = _per_call(lambda: compiled_map(*map_args), 20, args.repeat) / n_map
                    gcc = f"{t_c:>9.1f} {t_c_map:>11.2f}"
                else:
                    gcc = f"{'(no gcc)':>9s} {'(no gcc)':>11s}"
                print(f"{label:<28s} {quantity:<4s} {t_pin:>10.1f} {t_sx:>9.1f} {t_sx_map:>10.2f} {gcc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

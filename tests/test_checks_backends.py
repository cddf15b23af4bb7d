"""The three-way check: own transcription vs Pinocchio on casadi::SX vs numeric Pinocchio.

On the paper's robot (planar base), a UR5, a Kinova arm (continuous joints) and a
Panda (prismatic fingers) mounted on a spatial base, the Kinova on a planar base;
and the paper's Appendix A against Pinocchio-SX's M and C.  The Pinocchio backend is
compiled once per test session (conftest's ``pinocchio_exporter``); in CI a failed
build fails these tests.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from ffspace.checks import compare_backends, three_way_check
from ffspace.checks.backends import BACKEND_FUNCTIONS
from ffspace.checks.paper_appendix import run_appendix_check
from ffspace.dynamics import SymbolicDynamics
from ffspace.model import load_servicer
from ffspace.model.mount import mount_arm

BASE_MASS_KG = 800.0
BASE_INERTIA = (100.0, 120.0, 140.0)


def _failures(results) -> str:
    return "\n".join(str(r) for r in results if not r.passed)


def _mounted(erd_arm_urdfs, tmp_path, arm, base_kind):
    out = mount_arm(erd_arm_urdfs[arm], BASE_MASS_KG, BASE_INERTIA, (0.4, 0.1, 0.3),
                    mount_rpy=(0.0, 0.2, 0.1), base_kind=base_kind,
                    out_path=tmp_path / f"{arm}_{base_kind}.urdf")
    return load_servicer(out)


def _assert_complete(results, model):
    names = {r.name for r in results}
    for fn in BACKEND_FUNCTIONS:
        assert f"own~pinocchio:{fn}" in names, fn
    for backend in ("own", "pinocchio"):
        for check in ("crba", "rnea", "aba", "coriolis_matrix", "rnea_derivatives",
                      "aba_derivatives", "momentum", "com", "reaction_wrench_shoulder"):
            assert f"{backend}~numeric:{check}" in names, (backend, check)
    assert any(n.startswith("own~pinocchio:frame_jacobian[") for n in names)
    # what solves with M is held to cond(M) eps at least (test_checks_pinocchio_reference.py)
    solves = {f"{pair}:{check}" for pair in ("own~numeric", "pinocchio~numeric", "own~pinocchio")
              for check in ("aba", "aba_derivatives")}
    assert all(r.tolerance == 1e-10 for r in results if r.name not in solves)
    assert all(r.tolerance >= 1e-10 for r in results if r.name in solves)


def test_paper_robot(paper_urdf, pinocchio_exporter):
    model = load_servicer(paper_urdf).model
    results = three_way_check(model, samples=10, seed=1)
    assert all(r.passed for r in results), _failures(results)
    _assert_complete(results, model)


@pytest.mark.parametrize(
    "arm, base_kind",
    [("ur5", "spatial"), ("kinova", "spatial"), ("panda", "spatial"), ("kinova", "planar")],
)
def test_third_party_arms(arm, base_kind, erd_arm_urdfs, tmp_path, pinocchio_exporter):
    """Mounted with ffspace.model.mount on a spatial base; on a planar base (whose plane the
    Kinova's joints leave, so mount refuses it) straight from Pinocchio, with a heavy base."""
    if base_kind == "spatial":
        model = _mounted(erd_arm_urdfs, tmp_path, arm, base_kind).model
    else:
        model = pin.buildModelFromUrdf(str(erd_arm_urdfs[arm]), pin.JointModelPlanar())
        model.gravity.setZero()
        model.inertias[1] = model.inertias[1] + pin.Inertia(
            400.0, np.array([0.05, -0.02, 0.0]), np.diag([80.0, 95.0, 110.0]))
    kinds = {j.shortname() for j in model.joints[1:]}
    assert ("JointModelFreeFlyer" if base_kind == "spatial" else "JointModelPlanar") in kinds
    if arm == "kinova":  # continuous joints: (cos, sin) pairs
        assert kinds & {"JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"}
    if arm == "panda":
        assert kinds & {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
    results = three_way_check(model, samples=3, seed=4)
    assert all(r.passed for r in results), _failures(results)
    _assert_complete(results, model)


def test_a_difference_between_backends_is_caught(paper_urdf, pinocchio_exporter):
    """Backends of two models that differ in one link's mass must disagree where mass matters."""
    model = load_servicer(paper_urdf).model
    wrong = pin.Model(model)
    wrong.inertias[3] = pin.Inertia(26.0, wrong.inertias[3].lever, wrong.inertias[3].inertia)
    results = {r.name.split(":", 1)[1]: r for r in compare_backends(
        model, SymbolicDynamics(model, "own"), SymbolicDynamics(wrong, "pinocchio"), samples=3)}
    for name in ("mass_matrix", "forward_dynamics", "aba_derivatives", "momentum", "reaction_wrench"):
        assert not results[name].passed, name
    assert results["integrate"].passed
    assert results["frame_placement[end_effector]"].passed


def test_appendix_a_against_pinocchio_sx(paper_urdf, pinocchio_exporter):
    """The printed M and C entries against Pinocchio's CRBA and computeCoriolisMatrix.

    Pinocchio's C, mapped to the paper's coordinates (T^T C T + T^T M dT/dt), must also
    equal the Christoffel matrix of the independent derivation: same verdicts, same errata
    as the own backend.
    """
    own = run_appendix_check(paper_urdf, samples=200, seed=3)
    other = run_appendix_check(paper_urdf, samples=200, seed=3, backend="pinocchio")
    assert other.backend == "pinocchio"
    assert not other.unexplained and other.references_agree, other.format_table()
    assert [e.agree for e in other.entries] == [e.agree for e in own.entries]
    assert {e.name for e in other.errata} == {e.name for e in own.errata}
    assert len(other.entries) > 20 and any(e.matrix == "C" for e in other.entries)
    assert "pinocchio backend" in other.format_table()


def test_cli_both_backends(paper_urdf, pinocchio_exporter, capsys):
    from ffspace.cli import main

    assert main(["check", str(paper_urdf), "--backend", "both", "--samples", "3", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["backend"] == "both" and report["passed"]
    names = [c["name"] for c in report["checks"]]
    assert "own~pinocchio:mass_matrix" in names
    assert "pinocchio~numeric:coriolis_skew" in names  # the invariants of each backend too
    assert "own~numeric:momentum_conservation" in names
    assert max(c["max_rel_err"] for c in report["checks"] if "~pinocchio:" in c["name"]) <= 1e-10

    assert main(["check", str(paper_urdf), "--backend", "pinocchio", "--samples", "2"]) == 0
    text = capsys.readouterr().out
    assert "backend pinocchio" in text and "all checks passed" in text

    assert main(["check", str(paper_urdf), "--paper", "--backend", "pinocchio", "--samples", "20"]) == 0
    assert "model: pinocchio backend" in capsys.readouterr().out


def test_mean_relative_agreement_is_near_machine_precision(paper_urdf, pinocchio_exporter):
    """Not only within 1e-10: the backends agree to a few ulps on the paper robot."""
    model = load_servicer(paper_urdf).model
    results = compare_backends(model, SymbolicDynamics(model, "own"),
                               SymbolicDynamics(model, "pinocchio"), samples=5)
    worst = max(r.max_rel_err for r in results)
    assert np.isfinite(worst) and worst < 1e-12

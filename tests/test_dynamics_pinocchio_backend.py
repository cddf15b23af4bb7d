"""backend="pinocchio": Pinocchio's C++ algorithms on casadi::SX, built from the installed wheels.

The numeric agreement of every function with ffspace's own backend and with numeric
Pinocchio is tests/test_checks_backends.py; here: the function contract, the build and
its cache, and the errors a user can meet.
"""

from __future__ import annotations

import shutil

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from ffspace.checks import compare_with_pinocchio
from ffspace.dynamics import SymbolicDynamics
from ffspace.dynamics import _pinocchio_build as build
from ffspace.errors import ModelError


@pytest.fixture(scope="module")
def paper_model(paper_urdf):
    from ffspace.model import load_servicer

    return load_servicer(paper_urdf).model


@pytest.fixture(scope="module")
def backends(paper_model, pinocchio_exporter):
    return SymbolicDynamics(paper_model, "own"), SymbolicDynamics(paper_model, "pinocchio")


FUNCTIONS = (
    "mass_matrix", "nonlinear_effects", "inverse_dynamics", "forward_dynamics", "coriolis_matrix",
    "rnea_derivatives", "aba_derivatives", "momentum", "com", "integrate", "difference",
    "configuration_rate", "reaction_wrench",
)


def test_same_interface_as_the_own_backend(backends):
    own, other = backends
    assert (own.backend, other.backend) == ("own", "pinocchio")
    assert (other.nq, other.nv) == (own.nq, own.nv)
    for name in FUNCTIONS:
        a, b = getattr(own, name), getattr(other, name)
        assert isinstance(b, ca.Function), name
        assert b.name_in() == a.name_in() and b.name_out() == a.name_out(), name
        assert [b.size_in(i) for i in range(b.n_in())] == [a.size_in(i) for i in range(a.n_in())]
        assert [b.size_out(i) for i in range(b.n_out())] == [a.size_out(i) for i in range(a.n_out())]
        assert not b.has_free(), name
    for kind in ("placement", "velocity", "jacobian"):
        a = getattr(own, f"frame_{kind}")("end_effector")
        b = getattr(other, f"frame_{kind}")("end_effector")
        assert b.name_in() == a.name_in() and b.name_out() == a.name_out()
        assert [b.size_out(i) for i in range(b.n_out())] == [a.size_out(i) for i in range(a.n_out())]
    # SX inside: the functions compose into other symbolic expressions, as the own ones
    q = ca.SX.sym("q", other.nq)
    assert isinstance(other.mass_matrix(q), ca.SX)
    with pytest.raises(ModelError, match="unknown frame 'gripper'"):
        other.frame_placement("gripper")


def test_mass_matrix_is_symmetrised(backends, paper_model):
    """The C++ CRBA fills the upper triangle only; the exported M is the full symmetric one."""
    _, other = backends
    pin.seed(1)
    q = pin.randomConfiguration(paper_model, -np.ones(6), np.ones(6))
    M = np.array(other.mass_matrix(q))
    assert np.count_nonzero(np.tril(M, -1)) >= 4  # the lower triangle is filled, not zero
    np.testing.assert_array_equal(M, M.T)
    Minv = np.array(other.aba_derivatives(q, np.zeros(5), np.zeros(5))[2])
    np.testing.assert_allclose(Minv @ M, np.eye(5), atol=1e-12)


def test_one_build_serves_every_model_and_each_model_is_cached(pinocchio_exporter, paper_model):
    exe = pinocchio_exporter
    built = exe.stat().st_mtime_ns
    record = (exe.parent / "build.json").read_text()
    assert '"wall_seconds"' in record and '"pin"' in record
    two = pin.buildSampleModelManipulator()
    SymbolicDynamics(two, "pinocchio")
    SymbolicDynamics(paper_model, "pinocchio")
    assert exe.stat().st_mtime_ns == built
    models = [p for p in (exe.parent / "models").iterdir() if p.is_dir() and not p.name.startswith(".")]
    keys = {p.name for p in models}
    text_key = build.model_key(_saved_text(paper_model))
    assert text_key in keys and len(keys) >= 2
    # a cached model is read back, not exported again
    manifest = exe.parent / "models" / text_key / "manifest.txt"
    stamp = manifest.stat().st_mtime_ns
    SymbolicDynamics(paper_model, "pinocchio")
    assert manifest.stat().st_mtime_ns == stamp


def _saved_text(model) -> str:
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        return build._model_text(model, Path(tmp))


def test_a_joint_kind_the_own_backend_lacks(pinocchio_exporter):
    """Pinocchio's templates cover joint kinds the own backend lacks, e.g. a helical joint.

    (Not a universal or ZYX spherical joint: for those, whose motion subspace depends on
    q, Pinocchio's computeCoriolisMatrix does not satisfy C v = nle, numerically either.)
    """
    model = pin.Model()
    base = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    model.appendBodyToJoint(base, pin.Inertia.FromBox(500.0, 1.0, 1.2, 0.8), pin.SE3.Identity())
    placement = pin.SE3(np.eye(3), np.array([0.6, 0.0, 0.1]))
    screw = pin.JointModelHelicalUnaligned(np.array([0.0, 0.6, 0.8]), 0.05)
    wrist = model.addJoint(base, screw, placement, "wrist")
    lever = pin.SE3(np.eye(3), np.array([0.1, 0.2, 0.3]))
    model.appendBodyToJoint(wrist, pin.Inertia.FromCylinder(4.0, 0.05, 0.4), lever)
    model.addFrame(pin.Frame("tool", wrist, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model.gravity.setZero()
    with pytest.raises(ModelError):
        SymbolicDynamics(model, "own")
    dynamics = SymbolicDynamics(model, "pinocchio")
    results = compare_with_pinocchio(model, dynamics, samples=5, seed=2)
    failed = [str(r) for r in results if not r.passed]
    assert not failed, "\n".join(failed)
    assert {"crba", "aba", "coriolis_matrix", "aba_derivatives", "frame_jacobian[tool]"} <= {
        r.name for r in results
    }


def test_cache_folder_from_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(build.CACHE_ENV, str(tmp_path / "cache"))
    assert build.cache_dir() == tmp_path / "cache"
    assert build.exporter_path().is_relative_to(tmp_path / "cache")
    monkeypatch.delenv(build.CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert build.cache_dir() == tmp_path / "xdg" / "ffspace"


def test_the_key_follows_the_exporter_source(monkeypatch, tmp_path):
    key = build.build_key()
    copy = tmp_path / "src"
    shutil.copytree(build.SOURCE_DIR, copy)
    monkeypatch.setattr(build, "SOURCE_DIR", copy)
    assert build.build_key() == key
    (copy / "main.cpp").write_text((copy / "main.cpp").read_text() + "\n// changed\n")
    assert build.build_key() != key


def test_no_compiler_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setenv(build.CACHE_ENV, str(tmp_path / "empty-cache"))
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv(build.CXX_ENV, raising=False)
    with pytest.raises(build.ExporterBuildError, match="no C\\+\\+ compiler found.*apt-get install g\\+\\+"):
        build.build_exporter(quiet=True)
    monkeypatch.setenv(build.CXX_ENV, "no-such-c++")
    with pytest.raises(ModelError, match="'no-such-c\\+\\+' is not an executable.*backend='own'"):
        build.compiler()


def test_a_compile_error_names_the_unit_and_shows_the_output(monkeypatch, tmp_path):
    copy = tmp_path / "src"
    shutil.copytree(build.SOURCE_DIR, copy)
    (copy / "dynamics.cpp").write_text("#error ffspace test: broken on purpose\n")
    monkeypatch.setattr(build, "SOURCE_DIR", copy)
    monkeypatch.setenv(build.CACHE_ENV, str(tmp_path / "cache"))
    with pytest.raises(build.ExporterBuildError, match="dynamics.cpp.*broken on purpose"):
        build.build_exporter(jobs=len(build.TRANSLATION_UNITS), quiet=True)
    assert not build.exporter_path().exists()


def test_build_compiles_links_and_caches(monkeypatch, tmp_path):
    """The build machinery on stand-in sources (the real exporter takes minutes to compile)."""
    src = tmp_path / "src"
    src.mkdir()
    (src / "main.cpp").write_text(
        '#include <cstdio>\nint part(); int other();\n'
        'int main() { std::printf("%d\\n", part() + other()); return 0; }\n'
    )
    (src / "dynamics.cpp").write_text("int part() { return 40; }\n")
    (src / "derivatives.cpp").write_text("int other() { return 2; }\n")
    monkeypatch.setattr(build, "SOURCE_DIR", src)
    monkeypatch.setenv(build.CACHE_ENV, str(tmp_path / "cache"))
    exe = build.build_exporter(quiet=True)
    assert exe == build.exporter_path() and exe.is_file()
    assert exe.is_relative_to(tmp_path / "cache")
    import json
    import subprocess

    record = json.loads((exe.parent / "build.json").read_text())
    assert set(record["seconds"]) == {"main.cpp", "dynamics.cpp", "derivatives.cpp", "link"}
    assert record["pin"] == pin.__version__ and "-O1" in record["flags"]
    run = subprocess.run([str(exe)], capture_output=True, text=True, env=build._run_env())
    assert run.stdout.strip() == "42"
    stamp = exe.stat().st_mtime_ns
    assert build.build_exporter(quiet=True) == exe and exe.stat().st_mtime_ns == stamp
    # a background build of a cached exporter does nothing and reports nothing
    build.start_build()
    assert build.build_exporter(quiet=True) == exe
    # in a fresh cache: started in the background, waited for by the next build_exporter
    monkeypatch.setenv(build.CACHE_ENV, str(tmp_path / "cache2"))
    build.start_build()
    assert "build" in build._background
    fresh = build.build_exporter(quiet=True)
    assert fresh.is_relative_to(tmp_path / "cache2") and fresh.is_file()
    assert "build" not in build._background


def test_a_failed_background_build_is_reported_by_the_next_call(monkeypatch, tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for unit in build.TRANSLATION_UNITS:
        (src / unit).write_text("int main() { return 0; }\n" if unit == "main.cpp" else "#error nope\n")
    monkeypatch.setattr(build, "SOURCE_DIR", src)
    monkeypatch.setenv(build.CACHE_ENV, str(tmp_path / "cache"))
    build.start_build()
    with pytest.raises(build.ExporterBuildError, match="nope"):
        build.build_exporter(quiet=True)
    assert "build" not in build._background and not build._background_errors

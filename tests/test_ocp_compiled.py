"""Node functions compiled to C and cached on disk (ffspace.ocp._compiled)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time

import casadi as ca
import numpy as np
import pytest

from ffspace.ocp import Mesh, OptimalControlProblem, _compiled, solve
from ffspace.ocp._derivatives import NodeFunctions

needs_cc = pytest.mark.skipif(_compiled._compiler() is None or not sys.platform.startswith("linux"),
                              reason="no C compiler (or no /proc and PR_SET_PDEATHSIG) on this machine")


def _problem(gain: float = 1.0) -> OptimalControlProblem:
    """Nonlinear, with a running cost and a bound: every node function (Hessian, Jacobian, gradient) is nontrivial."""
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], gain * ca.sin(x[0]) + u[0]), states=2, controls=1,
        lagrange=lambda x, u, p, t: u[0] ** 2 + x[0] ** 4, tf=2.0, x0=[0.5, 0.0], xf=[0.0, 0.0],
        u_lb=-3, u_ub=3)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("FFSPACE_COMPILE", "1")
    monkeypatch.setenv("FFSPACE_CACHE_DIR", str(tmp_path))
    yield tmp_path / "gpm-node"
    _compiled.terminate()
    _compiled._STARTED.clear()
    _compiled._LOADS.clear()
    _compiled._UPGRADES_TRIED.clear()


@needs_cc
def test_compiled_node_functions_are_bit_identical_and_loaded_once_cached(cache):
    first = NodeFunctions(_problem())
    assert not first.compiled and first.hess.is_a("SXFunction")  # nothing cached yet: interpreted
    assert _compiled.pending() == 1  # ... and one compiler started
    assert _compiled.finish() == 1
    assert sorted(p.suffix for p in cache.iterdir()) == [".json", ".so"]  # no temporaries left
    second = NodeFunctions(_problem())
    assert second.compiled and not second.hess.is_a("SXFunction")
    assert _compiled.pending() == 0  # a cached problem starts no compiler
    for name in ("hess_rc", "jac_rc", "grad_rc"):
        for a, b in zip(getattr(first, name), getattr(second, name)):
            assert np.array_equal(a, b)
    assert np.array_equal(first.curved_controls, second.curved_controls)
    rng = np.random.default_rng(0)
    for name in ("hess", "jac", "grad"):
        vm, lib = getattr(first, name), getattr(second, name)
        args = [rng.normal(size=vm.size_in(i)) for i in range(vm.n_in())]
        assert np.array_equal(np.array(vm(*args)), np.array(lib(*args)))


@needs_cc
def test_a_solve_with_the_compiled_functions_gives_the_same_optimum(cache):
    mesh = Mesh.uniform(3, 6)
    plain = solve(_problem(), mesh, verify=False)
    assert _compiled.finish() == 1
    fast = solve(_problem(), mesh, verify=False)
    assert plain.success and fast.success
    assert fast.objective == plain.objective
    assert fast.iterations == plain.iterations


def test_the_key_follows_the_functions_the_compiler_and_the_switch(cache, monkeypatch):
    if _compiled._compiler() is None:
        assert _compiled.problem_key([_problem().f_dynamics], 2) is None  # nothing to compile with
        return
    a, b = _problem(1.0), _problem(2.0)
    key = _compiled.problem_key([a.f_dynamics, a.f_lagrange, None], 2, 1)
    assert key == _compiled.problem_key([_problem(1.0).f_dynamics, _problem(1.0).f_lagrange, None], 2, 1)
    assert key != _compiled.problem_key([b.f_dynamics, b.f_lagrange, None], 2, 1)
    assert key != _compiled.problem_key([a.f_dynamics, a.f_lagrange, None], 2, 2)
    assert key != _compiled.problem_key([a.f_dynamics, None, a.f_lagrange], 2, 1)  # which slot is which
    monkeypatch.setattr(_compiled, "_compiler", lambda: ("cc", "another-compiler:1:2"))
    assert _compiled.problem_key([a.f_dynamics, a.f_lagrange, None], 2, 1) != key
    monkeypatch.setattr(_compiled, "_compiler", lambda: None)
    assert _compiled.problem_key([a.f_dynamics, a.f_lagrange, None], 2, 1) is None
    monkeypatch.setenv("FFSPACE_COMPILE", "0")
    assert _compiled.problem_key([a.f_dynamics], 2) is None


def test_an_mx_problem_is_never_compiled(cache):
    x, u = ca.MX.sym("x", 2), ca.MX.sym("u", 1)
    f = ca.Function("f", [x, u, ca.MX.sym("p", 0), ca.MX.sym("t")], [ca.vertcat(x[1], u[0])])
    assert _compiled.problem_key([f], 2) is None


def test_switched_off_nothing_is_compiled_or_written(tmp_path, monkeypatch):
    monkeypatch.setenv("FFSPACE_COMPILE", "0")
    monkeypatch.setenv("FFSPACE_CACHE_DIR", str(tmp_path))
    nf = NodeFunctions(_problem(3.0))
    assert not nf.compiled and nf.hess.is_a("SXFunction")
    assert _compiled.pending() == 0
    assert not list(tmp_path.rglob("*"))


@needs_cc
@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
def test_a_read_only_cache_falls_back_to_the_interpreter(cache):
    cache.mkdir(parents=True)
    cache.chmod(0o500)
    try:
        sol = solve(_problem(4.0), Mesh.uniform(2, 5), verify=False)
        assert sol.success and _compiled.pending() == 0
        assert not list(cache.iterdir())
    finally:
        cache.chmod(0o700)


@needs_cc
def test_an_unwritable_cache_falls_back_to_the_interpreter(cache):
    cache.parent.mkdir(parents=True, exist_ok=True)
    cache.write_text("a file where the folder should be")
    plain = NodeFunctions(_problem(5.0))
    assert not plain.compiled and _compiled.pending() == 0
    assert solve(_problem(5.0), Mesh.uniform(2, 5), verify=False).success


@needs_cc
def test_a_broken_library_is_not_loaded(cache):
    NodeFunctions(_problem(6.0))
    assert _compiled.finish() == 1
    library = next(cache.glob("*.so"))
    library.write_bytes(b"not a shared object")
    again = NodeFunctions(_problem(6.0))
    assert not again.compiled and again.hess.is_a("SXFunction")


_KILLED_PARENT = """
import os, sys, time
import casadi as ca
from ffspace.ocp import OptimalControlProblem, _compiled
from ffspace.ocp._derivatives import NodeFunctions
# a slow compiler: the supervisor's cc sleeps, standing in for a big library
pr = OptimalControlProblem(dynamics=lambda x, u, p, t: ca.vertcat(x[1], ca.cos(x[0]) + u[0]), states=2,
                           controls=1, lagrange=lambda x, u, p, t: u[0] ** 2, tf=1.0, x0=[0, 0], xf=[1, 0])
NodeFunctions(pr)
print(_compiled._STARTED[0][0].pid, flush=True)
time.sleep(60)
"""


@needs_cc
def test_no_compiler_outlives_a_killed_parent(cache, tmp_path):
    # cc is replaced by a script that sleeps (a compile that takes long); the parent is
    # SIGKILLed while it runs: the supervisor and everything in its group must go too
    fake = tmp_path / "bin"
    fake.mkdir()
    cc = fake / "cc"
    cc.write_text("#!/bin/sh\nsleep 30\n")
    cc.chmod(0o755)
    env = dict(os.environ, CC=str(cc), FFSPACE_COMPILE="1", FFSPACE_CACHE_DIR=str(cache.parent))
    parent = subprocess.Popen([sys.executable, "-c", _KILLED_PARENT], stdout=subprocess.PIPE, text=True, env=env)
    try:
        supervisor = int(parent.stdout.readline())
        group = os.getpgid(supervisor)
        assert group == supervisor  # the supervisor leads its own group (cc and its children are in it)
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and _group_alive(group):
            time.sleep(0.05)
        assert not _group_alive(group)
        assert not [p for p in cache.iterdir() if p.name.endswith(".tmp")]  # its work folder removed
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()


def _group_alive(group: int) -> bool:
    """Whether a process of the group still runs (a zombie waiting for a reaper does not)."""
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = open(f"/proc/{entry}/stat").read()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[2]) == group and fields[0] != "Z":
            return True
    return False


@needs_cc
def test_finish_stops_a_compiler_that_takes_too_long(cache, tmp_path, monkeypatch):
    cc = tmp_path / "slowcc"
    cc.write_text("#!/bin/sh\nsleep 30\n")
    cc.chmod(0o755)
    monkeypatch.setenv("CC", str(cc))
    NodeFunctions(_problem(7.0))
    proc = _compiled._STARTED[0][0]
    start = time.monotonic()
    assert _compiled.finish(timeout_s=0.5) == 0  # nothing written
    assert time.monotonic() - start < 10
    assert proc.poll() is not None
    assert not _group_alive(proc.pid)
    assert not list(cache.iterdir())  # no library, no temporaries
    assert shutil.which(str(cc))


@needs_cc
def test_ffspace_solve_waits_for_its_compilers_and_the_next_run_uses_them(cache, tmp_path, capsys):
    from ffspace.cli import main

    from test_commands_solve import _quick_problem_file

    problem = _quick_problem_file(tmp_path)
    assert main(["solve", str(problem), "--out", str(tmp_path / "a"), "--no-plots", "--quiet"]) == 0
    # (the compilers may finish during the solve; if not, main waits for them, saying so)
    capsys.readouterr()
    assert _compiled.pending() == 0 and len(list(cache.glob("*.so"))) >= 1
    libraries = sorted(cache.glob("*.so"))
    assert main(["solve", str(problem), "--out", str(tmp_path / "b"), "--no-plots", "--quiet"]) == 0
    assert "compiling" not in capsys.readouterr().err  # all loaded from the cache
    assert sorted(cache.glob("*.so")) == libraries
    first, second = ((tmp_path / d / "solution.json").read_text() for d in ("a", "b"))
    import json

    a, b = json.loads(first), json.loads(second)
    assert a["objective"] == b["objective"] and a["status"] == b["status"] == "optimal"


@needs_cc
def test_the_least_recently_used_libraries_are_pruned(cache, monkeypatch):
    monkeypatch.setattr(_compiled, "MAX_LIBRARIES", 2)
    for gain in (1.0, 2.0):
        NodeFunctions(_problem(gain))
        assert _compiled.finish() == 1
    libraries = sorted(cache.glob("*.so"))
    assert len(libraries) == 2
    # both old, the first problem's used again (loaded: touched), the second's not
    for lib in libraries:
        os.utime(lib, (time.time() - 3600, time.time() - 3600))
    assert NodeFunctions(_problem(1.0)).compiled
    kept = max(libraries, key=lambda p: p.stat().st_mtime)
    # a third problem's compiler makes room: the least recently used library goes, with its patterns
    NodeFunctions(_problem(3.0))
    assert _compiled.finish() == 1
    names = {p.name for p in cache.iterdir()}
    assert len([n for n in names if n.endswith(".so")]) == 2 and kept.name in names
    assert {n[:-3] for n in names if n.endswith(".so")} == {n[:-5] for n in names if n.endswith(".json")}
    assert NodeFunctions(_problem(1.0)).compiled and NodeFunctions(_problem(3.0)).compiled
    assert not NodeFunctions(_problem(2.0)).compiled


@needs_cc
def test_a_big_problem_is_compiled_from_its_second_solve(cache, monkeypatch):
    # above EAGER_INSTRUCTIONS a one-off solve would wait at exit for a compiler it never uses
    monkeypatch.setattr(_compiled, "EAGER_INSTRUCTIONS", 10)
    first = NodeFunctions(_problem())
    assert not first.compiled and _compiled.pending() == 0
    assert [p.suffix for p in cache.iterdir()] == [".seen"]
    assert not NodeFunctions(_problem()).compiled and _compiled.pending() == 0  # the same process: still one run
    monkeypatch.setattr(_compiled, "_MARKED", set())  # as a later process sees the marker
    second = NodeFunctions(_problem())
    assert not second.compiled and _compiled.pending() == 1
    assert _compiled.finish() == 1
    assert NodeFunctions(_problem()).compiled
    # ... and a function above MAX_INSTRUCTIONS never is
    monkeypatch.setattr(_compiled, "MAX_INSTRUCTIONS", 10)
    for _ in range(2):
        assert not NodeFunctions(_problem(2.0)).compiled
    assert _compiled.pending() == 0


def _evaluations(nf: NodeFunctions) -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    out = []
    for name in ("hess", "jac", "grad"):
        f = getattr(nf, name)
        out.append(np.array(f(*[rng.normal(size=f.size_in(i)) for i in range(f.n_in())])))
    return out


@needs_cc
def test_a_problem_solved_again_gets_the_optimised_library_bit_identical(cache, monkeypatch):
    interpreted = NodeFunctions(_problem(8.0))
    assert _compiled.finish() == 1
    once = NodeFunctions(_problem(8.0))  # the first load in this process: a one-off run stops here
    assert once.compiled and not once.optimised and _compiled.pending(optimised=True) == 0
    again = NodeFunctions(_problem(8.0))  # solved again: the optimised library is started ...
    assert again.compiled and not again.optimised
    assert _compiled.pending() == 0 and _compiled.pending(optimised=True) == 1  # ... not waited for at exit
    assert _compiled.finish(optimised=True) == 1
    assert {p.suffix for p in cache.iterdir()} == {".so", ".json"} and len(list(cache.glob("*-O1.so"))) == 1
    fast = NodeFunctions(_problem(8.0))
    assert fast.compiled and fast.optimised
    assert NodeFunctions(_problem(8.0)).optimised and _compiled.pending(optimised=True) == 0  # built once
    for a, b in zip(_evaluations(interpreted), _evaluations(fast)):
        assert np.array_equal(a, b)
    assert NodeFunctions(_problem(8.5)).hess.is_a("SXFunction") and _compiled.finish() == 1
    monkeypatch.setenv("FFSPACE_COMPILE", "O0")  # first libraries only: none built, none loaded
    for _ in range(3):
        assert not NodeFunctions(_problem(8.5)).optimised
    assert NodeFunctions(_problem(8.0)).compiled and not NodeFunctions(_problem(8.0)).optimised
    assert _compiled.pending(optimised=True) == 0


@needs_cc
def test_an_unfinished_optimised_compile_is_stopped_at_exit_and_leaves_nothing(cache, tmp_path, monkeypatch):
    # a compiler that is slow only at -O1: the first library is built, the optimised one is not
    cc = tmp_path / "cc_slow_at_O1"
    real = shutil.which("cc") or shutil.which("gcc")
    cc.write_text(f'#!/bin/sh\ncase " $* " in *" -O1 "*) sleep 30;; esac\nexec {real} "$@"\n')
    cc.chmod(0o755)
    monkeypatch.setenv("CC", str(cc))
    NodeFunctions(_problem(9.0))
    assert _compiled.finish() == 1
    NodeFunctions(_problem(9.0))
    NodeFunctions(_problem(9.0))
    proc = _compiled._STARTED[-1][0]
    assert _compiled.pending(optimised=True) == 1
    start = time.monotonic()
    assert _compiled.finish() == 0  # not waited for: stopped at once
    assert time.monotonic() - start < 10
    deadline = time.monotonic() + 10  # (its cc and sleep take their SIGTERM a moment later)
    while time.monotonic() < deadline and _group_alive(proc.pid):
        time.sleep(0.05)
    assert not _group_alive(proc.pid)
    assert sorted(p.suffix for p in cache.iterdir()) == [".json", ".so"]  # no -O1 library, no temporaries


@needs_cc
def test_pruning_a_library_takes_its_optimised_sibling(cache, monkeypatch):
    for gain in (10.0, 11.0):
        NodeFunctions(_problem(gain))
        assert _compiled.finish() == 1
    for _ in range(2):
        NodeFunctions(_problem(10.0))
    assert _compiled.finish(optimised=True) == 1
    old = next(p for p in cache.glob("*.so") if not p.name.endswith("-O1.so") and
               p.with_name(p.name[:-3] + "-O1.so").exists())
    for lib in cache.glob("*.so"):
        os.utime(lib, (time.time() - 3600, time.time() - 3600))
    os.utime(next(p for p in cache.glob("*.so") if p.stem != old.stem and not p.name.endswith("-O1.so")))
    assert _compiled.prune(keep=1) == 1
    assert not old.exists() and not list(cache.glob("*-O1.so")) and len(list(cache.glob("*.so"))) == 1


@needs_cc
def test_a_broken_optimised_library_leaves_the_first_one_in_use(cache):
    NodeFunctions(_problem(12.0))
    assert _compiled.finish() == 1
    library = next(cache.glob("*.so"))
    library.with_name(library.name[:-3] + "-O1.so").write_bytes(b"not a shared object")
    loaded = NodeFunctions(_problem(12.0))
    assert loaded.compiled and not loaded.optimised


@needs_cc
def test_an_optimised_build_is_tried_once_per_process_and_not_by_forked_children(cache, monkeypatch):
    # review: a build that cannot start was retried (with its differentiation) on every load;
    # a sweep's task, forked from a worker that had loaded the library, started one and exited
    NodeFunctions(_problem(13.0))
    assert _compiled.finish() == 1
    NodeFunctions(_problem(13.0))
    calls = []
    real = NodeFunctions._differentiate_node_share
    monkeypatch.setattr(NodeFunctions, "_differentiate_node_share",
                        lambda self, pr: (calls.append(1), real(self, pr))[1])
    monkeypatch.setattr(_compiled.tempfile, "mkdtemp", lambda **kw: (_ for _ in ()).throw(PermissionError()))
    for _ in range(4):
        assert NodeFunctions(_problem(13.0)).compiled
    assert len(calls) == 1 and _compiled.pending(optimised=True) == 0
    monkeypatch.undo()
    pid = os.fork()
    if pid == 0:  # the child starts from nothing: its first load is a first load
        ok = not _compiled._LOADS and not _compiled._STARTED and _compiled.upgrade_wanted(None) is False
        os._exit(0 if ok else 1)
    _, status = os.waitpid(pid, 0)
    assert os.WEXITSTATUS(status) == 0



@needs_cc
def test_a_large_first_mesh_starts_the_compile_before_it_is_solved(cache, monkeypatch):
    # a big problem (above EAGER_INSTRUCTIONS) at its first solve, on a first mesh whose Hessian
    # work (instructions x LG points) is above COMPILE_BEFORE_MESH; its meshes count as fast, so
    # only the size can have started the compiler
    from ffspace.ocp import MeshRefinement, solving

    monkeypatch.setattr(_compiled, "EAGER_INSTRUCTIONS", 10)
    monkeypatch.setattr(solving, "COMPILE_DURING_SOLVE_S", float("inf"))
    started: list[int] = []
    real_start = _compiled.start

    def counting_start(*args, **kwargs):
        ok = real_start(*args, **kwargs)
        started.append(int(ok))
        return ok

    monkeypatch.setattr(_compiled, "start", counting_start)
    problem = _problem(5.0)
    nf = NodeFunctions(problem)  # the interpreted functions' size, as the solve will see it
    monkeypatch.setattr(solving, "COMPILE_BEFORE_MESH", nf.interpreted_instructions * 8 + 1)
    started.clear()
    small = solve(problem, Mesh.uniform(2, 4), refine=False, verify=False)  # 8 LG points: below
    assert small.success and sum(started) == 0 and _compiled.pending(optimised=True) == 0
    large = solve(_problem(6.0), Mesh.uniform(3, 4), refine=MeshRefinement(tol=1e-9), verify=False)
    assert large.success and sum(started) == 1  # 12 LG points: started before the first mesh ...
    assert _compiled.pending() == 0  # ... and, like a compile during a slow solve, not waited for at exit

@needs_cc
def test_a_slow_refinement_compiles_during_the_solve_and_its_later_meshes_use_the_library(cache, monkeypatch):
    # a big problem (above EAGER_INSTRUCTIONS) at its first solve, whose meshes count as slow
    from ffspace.ocp import MeshRefinement, solving
    from ffspace.ocp._derivatives import built_node_functions

    monkeypatch.setattr(_compiled, "EAGER_INSTRUCTIONS", 10)
    monkeypatch.setattr(solving, "COMPILE_DURING_SOLVE_S", 0.0)
    refine = MeshRefinement(tol=1e-9)
    plain_problem = _problem(3.0)
    monkeypatch.setattr(_compiled, "_compiler", lambda: None)  # the reference: interpreted throughout
    plain = solve(plain_problem, Mesh.uniform(2, 4), refine=refine, verify=False)
    monkeypatch.undo()
    monkeypatch.setenv("FFSPACE_COMPILE", "1")
    monkeypatch.setenv("FFSPACE_CACHE_DIR", str(cache.parent))
    monkeypatch.setattr(_compiled, "EAGER_INSTRUCTIONS", 10)
    monkeypatch.setattr(solving, "COMPILE_DURING_SOLVE_S", 0.0)
    adopted: list[int] = []
    problem = _problem(3.0)
    real_adopt = NodeFunctions.adopt_compiled

    def adopt_and_wait(self: NodeFunctions) -> bool:
        if not self.compiled and _compiled.pending(optimised=True):
            _compiled._STARTED[-1].proc.wait(timeout=120)  # the library lands before the next mesh
        now = real_adopt(self)
        adopted.append(int(now))
        return now

    monkeypatch.setattr(NodeFunctions, "adopt_compiled", adopt_and_wait)
    fast = solve(problem, Mesh.uniform(2, 4), refine=refine, verify=False)
    assert len(fast.mesh_history) >= 3 and fast.success
    nf = built_node_functions(problem)
    assert nf is not None and nf.compiled and not nf.hess.is_a("SXFunction")
    # built (interpreted) for the first mesh, the compiler started after it, the library used
    # from the second mesh on ...
    assert len(adopted) == len(fast.mesh_history) - 1 and all(adopted)
    # ... and not waited for at exit: a solve that ends first does not wait for its library
    assert _compiled.pending() == 0
    # the same functions: the same iterates on every mesh
    assert [r.objective for r in fast.mesh_history] == [r.objective for r in plain.mesh_history]
    assert fast.iterations == plain.iterations

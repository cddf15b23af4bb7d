"""Problem definition and bad input caught before any solve (issue 3, item 9)."""

import casadi as ca
import numpy as np
import pytest

from ffspace.errors import ProblemDefinitionError
from ffspace.ocp import Box, Mesh, OptimalControlProblem, solve


def _di(**kw):
    """Double integrator, minimum energy (Bryson & Ho 1975)."""
    args = dict(dynamics=lambda x, u, p, t: ca.vertcat(x[1], u[0]), states=["pos", "vel"],
                controls=["acc"], lagrange=lambda x, u, p, t: 0.5 * u[0] ** 2, t0=0.0, tf=1.0,
                x0=[0.0, 1.0], xf=[0.0, -1.0])
    args.update(kw)
    return OptimalControlProblem(**args)


def test_dimensions_from_a_casadi_function():
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
    f = ca.Function("f", [x, u], [ca.vertcat(x[1], x[2], u[0] + u[1])])
    pr = OptimalControlProblem(dynamics=f, lagrange=lambda x, u, p, t: ca.sumsqr(u))
    assert (pr.nx, pr.nu, pr.np) == (3, 2, 0)
    assert pr.state_names == ("x0", "x1", "x2")


def test_inconsistent_dynamics_dimension_is_named():
    with pytest.raises(ProblemDefinitionError, match="dynamics: returns 1 values, expected 2"):
        _di(dynamics=lambda x, u, p, t: u)


def test_casadi_function_with_wrong_input_size():
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 1)
    f = ca.Function("f", [x, u], [x])
    with pytest.raises(ProblemDefinitionError, match="input 0 \\('x'\\) of 'f' has size 3x1, the problem has 2"):
        _di(dynamics=f)


def test_lower_bound_above_upper_bound_names_the_state():
    with pytest.raises(ProblemDefinitionError, match="state 'vel': lower bound 2 is above upper bound 1"):
        _di(x_lb=[-10, 2], x_ub=[10, 1])


def test_control_bound_inverted():
    with pytest.raises(ProblemDefinitionError, match="control 'acc'"):
        _di(u_lb=1, u_ub=-1)


def test_boundary_condition_outside_bounds():
    with pytest.raises(ProblemDefinitionError, match="xf of state 'vel' = -1 is outside its bounds \\[-0.5, 5\\]"):
        _di(x_lb=[-5, -0.5], x_ub=[5, 5])


def test_fixed_horizon_needs_tf_after_t0():
    with pytest.raises(ProblemDefinitionError, match="tf > t0"):
        _di(t0=1.0, tf=1.0)
    with pytest.raises(ProblemDefinitionError, match="tf > t0"):
        _di(t0=2.0, tf=1.0)


def test_free_final_time_that_can_never_exceed_t0():
    with pytest.raises(ProblemDefinitionError, match="can never exceed t0"):
        _di(t0=5.0, tf=(0.0, 4.0))


def test_wrong_number_of_bound_values():
    with pytest.raises(ProblemDefinitionError, match="x_lb: expected 2 values, got 3"):
        _di(x_lb=[0, 0, 0])


def test_no_cost_is_rejected():
    with pytest.raises(ProblemDefinitionError, match="lagrange.*mayer"):
        _di(lagrange=None)


def test_path_bounds_inverted():
    with pytest.raises(ProblemDefinitionError, match="path constraint 'path\\[0\\]'"):
        _di(path=lambda x, u, p, t: x[0], path_lb=1.0, path_ub=0.0)


def test_guess_outside_bounds_is_named():
    pr = _di(x_lb=[-1, -2], x_ub=[1, 2])
    guess = {"t": [0, 1], "x": [[0, 1], [0, 3.5]]}
    with pytest.raises(ProblemDefinitionError, match="initial guess of state 'vel' is 3.5 at t=1"):
        solve(pr, Mesh.uniform(1, 4), guess=guess)


def test_guess_with_wrong_shape():
    with pytest.raises(ProblemDefinitionError, match="initial guess 'u': expected shape \\(2, 1\\)"):
        solve(_di(), Mesh.uniform(1, 4), guess={"t": [0, 1], "u": [[0, 1, 2], [1, 2, 3]]})


def test_nan_at_the_initial_guess_is_reported_before_solving():
    # sqrt(x - 1) is NaN at the default guess x = 0 .. 1 (the guess starts at x(0) = 0)
    pr = _di(dynamics=lambda x, u, p, t: ca.vertcat(ca.sqrt(x[0] - 2.0), u[0]))
    with pytest.raises(ProblemDefinitionError, match="dynamics output 0 is nan at the initial guess"):
        solve(pr, Mesh.uniform(1, 4))


def test_inf_in_the_cost_at_the_guess():
    pr = _di(lagrange=lambda x, u, p, t: 1.0 / x[0])
    with pytest.raises(ProblemDefinitionError, match="lagrange output 0 is inf"):
        solve(pr, Mesh.uniform(1, 4), guess={"x": [0.0, 1.0]})


def test_endpoint_box_and_free_components():
    pr = _di(x0=Box([-1, 0.5], [1, 1.5]), xf=[np.nan, -1.0])
    eb = pr.endpoint_bounds()
    assert eb["x0_lb"].tolist() == [-1, 0.5] and eb["x0_ub"].tolist() == [1, 1.5]
    assert eb["xf_lb"][0] == -np.inf and eb["xf_ub"][1] == -1.0
    # one side of a box may be open; a scalar broadcasts
    pr = _di(x0=Box(None, 2.0))
    assert pr.x0_lb.tolist() == [-np.inf, -np.inf] and pr.x0_ub.tolist() == [2.0, 2.0]


@pytest.mark.parametrize("value", [(0.5, 1.0), ([-1, 0.5], [1, 1.5]), (1.0,)])
def test_a_tuple_end_point_is_refused_as_ambiguous(value):
    # (0.5, 1.0) used to be a box and [0.5, 1.0] two fixed values (issue 13, item 18)
    with pytest.raises(ProblemDefinitionError, match=r"x0: a tuple is ambiguous.*list or array.*Box\(lower, upper\)"):
        _di(x0=value)
    # the list is the fixed vector it looks like
    pr = _di(x0=[0.5, 1.0])
    assert pr.x0_lb.tolist() == pr.x0_ub.tolist() == [0.5, 1.0]


def test_free_time_as_box_or_pair():
    a, b = _di(tf=Box(0.5, 4.0)), _di(tf=(0.5, 4.0))
    assert a.tf_box == b.tf_box == (0.5, 4.0) and not a.fixed_time

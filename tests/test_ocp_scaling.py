"""Variable and constraint scaling (issue 3, item 5)."""

import casadi as ca
import numpy as np
import pytest

from ffspace.errors import ChoiceError, ProblemDefinitionError
from ffspace.ocp import Mesh, OptimalControlProblem, Scaling, solve
from ffspace.ocp.guess import guess_nodes
from ffspace.ocp.transcription import Transcription

M_BASE, M_LINK = 1100.0, 25.0


def _base_and_link():
    """A 25 kg body pushed by a force that reacts on a 1100 kg base (1-D), min-energy.

    x = [base position m, base velocity m/s, link position m, link velocity m/s]; u = force N.
    Analytic: link relative motion is the rest-to-rest double integrator, F = m_red (6 - 12 t/T) d / T^2.
    """
    return OptimalControlProblem(
        dynamics=lambda x, u, p, t: ca.vertcat(x[1], -u[0] / M_BASE, x[3], u[0] / M_LINK),
        states=["x_base", "v_base", "x_link", "v_link"], controls=["force"],
        lagrange=lambda x, u, p, t: 0.5 * u[0] ** 2, tf=10.0,
        x0=[0, 0, 0, 0], xf=[np.nan, 0, 2.0, 0], u_lb=-500, u_ub=500,
        x_lb=[-1e3, -50, -1e3, -50], x_ub=[1e3, 50, 1e3, 50])


def _exact_cost():
    # momentum is zero, so x_base = -(m_link/m_base) x_link and the relative
    # coordinate r = x_link - x_base (r'' = F / m_red) travels d_rel rest to rest:
    # F = m_red d_rel (6/T^2 - 12 t/T^3), J = 1/2 int F^2 = 6 m_red^2 d_rel^2 / T^3
    m_red = 1 / (1 / M_BASE + 1 / M_LINK)
    d_rel, T = 2.0 * (1 + M_LINK / M_BASE), 10.0
    return 6 * m_red**2 * d_rel**2 / T**3


@pytest.mark.parametrize("scaling", ["auto", "none", Scaling(states=[10, 1, 10, 1], controls=100.0)])
def test_all_scalings_give_the_same_answer(scaling):
    sol = solve(_base_and_link(), Mesh.uniform(1, 6), scaling=scaling)
    assert sol.optimal, sol.status
    assert sol.objective == pytest.approx(_exact_cost(), rel=1e-9)


def test_auto_scaling_maps_boxes_to_unit_range():
    pr = _base_and_link()
    mesh = Mesh.uniform(1, 4)
    nodes, _ = guess_nodes(pr, mesh, None)
    tr = Transcription(pr, mesh, nodes, scaling="auto")
    lb, ub = tr.bounds_scaled()
    finite = np.isfinite(lb) & np.isfinite(ub)
    assert np.all(lb[finite] >= -1 - 1e-12) and np.all(ub[finite] <= 1 + 1e-12)
    assert tr.u_scale[0] == pytest.approx(500.0)
    # defects are divided by their state's scale
    assert tr.g_scale[:4].tolist() == pytest.approx([1e3, 50, 1e3, 50])


def test_bad_scaling_input():
    with pytest.raises(ChoiceError, match="scaling"):
        solve(_base_and_link(), scaling="magic")
    with pytest.raises(ProblemDefinitionError, match="scaling.states: factors must be positive"):
        solve(_base_and_link(), scaling=Scaling(states=[1, 0, 1, 1]))

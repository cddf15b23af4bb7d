"""A sampled motion of a planar servicer and the figures of merit it has.

Both the optimal solution and the baseline controller end up as a
:class:`SampledMotion`: times, minimal coordinates and inertial velocities,
joint torques, and what the dynamics say about them (accelerations, the
reaction moment of the arm on the base at the shoulder and about the base
centre of mass, the end-effector path).  The summary numbers of the paper's
comparison (integral of tau_r^2, peak |tau_r|, attitude displacement) are
computed here, in one place, for every row of the table.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .objectives import ObjectiveSpec, running_cost, terminal_cost

if TYPE_CHECKING:  # pragma: no cover
    from ..model.coordinates import PlanarCoordinates

__all__ = ["SampledMotion", "evaluate_motion", "trapezoid"]


def trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    """Trapezoidal integral of samples ``y`` over times ``t``.

    Parameters
    ----------
    y
        Samples, shape ``(N,)``.
    t
        Their times, s, increasing, shape ``(N,)``.

    Returns
    -------
    float
        The integral, in the unit of ``y`` times s.
    """
    y = np.asarray(y, dtype=float)
    t = np.asarray(t, dtype=float)
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


@dataclass
class SampledMotion:
    """One motion sampled on a time grid (planar base, minimal coordinates).

    Attributes
    ----------
    t
        Times, s, shape ``(N,)``.
    q, v
        Minimal coordinates and inertial velocities, shape ``(N, n)``
        (``base_x, base_y, base_theta, joints...``).
    tau
        Joint torques, N m, shape ``(N, n_arm)``.
    a
        Accelerations from the forward dynamics, shape ``(N, n)``.
    tau_r
        Moment of the arm on the base about the shoulder, plane-normal
        component, N m, shape ``(N,)``.
    tau_r_com
        The same about the base centre of mass, N m.
    ee_xy
        End-effector position in the inertial frame, m, shape ``(N, 2)``.
    label
        Name for plots and tables.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    a: np.ndarray
    tau_r: np.ndarray
    tau_r_com: np.ndarray
    ee_xy: np.ndarray
    label: str = ""
    info: dict = field(default_factory=dict)

    @property
    def attitude(self) -> np.ndarray:
        """Base attitude displacement from its initial value, rad."""
        return self.q[:, 2] - self.q[0, 2]

    def objective_value(self, spec: ObjectiveSpec) -> float:
        """An objective evaluated on the samples (trapezoidal integral plus end-point terms).

        Parameters
        ----------
        spec
            The objective.

        Returns
        -------
        float
            Its value on this motion.
        """
        values = running_cost(spec, {"tau_r": self.tau_r, "tau_r_com": self.tau_r_com,
                                     "omega_base": self.v[:, 2], "tau": self.tau})
        integral = trapezoid(np.broadcast_to(values, self.t.shape), self.t)
        return integral + float(terminal_cost(spec, self.q[0, 2], self.q[-1, 2]))

    def metrics(self) -> dict[str, float]:
        """The comparison-table numbers.

        Returns
        -------
        dict
            ``integral_tau_r_sq`` (N^2 m^2 s), ``peak_abs_tau_r`` (N m),
            ``integral_tau_r_com_sq``, ``peak_abs_tau_r_com``,
            ``integral_omega_sq`` (rad^2/s), ``integral_effort`` (N^2 m^2 s),
            ``attitude_final_rad``, ``attitude_max_abs_rad``.
        """
        return {
            "integral_tau_r_sq": trapezoid(self.tau_r**2, self.t),
            "peak_abs_tau_r": float(np.max(np.abs(self.tau_r))),
            "integral_tau_r_com_sq": trapezoid(self.tau_r_com**2, self.t),
            "peak_abs_tau_r_com": float(np.max(np.abs(self.tau_r_com))),
            "integral_omega_sq": trapezoid(self.v[:, 2] ** 2, self.t),
            "integral_effort": trapezoid(np.sum(self.tau**2, axis=1), self.t),
            "attitude_final_rad": float(self.attitude[-1]),
            "attitude_max_abs_rad": float(np.max(np.abs(self.attitude))),
        }


def evaluate_motion(coords: "PlanarCoordinates", ee_frame: str, t: np.ndarray, q: np.ndarray,
                    v: np.ndarray, tau: np.ndarray, label: str = "") -> SampledMotion:
    """Complete sampled states and torques with the dynamics' quantities.

    Parameters
    ----------
    coords
        The servicer's minimal coordinates.
    ee_frame
        End-effector frame name.
    t
        Times, shape ``(N,)``.
    q, v
        Minimal coordinates and inertial velocities, shape ``(N, n)``.
    tau
        Joint torques, shape ``(N, n_arm)``.
    label
        Name of the motion.

    Returns
    -------
    SampledMotion
        With accelerations, reaction moments and the end-effector path.
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    tau = np.asarray(tau, dtype=float).reshape(len(t), -1)
    n_samples = len(t)
    fd = coords.forward_dynamics.map(n_samples)
    a = np.array(fd(q.T, v.T, tau.T)).T
    reaction = coords.reaction_wrench.map(n_samples)
    w_shoulder, w_com = reaction(q.T, v.T, a.T)
    ee = np.array(coords.frame_position(ee_frame).map(n_samples)(q.T)).T
    return SampledMotion(
        t=t, q=q, v=v, tau=tau, a=a,
        tau_r=np.array(w_shoulder)[5, :].copy(),
        tau_r_com=np.array(w_com)[5, :].copy(),
        ee_xy=ee[:, :2].copy(), label=label,
    )

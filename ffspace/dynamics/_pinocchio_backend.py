"""``backend="pinocchio"``: Pinocchio's own C++ algorithms, instantiated on ``casadi::SX``.

The functions come from ffspace's exporter (:mod:`._pinocchio_build`), compiled once
against the installed ``pin`` and ``casadi`` wheels.  Each is an SX ``casadi.Function``;
called on SX symbols it inlines into an expression, so
:class:`~ffspace.dynamics.SymbolicDynamics` treats this class exactly like ffspace's own
:class:`~._transcription.Transcription`, whose interface it implements.  Nothing here
uses ffspace's joint models: the tangent map of the configuration space is the
derivative of Pinocchio's ``integrate``, the Coriolis matrix Pinocchio's
``computeCoriolisMatrix``, so every joint kind Pinocchio has is supported.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

from ._pinocchio_build import export_model

__all__: list[str] = []


class PinocchioSXTranscription:
    """The :class:`~._transcription.Transcription` interface, delegated to Pinocchio's C++ code.

    Parameters
    ----------
    model
        The Pinocchio model.

    Raises
    ------
    ExporterBuildError
        If the exporter cannot be built (no C++ compiler, ...) or fails on the model.
    """

    name = "pinocchio"

    def __init__(self, model: pin.Model) -> None:
        self.nq = model.nq
        self.nv = model.nv
        self.njoints = model.njoints
        self.nframes = model.nframes
        self.parents = [int(p) for p in model.parents]
        self.levers = [np.asarray(inertia.lever, dtype=float).copy() for inertia in model.inertias]
        self.functions = export_model(model)

    # -- dynamics ---------------------------------------------------------------------

    def crba(self, q: ca.SX) -> ca.SX:
        return self.functions["crba"](q)

    def rnea(
        self, q: ca.SX, v: ca.SX, a: ca.SX, gravity: bool = True
    ) -> tuple[ca.SX, list[Any], list[Any]]:
        tau, f, liMi_R, liMi_p = self.functions["rnea"](q, v, a)
        forces = [None] + [f[:, i - 1] for i in range(1, self.njoints)]
        liMi = [None] + [
            (liMi_R[:, 3 * (i - 1) : 3 * i], liMi_p[:, i - 1]) for i in range(1, self.njoints)
        ]
        return tau, forces, liMi

    def nle(self, q: ca.SX, v: ca.SX) -> ca.SX:
        return self.functions["nle"](q, v)

    def aba(self, q: ca.SX, v: ca.SX, tau: ca.SX) -> ca.SX:
        return self.functions["aba"](q, v, tau)

    def coriolis(self, q: ca.SX, v: ca.SX) -> ca.SX:
        return self.functions["coriolis"](q, v)

    def rnea_derivatives(self, q: ca.SX, v: ca.SX, a: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        return self.functions["rnea_derivatives"](q, v, a)

    def aba_derivatives(self, q: ca.SX, v: ca.SX, tau: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        return self.functions["aba_derivatives"](q, v, tau)

    def momentum(self, q: ca.SX, v: ca.SX) -> ca.SX:
        """``[linear; angular about the world origin]``, from the centroidal momentum."""
        hg, com = self.functions["centroidal_momentum"](q, v)
        h_lin = hg[0:3]
        return ca.vertcat(h_lin, hg[3:6] + ca.cross(com, h_lin))

    def com(self, q: ca.SX) -> ca.SX:
        return self.functions["com"](q)

    # -- frames -------------------------------------------------------------------------

    def frame_placement(self, q: ca.SX, frame_id: int) -> tuple[ca.SX, ca.SX]:
        p, R = self.functions["frame_placements"](q)
        return p[:, frame_id], R[:, 3 * frame_id : 3 * frame_id + 3]

    def frame_velocity(self, q: ca.SX, v: ca.SX, frame_id: int) -> ca.SX:
        return self.functions["frame_velocities"](q, v)[:, frame_id]

    def frame_jacobian(self, q: ca.SX, frame_id: int) -> ca.SX:
        J = self.functions["frame_jacobians"](q)
        return J[:, self.nv * frame_id : self.nv * (frame_id + 1)]

    # -- Lie-group maps ---------------------------------------------------------------

    def integrate(self, q: ca.SX, dv: ca.SX) -> ca.SX:
        return self.functions["integrate"](q, dv)

    def difference(self, q0: ca.SX, q1: ca.SX) -> ca.SX:
        return self.functions["difference"](q0, q1)

    @cached_property
    def _tangent_function(self) -> ca.Function:
        q = ca.SX.sym("q", self.nq)
        dv = ca.SX.sym("dv", self.nv)
        T = ca.jacobian(self.integrate(q, dv), dv)
        return ca.Function("tangent", [q], [ca.substitute(T, dv, ca.SX.zeros(self.nv, 1))])

    def tangent(self, q: ca.SX) -> ca.SX:
        """``d integrate(q, e) / d e`` at ``e = 0``, differentiated from Pinocchio's integrate."""
        return self._tangent_function(q)

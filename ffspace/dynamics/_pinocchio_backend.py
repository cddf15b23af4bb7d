"""The ``pinocchio.casadi`` backend: Pinocchio's own algorithms on CasADi SX.

Only importable where Pinocchio was built with CasADi support (conda-forge); the PyPI
``pin`` wheel lacks it (stack-of-tasks/pinocchio#2759).  It offers the same interface
as :class:`ffspace.dynamics._transcription.Transcription`.  The Lie-group structure
used by the Christoffel construction (tangent maps and brackets of the joints) is
still taken from ffspace's joint models, which are exact and do not depend on the
backend; a joint kind ffspace does not know therefore only blocks ``coriolis_matrix``
and ``configuration_rate`` here, not the whole model.

Not exercised by ffspace's test suite where ``pinocchio.casadi`` is missing.
"""

from __future__ import annotations

import casadi as ca
import pinocchio.casadi as cpin

from ..errors import ModelError
from ._transcription import Transcription

__all__: list[str] = []


def _sx(x) -> ca.SX:
    return ca.SX(x)


def _placement(M):
    return _sx(M.rotation), _sx(M.translation)


class PinocchioCasadiTranscription(Transcription):
    """:class:`Transcription` with the algorithms delegated to ``pinocchio.casadi``."""

    name = "pinocchio.casadi"

    def __init__(self, model):
        super().__init__(model)
        self._cmodel = cpin.Model(model)

    def _make_joints(self, model):
        try:
            return super()._make_joints(model)
        except ModelError as error:
            self._joint_error = error
            return None

    def tangent(self, q):
        if self.joints is None:
            raise self._joint_error
        return super().tangent(q)

    def ad(self, v):
        if self.joints is None:
            raise self._joint_error
        return super().ad(v)

    def _data(self):
        # a fresh data per expression, so that symbolic results of different calls never mix
        return self._cmodel.createData()

    def crba(self, q):
        M = _sx(cpin.crba(self._cmodel, self._data(), q))
        # the C++ algorithm fills the upper triangle only
        return ca.triu(M) + ca.triu(M, False).T

    def rnea(self, q, v, a, gravity=True):
        data = self._data()
        tau = _sx(cpin.rnea(self._cmodel, data, q, v, a))
        f = [None] + [_sx(data.f[i].vector) for i in range(1, self.njoints)]
        liMi = [None] + [_placement(data.liMi[i]) for i in range(1, self.njoints)]
        return tau, f, liMi

    def momentum(self, q, v):
        data = self._data()
        cpin.computeCentroidalMomentum(self._cmodel, data, q, v)
        c = _sx(data.com[0])
        h_lin = _sx(data.hg.linear)
        h_ang = _sx(data.hg.angular) + ca.cross(c, h_lin)
        return ca.vertcat(h_lin, h_ang)

    def com(self, q):
        return _sx(cpin.centerOfMass(self._cmodel, self._data(), q))

    def joint_kinematics(self, q, v, joint_index):
        data = self._data()
        if v is None:
            cpin.forwardKinematics(self._cmodel, data, q)
            return _placement(data.oMi[joint_index]), None
        cpin.forwardKinematics(self._cmodel, data, q, v)
        return _placement(data.oMi[joint_index]), _sx(data.v[joint_index].vector)

    def integrate(self, q, dv):
        return _sx(cpin.integrate(self._cmodel, q, dv))

    def difference(self, q0, q1):
        return _sx(cpin.difference(self._cmodel, q0, q1))


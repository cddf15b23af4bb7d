"""The three-way cross-check: own transcription, Pinocchio on ``casadi::SX``, numeric Pinocchio.

Each backend of :class:`~ffspace.dynamics.SymbolicDynamics` is compared with numeric
Pinocchio by :func:`~ffspace.checks.compare_with_pinocchio`, and the two backends with
each other, function by function and output by output, at the same random states.
Agreement of the two symbolic backends is the stronger statement: they share no code
(one is ffspace's Python transcription, the other Pinocchio's C++ templates), so an
error would have to be made twice, the same way.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ._result import CheckResult, compare
from ._sampling import random_states
from .pinocchio_reference import _default_frames, compare_with_pinocchio

if TYPE_CHECKING:
    from ..dynamics import SymbolicDynamics

__all__ = ["compare_backends", "three_way_check", "BACKEND_FUNCTIONS"]

# The functions of SymbolicDynamics compared between backends, with the state
# components each one takes: q, v, a (accelerations), tau, dv (a tangent step).
BACKEND_FUNCTIONS: dict[str, tuple[str, ...]] = {
    "mass_matrix": ("q",),
    "nonlinear_effects": ("q", "v"),
    "inverse_dynamics": ("q", "v", "a"),
    "forward_dynamics": ("q", "v", "tau"),
    "coriolis_matrix": ("q", "v"),
    "rnea_derivatives": ("q", "v", "a"),
    "aba_derivatives": ("q", "v", "tau"),
    "momentum": ("q", "v"),
    "com": ("q",),
    "integrate": ("q", "dv"),
    "configuration_rate": ("q", "v"),
    "reaction_wrench": ("q", "v", "a"),
}


def _outputs(value) -> list[np.ndarray]:
    values = value if isinstance(value, tuple) else (value,)
    return [np.array(x, dtype=float) for x in values]


def compare_backends(
    model: pin.Model,
    own: SymbolicDynamics,
    other: SymbolicDynamics,
    samples: int = 20,
    seed: int = 0,
    rtol: float = 1e-10,
    frames: Sequence[str] | None = None,
) -> list[CheckResult]:
    """Compare every function of two :class:`SymbolicDynamics` of one model, output by output.

    Parameters
    ----------
    model
        The Pinocchio model both were built from.
    own, other
        The two backends (normally ``"own"`` and ``"pinocchio"``).
    samples, seed
        Random states, as :func:`~ffspace.checks.compare_with_pinocchio`.
    rtol
        Bound on ``|a - b| / max(1, |b|)`` (infinity norms), ``b`` from ``other``.
    frames
        Frames compared (placement, velocity, Jacobian); default as
        :func:`~ffspace.checks.compare_with_pinocchio`.

    Returns
    -------
    list of CheckResult
        One per function of :data:`BACKEND_FUNCTIONS` (``reaction_wrench`` only when
        joint 1 has children), then ``difference`` and the frames; names prefixed by
        ``"<own.backend>~<other.backend>:"``.
    """
    rng = np.random.default_rng(seed + 2)
    states = random_states(model, samples, seed)
    has_arm = any(model.parents[j] == 1 for j in range(2, model.njoints))
    names = [n for n in BACKEND_FUNCTIONS if has_arm or n != "reaction_wrench"]
    frame_names = list(frames) if frames is not None else _default_frames(model)
    pairs: dict[str, list] = {}
    for q, v, a, tau in states:
        values = {"q": q, "v": v, "a": a, "tau": tau, "dv": rng.standard_normal(model.nv)}
        for name in names:
            args = [values[k] for k in BACKEND_FUNCTIONS[name]]
            got = _outputs(getattr(own, name)(*args))
            ref = _outputs(getattr(other, name)(*args))
            pairs.setdefault(name, []).extend(zip(got, ref))
        q1 = pin.integrate(model, q, values["dv"])
        pairs.setdefault("difference", []).extend(
            zip(_outputs(own.difference(q, q1)), _outputs(other.difference(q, q1)))
        )
        for frame in frame_names:
            for kind, frame_args in (("placement", (q,)), ("velocity", (q, v)), ("jacobian", (q,))):
                got = _outputs(getattr(own, f"frame_{kind}")(frame)(*frame_args))
                ref = _outputs(getattr(other, f"frame_{kind}")(frame)(*frame_args))
                pairs.setdefault(f"frame_{kind}[{frame}]", []).extend(zip(got, ref))
    prefix = f"{own.backend}~{other.backend}:"
    return [compare(prefix + name, values, rtol) for name, values in pairs.items()]


def three_way_check(
    model: pin.Model,
    samples: int = 20,
    seed: int = 0,
    rtol: float = 1e-10,
    frames: Sequence[str] | None = None,
    backends: Sequence[SymbolicDynamics] | None = None,
) -> list[CheckResult]:
    """Own transcription vs Pinocchio on ``casadi::SX`` vs numeric Pinocchio, every function.

    Parameters
    ----------
    model
        The Pinocchio model.
    samples, seed, rtol, frames
        As :func:`compare_backends`.
    backends
        The ``(own, pinocchio)`` pair of :class:`SymbolicDynamics`, if already built;
        default both built here (the Pinocchio one compiles the exporter on first use).

    Returns
    -------
    list of CheckResult
        :func:`~ffspace.checks.compare_with_pinocchio` of each backend (names prefixed
        ``"own~numeric:"`` and ``"pinocchio~numeric:"``), then :func:`compare_backends`
        (``"own~pinocchio:"``).

    Raises
    ------
    ExporterBuildError
        If the Pinocchio backend cannot be built.
    """
    from ..dynamics import SymbolicDynamics

    if backends is None:
        own, other = SymbolicDynamics(model, "own"), SymbolicDynamics(model, "pinocchio")
    else:
        own, other = backends
    results = []
    for dynamics in (own, other):
        for r in compare_with_pinocchio(model, dynamics, samples, seed, rtol, frames):
            results.append(replace(r, name=f"{dynamics.backend}~numeric:{r.name}"))
    results += compare_backends(model, own, other, samples, seed, rtol, frames)
    return results

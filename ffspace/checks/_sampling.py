"""Reproducible random states of a Pinocchio model, for the numeric checks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = ["random_states"]

# Free-flyer translations and continuous joints have infinite limits, which
# pin.randomConfiguration cannot sample from; their values do not matter beyond this box.
_BOX = np.pi


def random_states(
    model: pin.Model, samples: int, seed: int
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """``samples`` tuples ``(q, v, a, tau)``: random configuration within finite limits, normal v, a, tau.

    Parameters
    ----------
    model
        The model.
    samples
        How many states.
    seed
        Seed of both numpy's generator and Pinocchio's (``pin.seed``).

    Returns
    -------
    list of tuple of numpy.ndarray
    """
    rng = np.random.default_rng(seed)
    pin.seed(seed)
    lower = np.clip(np.asarray(model.lowerPositionLimit, dtype=float), -_BOX, _BOX)
    upper = np.clip(np.asarray(model.upperPositionLimit, dtype=float), -_BOX, _BOX)
    upper = np.maximum(upper, lower)
    states = []
    for _ in range(samples):
        q = pin.randomConfiguration(model, lower, upper)
        v = rng.standard_normal(model.nv)
        a = rng.standard_normal(model.nv)
        tau = rng.standard_normal(model.nv)
        states.append((q, v, a, tau))
    return states

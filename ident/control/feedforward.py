"""Model-based friction feedforward, computed from the reference before the run.

The reference is known in advance, so the compensation force is a signal: the static map
at the reference velocity (``static``), or a dynamic model (GMS, LuGre, ...) driven by the
reference displacement (``gms``), which also predicts the pre-sliding force at reversals.
A model with a position-dependent force (:class:`~ident.models.position.PositionDependent`)
adds its ``g(x_ref)`` in both cases.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError
from ident.models.base import FrictionModel, is_dynamic
from ident.models.position import position_force_of

FEEDFORWARD_KINDS = ("none", "static", "gms")


def friction_feedforward(
    model: FrictionModel, kind: str, t: NDArray[np.float64], x_ref: NDArray[np.float64], v_ref: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Feedforward force [N] that compensates the modelled friction along a reference.

    Parameters
    ----------
    model : FrictionModel
        Design model of the friction (any registered model).
    kind : str
        ``none``, ``static`` (the model's static map at ``v_ref``, plus its position
        force at ``x_ref``) or ``gms`` (the dynamic model driven by ``x_ref``, position
        force included; needs a dynamic model).
    t : ndarray
        Time [s].
    x_ref, v_ref : ndarray
        Reference position [m] and velocity [m/s].

    Examples
    --------
    >>> from ident.models import GMS
    >>> t = np.linspace(0, 1, 11)
    >>> ff = friction_feedforward(GMS(), "static", t, 0.01 * t, np.full(11, 0.01))
    >>> round(float(ff[0]), 3)
    20.5
    >>> from ident.models import PeriodicForce, PositionDependent
    >>> cogging = PositionDependent(GMS(), PeriodicForce(0.04, (1,), (2.0,), (0.0,)))
    >>> ff = friction_feedforward(cogging, "static", t, 0.01 * t, np.full(11, 0.01))
    >>> round(float(ff[-1]), 3)  # 20.5 N + 2 N at a quarter pitch
    22.5
    """
    if kind not in FEEDFORWARD_KINDS:
        raise InputError(f"The 'kind' parameter must be one of {', '.join(FEEDFORWARD_KINDS)}. Got {kind!r} instead.")
    if kind == "none":
        return np.zeros_like(t)
    if kind == "static":
        return np.asarray(model.static.force(v_ref), dtype=float) + position_force_of(model, x_ref)
    if not is_dynamic(model):
        raise InputError(f"The 'model' parameter must be a dynamic friction model for feedforward 'gms' "
                         f"(GMS, LuGre, Dahl, ...). Got the static map {model.MODEL!r} instead.")
    return model.simulate_displacement(t, x_ref).force

"""What the uncertainty of a fitted position force does to the plateau means.

The plateau route takes the plateau means of ``F - g(x)`` with a fitted ``g``
(:func:`ident.fitting.position.with_position_force`). An error ``dtheta`` of the position
force's parameters moves every plateau mean by ``-mean_j(dg/dtheta) dtheta``, the mean
over that plateau's positions: a slow plateau covers part of a pitch and takes the error
of ``g`` there, and the plateaus of both directions at one speed (close in time and
position) take nearly the same shift. Such a shift, common to both directions and smooth
in speed, is what a direction-dependent map cannot tell from its levels: the plateaus'
scatter and their residuals in time order do not show it, so it is added to the
covariance of the map's parameters instead (:func:`plateau_covariance`, used by
:func:`~ident.fitting.static.plateau_fit.fit_stribeck`).

The covariance of ``g``'s parameters is that of its fit, ``s^2 (J^T J)^-1`` on the
pass-demeaned force with the within-pass correlation inflation and each standard error
raised to the leave-one-pass-out jackknife's (the same as
:func:`~ident.fitting.position.fit_position_force` reports).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ident.data.dataset import Dataset
from ident.fitting.plateaus import Plateau
from ident.fitting.position import (
    PositionForceFit,
    _honest_covariance,
    _inflation,
    _passes,
    _periodic_design,
)
from ident.models.position import PeriodicForce, TabulatedForce


def _sensitivity(force: PeriodicForce | TabulatedForce, x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``dg/dtheta`` at positions ``x`` [m], one column per parameter [N per unit].

    Periodic: ``theta = (a_1..a_H, b_1..b_H, pitch)`` with ``g = sum a_j sin(w_j x) +
    b_j cos(w_j x)``; table: the knot values in a zero-mean basis (the constant belongs to
    the plateau levels, as in the fit of the table).
    """
    if isinstance(force, PeriodicForce):
        harmonics = tuple(int(h) for h in force.harmonics)
        amp, phase = np.asarray(force.amplitude, dtype=float), np.asarray(force.phase, dtype=float)
        a, b = amp * np.cos(phase), amp * np.sin(phase)
        design = _periodic_design(x, force.pitch, harmonics)
        w = 2.0 * math.pi * np.asarray(harmonics, dtype=float) / force.pitch
        arg = np.outer(x, w)
        dpitch = (-(arg / force.pitch) * (a * np.cos(arg) - b * np.sin(arg))).sum(axis=1)
        return np.concatenate([design, dpitch[:, None]], axis=1)
    knots = len(force.knots)
    basis = np.column_stack([TabulatedForce(tuple(force.knots), tuple(np.eye(knots)[i])).force(x)
                             for i in range(knots)])
    q = np.linalg.qr(np.concatenate([np.ones((knots, 1)), np.eye(knots)], axis=1))[0][:, 1:]
    return np.asarray(basis @ q, dtype=np.float64)


def plateau_covariance(
    dataset: Dataset, position: PositionForceFit, plateaus: Sequence[Plateau],
) -> NDArray[np.float64] | None:
    """Covariance [N^2] of the plateau means of ``F - g(x)`` from the uncertainty of ``g``.

    Parameters
    ----------
    dataset : Dataset
        The record ``g`` was fitted on.
    position : PositionForceFit
        The fitted position force (with its passes).
    plateaus : sequence of Plateau
        The plateaus whose means are fitted, in that order.

    Returns
    -------
    ndarray or None
        ``(n, n)`` covariance ``D C D^T``, ``D_jk = mean over plateau j of dg/dtheta_k``;
        None when no position force was fitted.

    Examples
    --------
    >>> t = np.arange(0.0, 12.0, 1e-3)
    >>> v = np.where((t // 3) % 2 == 0, 0.02, -0.02)
    >>> x = np.concatenate([[0.0], np.cumsum(v[:-1]) * 1e-3])
    >>> noise = np.random.default_rng(0).normal(0.0, 0.05, t.size)
    >>> d = Dataset(time=t, position=x, force=np.sign(v) * 21.0 + 1.5 * np.sin(2 * np.pi * x / 0.012) + noise)
    >>> from ident.fitting.position import fit_position_force
    >>> from ident.fitting.plateaus import find_plateaus
    >>> g = fit_position_force(d)
    >>> ps = find_plateaus(d, position_force=g.force_function)
    >>> c = plateau_covariance(d, g, ps)
    >>> c.shape == (len(ps), len(ps)), bool(np.all(np.diag(c) >= 0))
    (True, True)
    """
    force = position.force
    if force is None or not position.passes:
        return None
    data = _passes(dataset, position.passes)
    jac = data.demean(_sensitivity(force, data.x))
    residual = data.demean(data.force - position.force_function(data.x))
    dof = max(len(residual) - data.n_groups - jac.shape[1], 1)
    sigma2 = float(np.dot(residual, residual)) / dof * _inflation(residual, data.group)
    cov = _honest_covariance(sigma2 * np.linalg.pinv(jac.T @ jac), jac, residual, data)
    t = np.asarray(dataset.time, dtype=float)
    x = np.asarray(dataset.position, dtype=float)
    rows = []
    for p in plateaus:
        i0, i1 = np.searchsorted(t, [p.t_start, p.t_stop], side="left")
        rows.append(_sensitivity(force, x[i0:i1 + 1]).mean(axis=0))
    d = np.array(rows)
    return np.asarray(d @ cov @ d.T, dtype=np.float64)


__all__ = ["plateau_covariance"]

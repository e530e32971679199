"""Predictions of a friction model along a record and their quality (NRMSE)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from math import exp
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.data.compare import nrmse
from ident.fitting.gms.record import FrictionRecord
from ident.kernels.friction import stribeck_level
from ident.models.base import is_dynamic
from ident.models.dynamic import GMS


def simulate_pattern(model: GMS, t: ArrayLike, x: ArrayLike, levels: Sequence[float] | None = None
                     ) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
    """Exact GMS simulation along ``x(t)`` that also returns each element's branch per step.

    The same arithmetic as :func:`ident.kernels.friction.gms_step` (one step per sample
    interval, velocity ``dx / dt``), with the branch taken recorded: 0 hold (``v = 0``),
    1 stick, 2 reaches its slip level in this step, 3 slip.

    ``levels``, when given, are the signed Stribeck levels ``s(v)`` [N] of every step
    (:func:`step_levels` of the model's static part along the same record): a caller that
    simulates many models with one static part computes them once.

    Returns
    -------
    force : ndarray
        Friction at ``t`` [N] (``force[0]`` at rest = 0).
    modes : ndarray of int8, shape (len(t) - 1, N)

    Examples
    --------
    >>> m = GMS()
    >>> t = np.linspace(0, 1, 101); x = 3e-6 * t
    >>> F, modes = simulate_pattern(m, t, x)
    >>> bool(np.allclose(F, m.simulate_displacement(t, x).force)), modes[-1].tolist()
    (True, [3, 2, 1, 1])
    """
    _, p, st = model.kernel()
    n = int(p[11])
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    dt = np.diff(t).tolist()
    v = (np.diff(x) / np.diff(t)).tolist()
    # Plain Python lists and floats in the loop (numpy scalar indexing is several times slower);
    # the arithmetic is the kernel's, operation for operation.
    k = [float(c) for c in p[12:12 + n]]
    alpha = [float(c) for c in p[12 + n:12 + 2 * n]]
    C = float(p[10])
    s_of = step_levels(model, v) if levels is None else levels
    forces = [float(c) for c in st[1:1 + n]]
    slipping = [float(c) for c in st[1 + n:1 + 2 * n]]
    direction = float(st[0])
    codes = bytearray(len(v) * n)
    out = [0.0] * len(t)
    sig_pos, sig_neg = p[4], p[9]
    total = 0.0
    elements = range(n)
    for j in range(len(v)):
        vj = v[j]
        if vj == 0.0:
            out[j + 1] = total
            continue
        d = 1.0 if vj > 0.0 else -1.0
        if d != direction:
            direction = d
            slipping = [0.0] * n
        s = s_of[j]
        dtj = dt[j]
        decay = exp(-C * dtj / abs(s))
        total = 0.0
        base = j * n
        for i in elements:
            F = forces[i]
            target = alpha[i] * s
            if slipping[i] == 0.0 and d * F < d * target:
                F += k[i] * vj * dtj
                if d * F >= d * target:
                    F = target
                    slipping[i] = 1.0
                    codes[base + i] = 2
                else:
                    codes[base + i] = 1
            else:
                slipping[i] = 1.0
                F = target + (F - target) * decay
                codes[base + i] = 3
            forces[i] = F
            total += F
        out[j + 1] = total + (sig_pos if vj >= 0 else sig_neg) * vj
    modes = np.frombuffer(bytes(codes), dtype=np.int8).reshape(len(v), n).copy()
    # Hold steps return the sum of element forces without the viscous term (kernel rule).
    return np.asarray(out), modes


def step_levels(model: Any, v: Sequence[float]) -> list[float]:
    """Signed Stribeck level ``s(v)`` [N] of a model's static part at each step velocity ``v`` [m/s].

    What :func:`simulate_pattern` computes at every step (0 where ``v = 0``), as plain floats.

    Examples
    --------
    >>> step_levels(GMS(), [0.0, 1.0])[0], round(step_levels(GMS(), [0.0, 1.0])[1], 3)
    (0.0, 20.0)
    """
    p = model.kernel()[1]
    return [stribeck_level(p, float(vj)) for vj in v]



@dataclass(frozen=True)
class Validation:
    """Prediction quality of one model on one record.

    Attributes
    ----------
    label : str
        Which record (``fit record``, a file name).
    nrmse : float
        Normalised RMS error [-] (:func:`nrmse`).
    rmse : float
        RMS error [N].
    n_samples : int
        Samples compared.
    prediction : ndarray or None
        The predicted friction at every sample of the record [N] (for figures; left out
        of :meth:`to_dict`).
    """

    label: str
    nrmse: float
    rmse: float
    n_samples: int
    prediction: NDArray[np.float64] | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {"record": self.label, "nrmse": self.nrmse, "rmse": self.rmse, "n_samples": self.n_samples}


def predict_friction(model: Any, record: FrictionRecord) -> NDArray[np.float64]:
    """Friction predicted by a model along a record [N]: dynamic models driven by the
    measured displacement, static maps evaluated at the velocity estimate.

    Examples
    --------
    >>> from ident.models import Stribeck
    >>> t = np.linspace(0, 1, 11); x = 1e-3 * t
    >>> rec = FrictionRecord(t, x, 0 * t, np.full(11, 1e-3), 0.0, 0.0, 100.0)
    >>> predict_friction(Stribeck(), rec)[-1].round(3)
    np.float64(23.944)
    """
    if is_dynamic(model):
        return np.asarray(model.simulate_displacement(record.time, record.position).force)
    return np.asarray(model.force(record.velocity))


def validate_model(model: Any, record: FrictionRecord, label: str, weights: ArrayLike | None = None) -> Validation:
    """NRMSE and RMSE of a model's friction prediction on a record.

    Examples
    --------
    >>> from ident.models import Stribeck
    >>> t = np.linspace(0, 1, 11); x = 1e-3 * t
    >>> rec = FrictionRecord(t, x, Stribeck().force(np.full(11, 1e-3)), np.full(11, 1e-3), 0.0, 0.0, 100.0)
    >>> validate_model(Stribeck(), rec, "demo").rmse
    0.0
    """
    F = predict_friction(model, record)
    mask = None if weights is None else np.asarray(weights) > 0
    e = F - record.friction if mask is None else (F - record.friction)[mask]
    return Validation(label, nrmse(F, record.friction, mask), float(np.sqrt(np.mean(e**2))), len(e), F)


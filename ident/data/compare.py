"""Goodness of fit of a simulated or predicted signal against a measured one.

In the data layer so that fits (:mod:`ident.fitting`) and validation
(:mod:`ident.validation`) use the one definition.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike


def nrmse(simulated: ArrayLike, measured: ArrayLike, mask: ArrayLike | None = None) -> float:
    """Normalised RMS error ``||F_sim - F_meas|| / ||F_meas - mean(F_meas)||`` [-].

    (MATLAB's ``goodnessOfFit`` NRMSE; 0 is a perfect prediction, 1 predicts no better
    than the mean, inf for a constant measured signal.)

    Examples
    --------
    >>> round(nrmse([1.0, 2.0, 3.0], [1.0, 2.0, 3.5]), 4)
    0.281
    """
    s = np.asarray(simulated, dtype=float)
    m = np.asarray(measured, dtype=float)
    if mask is not None:
        keep = np.asarray(mask, dtype=bool)
        s, m = s[keep], m[keep]
    den = float(np.sqrt(np.sum((m - m.mean()) ** 2)))
    return float(np.sqrt(np.sum((s - m) ** 2)) / den) if den > 0 else math.inf

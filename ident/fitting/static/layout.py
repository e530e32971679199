"""Parameter layout of a static fit, the friction columns with their Jacobian, and the
linear starting values.

The layout names the fitted parameters (one set per direction for a direction-dependent
map, then ``mass`` and ``offset``) with their tables' bounds. For a grid of
``(v_s, delta)`` the Stribeck map is linear in ``F_c``, ``F_s``, ``sigma_2`` (and mass and
offset), so each grid point is a linear least-squares problem; the best ones start the
nonlinear fit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.data.dataset import Dataset
from ident.errors import InputError
from ident.fitting.lsq import linear_least_squares
from ident.modelfile import OFFSET_PARAMETER
from ident.models.parameters import ParameterSpec, spec_by_name
from ident.models.plant import PLANT_PARAMETERS
from ident.models.static import (
    STRIBECK_PARAMETERS,
    AsymmetricStribeck,
    CoulombViscous,
    StaticMap,
    Stribeck,
)
from ident.units import unit_system

MODELS = ("stribeck", "coulomb-viscous")
ROUTES = ("auto", "plateaus", "inverse-dynamics")
SIDE_PARAMETERS = {"stribeck": ("F_c", "F_s", "v_s", "delta", "sigma_2"), "coulomb-viscous": ("F_c", "sigma_2"),
                   # internal: the friction level alone, for records at one speed (written as
                   # coulomb-viscous with sigma_2 held at 0, see identifiability.speed_span_warning)
                   "coulomb": ("F_c",)}
STRIBECK_ONLY = ("F_s", "v_s", "delta")
MASS_SPEC = spec_by_name(PLANT_PARAMETERS, "mass")
OFFSET_SPEC = OFFSET_PARAMETER
_DELTA_GRID = (0.5, 1.0, 1.5, 2.0, 3.0)
_N_VS_GRID = 25


@dataclass(frozen=True)
class _Layout:
    """Which parameters a fit has, in which order (``v_s`` is fitted as ``ln v_s``)."""

    model: str
    asymmetric: bool
    mass: bool
    offset: bool

    @property
    def sides(self) -> tuple[str, ...]:
        return ("_pos", "_neg") if self.asymmetric else ("",)

    @property
    def side_names(self) -> tuple[str, ...]:
        return SIDE_PARAMETERS[self.model]

    @property
    def names(self) -> tuple[str, ...]:
        out = [n + s for s in self.sides for n in self.side_names]
        if self.mass:
            out.append("mass")
        if self.offset:
            out.append("offset")
        return tuple(out)

    @property
    def n_friction(self) -> int:
        return len(self.sides) * len(self.side_names)

    def spec(self, name: str) -> ParameterSpec:
        if name == "mass":
            return MASS_SPEC
        if name == "offset":
            return OFFSET_SPEC
        return spec_by_name(STRIBECK_PARAMETERS, name)

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Lower and upper bounds of the parameters (their tables' ranges)."""
        specs = [self.spec(name) for name in self.names]
        return np.array([s.lower for s in specs]), np.array([s.upper for s in specs])

    @property
    def log_scale(self) -> tuple[str, ...]:
        """Parameters fitted as their logarithm (``v_s``: it spans decades)."""
        return tuple(n for n in self.names if n.startswith("v_s"))

    def side_masks(self, v: NDArray[np.float64]) -> list[NDArray[np.bool_]]:
        if not self.asymmetric:
            return [np.ones(v.shape, dtype=bool)]
        return [v >= 0, v < 0]


def _side_friction(
    model: str, p: Sequence[float] | NDArray[np.float64], v: NDArray[np.float64], jac: bool
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64]]:
    """``F_ss(v)``, its Jacobian with respect to the side parameters, and dF/dv.

    Stribeck parameters: ``F_c, F_s, v_s, delta, sigma_2``.
    """
    sgn = np.sign(v)
    av = np.abs(v)
    if model == "coulomb":
        return p[0] * sgn, (sgn[:, None] if jac else None), np.zeros(v.shape)
    if model == "coulomb-viscous":
        F_c, sigma_2 = p
        force = F_c * sgn + sigma_2 * v
        J = np.column_stack([sgn, v]) if jac else None
        return force, J, np.full(v.shape, sigma_2)
    F_c, F_s, v_s, delta, sigma_2 = p
    u = av / v_s
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ud = np.where(u > 0, u ** delta, 0.0)
        E = np.exp(-ud)
        lnu = np.where(u > 0, np.log(np.where(u > 0, u, 1.0)), 0.0)
        dFdv = np.where(av > 0, -(F_s - F_c) * E * delta * ud / np.where(av > 0, av, 1.0), 0.0) + sigma_2
    force = sgn * (F_c + (F_s - F_c) * E) + sigma_2 * v
    J = None
    if jac:
        J = np.column_stack([
            sgn * (1.0 - E),
            sgn * E,
            sgn * (F_s - F_c) * E * delta * ud / v_s,
            -sgn * (F_s - F_c) * E * ud * lnu,
            v,
        ])
    return force, J, dFdv


def _friction(
    layout: _Layout, z: NDArray[np.float64], v: NDArray[np.float64], jac: bool = True
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64]]:
    """Friction of the layout's sides at ``v`` with Jacobian (friction columns only)."""
    k = len(layout.side_names)
    force = np.zeros(v.shape)
    dfdv = np.zeros(v.shape)
    J = np.zeros((len(v), layout.n_friction)) if jac else None
    for s, mask in enumerate(layout.side_masks(v)):
        if not np.any(mask):
            continue
        f, j, d = _side_friction(layout.model, z[s * k:(s + 1) * k], v[mask], jac)
        force[mask] = f
        dfdv[mask] = d
        if J is not None and j is not None:
            J[np.ix_(mask, np.arange(s * k, (s + 1) * k))] = j
    return force, J, dfdv


def static_model(layout_model: str, values: dict[str, float], asymmetric: bool) -> StaticMap:
    """The static map object of fitted values.

    Examples
    --------
    >>> static_model("coulomb-viscous", {"F_c": 20.0, "sigma_2": 200.0}, False)
    CoulombViscous(F_c=20.0, sigma_2=200.0)
    """
    def side(suffix: str) -> Stribeck:
        F_c = values["F_c" + suffix]
        if layout_model in ("coulomb-viscous", "coulomb"):
            return Stribeck(F_c=F_c, F_s=F_c, v_s=1.0, delta=1.0, sigma_2=values.get("sigma_2" + suffix, 0.0))
        return Stribeck(F_c=F_c, F_s=values["F_s" + suffix], v_s=values["v_s" + suffix],
                        delta=values["delta" + suffix], sigma_2=values["sigma_2" + suffix])

    if asymmetric:
        return AsymmetricStribeck(side("_pos"), side("_neg"))
    if layout_model in ("coulomb-viscous", "coulomb"):
        return CoulombViscous(F_c=values["F_c"], sigma_2=values.get("sigma_2", 0.0))
    return side("")

def _grid_basis(layout: _Layout, v: NDArray[np.float64], v_s: float, delta: float) -> NDArray[np.float64]:
    """Friction columns of the layout for fixed ``v_s`` and ``delta`` (linear parameters)."""
    cols = []
    for mask in layout.side_masks(v):
        vv = np.where(mask, v, 0.0)
        sgn = np.sign(vv)
        if layout.model == "coulomb":
            cols += [sgn]
        elif layout.model == "coulomb-viscous":
            cols += [sgn, vv]
        else:
            E = np.exp(-(np.abs(vv) / v_s) ** delta)
            cols += [sgn * (1.0 - E), sgn * E, vv]
    return np.column_stack(cols)


def _values_from_linear(layout: _Layout, coef: NDArray[np.float64], v_s: float, delta: float) -> NDArray[np.float64]:
    """Full parameter vector (external values) from the linear coefficients of a grid point."""
    out = []
    n_lin = {"coulomb": 1, "coulomb-viscous": 2}.get(layout.model, 3)
    for s in range(len(layout.sides)):
        c = coef[s * n_lin:(s + 1) * n_lin]
        if layout.model == "coulomb":
            out += [c[0]]
        elif layout.model == "coulomb-viscous":
            out += [c[0], c[1]]
        else:
            out += [c[0], c[1], v_s, delta, c[2]]
    out += list(coef[len(layout.sides) * n_lin:])
    return np.array(out, dtype=float)


def _grid_starts(
    layout: _Layout,
    v: NDArray[np.float64],
    y: NDArray[np.float64],
    w: NDArray[np.float64],
    extra: NDArray[np.float64] | None,
    decimate: Any,
    n_keep: int = 3,
    basis: Any = None,
) -> list[NDArray[np.float64]]:
    """Starting points: linear least squares over a ``(v_s, delta)`` grid, best ``n_keep``.

    ``extra`` holds the linear non-friction columns (mass, offset) already decimated;
    ``decimate`` maps full-rate columns to the residual space (None: identity);
    ``basis(v_s, delta)``, when given, returns the friction columns in the residual space
    directly (the inverse-dynamics route's precomputed decimated columns).
    Without ``extra`` the offset column is added here when the layout has one.
    """
    speeds = np.abs(v[v != 0])
    if layout.model in ("coulomb-viscous", "coulomb"):
        grid = [(1.0, 1.0)]
    else:
        lo = max(float(np.percentile(speeds, 1)) / 3.0, 1e-7)
        hi = min(float(np.percentile(speeds, 95)), 10.0)
        if not hi > lo:
            hi = lo * 10.0
        grid = [(vs, d) for vs in np.geomspace(lo, hi, _N_VS_GRID) for d in _DELTA_GRID]
    other = extra
    if other is None and layout.offset:
        other = np.ones((len(y), 1))
    scored = []
    for vs, d in grid:
        if basis is not None:
            B = basis(vs, d)
        else:
            B = _grid_basis(layout, v, vs, d)
            if decimate is not None:
                B = decimate(B)
        if other is not None:
            B = np.column_stack([B, other])
        coef = linear_least_squares(B * w[:, None], y * w)
        rss = float(np.sum(((y - B @ coef) * w) ** 2))
        scored.append((rss, vs, d, coef))
    scored.sort(key=lambda item: item[0])
    starts = []
    for _rss, vs, d, coef in scored[:n_keep]:
        starts.append(_values_from_linear(layout, coef, vs, d))
    return starts

def _check_model(model: str, route: str | None = None) -> None:
    if model not in MODELS:
        raise InputError(f"The 'model' parameter must be one of {', '.join(MODELS)}. Got {model!r} instead.")
    if route is not None and route not in ROUTES:
        raise InputError(f"The 'route' parameter must be one of {', '.join(ROUTES)}. Got {route!r} instead.")


def _offset_check(asymmetric: bool, offset: bool) -> None:
    if asymmetric and offset:
        raise InputError("The 'offset' parameter cannot be estimated with 'asymmetric': a constant offset is "
                         "indistinguishable from the difference of F_c_pos and F_c_neg; drop one of the two options")


def check_motion(dataset: Dataset) -> None:
    """Refuse a record whose position never changes."""
    x = np.asarray(dataset.position, dtype=float)
    if len(x) == 0 or float(np.ptp(x)) == 0.0:
        value = float(x[0]) if len(x) else math.nan
        unit = unit_system(getattr(dataset, "axis", "linear")).position
        raise InputError(f"{dataset.source or 'record'}: column 'position' is constant ({value:g} {unit}): the axis "
                         "never moves, so the record holds no friction-velocity information")

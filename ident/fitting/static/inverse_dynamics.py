"""The inverse-dynamics route (IDIM-LS) for any trajectory.

As IDIM-LS does it (Gautier; the EMPS benchmark): the position is low-pass filtered
forwards and backwards (4th-order Butterworth, ``filtfilt``), differentiated twice by
central differences, and every column of ``F_motor = mass a + F_ss(v) + offset`` is
decimated (parallel filtering with an order-8 Chebyshev filter run both ways, then one
sample in ``decimation`` kept). Linear models (Coulomb-viscous) are solved by least
squares in one step, exactly IDIM-LS; the Stribeck map by nonlinear least squares on the
same decimated columns.

Samples where the axis rests or creeps (its filtered speed below :data:`REST_SHARE` of its 99th
percentile for :data:`REST_TIME` or longer, and the decimation filter's reach around them) are
left out of every fit, as IDIM practice leaves out the samples near zero speed: a stuck axis's
friction holds whatever force acts, up to the break-away level, and a creeping one sticks and
slips, in pre-sliding, with ``sign(v)`` of its filtered speed flipping; neither is a map of the
velocity. A reversal passes zero speed in less than :data:`REST_TIME` and keeps its samples, so
a trajectory that never stops (the EMPS records) keeps every sample, exactly IDIM-LS. The
Stribeck region below that speed is the plateau route's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.data.dataset import Dataset
from ident.data.delay import widened
from ident.data.filters import butter_lowpass_sos, decimate, filtfilt
from ident.errors import FitError, InputError
from ident.fitting.results import FitSummary, ModelComparison, information_criteria
from ident.fitting.static.direction import OFFSET_ABSORBED, check_asymmetric, direction_test
from ident.fitting.static.identifiability import (
    MIN_STRIBECK_SAMPLES,
    STEADY_TIME,
    conditional_on,
    flag_and_estimate,
    note_linear_coefficients,
    speed_span_warning,
)
from ident.fitting.static.layout import (
    MODELS,
    _check_model,
    _grid_starts,
    _Layout,
    _offset_check,
    check_motion,
)
from ident.fitting.static.result import StaticFitResult, map_curves
from ident.fitting.static.solve import block_jackknife, solve
from ident.units import LINEAR, UnitSystem, check_axis, unit_system

REST_SHARE = 0.01
"""Speed below which the axis rests or creeps, as a share of its 99th-percentile speed [-]. Only
the rests (4 encoder counts in 20 ms: 2 s of the shipped constant-velocity record, where this rule
takes 24 s) leave the creeping plateaus in, and F_c at 22.5 +/- 0.5 N against a true 20."""
REST_TIME = 0.02
"""Shortest time below that speed that counts as a rest [s] (a reversal passes zero in less)."""
MIN_ROWS = 30
"""Fewest decimated samples an inverse-dynamics fit takes (the record's length, then what its rests leave)."""
JACKKNIFE_BLOCKS = 20
"""Runs of neighbouring decimated samples of the delete-one-block jackknife that widens the
IDIM-LS covariance (:func:`~ident.fitting.static.solve.block_jackknife`) [-]."""
REST_REACH = 8
"""Decimation factors around a rest whose decimated samples the rest's force still reaches [-]
(the order-8 decimation filter's impulse response, run both ways, and the break-away after the
rest: on the shipped constant-velocity record 4 left sigma_2 3.4 standard errors off, 8 leaves
F_c, sigma_2 and the mass within 1.7)."""


@dataclass(frozen=True, eq=False)
class InverseDynamicsData:
    """A trajectory prepared the IDIM-LS way (filtered, differentiated, decimated).

    Parameters
    ----------
    velocity : ndarray
        Filtered velocity at the full rate, border samples removed [m/s].
    acceleration : ndarray
        Filtered acceleration at the full rate, border samples removed [m/s^2].
    force : ndarray
        Decimated motor force [N].
    acceleration_d, velocity_d : ndarray
        Decimated acceleration [m/s^2] and velocity [m/s] (observation columns).
    time_d : ndarray
        Time of the decimated samples [s].
    cutoff_hz : float
        Cut-off of the position filter [Hz].
    decimation : int
        Decimation factor.
    border : int
        Samples dropped at each end (edge effects of filter and differences).
    rows : ndarray of int, optional
        The decimated samples kept (away from the rests), indices into the decimation of the
        full-rate columns; None: all (``force`` and the other decimated columns are these rows).
    rest_time : float
        Time at rest left out [s].
    """

    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    force: NDArray[np.float64]
    acceleration_d: NDArray[np.float64]
    velocity_d: NDArray[np.float64]
    time_d: NDArray[np.float64]
    cutoff_hz: float
    decimation: int
    border: int
    rows: NDArray[np.intp] | None = None
    rest_time: float = 0.0

    def decimate(self, columns: NDArray[np.float64]) -> NDArray[np.float64]:
        """Parallel filtering and decimation of full-rate columns (axis 0), the kept rows only."""
        out = _decimate(columns, self.decimation)
        return out if self.rows is None else out[self.rows]

    def processing(self) -> dict[str, Any]:
        """Settings as a plain dictionary."""
        return {"filter": "butterworth order 4, filtfilt", "cutoff_hz": self.cutoff_hz,
                "derivatives": "central differences", "decimation": self.decimation,
                "decimation_filter": "chebyshev I order 8, zero phase", "border_samples": self.border,
                "rest_left_out_s": self.rest_time,
                "rest_rule": f"speed below {100 * REST_SHARE:g} % of its 99th percentile for {1e3 * REST_TIME:g} ms "
                             f"or more, and {REST_REACH} decimation factors around"}



def _decimate(columns: NDArray[np.float64], q: int) -> NDArray[np.float64]:
    """Parallel filtering and decimation of full-rate columns (axis 0)."""
    columns = np.asarray(columns, dtype=float)
    if columns.ndim == 1:
        return _decimate_rows(columns[None, :], q)[0]
    return _decimate_rows(np.ascontiguousarray(columns.T), q).T


def _decimate_rows(rows: NDArray[np.float64], q: int) -> NDArray[np.float64]:
    """:func:`_decimate` of signals stored as contiguous rows, shape ``(k, n)`` (the fast layout).

    The rows share the block products of :func:`ident.data.filters.decimate`: each is filtered
    as on its own to rounding (``scipy.signal.decimate``, IIR, zero phase).
    """
    if q <= 1:
        return np.asarray(rows, dtype=float)
    return decimate(rows, q)


class _DecimatedFriction:
    """The decimated friction columns of a layout, in time linear in the samples.

    Decimation is linear, so the columns that do not depend on ``v_s`` and ``delta``
    (``sgn v`` and ``v`` of each direction) are decimated once; an evaluation decimates
    only ``sgn v exp(-|v/v_s|^delta)`` of each direction, and the Jacobian two more
    columns (Stribeck). The Coulomb-viscous map needs no decimation after the first.
    """

    def __init__(self, layout: _Layout, v: NDArray[np.float64], q: int, rows: NDArray[np.intp] | None = None) -> None:
        self.layout, self.q, self.rows = layout, q, rows
        self.masks = layout.side_masks(v)
        sgn = np.sign(v)
        self.v = v
        self.sgn = [np.where(m, sgn, 0.0) for m in self.masks]
        lin = self._decimate(np.array([c for m, g in zip(self.masks, self.sgn) for c in (g, np.where(m, v, 0.0))]))
        self.d_sgn, self.d_v = lin[0::2], lin[1::2]
        self._key: bytes | None = None
        self._d_e: NDArray[np.float64] | None = None

    def _decimate(self, rows: NDArray[np.float64]) -> NDArray[np.float64]:
        """:func:`_decimate_rows` of full-rate rows, the kept decimated samples only."""
        out = _decimate_rows(rows, self.q)
        return out if self.rows is None else out[:, self.rows]

    def _exp_terms(self, side: int, v_s: float, delta: float) -> tuple[NDArray[np.float64], ...]:
        """``sgn E``, ``ud`` and ``ln u`` of one direction at full rate (zero outside it)."""
        av = np.abs(self.v)
        u = av / v_s
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            ud = np.where(u > 0, u ** delta, 0.0)
            E = np.exp(-ud)
            lnu = np.where(u > 0, np.log(np.where(u > 0, u, 1.0)), 0.0)
        return np.where(self.masks[side], self.sgn[side] * E, 0.0), ud, lnu

    def grid_basis(self, v_s: float, delta: float) -> NDArray[np.float64]:
        """Decimated linear columns for fixed ``v_s``, ``delta`` (see ``layout._grid_basis``)."""
        model = self.layout.model
        if model == "coulomb":
            return self.d_sgn.T.copy()
        if model == "coulomb-viscous":
            return np.column_stack([c for a, b in zip(self.d_sgn, self.d_v) for c in (a, b)])
        d_e = self._decimate(np.array([self._exp_terms(s, v_s, delta)[0] for s in range(len(self.masks))]))
        return np.column_stack([c for a, e, b in zip(self.d_sgn, d_e, self.d_v) for c in (a - e, e, b)])

    def _decimated_exp(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        key = np.asarray(p, dtype=float).tobytes()
        if key != self._key or self._d_e is None:
            k = len(self.layout.side_names)
            rows = [self._exp_terms(s, p[s * k + 2], p[s * k + 3])[0] for s in range(len(self.masks))]
            self._d_e, self._key = self._decimate(np.array(rows)), key
        return self._d_e

    def force(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        """Decimated friction at the parameters ``p`` (friction part of the layout) [N]."""
        k = len(self.layout.side_names)
        model = self.layout.model
        out = np.zeros(self.d_sgn.shape[1])
        d_e = self._decimated_exp(p) if model == "stribeck" else None
        for s in range(len(self.masks)):
            q = p[s * k:(s + 1) * k]
            if model == "coulomb":
                out += q[0] * self.d_sgn[s]
            elif model == "coulomb-viscous":
                out += q[0] * self.d_sgn[s] + q[1] * self.d_v[s]
            else:
                assert d_e is not None
                out += q[0] * (self.d_sgn[s] - d_e[s]) + q[1] * d_e[s] + q[4] * self.d_v[s]
        return out

    def jacobian(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        """Decimated ``dF/dp`` of the friction parameters, shape ``(n_decimated, n_friction)``."""
        k = len(self.layout.side_names)
        model = self.layout.model
        if model == "coulomb":
            return self.d_sgn.T.copy()
        if model == "coulomb-viscous":
            return np.column_stack([c for a, b in zip(self.d_sgn, self.d_v) for c in (a, b)])
        d_e = self._decimated_exp(p)
        rows = []
        for s in range(len(self.masks)):
            F_c, F_s, v_s, delta, _ = p[s * k:(s + 1) * k]
            sgn_e, ud, lnu = self._exp_terms(s, v_s, delta)
            m = self.masks[s]
            rows += [np.where(m, sgn_e * (F_s - F_c) * delta * ud / v_s, 0.0),
                     np.where(m, -sgn_e * (F_s - F_c) * ud * lnu, 0.0)]
        d_j = self._decimate(np.array(rows))
        cols = []
        for s in range(len(self.masks)):
            cols += [self.d_sgn[s] - d_e[s], d_e[s], d_j[2 * s], d_j[2 * s + 1], self.d_v[s]]
        return np.column_stack(cols)


def prepare_inverse_dynamics(
    dataset: Dataset,
    cutoff_hz: float | None = None,
    decimation: int | None = None,
    border: int | None = None,
) -> InverseDynamicsData:
    """Filter, differentiate and decimate a record the IDIM-LS way.

    Parameters
    ----------
    dataset : Dataset
        Record with time [s], position [m], force [N].
    cutoff_hz : float, optional
        Cut-off of the 4th-order Butterworth filter on the position, run forwards and
        backwards [Hz]. Default: a tenth of the sampling rate (100 Hz at 1 kHz), i.e.
        five times a 20 Hz closed-loop bandwidth (the EMPS setting ``5 * 20`` Hz).
    decimation : int, optional
        Decimation factor of the parallel filtering. Default ``round(fs / cutoff_hz)``
        (10 at 1 kHz): the decimation filter's cut-off is then ``0.4 cutoff_hz``, twice
        the closed-loop bandwidth (the EMPS script's ``0.8 fnyq / (2 * 20 Hz)``).
    border : int, optional
        Samples dropped at each end after differentiation (edge effects). Default
        ``5 * fs / cutoff_hz`` (50 at 1 kHz, as in the EMPS script).

    Returns
    -------
    InverseDynamicsData

    Raises
    ------
    InputError
        A cut-off at or above the Nyquist frequency, a decimation below 1, or a record
        too short for the border and decimation.

    Examples
    --------
    >>> t = np.arange(0.0, 2.0, 1e-3)
    >>> d = Dataset(time=t, position=0.01 * np.sin(2 * np.pi * t), force=np.zeros_like(t))
    >>> prep = prepare_inverse_dynamics(d)
    >>> prep.decimation, prep.border, len(prep.force)
    (10, 50, 190)
    >>> v_true = 0.02 * np.pi * np.cos(2 * np.pi * prep.time_d)
    >>> bool(np.max(np.abs(prep.velocity_d - v_true)) < 0.015 * 0.02 * np.pi)  # Chebyshev passband ripple
    True
    """
    t = np.asarray(dataset.time, dtype=float)
    dt = float(np.median(np.diff(t)))
    fs = 1.0 / dt
    fc = fs / 10.0 if cutoff_hz is None else float(cutoff_hz)
    where = dataset.source or "record"
    if not (0.0 < fc < 0.5 * fs):
        raise InputError(f"The 'cutoff_hz' parameter (cut-off frequency) must be in (0, {0.5 * fs:g}) Hz (below the "
                         f"Nyquist frequency of {where}). "
                         f"Got {fc!r} instead.")
    q = max(1, int(round(fs / fc))) if decimation is None else int(decimation)
    if q < 1:
        raise InputError(f"The 'decimation' parameter must be an int >= 1. Got {decimation!r} instead.")
    nb = int(round(5.0 * fs / fc)) if border is None else int(border)
    n = len(t)
    least = 2 * nb + max(MIN_ROWS * q, 60)
    if n < least:
        raise InputError(f"{where}: {n} samples are too few for inverse dynamics with a {fc:g} Hz filter "
                         f"(border {nb} samples each end, decimation {q}); need at least {least}")
    xf = filtfilt(butter_lowpass_sos(4, fc / (0.5 * fs)), np.asarray(dataset.position, dtype=float))
    vel = np.gradient(xf, t)
    acc = np.gradient(vel, t)
    keep = slice(nb, n - nb)
    vel, acc = vel[keep], acc[keep]
    force = np.asarray(dataset.force, dtype=float)[keep]
    cols = _decimate(np.column_stack([force, acc, vel]), q)
    rows, rest_time = _away_from_rest(vel, q, dt, len(cols))
    if rows is not None and len(rows) < MIN_ROWS:
        raise InputError(f"{where}: the axis rests for {rest_time:.3g} s of the record and moves too little for "
                         f"inverse dynamics ({len(rows)} decimated samples left away from its rests)")
    pick = slice(None) if rows is None else rows
    return InverseDynamicsData(
        velocity=vel, acceleration=acc, force=cols[pick, 0], acceleration_d=cols[pick, 1], velocity_d=cols[pick, 2],
        time_d=t[keep][::q][pick], cutoff_hz=fc, decimation=q, border=nb, rows=rows, rest_time=rest_time)


def _away_from_rest(velocity: NDArray[np.float64], q: int, dt: float,
                    n_rows: int) -> tuple[NDArray[np.intp] | None, float]:
    """The decimated rows away from the rests of a full-rate ``velocity`` [m/s] (module text), and the
    time at rest [s]; (None, 0.0) when the axis never rests.

    Examples
    --------
    >>> v = np.r_[np.ones(500), np.zeros(300), -np.ones(500)]  # a 0.3 s rest at 1 kHz
    >>> rows, rest = _away_from_rest(v, 10, 1e-3, 130)
    >>> rest, len(rows), int(rows[41]), int(rows[42])
    (0.3, 84, 41, 88)
    """
    slow = np.abs(velocity) < REST_SHARE * float(np.percentile(np.abs(velocity), 99))
    edges = np.flatnonzero(np.diff(np.r_[0, slow.astype(np.int8), 0]))
    starts, stops = edges[0::2], edges[1::2]
    long = (stops - starts) * dt >= REST_TIME
    if not long.any():
        return None, 0.0
    keep = np.ones(n_rows, dtype=bool)
    for i0, i1 in zip(starts[long], stops[long]):
        keep[max(0, i0 // q - REST_REACH):min(n_rows, -(-i1 // q) + REST_REACH)] = False
    return np.flatnonzero(keep), float(np.sum(stops[long] - starts[long]) * dt)


def fit_inverse_dynamics(
    dataset: Dataset | InverseDynamicsData,
    *,
    model: str = "coulomb-viscous",
    asymmetric: bool | str = False,
    mass: float | None = None,
    estimate_mass: bool = True,
    offset: bool = True,
    cutoff_hz: float | None = None,
    decimation: int | None = None,
    source: str = "",
    compare: bool = True,
    axis: str | None = None,
) -> StaticFitResult:
    """Fit ``F_motor = mass a + F_ss(v) + offset`` on a trajectory (IDIM-LS).

    Parameters
    ----------
    dataset : Dataset or InverseDynamicsData
        The record, or one already prepared by :func:`prepare_inverse_dynamics`.
    model : {"coulomb-viscous", "stribeck"}
        Static map ``F_ss``.
    asymmetric : bool or "auto"
        One parameter set per direction; ``auto``: the map of lower BIC. A symmetric (or
        ``auto``) fit also fits the direction-dependent map and tests the directions
        against each other (:attr:`StaticFitResult.direction_test`), warning when they differ.
    mass : float, optional
        Known mass [kg] (then not estimated).
    estimate_mass : bool
        Estimate the mass (ignored when ``mass`` is given).
    offset : bool
        Estimate a constant force offset [N] (not with ``asymmetric``).
    cutoff_hz, decimation : optional
        Processing (see :func:`prepare_inverse_dynamics`).
    source : str
        Data source, for the report.
    compare : bool
        Also fit the other model and compare.
    axis : {"linear", "rotary"}, optional
        Axis kind, whose units the result names (:mod:`ident.units`); default: the record's
        (``dataset.axis``), linear for prepared data.

    Returns
    -------
    StaticFitResult

    Raises
    ------
    InputError
        Neither ``mass`` nor ``estimate_mass``, ``offset`` with ``asymmetric``, a bad mass,
        or a record without motion.
    FitError
        The least-squares problem has no finite solution.

    Examples
    --------
    >>> t = np.arange(0.0, 10.0, 1e-3)
    >>> x = 0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * np.sin(2 * np.pi * 3.1 * t)
    >>> v = np.gradient(x, t); a = np.gradient(v, t)
    >>> F = 95.0 * a + 200.0 * v + 20.0 * np.sign(v) - 3.0
    >>> res = fit_inverse_dynamics(Dataset(time=t, position=x, force=F))
    >>> {k: round(x, 1) for k, x in res.values().items()}
    {'F_c': 20.0, 'sigma_2': 200.0, 'mass': 95.0, 'offset': -3.0}
    """
    _check_model(model)
    check_asymmetric(asymmetric)
    if axis is None:
        axis = "linear" if isinstance(dataset, InverseDynamicsData) else getattr(dataset, "axis", "linear")
    units = unit_system(check_axis(axis))
    auto = asymmetric == "auto"
    both = bool(asymmetric) and not auto
    if not auto:
        _offset_check(both, offset)
    if mass is not None:
        from ident.models.plant import PLANT_PARAMETERS

        top = next(spec.upper for spec in PLANT_PARAMETERS if spec.name == "mass")  # the model file's bound
        if not (isinstance(mass, (int, float)) and math.isfinite(mass) and 0 < mass <= top):
            raise InputError(f"The 'mass' parameter must be a positive number up to {top:g} {units.mass}. Got "
                             f"{mass!r} instead.")
        estimate_mass = False
    elif not estimate_mass:
        raise InputError(f"the inverse-dynamics route needs the mass: give the 'mass' parameter ({units.mass}) or set "
                         "'estimate_mass'")
    if isinstance(dataset, InverseDynamicsData):
        prep = dataset
    else:
        source = source or dataset.source
        check_motion(dataset)
        prep = prepare_inverse_dynamics(dataset, cutoff_hz, decimation)
    v, a = prep.velocity_d, prep.acceleration_d
    sliding = (np.abs(v) > 0.05 * np.max(np.abs(v))) & (np.abs(a) * STEADY_TIME < 0.5 * np.abs(v))
    what = "quasi-steady sliding samples"
    narrow = speed_span_warning(both, v[sliding], what, units)
    first = _fit_id(prep, "coulomb" if narrow else model, both, mass, estimate_mass, offset and not both, source,
                    narrow, units)
    test = None
    if not both:
        # One speed: the two directions' friction levels are still compared (a level per direction).
        narrow_sides = (speed_span_warning(True, v[sliding], what, units) or narrow) if narrow else None
        try:
            other_side = _fit_id(prep, "coulomb" if narrow else model, True, mass, estimate_mass, False, source,
                                 narrow_sides, units)
        except (InputError, FitError):
            other_side = None
        if other_side is not None:
            test = direction_test(first[0], other_side[0], first[1].bic, other_side[1].bic, offset, units)
            if auto and test.prefers_asymmetric:
                test = replace(test, chosen="direction-dependent")
                first = other_side
    chosen_both = first[0].asymmetric
    rows = [first[1]]
    if compare and not narrow:
        other = "coulomb-viscous" if model == "stribeck" else "stribeck"
        try:
            rows.append(_fit_id(prep, other, chosen_both, mass, estimate_mass, offset and not chosen_both,
                                source, units=units)[1])
        except (InputError, FitError):
            pass
    result = first[0]
    warnings = list(result.summary.warnings)
    if test is not None and test.differs and not chosen_both:
        warnings.insert(0, test.warning())
    if chosen_both and offset:
        warnings.insert(0, OFFSET_ABSORBED)
    return replace(result, comparison=tuple(sorted(rows, key=lambda r: MODELS.index(r.model))),
                   curves=map_curves(result), direction_test=test,
                   parameters=note_linear_coefficients(result.parameters),
                   summary=replace(result.summary, warnings=tuple(warnings))).on_axis(axis)


#: What the failure of an estimated mass suggests (``{mass}``: the unit of the mass); a fit that
#: takes no known mass (the closed-loop fit's start) puts its own advice in its place.
MASS_HINT = "give the 'mass' parameter ({mass}) or fit a record with gross sliding and accelerations"


def _mass_at_bound(mass: float, residual: NDArray[np.float64], force: NDArray[np.float64], source: str,
                   units: UnitSystem = LINEAR) -> str:
    """Why a fit whose estimated mass [kg, kg m^2] ended at its bound failed (the FitError's message)."""
    from ident.fitting.static.layout import MASS_SPEC

    bound = MASS_SPEC.lower if abs(mass - MASS_SPEC.lower) <= abs(mass - MASS_SPEC.upper) else MASS_SPEC.upper
    rel = 100.0 * float(np.linalg.norm(residual) / max(float(np.linalg.norm(force)), 1e-300))
    what = "inertia" if units.axis == "rotary" else "mass"
    return (f"{source or 'record'}: the estimated {what} ended at its bound {bound:g} {units.mass} (relative "
            f"{units.force_name} error {rel:.3g} %): no {what} explains the {units.force_name} with the static "
            f"map, so the other parameters and their standard errors mean nothing; the {units.force_name} is not "
            f"{what} times acceleration plus a static map of the velocity (pre-sliding, hysteresis) or the "
            f"accelerations are too small; {MASS_HINT.format(mass=units.mass)}")


def _fit_id(
    prep: InverseDynamicsData, model: str, asymmetric: bool, mass: float | None, estimate_mass: bool,
    offset: bool, source: str, level_only: str | None = None, units: UnitSystem = LINEAR,
) -> tuple[StaticFitResult, ModelComparison]:
    layout = _Layout(model, asymmetric, mass=estimate_mass, offset=offset)
    v_full = prep.velocity
    y = prep.force - (mass * prep.acceleration_d if mass is not None else 0.0)
    other_cols = []
    if estimate_mass:
        other_cols.append(prep.acceleration_d)
    if offset:
        other_cols.append(np.ones_like(y))
    extra = np.column_stack(other_cols) if other_cols else None
    for suffix, mask in zip(layout.sides, layout.side_masks(prep.velocity_d)):
        if int(np.sum(mask)) < 3 * len(layout.names):
            direction = {"_pos": "positive", "_neg": "negative"}.get(suffix, "any")
            raise InputError(f"{source or 'record'}: too few samples moving in the {direction} direction for a "
                             f"direction-dependent fit")
    ones = np.ones(len(y))
    friction = _DecimatedFriction(layout, v_full, prep.decimation, prep.rows)
    starts = _grid_starts(layout, v_full, y, ones, extra, None, n_keep=1, basis=friction.grid_basis)
    i_mass = layout.n_friction
    i_offset = i_mass + (1 if estimate_mass else 0)

    def residual(z: NDArray[np.float64]) -> NDArray[np.float64]:
        pred = friction.force(z)
        if estimate_mass:
            pred = pred + z[i_mass] * prep.acceleration_d
        if offset:
            pred = pred + z[i_offset]
        return y - pred

    def jacobian(z: NDArray[np.float64]) -> NDArray[np.float64]:
        cols = [friction.jacobian(z)]
        if estimate_mass:
            cols.append(prep.acceleration_d[:, None])
        if offset:
            cols.append(ones[:, None])
        return -np.hstack(cols)

    sol = solve(layout, residual, starts, max_nfev=100, jac=jacobian)
    if "mass" in sol.at_bound:
        raise FitError(_mass_at_bound(sol.values[i_mass], sol.residual, prep.force, source, units))
    values = dict(zip(layout.names, sol.values))
    idim_ls: dict[str, float] = {}

    def widen(held: Any) -> Any:
        # The decimated residuals are correlated (the filters, a model error that lasts): the
        # IDIM-LS covariance, kept for comparison with published figures, is raised to a
        # delete-one-block jackknife's in every direction.
        held = held.hold(())  # the IDIM-LS covariance with the parameters held so far (none widened)
        idim_ls.clear()
        idim_ls.update({n: se for n in held.names if (se := held.stderr_of(n)) is not None})
        jack = block_jackknife(held, JACKKNIFE_BLOCKS)
        if held.covariance is None or jack is None:
            return held
        free = [held.names.index(n) for n in held.free()]  # the held and bounded rows are not numbers
        cov = held.covariance.copy()
        cov[np.ix_(free, free)] = widened(cov[np.ix_(free, free)], jack[np.ix_(free, free)])
        return replace(held, covariance=cov)

    # What the data cannot identify is judged on the widened errors too (a shape parameter whose
    # IDIM-LS error is below its value, its jackknife's above, is not identified).
    sol, params, names, corr, warnings = flag_and_estimate(layout, widen(sol), values, prep.velocity_d,
                                                           MIN_STRIBECK_SAMPLES, "decimated samples", mass, level_only,
                                                           a=prep.acceleration_d, widen=widen, units=units)
    if level_only:
        model = "coulomb-viscous"
    rss = float(np.sum(sol.residual**2))
    rmse = float(np.sqrt(np.mean(sol.residual**2)))
    k = len(layout.names) - len(sol.at_bound)
    n = len(y)
    aic, bic = information_criteria(rss, n, k)
    rel = 100.0 * float(np.linalg.norm(sol.residual) / np.linalg.norm(prep.force))
    linear = model == "coulomb-viscous"
    method = ("IDIM-LS: linear least squares on the decimated observation matrix" if linear else
              "IDIM with nonlinear least squares on the decimated columns")
    summary = FitSummary(method=f"{method} (relative force error {rel:.3g} %)", n_samples=n, rmse=rmse, rss=rss,
                         aic=aic, bic=bic, condition=sol.condition, source=source, warnings=tuple(warnings),
                         uncertainty="s^2 (J^T J)^-1 of the decimated samples, scaled by the residual variance "
                                     "(the IDIM-LS standard errors, fit.processing.idim_ls_stderr), raised to a "
                                     f"delete-one-block jackknife's over {JACKKNIFE_BLOCKS} runs of neighbouring "
                                     "samples in every direction (correlated residuals)" + conditional_on(params))
    friction_seen = prep.force - values.get("mass", mass or 0.0) * prep.acceleration_d - values.get("offset", 0.0)
    result = StaticFitResult(
        model_name=model, asymmetric=asymmetric, route="inverse-dynamics", parameters=params, fitted_names=names,
        correlation=corr, summary=summary, points_velocity=prep.velocity_d, points_force=friction_seen,
        points_stderr=None, processing={**prep.processing(), "idim_ls_stderr": {
            p.name: idim_ls[p.name] for p in params if p.stderr is not None and p.name in idim_ls}})
    return result, ModelComparison.from_rss(model, n, k, rss, rmse, tuple(sol.at_bound))



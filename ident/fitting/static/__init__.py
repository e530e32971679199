"""Static friction fits: the friction-velocity map, and mass and offset by inverse dynamics.

Two routes, one result type (:class:`StaticFitResult`):

* **Plateaus** (:func:`fit_stribeck`): the constant-velocity plateaus of a record
  (:func:`~ident.fitting.plateaus.find_plateaus`) give points ``(v_j, F_j)`` with
  standard errors; ``F_j = F_ss(v_j) [+ offset]`` is fitted by bounded, weighted
  nonlinear least squares. The weights are the effective variances
  ``sigma_F^2 + (dF_ss/dv sigma_v)^2`` (errors in both coordinates).
* **Inverse dynamics** (:func:`fit_inverse_dynamics`), for any trajectory, as IDIM-LS
  does it (Gautier; the EMPS benchmark): the position is low-pass filtered forwards and
  backwards (4th-order Butterworth, ``filtfilt``), differentiated twice by central
  differences, and every column of ``F_motor = mass a + F_ss(v) + offset`` is decimated
  (parallel filtering with an order-8 Chebyshev filter run both ways, then one sample in
  ``decimation`` kept). Linear models (Coulomb-viscous) are solved by least squares in
  one step, exactly IDIM-LS; the Stribeck map by nonlinear least squares on the same
  decimated columns.

Starting values need no user guess: for a grid of ``(v_s, delta)`` the model is linear in
the other parameters (``F_c``, ``F_s``, ``sigma_2``, mass, offset), so each grid point is a
linear least-squares problem; the best one starts the nonlinear fit.

Uncertainties are ``s^2 (J^T J)^-1`` (lmfit's scaled covariance, :mod:`ident.fitting.lsq`);
a parameter at a bound has none, and ``F_s``, ``v_s``, ``delta`` are flagged as not identifiable when no data lie
in the Stribeck region or their standard errors exceed their values.

A record at one sliding speed (plateau speeds, or quasi-steady sliding samples, spanning
less than ``MIN_SPEED_SPAN``: a reciprocating tribometer) cannot tell viscous from Coulomb
friction (``sgn v`` and ``v`` are the same regressor up to a constant) nor show the
Stribeck curve. Fitting them anyway turns drifts between strokes into a huge ``sigma_2``
and a meaningless ``F_c``. Such a record gets the friction level alone, ``F_c`` at the
recorded speed, written as a coulomb-viscous model with ``sigma_2`` held at 0 (fixed,
flagged not identifiable), and a warning that says why.

Modules: :mod:`.layout` (parameters, friction columns, linear starts), :mod:`.solve`
(the nonlinear step, parameter rows), :mod:`.identifiability`, :mod:`.plateau_fit`,
:mod:`.inverse_dynamics`, :mod:`.result`, :mod:`.front` (:func:`fit_static`,
:func:`validate_static`) and :mod:`.plots`.
"""

from ident.fitting.static.front import fit_static, validate_static
from ident.fitting.static.identifiability import (
    MIN_SPEED_SPAN,
    MIN_STRIBECK_PLATEAUS,
    MIN_STRIBECK_SAMPLES,
    STEADY_TIME,
)
from ident.fitting.static.inverse_dynamics import (
    InverseDynamicsData,
    fit_inverse_dynamics,
    prepare_inverse_dynamics,
)
from ident.fitting.static.layout import MODELS, ROUTES, static_model
from ident.fitting.static.plateau_fit import fit_stribeck
from ident.fitting.static.result import (
    DirectionCurve,
    MapCurves,
    StaticFitResult,
    StaticValidation,
)

__all__ = [
    "MIN_SPEED_SPAN",
    "MIN_STRIBECK_PLATEAUS",
    "MIN_STRIBECK_SAMPLES",
    "MODELS",
    "ROUTES",
    "STEADY_TIME",
    "DirectionCurve",
    "InverseDynamicsData",
    "MapCurves",
    "StaticFitResult",
    "StaticValidation",
    "fit_inverse_dynamics",
    "fit_static",
    "fit_stribeck",
    "prepare_inverse_dynamics",
    "static_model",
    "validate_static",
]

"""The front functions: :func:`fit_static` picks the route that suits a record;
:func:`validate_static` checks a fitted model on another record.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ident.data.dataset import Dataset, require_dataset
from ident.errors import InputError
from ident.fitting.plateaus import Plateau, find_plateaus, lost_plateaus, plateau_arrays
from ident.fitting.static.direction import check_asymmetric
from ident.fitting.static.inverse_dynamics import (
    fit_inverse_dynamics,
    prepare_inverse_dynamics,
)
from ident.fitting.static.layout import ROUTES, _check_model, _offset_check, check_motion
from ident.fitting.static.plateau_fit import fit_stribeck
from ident.fitting.static.result import StaticFitResult, StaticValidation
from ident.models.parameters import check_flag, is_real
from ident.units import LINEAR, UnitSystem, unit_system


def fit_static(
    dataset: Dataset,
    *,
    model: str = "stribeck",
    asymmetric: bool | str = False,
    mass: float | None = None,
    estimate_mass: bool = False,
    offset: bool = False,
    route: str = "auto",
    cutoff_hz: float | None = None,
    decimation: int | None = None,
    compare: bool = True,
    position_force: str = "none",
) -> StaticFitResult:
    """Fit the static friction map of a record by the route that suits it.

    Parameters
    ----------
    dataset : Dataset
        The record.
    model : {"stribeck", "coulomb-viscous"}
        Static map.
    asymmetric : bool or "auto"
        Direction-dependent parameters; ``auto``: the symmetric or the direction-dependent
        map, whichever has the lower BIC. Symmetric and ``auto`` fits carry a
        :attr:`~StaticFitResult.direction_test`, and a symmetric fit warns when the two
        directions differ beyond their uncertainty.
    mass : float, optional
        Known mass [kg] (inverse-dynamics route).
    estimate_mass : bool
        Estimate the mass (inverse-dynamics route).
    offset : bool
        Fit a constant force offset [N].
    route : {"auto", "plateaus", "inverse-dynamics"}
        ``auto``: inverse dynamics when a mass is given or asked for, else the plateaus
        (an error if the record has none).
    cutoff_hz, decimation : optional
        Processing of the inverse-dynamics route (see :func:`prepare_inverse_dynamics`).
    compare : bool
        Also fit the other model and compare.
    position_force : {"none", "auto", "periodic", "table"}
        Fit a position-dependent force ``g(x)`` jointly on the plateau route and take the
        plateau means of ``F - g(x)``, with ``g``'s uncertainty in their covariance
        (:func:`ident.fitting.position.plateau_covariance`). ``none`` fits none, but the
        plateau route still runs the periodic force's detection
        (:func:`ident.fitting.position.position_force_warning`) and warns when it finds one:
        the plateau means then keep it, and the map's standard errors do not cover it.

    Returns
    -------
    StaticFitResult
        On a rotary record (``dataset.axis == "rotary"``) its units are rad, N m, kg m^2: in
        the parameters and in every text (warnings, notes, ``fit.uncertainty``).

    Raises
    ------
    InputError
        Not a :class:`~ident.data.dataset.Dataset`; constant position; a record the file
        readers would refuse (:meth:`~ident.data.dataset.Dataset.check`: too short, a
        position in mm given as m...); no plateaus where they are needed; inconsistent options.

    Examples
    --------
    >>> t = np.arange(0.0, 4.0, 1e-3)
    >>> d = Dataset(time=t, position=np.zeros_like(t), force=np.zeros_like(t), source="still.csv")
    >>> fit_static(d)  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: still.csv: column 'position' is constant (0 m): the axis never moves, so the record
        holds no friction-velocity information
    """
    require_dataset(dataset, "fit_static")
    _check_options(estimate_mass=estimate_mass, offset=offset, compare=compare, route=route, cutoff_hz=cutoff_hz,
                   decimation=decimation)
    return _fit_static(dataset, model=model, asymmetric=asymmetric, mass=mass, estimate_mass=estimate_mass,
                       offset=offset, route=route, cutoff_hz=cutoff_hz, decimation=decimation, compare=compare,
                       position_force=position_force)


def _check_options(*, estimate_mass: object, offset: object, compare: object, route: object, cutoff_hz: object,
                   decimation: object) -> None:
    """The types of :func:`fit_static`'s options (InputError naming the wrong one; the values are checked later)."""
    for name, value in (("estimate_mass", estimate_mass), ("offset", offset), ("compare", compare)):
        check_flag(value, name)
    if not isinstance(route, str) or route not in ROUTES:
        raise InputError(f"The 'route' parameter must be one of {', '.join(ROUTES)}. Got {route!r} instead.")
    if cutoff_hz is not None and not is_real(cutoff_hz):  # its range, below the Nyquist frequency, is checked later
        raise InputError(f"The 'cutoff_hz' parameter must be a number in Hz or None. Got {cutoff_hz!r} instead.")
    if decimation is not None and (isinstance(decimation, bool) or not isinstance(decimation, (int, np.integer))
                                   or decimation < 1):
        raise InputError(f"The 'decimation' parameter must be an int >= 1 or None. Got {decimation!r} instead.")


def _fit_static(dataset: Dataset, *, model: str, asymmetric: bool | str, mass: float | None, estimate_mass: bool,
                offset: bool, route: str, cutoff_hz: float | None, decimation: int | None, compare: bool,
                position_force: str) -> StaticFitResult:
    """:func:`fit_static` after the types of its options are checked."""
    _check_model(model, route)
    check_asymmetric(asymmetric)
    if asymmetric != "auto":
        _offset_check(bool(asymmetric), offset)
    check_motion(dataset)
    dataset.check()
    source = dataset.source
    axis = dataset.axis
    units = unit_system(axis)
    if mass is not None and estimate_mass:
        raise InputError("give either the 'mass' parameter or 'estimate_mass', not both")
    wants_id = route == "inverse-dynamics" or (route == "auto" and (mass is not None or estimate_mass))
    if route == "plateaus" and (mass is not None or estimate_mass):
        raise InputError("the plateau route does not use a mass (accelerations vanish on plateaus); drop 'mass' / "
                         "'estimate_mass' or use the inverse-dynamics route")
    if wants_id and position_force != "none":
        given = "mass" if mass is not None else "estimate_mass"
        raise InputError(f"a position force is fitted on the plateau route only; drop 'position_force' or '{given}'")
    if wants_id:
        return fit_inverse_dynamics(dataset, model=model, asymmetric=asymmetric, mass=mass,
                                    estimate_mass=estimate_mass, offset=offset, cutoff_hz=cutoff_hz,
                                    decimation=decimation, source=source, compare=compare, axis=axis)
    if position_force != "none":
        return _fit_with_position_force(dataset, position_force, model=model, asymmetric=asymmetric,
                                        offset=offset, compare=compare)
    plateaus = find_plateaus(dataset)
    if not plateaus:
        raise InputError(f"{source or 'record'}: no constant-velocity plateaus found (segments of at least 0.2 s at a "
                         "steady non-zero speed); for a general trajectory use the inverse-dynamics route: "
                         f"set 'estimate_mass' or give the 'mass' parameter ({units.mass})")
    check_dissipative(plateaus, source, units)
    result = fit_stribeck(plateaus, model=model, asymmetric=asymmetric, offset=offset, source=source, compare=compare,
                          axis=axis)
    return _warn_position_force(dataset, replace(result, lost=lost_plateaus(dataset)))


def _warn_position_force(dataset: Dataset, result: StaticFitResult) -> StaticFitResult:
    """``result`` with a last warning when the record holds a position force the plateau means keep."""
    from ident.fitting.position import position_force_warning

    warning = position_force_warning(dataset)
    if warning is None:
        return result
    return replace(result, summary=replace(result.summary, warnings=(*result.summary.warnings, warning)))


def check_dissipative(plateaus: Sequence[Plateau], source: str | None, units: UnitSystem = LINEAR) -> None:
    """Refuse plateaus on which the force, on average, works against the motion.

    On a constant-velocity plateau the motor force balances the friction (and a constant
    load), and friction dissipates: the mean over the plateaus of ``sign(v) F`` is positive
    whatever a constant load adds, since the directions come in both signs. A negative mean
    is a force logged with the wrong sign (or the wrong column). The message names ``units``.

    Raises
    ------
    InputError
        Naming how many plateaus have the force against the motion.

    Examples
    --------
    >>> from ident.fitting.plateaus import Plateau
    >>> ps = [Plateau(0, 1, 100, v, 0.0, -20.0 * np.sign(v), 0.01) for v in (0.01, -0.01, 0.02)]
    >>> check_dissipative(ps, "r.csv")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ident.errors.InputError: r.csv: the force opposes the motion on 3 of 3 plateaus (mean ... -20 N), ...
    """
    if not plateaus:
        return
    power = np.array([np.sign(p.velocity) * p.force for p in plateaus])
    if float(power.mean()) < 0.0:
        raise InputError(f"{source or 'record'}: the force opposes the motion on {int((power < 0).sum())} of "
                         f"{len(plateaus)} plateaus (mean {units.force_name} along the motion "
                         f"{float(power.mean()):.3g} {units.force}), which "
                         "friction cannot do; check the force sign (a force gain of -1) and the column mapping")


def _fit_with_position_force(dataset: Dataset, kind: str, *, model: str, asymmetric: bool | str, offset: bool,
                             compare: bool) -> StaticFitResult:
    """``g`` (``kind``) fitted, then the map on the plateaus of ``F - g(x)`` with ``g``'s uncertainty carried in.

    The covariance the fitted ``g`` gives the plateau means
    (:func:`ident.fitting.position.plateau_covariance`) is passed to the plateau fit.
    """
    from ident.fitting.position import StaticPositionFit, check_kind, fit_position_force, plateau_covariance

    check_kind(kind)
    position = fit_position_force(dataset, kind=kind)
    if not position.found:
        plain = fit_stribeck(find_plateaus(dataset), model=model, asymmetric=asymmetric, offset=offset,
                             source=dataset.source, compare=compare, axis=dataset.axis)
        return StaticPositionFit(**{**_fields(plain), "lost": lost_plateaus(dataset)}, position=position)
    plateaus = find_plateaus(dataset, position_force=position.force_function)
    if not plateaus:
        raise InputError(f"{dataset.source or 'record'}: no constant-velocity plateaus found")
    check_dissipative(plateaus, dataset.source, unit_system(dataset.axis))
    result = fit_stribeck(plateaus, model=model, asymmetric=asymmetric, offset=offset, source=dataset.source,
                          compare=compare, plateau_covariance=plateau_covariance(dataset, position, plateaus),
                          axis=dataset.axis)
    lost = lost_plateaus(dataset, position_force=position.force_function)
    return StaticPositionFit(**{**_fields(result), "lost": lost}, position=position)


def _fields(result: StaticFitResult) -> dict[str, Any]:
    return {f: getattr(result, f) for f in result.__dataclass_fields__}


def validate_static(result: StaticFitResult, dataset: Dataset) -> StaticValidation:
    """Relative force error of a fitted model on another record, ``100 norm(F - F_hat) / norm(F)``.

    A model with a mass (inverse-dynamics route, or a given mass) is compared sample by
    sample on the record processed exactly as for its fit (filter, differences,
    decimation), as the EMPS benchmark's cross-validation does. A plateau fit without a
    mass is compared on the plateaus of the record.

    Parameters
    ----------
    result : StaticFitResult
        The fit.
    dataset : Dataset
        Another record.

    Returns
    -------
    StaticValidation

    Raises
    ------
    InputError
        Not a fit and a :class:`~ident.data.dataset.Dataset`; a plateau model on a record
        without plateaus, a record without motion or one the file readers would refuse.

    Examples
    --------
    >>> from ident.models.static import stribeck_curve
    >>> v = np.r_[np.geomspace(1e-3, 0.1, 5), -np.geomspace(1e-3, 0.1, 5)]
    >>> from ident.fitting.plateaus import Plateau
    >>> ps = [Plateau(0, 1, 100, x, 0.0, float(stribeck_curve(x, 20, 20, 1, 1, 50)), 0.01) for x in v]
    >>> res = fit_stribeck(ps, model="coulomb-viscous", compare=False)
    >>> t = np.arange(0.0, 4.0, 1e-3); x = np.where(t < 2, 0.01 * t, 0.04 - 0.01 * t)
    >>> F = np.where(t < 2, 20.5, -20.5)
    >>> round(validate_static(res, Dataset(time=t, position=x, force=F)).relative_error_pct, 3)
    0.0
    """
    if not isinstance(result, StaticFitResult):
        raise InputError(f"validate_static: the 'result' parameter must be a StaticFitResult (from fit_static); "
                         f"got {type(result).__name__}")
    require_dataset(dataset, "validate_static")
    check_motion(dataset)
    dataset.check()
    source = dataset.source
    values = result.values()
    model = result.model
    if "mass" in values:
        pr = result.processing
        prep = prepare_inverse_dynamics(dataset, pr.get("cutoff_hz"), pr.get("decimation"), pr.get("border_samples"))
        friction = prep.decimate(np.asarray(model.force(prep.velocity), dtype=float))
        pred = values["mass"] * prep.acceleration_d + friction + values.get("offset", 0.0)
        y = prep.force
        method = f"inverse dynamics, {prep.cutoff_hz:.4g} Hz filter, decimation {prep.decimation}"
    else:
        plateaus = find_plateaus(dataset)
        if not plateaus:
            raise InputError(f"{source or 'record'}: no constant-velocity plateaus to validate a plateau fit on; the "
                             "model has no mass for a trajectory: refit with 'estimate_mass' or a given 'mass'")
        cols = plateau_arrays(plateaus)
        y = cols["force"]
        pred = np.asarray(model.force(cols["velocity"]), dtype=float) + values.get("offset", 0.0)
        method = f"{len(plateaus)} plateau means"
    err = y - pred
    rel = 100.0 * float(np.linalg.norm(err) / np.linalg.norm(y))
    return StaticValidation(rel, float(np.sqrt(np.mean(err**2))), len(y), method, source, result.axis)

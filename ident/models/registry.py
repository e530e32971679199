"""The registry of friction models: model-file name -> class.

Model files (read and write), the simulation engine (through ``kernel()``), friction
feedforward, the generators and validation all go through the :class:`FrictionModel`
interface, so adding a model is its own module plus one line here.

Examples
--------
>>> model_names()
('stribeck', 'coulomb-viscous', 'dahl', 'lugre', 'maxwell-slip', 'gms', 'bristle')
>>> model_class("lugre").__name__
'LuGre'

A position-dependent force (:mod:`ident.models.position`) is not a model of its own: its
``position_*`` parameters sit beside any model's, and :func:`model_from_parameters`
wraps the model in a :class:`~ident.models.position.PositionDependent`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, cast

from ident.errors import InputError
from ident.models.base import FrictionModel
from ident.models.bristle import Bristle
from ident.models.dynamic import GMS, Dahl, LuGre, MaxwellSlip
from ident.models.parameters import ParameterSpec
from ident.models.position import POSITION_FORCES, POSITION_NAMES, PositionDependent
from ident.models.static import CoulombViscous, Stribeck

REGISTRY: dict[str, Any] = {
    Stribeck.MODEL: Stribeck,
    CoulombViscous.MODEL: CoulombViscous,
    Dahl.MODEL: Dahl,
    LuGre.MODEL: LuGre,
    MaxwellSlip.MODEL: MaxwellSlip,
    GMS.MODEL: GMS,
    Bristle.MODEL: Bristle,
}
"""Every friction model by its model-file name (``AsymmetricStribeck`` is read and
written as ``stribeck`` with ``_pos``/``_neg`` names)."""


def model_names() -> tuple[str, ...]:
    """Names of the registered friction models, in registry order."""
    return tuple(REGISTRY)


def model_class(name: str) -> Any:
    """The class registered as ``name``; InputError naming the known models otherwise.

    Examples
    --------
    >>> model_class("lugree")  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'model' parameter must be one of stribeck, coulomb-viscous, dahl, lugre,
        maxwell-slip, gms, bristle. Got 'lugree' instead.
    """
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        raise InputError(f"The 'model' parameter must be one of {', '.join(REGISTRY)}. Got {name!r} instead.") from None


def model_from_parameters(name: str, values: Mapping[str, Any]) -> FrictionModel:
    """The model ``name`` built from its parameter values (every one required, none unknown).

    Examples
    --------
    >>> model_from_parameters("coulomb-viscous", {"F_c": 20.0, "sigma_2": 50.0})
    CoulombViscous(F_c=20.0, sigma_2=50.0)
    >>> model_from_parameters("coulomb-viscous", {"F_c": 20.0, "sigma_2": 50.0, "position_knots": [0.0, 0.1],
    ...                                           "position_table": [0.5, -0.5]}).position_force.KIND
    'table'
    """
    cls = model_class(name)
    model: FrictionModel
    if any(key in POSITION_NAMES for key in values):
        # A frozen dataclass's MODEL is read-only for mypy; the protocol is met at run time.
        model = cast(FrictionModel, PositionDependent.from_parameters(values, cls))
    else:
        model = cls.from_parameters(values)
    return model


def parameter_specs() -> tuple[ParameterSpec, ...]:
    """Every registered model's parameter-table rows (first row of each name), then the position force's."""
    seen: dict[str, ParameterSpec] = {}
    for cls in (*REGISTRY.values(), *POSITION_FORCES.values()):
        for spec in cls.PARAMETERS:
            seen.setdefault(spec.name, spec)
    return tuple(seen.values())

"""Friction models and the axis plant: pure numerics, no I/O, no plotting.

Every friction model satisfies :class:`FrictionModel`; :data:`REGISTRY` maps model-file
names to classes (:mod:`ident.models.registry`).
"""

from ident.models.base import FrictionModel, FrictionResponse, is_dynamic
from ident.models.bristle import Bristle
from ident.models.dynamic import GMS, Dahl, LuGre, MaxwellSlip, kernel_of, virgin_curve
from ident.models.parameters import ParameterSpec, table_text
from ident.models.plant import PLANT_PARAMETERS, AxisPlant, default_axis
from ident.models.position import (
    PeriodicForce,
    PositionDependent,
    TabulatedForce,
    at_position,
    position_force_of,
    split_position,
)
from ident.models.registry import (
    REGISTRY,
    model_class,
    model_from_parameters,
    model_names,
)
from ident.models.static import (
    AsymmetricStribeck,
    CoulombViscous,
    StaticMap,
    Stribeck,
    stribeck_curve,
)

__all__ = [
    "GMS",
    "PLANT_PARAMETERS",
    "REGISTRY",
    "AsymmetricStribeck",
    "AxisPlant",
    "Bristle",
    "CoulombViscous",
    "Dahl",
    "FrictionModel",
    "FrictionResponse",
    "LuGre",
    "MaxwellSlip",
    "ParameterSpec",
    "PeriodicForce",
    "PositionDependent",
    "StaticMap",
    "Stribeck",
    "TabulatedForce",
    "at_position",
    "default_axis",
    "is_dynamic",
    "kernel_of",
    "model_class",
    "model_from_parameters",
    "model_names",
    "position_force_of",
    "split_position",
    "stribeck_curve",
    "table_text",
    "virgin_curve",
]

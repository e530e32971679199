"""Friction models and the axis plant: pure numerics, no I/O, no plotting.

Every friction model satisfies :class:`FrictionModel`; :data:`REGISTRY` maps model-file
names to classes (:mod:`ident.models.registry`).
"""

from ident.models.base import FrictionModel, FrictionResponse, is_dynamic
from ident.models.bristle import Bristle
from ident.models.dynamic import GMS, Dahl, LuGre, MaxwellSlip, kernel_of, virgin_curve
from ident.models.parameters import ParameterSpec, table_text
from ident.models.plant import PLANT_PARAMETERS, AxisPlant, default_axis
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
    "StaticMap",
    "Stribeck",
    "default_axis",
    "is_dynamic",
    "kernel_of",
    "model_class",
    "model_from_parameters",
    "model_names",
    "stribeck_curve",
    "table_text",
    "virgin_curve",
]

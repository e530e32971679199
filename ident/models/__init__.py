"""Friction models and the axis plant: pure numerics, no I/O, no plotting."""

from ident.models.dynamic import (
    GMS,
    Dahl,
    FrictionModel,
    FrictionResponse,
    LuGre,
    MaxwellSlip,
    kernel_of,
    virgin_curve,
)
from ident.models.parameters import ParameterSpec, table_text
from ident.models.plant import PLANT_PARAMETERS, AxisPlant, default_axis
from ident.models.static import AsymmetricStribeck, CoulombViscous, StaticMap, Stribeck, stribeck_curve

__all__ = [
    "GMS", "Dahl", "LuGre", "MaxwellSlip", "FrictionModel", "FrictionResponse", "kernel_of", "virgin_curve",
    "ParameterSpec", "table_text", "PLANT_PARAMETERS", "AxisPlant", "default_axis",
    "AsymmetricStribeck", "CoulombViscous", "StaticMap", "Stribeck", "stribeck_curve",
]

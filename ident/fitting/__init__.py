"""Fits: static friction maps (plateaus, inverse dynamics), the plant FRF, result objects.

scipy is imported inside the functions that use it.
"""

from ident.fitting.plant import FrequencyResponse, PlantFitResult, estimate_frf, fit_plant, zoh_response
from ident.fitting.plateaus import Plateau, find_plateaus
from ident.fitting.results import FitSummary, ModelComparison, ParameterEstimate
from ident.fitting.static import (
    StaticFitResult,
    StaticValidation,
    fit_inverse_dynamics,
    fit_static,
    fit_stribeck,
    prepare_inverse_dynamics,
    validate_static,
)

__all__ = [
    "FrequencyResponse", "PlantFitResult", "estimate_frf", "fit_plant", "zoh_response",
    "Plateau", "find_plateaus", "FitSummary", "ModelComparison", "ParameterEstimate",
    "StaticFitResult", "StaticValidation", "fit_inverse_dynamics", "fit_static", "fit_stribeck",
    "prepare_inverse_dynamics", "validate_static",
]

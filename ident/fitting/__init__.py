"""Fits: static friction maps (plateaus, inverse dynamics), the plant FRF, the GMS and its
LuGre/Dahl comparison, result objects.

scipy, casadi and matplotlib are imported inside the functions that use them.
"""

from ident.fitting.dynamic import (
    ComparisonTable,
    DynamicFit,
    compare_models,
    fit_dahl,
    fit_lugre,
)
from ident.fitting.gms import (
    FrictionRecord,
    GMSFit,
    Refinement,
    Validation,
    fit_attraction,
    fit_gms,
    measured_friction,
    nrmse,
    predict_friction,
    refine_gms,
    validate_model,
)
from ident.fitting.plant import (
    FrequencyResponse,
    PlantFitResult,
    estimate_frf,
    fit_plant,
    zoh_response,
)
from ident.fitting.plateaus import Plateau, find_plateaus
from ident.fitting.results import FitSummary, ModelComparison, ParameterEstimate
from ident.fitting.reversals import Reversals, find_reversals
from ident.fitting.static import (
    StaticFitResult,
    StaticValidation,
    fit_inverse_dynamics,
    fit_static,
    fit_stribeck,
    prepare_inverse_dynamics,
    validate_static,
)
from ident.fitting.virgin import (
    ElementSelection,
    KnotsFit,
    PooledVirginCurve,
    fit_knots,
    select_elements,
)

__all__ = [
    "ComparisonTable",
    "DynamicFit",
    "ElementSelection",
    "FitSummary",
    "FrequencyResponse",
    "FrictionRecord",
    "GMSFit",
    "KnotsFit",
    "ModelComparison",
    "ParameterEstimate",
    "PlantFitResult",
    "Plateau",
    "PooledVirginCurve",
    "Refinement",
    "Reversals",
    "StaticFitResult",
    "StaticValidation",
    "Validation",
    "compare_models",
    "estimate_frf",
    "find_plateaus",
    "find_reversals",
    "fit_attraction",
    "fit_dahl",
    "fit_gms",
    "fit_inverse_dynamics",
    "fit_knots",
    "fit_lugre",
    "fit_plant",
    "fit_static",
    "fit_stribeck",
    "measured_friction",
    "nrmse",
    "predict_friction",
    "prepare_inverse_dynamics",
    "refine_gms",
    "select_elements",
    "validate_model",
    "validate_static",
    "zoh_response",
]

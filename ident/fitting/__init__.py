"""Fits: static friction maps (plateaus, inverse dynamics), the plant FRF, the GMS and its
LuGre/Dahl comparison, result objects.

scipy, casadi and matplotlib are imported inside the functions that use them, and each name
below is imported from its module on first use (a command loads only the fits it runs).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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
        PlantErrorBudget,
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

_MODULES: dict[str, str] = {
    "ComparisonTable": "ident.fitting.dynamic",
    "DynamicFit": "ident.fitting.dynamic",
    "ElementSelection": "ident.fitting.virgin",
    "FitSummary": "ident.fitting.results",
    "FrequencyResponse": "ident.fitting.plant",
    "FrictionRecord": "ident.fitting.gms",
    "GMSFit": "ident.fitting.gms",
    "KnotsFit": "ident.fitting.virgin",
    "ModelComparison": "ident.fitting.results",
    "ParameterEstimate": "ident.fitting.results",
    "PlantErrorBudget": "ident.fitting.plant",
    "PlantFitResult": "ident.fitting.plant",
    "Plateau": "ident.fitting.plateaus",
    "PooledVirginCurve": "ident.fitting.virgin",
    "Refinement": "ident.fitting.gms",
    "Reversals": "ident.fitting.reversals",
    "StaticFitResult": "ident.fitting.static",
    "StaticValidation": "ident.fitting.static",
    "Validation": "ident.fitting.gms",
    "compare_models": "ident.fitting.dynamic",
    "estimate_frf": "ident.fitting.plant",
    "find_plateaus": "ident.fitting.plateaus",
    "find_reversals": "ident.fitting.reversals",
    "fit_attraction": "ident.fitting.gms",
    "fit_dahl": "ident.fitting.dynamic",
    "fit_gms": "ident.fitting.gms",
    "fit_inverse_dynamics": "ident.fitting.static",
    "fit_knots": "ident.fitting.virgin",
    "fit_lugre": "ident.fitting.dynamic",
    "fit_plant": "ident.fitting.plant",
    "fit_static": "ident.fitting.static",
    "fit_stribeck": "ident.fitting.static",
    "measured_friction": "ident.fitting.gms",
    "nrmse": "ident.fitting.gms",
    "predict_friction": "ident.fitting.gms",
    "prepare_inverse_dynamics": "ident.fitting.static",
    "refine_gms": "ident.fitting.gms",
    "select_elements": "ident.fitting.virgin",
    "validate_model": "ident.fitting.gms",
    "validate_static": "ident.fitting.static",
    "zoh_response": "ident.fitting.plant",
}
"""Public name -> the module that defines it."""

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
    "PlantErrorBudget",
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


def __getattr__(name: str) -> Any:
    """The public name ``name``, imported from its module on first use."""
    if name not in _MODULES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_MODULES[name]), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_MODULES))

"""GMS identification: elements from the virgin curve, attraction ``C``, time-domain refinement.

Pipeline of :func:`fit_gms` (each step a function of its own):

1. :func:`measured_friction`: ``F = force - mass a - offset`` with force and position
   low-passed zero-phase at the same cut-off (no lag between them).
2. :func:`~ident.fitting.reversals.find_reversals` and the Masing estimates of every
   branch, pooled (:mod:`ident.fitting.virgin`).
3. :func:`~ident.fitting.virgin.fit_knots` (or ``select_elements`` for ``auto``) and
   ``k_j``, ``W_j``, ``alpha_j`` from the knots (the model-file contract).
4. :func:`fit_attraction`: ``C`` by a bounded 1-D search (coarse log grid, then Brent)
   of the exact kernel's time-domain residual, elements fixed; then
   :func:`refine_gms`: all of ``k_i``, ``W_i``, ``C`` together in the time domain.
5. NRMSE of the identified model driven by the measured displacement.

Modules: :mod:`~ident.fitting.gms.record` (the friction of a record, weights),
:mod:`~ident.fitting.gms.prediction` (predictions and their NRMSE),
:mod:`~ident.fitting.gms.pattern` and :mod:`~ident.fitting.gms.refinement` (the time-domain
stages and why they are built as they are), :mod:`~ident.fitting.gms.result` (:class:`GMSFit`),
:mod:`~ident.fitting.gms.plots` (its figure) and :mod:`~ident.fitting.gms.fit` (:func:`fit_gms`).
"""

from ident.fitting.gms.fit import estimate_gms_drive, fit_gms
from ident.fitting.gms.pattern import PatternModel, linear_recurrence
from ident.fitting.gms.prediction import (
    Validation,
    nrmse,
    predict_friction,
    simulate_pattern,
    validate_model,
)
from ident.fitting.gms.record import (
    FrictionRecord,
    default_weights,
    drive_corrected,
    measured_friction,
    time_step_warning,
)
from ident.fitting.gms.refinement import (
    C_BOUNDS,
    AttractionFit,
    Refinement,
    fit_attraction,
    refine_gms,
)
from ident.fitting.gms.result import GMSFit

__all__ = [
    "C_BOUNDS",
    "AttractionFit",
    "FrictionRecord",
    "GMSFit",
    "PatternModel",
    "Refinement",
    "Validation",
    "default_weights",
    "drive_corrected",
    "fit_attraction",
    "estimate_gms_drive",
    "fit_gms",
    "linear_recurrence",
    "measured_friction",
    "nrmse",
    "predict_friction",
    "refine_gms",
    "simulate_pattern",
    "time_step_warning",
    "validate_model",
]

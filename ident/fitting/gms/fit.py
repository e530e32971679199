"""The GMS fit from a record: :func:`fit_gms` runs the steps of :mod:`ident.fitting.gms` in order."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ident.errors import InputError
from ident.fitting.gms.prediction import Validation, validate_model
from ident.fitting.gms.record import FrictionRecord, default_weights
from ident.fitting.gms.refinement import fit_attraction, refine_gms
from ident.fitting.gms.result import GMSFit
from ident.fitting.reversals import find_reversals
from ident.fitting.virgin import (
    AUTO_MAX_ELEMENTS,
    MAX_ELEMENTS,
    fit_knots,
    pool_virgin_curves,
    select_elements,
    virgin_curve_estimates,
)
from ident.models.dynamic import GMS, GMS_PARAMETERS


def _check_elements_arg(elements: int | str) -> int | None:
    if elements == "auto":
        return None
    try:
        n = int(elements)
    except (TypeError, ValueError):
        n = None
    if n is None or isinstance(elements, bool) or str(elements).strip() != str(n) or not 1 <= n <= MAX_ELEMENTS:
        raise InputError(f"The 'elements' parameter must be an int in [1, {MAX_ELEMENTS}] or 'auto'. "
                         f"Got {elements!r} instead.")
    return n


def fit_gms(
    record: FrictionRecord,
    static: Any,
    elements: int | str = "auto",
    refine: bool = True,
    fit_sum_W: bool = False,
    held_out: Sequence[tuple[str, FrictionRecord]] = (),
    compare: bool = True,
    max_elements: int = AUTO_MAX_ELEMENTS,
    hysteresis: float | None = None,
    min_excursion: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> GMSFit:
    """Identify a GMS from a record (module docstring), validate it, compare with LuGre/Dahl/static.

    Parameters
    ----------
    record : FrictionRecord
        From :func:`measured_friction`.
    static : static map
        The static model (its ``F_s`` sets ``sum W``, its ``s(v)`` the slip levels).
    elements : int or "auto"
        Number of elements, or ``auto`` (knee of the residual curve).
    refine : bool
        Run the time-domain refinement (stage 2).
    fit_sum_W : bool
        Let the refinement move ``sum W`` (and so ``F_s``) away from the static model.
    held_out : sequence of (label, FrictionRecord)
        Records for validation only.
    compare : bool
        Fit LuGre and Dahl and build the comparison table.
    max_elements : int
        Largest N tried by ``auto``.
    hysteresis, min_excursion : float, optional
        Reversal detection settings [m] (:func:`~ident.fitting.reversals.find_reversals`).
    progress : callable, optional
        Called with one line of text at each step (the command line prints them).

    Returns
    -------
    GMSFit

    Raises
    ------
    InputError
        No reversals, no pre-sliding range, more elements than the data support, bad
        ``elements``.
    FitError
        A fit failed to converge.

    Examples
    --------
    >>> from ident.data.generators import generate_presliding
    >>> from ident.fitting.gms import measured_friction
    >>> from ident.models import Stribeck
    >>> exp = generate_presliding(seed=1, amplitudes=(25e-6, 8e-6, 3e-6), frequency=0.5, gross_amplitude=0.0)
    >>> rec = measured_friction(exp.dataset, mass=20.0)
    >>> fit = fit_gms(rec, Stribeck(), elements=4, compare=False)
    >>> bool(fit.validations["refined"][0].nrmse < 0.01), fit.model.n_elements
    (True, 4)
    """
    n_fixed = _check_elements_arg(elements)
    if progress is not None and not callable(progress):
        raise InputError(f"The 'progress' parameter must be a callable taking one str, or None. Got {progress!r} "
                         f"instead.")

    def say(text: str) -> None:
        if progress is not None:
            progress(text)

    warnings: list[str] = list(record.warnings)
    for label, rec in held_out:
        warnings += [f"held-out record {label}: {w}" for w in rec.warnings]
    say(f"fit-gms: {record.n_samples} samples of {record.source or 'record'}")
    reversals = find_reversals(record.time, record.position, hysteresis, min_excursion)
    if not reversals.reversals:
        raise InputError(f"{record.source or 'record'}: no velocity reversals found (hysteresis "
                         f"{reversals.hysteresis * 1e6:.3g} um); expected a pre-sliding record with reversals "
                         f"(e.g. `ident generate presliding`)")
    raw = virgin_curve_estimates(record.position, record.friction, reversals)
    estimates = virgin_curve_estimates(record.position, record.friction, reversals, static=static,
                                       velocity=record.velocity)
    if not estimates:
        raise InputError(f"{record.source or 'record'}: {len(reversals.reversals)} reversal(s) but no branch longer "
                         f"than {reversals.min_excursion * 1e6:.3g} um; expected pre-sliding excursions")
    where = record.source or "record"
    try:
        pooled = pool_virgin_curves(estimates, reversals.resolution)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    sum_W = float(np.asarray(static.kernel_params())[1])
    if abs(pooled.top - sum_W) > 0.05 * sum_W:
        warnings.append(f"the virgin curve's plateau ({pooled.top:.4g} N) differs from the static model's F_s "
                        f"({sum_W:.4g} N) by {100 * (pooled.top / sum_W - 1):+.1f} %: check the static model, mass "
                        f"and offset")
    selection = None
    if n_fixed is None:
        say("  choosing the number of elements (knots fits N = 1..)")
        selection = select_elements(pooled, max_elements=max_elements, sum_W=sum_W, progress=progress)
        knots = selection.best
    else:
        try:
            knots = fit_knots(pooled, n_fixed, sum_W=sum_W)
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
    say(knots.report())
    close = [j for j in range(knots.n_elements - 1) if knots.knots[j + 1] < knots.knots[j] * 1.05]
    tiny = [j + 1 for j, a in enumerate(knots.alpha) if a < 1e-3]
    if close or tiny:
        warnings.append(f"{knots.n_elements} elements are more than the virgin curve resolves (coincident knots or "
                        f"elements of negligible weight: {sorted(set([j + 1 for j in close] + tiny))}); fewer "
                        f"elements or 'auto' is advised")
    weights = default_weights(record, reversals)
    if weights.min() == 0.0:
        left = record.time[weights == 0.0]
        warnings.append(f"{len(left)} samples ({left[0]:.3f}..{left[-1]:.3f} s) left out of the time-domain fit: "
                        f"reversals faster than the sampling resolves, or an unknown initial state")
    start = GMS.from_elements(knots.k, np.asarray(knots.W), 2000.0, static)
    say("  attraction C by 1-D search (elements fixed)")
    attraction = fit_attraction(start, record, weights)
    knots_model = replace(start, C=attraction.C)
    if not attraction.identifiable:
        knots_model = replace(start, C=GMS_PARAMETERS[3].default)
        warnings.append("C is not identifiable from these data (no Stribeck effect: pre-sliding only or a Coulomb "
                        f"static model); kept at {knots_model.C:g} N/s")
    elif attraction.at_bound:
        warnings.append(f"C is at its search bound ({attraction.C:.3g} N/s)")
    refinement = None
    if refine:
        say("  time-domain refinement of k, W, C")
        refinement = refine_gms(knots_model, record, weights, fit_sum_W=fit_sum_W, fit_C=attraction.identifiable,
                                progress=progress)
        C_row = next(p for p in refinement.parameters if p.name == "C")
        if C_row.note == "at its bound":
            warnings.append(f"the refined C is at its bound ({C_row.value:.3g} N/s)")
    stages: dict[str, GMS] = {"knots": knots_model}
    if refinement is not None:
        stages["refined"] = refinement.model
    validations: dict[str, tuple[Validation, ...]] = {}
    for stage, m in stages.items():
        rows = [validate_model(m, record, "fit record", weights)]
        rows += [validate_model(m, rec, label) for label, rec in held_out]
        validations[stage] = tuple(rows)
    comparison = None
    if compare:
        from ident.fitting.dynamic import compare_models

        say("  LuGre and Dahl fits for the comparison")
        comparison = compare_models(stages.get("refined", knots_model), static, record, weights, held_out,
                                    sigma_0_start=float(knots.slopes[0]), progress=progress)
    return GMSFit(record, reversals, estimates, raw, pooled, selection, knots, attraction, knots_model, refinement,
                  weights, validations, comparison, tuple(rec for _, rec in held_out), tuple(warnings))

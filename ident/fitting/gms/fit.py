"""The GMS fit from a record: :func:`fit_gms` runs the steps of :mod:`ident.fitting.gms` in order."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ThreadPoolExecutor
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.data.delay import (
    DEFAULT_MAX_DELAY_SAMPLES,
    DriveEstimate,
    _ms,
    check_drive_setting,
    estimate_drive,
    sampled_friction_average,
)
from ident.errors import InputError
from ident.fitting.gms.prediction import Validation, validate_model
from ident.fitting.gms.record import FrictionRecord, default_cutoff, default_weights, drive_corrected
from ident.fitting.gms.refinement import (
    TIMING_BOUND,
    AttractionFit,
    Refinement,
    fit_attraction,
    fit_level_shift,
    refine_gms,
    shifted_levels,
    timing_at_bound,
)
from ident.fitting.gms.result import GMSFit
from ident.fitting.reversals import Reversals, find_reversals
from ident.fitting.virgin import (
    AUTO_MAX_ELEMENTS,
    MAX_ELEMENTS,
    UNRESOLVED_RISE,
    KnotsFit,
    PooledVirginCurve,
    fit_knots,
    pool_virgin_curves,
    select_elements,
    virgin_curve_estimates,
)
from ident.models.dynamic import GMS, GMS_PARAMETERS
from ident.models.parameters import MAX_RELATIVE_STDERR, stderr_exceeds_value
from ident.units import unit_system


def _check_held_out(held_out: Any) -> tuple[tuple[str, FrictionRecord], ...]:
    """``held_out`` as ``(label, FrictionRecord)`` pairs (InputError naming what was given otherwise).

    Examples
    --------
    >>> _check_held_out(())
    ()
    >>> _check_held_out(42)
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'held_out' parameter must be a sequence of (label, FrictionRecord) pairs, e.g. \
[("held-out.csv", measured_friction(dataset, mass))]. Got int instead.
    """
    pairs = "a sequence of (label, FrictionRecord) pairs, e.g. [(\"held-out.csv\", measured_friction(dataset, mass))]"
    if isinstance(held_out, FrictionRecord) or not isinstance(held_out, (list, tuple)):
        raise InputError(f"The 'held_out' parameter must be {pairs}. Got {type(held_out).__name__} instead.")
    for i, item in enumerate(held_out):
        if not (isinstance(item, (list, tuple)) and len(item) == 2 and isinstance(item[1], FrictionRecord)):
            got = type(item).__name__ if not isinstance(item, (list, tuple)) else \
                f"a {len(item)}-item {type(item).__name__} of {', '.join(type(v).__name__ for v in item)}"
            raise InputError(f"The 'held_out' parameter must be {pairs}. Got {got} as item {i} instead.")
    return tuple((str(label), rec) for label, rec in held_out)


def check_elements(elements: int | str) -> int | None:
    """The ``elements`` setting checked: ``"auto"`` (None) or a whole number of elements in 1 .. MAX_ELEMENTS."""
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
    delay: str | float = "none",
    lag: str | float = "none",
    shift_levels: bool = True,
    max_workers: int | None = None,
    static_covariance: tuple[Sequence[str], Any] | None = None,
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
    delay, lag : "none", "auto" or float
        Delay of the logged position behind the logged force [s] and time constant of a
        first-order actuator lag [s] (:mod:`ident.data.delay`): ``"none"`` for neither, a
        number undoes that value, ``"auto"`` estimates it (:func:`estimate_gms_drive`). The
        fit record and the held-out records are fitted with the force that acted at each
        position sample: with a mass, the logged force is a command held over each sample,
        which acts at a sample as the mean of the intervals either side (the hold's half
        sample, :meth:`~ident.data.delay.DriveEstimate.at_samples`), with or without a delay
        or lag; with mass 0 (a rig that measures friction) and neither, the force as logged.
        A record already corrected (:func:`drive_corrected`) is taken as it is.
    shift_levels : bool
        With a direction-dependent static map, fit one level shift [N] of both directions'
        friction (the positive side's ``F_c`` and ``F_s`` up, the negative side's down:
        :func:`~ident.fitting.gms.refinement.fit_level_shift`) on this record before the
        refinement; the model then carries the shifted map. A symmetric map is never shifted.
    max_workers : int, optional
        Threads of the fit (default ``os.cpu_count()``, at most 3 used): the knots fit's
        starts run side by side, and the LuGre and Dahl fits beside the refinement. The
        result is the same for every count; 1 runs everything in the calling thread.
    static_covariance : (names, array_like), optional
        Covariance of the static map's parameters (model-file names such as ``F_s`` or
        ``F_s_pos``, squared units; :func:`~ident.fitting.gms.result.static_covariance` of a
        static model file): the refined standard errors then include what the map's error
        moves (the fit holds the map fixed). None: the map is taken as exact.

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
    if not isinstance(record, FrictionRecord):
        raise InputError(f"fit_gms: the 'record' parameter must be a FrictionRecord (measured_friction(dataset, "
                         f"mass) makes one from a record); got {type(record).__name__}")
    if not hasattr(static, "kernel_params"):
        raise InputError(f"fit_gms: the 'static' parameter must be a static friction map (a Stribeck, "
                         f"CoulombViscous or AsymmetricStribeck model; read_model(path).model of a fit-static "
                         f"file); got {type(static).__name__}")
    n_fixed = check_elements(elements)
    held_out = _check_held_out(held_out)
    if progress is not None and not callable(progress):
        raise InputError(f"The 'progress' parameter must be a callable taking one str, or None. Got {progress!r} "
                         f"instead.")

    workers = (os.cpu_count() or 1) if max_workers is None else max_workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"The 'max_workers' parameter must be an int >= 1 or None. Got {max_workers!r} instead.")
    pool = ThreadPoolExecutor(max_workers=min(workers, MAX_THREADS)) if workers > 1 else None
    try:
        fit = _fit(record, static, n_fixed, elements, refine, fit_sum_W, held_out, compare, max_elements,
                   hysteresis, min_excursion, progress, delay, lag, shift_levels, workers, pool)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    if static_covariance is None:
        return fit
    names, cov = static_covariance
    return replace(fit, static_covariance=(tuple(str(n) for n in names), np.asarray(cov, dtype=float)))


#: Threads :func:`fit_gms` uses at most (the knots fit has three starts; the comparison one task).
MAX_THREADS = 3


def _fit(record: FrictionRecord, static: Any, n_fixed: int | None, elements: int | str, refine: bool,
         fit_sum_W: bool, held_out: Sequence[tuple[str, FrictionRecord]], compare: bool, max_elements: int,
         hysteresis: float | None, min_excursion: float | None, progress: Callable[[str], None] | None,
         delay: str | float, lag: str | float, shift_levels: bool, workers: int, pool: Executor | None
         ) -> GMSFit:
    """:func:`fit_gms` after its argument checks, with its thread pool (None: the calling thread only)."""

    def say(text: str) -> None:
        if progress is not None:
            progress(text)

    from ident.units import check_same_axis

    for label, rec in held_out:
        check_same_axis(record.axis, rec.axis, record.source or "the fit record", label, "record")
    u = unit_system(record.axis)
    micro = u.render("um")  # urad on a rotary axis
    drive = None
    settings = _drive_settings(record, delay, lag)
    if settings != ("none", "none"):
        d_set, l_set = settings
        if "auto" in settings:
            drive = estimate_gms_drive(record, static, elements, d_set, l_set, max_elements=max_elements,
                                       hysteresis=hysteresis, min_excursion=min_excursion, progress=progress,
                                       max_workers=workers)
        else:
            drive = DriveEstimate.fixed(0.0 if d_set == "none" else float(d_set),
                                        0.0 if l_set == "none" else float(l_set), _sample_time(record))
        say(f"  {drive.report()}")
        record = drive_corrected(record, drive)
        held_out = [(label, drive_corrected(rec, drive)) for label, rec in held_out]
    elif record.drive is None and record.force is not None and record.mass > 0.0:
        # A drive logs the command it holds over each sample: at a position sample that force
        # acts as the mean of the intervals either side (half a sample late), the force that
        # balances mass a there. Taken as logged, the friction leads the position by half a
        # sample (k_1 0.17 % high, C 4 % low on the default axis).
        hold = DriveEstimate.fixed(0.0, 0.0, _sample_time(record))
        record = drive_corrected(record, hold)
        held_out = [(label, drive_corrected(rec, hold)) for label, rec in held_out]

    warnings: list[str] = list(record.warnings)
    for label, rec in held_out:
        warnings += [f"held-out record {label}: {w}" for w in rec.warnings]
    dt = _sample_time(record)
    for name, value in zip(("delay", "lag"), settings):
        if not isinstance(value, str) and abs(value) > PLAUSIBLE_DRIVE_SAMPLES * dt:
            # A drive's delay or current-loop lag is a few samples; seconds of it undo the record.
            warnings.append(f"the {name} given ({_ms(float(value))}, {abs(value) / dt:.3g} samples) is far beyond a "
                            f"drive's (a few samples; {PLAUSIBLE_DRIVE_SAMPLES:g} at most here): check its unit, "
                            "seconds")
    say(f"fit-gms: {record.n_samples} samples of {record.source or 'record'}")
    reversals = find_reversals(record.time, record.position, hysteresis, min_excursion, axis=record.axis)
    if not reversals.reversals:
        raise InputError(f"{record.source or 'record'}: no velocity reversals found (hysteresis "
                         f"{reversals.hysteresis * 1e6:.3g} {micro}); expected a pre-sliding record with reversals "
                         f"(e.g. `ident generate presliding`)")
    raw = virgin_curve_estimates(record.position, record.friction, reversals)
    estimates = virgin_curve_estimates(record.position, record.friction, reversals, static=static,
                                       velocity=record.velocity)
    if not estimates:
        raise InputError(f"{record.source or 'record'}: {len(reversals.reversals)} reversal(s) but no branch longer "
                         f"than {reversals.min_excursion * 1e6:.3g} {micro}; expected pre-sliding excursions")
    where = record.source or "record"
    try:
        pooled = replace(pool_virgin_curves(estimates, reversals.resolution), axis=record.axis)
    except InputError as exc:
        # a given delay or lag moves the force against the position: it may be what broke the curve
        given = "" if drive is None or (drive.delay == 0.0 and drive.lag == 0.0) else \
            f" (or the drive correction, {drive.report().removeprefix('drive: ')}, which shifts the force against " \
            "the position)"
        # a cut-off below the default may have smoothed the pre-sliding away
        fs = 1.0 / float(np.median(np.diff(record.time))) if len(record.time) > 1 else math.inf
        if record.cutoff_hz < default_cutoff(fs) * (1.0 - 1e-9):
            given += (f" (or the force filter's cut-off of {record.cutoff_hz:g} Hz, which may smooth the pre-sliding "
                      f"away: the default is {default_cutoff(fs):g} Hz)")
        raise InputError(f"{where}: {exc}{given}") from None
    # The measured friction may also swing at a reversal while the position stays put: an axis that sticks
    # and slides off without pre-sliding (the Stribeck-corrected curve is then the map's own error, near
    # zero, and says nothing of it).
    at_rest = rise_at_rest(record.position, record.friction, reversals)
    unresolved = not pooled.presliding_resolved or (at_rest is not None and at_rest >= UNRESOLVED_RISE)
    if not pooled.presliding_resolved:
        warnings.append(no_presliding_warning(pooled, micro))
    elif unresolved:
        warnings.append(no_motion_warning(at_rest, reversals.resolution, micro))
    undone = record.drive or {}  # the drive correction the record carries
    if unresolved and undone.get("delay_setting") == "auto":
        warnings.append(f"the delay estimated (delay auto: {_ms(float(undone['delay']))}) is not the drive's: "
                        "without pre-sliding in the record it aligns the friction's jump at the reversals, the stick's "
                        "edge, with the position; the fit undid it all the same: fit again with --delay none, or a "
                        "delay measured otherwise (fit-plant's)")
    sum_W = float(np.asarray(static.kernel_params())[1])
    if not unresolved and abs(pooled.top - sum_W) > 0.05 * sum_W:
        warnings.append(f"the virgin curve's plateau ({pooled.top:.4g} {u.force}) differs from the static model's "
                        f"F_s ({sum_W:.4g} {u.force}) by {100 * (pooled.top / sum_W - 1):+.1f} %: check the static "
                        "model, mass and offset")
    selection = None
    if n_fixed is None:
        say("  choosing the number of elements (knots fits N = 1..)")
        selection = select_elements(pooled, max_elements=max_elements, sum_W=sum_W, progress=progress,
                                    executor=pool, units=u)
        knots = selection.best
    else:
        try:
            knots = fit_knots(pooled, n_fixed, sum_W=sum_W, executor=pool)
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
    say(knots.report(u))
    weights = default_weights(record, reversals)
    if weights.min() == 0.0:
        left = record.time[weights == 0.0]
        warnings.append(f"{len(left)} samples ({left[0]:.3f}..{left[-1]:.3f} s) left out of the time-domain fit: "
                        f"reversals faster than the sampling resolves, or an unknown initial state")
    fitted = None
    if compare and pool is not None:
        from ident.fitting.dynamic import fit_lugre_dahl

        # The LuGre and Dahl fits need no GMS: they run beside the GMS stages.
        fitted = pool.submit(fit_lugre_dahl, record, static, float(knots.slopes[0]), weights)
    turns = tuple(rev.index for rev in reversals.reversals)
    attraction, knots_model, shift, refinement, notes = _stages(knots, static, record, weights, refine, fit_sum_W,
                                                                 shift_levels, say, progress, turns, not unresolved)
    if selection is not None and refinement is not None:
        # auto: an element the refinement cannot identify (a relative standard error above 100 %)
        # is one too many; the next smaller N of the selection, until every element is identified.
        dropped = []
        while knots.n_elements > 1 and (bad := unidentified_elements(refinement)):
            dropped.append(f"N = {knots.n_elements}: element(s) {', '.join(map(str, bad))}")
            knots = next(f for f in selection.fits if f.n_elements == knots.n_elements - 1)
            say(f"  element(s) {', '.join(map(str, bad))} of {knots.n_elements + 1} not identified (relative standard "
                f"error above {100 * MAX_RELATIVE_STDERR:g} %): N = {knots.n_elements}")
            attraction, knots_model, shift, refinement, notes = _stages(knots, static, record, weights, refine,
                                                                         fit_sum_W, shift_levels, say, progress, turns,
                                                                         not unresolved)
            assert refinement is not None
        if dropped:
            selection = replace(selection, chosen=knots.n_elements,
                                rule=f"{selection.rule}; then fewer while the refinement left an element unidentified "
                                     f"(relative standard error above {100 * MAX_RELATIVE_STDERR:g} %: "
                                     f"{'; '.join(dropped)})")
    warnings += notes
    close = [j for j in range(knots.n_elements - 1) if knots.knots[j + 1] < knots.knots[j] * 1.05]
    tiny = [j + 1 for j, a in enumerate(knots.alpha) if a < 1e-3]
    if close or tiny:
        warnings.append(f"{knots.n_elements} elements are more than the virgin curve resolves (coincident knots or "
                        f"elements of negligible weight: {sorted(set([j + 1 for j in close] + tiny))}); fewer "
                        f"elements or 'auto' is advised")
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
                                    sigma_0_start=float(knots.slopes[0]), progress=progress,
                                    fitted=None if fitted is None else fitted.result())
    return GMSFit(record, reversals, estimates, raw, pooled, selection, knots, attraction, knots_model, refinement,
                  weights, validations, comparison, tuple(rec for _, rec in held_out), tuple(warnings), drive,
                  shift)


#: Encoder resolutions from a turning point within which the position counts as not moved (:func:`rise_at_rest`).
REST_COUNTS = 2.0


def rise_at_rest(position: ArrayLike, friction: ArrayLike, reversals: Reversals) -> float | None:
    """The median over the reversals of the friction's swing while the position stays within
    :data:`REST_COUNTS` resolutions of the turning point, as a fraction of its swing along the
    whole branch [-] (None without a usable branch after a reversal).

    A pre-sliding contact rises over a displacement (a GMS of 27 um: about 1 % of the swing
    within 20 nm); an axis that sticks at the reversal and slides off swings at once (about 1).

    Examples
    --------
    >>> t = np.arange(400) * 1e-3
    >>> x = 1e-5 * np.r_[np.linspace(0, 1, 100), np.full(100, 1.0), np.linspace(1, -1, 200)]  # 10 um up, 20 down
    >>> f = np.r_[np.full(100, 10.0), np.linspace(10.0, -10.0, 100), np.full(200, -10.0)]  # at rest: swings
    >>> rev = find_reversals(t, x, min_excursion=5e-6)
    >>> round(rise_at_rest(x, f, rev), 2)
    1.0
    """
    x, f = np.asarray(position, dtype=float), np.asarray(friction, dtype=float)
    near = REST_COUNTS * max(reversals.resolution, 0.0)
    ratios = []
    previous = 0
    for b in reversals.branches:
        # The rest around a turning point lies within the branch before it and this one: each sample is
        # looked at twice at most, however many branches the record has.
        lo = previous
        previous = b.start
        if b.from_rest or not b.usable:
            continue
        far = np.abs(x[lo:b.stop + 1] - b.origin) > near
        before, after = np.flatnonzero(far[:b.start - lo]), np.flatnonzero(far[b.start - lo + 1:])
        lo = lo + int(before[-1]) + 1 if len(before) else lo
        hi = b.start + int(after[0]) if len(after) else b.stop
        swing = float(np.ptp(f[lo:b.stop + 1]))
        if swing > 0.0:
            ratios.append(float(np.ptp(f[lo:hi + 1])) / swing)
    return float(np.median(ratios)) if ratios else None


def no_motion_warning(at_rest: float | None, resolution: float, micro: str = "um") -> str:
    """The warning of a record whose friction swings at the reversals with the position at rest
    (:func:`rise_at_rest` at :data:`~ident.fitting.virgin.UNRESOLVED_RISE` or more).

    Examples
    --------
    >>> no_motion_warning(0.97, 1e-8)[:60]
    'no pre-sliding in the record: at the median reversal 97 % of'
    """
    return (f"no pre-sliding in the record: at the median reversal {100 * (at_rest or 0.0):.0f} % of the friction's "
            f"swing happens while the position stays within {REST_COUNTS:g} resolutions "
            f"({REST_COUNTS * resolution * 1e6:.3g} {micro}) of the turning point: the axis sticks and slides off, "
            "so the elements (k_i, W_i) and the "
            "pre-sliding range are not measured (a contact with a pre-sliding range above the resolution, or a finer "
            "encoder, is needed to identify them)")


def no_presliding_warning(pooled: PooledVirginCurve, micro: str = "um") -> str:
    """The warning of a record whose virgin curve resolves no pre-sliding
    (:attr:`~ident.fitting.virgin.PooledVirginCurve.presliding_resolved` false).

    Examples
    --------
    >>> from ident.fitting.reversals import Branch
    >>> from ident.fitting.virgin import VirginEstimate
    >>> u = np.r_[0.0, np.geomspace(1e-7, 0.1, 1000)]  # a 1 um rise, then 0.1 m of sliding
    >>> b = Branch(0, 1000, 1, 0.0, True, 0.1, float("inf"), True)
    >>> pooled = pool_virgin_curves([VirginEstimate(b, u, np.minimum(1e7 * u, 10.0) + 50.0 * u)], 5e-8)
    >>> pooled.presliding_resolved, no_presliding_warning(pooled)[:72]
    (False, 'no pre-sliding in the record: the virgin curve is at 69 % of its plateau')
    """
    longest = max(float(e.u[-1]) for e in pooled.estimates)
    return (f"no pre-sliding in the record: the virgin curve is at {100 * pooled.first_level:.0f} % of its plateau "
            f"already at its first point (u = {pooled.u[0] * 1e6:.3g} {micro}, the branches run to "
            f"{longest * 1e6:.3g} {micro}), so the friction's rise after a reversal is not resolved: the elements "
            "(k_i, W_i) are fitted to the transients of gross-sliding reversals, and the pre-sliding range is not "
            "measured (a record with slow reversals inside the pre-sliding range is needed to identify it)")


#: Most rounds of (shift step, refinement) after the first refinement of a shifted map.
SHIFT_ROUNDS = 4

def unidentified_elements(refinement: Refinement) -> list[int]:
    """Elements (1-based) whose refined ``k_i`` or ``W_i`` has a relative standard error above
    :data:`MAX_RELATIVE_STDERR` (without any covariance: the last element).

    Examples
    --------
    >>> from ident.fitting.results import ParameterEstimate
    >>> rows = (ParameterEstimate("k_1", 1e7, 1e4, "N/m", ""), ParameterEstimate("k_2", 200.0, 1e3, "N/m", ""),
    ...         ParameterEstimate("W_1", 10.0, 0.1, "N", ""), ParameterEstimate("W_2", 1.0, 0.5, "N", ""))
    >>> unidentified_elements(Refinement(GMS(), rows, 0.0, 0.0, 1, (), 1.0))
    [2]
    """
    rows = [(int(p.name.partition("_")[2]), p) for p in refinement.parameters if p.name.partition("_")[0] in ("k", "W")]
    if all(p.stderr is None for _, p in rows):  # no covariance at all: the last element is the one too many
        return [max(i for i, _ in rows)] if rows else []
    return sorted({i for i, p in rows if stderr_exceeds_value(p.value, p.stderr)})


def _stages(knots: KnotsFit, static: Any, record: FrictionRecord, weights: NDArray[np.float64], refine: bool,
            fit_sum_W: bool, shift_levels: bool, say: Callable[[str], None],
            progress: Callable[[str], None] | None, turns: Sequence[int] | None = None, presliding: bool = True
            ) -> tuple[AttractionFit, GMS, float, Refinement | None, list[str]]:
    """From the knots fit: C by the 1-D search, the level shift, the refinement; and their warnings
    (``turns``: the record's reversals, the branches of the refinement's jackknife; ``presliding``:
    whether the record holds pre-sliding, :func:`timing_note`)."""
    u = unit_system(record.axis)
    warnings: list[str] = []
    # C starts at its default, which is kept when the data do not determine it
    start = GMS.from_elements(knots.k, np.asarray(knots.W), GMS_PARAMETERS[3].default, static)
    say("  attraction C by 1-D search (elements fixed)")
    attraction = fit_attraction(start, record, weights)
    knots_model = replace(start, C=attraction.C)
    if not attraction.identifiable:
        warnings.append("C is not identifiable from these data (the fit does not change with it: no Stribeck effect "
                        "in the record's sliding, a Coulomb static model, or a relaxation faster than the sampling "
                        f"resolves); kept at {knots_model.C:g} {u.render('N/s')}")
    elif attraction.at_bound:
        warnings.append(f"C is at its search bound ({attraction.C:.3g} {u.render('N/s')})")
    shift = fit_level_shift(knots_model, record, weights) if shift_levels else 0.0
    if shift != 0.0:
        # The map's two levels moved alike (what the static fit cannot tell from its position
        # force), then C again at those levels; the attraction flags stay the first search's.
        say(f"  level shift of the direction-dependent map: {shift:+.4g} {u.force}")
        knots_model = replace(knots_model, static=shifted_levels(knots_model.static, shift))
        knots_model = replace(knots_model, C=fit_attraction(knots_model, record, weights).C
                              if attraction.identifiable else knots_model.C)
    refinement = None
    if refine:
        say("  time-domain refinement of k, W, C")
        refinement = refine_gms(knots_model, record, weights, fit_sum_W=fit_sum_W, fit_C=attraction.identifiable,
                                progress=progress, level_shift=shift != 0.0, branches=turns)
        for _ in range(SHIFT_ROUNDS if shift != 0.0 else 0):
            # The shift was found with the knots-stage elements, and it is correlated with them:
            # the joint problem's Gauss-Newton step, then the refinement from there.
            step, se = refinement.level_shift_step, refinement.level_shift_stderr
            if step is None or se is None or abs(step) <= 0.1 * se:
                break
            shift += step
            say(f"  level shift with the refined elements: {shift:+.4g} {u.force}; refinement again")
            moved = replace(refinement.model, static=shifted_levels(refinement.model.static, step))
            refinement = refine_gms(moved, record, weights, fit_sum_W=fit_sum_W, fit_C=attraction.identifiable,
                                    progress=progress, level_shift=True, branches=turns)
        note = timing_note(refinement, record, presliding)
        if note is not None:
            warnings.append(note)
        C_row = next(p for p in refinement.parameters if p.name == "C")
        if C_row.note == "at its bound":
            warnings.append(f"the refined C is at its bound ({C_row.value:.3g} {u.render('N/s')})")
    return attraction, knots_model, shift, refinement, warnings


def timing_note(refinement: Refinement, record: FrictionRecord, presliding: bool = True) -> str | None:
    """The warning a refined timing calls for, if any: at its bound, :func:`timing_warning`; short of
    it, on a record with pre-sliding whose delay was not estimated, a timing beyond
    :data:`HALF_SAMPLE` of a sample and 3 standard errors (a delay the refinement absorbs).
    """
    timing, se = refinement.timing, refinement.timing_stderr
    if se is None:
        return None
    if timing_at_bound(timing, record.time):
        return timing_warning(record, presliding)
    dt = _sample_time(record)
    if not presliding or (record.drive or {}).get("delay_setting") == "auto" or \
            not (abs(timing) > HALF_SAMPLE * dt and abs(timing) > 3.0 * se):
        return None
    return (f"the timing of the friction against the position is {1e6 * timing:+.3g} us +/- {1e6 * se:.2g} "
            f"({timing / dt:+.2f} samples): the force and the position are that far apart in time; try --delay auto")


def timing_warning(record: FrictionRecord, presliding: bool = True) -> str:
    """The warning of a refined timing at its bound: advice to estimate the delay, or, when
    the record's delay was estimated already (``delay="auto"``), that this record does not
    determine it; on a record without pre-sliding (``presliding`` false), that the timing aligns
    the stick's edge and says nothing of a delay.

    Examples
    --------
    >>> t = np.arange(5) * 1e-3
    >>> rec = FrictionRecord(t, t, t, t, 0.0, 0.0, 100.0)
    >>> timing_warning(rec)[-16:]
    'try --delay auto'
    >>> from ident.data.delay import DriveEstimate
    >>> auto = replace(DriveEstimate.fixed(-3e-3, 0.0, 1e-3), delay_setting="auto")
    >>> "try" in timing_warning(replace(rec, drive=auto.to_dict()))
    False
    >>> timing_warning(rec, presliding=False)[-56:]
    "stick's edge, with the position, which measures no delay"
    """
    head = f"the timing of the friction against the position is at its bound ({TIMING_BOUND:g} sample)"
    drive = record.drive or {}
    auto = drive.get("delay_setting") == "auto"
    if not presliding:
        # Without pre-sliding there is no rise to align: the force jumps when the axis slides off.
        return (f"{head}: without pre-sliding in the record (above) it aligns the friction's jump at the reversals, "
                "the stick's edge, with the position, which measures no delay")
    head += ": the force and the position are further apart in time"
    if not auto:
        return f"{head}; try --delay auto"
    return (f"{head}, although the delay was estimated (delay auto: {_ms(float(drive['delay']))}, "
            f"{float(drive['delay_samples']):.3g} samples): with that delay undone the refinement's timing is "
            "still at its bound, so the two disagree and this record does not determine the delay (it is "
            "uncertain beyond the drive line's standard error)")


#: A refined timing beyond this share of a sample [-] (and 3 standard errors) advises ``--delay auto``.
HALF_SAMPLE = 0.5

#: The largest delay or lag given [samples] that no warning questions (:func:`fit_gms`).
PLAUSIBLE_DRIVE_SAMPLES = 50

#: Rounds of (knots-stage fit, delay and lag estimate) in :func:`estimate_gms_drive`.
DRIVE_ROUNDS = 2


def _sample_time(record: FrictionRecord) -> float:
    return float(np.median(np.diff(record.time)))


def _drive_settings(record: FrictionRecord, delay: str | float, lag: str | float) -> tuple[str | float, str | float]:
    """The delay and lag settings checked against the record (a tenth of its length at most)."""
    duration = float(record.time[-1] - record.time[0]) + _sample_time(record)
    out = (check_drive_setting("delay", delay, duration), check_drive_setting("lag", lag, duration))
    if out != ("none", "none") and record.force is None:
        raise InputError("The 'record' parameter must carry its force to correct the delay or lag (a record from "
                         "measured_friction).")
    return out


def estimate_gms_drive(
    record: FrictionRecord,
    static: Any,
    elements: int | str = "auto",
    delay: str | float = "auto",
    lag: str | float = "none",
    rounds: int = DRIVE_ROUNDS,
    max_elements: int = AUTO_MAX_ELEMENTS,
    hysteresis: float | None = None,
    min_excursion: float | None = None,
    progress: Callable[[str], None] | None = None,
    max_workers: int | None = None,
) -> DriveEstimate:
    """Delay and lag of a pre-sliding record, from the friction of a GMS fitted to it.

    Each round fits the GMS (without the comparison) to the record corrected by the
    previous round's estimate, then fits the delay and lag that make the logged force
    match ``mass a + offset`` plus the model's friction
    (:func:`ident.data.delay.estimate_drive`, the zero-order hold accounted for, the same
    zero-phase filter on both sides). The model fitted to a delayed record absorbs part
    of the delay (the delay found moves a fraction ``1 - s`` of the way to the truth), so
    from the second round on the delay steps to the fixed point ``d + (g - d) / (1 - s)``,
    ``s`` from the last two rounds (the lag, when estimated, is iterated plainly).

    On a pre-sliding record the lag and the delay act alike over the band the friction
    covers: with ``lag="none"`` the delay found is the equivalent delay (delay plus
    lag); ``lag="auto"`` is poorly determined there (see the standard error), and a lag
    known from the current loop or from a record rich in high frequencies
    (:func:`ident.data.delay.estimate_record_drive` on a multisine record) is better given.

    Parameters
    ----------
    record : FrictionRecord
        From :func:`measured_friction` (as logged).
    static : static map
        As :func:`fit_gms`.
    elements : int or "auto"
        As :func:`fit_gms`.
    delay, lag : "auto", "none" or float
        What to estimate [s].
    rounds : int
        Rounds of fit and estimate (1 to 10).
    max_elements, hysteresis, min_excursion, progress, max_workers
        As :func:`fit_gms`.

    Returns
    -------
    DriveEstimate
    """
    from ident.data.preprocess import Preprocessing

    settings = _drive_settings(record, delay, lag)
    if isinstance(rounds, bool) or not isinstance(rounds, int) or not 1 <= rounds <= 10:
        raise InputError(f"The 'rounds' parameter must be an int in [1, 10]. Got {rounds!r} instead.")
    force = np.asarray(record.force)
    inertia = force - record.friction  # mass a + offset
    filt = Preprocessing(cutoff_hz=record.cutoff_hz, filter_force=True)
    n_elements: int | str = elements

    def round_at(at: DriveEstimate, j: int) -> tuple[DriveEstimate, int]:
        current = drive_corrected(record, at)
        stage = fit_gms(current, static, elements=n_elements, refine=True, compare=False, max_elements=max_elements,
                        hysteresis=hysteresis, min_excursion=min_excursion, max_workers=max_workers)
        F = stage.model.simulate_displacement(record.time, record.position).force
        seen = np.asarray(filt.apply(record.time, record.position, sampled_friction_average(F)).force)
        found = estimate_drive(record.time, force, inertia + seen, settings[0], settings[1], weights=stage.weights,
                               branches=[rev.index for rev in stage.reversals.reversals])
        if progress is not None:
            progress(f"  drive round {j + 1}: {found.report()}")
        return found, stage.model.n_elements

    ts = _sample_time(record)
    points: list[tuple[float, float]] = []  # (delay the record was corrected by, delay found)
    # The first round: the hold's half sample only (and a given lag).
    at = DriveEstimate.fixed(settings[0] if isinstance(settings[0], float) else 0.0,
                             settings[1] if isinstance(settings[1], float) else 0.0, ts)
    estimate: DriveEstimate | None = None
    for j in range(rounds):
        estimate, n_found = round_at(at, j)
        n_elements = n_found
        points.append((at.delay, estimate.delay))
        nxt = estimate
        if settings[0] == "auto" and len(points) >= 2:
            # The model fitted to a record corrected by d absorbs part of the rest: the delay found is
            # about d + (1 - s) (d_true - d). Two rounds give s; step to the fixed point.
            (d0, g0), (d1, g1) = points[-2], points[-1]
            slope = (g1 - g0) / (d1 - d0) if d1 != d0 else 0.0
            if 0.0 <= slope < 0.9:
                target = d1 + (g1 - d1) / (1.0 - slope)
                limit = DEFAULT_MAX_DELAY_SAMPLES * ts
                nxt = replace(estimate, delay=float(min(max(target, -limit), limit)))
        at = nxt
    assert estimate is not None
    if at.delay != estimate.delay:
        at = replace(at, method=f"{at.method}; the delay stepped to the fixed point of {len(points)} rounds of GMS fit "
                                f"and estimate (standard error and residual of the last round, at its own delay "
                                f"{_ms(estimate.delay)})", scan_minimum=estimate.delay)
    return at


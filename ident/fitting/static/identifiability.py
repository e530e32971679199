"""What the data cannot determine: the Stribeck parameters without data in the Stribeck
region or with standard errors above their values, and records at one sliding speed.

A record at one sliding speed (plateau speeds, or quasi-steady sliding samples, spanning
less than ``MIN_SPEED_SPAN``: a reciprocating tribometer) cannot tell viscous from Coulomb
friction (``sgn v`` and ``v`` are the same regressor up to a constant) nor show the
Stribeck curve. Such a record gets the friction level alone, ``F_c`` at the recorded
speed, written as a coulomb-viscous model with ``sigma_2`` held at 0 (fixed, flagged not
identifiable), and a warning that says why.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ident.fitting.lsq import LeastSquaresResult
from ident.fitting.results import MAX_RELATIVE_STDERR, ParameterEstimate
from ident.fitting.static.layout import STRIBECK_ONLY, _Layout
from ident.fitting.static.solve import estimates
from ident.models.parameters import spec_by_name, stderr_exceeds_value
from ident.models.static import STRIBECK_PARAMETERS
from ident.units import LINEAR, UnitSystem

#: Fewest plateaus per direction below the Stribeck velocity for F_s, v_s, delta.
MIN_STRIBECK_PLATEAUS = 2
#: Fewest decimated samples per direction below the Stribeck velocity (inverse dynamics).
MIN_STRIBECK_SAMPLES = 20
#: Inverse dynamics: a sample is quasi-steady when its speed changes by less than v_s / 2 in this time [s].
STEADY_TIME = 0.1
#: The sliding speeds of a record must span at least this factor (fastest / slowest, per
#: direction) for viscous friction to be told from Coulomb friction (and F_s, v_s, delta
#: from both); a record at one speed gives the friction level only.
MIN_SPEED_SPAN = 2.0


def flag_and_estimate(
    layout: _Layout, sol: LeastSquaresResult, values: dict[str, float], v: NDArray[np.float64], min_count: int,
    what: str, mass: float | None, level_only: str | None, a: NDArray[np.float64] | None = None,
    widen: Callable[[LeastSquaresResult], LeastSquaresResult] | None = None, units: UnitSystem = LINEAR,
) -> tuple[LeastSquaresResult, tuple[ParameterEstimate, ...], tuple[str, ...], NDArray[np.float64] | None, list[str]]:
    """Shared end of both routes: flag what the data cannot identify, hold it for the
    covariance of the others, and build the parameter rows and warnings.

    ``widen``: applied to the solution after the hold (errors the residuals do not show,
    :func:`~ident.fitting.static.solve.add_data_covariance`); identifiability is judged
    before it. The warnings and notes name ``units`` (the axis kind's). Returns ``(sol, params,
    names, corr, warnings)``.
    """
    stderr0 = {n: sol.stderr_of(n) for n in layout.names}
    bad, warnings, notes = _stribeck_flags(layout, values, stderr0, v, min_count, what, a=a, units=units)
    if bad:
        sol = sol.hold(bad)
    if widen is not None:
        sol = widen(sol)
    params, names, corr = estimates(layout, sol, bad, notes, mass, units)
    if level_only:
        params = level_only_rows(params, layout)
        warnings.insert(0, level_only)
    warnings += [f"{n} ended at a bound of its range" for n in sol.at_bound]
    return sol, params, names, corr, warnings


def conditional_on(params: Sequence[ParameterEstimate]) -> str:
    """What the standard errors of ``params`` are conditional on (for ``fit.uncertainty``), or "".

    A parameter held at its value (not identifiable) or ended at a bound has no standard
    error, and the others' are those with it fixed: they leave out its uncertainty (and the
    error its fixed value makes), so they are conditional on it, not the whole uncertainty.
    A parameter given (the known mass) is not counted.

    Examples
    --------
    >>> rows = [ParameterEstimate("F_c", 20.0, 0.1, "N", ""),
    ...         ParameterEstimate("sigma_2", 0.0, None, "N s/m", "", note="at the bound 0 N s/m: no standard error")]
    >>> conditional_on(rows)  # doctest: +ELLIPSIS
    '; conditional on sigma_2 = 0 (at its bound): the standard errors of F_c hold it fixed...'
    """
    held = [p for p in params if p.stderr is None and not p.note.startswith("given")]
    free = [p.name for p in params if p.stderr is not None]
    if not held or not free:
        return ""
    what = ", ".join(f"{p.name} = {p.value:.4g} ({'at its bound' if p.note.startswith('at the bound') else 'held'})"
                     for p in held)
    return (f"; conditional on {what}: the standard errors of {', '.join(free)} hold "
            f"{'it' if len(held) == 1 else 'these'} fixed and leave out {'its' if len(held) == 1 else 'their'} "
            "uncertainty (not the whole uncertainty)")


#: The note of a coefficient the map is linear in whose standard error exceeds its value.
NOT_FROM_ZERO = "standard error exceeds the value: the data do not tell it from 0 (its standard error holds: linear)"


def note_linear_coefficients(params: Sequence[ParameterEstimate]) -> tuple[ParameterEstimate, ...]:
    """``params`` with a note on each coefficient the map is linear in (``F_c``, ``sigma_2``) whose
    standard error exceeds ``MAX_RELATIVE_STDERR`` times its value.

    Such a coefficient is identifiable: its standard error is that of a linear least-squares
    coefficient and holds however large it is; the value is merely not told from 0. The
    nonlinear shape parameters (``F_s``, ``v_s``, ``delta``) are flagged not identifiable
    instead (their linearised standard errors mean nothing then).

    Examples
    --------
    >>> rows = note_linear_coefficients([ParameterEstimate("sigma_2", 4.0, 14.0, "N s/m"),
    ...                                  ParameterEstimate("F_c", 23.0, 0.5, "N")])
    >>> rows[0].note[:36], rows[0].identifiable, rows[1].note
    ('standard error exceeds the value: th', True, '')
    """
    out = []
    for p in params:
        base = p.name.removesuffix("_pos").removesuffix("_neg")
        if (base in ("F_c", "sigma_2") and p.stderr is not None and p.identifiable
                and stderr_exceeds_value(p.value, p.stderr) and NOT_FROM_ZERO not in p.note):
            p = replace(p, note=f"{p.note}; {NOT_FROM_ZERO}" if p.note else NOT_FROM_ZERO)
        out.append(p)
    return tuple(out)


def _stribeck_flags(
    layout: _Layout, values: dict[str, float], stderr: dict[str, float | None], v: NDArray[np.float64],
    min_count: int, what: str, a: NDArray[np.float64] | None = None, units: UnitSystem = LINEAR,
) -> tuple[set[str], list[str], dict[str, str]]:
    """Names the data cannot determine, warnings, and notes (Stribeck parameters only).

    ``a`` (inverse dynamics): accelerations of the samples; only quasi-steady samples
    count as Stribeck data, those whose speed changes by less than half of ``v_s`` in
    ``STEADY_TIME`` (a reversal sweeps through low speeds without showing the steady map).
    """
    bad: set[str] = set()
    warnings: list[str] = []
    notes: dict[str, str] = {}
    if layout.model != "stribeck":
        return bad, warnings, notes
    for suffix, mask in zip(layout.sides, layout.side_masks(v)):
        names = [n + suffix for n in STRIBECK_ONLY]
        side = {"_pos": "positive direction: ", "_neg": "negative direction: "}.get(suffix, "")
        speeds = np.abs(v[mask])
        v_s = values["v_s" + suffix]
        low = speeds < v_s
        if a is not None:
            low &= np.abs(a[mask]) * STEADY_TIME < 0.5 * v_s
            what_low = f"quasi-steady {what}"
        else:
            what_low = what
        n_low = int(np.sum(low))
        reasons = []
        if n_low < min_count:
            slowest = float(speeds.min()) if len(speeds) else math.nan
            detail = f"slowest |v| = {slowest:.3g} {units.velocity}, " if a is None else ""
            reasons.append(f"{side}only {n_low} {what_low} below the fitted v_s = {v_s:.3g} {units.velocity} "
                           f"({detail}need {min_count})")
        drop = values["F_s" + suffix] - values["F_c" + suffix]
        big = [n for n in names if stderr.get(n) is None
               or abs(stderr[n] or 0.0) > MAX_RELATIVE_STDERR * abs(values[n])]
        if big and not reasons:
            reasons.append(f"{side}relative standard error above {100 * MAX_RELATIVE_STDERR:.0f} % for "
                           f"{', '.join(big)} (F_s - F_c = {drop:.3g} {units.force})")
        if reasons:
            bad.update(names)
            for n in names:
                notes[n] = "not identifiable: no data in the Stribeck region" if n_low < min_count \
                    else "not identifiable: standard error exceeds the value"
            warnings.append(f"F_s, v_s, delta are not identifiable from these data ({'; '.join(reasons)}); "
                            "use the coulomb-viscous model, or add plateaus below the Stribeck velocity "
                            "(the other standard errors hold these three fixed)")
    return bad, warnings, notes


def speed_span_warning(asymmetric: bool, speeds: NDArray[np.float64], what: str,
                       units: UnitSystem = LINEAR) -> str | None:
    """Why the friction level is all these data give, or None when the speeds span enough.

    ``speeds``: signed sliding velocities (plateau means, or quasi-steady samples) [m/s, or
    rad/s with the rotary ``units``]; their span is ``max |v| / min |v|`` per direction (both
    directions pooled for a symmetric map), robustly (5th to 95th percentile) for more than 20 values.

    Examples
    --------
    >>> print(speed_span_warning(False, np.array([2.5e-4, -2.48e-4, 2.52e-4]), "plateaus"))  # doctest: +ELLIPSIS
    the plateaus span only |v| = 0.000248..0.000252 m/s (a factor 1.02); a factor of at least 2 is needed: ...
    >>> print(speed_span_warning(True, np.array([2.5e-4, -2.48e-4, 2.52e-4, -2.5e-4]), "plateaus"))
    ... # doctest: +ELLIPSIS +NORMALIZE_WHITESPACE
    the plateaus span only |v| = 0.00025..0.000252 m/s (positive direction, a factor 1.01); |v| = 0.000248..0.00025
    m/s (negative direction, a factor 1.01); a factor of at least 2 is needed: ...
    >>> speed_span_warning(False, np.array([1e-3, -4e-3, 1e-2]), "plateaus") is None
    True
    """
    groups = [("", np.abs(speeds))] if not asymmetric else [("positive direction, ", speeds[speeds > 0]),
                                                              ("negative direction, ", -speeds[speeds < 0])]
    narrow = []
    for label, s in groups:
        s = s[s > 0]
        if len(s) == 0:
            continue
        lo, hi = (float(np.percentile(s, 5)), float(np.percentile(s, 95))) if len(s) > 20 else \
            (float(s.min()), float(s.max()))
        if hi < MIN_SPEED_SPAN * lo:
            narrow.append(f"|v| = {lo:.3g}..{hi:.3g} {units.velocity} ({label}a factor {hi / lo:.3g})")
    if not narrow:
        return None
    return (f"the {what} span only {'; '.join(narrow)}; a factor of at least {MIN_SPEED_SPAN:g} is needed: viscous and "
            f"Coulomb friction cannot be told apart, nor F_s, v_s, delta found; fitted the friction level F_c with "
            f"sigma_2 held at 0 (model coulomb-viscous): F_c is the friction at the recorded speed, any viscous "
            f"part included; record several speeds (a factor {MIN_SPEED_SPAN:g} or more apart) for the full map")


def level_only_rows(params: Sequence[ParameterEstimate], layout: _Layout) -> tuple[ParameterEstimate, ...]:
    """The rows of a ``coulomb`` (level-only) fit as a coulomb-viscous model: sigma_2 held at 0."""
    spec = spec_by_name(STRIBECK_PARAMETERS, "sigma_2")
    rows = []
    for p in params:
        if p.name.startswith("F_c"):
            p = ParameterEstimate(p.name, p.value, p.stderr, p.unit, p.description, p.fixed, p.identifiable,
                                  p.note or "the friction level at the recorded speed (viscous part included)")
        rows.append(p)
        if p.name.startswith("F_c"):
            rows.append(ParameterEstimate("sigma_2" + p.name[3:], 0.0, None, spec.unit, spec.description, fixed=True,
                                          identifiable=False, note="not identifiable: one sliding speed; held at 0"))
    return tuple(rows)


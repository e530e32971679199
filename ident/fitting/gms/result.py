"""The result of :func:`~ident.fitting.gms.fit_gms`: both stages, validation, comparison."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.fitting.gms.prediction import Validation
from ident.fitting.gms.record import FrictionRecord
from ident.fitting.gms.refinement import TIMING_BOUND, AttractionFit, Refinement, timing_at_bound
from ident.fitting.results import ParameterEstimate
from ident.fitting.reversals import Reversals
from ident.fitting.virgin import (
    ElementSelection,
    KnotsFit,
    PooledVirginCurve,
    VirginEstimate,
)
from ident.modelfile import conditional_clauses, stderr_exceeds_value
from ident.models.dynamic import GMS
from ident.units import unit_system


@dataclass(frozen=True)
class GMSFit:
    """Everything :func:`fit_gms` found.

    Attributes
    ----------
    record : FrictionRecord
        The fit record.
    reversals : Reversals
        Turning points and branches.
    estimates : tuple of VirginEstimate
        Branch estimates (Stribeck-corrected).
    raw_estimates : tuple of VirginEstimate
        The naive Masing estimates (no correction), for comparison.
    pooled : PooledVirginCurve
        Pooled virgin curve with spread.
    selection : ElementSelection or None
        The N = 1.. fits when N was chosen automatically.
    knots : KnotsFit
        Knots-and-slopes fit with the chosen N.
    attraction : AttractionFit
        C of the knots stage.
    knots_model : GMS
        Stage 1: elements from the knots, C from the 1-D search.
    refinement : Refinement or None
        Stage 2 (None when refinement was switched off).
    weights : ndarray
        Time-domain weights used.
    validations : dict
        ``{"knots": [Validation...], "refined": [...]}`` on the fit record and held-out records.
    comparison : ComparisonTable or None
        GMS / LuGre / Dahl / static (from :mod:`ident.fitting.dynamic`).
    warnings : tuple of str
        What the user should know.
    drive : DriveEstimate or None
        Delay and lag undone before the fit (None: the force as logged).
    level_shift : float
        Shift of the direction-dependent static map's friction found on this record [N]
        (0: the static model as given).
    static_covariance : (names, ndarray) or None
        The static map's covariance the standard errors include
        (:func:`~ident.fitting.gms.refinement.with_static_uncertainty`); None: the map taken
        as exact (a model file written with its static file includes that file's).
    """

    record: FrictionRecord
    reversals: Reversals
    estimates: tuple[VirginEstimate, ...]
    raw_estimates: tuple[VirginEstimate, ...]
    pooled: PooledVirginCurve
    selection: ElementSelection | None
    knots: KnotsFit
    attraction: AttractionFit
    knots_model: GMS
    refinement: Refinement | None
    weights: NDArray[np.float64] = field(repr=False)
    validations: dict[str, tuple[Validation, ...]] = field(default_factory=dict)
    comparison: Any = None
    held_out: tuple[FrictionRecord, ...] = field(default=(), repr=False)
    warnings: tuple[str, ...] = ()
    drive: Any = None
    level_shift: float = 0.0
    static_covariance: tuple[tuple[str, ...], NDArray[np.float64]] | None = field(default=None, repr=False)

    @property
    def stage(self) -> str:
        """The stage whose model is kept: ``knots`` or ``refined``."""
        return "knots" if self.refinement is None else "refined"

    @property
    def axis(self) -> str:
        """Axis kind of the fit record (``linear`` or ``rotary``, :mod:`ident.units`)."""
        return self.record.axis

    @property
    def model(self) -> GMS:
        """The identified GMS (refined when available)."""
        return self.refinement.model if self.refinement is not None else self.knots_model

    def parameters(self) -> tuple[ParameterEstimate, ...]:
        """k_i, W_i, alpha_i, C with standard errors where they can be had (units of the record's axis kind)."""
        from ident.fitting.results import on_axis

        return on_axis(self._parameters(), self.axis)

    def _static_budget(self) -> tuple[tuple[ParameterEstimate, ...], Any, dict[str, Any]]:
        """The refined rows, their correlation and the static part of their uncertainty."""
        from ident.fitting.gms.refinement import with_static_uncertainty

        r = self.refinement
        assert r is not None
        found = self.map_covariance()
        if found is None:
            return r.parameters, r.correlation, {}
        return with_static_uncertainty(r, *found)

    def map_covariance(self) -> tuple[tuple[str, ...], NDArray[np.float64]] | None:
        """Covariance of the static map the model carries: :attr:`static_covariance` and, when
        the levels were shifted on this record, the shift's variance on ``F_c_pos``, ``F_s_pos``
        (``+``) and ``F_c_neg``, ``F_s_neg`` (``-``). None when neither is known."""
        r = self.refinement
        se = None if r is None or self.level_shift == 0.0 else r.level_shift_stderr
        if se is None:
            return self.static_covariance
        names = list(self.static_covariance[0]) if self.static_covariance is not None else []
        for name in SHIFTED:
            if name not in names:
                names.append(name)
        cov = np.zeros((len(names), len(names)))
        if self.static_covariance is not None:
            k = len(self.static_covariance[0])
            cov[:k, :k] = self.static_covariance[1]
        sign = np.array([SHIFTED.get(name, 0.0) for name in names])
        return tuple(names), cov + se**2 * np.outer(sign, sign)

    def _parameters(self) -> tuple[ParameterEstimate, ...]:
        if self.refinement is not None:
            from dataclasses import replace

            # The report rounds a value to its standard error: one that large would show one digit. The
            # file flags such a value (identifiable: false), which a Monte Carlo holds at its value.
            return tuple(replace(p, identifiable=False,
                                 note=(f"{p.note}; " if p.note else "") + f"not determined: fitted {p.value:.6g}")
                         if stderr_exceeds_value(p.value, p.stderr) else p
                         for p in self._static_budget()[0])
        m = self.knots_model
        note = "knots fit only: no standard error"
        rows = [ParameterEstimate(f"k_{i + 1}", k, None, "N/m", "element stiffness", note=note)
                for i, k in enumerate(m.k)]
        rows += [ParameterEstimate(f"W_{i + 1}", w, None, "N", "element break-away force", note=note)
                 for i, w in enumerate(m.W)]
        rows += [ParameterEstimate(f"alpha_{i + 1}", a, None, "-", "element weight", note=note)
                 for i, a in enumerate(m.alpha)]
        rows.append(ParameterEstimate("C", m.C, None, "N/s", "attraction parameter", note=note))
        return tuple(rows)

    def _attraction_line(self, unit: str) -> str:
        """The report's line of the knots stage's ``C``: the value the stage-1 model has."""
        a, C = self.attraction, self.knots_model.C
        if not a.identifiable:
            span = f" over {a.grid[0][0]:.3g}..{a.grid[-1][0]:.3g} {unit}" if a.grid else ""
            return (f"attraction C (elements fixed): not identifiable (the cost does not change with it{span}): "
                    f"kept at its start value {C:.4g} {unit}")
        again = " (searched again at the shifted levels)" if self.level_shift != 0.0 else ""
        return (f"attraction C (elements fixed): {C:.4g} {unit}{again}"
                + ("  [at its search bound]" if a.at_bound else ""))

    def report(self) -> str:
        """lmfit-style text report of both stages, the validation and the comparison."""
        from ident.fitting.results import parameter_table
        from ident.units import axis_line, unit_system

        m = self.model
        u = unit_system(self.axis)
        N = u.force
        N2 = f"{N}^2" if " " not in N else f"({N})^2"
        lines = [(f"GMS fit of {self.record.source or 'record'}: {self.record.n_samples} samples, mass "
                  f"{self.record.mass:g} {u.mass}, offset {self.record.offset:g} {N}, friction low-passed at "
                  f"{self.record.cutoff_hz:g} Hz"),
                 *([] if (axis := axis_line(self.axis)) is None else [axis]),
                 *([] if self.drive is None else [self.drive.report()]),
                 *([] if self.record.drive is None else [f"force: {HELD_FORCE}"]),
                 self.reversals.report(u),
                 self.pooled.report(u)]
        if self.selection is not None:
            lines.append(self.selection.report(u))
        lines.append(self.knots.report(u))
        lines.append(self._attraction_line(u.render("N/s")))
        if self.level_shift != 0.0:
            lines.append(f"level shift of the direction-dependent static map on this record: {self.level_shift:+.4g} "
                         f"{N} (F_c, F_s of the positive side up, of the negative side down by it)")
        if self.refinement is not None:
            r = self.refinement
            lines.append(f"time-domain refinement: cost {r.cost_start:.5g} -> {r.cost:.5g} {N2} in {r.evaluations} "
                         f"evaluations over {r.outer_iterations} stage(s) (pattern changes {list(r.pattern_changes)}); "
                         f"standard errors x "
                         f"{r.stderr_inflation:.2f} for residual autocorrelation{jackknife_line(r.uncertainty)}")
            if r.timing_stderr is not None:
                timing = (f"{r.timing * 1e6:+.3g} us, at its bound ({TIMING_BOUND:g} sample: no standard error)"
                          if timing_at_bound(r.timing, self.record.time)
                          else f"{r.timing * 1e6:+.3g} +/- {r.timing_stderr * 1e6:.2g} us")
                lines.append(f"timing of the model's friction against the record's, refined along: {timing} (the "
                             "standard errors below hold with it free)")
        lines.append(f"[[GMS parameters]] N = {m.n_elements}, sum W = {sum(m.W):.5g} {N}")
        lines.append(parameter_table(self.parameters()))
        lines.append("[[validation]] NRMSE of the friction prediction (driven by the measured displacement)")
        width = max([28, *(len(v.label) for rows in self.validations.values() for v in rows)])
        for stage, rows in self.validations.items():
            for v in rows:
                lines.append(f"  {stage:<8} {v.label:<{width}} NRMSE {100 * v.nrmse:7.3f} %   RMSE {v.rmse:.4g} {N}")
        if self.comparison is not None:
            lines.append(self.comparison.report(u))
        for w in self.warnings:
            lines.append(f"warning: {w}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Fit summary (JSON-ready): the model file's ``fit`` section."""
        out: dict[str, Any] = {
            "method": "Masing virgin-curve estimates -> knots-and-slopes NLP (casadi/ipopt) -> C by 1-D search "
                      "-> time-domain least squares (exact forward sensitivities of the kernel's switching pattern, "
                      "re-read at every evaluation; trf on thinned then all rows)",
            "source": self.record.source, "n_samples": self.record.n_samples,
            "mass": self.record.mass, "offset": self.record.offset, "cutoff_hz": self.record.cutoff_hz,
            "preprocessing": self.record.preprocessing,
            "reversals": len(self.reversals.reversals), "branches_used": len(self.estimates),
            "virgin_curve": self.pooled.to_dict(),
            "knots_fit": self.knots.to_dict(),
            "knots_stage": {"C": self.knots_model.C, "C_identifiable": self.attraction.identifiable,
                            "k": list(self.knots_model.k), "W": list(self.knots_model.W)},
            "validation": {stage: [v.to_dict() for v in rows] for stage, rows in self.validations.items()},
            "warnings": list(self.warnings),
        }
        fit_v = self.validations.get(self.stage, ())
        if fit_v:
            out["rmse"] = fit_v[0].rmse
            out["nrmse"] = fit_v[0].nrmse
        if self.drive is not None:
            out["drive"] = self.drive.to_dict()
        if self.record.drive is not None:
            out["force"] = HELD_FORCE
        if self.selection is not None:
            out["element_selection"] = self.selection.to_dict()
        if self.refinement is not None:
            r = self.refinement
            out["refinement"] = {"cost_start": r.cost_start, "cost": r.cost, "outer_iterations": r.outer_iterations,
                                 "evaluations": r.evaluations,
                                 "pattern_changes": list(r.pattern_changes), "stderr_inflation": r.stderr_inflation}
            rows, _, static = self._static_budget()
            budget = dict(r.uncertainty)
            if static:
                budget["method"] = f"{budget['method']}; {STATIC_METHOD}"
                budget["static_parameters"] = static["cross"]["names"]
                budget["parameters"] = {row.name: {**budget.get("parameters", {}).get(row.name, {}),
                                                   "stderr": row.stderr, "static": static["static"][row.name]}
                                        for row in rows}
            out["uncertainty"] = budget
        out["stage"] = self.stage
        out["level_shift"] = self.level_shift
        if self.comparison is not None:
            out["comparison"] = self.comparison.to_dict(unit_system(self.axis))
        return out

    def model_document(self, plant: dict[str, float] | None = None,
                       static: dict[str, Any] | None = None) -> dict[str, Any]:
        """The model-file dictionary (the model-file contract) of the identified GMS.

        Parameters
        ----------
        plant : dict, optional
            ``mass`` [kg] and ``offset`` [N] the fit used.
        static : dict, optional
            The static model file the fit started from (``fit-static``'s output): the static
            parameters keep its standard errors and correlations (the GMS fit holds them
            fixed; its own correlations are of the element parameters, the two blocks taken
            as uncorrelated), and its position force (``position_*`` keys) is carried over.
        """
        from ident.modelfile import model_to_dict

        params = {p.name: p for p in self.parameters()}
        n = self.model.n_elements
        stderr: dict[str, Any] = {
            "k": [params[f"k_{i + 1}"].stderr for i in range(n)],
            "W": [params[f"W_{i + 1}"].stderr for i in range(n)],
            "alpha": [params[f"alpha_{i + 1}"].stderr for i in range(n)],
            "C": params["C"].stderr,
        }
        if static is not None and self.static_covariance is None and self.refinement is not None:
            # The static file's covariance, which the fit was not given: the file holds it all the same.
            found = static_covariance(static)
            if found is not None:
                from dataclasses import replace

                return replace(self, static_covariance=found).model_document(plant, static)
        fit = self.to_dict()
        cross = None
        if self.stage == "refined":
            rows, correlation, budget = self._static_budget()
            if correlation is not None:
                # Names as the report's rows (element i of list parameter P: P_i, from 1), in the matrix's order.
                names = [p.name for p in rows if p.stderr is not None and p.stderr > 0]
                fit["correlation"] = {"names": names, "matrix": [list(row) for row in correlation]}
            cross = budget.get("cross")
        r = self.refinement
        if self.level_shift != 0.0:
            fit["level_shift_stderr"] = None if r is None else r.level_shift_stderr
        document = model_to_dict(self.model, plant=plant, stderr=stderr, fit=fit, axis=self.axis)
        _flag_not_determined(document, params, n)
        if static is not None:
            _carry_static(document, static, cross, self.map_covariance() if self.stage == "refined" else None)
        return document

    def prediction(self, stage: str, index: int = 0) -> NDArray[np.float64]:
        """Friction [N] the ``stage`` model (``knots`` or ``refined``) predicts along the fit record
        (``index`` 0) or the held-out record ``index`` (1, 2, ...), as computed by the fit."""
        F = self.validations[stage][index].prediction
        if F is None:  # pragma: no cover - fit_gms always stores them
            raise ValueError(f"no stored prediction of the {stage} stage")
        return F

    def plot(self, ax: Any = None) -> Any:
        """Virgin curve with the knots and the identified model (on ``ax``), or the full figure
        (:func:`~ident.fitting.gms.plots.plot_gms_fit`) when ``ax`` is None."""
        from ident.fitting.gms.plots import plot_gms_fit
        from ident.fitting.virgin import plot_virgin_curve
        from ident.units import unit_system

        if ax is not None:
            return plot_virgin_curve(self.pooled, knots=self.knots, ax=ax, model=self.model,
                                     units=unit_system(self.axis))
        return plot_gms_fit(self)


#: How the fit takes a drive's logged force (the report's line and the model file's ``fit.force``).
HELD_FORCE = ("the logged command, held over each sample, taken at the position samples (the mean of the intervals "
              "either side: the hold's half sample)")


def jackknife_line(budget: dict[str, Any]) -> str:
    """What the refinement's branch jackknife did to the standard errors, as the end of the report's
    refinement line (``budget``: :attr:`~ident.fitting.gms.refinement.Refinement.uncertainty`).

    Examples
    --------
    >>> jackknife_line({"jackknife_branches": 15, "parameters": {
    ...     "k_1": {"stderr": 4.0, "residual": 1.0}, "C": {"stderr": 2.0, "residual": 2.0}}})
    ", raised to a delete-one-branch jackknife's (15 branches) in every direction where larger: up to x 4 (k_1)"
    >>> jackknife_line({"jackknife_branches": 0, "jackknife_note": "no jackknife: 3 branches for 5 free parameters"})
    '; no jackknife: 3 branches for 5 free parameters'
    """
    branches = int(budget.get("jackknife_branches", 0))
    if not branches:
        note = budget.get("jackknife_note")
        return f"; {note}" if note else ""
    ratios = {name: part["stderr"] / part["residual"] for name, part in budget.get("parameters", {}).items()
              if part.get("stderr") and part.get("residual")}
    name, top = max(ratios.items(), key=lambda item: item[1], default=("", 1.0))
    widest = f"up to x {top:.2g} ({name})" if top > 1.0 + 1e-9 else "none was"
    return (f", raised to a delete-one-branch jackknife's ({branches} branches) in every direction where larger: "
            f"{widest}")


#: How the static map's uncertainty enters (``fit.uncertainty.method``, after the refinement's own).
STATIC_METHOD = ("the static map, held fixed by the fit, adds D S D^T (S its covariance from the static file, D "
                 "the derivatives of the refined values in its parameters: 'static', in quadrature)")


def static_covariance(static: dict[str, Any]) -> tuple[tuple[str, ...], NDArray[np.float64]] | None:
    """The covariance of a static model file's static-map parameters with a standard error (None: none).

    Parameters
    ----------
    static : dict
        A static model file's document (``fit-static``'s output).

    Returns
    -------
    (names, ndarray) or None
        Model-file names (``F_c``, ... or ``F_c_pos``, ...) and their covariance [squared units].
    """
    from ident.modelfile import model_from_dict, parameter_uncertainty

    mf = model_from_dict(static, "static file")
    if mf.model is None or getattr(mf.model, "static", None) is None:
        return None
    own = set(mf.model.static.parameters())
    u = parameter_uncertainty(mf, "static file")
    names = tuple(n for n in u.names if n in own and u.stderr[u.names.index(n)] > 0)
    return (names, u.covariance(names)) if names else None


#: The levels :func:`~ident.fitting.gms.refinement.shifted_levels` moves, with the sign of the move.
SHIFTED = {"F_c_pos": 1.0, "F_s_pos": 1.0, "F_c_neg": -1.0, "F_s_neg": -1.0}


def _carry_static(document: dict[str, Any], static: dict[str, Any], cross: dict[str, Any] | None = None,
                  covariance: tuple[tuple[str, ...], NDArray[np.float64]] | None = None) -> None:
    """Copy into a GMS model file the static file's standard errors of the parameters both
    hold, its correlation block and its position-force keys, in place; ``cross`` (the refined
    values' covariance with the static parameters) fills the block between them. A level the
    fit shifted (another value) takes its standard error and correlations from ``covariance``
    (:meth:`GMSFit.map_covariance`: the static file's and the shift's), with a note."""
    params, given = document["parameters"], static.get("parameters", {})
    shift = document.get("fit", {}).get("level_shift", 0.0)
    carried = []
    for name, entry in given.items():
        if name.startswith("position_"):
            params[name] = entry
        elif not (name in params and isinstance(entry, dict) and entry.get("stderr") is not None
                  and params[name].get("stderr") is None):
            continue
        elif params[name].get("value") == entry.get("value"):
            params[name]["stderr"] = entry["stderr"]
            carried.append(name)
        elif name in SHIFTED and shift:
            moved = f"the static fit's {entry['value']:.6g} {entry.get('unit', '')}".rstrip()
            if covariance is not None and name in covariance[0]:
                i = covariance[0].index(name)
                params[name]["stderr"] = float(math.sqrt(covariance[1][i, i]))
                params[name]["note"] = (f"{moved} shifted by the level shift fitted on this record "
                                        f"(fit.level_shift): the two standard errors in quadrature")
                carried.append(name)
            else:
                params[name]["note"] = (f"{moved} shifted by the level shift fitted on this record "
                                        f"(fit.level_shift), which has no standard error without the refinement")
    held = conditional_clauses(static.get("fit", {}))
    if carried and held:
        # The carried standard errors keep the static fit's condition (a Monte Carlo reads it here).
        document["fit"]["static_conditional"] = (f"the standard errors of {', '.join(carried)}, from the static "
                                                 f"file, are {'; '.join(held)}")
    block = static.get("fit", {}).get("correlation")
    if covariance is not None and set(carried) <= set(covariance[0]) and carried:
        # The map's own covariance (the static file's, with the shift): one source for the block.
        index = [covariance[0].index(name) for name in carried]
        sub = covariance[1][np.ix_(index, index)]
        scale = np.sqrt(np.diag(sub))
        block = {"names": carried, "matrix": [[round(float(v), 6) for v in row]
                                              for row in np.clip(sub / np.outer(scale, scale), -1, 1)]}
    if not carried or (not block and cross is None):
        return
    if not block:  # uncorrelated among themselves; the block between them and the elements follows
        block = {"names": carried, "matrix": np.eye(len(carried)).tolist()}
    keep = [i for i, name in enumerate(block["names"]) if name in carried]
    names = [block["names"][i] for i in keep]
    matrix = [[block["matrix"][i][j] for j in keep] for i in keep]
    own = document["fit"].get("correlation")
    if own is None:
        document["fit"]["correlation"] = {"names": names, "matrix": matrix}
        return
    n, m = len(own["names"]), len(names)
    between = np.zeros((n, m))
    if cross is not None:
        se_own = {name: _flat_stderr(document, name) for name in own["names"]}
        for j, name in enumerate(names):
            if name in cross["names"]:
                c = cross["names"].index(name)
                se = float(params[name]["stderr"])
                for i, row_name in enumerate(own["names"]):
                    s_i = se_own[row_name]
                    if s_i and se > 0 and row_name in cross["covariance"]:
                        between[i, j] = round(float(np.clip(cross["covariance"][row_name][c] / (s_i * se), -1, 1)),
                                              6)
    rows = [list(row) + list(between[i]) for i, row in enumerate(own["matrix"])] + \
        [list(between[:, j]) + list(row) for j, row in enumerate(matrix)]
    document["fit"]["correlation"] = {"names": list(own["names"]) + names, "matrix": rows}


def _flag_not_determined(document: dict[str, Any], params: dict[str, ParameterEstimate], n: int) -> None:
    """Mark in a GMS model file the refined numbers the data do not determine (``params``' rows that are
    not identifiable): ``"identifiable": false`` (a list of booleans for ``k``, ``W``, ``alpha``) and
    their notes, in place. The standard error stays as computed."""
    for key in ("k", "W", "alpha", "C"):
        rows = [params[f"{key}_{i + 1}"] for i in range(n)] if key != "C" else [params["C"]]
        if all(p.identifiable for p in rows):
            continue
        entry = document["parameters"][key]
        entry["identifiable"] = [p.identifiable for p in rows] if key != "C" else False
        entry["note"] = "; ".join(p.note if key == "C" else f"{p.name}: {p.note}" for p in rows if not p.identifiable)


def _flat_stderr(document: dict[str, Any], name: str) -> float | None:
    """The standard error of ``name`` (``P`` or element ``P_i``) in a model-file document."""
    params = document["parameters"]
    if name in params:
        value = params[name].get("stderr")
        return None if value is None else float(value)
    key, _, index = name.rpartition("_")
    entry = params.get(key)
    if entry is None or not index.isdigit() or not isinstance(entry.get("stderr"), list):
        return None
    value = entry["stderr"][int(index) - 1]
    return None if value is None else float(value)


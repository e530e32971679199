"""Closed-loop identification: friction map, mass and offset by the output error of a replay.

DIDIM-style output error: the measured experiment is simulated in its loop (the loop file's
controller, delay, saturation, disturbances: :mod:`ident.data.loop`) and the parameters
minimise ``||F_meas - F_sim||``, the force the simulated loop commands against the measured
one, over the loop file's samples. The inverse-dynamics least-squares fit (IDIM-LS,
:func:`ident.fitting.static.fit_static`) is the start. Candidate friction maps:

``symmetric``            F_c sgn(v) + sigma_2 v                          (coulomb-viscous)
``direction-dependent``  F_c and sigma_2 per direction                  (coulomb-viscous, _pos/_neg)
``stribeck``             per direction F_c + (F_s - F_c) exp(-|v|/v_s) + sigma_2 v (F_s < F_c:
                         a concave rise from rest), delta = 1

each with the mass (and the offset for the symmetric map: with direction-dependent levels a
constant offset is their difference, not identifiable while the axis moves); the one with the
lowest information criterion (BIC by default) is chosen. The force residuals of a closed loop
are correlated in time, so the criteria count the effective samples ``n_eff = n / tau``
(``tau = 1 + 2 sum rho_k``, the residuals' correlation time in samples, of the richest
candidate): ``n_eff ln(RSS/n) + 2k`` and ``n_eff ln(RSS/n) + k ln n_eff``, the Gaussian
likelihood of ``n_eff`` independent samples; counted as ``n`` white samples, every
parameter would look ``tau`` times better founded than it is. For the same reason the
white-residual covariance ``s^2 (J^T J)^-1`` understates the uncertainty: the standard errors
are the sandwich (batch-means) estimate
``(J^T J)^-1 (sum_b S_b S_b^T) (J^T J)^-1`` with ``S_b`` the sum of ``J_t r_t`` over block
``b`` of consecutive samples, blocks of :func:`block_length` samples (many times the residuals'
correlation time), never below the white-residual ones. The plant is integrated by the exact
step (a loop file's ``integrator`` applies to replays).
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.data.dataset import Dataset
from ident.data.delay import autocorrelation_inflation
from ident.data.loop import (
    LoopRecord,
    LoopSpec,
    loop_axis,
    loop_record,
    measured_signals,
    read_loop,
    simulate_record,
    with_overrides,
)
from ident.errors import FitError, InputError
from ident.modelfile import PLANT_SPECS, model_to_dict
from ident.models.parameters import ParameterSpec, spec_by_name
from ident.models.plant import AxisPlant
from ident.models.static import AsymmetricStribeck, CoulombViscous, Stribeck
from ident.units import axis_line, check_axis, unit_system

LOG = logging.getLogger(__name__)

CANDIDATES = ("symmetric", "direction-dependent", "stribeck")
CRITERIA = ("bic", "aic")
UNCERTAINTY = ("sandwich (J^T J)^-1 M (J^T J)^-1 with M the batch means of the scores J_t r_t over blocks of "
               "20 residual correlation times (residuals correlated in time), never below s^2 (J^T J)^-1")
HELD: dict[str, dict[str, tuple[str, float, str]]] = {
    "symmetric": {},
    "direction-dependent": {"offset": ("N", 0.0, "not identifiable with a level per direction (it is their "
                                                 "difference): held at 0")},
    "stribeck": {"delta_pos": ("-", 1.0, "Stribeck exponent held at 1 (an exponential rise from rest)"),
                 "delta_neg": ("-", 1.0, "Stribeck exponent held at 1 (an exponential rise from rest)"),
                 "offset": ("N", 0.0, "not identifiable with a level per direction (it is their difference): "
                                      "held at 0")},
}
"""Parameters of each candidate that the fit does not vary: name -> (linear SI unit, value, why)."""

_NAMES = {
    "symmetric": ("mass", "F_c", "sigma_2", "offset"),
    "direction-dependent": ("mass", "F_c_pos", "sigma_2_pos", "F_c_neg", "sigma_2_neg"),
    "stribeck": ("mass", "F_c_pos", "F_s_pos", "v_s_pos", "sigma_2_pos", "F_c_neg", "F_s_neg", "v_s_neg",
                 "sigma_2_neg"),
}
_LOWER = {"mass": 1e-3, "offset": -math.inf, "v_s_pos": 1e-5, "v_s_neg": 1e-5}


def _friction(candidate: str, p: dict[str, float]) -> CoulombViscous | AsymmetricStribeck:
    if candidate == "symmetric":
        return CoulombViscous(p["F_c"], p["sigma_2"])
    if candidate == "direction-dependent":
        return AsymmetricStribeck(Stribeck(p["F_c_pos"], p["F_c_pos"], 1.0, 1.0, p["sigma_2_pos"]),
                                  Stribeck(p["F_c_neg"], p["F_c_neg"], 1.0, 1.0, p["sigma_2_neg"]))
    return AsymmetricStribeck(Stribeck(p["F_c_pos"], p["F_s_pos"], p["v_s_pos"], 1.0, p["sigma_2_pos"]),
                              Stribeck(p["F_c_neg"], p["F_s_neg"], p["v_s_neg"], 1.0, p["sigma_2_neg"]))


@dataclass(frozen=True)
class ClosedLoopCandidate:
    """One fitted candidate map.

    Attributes
    ----------
    name : str
        ``symmetric``, ``direction-dependent`` or ``stribeck``.
    values, stderr : dict
        Parameter values and standard errors (SI units: N, N s/m, m/s, kg; on a rotary axis
        N m, N m s/rad, rad/s, kg m^2).
    rss : float
        Residual sum of squares of the force [N^2, (N m)^2 on a rotary axis].
    n_samples, n_parameters : int
        Residuals and parameters.
    aic, bic : float
        Information criteria ``n_eff ln(RSS/n) + 2k`` and ``n_eff ln(RSS/n) + k ln n_eff``
        (``n_eff``: :attr:`ClosedLoopFit.effective_samples`).
    relative_error_pct : float
        ``100 ||F - F_sim|| / ||F||`` on the fitted record [%].
    validation_pct : float or None
        The same on the validation record [%].
    evaluations : int
        Loop simulations of the fit.
    """

    name: str
    values: dict[str, float]
    stderr: dict[str, float | None]
    rss: float
    n_samples: int
    n_parameters: int
    aic: float
    bic: float
    relative_error_pct: float
    validation_pct: float | None
    evaluations: int

    def model(self) -> CoulombViscous | AsymmetricStribeck:
        """The friction map of this candidate."""
        return _friction(self.name, self.values)


@dataclass(frozen=True)
class ClosedLoopFit:
    """Result of :func:`fit_closed_loop`.

    Attributes
    ----------
    chosen : str
        Name of the candidate with the lowest criterion.
    criterion : str
        ``bic`` or ``aic``.
    candidates : tuple of ClosedLoopCandidate
        Every fitted candidate.
    start : dict
        The IDIM-LS start (mass, F_c, sigma_2, offset).
    t, measured_force, simulated_force : ndarray
        Record time [s], measured and simulated (chosen model) force [N, N m on a rotary axis].
    first : int
        First sample of the residuals.
    source : dict
        Record, loop and validation files.
    effective_samples : float
        ``n / tau``: the residuals' samples over their correlation time ``tau`` [samples],
        the count the information criteria use.
    warnings : tuple of str
        What limits the chosen fit (parameters without a standard error).
    velocity : ndarray or None
        Velocity of the chosen model's replayed loop [m/s, rad/s] (the speeds the friction maps
        are drawn over); None when not kept.
    axis : {"linear", "rotary"}
        Axis kind of the record (:mod:`ident.units`): a rotary axis' report, model file and
        figure name rad, N m and kg m^2 (the numbers are the same).
    """

    chosen: str
    criterion: str
    candidates: tuple[ClosedLoopCandidate, ...]
    start: dict[str, float]
    t: NDArray[np.float64]
    measured_force: NDArray[np.float64]
    simulated_force: NDArray[np.float64]
    first: int
    source: dict[str, str]
    effective_samples: float = math.nan
    warnings: tuple[str, ...] = ()
    velocity: NDArray[np.float64] | None = None
    axis: str = "linear"

    @property
    def best(self) -> ClosedLoopCandidate:
        """The chosen candidate."""
        return next(c for c in self.candidates if c.name == self.chosen)

    def report(self) -> str:
        """Candidates (errors, criteria) and the chosen model's parameters with standard errors."""
        val = self.source.get("validate_on")
        from ident.data.dataset import describe_time

        u = unit_system(self.axis)
        # the record's line first, as every data command prints one (a unit slip shows at once)
        lines = [f"{self.source['record']}: {describe_time(self.t)}, |measured {u.force_name}| <= "
                 f"{float(np.max(np.abs(self.measured_force))):.4g} {u.force}"]
        axis = axis_line(self.axis)
        if axis is not None:
            lines.append(axis)
        lines += [f"closed-loop fit (output error on the {u.force_name}) of {self.source['record']} in the loop "
                 f"{self.source['loop']}; IDIM-LS start: "
                 + ", ".join(f"{k} {v:.6g}" for k, v in self.start.items()),
                 f"{'candidate':<22}{'k':>3} {u.force_name + ' err [%]':>14}{'validation [%]':>16}{'AIC':>12}"
                 f"{'BIC':>12}"]
        for c in self.candidates:
            v = "-" if c.validation_pct is None else f"{c.validation_pct:.4g}"
            mark = "  <- chosen" if c.name == self.chosen else ""
            lines.append(f"{c.name:<22}{c.n_parameters:>3}{c.relative_error_pct:>15.4g}{v:>16}{c.aic:>12.1f}"
                         f"{c.bic:>12.1f}{mark}")
        if val:
            lines.append(f"validation record: {val}")
        lines.append(f"{self.chosen} (lowest {self.criterion.upper()}):")
        specs = (*type(self.best.model()).PARAMETERS, *PLANT_SPECS)
        for name, value in self.best.values.items():
            se = self.best.stderr.get(name)
            spec = spec_by_name(specs, name)
            lines.append(f"  {name:<12} {value:>12.6g} +/- {'n/a' if se is None else f'{se:.3g}':<10} "
                         f"{spec.unit_for(self.axis):<6} {_meaning(name, spec, self.axis)}")
        for name, (unit, value, why) in HELD[self.chosen].items():
            lines.append(f"  {name:<12} {value:>12.6g} (held)     {u.render(unit):<6} {why}")
        n = self.best.n_samples
        lines.append(f"criteria: on n_eff = {self.effective_samples:.4g} effective samples of {n} (the residuals' "
                     f"correlation time {n / self.effective_samples:.3g} samples); rmse {self.rmse:.4g} {u.force}")
        lines.append(f"standard errors: {UNCERTAINTY}")
        lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)

    @property
    def rmse(self) -> float:
        """RMS force residual of the chosen candidate [N, N m on a rotary axis]."""
        return math.sqrt(self.best.rss / self.best.n_samples)

    def to_dict(self) -> dict[str, Any]:
        """Model-file document of the chosen model (mass and offset as plant values; a rotary
        axis' document carries ``"axis_kind": "rotary"`` and its units)."""
        best = self.best
        plant = {"mass": best.values["mass"], "offset": best.values.get("offset", 0.0)}
        fit = {
            "source": self.source["record"],
            "method": f"closed-loop output error on the {unit_system(self.axis).force_name}",
            "loop": self.source["loop"], "n_samples": best.n_samples, "criterion": self.criterion,
            "effective_samples": self.effective_samples, "rmse": self.rmse, "warnings": list(self.warnings),
            "relative_error_pct": best.relative_error_pct, "start": dict(self.start),
            "uncertainty": {"method": UNCERTAINTY},
            "candidates": [{"name": c.name, "n_parameters": c.n_parameters, "relative_error_pct": c.relative_error_pct,
                            "validation_pct": c.validation_pct, "aic": c.aic, "bic": c.bic, "values": c.values}
                           for c in self.candidates],
        }
        if best.validation_pct is not None:
            fit["validation"] = {"source": self.source.get("validate_on", ""),
                                 "relative_error_pct": best.validation_pct}
        document = model_to_dict(best.model(), plant=plant, stderr=dict(best.stderr), fit=fit, axis=self.axis)
        for name, (_, _, why) in HELD[self.chosen].items():
            if name in document["parameters"]:
                document["parameters"][name].update(fixed=True, note=why)
        for side in ("_pos", "_neg"):
            entries = document["parameters"]
            if f"F_s{side}" in entries and entries[f"F_s{side}"]["value"] < entries[f"F_c{side}"]["value"]:
                entries[f"F_s{side}"]["note"] = "below F_c: the friction rises from it at rest towards F_c"
        return document

    def plot(self, ax: Any = None) -> Any:
        """Measured against simulated force of the chosen model
        (:func:`~ident.fitting.static.plots.plot_closed_loop_fit`)."""
        from ident.fitting.static.plots import plot_closed_loop_fit

        return plot_closed_loop_fit(self, ax)


def _residual_fn(rec: LoopRecord, spec: LoopSpec, measured: NDArray[np.float64], candidate: str, substeps: int
                 ) -> Callable[[dict[str, float]], NDArray[np.float64]]:
    first = spec.errors_from_sample

    def residual(p: dict[str, float]) -> NDArray[np.float64]:
        plant = AxisPlant(mass=p["mass"], damping=0.0, friction=_friction(candidate, p), force_limit=math.inf)
        sim = simulate_record(rec, spec, plant, p.get("offset", 0.0), substeps, integrator="exact")
        return np.asarray((sim.force - measured)[first:], dtype=float)

    return residual


def _fit_candidate(candidate: str, start: dict[str, float], residual: Callable[[dict[str, float]], NDArray[np.float64]],
                   ) -> tuple[dict[str, float], dict[str, float | None], NDArray[np.float64], int]:
    from scipy.optimize import least_squares

    names = _NAMES[candidate]
    x0 = np.array([start[n] for n in names], dtype=float)
    scale = np.maximum(np.abs(x0), 1e-3)
    lower = np.array([_LOWER.get(n, 0.0) for n in names]) / scale
    x0s = np.maximum(x0 / scale, lower + 1e-9)

    def fun(z: NDArray[np.float64]) -> NDArray[np.float64]:
        return residual(dict(zip(names, (z * scale).tolist())))

    try:
        sol = least_squares(fun, x0s, bounds=(lower, np.full(len(names), np.inf)), diff_step=1e-5, x_scale=1.0)
    except ValueError as exc:  # a step outside a model's domain
        raise FitError(f"closed-loop fit of the {candidate} map failed: {exc}") from None
    values = dict(zip(names, (sol.x * scale).tolist()))
    r = sol.fun
    J = sol.jac / scale  # d r / d theta (z = theta / scale)
    stderr: dict[str, float | None] = {}
    try:
        cov = correlated_covariance(J, r)
        for i, name in enumerate(names):
            stderr[name] = float(math.sqrt(cov[i, i])) if cov[i, i] > 0 and not sol.active_mask[i] else None
    except np.linalg.LinAlgError:
        stderr = {name: None for name in names}
    return values, stderr, r, int(sol.nfev)


def block_length(residual: NDArray[np.float64]) -> int:
    """Samples per block of the batch-means covariance: 20 correlation times, at least 50.

    The correlation time is ``autocorrelation_inflation(residual)^2`` samples
    (``1 + 2 sum rho_k``, :func:`ident.data.delay.autocorrelation_inflation`, over lags up to
    1000); the block is capped at a tenth of the record (at least 10 blocks).

    Examples
    --------
    >>> block_length(np.random.default_rng(0).normal(size=10000))
    50
    >>> block_length(np.repeat(np.random.default_rng(0).normal(size=5000), 10))  # correlated over ~10 samples
    200
    """
    tau = autocorrelation_inflation(residual, max_lag=1000) ** 2
    return int(max(50, min(math.ceil(20.0 * tau), len(residual) // 10)))


def correlated_covariance(jacobian: NDArray[np.float64], residual: NDArray[np.float64]) -> NDArray[np.float64]:
    """Parameter covariance of a least-squares fit whose residuals are correlated in time.

    ``(J^T J)^-1 M (J^T J)^-1`` with ``M = sum_b S_b S_b^T``, ``S_b`` the sum of the scores
    ``J_t r_t`` over block ``b`` of :func:`block_length` consecutive samples (batch means of a
    heteroscedasticity- and autocorrelation-consistent estimate), scaled by ``n / (n - k)``;
    never below the white-residual ``s^2 (J^T J)^-1`` on the diagonal.

    Parameters
    ----------
    jacobian : ndarray
        ``d r / d theta``, shape ``(n, k)``.
    residual : ndarray
        Residuals ``r`` at the optimum, shape ``(n,)``.

    Returns
    -------
    ndarray
        Covariance, shape ``(k, k)`` (LinAlgError for a singular ``J^T J``).

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> J = np.c_[np.ones(4000), np.linspace(-1, 1, 4000)]
    >>> white = correlated_covariance(J, rng.normal(size=4000))
    >>> coloured = correlated_covariance(J, np.repeat(rng.normal(size=400), 10))
    >>> bool(coloured[0, 0] > 5 * white[0, 0])
    True
    """
    J = np.asarray(jacobian, dtype=float)
    r = np.asarray(residual, dtype=float)
    n, k = J.shape
    inv = np.linalg.inv(J.T @ J)
    white = float(r @ r) / max(n - k, 1) * inv
    size = block_length(r)
    blocks = n // size
    g = (J * r[:, None])[: blocks * size].reshape(blocks, size, k).sum(axis=1)
    meat = g.T @ g * (n / (blocks * size)) * n / max(n - k, 1)
    cov = inv @ meat @ inv
    ratio = np.sqrt(np.maximum(np.diag(cov), 0.0) / np.maximum(np.diag(white), 1e-300))
    widen = np.maximum(1.0, 1.0 / np.maximum(ratio, 1e-12))
    return cov * np.outer(widen, widen)


def idim_start(rec: LoopRecord, spec: LoopSpec, axis: str = "linear") -> dict[str, float]:
    """IDIM-LS estimates (coulomb-viscous, mass, offset) of a loop record: the start of the output-error fit."""
    from ident.fitting.static import fit_static
    from ident.fitting.static.inverse_dynamics import MASS_HINT

    dataset = Dataset(time=rec.t, position=rec.position, force=spec.drive_gain * rec.command, source=rec.source,
                      axis=axis)
    try:
        result = fit_static(dataset, model="coulomb-viscous", estimate_mass=True, offset=True, compare=False)
    except FitError as exc:  # a closed-loop fit takes no known mass: its own advice
        raise FitError(str(exc).replace(MASS_HINT.format(mass=unit_system(axis).mass), "the closed-loop fit needs "
                                        "its IDIM-LS start: fit a record of the loop with gross sliding and "
                                        "accelerations")) from None
    values = result.values()
    return {name: float(values[name]) for name in ("mass", "F_c", "sigma_2", "offset")}


def fit_closed_loop(
    record: str | os.PathLike,
    loop: str | os.PathLike,
    *,
    models: Sequence[str] = CANDIDATES,
    criterion: str = "bic",
    substeps: int = 5,
    validate_on: str | os.PathLike | None = None,
    axis: str | None = None,
    columns: Mapping[str, str] | None = None,
    force_gain: float | None = None,
) -> ClosedLoopFit:
    """Fit friction, mass and offset by the output error of the replayed force.

    Parameters
    ----------
    record : path
        Record of the closed-loop experiment (the loop file's columns).
    loop : path
        Loop file.
    models : sequence of str
        Candidates among ``symmetric``, ``direction-dependent``, ``stribeck``.
    criterion : {"bic", "aic"}
        Information criterion of the choice.
    substeps : int
        Plant steps per controller sample, in [1, 100].
    validate_on : path, optional
        A second record of the same loop: every candidate's force error there.
    axis : {"linear", "rotary"}, optional
        Axis kind of the record; None: from the units the loop file's columns and drive gain
        carry (:func:`ident.data.loop.loop_axis`: ``position [rad]``, ``N m/V`` make a joint's
        record, whose results name rad, N m and kg m^2). Units of the other kind are refused.
    columns : mapping, optional
        Record columns of some of ``time``, ``reference``, ``position``, ``command`` in place of
        the loop file's (:func:`ident.data.loop.with_overrides`).
    force_gain : float, optional
        Drive gain [N/cmd] in place of the loop file's.

    Returns
    -------
    ClosedLoopFit
    """
    models = tuple(models)
    if not models or any(m not in CANDIDATES for m in models):
        raise InputError(f"The 'models' parameter must be a non-empty subset of {', '.join(CANDIDATES)}. "
                         f"Got {models!r} instead.")
    if criterion not in CRITERIA:
        raise InputError(f"The 'criterion' parameter must be one of {', '.join(CRITERIA)}. Got {criterion!r} instead.")
    if isinstance(substeps, bool) or not isinstance(substeps, int) or not 1 <= substeps <= 100:
        raise InputError(f"The 'substeps' parameter must be an int in [1, 100]. Got {substeps!r} instead.")
    if axis is not None:
        check_axis(axis)
    spec = with_overrides(read_loop(loop), columns, force_gain)
    kind = loop_axis(spec, axis)
    rec = loop_record(record, spec)
    val = None if validate_on is None else loop_record(validate_on, spec)
    measured = measured_signals(rec, spec)["force"]
    start = idim_start(rec, spec, kind)
    LOG.info("IDIM-LS start: %s", start)
    guesses: dict[str, float] = dict(start)
    fitted: list[ClosedLoopCandidate] = []
    residuals: list[NDArray[np.float64]] = []
    for candidate in CANDIDATES:
        if candidate not in models and not (candidate == "symmetric" and len(models) > 0):
            continue
        guess = dict(guesses)
        for side in ("_pos", "_neg"):
            # The symmetric fit's offset folded into the levels of each direction.
            sign = 1.0 if side == "_pos" else -1.0
            guess.setdefault("F_c" + side, guesses["F_c"] + sign * guesses["offset"])
            guess.setdefault("sigma_2" + side, guesses["sigma_2"])
            guess.setdefault("F_s" + side, 0.9 * guess["F_c" + side])
            guess.setdefault("v_s" + side, 1e-2)
        values, stderr, r, nfev = _fit_candidate(candidate, guess, _residual_fn(rec, spec, measured, candidate,
                                                                                 substeps))
        guesses.update(values)
        n, k = len(r), len(values)
        rss = float(r @ r)
        if not math.isfinite(rss) or rss <= 0:
            raise FitError(f"closed-loop fit of the {candidate} map gave a residual of {rss}")
        rel = 100.0 * math.sqrt(rss) / float(np.linalg.norm(measured[spec.errors_from_sample:]))
        vpct = None
        if val is not None:
            vmeas = measured_signals(val, spec)["force"]
            vr = _residual_fn(val, spec, vmeas, candidate, substeps)(values)
            vpct = 100.0 * float(np.linalg.norm(vr)) / float(np.linalg.norm(vmeas[spec.errors_from_sample:]))
        LOG.info("%s: force error %.4g %%, %d simulations", candidate, rel, nfev)
        if candidate in models:
            residuals.append(r)
            fitted.append(ClosedLoopCandidate(
                name=candidate, values=values, stderr=stderr, rss=rss, n_samples=n, n_parameters=k,
                aic=math.nan, bic=math.nan, relative_error_pct=rel, validation_pct=vpct, evaluations=nfev))
    # One count of independent samples for every candidate: the richest one's residuals are the
    # closest to the measurement's own noise (the others' hold their missing terms too).
    richest = max(range(len(fitted)), key=lambda i: fitted[i].n_parameters)
    n_eff = len(residuals[richest]) / autocorrelation_inflation(residuals[richest], max_lag=1000) ** 2
    fitted = [replace(c, aic=n_eff * math.log(c.rss / c.n_samples) + 2 * c.n_parameters,
                      bic=n_eff * math.log(c.rss / c.n_samples) + c.n_parameters * math.log(n_eff)) for c in fitted]
    best = min(fitted, key=lambda c: c.bic if criterion == "bic" else c.aic)
    warnings = tuple(f"{name} has no standard error (at a bound, or not determined by the record): a Monte Carlo "
                     "holds it fixed" for name, se in best.stderr.items() if se is None)
    plant = AxisPlant(mass=best.values["mass"], damping=0.0, friction=best.model(), force_limit=math.inf)
    sim = simulate_record(rec, spec, plant, best.values.get("offset", 0.0), substeps, integrator="exact")
    source = {"record": str(record), "loop": str(loop)}
    if validate_on is not None:
        source["validate_on"] = str(validate_on)
    return ClosedLoopFit(chosen=best.name, criterion=criterion, candidates=tuple(fitted), start=start, t=rec.t,
                         measured_force=measured, simulated_force=sim.force, first=spec.errors_from_sample,
                         source=source, effective_samples=float(n_eff), warnings=warnings, velocity=sim.velocity,
                         axis=kind)


def _meaning(name: str, spec: ParameterSpec, axis: str = "linear") -> str:
    """One-line meaning of a parameter of a closed-loop candidate: its table's, but for F_s and v_s."""
    # The closed-loop map lets F_s lie below F_c (a rise from rest), where "break-away" and
    # "drop" would mislead.
    if name.startswith("F_s"):
        return "friction level at zero speed (below F_c: the friction rises from it)"
    if name.startswith("v_s"):
        return "speed scale of the change from F_s to F_c"
    return spec.description_for(axis)

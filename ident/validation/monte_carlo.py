"""Monte Carlo through the closed loop: plants drawn from the identified parameters' covariance.

The controllers stay designed on the nominal (design) model; only the true plant varies.
Each draw takes the friction numbers and the mass that have a standard error from a
multivariate normal around their values, with the fitted correlations
(:func:`ident.modelfile.parameter_uncertainty`); parameters without a standard error are
held fixed, and so are those the file marks not determined by its fit
(:func:`ident.modelfile.not_determined`: ``"identifiable": false``, such as a GMS ``C`` whose
standard error exceeds its value): a linearised standard error that large is no distribution to
draw from, so the percentiles are conditional on those values, as the report says. Physically invalid draws
(a value out of its model's bounds, such as a negative ``k``, ``W``, ``F_c`` or mass, or a ``C``
above its range; ``F_s < F_c`` when the nominal has ``F_s >= F_c``) are rejected and counted,
and drawing goes on until ``n`` plants are accepted. In a GMS the element forces follow the
drawn weights and level, ``W_i = alpha_i F_s``.

Every run of every plant goes through :func:`ident.simulation.batch.simulate_batch`, a few
plants per task, the tasks of every run on one executor (any
:class:`concurrent.futures.Executor`, a Dask client's included); each task computes its
plants' metrics itself (:class:`PlantMetrics`: the three numbers alone). The encoder noise is
the nominal run's for every plant, so the spread is the plants' alone.
"""

from __future__ import annotations

import math
import os
import re
from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from contextlib import nullcontext
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.data.filters import Workspaces, compiled_recursion
from ident.errors import FitError, InputError
from ident.kernels import native
from ident.modelfile import (
    ALL_SPECS,
    ModelFile,
    Uncertainty,
    conditional_clauses,
    element_names,
    not_determined,
    parameter_uncertainty,
    read_model,
)
from ident.models.parameters import spec_by_name
from ident.models.plant import AxisPlant
from ident.models.registry import model_from_parameters
from ident.simulation.batch import (
    ClosedLoopRun,
    SampleBuffers,
    default_interleave,
    default_pool,
    simulate_batch,
    structure_key,
)
from ident.simulation.engine import ClosedLoopResponse
from ident.units import render_unit
from ident.validation.build import estimate_memory, memory_bound
from ident.validation.metrics import RunMetrics, chattering_indices, is_sorted, spread_figures
from ident.validation.scenario import RunSpec, Scenario, axis_runs, encoder_noise, evaluate
from ident.validation.setup import DEFAULT_PLANT, load_model_file

METRICS: dict[str, str] = {"glitch_mean": "m", "rms_error": "m", "chattering": "N"}
"""Metrics summarised over the plants, with their units."""

DERIVED: dict[str, tuple[str, ...]] = {"gms": ("W",)}
"""Parameters that follow from others and are never drawn (GMS: ``W_i = alpha_i F_s``)."""

STRUCTURE = ("position_harmonic", "position_knots")
"""Parameters that are a model's structure, not estimates (a periodic force's harmonic numbers, a
table's knot positions): never drawn, and not listed as held fixed."""

MAX_DRAWS_PER_PLANT = 20
"""Draws allowed per accepted plant before the draw is given up (FitError)."""

MAX_PLANTS_PER_BATCH = 32
"""Most plants simulated in one call of :func:`simulate_batch` (memory and progress)."""

PLANTS_PER_TASK = 4
"""Plants of one task of :func:`run_monte_carlo` (few: the last tasks keep every worker busy), rounded
up there to whole lane groups of one axis (8 where the kernel has 512-bit lanes, else 4)."""

FILTER_PLANTS = 4
"""Plants whose metrics a task computes together (:class:`PlantMetrics`): their 8 forces are the
lanes of one vector of the compiled chattering filter (512-bit; two of 256 bits with AVX2)."""


def check_count(n: Any, name: str = "monte_carlo") -> int:
    """Refuse a plant count that is not an int >= 1 (InputError).

    Examples
    --------
    >>> check_count(200)
    200
    >>> check_count(0)
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'monte_carlo' parameter must be an int >= 1 (plants to draw). Got 0 instead.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"The {name!r} parameter must be an int >= 1 (plants to draw). Got {n!r} instead.")
    return int(n)


@dataclass(frozen=True)
class PlantUncertainty:
    """What a Monte Carlo draw varies: the plant's file and the mass' standard error.

    Attributes
    ----------
    model_file : ModelFile
        The file of the true plant's friction (its values are the nominal ones).
    uncertainty : Uncertainty
        Its standard errors and correlations.
    mass_stderr : float or None
        Standard error of the mass [kg] where the mass came from (None: held fixed).
    source : str
        The file's name for messages.
    mass_source : str
        The name of the file the mass and its standard error came from, for messages
        (empty: ``source``).
    """

    model_file: ModelFile
    uncertainty: Uncertainty
    mass_stderr: float | None = None
    source: str = "model file"
    mass_source: str = ""

    @property
    def not_determined(self) -> tuple[str, ...]:
        """The numbers the file marks not determined by its fit (:func:`ident.modelfile.not_determined`),
        held fixed whatever their standard error, in file order.

        Examples
        --------
        >>> from ident.modelfile import model_from_dict, model_to_dict
        >>> from ident.models import GMS
        >>> mf = model_from_dict(model_to_dict(GMS(), stderr={"C": 5.1e44, "k": [1e3] * 4}))
        >>> PlantUncertainty(mf, parameter_uncertainty(mf)).not_determined
        ('C',)
        """
        return not_determined(self.model_file, self.source)

    def split(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """The numbers that vary (a standard error, determined by the fit) and those held fixed (none, or
        not determined: :attr:`not_determined`), in file order.

        Examples
        --------
        >>> from ident.modelfile import model_from_dict, model_to_dict
        >>> from ident.models import Stribeck
        >>> mf = model_from_dict(model_to_dict(Stribeck(), stderr={"F_c": 0.1}))
        >>> PlantUncertainty(mf, parameter_uncertainty(mf), 0.01).split()
        (('F_c', 'mass'), ('F_s', 'v_s', 'delta', 'sigma_2'))
        """
        model = self.model_file.model
        assert model is not None  # load_model_file refuses plant-only files
        skip = (*DERIVED.get(self.model_file.name, ()), *STRUCTURE)
        candidates = [n for key, value in model.parameters().items() if key not in skip
                      for n in element_names(key, value)]
        u, vague = self.uncertainty, set(self.not_determined)
        varied = [n for n in candidates if n in u.names and math.isfinite(u.stderr[u.names.index(n)])
                  and n not in vague]
        fixed = [n for n in candidates if n not in varied]
        (varied if self.mass_stderr is not None else fixed).append("mass")
        return tuple(varied), tuple(fixed)

    @property
    def conditional(self) -> str:
        """The file's own words where its standard errors are conditional on a parameter held at a bound
        (its ``fit`` section's "conditional on ..." clauses), or "": the drawn spread then leaves out
        that parameter's own uncertainty.

        Examples
        --------
        >>> from ident.modelfile import model_from_dict, model_to_dict
        >>> from ident.models import Stribeck
        >>> mf = model_from_dict({**model_to_dict(Stribeck(), stderr={"F_c": 0.1}),
        ...                       "fit": {"uncertainty": "s^2 (J^T J)^-1; conditional on sigma_2 = 0 (at its bound)"}})
        >>> PlantUncertainty(mf, parameter_uncertainty(mf)).conditional
        'conditional on sigma_2 = 0 (at its bound)'
        """
        return "; ".join(conditional_clauses(self.model_file.fit))


def plant_uncertainty(model: str | os.PathLike, plant_params: str | os.PathLike | None = None,
                      plant_model: str | os.PathLike | None = None) -> PlantUncertainty:
    """The uncertainty of a validation's true plant, read from the files it was built from.

    The friction comes from ``plant_model`` when given, else from ``model``; the mass'
    standard error from the file its value came from (as the scenario builder takes it:
    ``plant_model``'s own mass, else the plant file when it exists, else the model file).

    Raises
    ------
    InputError
        A bad file, or a file in which no parameter has a standard error (nothing to vary).
    """
    friction_path = plant_model if plant_model is not None else model
    mf = load_model_file(friction_path, "plant model" if plant_model is not None else "model")
    u = parameter_uncertainty(mf, str(friction_path))
    plant_path = Path(plant_params) if plant_params is not None else DEFAULT_PLANT
    mass_file, mass_source = mf, str(friction_path)
    if not (plant_model is not None and mf.plant_value("mass") is not None) and plant_path.exists():
        mass_file, mass_source = read_model(plant_path), str(plant_path)
    err = mass_file.stderr.get("mass") if mass_file.plant_value("mass") is not None else None
    valid = isinstance(err, (int, float)) and not isinstance(err, bool) and math.isfinite(err) and err >= 0
    if err is not None and not valid:
        # as a friction parameter's: a standard error that is not one is refused, not read as "fixed"
        raise InputError(f"{mass_source}: the mass' standard error {err!r} is not a finite number >= 0")
    mass_stderr = float(err) if valid and err is not None else None
    found = PlantUncertainty(mf, u, mass_stderr, str(friction_path), mass_source)
    if not found.split()[0]:
        vague = found.not_determined
        its = "its" if len(vague) == 1 else "their"
        marked = f" ({', '.join(vague)}: not determined by {its} fit, held fixed)" if vague else ""
        raise InputError(f"{friction_path}: no parameter has a standard error{marked} (nor the mass); a Monte Carlo "
                         "draw has nothing to vary")
    return found


@dataclass(frozen=True)
class PlantDraws:
    """Accepted plant draws.

    Attributes
    ----------
    plants : tuple of AxisPlant
        One true plant per accepted draw.
    names : tuple of str
        The numbers drawn (:func:`ident.modelfile.element_names`; ``mass`` for the mass).
    samples : ndarray
        Accepted draws, shape ``(n, len(names))``, in the parameters' units.
    nominal : ndarray
        The nominal values of ``names``.
    covariance : ndarray
        The covariance drawn from, in squared units.
    fixed : tuple of str
        Numbers held fixed (no standard error, or not determined).
    rejected : int
        Physically invalid draws thrown away.
    seed : int
        Seed of the draw.
    """

    plants: tuple[AxisPlant, ...]
    names: tuple[str, ...]
    samples: NDArray[np.float64] = field(repr=False)
    nominal: NDArray[np.float64] = field(repr=False)
    covariance: NDArray[np.float64] = field(repr=False)
    fixed: tuple[str, ...] = ()
    rejected: int = 0
    seed: int = 0
    conditional: str = ""
    """:attr:`PlantUncertainty.conditional` of the file drawn from ("": none)."""
    not_determined: tuple[str, ...] = ()
    """The numbers of ``fixed`` held because the file marks them not determined by its fit."""

    @property
    def n(self) -> int:
        """Accepted plants."""
        return len(self.plants)


def _plant_of(draw: dict[str, float], source: PlantUncertainty, plant: AxisPlant,
              why: list[str] | None = None) -> AxisPlant | None:
    """The plant of one draw, or None when it is physically invalid (the model's own reason, where it
    refused the values, appended to ``why``)."""
    mf = source.model_file
    model = mf.model
    assert model is not None
    values = {key: (list(v) if isinstance(v, (list, tuple)) else v) for key, v in model.parameters().items()}
    changed = False
    for key, value in values.items():
        for i, name in enumerate(element_names(key, value)):
            if name in draw and draw[name] != (value[i] if isinstance(value, list) else value):
                changed = True
                if isinstance(value, list):
                    value[i] = draw[name]
                else:
                    values[key] = draw[name]
    mass = draw.get("mass", plant.mass)
    if not changed:
        friction = plant.friction
    else:
        for low, high in (("F_c", "F_s"), ("F_c_pos", "F_s_pos"), ("F_c_neg", "F_s_neg")):
            nominal = model.parameters()
            if low in values and high in values and nominal[high] >= nominal[low] and values[high] < values[low]:
                return None
        # The reference level of W_i = alpha_i F_s: F_s, or the positive side's on a direction-dependent map.
        level: Any = next((values[key] for key in ("F_s", "F_s_pos") if isinstance(values.get(key), (int, float))),
                          None)
        if mf.name == "gms" and level is not None:
            alpha = np.asarray(values["alpha"], dtype=float)
            if np.any(alpha <= 0):
                return None
            if abs(alpha.sum() - 1.0) > 1e-12:
                alpha = alpha / alpha.sum()
            values["alpha"] = alpha.tolist()
            values["W"] = (alpha * float(level)).tolist()
        try:
            friction = model_from_parameters(mf.name, values)
        except (TypeError, ValueError) as exc:
            if why is not None:
                why.append(str(exc))
            return None
    if not mass > 0:
        return None
    try:
        return replace(plant, mass=float(mass), friction=friction)
    except ValueError:
        return None


def _invalid_names(draw: dict[str, float], nominal: dict[str, float], specs: Sequence[Any] = ()) -> list[str]:
    """The drawn numbers that make a draw invalid: a sign a positive nominal does not have, a value out
    of its parameter's range (``specs``: the model's parameter table first, then every model's) where
    the nominal is in it, and ``F_s`` below ``F_c`` (either side) where the nominal has it above (those
    of the two drawn). ``nominal`` holds every number of the model (drawn or not).

    Examples
    --------
    >>> nominal = {"k_1": 1e3, "C": 9.0, "F_c": 20.0, "F_s": 25.0}
    >>> _invalid_names({"k_1": -5.0, "C": 10.0, "F_c": 21.0, "F_s": 20.0}, nominal)
    ['k_1', 'F_c', 'F_s']
    >>> _invalid_names({"C": 3e9}, nominal)  # GMS C: 1e-3 to 1e9 N/s
    ['C']
    """
    def out_of_range(name: str, value: float) -> bool:
        # The row of the number itself (sigma_2, F_c_pos), else of its list parameter (k_3: k).
        for key in dict.fromkeys((name, re.sub(r"_\d+$", "", name))):
            for table in (tuple(specs), ALL_SPECS):
                try:
                    spec = spec_by_name(table, key)
                except KeyError:
                    continue
                low, high = spec.lower, spec.upper
                return low <= nominal.get(name, low) <= high and not low <= value <= high
        return False

    names = [name for name, value in draw.items()
             if (nominal.get(name, 0.0) > 0 and not value > 0) or out_of_range(name, value)]
    for low, high in (("F_c", "F_s"), ("F_c_pos", "F_s_pos"), ("F_c_neg", "F_s_neg")):
        if (low in draw or high in draw) and low in nominal and high in nominal and nominal[high] >= nominal[low] \
                and draw.get(high, nominal[high]) < draw.get(low, nominal[low]):
            names += [name for name in (low, high) if name in draw]
    return names


def _blame(blamed: Counter[str], rejected: int, refused: int = 0, reason: str = "") -> str:
    """The end of the FitError of a hopeless draw: the numbers drawn invalid most often, with the
    rejected draws each made invalid, and the draws the model refused with every drawn number valid
    (``refused``; ``reason``: the model's first reason). Nothing when neither is known.

    Examples
    --------
    >>> from collections import Counter
    >>> print(_blame(Counter({"C": 110, "k_2": 3}), 210, 100, "the weights must sum to 1"))
    ... # doctest: +NORMALIZE_WHITESPACE
    ; the numbers drawn invalid most often (out of their range, or F_s below F_c) were C (in 110 of the 210
    rejected draws) and k_2 (in 3): a relative standard error near or above 100 % gives such draws; the model
    refused 100 of the 210 rejected draws with every drawn number in its range (the weights must sum to 1)
    >>> print(_blame(Counter({"F_c": 40}), 40))  # doctest: +NORMALIZE_WHITESPACE
    ; the number drawn invalid most often (out of its range, or F_s below F_c) was F_c (in 40 of the 40 rejected
    draws): a relative standard error near or above 100 % gives such draws
    """
    out = ""
    if blamed:
        (first, count), *rest = blamed.most_common(5)
        items = [f"{first} (in {count} of the {rejected} rejected draws)", *(f"{n} (in {c})" for n, c in rest)]
        names = items[0] if not rest else f"{', '.join(items[:-1])} and {items[-1]}"
        what = "numbers" if rest else "number"
        out = (f"; the {what} drawn invalid most often (out of {'their' if rest else 'its'} range, or F_s below F_c) "
               f"{'were' if rest else 'was'} {names}: a relative standard error near or above 100 % gives such draws")
    if refused:
        out += (f"; the model refused {refused} of the {rejected} rejected draws with every drawn number in its range"
                + (f" ({reason})" if reason else ""))
    return out


def held_fixed(fixed: Sequence[str], vague: Sequence[str] = ()) -> str:
    """The "held fixed" words of a report: the numbers of ``fixed`` by why they are held (those of
    ``vague``: the file marks them not determined by its fit; the others have no standard error).

    Examples
    --------
    >>> print(held_fixed(["F_s", "C", "mass"], ["C"]))
    held fixed: C (not determined by its fit: the percentiles are conditional on its value), F_s, mass (no ...
    >>> print(held_fixed(["v_s", "delta"], ["v_s", "delta"]))
    held fixed: v_s, delta (not determined by their fit: the percentiles are conditional on their values)
    >>> held_fixed(["mass"]), held_fixed([])
    ('held fixed (no standard error): mass', 'held fixed (no standard error): none')
    """
    bare = [name for name in fixed if name not in vague]
    marked = [name for name in fixed if name in vague]
    if not marked:
        return f"held fixed (no standard error): {', '.join(bare) or 'none'}"
    its, value = ("its", "its value") if len(marked) == 1 else ("their", "their values")
    text = (f"held fixed: {', '.join(marked)} (not determined by {its} fit: the percentiles are conditional on "
            f"{value})")
    return text + (f", {', '.join(bare)} (no standard error)" if bare else "")


def draw_plants(source: PlantUncertainty, plant: AxisPlant, n: int, seed: int = 0) -> PlantDraws:
    """Draw ``n`` physically valid plants around ``plant`` (module docstring).

    Parameters
    ----------
    source : PlantUncertainty
        The file the plant's friction came from, with its standard errors and correlations.
    plant : AxisPlant
        The nominal true plant (its damping and force limit are kept).
    n : int
        Plants to accept.
    seed : int
        Seed of the draw.

    Returns
    -------
    PlantDraws

    Raises
    ------
    FitError
        When fewer than one draw in :data:`MAX_DRAWS_PER_PLANT` is physically valid.

    Examples
    --------
    >>> from ident.modelfile import model_from_dict, model_to_dict
    >>> from ident.models import GMS
    >>> mf = model_from_dict(model_to_dict(GMS(), stderr={"C": 100.0}))
    >>> draws = draw_plants(PlantUncertainty(mf, parameter_uncertainty(mf)), AxisPlant(), 50, seed=1)
    >>> draws.n, draws.names, 70.0 < float(draws.samples.std()) < 130.0
    (50, ('C',), True)
    """
    n = check_count(n, "n")
    varied, fixed = source.split()
    u = source.uncertainty
    friction_names = [v for v in varied if v != "mass"]
    cov = np.zeros((len(varied), len(varied)))
    k = len(friction_names)
    cov[:k, :k] = u.covariance(friction_names)
    nominal = np.array([u.values[u.names.index(v)] for v in friction_names] + ([plant.mass] if k < len(varied)
                                                                                  else []))
    if k < len(varied):
        cov[k, k] = float(source.mass_stderr or 0.0) ** 2
    w, V = np.linalg.eigh(0.5 * (cov + cov.T))
    L = V * np.sqrt(np.clip(w, 0.0, None))
    rng = np.random.default_rng(seed)
    plants: list[AxisPlant] = []
    samples: list[NDArray[np.float64]] = []
    rejected = refused = 0
    blamed: Counter[str] = Counter()
    reasons: list[str] = []  # the model's own words where it refused a draw with every number in range
    specs = tuple(getattr(source.model_file.model, "PARAMETERS", ()))
    every = {**{name: float(v) for key, value in source.model_file.values.items()
                for name, v in zip(element_names(key, value), value if isinstance(value, (list, tuple)) else [value])
                if isinstance(v, (int, float))},
             **dict(zip(varied, (float(v) for v in nominal)))}
    while len(plants) < n:
        if rejected > MAX_DRAWS_PER_PLANT * n:
            files = source.source if source.mass_source in ("", source.source) or "mass" not in varied \
                else f"{source.source} and the mass' of {source.mass_source}"
            raise FitError(f"only {len(plants)} of {len(plants) + rejected} plant draws were physically valid; "
                           f"the standard errors of {files} are too large for a Monte Carlo draw"
                           + _blame(blamed, rejected, refused, reasons[0] if reasons else ""))
        batch = nominal + rng.standard_normal((n - len(plants), len(varied))) @ L.T
        for row in batch:
            draw = dict(zip(varied, (float(v) for v in row)))
            why: list[str] = []
            p = _plant_of(draw, source, plant, why)
            if p is None:
                rejected += 1
                named = _invalid_names(draw, every, specs)
                blamed.update(named)
                if not named:
                    refused += 1
                    reasons += why[:1] if not reasons else []
            else:
                plants.append(p)
                samples.append(row)
    vague = set(source.not_determined)
    return PlantDraws(tuple(plants), varied, np.array(samples).reshape(n, len(varied)), nominal, cov, fixed,
                      rejected, int(seed), source.conditional, tuple(name for name in fixed if name in vague))


@dataclass(frozen=True)
class MonteCarloResult:
    """The runs' metrics over the drawn plants.

    Attributes
    ----------
    values : dict
        Run label -> metric name (:data:`METRICS`) -> one value per plant (nan where the loop diverged).
    n : int
        Accepted plants.
    rejected : int
        Physically invalid draws.
    varied, fixed : tuple of str
        Numbers drawn and numbers held fixed.
    seed : int
        Seed of the draw.
    axis : {"linear", "rotary"}
        Axis kind: the units of the report, the figure and the ``units`` of the block.
    conditional : str
        Where the drawn standard errors are conditional on a parameter held at a bound
        (:attr:`PlantUncertainty.conditional`; "": none): the spread is then a lower bound.
    not_determined : tuple of str
        The numbers of ``fixed`` held because the file marks them not determined by its fit.
    """

    values: dict[str, dict[str, NDArray[np.float64]]]
    n: int
    rejected: int
    varied: tuple[str, ...] = ()
    fixed: tuple[str, ...] = ()
    seed: int = 0
    axis: str = "linear"
    conditional: str = ""
    not_determined: tuple[str, ...] = ()

    def block(self, label: str) -> dict[str, Any]:
        """The ``monte_carlo`` block of one run label of ``metrics.json`` (SI units of the axis kind).

        ``n`` accepted plants, ``rejected`` draws, ``diverged`` plants (left out of the
        percentiles), and ``p50``, ``p95``, ``max`` of each metric of :data:`METRICS`.
        """
        out: dict[str, Any] = {"n": self.n, "rejected": self.rejected, "seed": self.seed}
        diverged = 0
        for name in METRICS:
            v = self.values[label][name]
            ok = v[np.isfinite(v)]
            diverged = max(diverged, int(len(v) - len(ok)))
            out[name] = {"p50": float(np.percentile(ok, 50)), "p95": float(np.percentile(ok, 95)),
                         "max": float(ok.max())}
        out["diverged"] = diverged
        out["varied"] = list(self.varied)
        out["fixed"] = list(self.fixed)
        if self.not_determined:
            out["not_determined"] = list(self.not_determined)
        out["units"] = {name: render_unit(unit, self.axis) for name, unit in METRICS.items()}
        if self.conditional:
            out["conditional"] = self.conditional
        return out

    def to_dict(self) -> dict[str, Any]:
        """``{label: block}`` for every run (see :meth:`block`)."""
        return {label: self.block(label) for label in self.values}

    def report(self) -> str:
        """One line on the draw, then p50 / p95 / max of glitch [um], RMS error [um], chattering [N] per run
        (urad and N m on a rotary axis)."""
        um, n = (f"[{render_unit(u, self.axis)}]" for u in ("um", "N"))
        lines = [f"monte carlo: {self.n} plants ({self.rejected} draws rejected as physically invalid, seed "
                 f"{self.seed}); varied: {', '.join(self.varied)}; {held_fixed(self.fixed, self.not_determined)}; "
                 "not drawn: the plant's damping and force limit",
                 f"{'run':<16}{'glitch p50':>11}{'p95':>8}{'max':>8}{'rms p50':>9}{'p95':>8}"
                 f"{'chat p50':>10}{'p95':>8}{'max':>8}",
                 f"{'':<16}{um:>11}{um:>8}{um:>8}{um:>9}{um:>8}{n:>10}{n:>8}{n:>8}"]
        if self.conditional:
            lines.insert(1, f"note: the model file's standard errors are {self.conditional} (held in its fit), so "
                            "the spread below leaves out the held parameters' own uncertainty: a lower bound")
        for label in self.values:
            b = self.block(label)
            g, r, c = b["glitch_mean"], b["rms_error"], b["chattering"]
            lines.append(f"{label:<16}{g['p50'] * 1e6:>11.3f}{g['p95'] * 1e6:>8.3f}{g['max'] * 1e6:>8.3f}"
                         f"{r['p50'] * 1e6:>9.3f}{r['p95'] * 1e6:>8.3f}{c['p50']:>10.3f}{c['p95']:>8.3f}"
                         f"{c['max']:>8.3f}" + (f"  ({b['diverged']} diverged)" if b["diverged"] else ""))
        return "\n".join(lines)

    def plot(self, ax: Any = None) -> Any:
        """Distributions over the plants.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw the mean glitch of every run relative to its median [%] (one box per run)
            into these axes. Without it, a new figure: one row per run, one histogram per
            metric of :data:`METRICS`, with its p50 (solid) and p95 (dashed)
            (:func:`~ident.validation.plots.plot_monte_carlo`).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ident.validation.plots import plot_monte_carlo

        return plot_monte_carlo(self, ax)


def plants_per_batch(samples: int, n: int) -> int:
    """Plants per batch: as many as an eighth of :func:`~ident.validation.build.memory_bound` holds (1 to 32).

    Examples
    --------
    >>> plants_per_batch(10_000, 200), plants_per_batch(10_000, 5)
    (32, 5)
    """
    per_plant = max(1, estimate_memory(samples, 1))
    return int(max(1, min(MAX_PLANTS_PER_BATCH, n, memory_bound() // (8 * per_plant))))


def metric_values(metrics: Sequence[RunMetrics | Sequence[float]]) -> dict[str, NDArray[np.float64]]:
    """:data:`METRICS` of each run as arrays (nan where a value is not finite).

    Each run is a :class:`~ident.validation.metrics.RunMetrics` or the values of
    :data:`METRICS` in order (what :class:`PlantMetrics` returns).
    """
    rows = [[float(getattr(m, name)) for name in METRICS] if isinstance(m, RunMetrics) else [float(v) for v in m]
            for m in metrics]
    table = np.array(rows, dtype=float).reshape(len(rows), len(METRICS))
    return {name: table[:, i].copy() for i, name in enumerate(METRICS)}


@dataclass(frozen=True)
class PlantMetrics:
    """The ``reduce`` of plants' two axes: :data:`METRICS` of each plant's run, computed in the worker.

    ``simulate_batch(..., reduce=PlantMetrics(scenario), reduce_over=2 * k)`` returns, for each
    ``k`` plants (their x and y responses in turn), a tuple of ``k`` tuples of these few numbers
    instead of the responses (16 arrays of the record's length each), so the metrics run on
    every worker, beside the simulation, and nothing large travels back. The forces of the ``k``
    plants are filtered in one call (the compiled filter steps their forces as the lanes of vectors:
    the eight of four plants as one with AVX-512F, as two of four with AVX2; without a compiler,
    each plant's apart).
    The numbers are those of :func:`~ident.validation.scenario.evaluate`.
    """

    scenario: Scenario
    signals: tuple[str, ...] = ("position", "motor_force")
    """The responses' signals :func:`~ident.validation.scenario.evaluate` reads (the runs keep only these)."""
    work: Workspaces | None = field(default=None, compare=False, repr=False)
    """Memory the chattering filter reuses from plant to plant (lent to one call at a time)."""
    chunked: bool = field(default=False, init=False, compare=False, repr=False)
    """Whether the evaluation window is a slice (evaluate's own condition for its chunked figures)."""

    def __post_init__(self) -> None:
        ref = self.scenario.reference
        object.__setattr__(self, "chunked", is_sorted(ref.t) and all(tr >= ref.evaluate_from for tr in ref.reversals))

    def __call__(self, *responses: ClosedLoopResponse) -> tuple[tuple[float, ...], ...]:
        if len(responses) % 2:
            raise ValueError(f"PlantMetrics takes the x and y responses of each plant, not {len(responses)} responses")
        scenario, ref = self.scenario, self.scenario.reference
        pairs = list(zip(responses[::2], responses[1::2]))
        if not self.chunked:
            return tuple(tuple(float(getattr(m, name)) for name in METRICS)
                         for m in (evaluate(scenario, rx, ry) for rx, ry in pairs))
        # The evaluation window is a slice (evaluate's own condition for its chunked figures): the
        # three numbers alone, the same bits, without the figures the Monte Carlo does not keep.
        start = int(np.searchsorted(ref.t, ref.evaluate_from))
        window = scenario.glitch_window or 0.05 * (ref.t[-1] - ref.evaluate_from)
        forces = [r.motor_force[start:] for r in responses]
        # The compiled filter computes each row's own numbers in any company; in blocks (no compiler)
        # a row's last bits may depend on the rows beside it: there each plant's two forces alone.
        step = len(forces) if compiled_recursion() is not None else 2
        with nullcontext() if self.work is None else self.work.lend() as work:
            indices = np.concatenate([chattering_indices(forces[i:i + step], scenario.sample_time, parallel=False,
                                                         work=work) for i in range(0, len(forces), step)])
            found = [spread_figures(ref.t, start, (rx.reference, ry.reference), (rx.position, ry.position),
                                    (rx.motor_force, ry.motor_force), ref.radius if ref.kind == "circle" else None,
                                    ref.reversals, window, scenario.sample_time, work, indices[2 * i:2 * i + 2])
                     for i, (rx, ry) in enumerate(pairs)]
        return tuple(tuple(float(getattr(f, name)) for name in METRICS) for f in found)


def run_monte_carlo(
    scenario: Scenario,
    specs: Sequence[RunSpec],
    draws: PlantDraws,
    executor: Executor | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    plants_per_task: int = PLANTS_PER_TASK,
) -> MonteCarloResult:
    """Run every controller on every drawn plant (the design model stays the scenario's).

    The plants of every run go out together, ``plants_per_task`` per task, on one executor
    (a batch's worth of tasks in flight), so the workers stay busy to the last task: no group
    of plants waits for its slowest one. The plant runs of runs whose loops share a structure
    (:func:`~ident.simulation.batch.structure_key`: pid; smc-pseudo with and without
    feedforward) fill the tasks together, so that every task but the last of a structure holds
    whole groups of runs of one structure that step as the lanes of one vector loop (eights where
    the kernel has 512-bit lanes, else quads: :func:`~ident.simulation.batch.default_interleave`).

    Parameters
    ----------
    scenario : Scenario
        The nominal scenario (reference, design model, sampling, noise).
    specs : sequence of RunSpec
        The runs.
    draws : PlantDraws
        The plants (:func:`draw_plants`).
    executor : concurrent.futures.Executor, optional
        Where the tasks run (any executor, e.g. ``distributed.Client(...).get_executor()``);
        default: a pool of ``os.cpu_count()`` workers for this call, threads for the compiled
        kernel (it releases the GIL), processes for the Python backend.
    progress : callable, optional
        ``progress(done, total, label)`` after each task (``done`` counts plant runs over
        every label; ``label`` is the run of the task's last plant run).
    plants_per_task : int
        Plant runs simulated in one task (their sample buffers serve the next ones), at most
        :func:`plants_per_batch` of the record, rounded up so that the runs of each axis (one
        reference) fill whole groups of vector lanes (8 plants where the kernel has 512-bit lanes,
        else 4).

    Returns
    -------
    MonteCarloResult

    Raises
    ------
    InputError
        A ``plants_per_task`` that is not an int >= 1.
    FitError
        When a run's closed loop diverges on every plant.
    """
    if isinstance(plants_per_task, bool) or not isinstance(plants_per_task, (int, np.integer)) or plants_per_task < 1:
        raise InputError(f"The 'plants_per_task' parameter must be an int >= 1. Got {plants_per_task!r} instead.")
    per_task = min(int(plants_per_task), plants_per_batch(len(scenario.reference.t), draws.n))
    # The filter's memory and the compiled loop's sample buffers serve task after task (fresh memory
    # costs a page fault a page): lent to one task at a time in threads; a process' copy starts empty.
    reduce, buffers = PlantMetrics(scenario, work=Workspaces()), SampleBuffers()
    noise = encoder_noise(scenario)  # drawn once: the same numbers for every run and plant
    # Units (run, plant, the plant's axes of that run), by the structure of their runs: the units of
    # every run whose loops share a structure (pid; smc-pseudo with and without feedforward) go out
    # together, so that every task holds whole lane groups of runs of one structure (vector lanes) and
    # only the last task of a structure may hold fewer.
    by_structure: dict[tuple[Any, ...], list[tuple[int, int, list[ClosedLoopRun]]]] = {}
    for s, spec in enumerate(specs):
        nominal = axis_runs(scenario, spec, noise)
        for p, plant in enumerate(draws.plants):
            runs = [replace(run, plant=plant, signals=reduce.signals) for run in nominal]
            by_structure.setdefault(tuple(structure_key(run) for run in runs), []).append((s, p, runs))
    tasks: list[tuple[list[tuple[int, int]], list[ClosedLoopRun], int]] = []
    # The runs a task's compiled loops take at once (simulate_batch's default there): eights where the
    # kernel has 512-bit lanes; a worker without them takes an eight as two quads (the same numbers).
    lanes = default_interleave(native.load())
    # Plants a task: a multiple of the widest vector lanes, whose plants' runs of one axis (one
    # reference) fill them (simulate_batch groups the runs of one structure by reference).
    step = lanes * -(-per_task // lanes)
    for key, units in by_structure.items():
        tasks += [([(s, p) for s, p, _ in units[i:i + step]], [run for *_, runs in units[i:i + step] for run in runs],
                   len(key)) for i in range(0, len(units), step)]
    # Tasks in flight at most: a batch's worth (plants_per_batch: what a cluster's executor holds
    # serialised stays bounded), and enough to keep every worker busy.
    in_flight = max(2 * (os.cpu_count() or 1), -(-plants_per_batch(len(scenario.reference.t), draws.n) // step))
    pool = executor if executor is not None else default_pool()
    found: list[list[Sequence[float]]] = [[] for _ in tasks]
    running: dict[Future, int] = {}
    total, done = draws.n * len(specs), 0
    labels = [specs[units[-1][0]].label for units, _, _ in tasks]
    try:
        for k, (_, runs, axes) in enumerate(tasks):
            if len(running) >= in_flight:
                done += _collect(running, found, labels, done, total, progress)
            # One chunk a call: simulate_batch runs it in the worker's own thread, each lane group of runs
            # in one compiled loop, then the metrics of its plants (their forces filtered together);
            # only the three numbers of each plant come back.
            together = axes * math.gcd(len(runs) // axes, FILTER_PLANTS)
            running[pool.submit(simulate_batch, runs, reduce=reduce, reduce_over=together, chunk_size=len(runs),
                                buffers=buffers)] = k
        while running:
            done += _collect(running, found, labels, done, total, progress)
    finally:
        for future in running:
            future.cancel()
        if executor is None:
            pool.shutdown()
    per_plant: list[list[Sequence[float]]] = [[() for _ in draws.plants] for _ in specs]
    for (members, _, _), got in zip(tasks, found):
        for (s, p), m in zip(members, got):
            per_plant[s][p] = m
    values: dict[str, dict[str, NDArray[np.float64]]] = {}
    for s, spec in enumerate(specs):
        table = metric_values(per_plant[s])
        for name, v in table.items():
            if not np.isfinite(v).any():
                raise FitError(f"the closed loop of run {spec.label!r} diverged on every drawn plant ({name}); "
                               "lower the gains or the standard errors")
        values[spec.label] = table
    return MonteCarloResult(values, draws.n, draws.rejected, draws.names, draws.fixed, draws.seed, scenario.axis,
                            draws.conditional, draws.not_determined)


def _collect(running: dict[Future, int], found: list[list[Sequence[float]]], labels: Sequence[str],
             done: int, total: int, progress: Callable[[int, int, str], None] | None) -> int:
    """Wait for the next finished tasks of ``running``, store their results; the plant runs they held."""
    finished, _ = wait(running, return_when=FIRST_COMPLETED)
    count = 0
    for future in finished:
        k = running.pop(future)
        found[k] = [plant for group in future.result() for plant in group]  # PlantMetrics: plants of a group
        count += len(found[k])
        if progress:
            progress(done + count, total, labels[k])
    return count

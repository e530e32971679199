"""Model files: versioned JSON of parameter values (never pickle).

    {"format": "ident-model", "version": 1, "model": "gms",
     "parameters": {"F_c": {"value": 20.0, "stderr": 0.02, "unit": "N", "description": "..."}, ...},
     "fit": {"rmse": ..., "n_samples": ..., "source": "...", "warnings": [...]}}

The ``model`` names are those of the model registry (:mod:`ident.models.registry`)
plus ``plant``; each model's parameters are its ``parameters()`` (every one required
when read back, an unknown name refused). Static files carry the Stribeck or
Coulomb-viscous parameters (``_pos``/``_neg`` suffixes for direction-dependent fits) and
optionally ``mass`` and ``offset``; GMS files carry ``k``, ``alpha``, ``W`` (lists), ``C``
and the static parameters; plant files ``mass`` and ``damping``. Truth files of
generated data are GMS files that also carry the plant parameters.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError
from ident.fileio import atomic_write_text
from ident.models import FrictionModel
from ident.models.parameters import ParameterSpec, spec_by_name, stderr_exceeds_value
from ident.models.plant import PLANT_PARAMETERS
from ident.models.registry import REGISTRY, model_from_parameters, model_names, parameter_specs
from ident.units import AXIS_KINDS, check_axis, spelt_as, stated_unit

FORMAT = "ident-model"
VERSION = 1
MODEL_NAMES = (*model_names(), "plant")

OFFSET_PARAMETER = ParameterSpec(
    "offset", "N", -math.inf, math.inf, 0.0, "constant force offset: F_motor = mass a + F_ss(v) + offset",
    "constant torque offset: tau_motor = inertia (angular acceleration) + F_ss(v) + offset"
)
PLANT_SPECS: tuple[ParameterSpec, ...] = PLANT_PARAMETERS + (OFFSET_PARAMETER,)
"""Plant values a model file may carry beside the friction model's parameters."""
ALL_SPECS: tuple[ParameterSpec, ...] = parameter_specs() + PLANT_SPECS


def describe(name: str) -> ParameterSpec:
    """Parameter-table row of any model-file parameter (direction suffixes allowed).

    Examples
    --------
    >>> describe("sigma_2_neg").unit
    'N s/m'
    """
    return spec_by_name(ALL_SPECS, name)


def _entry(name: str, value: Any, stderr: Any = None, axis: str = "linear",
           own: Sequence[ParameterSpec] = ()) -> dict[str, Any]:
    """A parameter's entry; its unit and meaning from the model's ``own`` table first (a name such as
    ``k`` means another thing in another model), else from every model's."""
    try:
        try:
            spec = spec_by_name(tuple(own), name)
        except KeyError:
            spec = describe(name)
        unit, description = spec.unit_for(axis), spec.description_for(axis)
    except KeyError:
        unit, description = "", ""
    return {"value": value, "stderr": stderr, "unit": unit, "description": description}


def model_to_dict(
    model: FrictionModel | None,
    plant: dict[str, float] | None = None,
    stderr: dict[str, Any] | None = None,
    fit: dict[str, Any] | None = None,
    extra: dict[str, Any] | None = None,
    name: str | None = None,
    axis: str = "linear",
) -> dict[str, Any]:
    """The model-file dictionary of a friction model and/or plant parameters.

    Parameters
    ----------
    model : FrictionModel or None
        Friction model (None for a plant-only file).
    plant : dict, optional
        ``mass`` [kg], ``damping`` [N s/m], ``offset`` [N] and the like.
    stderr : dict, optional
        Standard errors by parameter name (None where unavailable).
    fit : dict, optional
        Fit summary (``rmse``, ``n_samples``, ``source``, ``warnings``...).
    extra : dict, optional
        Further top-level sections (e.g. ``generator`` settings of a truth file).
    name : str, optional
        Model name; default from the model (``plant`` without one).
    axis : {"linear", "rotary"}
        Axis kind (:mod:`ident.units`): a rotary axis' file carries ``"axis_kind": "rotary"`` and
        its parameters' units in rad, N m, kg m^2; a linear axis' file has no ``axis`` key.

    Examples
    --------
    >>> from ident.models import CoulombViscous
    >>> d = model_to_dict(CoulombViscous(20.0, 200.0), plant={"mass": 95.0})
    >>> d["model"], d["parameters"]["F_c"]["unit"], d["parameters"]["mass"]["value"]
    ('coulomb-viscous', 'N', 95.0)
    >>> d = model_to_dict(CoulombViscous(2.0, 0.5), plant={"mass": 0.01}, axis="rotary")
    >>> d["axis_kind"], d["parameters"]["sigma_2"]["unit"], d["parameters"]["mass"]["unit"]
    ('rotary', 'N m s/rad', 'kg m^2')
    """
    check_axis(axis)
    stderr = stderr or {}
    values: dict[str, Any] = {}
    if model is not None:
        values.update(model.parameters())
    values.update(plant or {})
    out: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "model": name or (model.MODEL if model is not None else "plant"),
        "parameters": {key: _entry(key, value, stderr.get(key), axis, getattr(model, "PARAMETERS", ()))
                       for key, value in values.items()},
        "fit": dict(fit or {}),
    }
    if axis != "linear":
        out["axis_kind"] = axis
    out.update(extra or {})
    return out


def document_on_axis(document: dict[str, Any], axis: str) -> dict[str, Any]:
    """A copy of a linear axis' model-file document with its units named for ``axis``.

    The values stay; each parameter's unit is that of its table row on the axis kind
    (:func:`ident.units.render_unit`), and so is its description where it is the row's own
    (:meth:`~ident.models.parameters.ParameterSpec.description_for`: "moment of inertia of the
    joint" for a mass; a note of the document's own stays). A rotary document carries
    ``"axis_kind": "rotary"``. The input is not modified.

    Examples
    --------
    >>> from ident.models import Stribeck
    >>> doc = document_on_axis(model_to_dict(Stribeck(), plant={"mass": 2.0}), "rotary")
    >>> doc["axis_kind"], doc["parameters"]["v_s"]["unit"], model_to_dict(Stribeck())["parameters"]["v_s"]["unit"]
    ('rotary', 'rad/s', 'm/s')
    >>> doc["parameters"]["mass"]["description"], document_on_axis(doc, "linear")["parameters"]["mass"]["description"]
    ('moment of inertia of the joint', 'moving mass of the axis')
    """
    check_axis(axis)
    out = dict(document)
    model = document.get("model")
    own = tuple(getattr(REGISTRY.get(model), "PARAMETERS", ())) if isinstance(model, str) else ()

    def on_axis(key: str, entry: dict[str, Any]) -> dict[str, Any]:
        named = _entry(key, None, None, axis, own)
        moved = dict(entry, unit=named["unit"] or entry.get("unit", ""))
        try:
            try:
                spec = spec_by_name(own, key)
            except KeyError:
                spec = describe(key)
        except KeyError:
            return moved
        if entry.get("description") in (spec.description, spec.rotary or spec.description):
            moved["description"] = spec.description_for(axis)
        return moved

    out["parameters"] = {key: on_axis(key, entry) for key, entry in document.get("parameters", {}).items()}
    if axis != "linear":
        out["axis_kind"] = axis
    else:
        out.pop("axis_kind", None)
    return out


def write_model(path: str | os.PathLike, document: dict[str, Any]) -> None:
    """Write a model-file dictionary as JSON, atomically."""
    atomic_write_text(path, json.dumps(document, indent=2, allow_nan=False) + "\n")


@dataclass(frozen=True)
class ModelFile:
    """A model file as read back.

    Attributes
    ----------
    model : FrictionModel or None
        The friction model (None for plant files).
    values : dict
        Every parameter value by name.
    stderr : dict
        Standard errors by name (None where the file has none).
    fit : dict
        The fit section.
    document : dict
        The whole JSON document.
    """

    name: str
    model: FrictionModel | None
    values: dict[str, Any]
    stderr: dict[str, Any] = field(default_factory=dict)
    fit: dict[str, Any] = field(default_factory=dict)
    document: dict[str, Any] = field(default_factory=dict)

    @property
    def axis(self) -> str:
        """Axis kind of the file: ``rotary`` when it says so (``"axis_kind": "rotary"``), else ``linear``."""
        return str(self.document.get("axis_kind", "linear"))

    def plant_value(self, name: str) -> float | None:
        """``mass``, ``damping``, ``offset``... if the file carries it."""
        value = self.values.get(name)
        return None if value is None else float(value)

    def unsimulated_sections(self) -> tuple[str, ...]:
        """The sections of the file (:data:`PLANT_SECTIONS`) that describe the axis but are not
        simulated when its friction model is a plant.

        Examples
        --------
        >>> ModelFile("stribeck", None, {}, document={"presliding": {}, "drift": {}}).unsimulated_sections()
        ('presliding', 'drift')
        """
        return tuple(name for name in PLANT_SECTIONS if name in self.document)


PLANT_SECTIONS: dict[str, str] = {"presliding": "its pre-sliding elements", "position_force": "its position force",
                                  "drive": "its drive's lag and delay", "drift": "its drift force"}
"""Sections of a model or truth file (a realistic axis' truth file) that describe the axis beyond
its friction model, and what they hold; a simulated plant is the friction model, its mass and
damping only."""


def unsimulated_note(mf: ModelFile) -> str:
    """What of ``mf`` a plant made of its friction model leaves out, as a clause
    (:meth:`ModelFile.unsimulated_sections`; empty when nothing).

    Examples
    --------
    >>> unsimulated_note(ModelFile("stribeck", None, {}, document={"drift": {}}))
    "not simulated: its drift force (the file's drift sections): the plant is its stribeck model alone"
    """
    left = mf.unsimulated_sections()
    if not left:
        return ""
    return (f"not simulated: {', '.join(PLANT_SECTIONS[name] for name in left)} (the file's "
            f"{', '.join(left)} sections): the plant is its {mf.name} model alone")


def _finite(value: Any, name: str, where: str) -> None:
    """Refuse a non-finite number anywhere in a parameter value (NaN, inf, 1e999)."""
    items = value if isinstance(value, list) else [value]
    for item in items:
        if isinstance(item, float) and not math.isfinite(item):
            raise InputError(f"{where}: parameter {name!r} must be finite; got {item!r}")


def model_from_dict(document: dict[str, Any], where: str = "model file") -> ModelFile:
    """Rebuild the model of a model-file dictionary (see :func:`read_model`).

    Examples
    --------
    >>> from ident.models import GMS
    >>> doc = model_to_dict(GMS())
    >>> del doc["parameters"]["v_s"]
    >>> model_from_dict(doc, "gms.json")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: gms.json: The 'v_s' parameter of model 'gms' is missing.
    """
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise InputError(f"{where}: not an ident model file (expected \"format\": \"{FORMAT}\")")
    if document.get("version") != VERSION:
        raise InputError(
            f"{where}: model-file version {document.get('version')!r} is not supported (expected {VERSION})")
    axis = document.get("axis_kind", "linear")
    if not isinstance(axis, str) or axis not in AXIS_KINDS:
        raise InputError(f"{where}: unknown axis {axis!r}; expected one of {', '.join(AXIS_KINDS)}")
    name = document.get("model")
    if not isinstance(name, str) or name not in MODEL_NAMES:
        raise InputError(f"{where}: unknown model {name!r}; expected one of {', '.join(MODEL_NAMES)}")
    params = document.get("parameters")
    if not isinstance(params, dict):
        raise InputError(f"{where}: 'parameters' must be an object")
    fit = document.get("fit", {})
    if fit is None:
        fit = {}
    if not isinstance(fit, dict):
        raise InputError(f"{where}: 'fit' must be an object; got {type(fit).__name__}")
    try:
        values = {key: entry["value"] for key, entry in params.items()}
        stderr = {key: entry.get("stderr") for key, entry in params.items()}
    except (TypeError, KeyError, AttributeError):
        raise InputError(f"{where}: every parameter must be an object with a 'value'") from None
    for key, value in values.items():
        _finite(value, key, where)
    plant_names = {spec.name for spec in PLANT_SPECS}
    friction = {key: value for key, value in values.items() if key not in plant_names}
    for key in plant_names & set(values):
        if isinstance(values[key], bool) or not isinstance(values[key], (int, float)):
            raise InputError(f"{where}: parameter {key!r} must be a number; got {values[key]!r}")
    # Units first: a value in other units would be refused by its bounds under the wrong name.
    _check_units(params, axis, getattr(REGISTRY.get(name), "PARAMETERS", ()), where)
    try:
        model: FrictionModel | None
        if name == "plant":
            if friction:
                raise ValueError(f"a 'plant' model file has no parameter {min(friction)!r}; its parameters "
                                 f"are {', '.join(sorted(plant_names))}")
            model = None
        else:
            model = model_from_parameters(name, friction)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: {exc}") from None
    return ModelFile(name=name, model=model, values=values, stderr=stderr, fit=dict(fit), document=document)


def _check_units(params: dict[str, Any], axis: str, own: Sequence[ParameterSpec], where: str) -> None:
    """Refuse a parameter whose ``unit`` is not the one its value is read in (InputError).

    The values are read in SI units (rad, N m and kg m^2 on a rotary axis) whatever the file
    says; a file edited to say ``mm/s`` would otherwise be read a thousand times too fast. An
    entry without a ``unit`` (or with an empty one) is read in the table's unit. A unit of the
    other axis kind names the ``axis_kind`` key instead.

    Examples
    --------
    >>> from ident.models import GMS
    >>> doc = model_to_dict(GMS())
    >>> doc["parameters"]["v_s"]["unit"] = "mm/s"
    >>> model_from_dict(doc, "gms.json")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: gms.json: parameter 'v_s' says 'mm/s'; a model file holds it in 'm/s': write its ...
    """
    other = "linear" if axis == "rotary" else "rotary"
    for key, entry in params.items():
        unit = stated_unit(entry)
        if unit is None:
            continue
        expected = _entry(key, 0.0, None, axis, own)["unit"]
        if not expected:  # a parameter the tables do not know: no unit to hold it to
            continue
        if spelt_as(unit, expected):
            continue
        if spelt_as(unit, _entry(key, 0.0, None, other, own)["unit"]):
            kind = ('"axis_kind": "rotary"' if other == "rotary" else 'no "axis_kind" (or "axis_kind": "linear")')
            raise InputError(f"{where}: parameter {key!r} says {unit!r}, a {other} axis' unit, but the file is a "
                             f"{axis} axis' model; a {other} axis' model file has {kind}")
        raise InputError(f"{where}: parameter {key!r} says {unit!r}; a model file holds it in {expected!r}: write "
                         f"its value in {expected!r} and its unit as {expected!r}")


def _constant(name: str) -> float:
    raise ValueError(f"non-finite number {name} in the model file; every value must be finite")


def read_model(path: str | os.PathLike) -> ModelFile:
    """Read a model file; bad files raise :class:`~ident.errors.InputError`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from ident.models import GMS
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "gms.json"
    >>> write_model(p, model_to_dict(GMS(), plant={"mass": 20.0, "damping": 0.0}))
    >>> mf = read_model(p)
    >>> mf.name, mf.model.n_elements, mf.plant_value("mass")
    ('gms', 4, 20.0)
    """
    where = str(path)
    try:
        with open(path, encoding="utf-8") as handle:
            document = json.load(handle, parse_constant=_constant)
    except FileNotFoundError:
        raise InputError(f"{where}: model file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: cannot read the model file ({exc})") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except RecursionError:
        raise InputError(f"{where}: not a model file (JSON nested too deeply)") from None
    except ValueError as exc:  # a non-finite constant (NaN, Infinity), refused by _constant
        raise InputError(f"{where}: {exc}") from None
    return model_from_dict(document, where)


def element_names(name: str, value: Any) -> list[str]:
    """Names of a parameter's numbers: ``[name]`` for a number, ``name_1 ... name_n`` for a list.

    Examples
    --------
    >>> element_names("k", [1e7, 1e6]), element_names("C", 2000.0)
    (['k_1', 'k_2'], ['C'])
    """
    if isinstance(value, (list, tuple)):
        return [f"{name}_{i + 1}" for i in range(len(value))]
    return [name]


GMS_REFINED = ("k", "alpha", "W", "C")
"""The parameters of a GMS file whose standard errors are fit-gms's own (the refined elements and ``C``)."""


def not_determined(mf: ModelFile, where: str = "model file") -> tuple[str, ...]:
    """The numbers a model file marks as not determined by its fit (:func:`element_names`), in file order.

    An entry's ``"identifiable": false`` marks its number (every element of a list parameter), a
    list of booleans each element of a list parameter. A GMS file's refined ``k``, ``alpha``, ``W``
    and ``C`` without the flag (a file written before fit-gms wrote it) are marked by the rule fit-gms
    flags them by, a standard error above the value (:func:`stderr_exceeds_value`). A Monte Carlo
    holds these numbers at their values.

    Raises
    ------
    InputError
        An ``identifiable`` that is neither a boolean nor, for a list parameter, a list of as many.

    Examples
    --------
    >>> from ident.models import GMS
    >>> doc = model_to_dict(GMS(), stderr={"C": 5.1e44, "k": [1.0, 1e9, 1.0, 1.0]})
    >>> not_determined(model_from_dict(doc))
    ('k_2', 'C')
    >>> doc["parameters"]["k"]["identifiable"] = [True, True, False, True]
    >>> doc["parameters"]["C"]["identifiable"] = True
    >>> not_determined(model_from_dict(doc))
    ('k_3',)
    """
    found: list[str] = []
    params = mf.document.get("parameters", {}) if isinstance(mf.document, dict) else {}
    for key, value in mf.values.items():
        names = element_names(key, value)
        entry = params.get(key) if isinstance(params, dict) else None
        flag = entry.get("identifiable") if isinstance(entry, dict) else None
        if flag is None:
            if mf.name != "gms" or key not in GMS_REFINED:
                continue
            items = value if isinstance(value, (list, tuple)) else [value]
            errs = mf.stderr.get(key)
            errs = list(errs) if isinstance(errs, (list, tuple)) else [errs] * len(items)
            flags = [not (isinstance(v, (int, float)) and isinstance(e, (int, float)) and not isinstance(e, bool)
                          and stderr_exceeds_value(float(v), float(e))) for v, e in zip(items, errs)]
        elif isinstance(flag, bool):
            flags = [flag] * len(names)
        elif isinstance(flag, list) and len(flag) == len(names) and all(isinstance(f, bool) for f in flag):
            flags = list(flag)
        else:
            raise InputError(f"{where}: the 'identifiable' of parameter {key!r} must be true, false or, for a list, "
                             f"a list of {len(names)} of those; got {flag!r}")
        found += [name for name, ok in zip(names, flags) if not ok]
    return tuple(found)


def conditional_clauses(fit: Any) -> tuple[str, ...]:
    """What a model file's standard errors are conditional on: each "conditional on ..." clause
    of its ``fit`` section (up to the clause's first colon or semicolon), once each, in order.

    A fit that holds a parameter at a bound gives the others' standard errors with it fixed
    (:func:`~ident.fitting.static.identifiability.conditional_on`): they leave out its own
    uncertainty.

    Examples
    --------
    >>> conditional_clauses({"uncertainty": "s^2 (J^T J)^-1; conditional on sigma_2 = 0 (at its bound): ..."})
    ('conditional on sigma_2 = 0 (at its bound)',)
    >>> conditional_clauses({"uncertainty": "s^2 (J^T J)^-1"})
    ()
    """
    found: list[str] = []

    def walk(value: Any) -> None:
        if isinstance(value, str) and "conditional on" in value:
            found.append(value[value.index("conditional on"):].split(";")[0].split(":")[0].strip())
        elif isinstance(value, dict):
            for item in value.values():
                walk(item)
        elif isinstance(value, list):
            for item in value:
                walk(item)

    walk(fit)
    return tuple(dict.fromkeys(found))


@dataclass(frozen=True)
class Uncertainty:
    """Standard errors and correlations of a model file's numbers, element by element.

    Attributes
    ----------
    names : tuple of str
        Every number of the file's parameters (:func:`element_names`).
    values : ndarray
        Their values, in each parameter's unit.
    stderr : ndarray
        Their standard errors (nan where the file has none), same units.
    correlation : ndarray
        Correlation matrix over ``names`` (0 off the diagonal where the file gives none).
    """

    names: tuple[str, ...]
    values: NDArray[np.float64]
    stderr: NDArray[np.float64]
    correlation: NDArray[np.float64]

    def covariance(self, names: Sequence[str]) -> NDArray[np.float64]:
        """Covariance matrix of ``names`` (each with a standard error), in squared units.

        Examples
        --------
        >>> u = parameter_uncertainty(model_from_dict(model_to_dict(None, {"mass": 20.0}, {"mass": 0.5})))
        >>> u.covariance(["mass"])
        array([[0.25]])
        """
        index = [self.names.index(n) for n in names]
        s = self.stderr[index]
        return self.correlation[np.ix_(index, index)] * np.outer(s, s)


def parameter_uncertainty(mf: ModelFile, where: str = "model file") -> Uncertainty:
    """Standard errors and ``fit.correlation`` of a model file read back (bad entries: InputError).

    Parameters
    ----------
    mf : ModelFile
        The file as read by :func:`read_model`.
    where : str
        The file's name for messages.

    Returns
    -------
    Uncertainty

    Examples
    --------
    >>> from ident.models import Stribeck
    >>> doc = model_to_dict(Stribeck(), stderr={"F_c": 0.1, "F_s": 0.2})
    >>> doc["fit"]["correlation"] = {"names": ["F_c", "F_s"], "matrix": [[1.0, 0.5], [0.5, 1.0]]}
    >>> u = parameter_uncertainty(model_from_dict(doc))
    >>> u.covariance(["F_c", "F_s"]).round(4).tolist()
    [[0.01, 0.01], [0.01, 0.04]]
    """
    names: list[str] = []
    values: list[float] = []
    errors: list[float] = []
    for key, value in mf.values.items():
        items = value if isinstance(value, (list, tuple)) else [value]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
            continue
        err = mf.stderr.get(key)
        if isinstance(value, (list, tuple)):
            errs = list(err) if isinstance(err, (list, tuple)) else [None] * len(items)
        else:
            errs = [err]
        if len(errs) != len(items):
            raise InputError(f"{where}: the 'stderr' of parameter {key!r} must have {len(items)} entries; "
                             f"got {len(errs)}")
        for n, v, e in zip(element_names(key, value), items, errs):
            if e is not None and not (isinstance(e, (int, float)) and not isinstance(e, bool)
                                      and math.isfinite(e) and e >= 0):
                raise InputError(f"{where}: the stderr of {n!r} must be a finite number >= 0 or null; got {e!r}")
            names.append(n)
            values.append(float(v))
            errors.append(math.nan if e is None else float(e))
    corr = np.eye(len(names))
    block = mf.fit.get("correlation")
    if block is not None:
        if not isinstance(block, dict) or not isinstance(block.get("names"), list) or \
                not isinstance(block.get("matrix"), list):
            raise InputError(f"{where}: 'fit.correlation' must be an object with 'names' and 'matrix' lists")
        cnames = block["names"]
        try:
            matrix = np.asarray(block["matrix"], dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{where}: 'fit.correlation.matrix' must be a square matrix of numbers") from None
        m = len(cnames)
        unknown = [n for n in cnames if n not in names]
        if unknown:
            raise InputError(f"{where}: 'fit.correlation' names {unknown[0]!r}, which is not a number of the "
                             f"file's parameters")
        if len(set(cnames)) != m or matrix.shape != (m, m) or not np.all(np.isfinite(matrix)) \
                or not np.allclose(matrix, matrix.T, atol=1e-6) or not np.allclose(np.diag(matrix), 1.0, atol=1e-6) \
                or np.any(np.abs(matrix) > 1.0 + 1e-9):
            raise InputError(f"{where}: 'fit.correlation.matrix' must be a symmetric {m} x {m} matrix with a unit "
                             f"diagonal and entries in [-1, 1] over distinct names")
        index = [names.index(n) for n in cnames]
        corr[np.ix_(index, index)] = 0.5 * (matrix + matrix.T)
    return Uncertainty(tuple(names), np.asarray(values), np.asarray(errors), corr)

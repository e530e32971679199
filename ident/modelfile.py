"""Model files: versioned JSON of parameter values (never pickle).

    {"format": "ident-model", "version": 1, "model": "gms",
     "parameters": {"F_c": {"value": 20.0, "stderr": 0.02, "unit": "N", "description": "..."}, ...},
     "fit": {"rmse": ..., "n_samples": ..., "source": "...", "warnings": [...]}}

Static files carry the Stribeck or Coulomb-viscous parameters (``_pos``/``_neg`` suffixes
for direction-dependent fits) and optionally ``mass`` and ``offset``; GMS files carry
``k``, ``alpha``, ``W`` (lists), ``C`` and the static parameters; plant files ``mass``
and ``damping``. Truth files of generated data are GMS files that also carry the plant
parameters.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Any

from ident.errors import InputError
from ident.fileio import atomic_write_text
from ident.models import (
    GMS,
    AsymmetricStribeck,
    CoulombViscous,
    Dahl,
    FrictionModel,
    LuGre,
    MaxwellSlip,
    Stribeck,
)
from ident.models.dynamic import DAHL_PARAMETERS, GMS_PARAMETERS, LUGRE_PARAMETERS, MAXWELL_SLIP_PARAMETERS
from ident.models.parameters import ParameterSpec
from ident.models.plant import PLANT_PARAMETERS
from ident.models.static import STRIBECK_PARAMETERS

FORMAT = "ident-model"
VERSION = 1
MODEL_NAMES = ("stribeck", "coulomb-viscous", "gms", "lugre", "dahl", "maxwell-slip", "plant")

OFFSET_PARAMETER = ParameterSpec(
    "offset", "N", -math.inf, math.inf, 0.0, "constant force offset: F_motor = mass a + F_ss(v) + offset"
)
ALL_SPECS: tuple[ParameterSpec, ...] = (
    STRIBECK_PARAMETERS + PLANT_PARAMETERS + (OFFSET_PARAMETER,) + GMS_PARAMETERS
    + LUGRE_PARAMETERS + DAHL_PARAMETERS[1:] + MAXWELL_SLIP_PARAMETERS[1:]
)


def describe(name: str) -> ParameterSpec:
    """Parameter-table row of any model-file parameter (direction suffixes allowed).

    Examples
    --------
    >>> describe("sigma_2_neg").unit
    'N s/m'
    """
    base = name.removesuffix("_pos").removesuffix("_neg")
    for spec in ALL_SPECS:
        if spec.name == base:
            return spec
    raise KeyError(name)


def _entry(name: str, value: Any, stderr: Any = None) -> dict[str, Any]:
    try:
        spec = describe(name)
        unit, description = spec.unit, spec.description
    except KeyError:
        unit, description = "", ""
    return {"value": value, "stderr": stderr, "unit": unit, "description": description}


def static_parameters(model: FrictionModel) -> dict[str, float]:
    """Static parameters of a friction model by model-file name."""
    static = getattr(model, "static", model)
    return dict(static.parameters())


def model_to_dict(
    model: FrictionModel | None,
    plant: dict[str, float] | None = None,
    stderr: dict[str, Any] | None = None,
    fit: dict[str, Any] | None = None,
    extra: dict[str, Any] | None = None,
    name: str | None = None,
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

    Examples
    --------
    >>> d = model_to_dict(CoulombViscous(20.0, 200.0), plant={"mass": 95.0})
    >>> d["model"], d["parameters"]["F_c"]["unit"], d["parameters"]["mass"]["value"]
    ('coulomb-viscous', 'N', 95.0)
    """
    stderr = stderr or {}
    values: dict[str, Any] = {}
    if model is not None:
        values.update(static_parameters(model))
        if not isinstance(model, (Stribeck, AsymmetricStribeck, CoulombViscous)):
            values.update(model.parameters())
    values.update(plant or {})
    out: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "model": name or (model.MODEL if model is not None else "plant"),
        "parameters": {key: _entry(key, value, stderr.get(key)) for key, value in values.items()},
        "fit": dict(fit or {}),
    }
    out.update(extra or {})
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

    def plant_value(self, name: str) -> float | None:
        """``mass``, ``damping``, ``offset``... if the file carries it."""
        value = self.values.get(name)
        return None if value is None else float(value)


def _static_from(values: dict[str, Any], where: str) -> Stribeck | AsymmetricStribeck | CoulombViscous:
    def side(suffix: str) -> Stribeck:
        get = lambda key, default=None: values.get(key + suffix, default)  # noqa: E731
        F_c = get("F_c")
        if F_c is None:
            raise InputError(f"{where}: parameter 'F_c{suffix}' is missing")
        F_s = get("F_s", F_c)
        return Stribeck(F_c=float(F_c), F_s=float(F_s), v_s=float(get("v_s", 1.0)),
                        delta=float(get("delta", 1.0)), sigma_2=float(get("sigma_2", 0.0)))

    if "F_c_pos" in values:
        return AsymmetricStribeck(side("_pos"), side("_neg"))
    if "F_s" not in values:
        return CoulombViscous(F_c=float(values["F_c"]), sigma_2=float(values.get("sigma_2", 0.0))) \
            if "F_c" in values else side("")
    return side("")


def model_from_dict(document: dict[str, Any], where: str = "model file") -> ModelFile:
    """Rebuild the model of a model-file dictionary (see :func:`read_model`)."""
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise InputError(f"{where}: not an ident model file (expected \"format\": \"{FORMAT}\")")
    if document.get("version") != VERSION:
        raise InputError(f"{where}: model-file version {document.get('version')!r} is not supported (expected {VERSION})")
    name = document.get("model")
    if name not in MODEL_NAMES:
        raise InputError(f"{where}: unknown model {name!r}; expected one of {', '.join(MODEL_NAMES)}")
    params = document.get("parameters")
    if not isinstance(params, dict):
        raise InputError(f"{where}: 'parameters' must be an object")
    try:
        values = {key: entry["value"] for key, entry in params.items()}
        stderr = {key: entry.get("stderr") for key, entry in params.items()}
    except (TypeError, KeyError):
        raise InputError(f"{where}: every parameter must be an object with a 'value'") from None
    try:
        model: FrictionModel | None
        if name == "plant":
            model = None
        elif name == "maxwell-slip":
            model = MaxwellSlip(k=tuple(values["k"]), W=tuple(values["W"]), sigma_2=float(values.get("sigma_2", 0.0)))
        else:
            static = _static_from(values, where)
            if name in ("stribeck", "coulomb-viscous"):
                model = static
            elif name == "gms":
                model = GMS(k=tuple(values["k"]), alpha=tuple(values["alpha"]), C=float(values["C"]), static=static)
            elif name == "lugre":
                model = LuGre(sigma_0=float(values["sigma_0"]), sigma_1=float(values["sigma_1"]), static=static)
            else:
                model = Dahl(sigma_0=float(values["sigma_0"]), delta_d=float(values.get("delta_d", 1.0)), static=static)
    except KeyError as exc:
        raise InputError(f"{where}: parameter {exc.args[0]!r} is missing for model {name!r}") from None
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: {exc}") from None
    return ModelFile(name=name, model=model, values=values, stderr=stderr,
                     fit=dict(document.get("fit") or {}), document=document)


def read_model(path: str | os.PathLike) -> ModelFile:
    """Read a model file; bad files raise :class:`~ident.errors.InputError`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "gms.json"
    >>> write_model(p, model_to_dict(GMS(), plant={"mass": 20.0, "damping": 0.0}))
    >>> mf = read_model(p)
    >>> mf.name, mf.model.n_elements, mf.plant_value("mass")
    ('gms', 4, 20.0)
    """
    where = str(path)
    try:
        with open(path, encoding="utf-8") as handle:
            document = json.load(handle)
    except FileNotFoundError:
        raise InputError(f"{where}: model file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: cannot read the model file ({exc})") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    return model_from_dict(document, where)

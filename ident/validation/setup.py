"""Model files -> design model and true plant of a validation (no fitting imports)."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ident.errors import InputError
from ident.modelfile import ModelFile, describe, read_model, unsimulated_note
from ident.models.base import FrictionModel
from ident.models.plant import AxisPlant, default_axis
from ident.models.position import POSITION_NAMES
from ident.models.registry import model_from_parameters
from ident.units import unit_system
from ident.validation.scenario import DesignModel

DEFAULT_MODEL = Path("fitting/gms.json")
DEFAULT_PLANT = Path("fitting/plant.json")


def check_axis_kinds(files: Sequence[tuple[str, str]]) -> str:
    """The one axis kind of the files of a validation; InputError (one line) on a mix.

    Parameters
    ----------
    files : sequence of (str, str)
        ``(what and where, axis kind)`` of each file, e.g. ``("model file gms.json", "rotary")``
        (:attr:`ident.modelfile.ModelFile.axis`).

    Returns
    -------
    str
        ``linear`` or ``rotary`` (``linear`` for no files).

    Examples
    --------
    >>> check_axis_kinds([("model file a.json", "rotary"), ("plant file p.json", "rotary")])
    'rotary'
    >>> check_axis_kinds([("model file a.json", "rotary"), ("plant file p.json", "linear")])
    Traceback (most recent call last):
    ...
    ident.errors.InputError: model file a.json is of a rotary axis (rad, N m) but plant file p.json is of a linear \
axis (m, N): give the files of one axis kind
    """
    if not files:
        return "linear"
    first, kind = files[0]
    for name, other in files[1:]:
        if other != kind:
            a, b = unit_system(kind), unit_system(other)
            raise InputError(f"{first} is of a {kind} axis ({a.position}, {a.force}) but {name} is of a {other} axis "
                             f"({b.position}, {b.force}): give the files of one axis kind")
    return kind


def _mass_damping(model_file: ModelFile, plant_path: str | os.PathLike | None,
                  required: bool = False) -> tuple[float, float, str]:
    """Mass and damping: the plant file when present, else the model file, else the default axis.

    A ``plant_path`` that does not exist is refused when ``required`` (the caller named
    it); otherwise the fallback says that the file was not found. A plant file of the
    other axis kind than ``model_file`` is refused (:func:`check_axis_kinds`).
    """
    if plant_path is not None and not Path(plant_path).exists():
        if required:
            raise InputError(f"The 'plant_params' file {plant_path} does not exist.")
        missing = f"{plant_path} not found, "
    else:
        missing = ""
    if plant_path is not None and Path(plant_path).exists():
        plant = read_model(plant_path)
        what = f"plant file {plant_path}" if required else \
            f"plant file {plant_path} (the default: pass --plant-params)"
        check_axis_kinds([(f"model file {model_file.document.get('_path', 'model file')}", model_file.axis),
                          (what, plant.axis)])
        mass = plant.plant_value("mass")
        if mass is None:
            raise InputError(f"{plant_path}: plant file without a 'mass' parameter")
        return mass, plant.plant_value("damping") or 0.0, str(plant_path)
    mass = model_file.plant_value("mass")
    if mass is not None:
        return mass, model_file.plant_value("damping") or 0.0, f"{model_file.document.get('_path', 'model file')}"
    axis = default_axis()
    return axis.mass, axis.damping, f"the default axis ({missing or 'no plant file, '}no mass in the model file)"


def load_model_file(path: str | os.PathLike, what: str) -> ModelFile:
    """Read a friction model file for validation; a plant-only file is refused."""
    if not Path(path).exists():
        hint = " (run `ident fit-gms` first, or pass another file as the 'model' parameter)" if what == "model" else ""
        raise InputError(f"{path}: {what} file not found{hint}")
    mf = read_model(path)
    if mf.model is None:
        raise InputError(f"{path}: a plant file has no friction model; pass a static, GMS, LuGre or Dahl model file")
    mf.document["_path"] = str(path)
    return mf


def design_from_files(model_path: str | os.PathLike, plant_path: str | os.PathLike | None,
                      plant_required: bool = False) -> DesignModel:
    """The design model: friction of ``model_path``; mass and damping as :func:`_mass_damping` finds them."""
    mf = load_model_file(model_path, "model")
    mass, damping, source = _mass_damping(mf, plant_path, plant_required)
    friction = mf.model
    assert friction is not None  # load_model_file refuses plant-only files
    return DesignModel(mass=mass, damping=damping, friction=friction,
                       sources={"friction": str(model_path), "mass and damping": source}, axis=mf.axis)


def plant_from_design(design: DesignModel, force_limit: float | None = None) -> AxisPlant:
    """A plant equal to the design model (validation without mismatch)."""
    return AxisPlant(mass=design.mass, damping=design.damping, friction=design.friction,
                     force_limit=default_axis().force_limit if force_limit is None else force_limit)


def plant_from_model_file(mf: ModelFile, source: str, plant_path: str | os.PathLike | None = None,
                          force_limit: float | None = None, plant_required: bool = False) -> tuple[AxisPlant, str]:
    """The true plant of a model or truth file already read; returns it and a note.

    Mass and damping come from the file when it has a mass, else as :func:`_mass_damping`
    finds them; the force limit is ``force_limit``, else the file's, else the default axis'.
    """
    if mf.model is None:
        raise InputError(f"{source}: a plant file has no friction model; pass a static, GMS, LuGre or Dahl model file")
    mass, damping, where = _mass_damping(mf, None if mf.plant_value("mass") is not None else plant_path,
                                         plant_required)
    limit = force_limit
    if limit is None:
        limit = mf.plant_value("force_limit")
    if limit is None:
        limit = default_axis().force_limit
    mass_word = "mass" if mf.axis == "linear" else "inertia"
    note = f"friction {source}, {mass_word} {mass:g} {unit_system(mf.axis).mass} and damping from {where}"
    left = unsimulated_note(mf)
    if left:
        # A realistic axis' truth file describes more than a model file can simulate: say what is left out.
        note += f"; {left}"
    return AxisPlant(mass=mass, damping=damping, friction=mf.model, force_limit=limit), note


def plant_from_file(path: str | os.PathLike, plant_path: str | os.PathLike | None = None,
                    force_limit: float | None = None, plant_required: bool = False,
                    design: tuple[str, str] | None = None) -> tuple[AxisPlant, str]:
    """The true plant from a model or truth file; returns it and a note.

    ``design``: ``(what and where, axis kind)`` of the design model; a plant file of the
    other axis kind is refused (:func:`check_axis_kinds`).
    """
    mf = load_model_file(path, "plant model")
    if design is not None:
        check_axis_kinds([design, (f"plant model {path}", mf.axis)])
    return plant_from_model_file(mf, str(path), plant_path, force_limit, plant_required)


FORCE_UNITS = ("N", "N/m", "N s/m", "N/s")
"""Units of the friction parameters :func:`scale_friction` multiplies."""


def scale_friction(model: FrictionModel, factor: float) -> FrictionModel:
    """The friction model with every friction force multiplied by ``factor`` [-].

    Every parameter whose unit is in :data:`FORCE_UNITS` is multiplied: the static
    levels and the viscous coefficient; a GMS's or Maxwell-slip model's element
    stiffnesses ``k_i``, break-away forces ``W_i`` and attraction ``C``; the bristle
    stiffnesses (and micro-damping) of LuGre, Dahl and the bristle model. Velocities
    (``v_s``), displacements (``delta_s``), exponents and weights stay, so the
    pre-sliding displacements (``W_i / k_i``) and the states' dynamics are the same and
    the friction force along any motion is ``factor`` times the original, exactly. A
    position-dependent force (``position_*``, cogging) is not friction and stays.

    Parameters
    ----------
    model : FrictionModel
        Any registered model (direction- and position-dependent ones included).
    factor : float
        Finite and positive; ``0.7`` is a friction 30 % lower.

    Returns
    -------
    FrictionModel
        A new model of the same kind.

    Examples
    --------
    >>> from ident.models import GMS
    >>> low = scale_friction(GMS(), 0.7)
    >>> [round(w, 9) for w in low.W], round(low.C, 9), low.alpha == GMS().alpha
    ([7.0, 5.25, 3.5, 1.75], 1400.0, True)
    >>> scale_friction(GMS(), 0.0)
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'factor' parameter must be a finite positive number [-]. Got 0.0 instead.
    """
    _check_factor("factor", factor)
    values: dict[str, Any] = {}
    for name, value in model.parameters().items():
        if name not in POSITION_NAMES and describe(name).unit in FORCE_UNITS:
            value = [v * factor for v in value] if isinstance(value, (list, tuple)) else value * factor
        values[name] = value
    return model_from_parameters(model.MODEL, values)


def _check_factor(name: str, value: float, of: str | None = None) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        what = f"The {name!r} parameter" if of is None else f"The {of!r} parameter's {name} factor"
        raise InputError(f"{what} must be a finite positive number [-]. Got {value!r} instead.")


@dataclass(frozen=True)
class AxisScale:
    """Factors of an axis made from another one (``validate --scale-y``).

    Attributes
    ----------
    mass : float
        Factor of the moving mass [-] (0.6: 40 % lighter); the plant damping stays.
    friction : float
        Factor of every friction force (:func:`scale_friction`) [-] (0.7: 30 % lower).
    """

    mass: float = 1.0
    friction: float = 1.0

    def check(self) -> None:
        """Refuse a factor that is not finite and positive (InputError).

        Examples
        --------
        >>> AxisScale(mass=-1.0).check()  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        ident.errors.InputError: The 'scale_y' parameter's mass factor must be a finite positive number [-]. ...
        """
        _check_factor("mass", self.mass, "scale_y")
        _check_factor("friction", self.friction, "scale_y")

    def describe(self) -> str:
        """``mass x0.6, friction x0.7``."""
        return f"mass x{self.mass:g}, friction x{self.friction:g}"


def scale_axis(design: DesignModel, plant: AxisPlant, scale: AxisScale) -> tuple[DesignModel, AxisPlant]:
    """The design model and the plant of an axis scaled by ``scale`` (mass, friction forces).

    The damping and the force limit stay. The design model's ``sources`` say what was scaled.

    Examples
    --------
    >>> plant = AxisPlant()
    >>> d, p = scale_axis(DesignModel(plant.mass, 0.0, plant.friction), plant, AxisScale(0.6, 0.7))
    >>> round(d.mass, 9), round(p.mass, 9), round(p.friction.static.F_c, 9), p.force_limit == plant.force_limit
    (12.0, 12.0, 14.0, True)
    """
    scale.check()
    note = f" ({scale.describe()})"
    sources = {key: value + note for key, value in design.sources.items()} or {"scale": scale.describe()}
    design = replace(design, mass=design.mass * scale.mass, friction=scale_friction(design.friction, scale.friction),
                     sources=sources)
    plant = replace(plant, mass=plant.mass * scale.mass, friction=scale_friction(plant.friction, scale.friction))
    return design, plant

"""Model files -> design model and true plant of a validation (no fitting imports)."""

from __future__ import annotations

import os
from pathlib import Path

from ident.errors import InputError
from ident.modelfile import ModelFile, read_model
from ident.models.plant import AxisPlant, default_axis
from ident.validation.scenario import DesignModel

DEFAULT_MODEL = Path("fitting/gms.json")
DEFAULT_PLANT = Path("fitting/plant.json")


def _mass_damping(model_file: ModelFile, plant_path: str | os.PathLike | None,
                  required: bool = False) -> tuple[float, float, str]:
    """Mass and damping: the plant file when present, else the model file, else the default axis.

    A ``plant_path`` that does not exist is refused when ``required`` (the caller named
    it); otherwise the fallback says that the file was not found.
    """
    if plant_path is not None and not Path(plant_path).exists():
        if required:
            raise InputError(f"The 'plant_params' file {plant_path} does not exist.")
        missing = f"{plant_path} not found, "
    else:
        missing = ""
    if plant_path is not None and Path(plant_path).exists():
        plant = read_model(plant_path)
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
        hint = " (run `ident fit-gms` first, or pass --model FILE)" if what == "model" else ""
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
                       sources={"friction": str(model_path), "mass and damping": source})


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
    return AxisPlant(mass=mass, damping=damping, friction=mf.model, force_limit=limit), \
        f"friction {source}, mass and damping from {where}"


def plant_from_file(path: str | os.PathLike, plant_path: str | os.PathLike | None = None,
                    force_limit: float | None = None, plant_required: bool = False) -> tuple[AxisPlant, str]:
    """The true plant from a model or truth file; returns it and a note."""
    mf = load_model_file(path, "plant model")
    return plant_from_model_file(mf, str(path), plant_path, force_limit, plant_required)

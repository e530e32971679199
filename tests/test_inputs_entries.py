"""The public entries name a wrong argument in one InputError instead of an AttributeError or TypeError deep inside."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ident.cli import main
from ident.data import load_record
from ident.errors import InputError
from ident.modelfile import read_model
from ident.validation.predict import load_prediction_record, predict
from ident.validation.run import validate

ROOT = Path(__file__).resolve().parents[1]
GMS_FILE = ROOT / "fitting" / "gms.json"
HELDOUT = ROOT / "data" / "presliding_heldout.csv"


def test_predict_accepts_a_dataset_with_the_same_numbers() -> None:
    model = read_model(GMS_FILE).model
    from_dataset = predict(model, load_record(HELDOUT))
    from_columns = predict(model, load_prediction_record(HELDOUT))
    assert np.array_equal(from_dataset.total, from_columns.total)
    assert from_dataset.nrmse == from_columns.nrmse


def test_predict_names_a_wrong_model_or_record() -> None:
    model = read_model(GMS_FILE).model
    with pytest.raises(InputError, match=r"predict: the 'model' parameter must be a friction model "
                                         r"\(a model file's path: read_model\(path\)\.model\); got str"):
        predict(str(GMS_FILE), load_record(HELDOUT))
    with pytest.raises(InputError, match=r"predict: the 'record' parameter must be Columns .* or a Dataset .*got str"):
        predict(model, str(HELDOUT))


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"model": "MODEL_OBJECT"}, r"the 'model' parameter must be a model file's path; got GMS \(write a model object"),
    ({"options": {"radius": 0.03}}, r"the 'options' parameter must be a ScenarioOptions .*got dict"),
    ({"compare": 5}, r"the 'compare' parameter must be a run label or a sequence of them"),
    ({"controller": None}, r"the 'controller' parameter must be a run label"),
    ({"gains": [1.0]}, r"the 'gains' parameter must be a dict"),
    ({"sweep": ("K",)}, r"the 'sweep' parameter must be \(gain name, sequence of values\)"),
    ({"plant_params": 3}, r"the 'plant_params' parameter must be a file's path or None"),
])
def test_validate_names_a_wrong_argument_before_any_work(kwargs: dict, match: str) -> None:
    args = {"model": str(GMS_FILE), "controller": "pid", **kwargs}
    if args["model"] == "MODEL_OBJECT":
        args["model"] = read_model(GMS_FILE).model
    with pytest.raises(InputError, match=rf"^validate: {match}"):
        validate(**args)


def test_validate_takes_one_compare_label_as_one_run() -> None:
    # A str is one run, not a run per character: the check of the labels then names the bad one.
    with pytest.raises(InputError, match=r"smc-nope"):
        validate(str(GMS_FILE), "pid", compare="smc-nope")


def test_missing_model_file_names_the_argument_and_the_flag(tmp_path: Path, capsys) -> None:
    # The library names its parameter; the commands print the same message with their --model flag.
    with pytest.raises(InputError, match=r"nope.json: model file not found \(run `ident fit-gms` first, or pass "
                                         r"another file as the 'model' parameter\)$"):
        validate(str(tmp_path / "nope.json"), "pid")
    for command in ("validate", "tune"):
        out = tmp_path / command
        assert main([command, "--model", str(tmp_path / "nope.json"), "--controller", "pid", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert err == (f"ident {command}: error: {tmp_path / 'nope.json'}: model file not found (run `ident fit-gms` "
                       "first, or pass another file as --model)"), err

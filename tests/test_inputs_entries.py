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


@pytest.mark.parametrize(("cutoff", "message"), [
    ("1e-9", "--cutoff must be at least 0.165 Hz: {data} (60501 samples, 60.5 s) must last ten time constants "
             "1 / cutoff of the zero-phase filter, plus 60 samples. Got 1e-09 instead."),
    ("1e-3", "--cutoff must be at least 0.165 Hz"),
    ("0.05", "--cutoff must be at least 0.165 Hz"),
    ("0", "--cutoff must be in [0.165, 500) Hz (below the Nyquist frequency of {data}). Got 0.0 instead."),
    ("600", "--cutoff must be in [0.165, 500) Hz"),
])
def test_fit_gms_refuses_a_cutoff_the_record_cannot_hold_in_one_line(tmp_path: Path, capsys, cutoff: str,
                                                                     message: str) -> None:
    """A cut-off whose zero-phase filter settles over more than the record (the rule of fit-static's
    filter) or that is not below the Nyquist frequency is refused before the fit: one line naming
    --cutoff, no numpy warning, no word of the force sign, nothing written."""
    data = ROOT / "data" / "presliding.csv"
    out = tmp_path / "g.json"
    code = main(["fit-gms", str(data), "--static", str(ROOT / "fitting" / "static.json"), "--cutoff", cutoff,
                 "--quiet", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith("ident fit-gms: error: " + message.format(data=data)), err
    assert not out.exists()


def test_fit_gms_with_a_cutoff_that_smooths_the_presliding_away_says_so(tmp_path: Path, capsys) -> None:
    """A cut-off the record can hold but far below the default: the fit fails on the virgin curve,
    and the one line names the cut-off as a cause beside the force sign."""
    data = ROOT / "data" / "presliding.csv"
    code = main(["fit-gms", str(data), "--static", str(ROOT / "fitting" / "static.json"), "--cutoff", "0.2",
                 "--quiet", "--out", str(tmp_path / "g.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert "the force filter's cut-off of 0.2 Hz, which may smooth the pre-sliding away: the default is 100 Hz" \
        in err[0]


def test_fit_gms_names_a_joints_inertia_in_its_mass_refusal(tmp_path: Path, capsys) -> None:
    from ident.data.generators import generate
    from ident.data.loaders import write_csv
    from ident.fitting.static import fit_static
    from ident.modelfile import write_model

    exp = generate("presliding").on_axis("rotary")
    record = write_csv(exp.dataset, tmp_path / "joint.csv")
    static = tmp_path / "static.json"
    write_model(static, fit_static(generate("constant-velocity").on_axis("rotary").dataset, compare=False).to_dict())
    assert main(["fit-gms", str(record), "--static", str(static), "--mass", "-1", "--out",
                 str(tmp_path / "g.json")]) == 2
    assert capsys.readouterr().err.strip() == ("ident fit-gms: error: --mass -1.0: expected a non-negative inertia "
                                               "in kg m^2")


@pytest.mark.parametrize("name, unit", [("v_s", "mm/s"), ("F_c", "kN"), ("k", "N/mm"), ("mass", "g")])
def test_a_model_file_in_other_units_is_refused_in_one_line(tmp_path: Path, capsys, name: str, unit: str) -> None:
    # The values are read in SI units whatever the file says: a file that says mm/s would be
    # read a thousand times too fast, so it is refused before any work (exit 2, one line).
    import json

    document = json.loads(GMS_FILE.read_text())
    if name == "mass":
        document["parameters"]["mass"] = {"value": 20000.0, "unit": unit}
    document["parameters"][name]["unit"] = unit
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(document))
    assert main(["validate", "--model", str(path), "--controller", "pid", "--out", str(tmp_path / "v")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    expected = read_model(GMS_FILE).document["parameters"].get(name, {"unit": "kg"})["unit"]
    assert err == [f"ident validate: error: {path}: parameter {name!r} says {unit!r}; a model file holds it in "
                   f"{expected!r}: write its value in {expected!r} and its unit as {expected!r}"]
    assert not (tmp_path / "v").exists()


def test_a_model_files_unit_may_be_spelt_with_a_product_sign_or_left_out(tmp_path: Path) -> None:
    import json

    document = json.loads(GMS_FILE.read_text())
    document["parameters"]["sigma_2"]["unit"] = "N*s / m"
    document["parameters"]["delta"]["unit"] = ""
    del document["parameters"]["F_c"]["unit"]
    path = tmp_path / "spelt.json"
    path.write_text(json.dumps(document))
    assert read_model(path).model == read_model(GMS_FILE).model


@pytest.mark.parametrize("key, unit, says", [
    ("sigma_2", "N ms/m", "a model file holds it in 'N s/m'"),  # a newton millisecond: not N m s
    ("F_c", "N m", "a rotary axis' unit, but the file is a linear axis' model; a rotary axis' model file has "
                   '"axis_kind": "rotary"'),
    ("v_s", "mm/s", "a model file holds it in 'm/s'")])
def test_a_model_files_unit_is_refused_before_its_bounds(tmp_path: Path, key: str, unit: str, says: str) -> None:
    # The unit is named, not the bound the value breaks in the unit it is read in (v_s = 20 "mm/s").
    import json

    document = json.loads(GMS_FILE.read_text())
    document["parameters"][key]["unit"] = unit
    if key == "v_s":
        document["parameters"][key]["value"] = 20.0
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(document))
    with pytest.raises(InputError, match=f"parameter {key!r} says {unit!r}") as caught:
        read_model(path)
    assert says in str(caught.value)

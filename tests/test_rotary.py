"""Rotary axes: a joint's record (rad, rad/s, N m, kg m^2) runs through the same fits.

The fits are unit-agnostic, so a linear record relabelled as a joint's must give the same
numbers, with the rotary units named in the report and the model file; the axis kind is
found from the units of the columns or given (``--rotary``), and a model of one kind on
a record of the other is refused in one line (exit 2).
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from ident.cli import main
from ident.data.dataset import Dataset
from ident.data.generators import generate, generate_presliding
from ident.data.loaders import load_record, write_csv
from ident.errors import InputError
from ident.fitting.gms import fit_gms, measured_friction
from ident.fitting.static import fit_static
from ident.modelfile import ALL_SPECS, model_from_dict, model_to_dict, read_model
from ident.models import Stribeck
from ident.units import LINEAR, ROTARY, check_same_axis, render_unit


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    """The default constant-velocity record as a linear CSV (no units) and as a joint's (rad, N m headers)."""
    folder = tmp_path_factory.mktemp("rotary")
    exp = generate("constant-velocity", seed=3)
    linear = write_csv(exp.dataset, folder / "cv.csv")
    rotary = write_csv(exp.on_axis("rotary").dataset, folder / "cv_rot.csv")
    return folder, exp, linear, rotary


def test_every_table_unit_has_a_rotary_unit_and_linear_units_stay():
    for spec in ALL_SPECS:
        assert spec.unit_for("linear") == spec.unit
        rotary = spec.unit_for("rotary")
        assert "m" not in rotary.replace("N m", "").replace("kg m^2", "") or rotary == spec.unit == "-"
    assert [render_unit(LINEAR.__getattribute__(f), "rotary") for f in
            ("position", "velocity", "force", "mass", "stiffness", "damping")] == \
        [ROTARY.position, ROTARY.velocity, ROTARY.force, ROTARY.mass, ROTARY.stiffness, ROTARY.damping]


def test_rotary_record_fits_the_same_numbers_with_rotary_units(records):
    _, exp, linear_csv, rotary_csv = records
    assert open(rotary_csv).read().splitlines()[0].startswith("time [s],position [rad],force [N m]")
    d_lin, d_rot = load_record(linear_csv), load_record(rotary_csv)
    assert (d_lin.axis, d_rot.axis) == ("linear", "rotary")
    assert np.array_equal(d_lin.position, d_rot.position) and np.array_equal(d_lin.force, d_rot.force)
    lin = fit_static(d_lin, compare=False)
    rot = fit_static(d_rot, compare=False)
    truth = exp.truth["parameters"]
    for p_lin, p_rot in zip(lin.parameters, rot.parameters):
        assert p_lin.value == p_rot.value and p_lin.stderr == p_rot.stderr
        assert p_rot.unit == render_unit(p_lin.unit, "rotary")
        # the truth is recovered (as the linear fit's tests demand: within 5 standard errors)
        assert abs(p_rot.value - truth[p_rot.name]["value"]) <= 5 * p_rot.stderr
    assert rot["sigma_2"].unit == "N m s/rad" and rot["v_s"].unit == "rad/s" and rot["F_c"].unit == "N m"
    doc, doc_lin = rot.to_dict(), lin.to_dict()
    assert doc["axis_kind"] == "rotary" and "axis_kind" not in doc_lin
    assert {k: v["unit"] for k, v in doc["parameters"].items()} == {
        "F_c": "N m", "F_s": "N m", "v_s": "rad/s", "delta": "-", "sigma_2": "N m s/rad"}
    report = rot.report()
    assert "axis: rotary (angle rad, velocity rad/s, torque N m, inertia kg m^2)" in report
    assert "N m s/rad" in report and " N m over 28 plateaus" in report
    assert "axis:" not in lin.report()
    assert model_from_dict(doc).axis == "rotary" and model_from_dict(doc_lin).axis == "linear"


def test_gms_on_a_rotary_record_same_numbers_rotary_units():
    exp = generate_presliding(seed=1, amplitudes=(25e-6, 8e-6, 3e-6), frequency=0.5, gross_amplitude=0.0)
    rot = exp.on_axis("rotary")
    fits = [fit_gms(measured_friction(e.dataset, mass=20.0), Stribeck(), elements=4, compare=False)
            for e in (exp, rot)]
    lin, joint = fits
    assert [p.value for p in lin.parameters()] == [p.value for p in joint.parameters()]
    units = {p.name.split("_")[0]: p.unit for p in joint.parameters()}
    assert units == {"k": "N m/rad", "W": "N m", "alpha": "-", "C": "N m/s"}
    doc = joint.model_document(plant={"mass": 20.0})
    assert doc["axis_kind"] == "rotary" and doc["parameters"]["mass"]["unit"] == "kg m^2"
    assert doc["parameters"]["k"]["unit"] == "N m/rad" and "axis_kind" not in lin.model_document()
    assert "mass 20 kg m^2" in joint.report() and "sum W = 25 N m" in joint.report()
    # every line of the rotary report in rotary units, the knots table included
    assert " N/m" not in joint.report() and " um" not in joint.report() and " urad " in joint.report()
    comparison = fit_gms(measured_friction(rot.dataset, mass=20.0), Stribeck(), elements=4).to_dict()["comparison"]
    assert comparison["fits"]["lugre"]["parameters"]["sigma_0"]["unit"] == "N m/rad"
    assert " N/m" in lin.report() and " um " in lin.report()
    from ident.fitting.gms.plots import plot_hysteresis, plot_residuals

    assert joint.plot(ax=None).axes[0].get_xlabel().endswith("[urad]")
    assert plot_hysteresis(joint.record, {"gms": joint.prediction("refined")}).get_ylabel() == "friction [N m]"
    assert plot_residuals(lin.record, {"gms": lin.prediction("refined")}).get_ylabel() == "simulated - measured [N]"
    assert joint.validations["refined"][0].nrmse < 0.01
    # a held-out record of the other kind is refused before the fit
    with pytest.raises(InputError, match="linear axis"):
        fit_gms(measured_friction(rot.dataset, mass=20.0), Stribeck(), elements=4, compare=False,
                held_out=[("h.csv", measured_friction(exp.dataset, mass=20.0))])


def test_a_joints_position_force_is_reported_and_drawn_in_mrad_and_newton_metres():
    from dataclasses import replace

    from ident.fitting.position import fit_position_force

    t = np.arange(0.0, 12.0, 1e-3)
    v = np.where((t // 3) % 2 == 0, 0.02, -0.02)
    x = np.concatenate([[0.0], np.cumsum(v[:-1]) * 1e-3])
    force = np.sign(v) * 21.0 + 1.5 * np.sin(2 * np.pi * x / 0.012) + np.random.default_rng(0).normal(0, 0.05, t.size)
    linear = Dataset(time=t, position=x, force=force)
    joint = fit_position_force(replace(linear, axis="rotary"))
    lin = fit_position_force(linear)
    assert joint.axis == "rotary" and joint.pitch == lin.pitch  # the same numbers
    assert "pitch 12.000" in joint.report() and " mrad, 1 harmonic" in joint.report() and " N m)" in joint.report()
    assert " mm" not in joint.report() and " mm, 1 harmonic" in lin.report() and " N)" in lin.report()
    fig = joint.plot()
    top, bottom = fig.axes[:2]
    assert (top.get_xlabel(), top.get_ylabel(), bottom.get_xlabel()) == ("position [mrad]", "g(x) [N m]",
                                                                         "period [mrad]")
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_axis_from_the_mapped_units_and_mixed_units_refused(tmp_path):
    t = np.arange(200) * 1e-3
    rows = "\n".join(f"{a},{b},{c}" for a, b, c in zip(t, 5e-3 * np.sin(t), 3.0 + t))
    csv = tmp_path / "joint.csv"
    csv.write_text("t,q,tau\n" + rows + "\n")
    d = load_record(csv, columns={"time": "t", "position": "q:mrad", "force": "tau:mN m"})
    assert d.axis == "rotary" and float(d.force[0]) == pytest.approx(3e-3)
    assert d.describe().endswith("rotary axis (rad, N m)")
    assert load_record(csv, columns={"time": "t", "position": "q", "force": "tau"}, axis="rotary").axis == "rotary"
    with pytest.raises(InputError, match="is in mrad .* but column 'force' in N"):
        load_record(csv, columns={"time": "t", "position": "q:mrad", "force": "tau:N"})
    with pytest.raises(InputError, match="is in mm, a unit of a linear axis, but the 'axis' parameter declares a "
                                         "rotary record: give it in rad, mrad or urad$"):
        load_record(csv, columns={"time": "t", "position": "q:mm", "force": "tau"}, axis="rotary")
    # a joint may turn many revolutions: no metre-based plausibility limit on its angle
    csv.write_text("time,position [rad],force [N m]\n" + "\n".join(f"{a},{40 * a},{2.0}" for a in t) + "\n")
    assert load_record(csv).axis == "rotary"


def test_model_file_axis_key(tmp_path):
    doc = model_to_dict(Stribeck(), plant={"mass": 0.02}, axis="rotary")
    assert doc["axis_kind"] == "rotary" and doc["parameters"]["mass"]["unit"] == "kg m^2"
    assert model_to_dict(Stribeck()) == {k: v for k, v in model_to_dict(Stribeck()).items() if k != "axis_kind"}
    with pytest.raises(InputError, match="unknown axis 'angular'"):
        model_from_dict(dict(doc, axis_kind="angular"), "m.json")
    with pytest.raises(InputError, match="m.json is a model of a rotary axis .* r.csv is a record of a linear axis"):
        check_same_axis("rotary", "linear", "m.json", "r.csv")


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_cli_rotary_fit_predict_export_and_mismatches(records, capsys):
    folder, _, linear_csv, rotary_csv = records
    out = folder / "static_rot.json"
    assert main(["fit-static", str(linear_csv), "--rotary", "--model", "coulomb-viscous", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "rotary axis (rad, N m)" in text and "N m s/rad" in text
    mf = read_model(out)
    assert mf.axis == "rotary" and json.loads(out.read_text())["parameters"]["sigma_2"]["unit"] == "N m s/rad"
    # the same model on the joint's record (units in its header) predicts; on a linear record it is refused
    assert main(["predict", str(out), str(rotary_csv)]) == 0
    assert "N m" in capsys.readouterr().out
    assert main(["predict", str(out), str(linear_csv)]) == 2
    assert "is a model of a rotary axis (rad, N m) but" in _one_error_line(capsys)
    assert main(["fit-gms", str(linear_csv), "--static", str(out), "--mass", "20", "--out",
                 str(folder / "g.json")]) == 2
    assert "is a model of a rotary axis" in _one_error_line(capsys)
    assert main(["fit-static", str(rotary_csv), "--validate-on", str(linear_csv), "--out",
                 str(folder / "s2.json")]) == 2
    assert "is a record of a rotary axis" in _one_error_line(capsys)
    assert main(["fit-static", str(linear_csv), "--rotary", "--column", "position=position:mm", "--out",
                 str(folder / "s3.json")]) == 2
    assert _one_error_line(capsys).endswith("column 'position' is in mm, a unit of a linear axis, but --rotary "
                                            "declares a rotary record: give it in rad, mrad or urad")
    assert main(["export", str(out), "--out", str(folder / "c")]) == 0
    header = (folder / "c" / "ident_friction.h").read_text()
    assert " * axis: rotary (angle rad, velocity rad/s, torque N m, inertia kg m^2).\n" in header
    assert "friction torque [N m]" in header and "[m/s]" not in header
    capsys.readouterr()


def test_generate_rotary_writes_a_joints_record_and_truth(tmp_path, capsys):
    out = tmp_path / "cv.csv"
    assert main(["generate", "constant-velocity", "--rotary", "--out", str(out)]) == 0
    summary = capsys.readouterr().out
    assert "rotary axis (rad, N m)" in summary
    assert "position 0.000..65.700 mrad" in summary and "-0.000" not in summary  # no negative zero
    truth = json.loads((tmp_path / "cv.truth.json").read_text())
    assert truth["axis_kind"] == "rotary" and truth["parameters"]["mass"]["unit"] == "kg m^2"
    assert load_record(out).axis == "rotary"
    assert Dataset(time=np.arange(3.0), position=np.arange(3.0), force=np.ones(3)).axis == "linear"


def test_fit_plant_of_a_joint_names_inertia_and_rotary_damping(tmp_path, capsys):
    """The shipped FRF record read as a joint's: the same numbers, in kg m^2 and N m s/rad."""
    from pathlib import Path

    from ident.fitting.plant import fit_plant

    frf = Path(__file__).resolve().parents[1] / "data" / "frf.csv"
    lin = fit_plant(load_record(frf))
    rot = fit_plant(load_record(frf, axis="rotary"))
    assert [(p.value, p.stderr) for p in lin.parameters] == [(p.value, p.stderr) for p in rot.parameters]
    assert [p.unit for p in rot.parameters] == ["kg m^2", "N m s/rad"] and rot.apparent_damping.unit == "N m s/rad"
    assert "axis: rotary" in rot.report() and "rad/s" in rot.report() and " m/s" not in rot.report()
    out = tmp_path / "plant.json"
    assert main(["fit-plant", str(frf), "--rotary", "--static", "none", "--out", str(out)]) == 0
    assert "kg m^2" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["axis_kind"] == "rotary" and doc["parameters"]["mass"]["unit"] == "kg m^2"
    assert doc["parameters"]["damping"]["unit"] == "N m s/rad"
    assert read_model(out).axis == "rotary"
    # a joint's static map on a linear record is refused in one line
    static = tmp_path / "static_rot.json"
    static.write_text(json.dumps(model_to_dict(Stribeck(), axis="rotary")))
    assert main(["fit-plant", str(frf), "--static", str(static), "--out", str(tmp_path / "p2.json")]) == 2
    assert "is a model of a rotary axis" in _one_error_line(capsys)


#: Linear unit names that no text of a joint's result may hold: um, N/m, N s/m, m/s, [m], mm, and the
#: force N after a number or in brackets but not in N m (nor the element count "N = 4").
LINEAR_UNITS = re.compile(r"\bum\b|N/m|N s/m|(?:\d|\[|\() ?N\b(?! m| =)|\bm/s|\[m\]|\bmm\b")


def figure_texts(fig) -> str:
    from matplotlib.text import Text

    return "\n".join(t.get_text() for t in fig.findobj(Text) if t.get_text())


def test_the_sub_results_of_a_joints_gms_fit_report_serialise_and_draw_in_rotary_units():
    """The selection, knots, reversals, comparison and LuGre/Dahl results of a joint's GMS fit carry its axis."""
    exp = generate_presliding(seed=1, amplitudes=(25e-6, 8e-6, 3e-6), frequency=0.5, gross_amplitude=0.0)
    fit = fit_gms(measured_friction(exp.on_axis("rotary").dataset, mass=20.0), Stribeck())
    lugre, dahl = fit.comparison.fits["lugre"], fit.comparison.fits["dahl"]
    parts = {"selection": fit.selection, "knots": fit.knots, "reversals": fit.reversals, "pooled": fit.pooled,
             "comparison": fit.comparison, "lugre": lugre, "dahl": dahl}
    assert {name: part.axis for name, part in parts.items()} == dict.fromkeys(parts, "rotary")
    texts = {}
    for name, part in parts.items():
        report = part.report() if hasattr(part, "report") else ""
        fig = part.plot()
        texts[name] = (report, json.dumps(part.to_dict()), figure_texts(fig))
        for text in texts[name]:
            assert not LINEAR_UNITS.findall(text), (name, LINEAR_UNITS.findall(text), text)
    report, _, drawn = texts["selection"]
    assert "RMS residual [N m]" in drawn and f"RMS {fit.selection.best.rms:.4g} N m  <- chosen" in report
    report, _, drawn = texts["knots"]
    assert " urad  S = " in report and " N m/rad  k = " in report and "[urad]" in drawn and "[N m]" in drawn
    assert "hysteresis 0.025 urad" in texts["reversals"][0] and "position [urad]" in texts["reversals"][2]
    assert "[urad]" in texts["pooled"][2] and "F_vc [N m]" in texts["pooled"][2]
    report, document, _ = texts["comparison"]
    assert "(RMSE [N m])" in report and "N m s/rad" in report
    assert json.loads(document)["fits"]["lugre"]["parameters"]["sigma_1"]["unit"] == "N m s/rad"
    report, document, drawn = texts["lugre"]
    units = {k: v["unit"] for k, v in json.loads(document)["parameters"].items()}
    assert units == {"sigma_0": "N m/rad", "sigma_1": "N m s/rad"} and "N m/rad" in report
    assert "friction [N m]" in drawn and "displacement [urad]" in drawn and "N m/rad" in drawn
    assert json.loads(texts["dahl"][1])["parameters"]["sigma_0"]["unit"] == "N m/rad"
    # the units= arguments still name another axis kind's units
    assert " um " in fit.knots.report(LINEAR) and "[[lugre]] RMSE" in lugre.report(LINEAR)
    assert lugre.to_dict(LINEAR)["parameters"]["sigma_0"]["unit"] == "N/m"
    # the same fit on the linear record names the linear units, which the pattern finds
    lin = fit_gms(measured_friction(exp.dataset, mass=20.0), Stribeck(), compare=False)
    assert LINEAR_UNITS.findall(lin.knots.report()) and LINEAR_UNITS.findall(figure_texts(lin.reversals.plot()))


# A linear unit in a text: N alone (not N m), N s/m, m/s, kg alone (not kg m^2), a number in m.
LINEAR_UNIT = r"(?<![\w/^])N(?! m)(?!\w)|(?<!\w)m/s\b|(?<![\w/])kg(?! m\^2)|\d m\b(?![/^])"


def linear_units(texts):
    """The linear units found in each text (none expected on a rotary axis)."""
    import re

    return {text: re.findall(LINEAR_UNIT, text) for text in texts if re.search(LINEAR_UNIT, text)}


def fit_texts(result):
    """Every text a static fit builds: the report, the model file's fit section and parameter notes."""
    doc = result.to_dict()
    notes = [p.get("note", "") for p in doc["parameters"].values()]
    return [result.report(), json.dumps(doc["fit"]), *notes, *result.summary.warnings]


def test_every_text_of_a_rotary_static_fit_names_rotary_units(tmp_path, capsys):
    """The uncertainty, identifiability, direction, validation and position-force texts of a joint's fit
    name N m, N m s/rad, rad/s and kg m^2 (the fits are unit-agnostic; the texts are built for the axis)."""
    from ident.data.realistic import realistic_record
    from ident.errors import FitError

    real = realistic_record("constant-velocity", seed=0).on_axis("rotary").dataset
    plain = generate("constant-velocity", seed=3).on_axis("rotary").dataset
    shape_held = fit_static(real)  # shape held, direction differs, scatter and drift, a position force warned
    held_texts = " ".join(fit_texts(shape_held))
    for expected in ("its disagreement with the coulomb-viscous fit", "the friction depends on the direction",
                     "F_s - F_c = ", "plateau-to-plateau scatter of", "slow drift of the torque of rms",
                     "position-periodic force"):
        assert expected in held_texts
    fits = {
        "shape held": shape_held.validate(plain),
        "position force": fit_static(real, asymmetric=True, position_force="auto"),
        "coulomb-viscous": fit_static(plain, model="coulomb-viscous"),
        "inverse dynamics": fit_static(plain, estimate_mass=True, offset=True),
    }
    assert "relative torque error" in fits["shape held"].report()
    assert "position force's uncertainty carried into the plateau means" in fits["position force"].report()
    assert any("(at a bound)" in line for line in fits["coulomb-viscous"].report().splitlines())
    for name, result in fits.items():
        assert result.axis == "rotary"
        assert linear_units(fit_texts(result)) == {}, name
    # the failure of an estimated inertia names its unit
    t = np.arange(0.0, 10.0, 1e-3)
    x = 1e-3 * np.sin(2 * np.pi * 0.5 * t)
    spring = Dataset(time=t, position=x, force=2e4 * x + 5.0 * np.sign(np.gradient(x, t)), source="spring.csv",
                     axis="rotary")
    with pytest.raises(FitError) as failed:
        fit_static(spring, estimate_mass=True, compare=False)
    assert "estimated inertia ended at its bound 1e-06 kg m^2" in str(failed.value)
    assert linear_units([str(failed.value)]) == {}
    # the command line writes the same words into the model file
    record = write_csv(real, tmp_path / "real_rot.csv")
    out = tmp_path / "sr.json"
    assert main(["fit-static", str(record), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["axis_kind"] == "rotary" and linear_units(doc["fit"]["warnings"]) == {}
    for warning in doc["fit"]["warnings"]:
        assert f"warning: {warning}" in printed

def _short_loop_records(folder):
    """The first 3 s of the frf record with its reference, as a linear axis' CSV (no units) and a joint's
    (rad, N m in the header), and a loop file for each (a PID at 20 Hz, drive gain 1 force unit per cmd)."""
    from dataclasses import replace

    exp = generate("frf")
    keep = slice(0, 3000)
    d = exp.dataset
    short = replace(d, time=d.time[keep], position=d.position[keep], force=d.force[keep],
                    reference=d.reference[keep], friction=None, velocity=None)
    paths = {}
    for axis in ("linear", "rotary"):
        csv = write_csv(replace(short, axis=axis), folder / f"{axis}.csv")
        header = next(line for line in csv.read_text().splitlines() if not line.startswith("#")).split(",")
        loop = folder / f"{axis}_loop.json"
        loop.write_text(json.dumps({
            "format": "ident-loop", "version": 1, "controller": {"name": "pid", "gains": {"bandwidth": 20}},
            "drive_gain": {"value": 1.0, "unit": ("N m" if axis == "rotary" else "N") + "/cmd"},
            "columns": dict(zip(("time", "position", "command", "reference"), header))}))
        paths[axis] = (csv, loop)
    return paths


def test_closed_loop_fit_of_a_joint_names_rotary_units_and_predicts_on_its_record(tmp_path, capsys):
    """The closed-loop fit is unit-agnostic: a joint's record (rad, N m headers) gives the linear record's
    numbers, reported and written in rad, N m and kg m^2 with axis_kind rotary, and predict takes the model
    on the joint's record; linear units with --rotary are refused in one line."""
    from ident.fitting.closed_loop import fit_closed_loop

    paths = _short_loop_records(tmp_path)
    lin = fit_closed_loop(*paths["linear"], models=("symmetric",))
    rot = fit_closed_loop(*paths["rotary"], models=("symmetric",))
    assert (lin.axis, rot.axis) == ("linear", "rotary")
    assert lin.best.values == rot.best.values and lin.best.stderr == rot.best.stderr
    report = rot.report()
    assert "axis: rotary (angle rad, velocity rad/s, torque N m, inertia kg m^2)" in report
    assert " kg m^2 moment of inertia of the joint" in report and "N m s/rad" in report
    assert f"rmse {rot.rmse:.4g} N m" in report and "|measured torque| <= " in report
    assert " kg  " not in report and " N s/m" not in report and " N\n" not in report
    assert " kg  " in lin.report() and "axis:" not in lin.report()
    doc, doc_lin = rot.to_dict(), lin.to_dict()
    assert doc["axis_kind"] == "rotary" and "axis_kind" not in doc_lin
    assert {k: v["unit"] for k, v in doc["parameters"].items()} == {
        "F_c": "N m", "sigma_2": "N m s/rad", "mass": "kg m^2", "offset": "N m"}
    assert doc["parameters"]["mass"]["description"] == "moment of inertia of the joint"
    fig = rot.plot()
    labels = [(a.get_xlabel(), a.get_ylabel()) for a in fig.axes]
    assert ("simulated torque [N m]", "measured torque [N m]") in labels
    assert ("velocity [rad/s]", "friction [N m]") in labels and ("time [s]", "measured - simulated [N m]") in labels
    assert not any("[N]" in x or "[N]" in y or "m/s" in x for x, y in labels)
    import matplotlib.pyplot as plt

    plt.close(fig)
    # the command: --rotary with a loop file without units is a joint's fit; its model predicts on the joint
    csv, loop = paths["rotary"]
    out = tmp_path / "cl.json"
    assert main(["fit-static", str(csv), "--closed-loop", str(loop), "--model", "coulomb-viscous", "--out",
                 str(out)]) == 0
    assert read_model(out).axis == "rotary"
    assert main(["predict", str(out), str(csv), "--out", str(tmp_path / "p.csv")]) == 0
    capsys.readouterr()
    lin_csv, lin_loop = paths["linear"]
    doc = json.loads(lin_loop.read_text())
    bare = tmp_path / "bare_loop.json"
    bare.write_text(json.dumps(dict(doc, drive_gain=1.0)))
    assert main(["fit-static", str(lin_csv), "--closed-loop", str(bare), "--rotary", "--model", "coulomb-viscous",
                 "--out", str(tmp_path / "cl2.json")]) == 0
    assert read_model(tmp_path / "cl2.json").axis == "rotary"
    capsys.readouterr()
    assert main(["fit-static", str(lin_csv), "--closed-loop", str(lin_loop), "--rotary", "--out",
                 str(tmp_path / "cl3.json")]) == 2
    assert _one_error_line(capsys).endswith(": the drive gain is in N/cmd, a gain of a linear axis, but --rotary "
                                            "declares a rotary record: give the drive gain in N m/cmd")

"""``ident validate`` and ``ident tune`` on a joint's model files (rad, N m, kg m^2).

The closed loop is unit-agnostic: two joints tracing a circle in joint space give the
numbers of two linear axes with the same values, so a rotary model file fitted on a joint's
record and the same file relabelled linear must give the same metrics, with only the names
of the units changed (rad, N m against m, N); files of mixed axis kinds are refused in one
line (exit 2) before any simulation.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ident.cli import main
from ident.data.generators import generate
from ident.fitting.static import fit_static
from ident.modelfile import document_on_axis, model_to_dict, write_model
from ident.simulation.replay import LoopProperties
from ident.validation.run import loop_dict

FAST = ["--radius", "0.01", "--frequency", "0.5", "--sample-time", "2e-4"]
RUNS = ["--controller", "pid", "--compare", "smc-pseudo+ff", "--duration", "4"]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A static map fitted on a joint's constant-velocity record (rotary model file), its linear
    relabel, and a plant file of each kind with the generator's inertia (mass)."""
    folder = tmp_path_factory.mktemp("vrot")
    exp = generate("constant-velocity", seed=3)
    fit = fit_static(exp.on_axis("rotary").dataset, compare=False)
    doc = fit.to_dict()
    assert doc["axis_kind"] == "rotary"
    paths = {"rot": folder / "static_rot.json", "lin": folder / "static_lin.json",
             "plant_rot": folder / "plant_rot.json", "plant_lin": folder / "plant_lin.json"}
    write_model(paths["rot"], doc)
    write_model(paths["lin"], document_on_axis(doc, "linear"))
    plant = {"mass": exp.truth["parameters"]["mass"]["value"], "damping": 0.0}
    write_model(paths["plant_rot"], model_to_dict(None, plant=plant, axis="rotary"))
    write_model(paths["plant_lin"], model_to_dict(None, plant=plant))
    return folder, paths


def _validate(paths, kind, out, *extra):
    return main(["validate", "--model", str(paths[kind]), "--plant-params", str(paths[f"plant_{kind}"]), *RUNS,
                 *FAST, *extra, "--out", str(out)])


def test_rotary_validation_same_numbers_rotary_units(files, capsys):
    folder, paths = files
    assert _validate(paths, "lin", folder / "v_lin") == 0
    printed_lin, said_lin = capsys.readouterr()
    assert _validate(paths, "rot", folder / "v_rot") == 0
    printed_rot, said_rot = capsys.readouterr()
    # A static map as the plant (stepped exactly, it sticks): no warning on either axis kind.
    for said in (said_lin, said_rot):
        assert [line for line in said.splitlines() if "warning" in line] == []
    lin = json.loads((folder / "v_lin" / "metrics.json").read_text())
    rot = json.loads((folder / "v_rot" / "metrics.json").read_text())
    assert list(rot) == list(lin) == ["pid", "smc-pseudo+ff"]
    for label in lin:
        assert "axis_kind" not in lin[label] and rot[label].pop("axis_kind") == "rotary"
        # every key kept, in its place; the unit names of the axis kind
        assert list(rot[label]) == list(lin[label])
        lengths = ("rms_error", "max_error", "glitches", "glitch_mean", "rms_error_x", "rms_error_y",
                   "max_error_x", "max_error_y", "contour_rms", "contour_max", "glitch_per_revolution")
        assert lin[label]["units"] == {**dict.fromkeys(lengths, "m"), "chattering": "N", "control_effort": "N",
                                       "glitch_reduction_pct": "%"}
        assert rot[label]["units"] == {**dict.fromkeys(lengths, "rad"), "chattering": "N m", "control_effort": "N m",
                                       "glitch_reduction_pct": "%"}
        # the same numbers: the loop does not know the units
        for key in lin[label]:
            if key not in ("units", "axes"):
                assert rot[label][key] == lin[label][key], key
        for axis in ("x", "y"):
            a_lin, a_rot = lin[label]["axes"][axis], rot[label]["axes"][axis]
            assert {k: v for k, v in a_rot.items() if k != "sources"} == \
                {k: v for k, v in a_lin.items() if k != "sources"}
    report_lin, report_rot = ("".join(line for line in (folder / run / "report.txt").read_text().splitlines(True)
                                      if not line.startswith("warning: ")) for run in ("v_lin", "v_rot"))
    assert report_rot in printed_rot and report_lin in printed_lin
    # the table after the notes: its header line, its units line, its rows
    table_rot, table_lin = (text[text.index("\nrun ") + 1:] for text in (report_rot, report_lin))
    head_rot = table_rot.splitlines()[1]
    assert head_rot.split() == ["[urad]", "[urad]", "rms", "[urad]", "mean[urad]", "[%]", "[N", "m]", "[N", "m]"]
    assert table_lin.splitlines()[1].split() == ["[um]", "[um]", "rms", "[um]", "mean[um]", "[%]", "[N]", "[N]"]
    # two revolutions: the per-revolution glitches in urad on the joint
    assert "per rev [urad]:" in report_rot and "per rev [um]:" in report_lin
    assert "[um]" not in report_rot and "[N]" not in report_rot
    # the rows hold the same numbers
    assert [line.replace("[urad]", "[um]").split() for line in table_rot.splitlines()[2:]] == \
        [line.split() for line in table_lin.splitlines()[2:]]
    assert "axis: rotary (angle rad, velocity rad/s, torque N m, inertia kg m^2): two joints" in printed_rot
    assert "N m s/rad" in printed_rot and "axis:" not in printed_lin and " kg and damping" in printed_lin


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_mixed_axis_kinds_refused_before_any_run(files, capsys, tmp_path):
    _, paths = files
    rot, lin, plant_rot, plant_lin = (str(paths[k]) for k in ("rot", "lin", "plant_rot", "plant_lin"))
    ref_m = tmp_path / "ref_m.csv"
    ref_m.write_text("time [s],position [m]\n" + "".join(f"{i * 0.01:.2f},{0.01 * (i % 50 - 25) ** 2 / 625}\n"
                                                          for i in range(400)))
    cases = [
        (["--model", rot, "--plant-params", plant_lin], "is of a rotary axis (rad, N m) but plant file"),
        (["--model", lin, "--plant-params", plant_rot], "is of a linear axis (m, N) but plant file"),
        (["--model", rot, "--plant-params", plant_rot, "--plant-model", lin], "but plant model"),
        (["--model-x", rot, "--plant-params-x", plant_rot, "--model-y", lin, "--plant-params-y", plant_lin],
         "the x axis' model file"),
        (["--model", rot, "--plant-params", plant_rot, "--reference", str(ref_m)], "but reference file"),
    ]
    for i, (argv, expected) in enumerate(cases):
        out = tmp_path / f"out{i}"
        assert main(["validate", *argv, "--controller", "pid", *FAST, "--out", str(out)]) == 2, argv
        line = _one_error_line(capsys)
        assert expected in line and "give the files of one axis kind" in line, line
        assert not out.exists()
    assert main(["tune", "--controller", "pid", "--model", rot, "--plant-params", plant_lin,
                 "--out", str(tmp_path / "t")]) == 2
    assert "is of a rotary axis" in _one_error_line(capsys) and not (tmp_path / "t").exists()


def test_rotary_tune_names_rotary_units(files, capsys):
    folder, paths = files
    out = folder / "tune_rot"
    assert main(["tune", "--controller", "pid", "--model", str(paths["rot"]), "--plant-params",
                 str(paths["plant_rot"]), "--frequency", "0.5", "--duration", "0.5", "--sample-time", "2e-4",
                 "--out", str(out)]) == 0
    doc = json.loads((out / "tuned.json").read_text())
    assert doc["axis_kind"] == "rotary"
    assert doc["metrics"]["units"] == {"glitch_mean": "rad", "chattering": "N m", "peak_force": "N m",
                                       "rms_error": "rad", "max_error": "rad"}
    assert doc["limits"]["units"] == {"max_chattering": "N m", "force_limit": "N m"}
    printed = capsys.readouterr().out
    assert "glitch [urad]" in printed and "peak torque [N m]" in printed and "motor torque 400 N m" in printed
    assert "motor force" not in printed and "peak F" not in printed
    # a limit refused in the joint's unit, once the model file has told the axis kind (before any simulation)
    assert main(["tune", "--controller", "pid", "--model", str(paths["rot"]), "--plant-params",
                 str(paths["plant_rot"]), "--max-chattering", "-1", "--out", str(folder / "t2")]) == 2
    assert _one_error_line(capsys) == ("ident tune: error: --max-chattering must be a finite positive number [N m]. "
                                       "Got -1.0 instead.")
    assert not (folder / "t2").exists()


def test_loop_properties_name_the_drive_gain_per_axis_kind():
    props = LoopProperties(35.0, 10.0, 1, (1.0,))
    assert loop_dict(props, "loop.json")["units"]["drive_gain"] == "N/cmd"
    assert loop_dict(props, "loop.json", "rotary")["units"]["drive_gain"] == "N m/cmd"


def test_rotary_figures_name_rotary_units(files):
    """The overview and the sweep figure of a joint say mrad, urad and N m; a linear axis mm, um and N."""
    from ident.validation.build import ScenarioOptions
    from ident.validation.plots import plot_sweep, plot_validation
    from ident.validation.run import validate
    from ident.validation.sweep import SweepResult

    _, paths = files

    def labels(fig):
        return " ".join(t for ax in fig.axes for t in (ax.get_xlabel(), ax.get_ylabel(), ax.get_title()))

    for kind, (small, large, force) in (("rot", ("urad", "mrad", "N m")), ("lin", ("um", "mm", "N"))):
        options = ScenarioOptions(radius=0.01, frequency=0.5, sample_time=2e-4, duration=2.0)
        result = validate(paths[kind], "pid", options=options, plant_params=paths[f"plant_{kind}"]).result
        text = labels(plot_validation(result))
        assert f"x [{large}]" in text and f"contour error [{small}]" in text and f"glitch height [{small}]" in text
        assert f"x [{force}]" in text
        assert ("motor torque" in text) == (kind == "rot")
        sweep = labels(plot_sweep(SweepResult("bandwidth", "Hz", (1.0,), result)))
        assert f"glitch mean [{small}]" in sweep and f"chattering [{force}]" in sweep
        if kind == "rot":
            assert "[um]" not in text + sweep and "[mm]" not in text and "[N]" not in text + sweep


def test_rotary_monte_carlo_same_draws_rotary_units(files, capsys):
    """``--monte-carlo`` on a joint: the same plants and percentiles as its linear relabel, its
    block's units, the report's columns and the figure's labels in rad (urad) and N m."""
    folder, paths = files
    blocks, printed = {}, {}
    for kind in ("lin", "rot"):
        out = folder / f"mc_{kind}"
        assert _validate(paths, kind, out, "--monte-carlo", "3") == 0
        printed[kind] = capsys.readouterr().out
        blocks[kind] = {label: run["monte_carlo"]
                        for label, run in json.loads((out / "metrics.json").read_text()).items()}
    for label, block in blocks["rot"].items():
        lin = blocks["lin"][label]
        assert lin.pop("units") == {"glitch_mean": "m", "rms_error": "m", "chattering": "N"}
        assert block.pop("units") == {"glitch_mean": "rad", "rms_error": "rad", "chattering": "N m"}
        assert block == lin
    table = printed["rot"][printed["rot"].index("monte carlo:"):]
    assert "[urad]" in table and "[N m]" in table and "[um]" not in table


def test_option_messages_name_both_units_before_the_axis_is_known(files, capsys):
    """validate checks its options before any file is read: a bad radius, encoder, noise, gain or
    force limit is refused in one line naming the unit of both axis kinds (on a joint's files too),
    and a +rc run without --duration says that the default is one revolution, not a Python None."""
    folder, paths = files
    cases = [
        (["--controller", "pid", "--radius", "-1"], "--radius must be a finite positive number [m; rad on a rotary "
                                                    "axis]. Got -1.0 instead."),
        (["--controller", "pid", "--encoder", "-1"], "--encoder must be a finite non-negative number [m; rad on a "
                                                     "rotary axis]. Got -1.0 instead."),
        (["--controller", "pid", "--noise", "-1"], "--noise must be a finite non-negative number [m; rad on a "
                                                   "rotary axis]. Got -1.0 instead."),
        (["--controller", "smc-pseudo", "--K", "-1"], "--K must be positive and finite [N; N m on a rotary axis]. "
                                                      "Got -1.0 instead."),
        (["--controller", "smc-pseudo", "--delta", "-1"], "--delta must be positive and finite [m/s; rad/s on a "
                                                          "rotary axis]. Got -1.0 instead."),
        (["--controller", "pid", "--force-limit", "-1"], "--force-limit must be a finite positive number [N; N m on "
                                                         "a rotary axis]. Got -1.0 instead."),
        (["--controller", "pid+rc"], "--duration must cover at least 2 revolutions for repetitive control (20 s at "
                                     "0.1 Hz). Got the default of one revolution instead."),
    ]
    for argv in cases:
        out = folder / "v_bad"
        assert main(["validate", "--model", str(paths["rot"]), "--plant-params", str(paths["plant_rot"]), *argv[0],
                     "--out", str(out)]) == 2
        assert _one_error_line(capsys) == "ident validate: error: " + argv[1]
        assert not out.exists()


def test_a_linear_loop_file_is_refused_for_a_joints_circle_test(files, capsys):
    # The EMPS loop file's drive gain is in N/V, a linear axis' gain: for a joint's model file the
    # circle test refuses it in one line before any simulation, as a replay does.
    folder, paths = files
    loop = Path(__file__).resolve().parents[1] / "data" / "emps" / "loop.json"
    assert _validate(paths, "rot", folder / "v_loop", "--loop", str(loop)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"ident validate: error: {loop}: its units are a linear axis' (the drive gain or the columns), "
                   "the model file's a rotary axis': give the loop file's units of a rotary axis (the drive gain "
                   "in N m/V)"]
    assert not (folder / "v_loop").exists()
    assert _validate(paths, "lin", folder / "v_loop_lin", "--loop", str(loop)) == 0

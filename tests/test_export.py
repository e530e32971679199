"""``ident export``: the generated C99, compiled with the system compiler, against the Python kernels."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ident.cli import main
from ident.errors import InputError
from ident.export import EXPORT_KINDS, HEADER_NAME, SOURCE_NAME, export_c, kernel_section
from ident.export.c99 import STEP_STATE, step_cost
from ident.kernels import friction as kernels
from ident.kernels import native
from ident.kernels.layout import FRICTION
from ident.modelfile import model_to_dict, write_model
from ident.models import (
    GMS,
    AsymmetricStribeck,
    Bristle,
    CoulombViscous,
    Dahl,
    LuGre,
    MaxwellSlip,
    Stribeck,
)
from ident.models.position import PeriodicForce, PositionDependent, TabulatedForce

ASYMMETRIC = AsymmetricStribeck(Stribeck(20.0, 25.0, 2e-3, 2.0, 50.0), Stribeck(14.0, 19.0, 3e-3, 1.4, 35.0))

MODELS = {
    "stribeck": Stribeck(),
    "stribeck-asymmetric": ASYMMETRIC,
    "stribeck-delta-1.5": Stribeck(20.0, 25.0, 2e-3, 1.5, 50.0),
    "coulomb-viscous": CoulombViscous(20.0, 200.0),
    "dahl": Dahl(),
    "dahl-delta-0.5": Dahl(sigma_0=5e6, delta_d=0.5, static=ASYMMETRIC),
    "dahl-delta-2": Dahl(sigma_0=5e6, delta_d=2.0),
    "lugre": LuGre(),
    "lugre-asymmetric": LuGre(static=ASYMMETRIC),
    "maxwell-slip": MaxwellSlip(),
    "gms": GMS(),
    "gms-asymmetric": GMS(k=(1e7, 2e6, 4e5), alpha=(0.5, 0.3, 0.2), C=1500.0, static=ASYMMETRIC),
    "bristle": Bristle(),
    # A position force integrates the position in the kernel state from x0.
    "gms-periodic-position": PositionDependent(GMS(), PeriodicForce()),
    "stribeck-table-position": PositionDependent(ASYMMETRIC, TabulatedForce((-1e-3, 0.0, 2e-3), (0.4, -0.2, 0.3))),
}

DRIVER = r"""
#include <stdio.h>
#include "ident_friction.h"

/* Reads n, then n lines "velocity dt"; prints the force after each step. */
int main(void)
{
    ident_friction_state s;
    ident_friction_init(&s);
    long n = 0;
    if (scanf("%ld", &n) != 1) {
        return 1;
    }
    for (long j = 0; j < n; j++) {
        double v, dt;
        if (scanf("%lf %lf", &v, &dt) != 2) {
            return 1;
        }
        printf("%.17g\n", ident_friction_step(&s, v, dt));
    }
    return 0;
}
"""


def velocity_sequence(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Nested reversals (pre-sliding), rests, a slow Stribeck sweep and fast sliding; uneven steps."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 4.0, 1201)
    v = 2e-5 * np.sin(2 * np.pi * 2.0 * t) * np.exp(-t)  # reversals of decreasing amplitude
    v[300:330] = 0.0  # a rest
    v[400:700] = np.linspace(-5e-3, 8e-3, 300)  # through zero and the Stribeck region
    v[700:800] = 0.2  # fast sliding: the Stribeck term underflows
    v[800:900] = -0.15
    dt = np.full(len(v), 1e-3) * rng.uniform(0.5, 1.5, len(v))
    dt[500:520] = 1e-3  # repeated (s, dt): the cached relaxation factor
    return v, dt


def compile_and_run(folder: Path, v: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """Compile the exported files with a small driver (strict C99) and step it over (v, dt)."""
    cc = native.compiler()
    if cc is None:
        pytest.skip("no C compiler (cc/gcc, or IDENT_CC)")
    (folder / "main.c").write_text(DRIVER, encoding="utf-8")
    exe = folder / "drive"
    flags = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-ffp-contract=off"]
    build = subprocess.run([*cc, *flags, "-o", str(exe), str(folder / "main.c"), str(folder / SOURCE_NAME), "-lm"],
                           capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    lines = [str(len(v))] + [f"{a!r} {b!r}" for a, b in zip(v.tolist(), dt.tolist())]
    run = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True, text=True, check=True)
    return np.array([float(x) for x in run.stdout.split()])


def reference(model, v: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """The project's Python kernel driven over the same sequence from the model's initial state."""
    kind, p, st = model.kernel()
    return np.array(kernels.drive(kind, p, list(st), v.tolist(), dt.tolist()))


@pytest.mark.parametrize("label", list(MODELS))
def test_exported_c_matches_python(label, tmp_path, capsys):
    model = MODELS[label]
    path = tmp_path / "model.json"
    write_model(path, model_to_dict(model))
    out = tmp_path / "c"
    assert main(["export", str(path), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [SOURCE_NAME, HEADER_NAME]
    v, dt = velocity_sequence()
    got = compile_and_run(out, v, dt)
    want = reference(model, v, dt)
    scale = np.max(np.abs(want))
    assert scale > 1.0  # the sequence produces friction
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * scale)
    # the model's own simulation API (compiled or Python backend) gives the same numbers
    t = np.concatenate([[0.0], np.cumsum(dt)])
    sim = model.simulate_velocity(t, np.append(v, v[-1])).force[1:]
    np.testing.assert_allclose(got, sim, rtol=1e-9, atol=1e-9 * scale)


def test_every_exportable_kind_is_covered():
    kinds = {FRICTION[name].kind for name in EXPORT_KINDS}
    covered = {model.kernel()[0] for model in MODELS.values()}
    assert covered == kinds
    assert set(EXPORT_KINDS) <= set(FRICTION)
    assert any(m.kernel()[1][:5] != m.kernel()[1][5:10] for m in MODELS.values())


def test_shipped_gms_model_bit_for_bit(tmp_path):
    """The shipped GMS model file: with -ffp-contract=off the numbers are the compiled kernel's, bit for
    bit (the same text, its own exp and pow), and within rounding of the Python kernel's."""
    shipped = Path(__file__).resolve().parents[1] / "fitting" / "gms.json"
    if not shipped.exists():
        pytest.skip("no shipped fitting/gms.json")
    from ident.modelfile import read_model

    model = read_model(shipped).model
    assert main(["export", str(shipped), "--out", str(tmp_path)]) == 0
    v, dt = velocity_sequence(seed=3)
    got = compile_and_run(tmp_path, v, dt)
    want = reference(model, v, dt)
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13 * np.max(np.abs(want)))
    lib = native.load()
    if lib is not None:
        kind, p, st = model.kernel()
        assert np.array_equal(got, lib.drive(kind, p, list(st), v, dt, 1)[1:])


def test_no_allocation_fixed_size_and_libm_only():
    for model in MODELS.values():
        result = export_c(model)
        text = result.header + result.source
        assert not re.search(r"\b(malloc|calloc|realloc|free|alloca)\s*\(", text)
        assert set(re.findall(r"#include\s*[<\"]([^>\"]+)[>\"]", text)) == {"math.h", HEADER_NAME}
        size = int(re.search(r"#define IDENT_FRICTION_STATE_SIZE (\d+)", result.header).group(1))
        assert size == max(len(model.kernel()[2]), 1) == result.state_size
        assert "double state[IDENT_FRICTION_STATE_SIZE];" in result.header
        # the struct's other doubles, counted in the report's size
        struct = result.header[result.header.index("typedef struct {"):result.header.index("} ident_friction_state;")]
        others = sum(len(line.split("/*")[0].split("double", 1)[1].split(",")) for line in struct.splitlines()
                     if line.strip().startswith("double") and "state[" not in line)
        assert others == STEP_STATE and f"state: {size + others} doubles" in result.report()
        assert f"{result.cost.flops} floating-point" in result.header
        assert json.loads(json.dumps(result.to_dict()))["step"]["libm_calls"] == result.cost.libm
        assert result.model in result.report()


def test_the_kernels_are_embedded_not_rewritten():
    """The generated source holds the compiled backend's friction functions verbatim."""
    section = kernel_section()
    source = export_c(GMS()).source
    assert section in source
    for name in ("stribeck_level", "gms_core", "lugre_step", "dahl_step", "bristle_step", "maxwell_slip_step"):
        assert f" {name}(" in section
    assert "pid_step" not in source and "ident_closed_loop" not in source
    with pytest.raises(RuntimeError, match="friction-kernel section"):
        kernel_section("int main(void) { return 0; }")


def test_step_cost_grows_with_the_elements():
    assert step_cost("gms", 8).flops - step_cost("gms", 4).flops == 4 * 12
    assert step_cost("bristle", 20).libm == 20
    assert step_cost("gms", 4).cycles() == 4 * step_cost("gms", 4).flops  # the own exp and pow: operations
    assert step_cost("dahl", 0).libm == 2 and step_cost("lugre", 0).libm == 1 and step_cost("static", 0).libm == 0


def test_library_refuses_what_is_not_a_friction_model():
    with pytest.raises(InputError, match="^The 'model' parameter must be a friction model"):
        export_c("gms")  # type: ignore[arg-type]

    class Positional:
        MODEL = "position"

        def kernel(self):
            return 99, [0.0] * 10, []

    with pytest.raises(InputError, match="^The 'model' parameter must have a kernel of kind static, .*Got kind '99'"):
        export_c(Positional())  # type: ignore[arg-type]


def _one_line_exit_2(argv, capsys, match):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert re.search(match, err), err


def test_bad_input_one_line_exit_2(tmp_path, capsys):
    not_model = tmp_path / "data.json"
    not_model.write_text('{"time": [0, 1]}', encoding="utf-8")
    plant = tmp_path / "plant.json"
    write_model(plant, model_to_dict(None, plant={"mass": 20.0, "damping": 0.0}))
    good = tmp_path / "gms.json"
    write_model(good, model_to_dict(GMS()))
    a_file = tmp_path / "taken"
    a_file.write_text("x", encoding="utf-8")
    out = tmp_path / "out"
    _one_line_exit_2(["export", str(not_model), "--out", str(out)], capsys, "not an ident model file")
    _one_line_exit_2(["export", str(plant), "--out", str(out)], capsys, "no friction model to export")
    _one_line_exit_2(["export", str(tmp_path / "missing.json"), "--out", str(out)], capsys, "not found")
    _one_line_exit_2(["export", str(good), "--out", str(a_file)], capsys, "not a folder")
    _one_line_exit_2(["export", str(good)], capsys, "--out")
    assert not out.exists()
    assert a_file.read_text(encoding="utf-8") == "x"


def test_out_checked_before_reading_the_model(tmp_path, capsys):
    """A bad --out is refused even when the model file is bad too (checked before any work)."""
    a_file = tmp_path / "taken"
    a_file.write_text("x", encoding="utf-8")
    _one_line_exit_2(["export", str(tmp_path / "missing.json"), "--out", str(a_file)], capsys, "--out")


def test_all_or_nothing(tmp_path, monkeypatch, capsys):
    """A failure while writing leaves neither file."""
    good = tmp_path / "gms.json"
    write_model(good, model_to_dict(GMS()))
    out = tmp_path / "out"
    out.mkdir()
    calls = []

    def failing_write_text(self, *args, **kwargs):
        calls.append(self)
        if len(calls) == 2:
            raise OSError("disk full")
        return original(self, *args, **kwargs)

    original = Path.write_text
    monkeypatch.setattr(Path, "write_text", failing_write_text)
    with pytest.raises(OSError, match="disk full"):
        main(["export", str(good), "--out", str(out)])
    monkeypatch.setattr(Path, "write_text", original)
    assert list(out.iterdir()) == []


def test_exported_c_gives_the_numbers_of_predict(tmp_path):
    """The shipped GMS model along a record: the compiled export driven at predict's velocity and
    sample intervals (the first sample a step of zero length) gives predict's friction column."""
    from ident.modelfile import read_model
    from ident.validation.predict import load_prediction_record, predict

    root = Path(__file__).resolve().parents[1]
    model = read_model(root / "fitting" / "gms.json").model
    record = load_prediction_record(root / "data" / "presliding_heldout.csv")
    pred = predict(model, record)
    n = 3000
    v = pred.velocity[:n]
    dt = np.concatenate([[0.0], np.diff(pred.time[:n])])
    for name, text in export_c(model).files().items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    got = compile_and_run(tmp_path, v, dt)
    want = pred.friction[:n]
    assert np.max(np.abs(got - want)) <= 1e-9 * np.max(np.abs(want))


POSITION_DRIVER = r"""
#include <stdio.h>
#include "ident_friction.h"

/* Reads x0 and n, then n lines "position dt"; prints the force after each step. */
int main(void)
{
    ident_friction_state s;
    ident_friction_init(&s);
    double x0 = 0.0;
    long n = 0;
    if (scanf("%lf %ld", &x0, &n) != 2) {
        return 1;
    }
    ident_friction_set_position(&s, x0);
    for (long j = 0; j < n; j++) {
        double x, dt;
        if (scanf("%lf %lf", &x, &dt) != 2) {
            return 1;
        }
        printf("%.17g\n", ident_friction_step_position(&s, x, dt));
    }
    return 0;
}
"""


def test_position_model_driven_by_position_gives_predict(tmp_path):
    """A GMS with cogging exported, driven by a record's positions: predict's total (friction +
    g at the record's position), the velocity from position differences."""
    from ident.data.dataset import Columns
    from ident.validation.predict import predict

    cc = native.compiler()
    if cc is None:
        pytest.skip("no C compiler (cc/gcc, or IDENT_CC)")
    model = PositionDependent(GMS(), PeriodicForce(pitch=0.024, harmonics=(1, 2), amplitude=(2.4, 0.9),
                                                    phase=(0.6, 2.3)))
    t = np.arange(0.0, 4.0, 1e-3)
    x = 0.011 + 2e-3 * np.sin(2 * np.pi * 0.5 * t) + 1e-5 * np.sin(2 * np.pi * 7.0 * t)
    pred = predict(model, Columns({"time": t, "position": x}, source="synthetic"))
    for name, text in export_c(model).files().items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    (tmp_path / "main.c").write_text(POSITION_DRIVER, encoding="utf-8")
    exe = tmp_path / "drive"
    flags = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-ffp-contract=off"]
    subprocess.run([*cc, *flags, "-o", str(exe), str(tmp_path / "main.c"), str(tmp_path / SOURCE_NAME), "-lm"],
                   check=True, capture_output=True)
    # Sample 0 is a step of zero length at x[0] (predict sets the model in motion at v[0] there).
    dt = np.concatenate([[0.0], np.diff(t)])
    lines = [f"{float(x[0])!r} {len(t)}"] + [f"{a!r} {b!r}" for a, b in zip(x.tolist(), dt.tolist())]
    run = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True, text=True, check=True)
    got = np.array([float(w) for w in run.stdout.split()])
    scale = np.max(np.abs(pred.total))
    assert scale > 10.0
    np.testing.assert_allclose(got[1:], pred.total[1:], rtol=1e-9, atol=1e-9 * scale)


def test_the_header_names_each_parameters_unit_and_meaning_and_integers_as_integers() -> None:
    from ident.export.c99 import export_c
    from ident.models import GMS, PeriodicForce, PositionDependent

    header = export_c(GMS()).header
    for name, unit in (("F_c", "N"), ("v_s", "m/s"), ("sigma_2", "N s/m"), ("k", "N/m"), ("W", "N"), ("C", "N/s")):
        assert f" *   {name} [{unit}] = " in header, name
    assert " *       Coulomb friction level in gross sliding" in header
    cogging = export_c(PositionDependent(GMS(), PeriodicForce(0.012, (1, 2), (1.5, 0.5), (0.4, 2.0)))).header
    assert " *   position_harmonic [-] = 1, 2\n" in cogging and " *   position_pitch [m] = 0.012\n" in cogging
    rotary = export_c(GMS(), axis="rotary").header
    assert " *   F_c [N m] = " in rotary and " *   v_s [rad/s] = " in rotary


# The interface comments of a linear export, as they were before rotary exports named their units.
LINEAR_INTERFACE_LINES = (
    " * returns the friction force [N] at the end of a step of dt [s] at constant velocity [m/s]",
    "    double v_pos, v_neg;                    /* speeds where the Stribeck term is exactly 0 [m/s] */",
    "    double decay_s, decay_dt, decay;        /* last relaxation factor and its (s [N], dt [s]) */",
)
LINEAR_POSITION_LINES = (
    "    double state[IDENT_FRICTION_STATE_SIZE]; /* the position [m], then the inner model's state */",
    "/* Advance the state over dt [s] at constant velocity [m/s]; friction force [N] at the end,",
    "/* The model has a position force g(x): the state carries the position [m], which",
    "/* Advance to the measured position [m] over dt [s] (velocity (position - previous) / dt,",
    " * 0 when dt is 0); friction force with g at that position [N]. */",
)


def test_rotary_export_names_rotary_units_and_the_linear_one_is_unchanged(tmp_path, capsys):
    """A rotary model file's export says rad, rad/s and N m (torque) wherever the linear one says m, m/s, N."""
    linear_units = re.compile(r" \[(?:N|m|m/s|N/m|N s/m|N/s)\]")
    cogging = PositionDependent(GMS(), PeriodicForce())
    step = "/* Advance the state over dt [s] at constant velocity [m/s]; friction force [N] at the end. */"
    for model, extra in ((GMS(), (step,)), (cogging, LINEAR_POSITION_LINES)):
        linear = export_c(model, source="m.json")
        lines = linear.header.splitlines()
        for line in LINEAR_INTERFACE_LINES + extra:
            assert line in lines, line
        assert kernel_section() in linear.source and "rotary" not in linear.header + linear.source
        rotary = export_c(model, source="m.json", axis="rotary")
        assert linear_units.findall(rotary.header) == [] and linear_units.findall(rotary.source) == []
        assert " * axis: rotary (angle rad, velocity rad/s, torque N m, inertia kg m^2)." in rotary.header
        assert " * returns the friction torque [N m] at the end of a step of dt [s] at constant velocity [rad/s]" \
            in rotary.header
        assert "exactly 0 [rad/s] */" in rotary.header and "(s [N m], dt [s]) */" in rotary.header
        assert "velocity [rad/s]; friction torque [N m] at the end" in rotary.header
        assert "F_c exactly [rad/s] (exact_level_speed)" in rotary.source
        # the same code and numbers: only comments differ
        strip = re.compile(r"/\*.*?\*/", re.S)
        assert strip.sub("", rotary.header) == strip.sub("", linear.header)
        assert strip.sub("", rotary.source) == strip.sub("", linear.source)
    assert "the angle [rad], then" in export_c(cogging, axis="rotary").header
    # through the command, from a model file of a rotary axis
    model_file = tmp_path / "joint.json"
    write_model(model_file, model_to_dict(GMS(), axis="rotary"))
    assert main(["export", str(model_file), "--out", str(tmp_path / "c")]) == 0
    capsys.readouterr()
    header = (tmp_path / "c" / HEADER_NAME).read_text(encoding="utf-8")
    assert header == export_c(GMS(), source="joint.json", axis="rotary").header
    comments = "\n".join(re.findall(r"/\*.*?\*/", header, flags=re.S))
    for unit in ("[m/s]", "[N]", "[m]"):
        assert unit not in comments, unit
    assert "[rad/s]" in comments and "[N m]" in comments and "torque" in comments


def test_plot_draws_the_exported_steps_friction(tmp_path, capsys):
    """--plot: the steady-sliding map and a slow cycle from rest, the model's own numbers, in the axis' units;
    a --plot of another kind is refused before anything is written."""
    from ident.models import GMS

    model = GMS()
    fig = export_c(model).plot()
    left, right = fig.axes[:2]
    v, F = left.get_lines()[0].get_data()
    np.testing.assert_allclose(F, model.steady_state(np.asarray(v) * 1e-3), rtol=1e-12)
    x, F = right.get_lines()[0].get_data()
    assert F[0] == 0.0 and abs(float(np.max(F)) - model.steady_state(np.array([1e-9]))[0]) < 0.2 * float(np.max(F))
    assert (left.get_xlabel(), right.get_xlabel()) == ("velocity [mm/s]", "displacement [um]")
    joint = export_c(model, axis="rotary").plot()
    assert (joint.axes[0].get_xlabel(), joint.axes[1].get_ylabel()) == ("velocity [mrad/s]", "friction [N m]")
    shipped = Path(__file__).resolve().parents[1] / "fitting" / "gms.json"
    assert main(["export", str(shipped), "--out", str(tmp_path / "c"), "--plot", str(tmp_path / "f.png")]) == 0
    assert (tmp_path / "f.png").stat().st_size > 1000 and f"wrote {tmp_path / 'f.png'}" in capsys.readouterr().out
    assert main(["export", str(shipped), "--out", str(tmp_path / "d"), "--plot", str(tmp_path / "f.txt")]) == 2
    assert not (tmp_path / "d").exists()


def test_header_of_a_position_model_counts_the_inner_models_elements_and_the_position_loop():
    """A GMS with a position force runs its loops over the GMS's elements (and g's harmonics or knots):
    the header says the inner model's count, as it does for the GMS alone."""
    gms = GMS(k=(1e7, 2e6, 4e5), alpha=(0.5, 0.3, 0.2), C=1500.0, static=ASYMMETRIC)
    alone = export_c(gms).header
    assert " * 3 element(s) (0: none).\n" in alone
    cogging = export_c(PositionDependent(gms, PeriodicForce(0.012, (1, 2), (1.5, 0.5), (0.4, 2.0)))).header
    assert " * 3 element(s) (0: none) and the position force's 2 harmonic(s).\n" in cogging
    table = export_c(MODELS["stribeck-table-position"]).header
    assert " * 0 element(s) (0: none) and a binary search over the position force's 3 knots.\n" in table


def test_plot_of_a_position_model_spans_ten_stribeck_speeds_and_both_panels_leave_g_out():
    """A direction-dependent GMS with cogging: the velocity axis reaches ten Stribeck speeds (the larger
    side's), and the slow cycle, as the steady-sliding panel, is the friction model's alone, from 0 N at rest."""
    gms = GMS(k=(1e7, 2e6, 4e5), alpha=(0.5, 0.3, 0.2), C=1500.0, static=ASYMMETRIC)
    g = PeriodicForce(0.024, (1,), (2.0,), (1.0,))  # g(0) = 2 sin(1) N: a cycle with it would start at 1.7 N
    fig = export_c(PositionDependent(gms, g)).plot()
    left, right = fig.axes[:2]
    v, F = left.get_lines()[0].get_data()
    assert float(np.max(v)) == pytest.approx(10.0 * 1e3 * 3e-3, rel=1e-12)  # ten times v_s of the negative side
    np.testing.assert_allclose(F, gms.steady_state(np.asarray(v) * 1e-3), rtol=1e-12)
    x, F = right.get_lines()[0].get_data()
    assert F[0] == 0.0  # at rest: no g(0) in it
    assert float(np.max(F)) <= ASYMMETRIC.positive.F_s and float(np.min(F)) >= -ASYMMETRIC.negative.F_s
    for panel in (left, right):
        assert panel.get_title().endswith(" (without the position force g(x))"), panel.get_title()
    assert "without g(x)" in fig.texts[0].get_text()

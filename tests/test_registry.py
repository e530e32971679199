"""Every registered friction model through every path of the workbench.

The test walks :data:`ident.models.REGISTRY` (plus direction-dependent variants) and
proves for each model that it (a) round-trips through a model file, (b) drives the
closed loop on the plain-Python and the compiled backend, (c) gives friction
feedforward, (d) is predicted along a trajectory, (e) has a steady-state map equal to
its kernel's long-run force at constant speed. ``pytest -s`` prints a table.

Each check compares against something computed another way: the parameters written,
the other backend, the model's own ``step`` loop, the static map, the long-run mean of
the kernel; a model whose kernel, file keys or steady state were wrong fails here.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from ident.control import PIDController
from ident.control.feedforward import friction_feedforward
from ident.errors import InputError
from ident.kernels import native
from ident.modelfile import model_from_dict, model_to_dict, read_model, write_model
from ident.models import (
    GMS,
    REGISTRY,
    AsymmetricStribeck,
    AxisPlant,
    CoulombViscous,
    Dahl,
    FrictionModel,
    LuGre,
    Stribeck,
    is_dynamic,
)
from ident.simulation.engine import simulate_closed_loop

LIB = native.load()
ASYMMETRIC = AsymmetricStribeck(Stribeck(F_c=20.0, F_s=26.0), Stribeck(F_c=15.0, F_s=18.0, delta=1.3, sigma_2=40.0))
CASES: dict[str, FrictionModel] = {name: cls() for name, cls in REGISTRY.items()}
CASES.update({
    "stribeck (asymmetric)": ASYMMETRIC,
    "gms (asymmetric static)": GMS(k=(5e6, 1e6), alpha=(0.7, 0.3), C=800.0, static=ASYMMETRIC),
    "dahl (coulomb-viscous)": Dahl(sigma_0=2e6, delta_d=0.7, static=CoulombViscous(F_c=18.0, sigma_2=20.0)),
})
TABLE: dict[str, dict[str, str]] = {}


def note(case: str, column: str, text: str) -> None:
    TABLE.setdefault(case, {})[column] = text


@pytest.fixture(scope="module", autouse=True)
def _print_table():
    yield
    columns = ("file", "loop py|c", "feedforward", "trajectory", "steady state")
    print("\n[registry] every registered model through every path")
    print(f"{'model':26s}" + "".join(f"{c:>20s}" for c in columns))
    for case in CASES:
        row = TABLE.get(case, {})
        print(f"{case:26s}" + "".join(f"{row.get(c, '-'):>20s}" for c in columns))


def test_registry_holds_every_model_class() -> None:
    assert list(REGISTRY) == ["stribeck", "coulomb-viscous", "dahl", "lugre", "maxwell-slip", "gms", "bristle"]
    for name, cls in REGISTRY.items():
        model = cls()
        assert isinstance(model, FrictionModel) and model.MODEL == name
        assert model.static.static is model.static or not is_dynamic(model.static)  # a static map is its own
        assert (model.contact_stiffness > 0) == is_dynamic(model)


@pytest.mark.parametrize("case", CASES)
def test_model_file_round_trip(case: str, tmp_path) -> None:
    model = CASES[case]
    path = tmp_path / "model.json"
    write_model(path, model_to_dict(model, plant={"mass": 20.0, "damping": 1.5}))
    back = read_model(path)
    assert back.name == model.MODEL
    assert type(back.model) is type(model)
    assert back.model.parameters() == model.parameters()
    assert back.model == model
    assert (back.plant_value("mass"), back.plant_value("damping")) == (20.0, 1.5)
    note(case, "file", f"{len(model.parameters())} values equal")


@pytest.mark.parametrize("case", CASES)
def test_model_file_refuses_a_missing_or_unknown_parameter(case: str) -> None:
    model = CASES[case]
    doc = model_to_dict(model)
    name = next(iter(doc["parameters"]))
    missing = {**doc, "parameters": {k: v for k, v in doc["parameters"].items() if k != name}}
    with pytest.raises(InputError, match=f"'{name}' parameter of model '{model.MODEL}' is missing"):
        model_from_dict(missing, "m.json")
    typo = {**doc, "parameters": {**doc["parameters"], name + "x": doc["parameters"][name]}}
    with pytest.raises(InputError, match=f"has no parameter '{name}x'"):
        model_from_dict(typo, "m.json")


@pytest.mark.parametrize("case", CASES)
def test_closed_loop_on_both_backends(case: str) -> None:
    model = CASES[case]
    plant = AxisPlant(mass=20.0, damping=2.0, friction=model)
    pid = PIDController.from_bandwidth(plant.mass, 20.0)
    Ts = 1e-3
    t = np.arange(0.0, 1.0, Ts)
    r = 2e-3 * np.sin(2 * np.pi * 1.5 * t)
    runs = {}
    for backend in ("python", "c"):
        if backend == "c" and LIB is None:
            continue
        runs[backend] = simulate_closed_loop(plant, pid, r, Ts, substeps=10, backend=backend)
    ref = runs["python"]
    diff = 0.0
    if "c" in runs:
        for name in ("position", "velocity", "motor_force", "friction"):
            a, b = getattr(runs["c"], name), getattr(ref, name)
            diff = max(diff, float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)))
        assert diff <= 1e-9
    # The loop tracks (the friction is compensated by feedback) and the friction dissipates energy.
    err = float(np.max(np.abs(ref.error[200:])))
    assert err < 0.1 * 2e-3
    moving = np.abs(ref.velocity) > 1e-3
    assert np.mean(ref.friction[moving] * np.sign(ref.velocity[moving])) > 0.5 * float(model.static.peak)
    note(case, "loop py|c", f"e {err * 1e6:.1f}um d {diff:.0e}")


@pytest.mark.parametrize("case", CASES)
def test_feedforward(case: str) -> None:
    model = CASES[case]
    t = np.linspace(0.0, 2.0, 40009)  # a prime: a ripple (bristle model) is sampled at spread phases
    v = 5e-3 * np.minimum(t / 0.2, 1.0)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    ff = friction_feedforward(model, "static", t, x, v)
    assert np.array_equal(ff, np.asarray(model.static.force(v), dtype=float))
    if not is_dynamic(model):
        with pytest.raises(ValueError, match="'model' parameter must be a dynamic"):
            friction_feedforward(model, "gms", t, x, v)
        note(case, "feedforward", "static = F_ss")
        return
    dyn = friction_feedforward(model, "gms", t, x, v)
    # Driven by the reference, the dynamic model reaches its steady state at the constant speed.
    tail = dyn[t > 1.5]
    level = float(model.steady_state(5e-3))
    assert float(np.mean(tail)) == pytest.approx(level, rel=5e-3)
    assert abs(float(dyn[0])) <= 1e-9 * level  # from rest, no force
    note(case, "feedforward", f"static+dyn {abs(np.mean(tail) / level - 1):.0e}")


@pytest.mark.parametrize("case", CASES)
def test_prediction_along_a_trajectory(case: str) -> None:
    model = CASES[case]
    t = np.linspace(0.0, 1.0, 2001)
    x = 30e-6 * np.sin(2 * np.pi * 2.0 * t) + 1e-3 * np.sin(2 * np.pi * 0.5 * t) ** 3
    r = model.simulate_displacement(t, x, substeps=2)
    # The same record stepped by hand through the model's step function (Python kernel).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", native.CompiledBackendWarning)
        state = model.initial_state()
        force = [model.step(state, 0.0, 0.0)[0]]
        v = np.diff(x) / np.diff(t)
        for j in range(len(v)):
            for _ in range(2):
                f, state = model.step(state, v[j], (t[j + 1] - t[j]) / 2)
            force.append(f)
    scale = float(np.max(np.abs(force)))
    worst = float(np.max(np.abs(r.force - np.array(force)))) / scale
    assert worst <= 1e-9
    assert scale > 0.5 * float(model.static.peak)
    note(case, "trajectory", f"vs step {worst:.0e}")


@pytest.mark.parametrize("case", CASES)
def test_steady_state_is_the_long_run_kernel_force(case: str) -> None:
    model = CASES[case]
    worst = 0.0
    for speed in (-0.05, -5e-3, 5e-4, 5e-3, 0.05):
        # 100003 samples (a prime) so that a ripple (bristle model) is sampled at spread phases.
        t = np.linspace(0.0, 0.5 / math.sqrt(abs(speed) / 5e-3), 100003)
        r = model.simulate_velocity(t, np.full(len(t), speed))
        long_run = float(np.mean(r.force[len(t) // 2:]))
        expect = float(model.steady_state(speed))
        worst = max(worst, abs(long_run / expect - 1.0))
    assert worst <= 1e-4
    note(case, "steady state", f"rel {worst:.0e}")


@pytest.mark.parametrize("make, message", [
    (lambda: LuGre(sigma_0=float("nan")), "The 'sigma_0' parameter must be a finite number in [1, 1e+12] N/m. Got nan"),
    (lambda: Dahl(delta_d=-3.0), "The 'delta_d' parameter must be a finite number in [0.1, 5] -. Got -3.0"),
    (lambda: GMS(C=1e-9), "The 'C' parameter must be a finite number in [0.001, 1e+09] N/s. Got 1e-09"),
    (lambda: GMS(k=(1e7, -1.0), alpha=(0.5, 0.5)), "The 'k' parameter must be a list of finite numbers"),
])
def test_dynamic_models_check_their_parameter_tables(make, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")
                       .replace("+", r"\+")):
        make()


def _gms_doc(**changes):
    doc = model_to_dict(GMS(), plant={"mass": 20.0})
    for name, value in changes.items():
        doc["parameters"][name]["value"] = value
    return doc


@pytest.mark.parametrize("doc, message", [
    (_gms_doc(alpha=[0.8, 0.6, 0.4, 0.2]), "'alpha' parameter must sum to 1. Got a sum of 2 instead"),
    (_gms_doc(k=[1e7, 0.0, 6.25e5, 1.25e5]), "'k' parameter must be a list of positive stiffnesses"),
    (_gms_doc(W=[10.0, 7.5, 5.0, 5.0]), "'W' parameter must be alpha_i F_s"),
    (_gms_doc(C=float("inf")), "parameter 'C' must be finite"),
    (_gms_doc(C="2000"), "'C' parameter must be a finite number. Got '2000'"),
    ({**_gms_doc(), "fit": [1]}, "'fit' must be an object; got list"),
])
def test_gms_model_file_checks(doc, message: str, tmp_path) -> None:
    with pytest.raises(InputError, match=message.replace(".", r"\.").replace("[", r"\[")) as info:
        model_from_dict(doc, "gms.json")
    assert "\n" not in str(info.value) and str(info.value).startswith("gms.json: ")


def test_model_file_json_edge_cases(tmp_path) -> None:
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    nan = tmp_path / "nan.json"
    nan.write_text(__import__("json").dumps(model_to_dict(Stribeck())).replace("25.0", "NaN"))
    huge = tmp_path / "huge.json"
    huge.write_text(__import__("json").dumps(model_to_dict(Stribeck())).replace("25.0", "1e999"))
    for path, message in ((deep, "nested too deeply"), (nan, "non-finite number NaN"), (huge, "must be finite")):
        with pytest.raises(InputError, match=message) as info:
            read_model(path)
        assert "\n" not in str(info.value)

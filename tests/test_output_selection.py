"""Output selection of the engine (``signals=``): the rows kept are the full run's bit for bit.

A selected signal must be the very number of the full response, on both backends, alone, in
one compiled loop with other runs (each with a selection of its own) and through a batch
whose recycled buffers have the selection's shape; a signal not selected must fail when
read, with its name in a one-line reason, never return a stale or empty array.
"""

from __future__ import annotations

import pickle
from dataclasses import fields, replace

import numpy as np
import pytest

from ident.control import PIDController, SMCController
from ident.kernels import native
from ident.models import GMS, AxisPlant, Stribeck
from ident.models.dynamic import kernel_of
from ident.simulation.batch import ClosedLoopRun, simulate_batch
from ident.simulation.engine import (
    OUTPUT_SIGNALS,
    SIGNALS,
    ClosedLoopResponse,
    observer_kernel,
    output_mask,
    simulate_closed_loop,
    simulate_interleaved,
)
from ident.simulation.replay import LoopProperties
from ident.validation.references import circle_reference
from ident.validation.scenario import DesignModel, RunSpec, Scenario, axis_runs, evaluate, run_one

LIB = native.load()
needs_c = pytest.mark.skipif(LIB is None, reason="no C compiler")
BACKENDS = ["python"] + (["c"] if LIB is not None else [])
TS = 1e-4
SELECTIONS = [("position", "motor_force"), ("t",), ("measured_position", "friction"), ("velocity",),
              ("motor_force",), (), tuple(SIGNALS)]


def runs(n: int = 1500) -> list[ClosedLoopRun]:
    """Runs whose rows all differ: the feedforward computed or given, a drive gain with an external
    force (the motor force is not the command row), an observer with noise, a static map."""
    rng = np.random.default_rng(3)
    r = 2e-3 * np.sin(2 * np.pi * 2.0 * np.arange(n) * TS)
    gms = AxisPlant(friction=GMS())
    smc = SMCController("smc-pseudo", mass=gms.mass)
    return [
        ClosedLoopRun(gms, smc, r, TS, substeps=1, x0=float(r[0])),
        ClosedLoopRun(gms, smc, r, TS, substeps=2, reference_velocity=np.gradient(r, TS),
                      reference_acceleration=np.gradient(np.gradient(r, TS), TS),
                      loop=LoopProperties(drive_gain=35.0, saturation=5.0, delay=1.5, measurement_filter=(0.6, 0.4)),
                      command_scale=1 / 35.0, external_force=rng.normal(0, 0.5, n)),
        ClosedLoopRun(AxisPlant(friction=Stribeck()), PIDController.from_bandwidth(gms.mass, 30.0), r, TS,
                      substeps=2, position_noise=rng.normal(0, 2e-9, n), encoder_resolution=5e-9,
                      observer_bandwidth_hz=40.0),
    ]


def assert_rows_of(lean: ClosedLoopResponse, full: ClosedLoopResponse, chosen: tuple[str, ...]) -> None:
    assert lean.signals == tuple(s for s in SIGNALS if s in chosen or s in ("reference", "reference_velocity"))
    for name in lean.signals:
        assert np.array_equal(getattr(lean, name), getattr(full, name)), name
    for name in set(SIGNALS) - set(lean.signals):
        with pytest.raises(AttributeError, match=f"^{name} was not selected in this run"):
            getattr(lean, name)


@pytest.mark.parametrize("backend", BACKENDS)
def test_selected_rows_are_the_full_rows_bit_for_bit(backend: str) -> None:
    for run in runs(600 if backend == "python" else 1500):
        full = run.run(backend)
        for chosen in SELECTIONS:
            assert_rows_of(replace(run, signals=chosen).run(backend), full, chosen)


@needs_c
def test_interleaved_runs_with_their_own_selections() -> None:
    # Neighbours in one compiled loop with different masks (and buffer shapes): each lane keeps its rows.
    group = runs()
    alone = [run.run("c") for run in group]
    for shift in range(len(SELECTIONS)):
        chosen = [SELECTIONS[(shift + i) % len(SELECTIONS)] for i in range(len(group))]
        together = simulate_interleaved([{f.name: getattr(r, f.name) for f in fields(r)} | {"signals": c}
                                         for r, c in zip(group, chosen)], "c")
        for lean, full, c in zip(together, alone, chosen):
            assert_rows_of(lean, full, c)


@needs_c
def test_batch_with_reduce_recycles_lean_buffers() -> None:
    # Recycled buffers of a reduce have the selection's shape; full and lean scenarios mixed in one task.
    group = runs()
    mixed = [replace(run, signals=c) for run in group for c in (None, ("position", "motor_force"), ("friction",))]
    full = {id(run): run.run("c") for run in group}
    expected = [full[id(run)] for run in group for _ in range(3)]

    def kept(response: ClosedLoopResponse) -> list[np.ndarray]:
        return [getattr(response, name).copy() for name in response.signals]

    got = simulate_batch(mixed, reduce=kept, chunk_size=len(mixed), interleave=2)
    for values, scenario, theirs in zip(got, mixed, expected):
        names = scenario.run("c").signals
        assert len(values) == len(names)
        for value, name in zip(values, names):
            assert np.array_equal(value, getattr(theirs, name)), name


@needs_c
def test_kernel_mask_stores_only_its_rows() -> None:
    plant = AxisPlant(friction=GMS())
    fk, fp, fs = kernel_of(plant.friction)
    ob, obs = observer_kernel(plant.mass, 0.0, 0.0)
    r = 1e-3 * np.sin(np.arange(800) * 0.01)

    def call() -> tuple:
        ck, cp, cs = SMCController("smc").kernel()
        return (fk, fp, list(fs), ck, cp, list(cs), ob, list(obs), plant.mass, 0.0, 1e3, TS, 1, r, None, None, None,
                None, None, 0.0, 0.0)

    (full,) = LIB.simulate_many([call()])
    for mask in (0, 1, 0b010010, 0b101000, native.ALL_OUTPUTS):
        rows = [i for i in range(native.MANY_ROWS) if mask >> i & 1] + [6, 7]  # then v_ref, a_ref (computed)
        buf = np.full((native.many_rows(False, False, mask), len(r)), np.nan)
        (out,) = LIB.simulate_many([call()], [buf], [mask])
        assert out is buf and np.array_equal(out, full[rows])
    with pytest.raises(ValueError, match="outputs"):
        LIB.simulate_many([call()], outputs=[64])
    with pytest.raises(ValueError, match="outputs"):
        LIB.simulate_many([call()], outputs=[1, 2])
    with pytest.raises(ValueError, match="shape"):
        LIB.simulate_many([call()], [np.empty((8, len(r)))], [0b10010])


def test_reading_an_unselected_signal_fails_with_its_reason() -> None:
    run = replace(runs(300)[0], signals=("motor_force",))
    lean = run.run("auto")
    with pytest.raises(AttributeError) as info:
        lean.velocity  # noqa: B018
    message = str(info.value)
    assert "\n" not in message and message.startswith("velocity was not selected") and "signals" in message
    with pytest.raises(AttributeError, match="^position was not selected"):
        lean.error  # noqa: B018
    assert not hasattr(lean, "friction") and hasattr(lean, "motor_force")
    assert "not selected" not in repr(lean) and "motor_force" in repr(lean)
    assert list(lean.to_pandas().columns) == ["reference", "reference_velocity", "motor_force"]
    # Back from a process pool: still the response of its selection.
    back = pickle.loads(pickle.dumps(lean))
    assert back.signals == lean.signals and np.array_equal(back.motor_force, lean.motor_force)
    with pytest.raises(AttributeError, match="^velocity was not selected"):
        back.velocity  # noqa: B018


@pytest.mark.parametrize("bad", ["position", ("position", "speed"), (1,)])
def test_bad_selections_are_refused_before_any_run(bad: object) -> None:
    run = runs(300)[0]
    with pytest.raises(ValueError, match="'signals' parameter"):
        replace(run, signals=bad)
    with pytest.raises(ValueError, match="'signals' parameter"):
        simulate_closed_loop(run.plant, run.controller, run.reference, TS, substeps=1, signals=bad)  # type: ignore


def test_the_mask_follows_the_kernel_rows() -> None:
    assert output_mask(None) == native.ALL_OUTPUTS == output_mask(SIGNALS)
    assert [output_mask([name]) for name in OUTPUT_SIGNALS] == [1 << i for i in range(len(native.OUTPUTS))]
    assert output_mask(("reference", "reference_velocity")) == 0


def test_validate_runs_keep_what_its_metrics_read() -> None:
    # The circle test's runs store position and motor force only; its metrics are those of full responses.
    plant = AxisPlant()
    scenario = Scenario(circle_reference(0.01, 0.25, TS, ramp_time=0.5), plant,
                        DesignModel(plant.mass, plant.damping, plant.friction), glitch_window=0.25)
    spec = RunSpec("smc-pseudo")
    lean = axis_runs(scenario, spec)
    assert [run.signals for run in lean] == [("position", "motor_force")] * 2
    result = run_one(scenario, spec)
    full = [replace(run, signals=None).run() for run in lean]
    assert result.metrics == evaluate(scenario, *full)
    assert np.array_equal(result.x.position, full[0].position)
    assert not hasattr(result.y, "velocity")

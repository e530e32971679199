"""Eight runs of one structure as the lanes of one 512-bit vector loop (AVX-512): each run's numbers
are exactly those of it alone, for every friction structure and controller law of the vector lanes."""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import pytest
from test_interleave import vector_controllers, vector_frictions

from ident.control import PIDController, SMCController
from ident.kernels import native
from ident.models import GMS, AxisPlant
from ident.models.dynamic import kernel_of
from ident.simulation.batch import ClosedLoopRun
from ident.simulation.engine import ClosedLoopResponse, observer_kernel, simulate_interleaved

LIB = native.load()
WIDE = 0 if LIB is None else int(LIB.cdll.ident_wide_lanes())
needs_wide = pytest.mark.skipif(WIDE == 0, reason="no 8-lane vector loop on this machine (AVX-512F and DQ)")
TS = 1e-4


def reference(n: int, amplitude: float, hz: float) -> np.ndarray:
    """A sine of ``n`` samples at 10 kHz [m]: reversals, sticking, sliding."""
    return amplitude * np.sin(2 * np.pi * hz * np.arange(n) * TS)


def eight(friction: object, controller: object, substeps: int, n: int = 2000) -> list[ClosedLoopRun]:
    """Eight runs of one structure that differ in gains, mass, damping, reference (the lanes reverse,
    stick and slip at different samples), noise, quantisation, feedforward, external force and start
    position; the first three share one reference array."""
    rng = np.random.default_rng(5)
    shared = reference(n, 3e-3, 3.0)
    runs = []
    for lane in range(8):
        plant = AxisPlant(mass=20.0 + 2 * lane, friction=friction, damping=1.5 * lane)
        r = shared if lane < 3 else reference(n, 1e-3 * (1 + lane % 4), 1.0 + 0.6 * lane)
        extra: dict[str, object] = {}
        if lane % 4 == 1:
            extra = {"position_noise": rng.normal(0, 2e-9, n), "encoder_resolution": 5e-9}
        elif lane % 4 == 2:
            extra = {"feedforward_force": 15.0 * np.tanh(np.gradient(r, TS) / 1e-3),
                     "external_force": rng.normal(0, 0.5, n), "x0": float(r[0])}
        elif lane == 7:
            extra = {"encoder_resolution": 1e-8, "x0": 1e-4}
        gain = replace(controller, K=controller.K * (1 + 0.15 * lane)) if isinstance(controller, SMCController) \
            else replace(controller, kp=controller.kp * (1 + 0.15 * lane))
        runs.append(ClosedLoopRun(plant, gain, r, TS, substeps=substeps, **extra))
    return runs


def kernel_call(plant: AxisPlant, controller: PIDController | SMCController, n: int, frequency: float) -> list:
    """The arguments of one run of :meth:`~ident.kernels.native.KernelLibrary.simulate_many`: ``plant``
    under ``controller`` on a 2 mm sine of ``frequency`` [Hz], ``n`` samples, no other inputs."""
    fk, fp, fs = kernel_of(plant.friction)
    ob, obs = observer_kernel(plant.mass, 0.0, 0.0)
    ck, cp, cs = controller.kernel()
    return [fk, fp, list(fs), ck, cp, list(cs), ob, list(obs), plant.mass, plant.damping, plant.force_limit,
            TS, 1, reference(n, 2e-3, frequency), None, None, None, None, None, 0.0, 0.0]


@needs_wide
@pytest.mark.parametrize("friction", list(vector_frictions()))
def test_eight_wide_lanes_are_bit_identical_to_each_run_alone(friction: str) -> None:
    for controller in vector_controllers(20.0).values():
        for substeps in (1, 2):
            runs = eight(vector_frictions()[friction], controller, substeps)
            calls = [{f.name: getattr(run, f.name) for f in fields(run)} for run in runs]
            for ours, run in zip(simulate_interleaved(calls, "c"), runs):
                theirs = run.run("c")
                for name in (f.name for f in fields(ClosedLoopResponse)):
                    assert np.array_equal(getattr(ours, name), getattr(theirs, name)), (friction, controller, name)


@needs_wide
def test_eight_runs_take_the_wide_loop_only_all_of_one_structure() -> None:
    # Eight of one structure: the wide loop (eight vector runs); one other switching law among them
    # (lane 5): the first five padded to eight lanes, the rest on the scalar loops; every run's
    # numbers those of it alone.
    plant = AxisPlant(friction=GMS())

    def call(K: float, law: str = "smc-pseudo") -> list:
        return kernel_call(plant, SMCController(law, K=K), 2500, 2.0 + K / 40)

    for odd, expected in ((None, 8), (5, 5)):
        laws_ = ["smc" if i == odd else "smc-pseudo" for i in range(8)]
        counted: list[int] = []
        outs = LIB.simulate_many([call(20.0 + 5 * i, law) for i, law in enumerate(laws_)], vector_runs=counted)
        assert counted == [expected]
        for i, (out, law) in enumerate(zip(outs, laws_)):
            assert np.array_equal(out, LIB.simulate_many([call(20.0 + 5 * i, law)])[0])


@needs_wide
@pytest.mark.parametrize("friction", ["gms", "gms-7", "static-pow"])
def test_padded_lanes_give_each_run_its_numbers_alone(friction: str) -> None:
    # 3 runs of one structure padded to a quad, 5 to 7 padded to eight: the padding lanes store
    # nothing and keep their own states, so every real run's rows are exactly those of it alone.
    for controller in (vector_controllers(20.0)["pid"], vector_controllers(20.0)["smc-sat"]):
        for substeps in (1, 2):
            runs = eight(vector_frictions()[friction], controller, substeps, n=800)
            alone = [run.run("c") for run in runs]
            for k in (3, 5, 6, 7):
                calls = [{f.name: getattr(run, f.name) for f in fields(run)} for run in runs[:k]]
                for ours, theirs in zip(simulate_interleaved(calls, "c"), alone):
                    for name in (f.name for f in fields(ClosedLoopResponse)):
                        assert np.array_equal(getattr(ours, name), getattr(theirs, name)), (friction, k, name)


@needs_wide
def test_padded_lanes_count_only_real_runs_and_leave_their_states() -> None:
    plant = AxisPlant(friction=GMS())

    def call(i: int, law: str) -> list:
        ctrl = PIDController.from_bandwidth(plant.mass, 20.0 + 5 * i) if law == "pid" else \
            SMCController(law, K=20.0 + 5 * i)
        return kernel_call(plant, ctrl, 1500, 2.0 + i / 3)

    # (the runs' laws, the runs stepped as vector lanes): a padded quad, padded eights, an eight and a
    # padded group before and after runs of another structure (which take the scalar loops; the groups
    # start where the runs before them end: a pid run first pairs with the first smc run).
    cases = [(["pid"] * 3, 3), (["smc"] * 5, 5), (["pid"] * 6, 6), (["smc-sat"] * 7, 7), (["pid"] * 8, 8),
             (["smc"] * 6 + ["pid"] * 2, 6), (["pid"] + ["smc"] * 7, 6), (["pid"] * 2, 0), (["smc"] * 3 + ["pid"], 3)]
    for laws_, expected in cases:
        together = [call(i, law) for i, law in enumerate(laws_)]
        counted: list[int] = []
        outs = LIB.simulate_many(together, vector_runs=counted)
        assert counted == [expected], laws_
        for i, (out, law, ran) in enumerate(zip(outs, laws_, together)):
            single = call(i, law)
            assert np.array_equal(out, LIB.simulate_many([single])[0])
            assert (ran[2], ran[5]) == (single[2], single[5])  # friction and controller states written back


@pytest.mark.skipif(native.load() is None or native.load().vector_lanes() == 0, reason="no vector lanes")
def test_static_maps_take_the_vector_lanes_only_without_the_exact_step() -> None:
    # The kernel's vector loop still steps static maps by their friction kernel (exact=False); the
    # engine's exact step (exact=True) runs them in pairs. Either way each run gives its numbers alone.
    lib = native.load()
    assert lib is not None
    plant = AxisPlant(friction=vector_frictions()["static-pow"])

    def calls() -> list[list]:  # new states each time (a call's states are written back)
        return [kernel_call(plant, PIDController.from_bandwidth(plant.mass, 20.0 + 5 * i), 1500, 2.0 + i / 3)
                for i in range(4)]

    outs = {}
    for exact in (False, True):
        counted: list[int] = []
        outs[exact] = lib.simulate_many(calls(), vector_runs=counted, exact=exact)
        assert counted == [0 if exact else 4]
        for call, out in zip(calls(), outs[exact]):
            assert np.array_equal(out, lib.simulate_many([call], exact=exact)[0])
    # The exact step sticks where the friction kernel's sign flips: the two differ.
    assert not np.array_equal(outs[False][0], outs[True][0])

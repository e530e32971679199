"""Several scenarios stepped together in one compiled loop (``ident_simulate_many``).

Interleaving is a matter of speed only: every run must give exactly the numbers it gives
alone (``np.array_equal`` on every signal and on the states the kernel leaves), with any
neighbours, for every friction family, controller and loop feature; the batch path packs
compatible runs and returns them in order; the Python backend keeps its meaning.
``-m benchmark`` adds the throughput ratio per core (no wall-clock limit).
"""

from __future__ import annotations

import os
import time
from dataclasses import fields, replace

import numpy as np
import pytest

from ident.control import CascadeController, PIDController, SMCController
from ident.control.repetitive import RepetitiveControl
from ident.kernels import native
from ident.models import GMS, AsymmetricStribeck, AxisPlant, LuGre, Stribeck
from ident.models.dynamic import kernel_of
from ident.models.position import PeriodicForce, PositionDependent
from ident.simulation.batch import ClosedLoopRun, interleaved_groups, rms_error, simulate_batch
from ident.simulation.engine import ClosedLoopResponse, observer_kernel, simulate_interleaved
from ident.simulation.replay import LoopProperties

LIB = native.load()
needs_c = pytest.mark.skipif(LIB is None, reason="no C compiler")
TS = 1e-4
SIGNALS = [f.name for f in fields(ClosedLoopResponse)]


def reference(n: int, amplitude: float = 2e-3, hz: float = 2.0) -> np.ndarray:
    """A sine of ``n`` samples at 10 kHz [m]: reversals, sticking, sliding."""
    return amplitude * np.sin(2 * np.pi * hz * np.arange(n) * TS)


def frictions() -> dict[str, object]:
    return {"gms": GMS(), "lugre": LuGre(static=Stribeck()), "static": Stribeck(delta=2.37)}


def controllers(mass: float) -> dict[str, object]:
    return {
        "pid": PIDController.from_bandwidth(mass, 30.0),
        "smc": SMCController("smc", mass=mass),
        "smc-pseudo": SMCController("smc-pseudo", mass=mass),
        "cascade": CascadeController.from_bandwidth(mass=mass, bandwidth_hz=20.0),
    }


def scenarios() -> list[ClosedLoopRun]:
    """Every friction family with every controller, then feedforward, repetitive control, loop
    properties, observer, noise and external force, at different lengths and sub-steps."""
    rng = np.random.default_rng(7)
    runs = []
    for i, friction in enumerate(frictions().values()):
        plant = AxisPlant(friction=friction)
        for j, controller in enumerate(controllers(plant.mass).values()):
            n = 3000 + 500 * ((i + j) % 3)
            r = reference(n, 2e-3 * (1 + j))
            runs.append(ClosedLoopRun(plant, controller, r, TS, substeps=1 + (i + j) % 2, x0=float(r[0])))
    plant = AxisPlant(friction=GMS())
    r = reference(4000)
    smc = SMCController("smc-pseudo", mass=plant.mass)
    runs += [
        ClosedLoopRun(plant, smc, r, TS, substeps=1, feedforward_force=20.0 * np.tanh(np.gradient(r, TS) / 1e-3)),
        ClosedLoopRun(plant, smc, r, TS, substeps=1, repetitive=RepetitiveControl(period=500)),
        ClosedLoopRun(plant, smc, r, TS, substeps=2,
                      loop=LoopProperties(drive_gain=35.0, saturation=5.0, delay=1.5, measurement_filter=(0.6, 0.4)),
                      command_scale=1 / 35.0),
        ClosedLoopRun(plant, PIDController.from_bandwidth(plant.mass, 30.0), r, TS, substeps=1,
                      position_noise=rng.normal(0, 2e-9, len(r)), encoder_resolution=5e-9,
                      observer_bandwidth_hz=40.0, external_force=rng.normal(0, 0.5, len(r)),
                      feedforward_force=15.0 * np.tanh(np.gradient(r, TS) / 1e-3)),  # the observer's force less it
    ]
    return runs


def assert_same(ours: ClosedLoopResponse, alone: ClosedLoopResponse) -> None:
    for name in SIGNALS:
        assert np.array_equal(getattr(ours, name), getattr(alone, name)), name


@needs_c
@pytest.mark.parametrize("lanes", [2, 3, 4, 8])
def test_runs_stepped_together_are_bit_identical_to_each_alone(lanes: int) -> None:
    runs = scenarios()
    alone = [run.run("c") for run in runs]
    # Neighbours of every kind, controller and length in one loop: no lane sees another.
    for start in range(0, len(runs), lanes):
        group = runs[start:start + lanes]
        together = simulate_interleaved([{f.name: getattr(s, f.name) for f in fields(s)} for s in group], "c")
        for ours, theirs in zip(together, alone[start:start + lanes]):
            assert_same(ours, theirs)


@needs_c
def test_kernel_states_after_interleaved_runs_are_those_of_single_runs() -> None:
    plant = AxisPlant(friction=GMS())
    fk, fp, fs = kernel_of(plant.friction)
    ob, obs = observer_kernel(plant.mass, 0.0, 30.0)
    calls, single = [], []
    for k, n in ((20.0, 3000), (45.0, 2500)):
        ck, cp, cs = SMCController("smc-pseudo", K=k).kernel()
        r = reference(n)
        args = [fk, fp, list(fs), ck, cp, list(cs), ob, list(obs), plant.mass, plant.damping, plant.force_limit, TS,
                1, r, None, None, None, None, None, 0.0, 0.0]
        calls.append(args)
        single.append([*args[:2], list(fs), *args[3:5], list(cs), ob, list(obs), *args[8:]])
    outs = LIB.simulate_many(calls)
    for out, args, call in zip(outs, single, calls):
        assert np.array_equal(out[[0, 6, 7, 1, 2, 3, 4, 5]], LIB.simulate(*args))
        assert (call[2], call[5], call[7]) == (args[2], args[5], args[7])


@needs_c
@pytest.mark.parametrize("interleave", [1, 2, 4])
def test_batch_packs_compatible_runs_and_keeps_the_order(interleave: int) -> None:
    runs = scenarios()
    alone = [run.run("c") for run in runs]
    for ours, theirs in zip(simulate_batch(runs, interleave=interleave, chunk_size=len(runs)), alone):
        assert_same(ours, theirs)
    # Over a pool's workers, with a reduce of pairs.
    pairs = simulate_batch(runs, reduce=lambda a, b: (rms_error(a), rms_error(b)), reduce_over=2, chunk_size=4,
                           interleave=interleave)
    assert [x for pair in pairs for x in pair] == [rms_error(a) for a in alone]


VECTOR = pytest.mark.skipif(LIB is None or LIB.vector_lanes() == 0, reason="no vector lanes on this machine")


def vector_frictions() -> dict[str, object]:
    """The friction structures of the vector lanes: GMS of 4 elements (its own code) and of
    other counts, with the Stribeck exponent 2 (u * u), 1 and a fitted one (pow); static maps."""
    asymmetric = AsymmetricStribeck(Stribeck(F_c=18.0, F_s=26.0, v_s=1.5e-3, delta=1.7),
                                    Stribeck(F_c=22.0, F_s=24.0, v_s=2.5e-3, delta=2.3, sigma_2=40.0))
    return {"gms": GMS(), "gms-pow": GMS(static=Stribeck(delta=2.37)), "gms-2": GMS(k=(2e6, 4e5), alpha=(0.7, 0.3)),
            "gms-7": GMS(k=tuple(1e7 / 2**i for i in range(7)), alpha=(7, 6, 5, 4, 3, 2, 1), static=asymmetric),
            "static": Stribeck(), "static-1": Stribeck(delta=1.0), "static-pow": asymmetric}


def vector_controllers(mass: float) -> dict[str, object]:
    return {"pid": PIDController.from_bandwidth(mass, 30.0), "smc": SMCController("smc", mass=mass),
            "smc-pseudo": SMCController("smc-pseudo", mass=mass), "smc-sat": SMCController("smc-sat", mass=mass)}


def quad(friction: object, controller: object, substeps: int, n: int = 3000) -> list[ClosedLoopRun]:
    """Four runs of one structure that differ in everything else: gains, mass, reference (its
    phase: the lanes reverse, stick and slip at different samples), noise and quantisation,
    feedforward and external force, start position; two share one reference array."""
    rng = np.random.default_rng(11)
    runs = []
    shared = reference(n, 3e-3, 3.0)
    for lane in range(4):
        plant = AxisPlant(mass=20.0 + 3 * lane, friction=friction, damping=2.0 * lane)
        r = shared if lane < 2 else reference(n, 1e-3 * (1 + lane), 1.0 + 0.7 * lane)
        extra: dict[str, object] = {}
        if lane == 1:
            extra = {"position_noise": rng.normal(0, 2e-9, n), "encoder_resolution": 5e-9}
        elif lane == 2:
            extra = {"feedforward_force": 15.0 * np.tanh(np.gradient(r, TS) / 1e-3),
                     "external_force": rng.normal(0, 0.5, n), "x0": float(r[0])}
        elif lane == 3:
            extra = {"encoder_resolution": 1e-8, "x0": 1e-4}
        gain = replace(controller, K=controller.K * (1 + 0.2 * lane)) if isinstance(controller, SMCController) else \
            replace(controller, kp=controller.kp * (1 + 0.2 * lane))
        runs.append(ClosedLoopRun(plant, gain, r, TS, substeps=substeps, **extra))
    return runs


def calls_of(runs: list[ClosedLoopRun]) -> list[dict[str, object]]:
    return [{f.name: getattr(s, f.name) for f in fields(s)} for s in runs]


@needs_c
@VECTOR
@pytest.mark.parametrize("friction", list(vector_frictions()))
def test_vector_lanes_are_bit_identical_to_each_run_alone(friction: str) -> None:
    # Every controller law, one and two sub-steps: each lane gives exactly the numbers of its run alone.
    for controller in vector_controllers(20.0).values():
        for substeps in (1, 2):
            runs = quad(vector_frictions()[friction], controller, substeps)
            alone = [run.run("c") for run in runs]
            for ours, theirs in zip(simulate_interleaved(calls_of(runs), "c"), alone):
                assert_same(ours, theirs)


@needs_c
@VECTOR
def test_only_quads_of_one_structure_take_the_vector_lanes() -> None:
    # Eight runs of one structure: vector lanes (one eight with AVX-512, else two quads), each run's
    # numbers those of it alone; three: padded to a quad. A quad with another switching law, an
    # observer or another length among them is no quad: three padded to one, the fourth on the scalar
    # loops (and every run keeps its numbers: the other tests).
    plant = AxisPlant(friction=GMS())
    fk, fp, fs = kernel_of(plant.friction)
    off = observer_kernel(plant.mass, 0.0, 0.0)

    def call(K: float, n: int = 2500, law: str = "smc-pseudo", observer: tuple = off) -> list:
        ck, cp, cs = SMCController(law, K=K).kernel()
        return [fk, fp, list(fs), ck, cp, list(cs), observer[0], list(observer[1]), plant.mass, plant.damping,
                plant.force_limit, TS, 1, reference(n, 2e-3, 2.0 + K / 40), None, None, None, None, None, 0.0, 0.0]

    def vector_runs(calls: list[list]) -> tuple[list[np.ndarray], int]:
        counted: list[int] = []
        outs = LIB.simulate_many(calls, vector_runs=counted)
        return outs, counted[0]

    eight = [call(20.0 + 5 * i) for i in range(8)]
    alone = [vector_runs([c])[0][0] for c in [call(20.0 + 5 * i) for i in range(8)]]
    outs, counted = vector_runs(eight)
    assert counted == 8
    assert all(np.array_equal(a, b) for a, b in zip(outs, alone))
    three = [call(20.0 + 5 * i) for i in range(3)]  # padded to a quad: the padding lane not counted
    outs, counted = vector_runs(three)
    assert counted == 3 and all(np.array_equal(a, b) for a, b in zip(outs, alone))
    for odd in (call(40.0, law="smc"), call(40.0, observer=observer_kernel(plant.mass, 0.0, 30.0)), call(40.0, 2400)):
        # The three of one structure padded to a quad, the odd one alone.
        assert vector_runs([call(20.0), call(25.0), call(30.0), odd])[1] == 3


@needs_c
@VECTOR
def test_vector_lanes_leave_the_kernel_states_of_single_runs() -> None:
    plant = AxisPlant(friction=GMS())
    fk, fp, fs = kernel_of(plant.friction)
    ob, obs = observer_kernel(plant.mass, 0.0, 0.0)
    for law in ("pid", "smc"):
        together, alone = [], []
        for i in range(4):
            ctrl = PIDController.from_bandwidth(plant.mass, 20.0 + 5 * i) if law == "pid" else SMCController(K=20.0 + i)
            ck, cp, cs = ctrl.kernel()
            args = [fk, fp, list(fs), ck, cp, list(cs), ob, list(obs), plant.mass, plant.damping, plant.force_limit,
                    TS, 1, reference(2000, 2e-3, 2.0 + i), None, None, None, None, None, 0.0, 0.0]
            together.append(args)
            alone.append([*args[:2], list(fs), *args[3:5], list(cs), ob, list(obs), *args[8:]])
        counted: list[int] = []
        outs = LIB.simulate_many(together, vector_runs=counted)
        assert counted == [4]
        for out, args, call in zip(outs, alone, together):
            assert np.array_equal(out, LIB.simulate_many([args])[0])
            assert (call[2], call[5]) == (args[2], args[5])


def test_groups_hold_only_compatible_runs() -> None:
    runs = scenarios()
    groups = interleaved_groups(runs, 3)
    assert sorted(i for g in groups for i in g) == list(range(len(runs)))
    for group in groups:
        assert len(group) <= 3
        keys = {(type(runs[i].plant.friction), runs[i].substeps, len(runs[i].reference)) for i in group}
        assert len(keys) == 1


def test_python_backend_keeps_its_meaning() -> None:
    # The reference backend runs each scenario alone: the numbers of each run's own call.
    runs = [replace(run, reference=run.reference[:400], **{name: getattr(run, name)[:400] for name in
                    ("feedforward_force", "external_force", "position_noise") if getattr(run, name) is not None})
            for run in scenarios()[::3]]
    for ours, theirs in zip(simulate_batch(runs, backend="python", interleave=4, chunk_size=len(runs)),
                            [run.run("python") for run in runs]):
        assert_same(ours, theirs)
    if LIB is not None:
        for ours, theirs in zip(simulate_batch(runs, backend="c", chunk_size=len(runs)), runs):
            compiled = theirs.run("python")
            for name in SIGNALS:
                scale = np.abs(getattr(compiled, name)).max() or 1.0
                np.testing.assert_allclose(getattr(ours, name), getattr(compiled, name), rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("bad", [0, 9, 2.0, True])
def test_bad_interleave_is_refused(bad: object) -> None:
    runs = scenarios()[:2]
    with pytest.raises(ValueError, match="interleave"):
        simulate_batch(runs, interleave=bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="reduce_over"):
        simulate_batch(runs[:1], reduce=rms_error, reduce_over=2)


@needs_c
def test_simulate_many_refuses_bad_calls() -> None:
    plant = AxisPlant(friction=GMS())
    fk, fp, fs = kernel_of(plant.friction)
    ck, cp, cs = SMCController("smc").kernel()
    ob, obs = observer_kernel(plant.mass, 0.0, 0.0)
    call = (fk, fp, list(fs), ck, cp, list(cs), ob, list(obs), plant.mass, 0.0, 1e3, TS, 1, reference(100), None,
            None, None, None, None, 0.0, 0.0)
    with pytest.raises(ValueError, match="1 to"):
        LIB.simulate_many([call] * (native.MAX_LANES + 1))
    with pytest.raises(ValueError, match="out"):
        LIB.simulate_many([call], [np.empty((8, 99))])
    with pytest.raises(ValueError, match="out"):
        LIB.simulate_many([call], [np.empty((6, 100))])
    with pytest.raises(ValueError, match="kind"):
        LIB.simulate_many([call, (99, *call[1:])])


@needs_c
@pytest.mark.benchmark
def test_interleaved_batch_throughput_per_core() -> None:
    # Ratios within one run, never a wall-clock limit: the default interleave (four runs of one
    # structure in vector lanes) against each run alone (target of the engine: at least 2x per core).
    plant = AxisPlant(friction=GMS())
    r = 0.03 * np.sin(2 * np.pi * 0.5 * np.arange(0, 1.0, TS))
    runs = [ClosedLoopRun(plant, SMCController("smc", K=k, lam=150.0 + k), r, TS, substeps=1)
            for k in np.linspace(20, 60, 32)]

    def best(fn, repeat: int = 5) -> float:
        times = []
        for _ in range(repeat):
            t0 = time.process_time()
            fn()
            times.append(time.process_time() - t0)
        return min(times)

    # One task: the sample buffers of finished runs serve the next ones in both (fresh memory costs
    # page faults, and four lanes hold four buffers at a time).
    alone = best(lambda: simulate_batch(runs, interleave=1, max_workers=1, reduce=rms_error, chunk_size=len(runs)))
    paired = best(lambda: simulate_batch(runs, max_workers=1, reduce=rms_error, chunk_size=len(runs)))
    print(f"\none core: interleaved x{alone / paired:.2f} of single runs; load {os.getloadavg()}")
    assert alone / paired >= 2.0


@needs_c
@pytest.mark.parametrize("F_c, F_s, delta", [
    (20.0, 25.0, 2.0), (20.00008773548138, 25.00041577304293, 2.002093791523774), (16.0, 24.0, 1.0),
    (16.0, 12.0, 0.6), (3.3, 3.3, 2.0), (0.0, 2.0, 3.7), (1e-3, 7.0, 0.25), (64.0, 64.0000001, 2.0)])
def test_stribeck_level_shortcut_is_the_full_formula_bit_for_bit(F_c: float, F_s: float, delta: float) -> None:
    # The compiled kernel skips the division, pow and exp where the level rounds to F_c: the same
    # bits as the full formula with the kernel's own exp and pow (tests/test_vmath.py), and within
    # rounding of the Python kernel's (the math module's exp and pow). Dense speeds around the
    # threshold, both signs.
    from test_vmath import EXP, POW, own_math

    from ident.kernels import friction

    v_s = 2e-3
    p = [F_c, F_s, v_s, delta, 0.0, F_c * 1.1, F_s * 1.1, v_s * 0.7, delta, 0.0]
    v = np.concatenate([np.geomspace(1e-6, 10.0, 20_000), np.linspace(5e-3, 0.2, 20_000)])
    v = np.concatenate([v, -v, [0.0]])
    ours = LIB.drive(friction.STATIC, p, [], v, np.full(len(v), 1e-4), 1)[1:]
    pos = v > 0.0
    u = np.where(pos, v / p[2], -v / p[7])
    d = np.where(pos, p[3], p[8])
    w = np.where(d == 2.0, u * u, np.where(d == 1.0, u, own_math(POW, u, d)))
    e = own_math(EXP, -w)
    level = np.where(pos, p[0] + (p[1] - p[0]) * e, -(p[5] + (p[6] - p[5]) * e))
    full = np.where(v == 0.0, 0.0, level) + np.where(v >= 0.0, p[4] * v, p[9] * v)
    assert np.array_equal(ours, full)
    python = np.array([friction.static_step(p, [], float(x), 1e-4) for x in v])
    np.testing.assert_allclose(ours, python, rtol=1e-13, atol=1e-15 * max(F_c, F_s))


@needs_c
def test_recycled_buffers_never_overwrite_what_a_reduce_kept(monkeypatch) -> None:
    # A reduce that keeps a view of its response's samples: that buffer must not serve the next
    # scenario (the kept positions stay those of their own run); one that keeps only numbers
    # lets the buffers be reused (same results).
    plant = AxisPlant(friction=GMS())
    runs = [ClosedLoopRun(plant, SMCController("smc-pseudo", K=k), reference(3000), TS, substeps=1)
            for k in (20.0, 30.0, 40.0, 50.0, 60.0, 70.0)]
    alone = [run.run("c") for run in runs]
    kept = simulate_batch(runs, reduce=lambda r: r.position, chunk_size=len(runs), interleave=2)
    for ours, theirs in zip(kept, alone):
        assert np.array_equal(ours, theirs.position)
    from ident.simulation import batch

    reused = []
    original = batch._buffer

    def counted(spare, shape):
        reused.append(any(spare.values()))
        return original(spare, shape)

    monkeypatch.setattr(batch, "_buffer", counted)
    numbers = simulate_batch(runs, reduce=lambda r: float(r.position.sum()), chunk_size=len(runs), interleave=1)
    assert numbers == [float(a.position.sum()) for a in alone]
    assert reused == [False] + [True] * (len(runs) - 1)


def shared_object_runs() -> list[ClosedLoopRun]:
    """Runs that share plants, controllers, references, a repetitive controller and loop properties
    (a batch makes their kernel forms once) in a mix of structures: GMS, a static map and a
    position-dependent model started at different positions, PID and SMC, loop properties at two
    and at four sub-steps, the observer, signal selections."""
    rng = np.random.default_rng(5)
    r = reference(1500, 2e-3, 3.0)
    gms, static = AxisPlant(friction=GMS()), AxisPlant(friction=Stribeck(delta=1.7))
    position = AxisPlant(friction=PositionDependent(GMS(), PeriodicForce(0.024, (1, 2), (2.4, 0.9), (0.0, 0.5))))
    smc, pid = SMCController("smc-pseudo", mass=20.0), PIDController.from_bandwidth(20.0, 30.0)
    rc = RepetitiveControl(period=300)
    loop = LoopProperties(drive_gain=35.0, saturation=5.0, delay=1.5, measurement_filter=(0.6, 0.4))
    runs = []
    for plant in (gms, static, position):
        for controller in (smc, pid, smc, replace(smc, K=smc.K * 1.5)):
            runs.append(ClosedLoopRun(plant, controller, r, TS, substeps=1, x0=float(r[0])))
    runs += [ClosedLoopRun(position, smc, r, TS, substeps=1, x0=x0) for x0 in (0.0, 0.003, -0.0071, 0.003)]
    runs += [ClosedLoopRun(gms, smc, r, TS, substeps=substeps, loop=loop, command_scale=1 / 35.0, repetitive=rc)
             for substeps in (2, 4, 2, 4)]
    runs += [ClosedLoopRun(gms, pid, r, TS, substeps=1, observer_bandwidth_hz=40.0,
                           position_noise=rng.normal(0, 2e-9, len(r)), signals=signals)
             for signals in (None, ("position",), ("motor_force", "t"), None)]
    return runs


def assert_same_held(ours: ClosedLoopResponse, alone: ClosedLoopResponse) -> None:
    assert ours.signals == alone.signals
    for name in ours.signals:
        assert np.array_equal(getattr(ours, name), getattr(alone, name)), name


@needs_c
@pytest.mark.parametrize("interleave", [1, 4])
def test_runs_sharing_objects_give_the_numbers_of_each_alone(interleave: int) -> None:
    # What a chunk's runs share is made once; no run sees another's states (the batch twice gives
    # the same numbers: nothing shared was updated), each run's numbers are those of it alone.
    runs = shared_object_runs()
    alone = [run.run("c") for run in runs]
    for _ in range(2):
        for ours, theirs in zip(simulate_batch(runs, interleave=interleave, chunk_size=len(runs)), alone):
            assert_same_held(ours, theirs)
    # With a reduce and recycled buffers, in chunks over a pool's workers.
    def sums(response: ClosedLoopResponse) -> list[float]:
        return [float(getattr(response, name).sum()) for name in response.signals]

    assert simulate_batch(runs, reduce=sums, chunk_size=7, interleave=interleave) == [sums(a) for a in alone]


def test_runs_sharing_objects_on_the_python_backend() -> None:
    short = [replace(run, reference=run.reference[:120], position_noise=None) for run in shared_object_runs()[::3]]
    for ours, theirs in zip(simulate_batch(short, backend="python", chunk_size=len(short)),
                            [run.run("python") for run in short]):
        assert_same_held(ours, theirs)


def test_rms_error_is_numpys_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for n in (2, 7, 8, 9, 127, 128, 129, 1000, 4099):
        e = rng.normal(0.0, 1e-6, n) * rng.uniform(0.1, 10.0, n)
        response = ClosedLoopResponse(*[e] * 3, np.zeros(n), *[e] * 4)
        assert rms_error(response) == float(np.sqrt(np.mean(response.error**2)))


@needs_c
def test_responses_read_their_signals_when_asked_and_pickle_whole() -> None:
    import pickle

    runs = shared_object_runs()[:4]
    alone = [run.run("c") for run in runs]
    lazy = simulate_batch(runs, chunk_size=len(runs))
    # Nothing read yet: a copy (a process pool's result) carries every signal, the same numbers.
    for ours, theirs in zip([pickle.loads(pickle.dumps(r)) for r in lazy], alone):
        assert "_rows" not in vars(ours)
        assert_same_held(ours, theirs)
    assert lazy[0].position is lazy[0].position and lazy[0].signals == alone[0].signals


def test_run_records_have_the_layout_of_the_ctypes_structure() -> None:
    # The batch writes ident_run_t with struct; ctypes lays it out as the C compiler does.
    import ctypes

    names = [field[0] for field in native._Run._fields_]
    values = [1000 + 8 * i if kind is ctypes.c_void_p else (0.5 + i if kind is ctypes.c_double else i)
              for i, (_, kind) in enumerate(native._Run._fields_)]
    raw = bytearray(native._RUN_LAYOUT.size)
    native._RUN_LAYOUT.pack_into(raw, 0, *values)
    record = native._Run.from_buffer(raw)
    assert native._RUN_LAYOUT.size == ctypes.sizeof(native._Run)
    assert [getattr(record, name) for name in names] == values

"""Engine backends: the compiled kernel against the plain-Python reference.

The compiled backend (ident/kernels/ckernel.c) transcribes the Python kernels with
the same operation order and the same C-library exp/pow, so the two agree to the last
bit; the contract tested here is 1e-9 relative (of each signal's scale) on short runs
of every friction kind and controller, with the observer, quantisation, noise,
feedforward, external force, saturation and sub-steps. Also: the driven model
simulation, the batch path (equal to serial runs, on a process pool, a thread pool and
optionally a local Dask cluster), the build cache and the fallback when no compiler
works. ``-m benchmark`` adds a speed-ratio check (no wall-clock limit).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

from ident.control import PIDController, SMCController
from ident.kernels import native
from ident.models import (
    GMS,
    AsymmetricStribeck,
    AxisPlant,
    Bristle,
    CoulombViscous,
    Dahl,
    LuGre,
    MaxwellSlip,
    Stribeck,
)
from ident.simulation.batch import ClosedLoopRun, rms_error, simulate_batch
from ident.simulation.engine import observer_kernel, run_closed_loop, simulate_closed_loop

LIB = native.load()
needs_compiler = pytest.mark.skipif(LIB is None, reason="no working C compiler: compiled backend unavailable")
RTOL = 1e-9
SIGNALS = ("position", "measured_position", "velocity", "motor_force", "friction", "reference_velocity")

FRICTIONS = {
    "gms": GMS(),
    "gms-1": GMS(k=(2e6,), alpha=(1.0,), C=500.0),
    "lugre": LuGre(static=Stribeck()),
    "dahl": Dahl(sigma_0=2e6, delta_d=1.0),
    "dahl-0.5": Dahl(sigma_0=2e6, delta_d=0.5),
    "dahl-2": Dahl(sigma_0=2e6, delta_d=2.0),
    "maxwell-slip": MaxwellSlip(sigma_2=30.0),
    "stribeck": Stribeck(),
    "asymmetric": AsymmetricStribeck(Stribeck(F_c=20.0, F_s=26.0), Stribeck(F_c=15.0, F_s=18.0, delta=1.3)),
    "coulomb-viscous": CoulombViscous(F_c=20.0, sigma_2=50.0),
    "bristle": Bristle(N=8, sigma_0=2.5e5, delta_s=1e-5, sigma_2=30.0),
}
CONTROLLERS = {
    "pid": PIDController.from_bandwidth(20.0, 30.0),
    "smc": SMCController("smc"),
    "smc-pseudo": SMCController("smc-pseudo"),
    "smc-sat": SMCController("smc-sat"),
}


def _reference(seconds: float = 0.3, Ts: float = 5e-4) -> np.ndarray:
    """Sine with reversals, a standstill (stick) and a jump (saturation)."""
    t = np.arange(0, seconds, Ts)
    r = 1e-3 * np.sin(2 * np.pi * 5.0 * t)
    hold, jump = t > 0.67 * seconds, t > 0.83 * seconds
    r[hold] = r[hold][0]
    r[jump] += 2e-3
    return r


def assert_same(a, b, names=SIGNALS) -> None:
    for name in names:
        x, y = getattr(a, name), getattr(b, name)
        scale = max(float(np.max(np.abs(y))), 1e-300)
        err = float(np.max(np.abs(x - y))) / scale
        assert err <= RTOL, f"{name}: relative difference {err:.3g}"


@needs_compiler
@pytest.mark.parametrize("controller", CONTROLLERS, ids=str)
@pytest.mark.parametrize("friction", FRICTIONS, ids=str)
def test_backends_agree_for_every_friction_kind_and_controller(friction: str, controller: str) -> None:
    plant = AxisPlant(friction=FRICTIONS[friction], damping=5.0, force_limit=300.0)
    r = _reference()
    kwargs = dict(substeps=3)
    ref = simulate_closed_loop(plant, CONTROLLERS[controller], r, 5e-4, backend="python", **kwargs)
    fast = simulate_closed_loop(plant, CONTROLLERS[controller], r, 5e-4, backend="c", **kwargs)
    assert_same(fast, ref)
    # The run is not trivial: the axis moves, reverses and the force saturates.
    assert np.ptp(ref.position) > 1e-3 and np.max(np.abs(ref.motor_force)) == pytest.approx(300.0)


@needs_compiler
@pytest.mark.parametrize("controller", ["pid", "smc", "smc-sat"])
def test_backends_agree_with_observer_quantisation_noise_and_forces(controller: str) -> None:
    rng = np.random.default_rng(6)
    r = _reference()
    n = len(r)
    kwargs = dict(
        substeps=4,
        feedforward_force=5.0 * np.sign(np.gradient(r)),
        external_force=3.0 * np.sin(np.arange(n) * 0.3),
        position_noise=2e-8 * rng.standard_normal(n),
        encoder_resolution=1e-7,
        x0=1e-5,
        observer_bandwidth_hz=40.0,
    )
    plant = AxisPlant(friction=GMS(), damping=2.0)
    ref = simulate_closed_loop(plant, CONTROLLERS[controller], r, 5e-4, backend="python", **kwargs)
    fast = simulate_closed_loop(plant, CONTROLLERS[controller], r, 5e-4, backend="c", **kwargs)
    assert_same(fast, ref)
    assert np.all(np.abs(np.round(ref.measured_position / 1e-7) * 1e-7 - ref.measured_position) < 1e-15)


@needs_compiler
@pytest.mark.parametrize("friction", ["gms", "lugre", "dahl-0.5", "maxwell-slip", "bristle"])
def test_kernel_states_after_a_run_are_identical(friction: str) -> None:
    # The low-level kernels take the same arguments and update the same states in place.
    fk, fp, fs = FRICTIONS[friction].kernel()
    ck, cp, cs = CONTROLLERS["smc-pseudo"].kernel()
    ob, obs = observer_kernel(20.0, 0.0, 30.0)
    r = _reference(0.1)
    n = len(r)
    vr = np.gradient(r, 5e-4)
    args = (20.0, 1.0, 400.0, 5e-4, 2)
    zeros = [0.0] * n
    py_states = [list(fs), list(cs), list(obs)]
    py_out = [[0.0] * n for _ in range(5)]
    run_closed_loop(fk, fp, py_states[0], ck, cp, py_states[1], ob, py_states[2], *args, r.tolist(), vr.tolist(),
                    zeros, zeros, zeros, zeros, 0.0, 0.0, *py_out)
    c_states = [np.array(fs, dtype=float), np.array(cs), np.array(obs)]
    c_out = np.zeros((5, n))
    LIB.closed_loop(fk, fp, c_states[0], ck, cp, c_states[1], ob, c_states[2], *args, r, vr, np.zeros(n),
                    None, None, None, 0.0, 0.0, *c_out)
    for py, c in zip(py_states, c_states):
        np.testing.assert_allclose(c, py, rtol=RTOL, atol=1e-300)
    np.testing.assert_allclose(c_out, np.array(py_out), rtol=RTOL, atol=1e-12)


@needs_compiler
def test_compiled_gradient_is_numpy_gradient() -> None:
    f = np.cumsum(np.random.default_rng(1).standard_normal(1001))
    for n in (2, 3, 1001):
        assert np.array_equal(LIB.gradient(f[:n], 1e-4), np.gradient(f[:n], 1e-4))


@needs_compiler
@pytest.mark.parametrize("friction", ["gms", "gms-1", "lugre", "dahl", "dahl-0.5", "dahl-2", "maxwell-slip", "bristle"])
@pytest.mark.parametrize("substeps", [1, 3])
def test_driven_model_simulation_agrees(friction: str, substeps: int, monkeypatch) -> None:
    model = FRICTIONS[friction]
    t = np.linspace(0.0, 0.5, 2001)
    x = 15e-6 * np.sin(2 * np.pi * 3 * t) + 2e-3 * np.sin(2 * np.pi * 1 * t) ** 3
    v = np.gradient(x, t)
    state = model.step(model.initial_state(), 1e-3, 1e-4)[1]
    fast = [model.simulate_displacement(t, x, substeps), model.simulate_velocity(t, v, substeps, state=state)]
    monkeypatch.setenv("IDENT_CC", "none")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", native.CompiledBackendWarning)
        ref = [model.simulate_displacement(t, x, substeps), model.simulate_velocity(t, v, substeps, state=state)]
    for a, b in zip(fast, ref):
        assert_same(a, b, names=("force",))


@needs_compiler
def test_bristle_backends_agree_bit_for_bit(monkeypatch) -> None:
    # fmod is exact in IEEE arithmetic, so the snap of a bond gives the same bits in C and Python.
    plant = AxisPlant(friction=FRICTIONS["bristle"], damping=5.0, force_limit=300.0)
    r = _reference()
    runs = [simulate_closed_loop(plant, CONTROLLERS["pid"], r, 5e-4, substeps=3, backend=b) for b in ("python", "c")]
    for name in SIGNALS:
        assert np.array_equal(getattr(runs[0], name), getattr(runs[1], name)), name
    t = np.linspace(0.0, 0.5, 2001)
    x = 40e-6 * np.sin(2 * np.pi * 3 * t)
    fast = FRICTIONS["bristle"].simulate_displacement(t, x, 3).force
    monkeypatch.setenv("IDENT_CC", "none")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", native.CompiledBackendWarning)
        ref = FRICTIONS["bristle"].simulate_displacement(t, x, 3).force
    assert np.array_equal(fast, ref) and np.ptp(ref) > 10.0


def test_kernel_layout_is_the_one_table() -> None:
    # The C kind numbers are generated from ident.kernels.layout; the Python kernels use the same table.
    from ident.control import PID, SMC
    from ident.kernels import friction, layout

    assert native.source_text().startswith(layout.c_header())
    assert {name: friction.KIND_NAMES[lay.kind] for name, lay in layout.FRICTION.items()} == \
        {name: name for name in layout.FRICTION}
    assert (layout.CONTROLLER["pid"].kind, layout.CONTROLLER["smc"].kind) == (PID, SMC)
    for model in FRICTIONS.values():
        kind, p, st = model.kernel()
        assert layout.friction_sizes(kind, p) == (len(p), len(st))


def test_fallback_without_compiler_warns_once_and_gives_the_reference(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("IDENT_KERNEL_CACHE", str(tmp_path))
    monkeypatch.setenv("IDENT_CC", "none")
    plant = AxisPlant()
    pid = CONTROLLERS["pid"]
    r = _reference(0.05)
    with pytest.warns(native.CompiledBackendWarning, match="plain-Python"):
        auto = simulate_closed_loop(plant, pid, r, 5e-4, substeps=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # one note per process and configuration
        again = simulate_closed_loop(plant, pid, r, 5e-4, substeps=2)
        ref = simulate_closed_loop(plant, pid, r, 5e-4, substeps=2, backend="python")
    assert_same(auto, ref)
    assert_same(again, ref)
    with pytest.raises(RuntimeError, match="no C compiler"):
        simulate_closed_loop(plant, pid, r, 5e-4, substeps=2, backend="c")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="'backend' parameter"):
        simulate_closed_loop(plant, pid, r, 5e-4, backend="fortran")


def test_fallback_when_the_compiler_fails(monkeypatch, tmp_path) -> None:
    # `false` exists but fails like a broken toolchain: no half-built file is left.
    monkeypatch.setenv("IDENT_KERNEL_CACHE", str(tmp_path))
    monkeypatch.setenv("IDENT_CC", "false")
    with pytest.warns(native.CompiledBackendWarning, match="failed"):
        assert native.load() is None
    assert list(tmp_path.iterdir()) == []


def test_fallback_when_the_cache_folder_is_unusable(monkeypatch, tmp_path) -> None:
    monkeypatch.delenv("IDENT_CC", raising=False)
    if native.compiler() is None:
        pytest.skip("no C compiler on this machine")
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("IDENT_KERNEL_CACHE", str(blocker / "cache"))
    with pytest.warns(native.CompiledBackendWarning, match="a-file"):
        assert native.load() is None


@needs_compiler
def test_malformed_kernel_vectors_are_refused_before_the_c_call() -> None:
    fk, fp, fs = GMS().kernel()
    ck, cp, cs = CONTROLLERS["smc"].kernel()
    ob, obs = observer_kernel(20.0, 0.0, 0.0)
    r = np.zeros(4)
    args = (20.0, 0.0, 400.0, 1e-4, 1, r, None, None, None, None, None, 0.0, 0.0)
    LIB.simulate(fk, fp, list(fs), ck, cp, list(cs), ob, list(obs), *args)
    for bad in (dict(fs=fs[:-1]), dict(cs=cs + [0.0]), dict(fp=fp[:-1]), dict(ck=7), dict(fk=9)):
        kw = dict(fk=fk, fp=fp, fs=list(fs), ck=ck, cp=cp, cs=list(cs), ob=ob, obs=list(obs))
        kw.update(bad)
        with pytest.raises(ValueError):
            LIB.simulate(kw["fk"], kw["fp"], kw["fs"], kw["ck"], kw["cp"], kw["cs"], kw["ob"], kw["obs"], *args)
    with pytest.raises(ValueError, match="state"):
        LIB.drive(fk, fp, [0.0], [1e-3], [1e-4], 1)


@needs_compiler
def test_build_cache_is_keyed_by_source_and_safe_under_concurrency(monkeypatch, tmp_path) -> None:
    cache = tmp_path / "cache"
    monkeypatch.setenv("IDENT_KERNEL_CACHE", str(cache))
    # Two processes build into the empty cache at the same time.
    code = "from ident.kernels import native; lib = native.load(required=True); print(lib.path)"
    env = {**os.environ, "IDENT_KERNEL_CACHE": str(cache)}
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=env)
             for _ in range(2)]
    paths = {p.communicate(timeout=120)[0].strip() for p in procs}
    assert all(p.returncode == 0 for p in procs)
    assert len(paths) == 1
    lib = native.load(required=True)
    assert str(lib.path) in paths and lib.path.parent == cache
    assert lib.path.name == native.library_path(native.compiler(), native.source_text()).name
    assert [p.name for p in cache.iterdir()] == [lib.path.name]  # no temporary files left
    assert native.library_path(native.compiler(), native.source_text() + "\n") != lib.path


def _scenarios() -> list[ClosedLoopRun]:
    rng = np.random.default_rng(3)
    r = _reference(0.2)
    out = [ClosedLoopRun(AxisPlant(), PIDController.from_bandwidth(20.0, bw), r, 5e-4, substeps=2)
           for bw in (10.0, 20.0, 40.0)]
    for _ in range(5):  # Monte Carlo draws of the GMS attraction and the mass
        plant = AxisPlant(mass=20.0 * (1 + 0.05 * rng.standard_normal()),
                          friction=GMS(C=2000.0 * (1 + 0.2 * rng.standard_normal())))
        out.append(ClosedLoopRun(plant, SMCController("smc-sat", K=30.0), r, 5e-4, substeps=2,
                                 observer_bandwidth_hz=20.0))
    return out


def test_batch_equals_serial_on_process_and_thread_pools() -> None:
    scenarios = _scenarios()
    serial = [s.run() for s in scenarios]
    with ProcessPoolExecutor(2) as pool:
        pooled = simulate_batch(scenarios, pool, chunk_size=3)
    default = simulate_batch(scenarios, reduce=rms_error)  # threads for the compiled backend
    with ThreadPoolExecutor(2) as pool:
        threaded = simulate_batch(scenarios, pool)
    assert len(pooled) == len(threaded) == len(default) == len(scenarios)
    for a, b, c, rms in zip(pooled, serial, threaded, default):
        assert_same(a, b)
        assert_same(c, b)
        assert rms == rms_error(b)
    # The Python backend on the default pool (processes).
    py = simulate_batch(scenarios[:2], chunk_size=1, max_workers=2, backend="python", reduce=rms_error)
    assert py == pytest.approx([rms_error(b) for b in serial[:2]], rel=RTOL)
    assert simulate_batch([]) == []
    with pytest.raises(TypeError, match=r"scenarios\[0\]"):
        simulate_batch([object()])
    with pytest.raises(ValueError, match="chunk_size"):
        simulate_batch(scenarios, chunk_size=0)


def test_batch_on_a_local_dask_cluster() -> None:
    distributed = pytest.importorskip("distributed")
    scenarios = _scenarios()[:4]
    serial = [rms_error(s.run()) for s in scenarios]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        result = simulate_batch(scenarios, client.get_executor(), reduce=rms_error, chunk_size=2)
    assert result == serial


@pytest.mark.benchmark
@needs_compiler
def test_compiled_backend_speed_ratio() -> None:
    # A ratio, not a wall-clock limit: GMS N=4 with SMC at 10 kHz, best of interleaved runs.
    plant = AxisPlant(friction=GMS())
    smc = SMCController("smc")
    t = np.arange(0, 0.5, 1e-4)
    r = 0.03 * np.sin(2 * np.pi * 0.5 * t)
    best = {"python": np.inf, "c": np.inf}
    for _ in range(3):
        for backend in best:
            t0 = time.perf_counter()
            simulate_closed_loop(plant, smc, r, 1e-4, substeps=1, backend=backend)
            best[backend] = min(best[backend], time.perf_counter() - t0)
    ratio = best["python"] / best["c"]
    print(f"\n[figure] compiled vs Python, GMS N=4 SMC 10 kHz: {ratio:.0f}x "
          f"({best['c'] / 0.5 * 1e3:.2f} vs {best['python'] / 0.5 * 1e3:.1f} ms per simulated s)")
    assert ratio > 20.0


def test_a_compiler_without_the_vector_intrinsics_still_builds_the_scalar_kernel(tmp_path) -> None:
    # A wrapper compiler that refuses the vector sections (as one without AVX-512 support would) and
    # builds the source with them compiled out: the kernel still builds and runs, with no vector lanes.
    real = native.compiler()
    if real is None:
        pytest.skip("no C compiler")
    wrapper = tmp_path / "cc"
    wrapper.write_text("#!/bin/sh\ncase \" $* \" in *' -DIDENT_NO_VECTOR_LANES '*) exec "
                       + " ".join(real) + " \"$@\";; esac\necho 'unknown target feature' >&2\nexit 1\n")
    wrapper.chmod(0o755)
    target = tmp_path / "k.so"
    native.build([str(wrapper)], native.source_text(), target)
    lib = native.KernelLibrary.open(target)
    assert lib.vector_lanes() == 0 and lib.wide_lanes() == 0

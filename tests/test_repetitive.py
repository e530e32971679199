"""Repetitive control: the memory loop of one period added to the closed loop.

Both engine backends run it on the same ring buffer (same numbers); on a mass with a known
periodic disturbance force it learns the disturbance period after period; with a zero
learning gain the loop is exactly the plain controller's; ``+rc`` runs of ``validate``
report the glitch of each revolution, and bad input is refused in one line.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ident.cli import main
from ident.control import PIDController, SMCController
from ident.control.repetitive import RepetitiveControl, period_samples, repetitive_step
from ident.errors import InputError
from ident.kernels import native
from ident.modelfile import model_to_dict, write_model
from ident.models import GMS, AxisPlant, CoulombViscous
from ident.simulation.engine import observer_kernel, run_closed_loop, simulate_closed_loop
from ident.validation.build import ScenarioOptions
from ident.validation.metrics import glitch_per_revolution
from ident.validation.run import parse_run, reference_period, run_specs

LIB = native.load()
needs_compiler = pytest.mark.skipif(LIB is None, reason="no working C compiler: compiled backend unavailable")
SIGNALS = ("position", "measured_position", "velocity", "motor_force", "friction")

TS = 1e-4
PERIOD = 1000  # samples: a 0.1 s period at 10 kHz
PERIODS = 8


def _disturbance(n: int) -> np.ndarray:
    """A periodic force [N] with harmonics near the PID's bandwidth (10, 20, 30, 50 Hz)."""
    phase = 2.0 * np.pi * np.arange(n) / PERIOD
    return 15.0 * np.sin(phase) + 10.0 * np.sin(2 * phase + 0.4) + 8.0 * np.sin(3 * phase + 1.0) \
        + 4.0 * np.sin(5 * phase + 2.0)


def _peak_per_period(error: np.ndarray) -> np.ndarray:
    return np.abs(error[: PERIODS * PERIOD]).reshape(PERIODS, PERIOD).max(axis=1)


def _mass_run(repetitive: RepetitiveControl | None, backend: str = "auto"):
    plant = AxisPlant(friction=CoulombViscous(F_c=0.0, sigma_2=0.0))
    pid = PIDController.from_bandwidth(plant.mass, 30.0)
    n = PERIODS * PERIOD
    return simulate_closed_loop(plant, pid, np.zeros(n), TS, substeps=1, external_force=_disturbance(n),
                                repetitive=repetitive, backend=backend)


def test_learns_a_known_periodic_disturbance_period_after_period() -> None:
    plain = _peak_per_period(_mass_run(None).error)
    learnt = _peak_per_period(_mass_run(RepetitiveControl(PERIOD)).error)
    # Without memory every period is alike; the first period of pid+rc has nothing learnt yet.
    assert plain[-1] == pytest.approx(plain[1], rel=1e-3)
    assert learnt[0] == pytest.approx(plain[0], rel=1e-12)
    # The default gains learn most of the disturbance: the error falls period after period
    # (from the second on: the first holds the start-up transient, below the steady error).
    assert np.all(np.diff(learnt[1:]) < 0)
    assert learnt[-1] < 0.15 * learnt[1]
    assert learnt[-1] < 0.1 * plain[-1]


def test_zero_gain_is_exactly_the_plain_controller() -> None:
    plant = AxisPlant(friction=GMS())
    t = np.arange(3 * 400) * 5e-4
    r = 1e-3 * np.sin(2 * np.pi * t / 0.2)
    for controller in (PIDController.from_bandwidth(plant.mass, 30.0),
                       SMCController(switching="smc-pseudo", lam=300.0, K=40.0, delta=2e-4, mass=20.0)):
        for backend in ("python", "auto"):
            plain = simulate_closed_loop(plant, controller, r, 5e-4, substeps=2, backend=backend)
            zero = simulate_closed_loop(plant, controller, r, 5e-4, substeps=2, backend=backend,
                                        repetitive=RepetitiveControl(400, gain=0.0, lead=5))
            for name in SIGNALS:
                assert np.array_equal(getattr(zero, name), getattr(plain, name)), (backend, name)


@needs_compiler
@pytest.mark.parametrize("controller", ["pid", "smc-pseudo"])
def test_backends_agree_with_repetitive_control(controller: str) -> None:
    rng = np.random.default_rng(3)
    plant = AxisPlant(friction=GMS(), damping=1.0)
    n = 4 * 300
    t = np.arange(n) * 5e-4
    r = 2e-4 * np.sin(2 * np.pi * t / 0.15)
    ctrl = PIDController.from_bandwidth(20.0, 30.0) if controller == "pid" else \
        SMCController(switching="smc-pseudo", lam=300.0, K=40.0, delta=2e-4, mass=20.0)
    rc = RepetitiveControl(300, gain=5e5, lead=4, filter=(0.1, 0.2, 0.4, 0.2, 0.1))
    kwargs = dict(substeps=3, position_noise=1e-8 * rng.standard_normal(n), encoder_resolution=5e-9,
                  observer_bandwidth_hz=20.0, external_force=2.0 * np.sin(np.arange(n) * 0.05), repetitive=rc)
    ref = simulate_closed_loop(plant, ctrl, r, 5e-4, backend="python", **kwargs)
    fast = simulate_closed_loop(plant, ctrl, r, 5e-4, backend="c", **kwargs)
    learnt = np.abs(ref.motor_force - simulate_closed_loop(plant, ctrl, r, 5e-4, backend="c",
                                                           **{**kwargs, "repetitive": None}).motor_force)
    assert learnt[-300:].max() > 0.1  # the memory loop acts
    for name in SIGNALS:
        a, b = getattr(fast, name), getattr(ref, name)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(np.abs(b).max(), 1e-300), err_msg=name)


@needs_compiler
def test_kernel_ring_buffer_after_a_run_is_identical() -> None:
    fk, fp, fs = GMS().kernel()
    ck, cp, cs = PIDController.from_bandwidth(20.0, 30.0).kernel()
    ob, obs = observer_kernel(20.0, 0.0, 0.0)
    rp, rs = RepetitiveControl(50, gain=1e6, lead=3).kernel()
    n = 130  # the slot wraps around the ring (memory 52) twice
    r = 1e-4 * np.sin(2 * np.pi * np.arange(n) / 50)
    vr = np.gradient(r, 1e-3)
    zeros = [0.0] * n
    args = (20.0, 0.0, 400.0, 1e-3, 4)
    py_rs, py_out = list(rs), [[0.0] * n for _ in range(5)]
    run_closed_loop(fk, fp, list(fs), ck, cp, list(cs), ob, list(obs), *args, r.tolist(), vr.tolist(), zeros, zeros,
                    zeros, zeros, 0.0, 0.0, *py_out, rp, py_rs)
    c_rs, c_out = np.array(rs), np.zeros((5, n))
    LIB.closed_loop(fk, fp, list(fs), ck, cp, list(cs), ob, list(obs), *args, r, vr, np.zeros(n), None, None, None,
                    0.0, 0.0, *c_out, rp, c_rs)
    assert py_rs[0] == c_rs[0] == n % 52
    np.testing.assert_allclose(c_rs, py_rs, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(c_out, np.array(py_out), rtol=1e-9, atol=1e-15)
    with pytest.raises(ValueError, match="rs must have"):
        LIB.closed_loop(fk, fp, list(fs), ck, cp, list(cs), ob, list(obs), *args, r, vr, np.zeros(n), None, None,
                        None, 0.0, 0.0, *c_out, rp, c_rs[:-1])


def test_step_is_the_formula() -> None:
    # u_rc(k) = sum_j q_j [u_rc(k - N + j) + k_rc e(k - N + lead + j)] on a random error sequence.
    rng = np.random.default_rng(1)
    n_per, lead, k_rc, q = 7, 2, 3.0, (0.25, 0.5, 0.25)
    rp, rs = RepetitiveControl(n_per, gain=k_rc, lead=lead, filter=q).kernel()
    e = rng.standard_normal(40)
    u = [repetitive_step(rp, rs, float(x)) for x in e]

    def at(seq, i):
        return seq[i] if i >= 0 else 0.0

    for k in range(len(e)):
        want = sum(qj * (at(u, k - n_per + j) + k_rc * at(e, k - n_per + lead + j)) for j, qj in zip((-1, 0, 1), q))
        assert u[k] == pytest.approx(want, rel=1e-12, abs=1e-15)


def test_labels_and_period_of_the_circle() -> None:
    specs = run_specs("pid+rc", ["pid", "smc-pseudo+ff+rc", "smc+rc"], period=100000)
    assert [s.label for s in specs] == ["pid+rc", "pid", "smc-pseudo+ff+rc", "smc+rc"]
    assert specs[0].repetitive == RepetitiveControl(100000)
    assert specs[1].repetitive is None and specs[2].feedforward == "gms"
    assert run_specs("pid", ["pid+rc"], gains={"rc_gain": 1e5}, period=100)[1].repetitive.gain == 1e5
    assert reference_period(ScenarioOptions(duration=50.0)) == 100000
    assert reference_period(ScenarioOptions(reference="sine", frequency=0.5, duration=4.0)) == 20000
    assert period_samples(0.1, 1e-4) == 100000
    assert glitch_per_revolution(np.arange(1.0, 11.0), "sine") == (1.5, 3.5, 5.5, 7.5, 9.5)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: run_specs("pid", ["pid+rc"]), "The 'period' parameter must be given for a +rc run"),
        (lambda: parse_run("pid+rc+ff"), "optionally with +ff, +rc or +ff+rc"),
        (lambda: parse_run("lqr+rc"), "'lqr+rc' is not a run"),
        (lambda: reference_period(ScenarioOptions(reference="ref.csv", duration=50.0)),
         "must be circle or sine for repetitive control"),
        (lambda: reference_period(ScenarioOptions(frequency=0.3, duration=50.0)), "a whole number of samples"),
        (lambda: reference_period(ScenarioOptions(duration=15.0)), "at least 2 revolutions"),
        (lambda: RepetitiveControl(100, lead=99), "The 'lead' parameter must be an int in [0, 98]"),
        (lambda: RepetitiveControl(100, gain=-1.0), "The 'gain' parameter must be a finite number >= 0"),
        (lambda: RepetitiveControl(100, filter=(0.5, 0.5)), "odd number of symmetric"),
        (lambda: RepetitiveControl(100, filter=(0.6, 0.6, 0.6)), "sum at most 1"),
        (lambda: RepetitiveControl.for_design(100, {"rc_gain": 1.0, "rc_lead": 2.5}), "whole number of samples"),
    ],
)
def test_bad_input_is_refused_in_one_line(call, message) -> None:
    with pytest.raises(InputError) as info:
        call()
    assert message in str(info.value)
    assert "\n" not in str(info.value)


@pytest.fixture()
def design(tmp_path: Path) -> Path:
    path = tmp_path / "gms.json"
    write_model(path, model_to_dict(GMS(), plant={"mass": 20.0, "damping": 0.0}))
    return path


FAST = ["--radius", "0.01", "--frequency", "1", "--sample-time", "2e-4"]


def test_validate_reports_the_glitch_of_each_revolution(design: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "rc"
    code = main(["validate", "--model", str(design), "--controller", "pid", "--compare", "pid+rc",
                 "--duration", "4", "--rc-lead", "12", "--out", str(out), *FAST])
    assert code == 0
    printed = capsys.readouterr().out
    metrics = json.loads((out / "metrics.json").read_text())
    plain, learnt = metrics["pid"]["glitch_per_revolution"], metrics["pid+rc"]["glitch_per_revolution"]
    assert len(plain) == len(learnt) == 4
    assert metrics["pid"]["units"]["glitch_per_revolution"] == "m"
    # Means of the four quadrant glitches of each revolution.
    assert plain == pytest.approx([float(np.mean(metrics["pid"]["glitches"][4 * i:4 * i + 4])) for i in range(4)])
    assert learnt[-1] < 0.8 * learnt[0] and learnt[-1] < 0.8 * plain[-1]
    assert "pid+rc" in printed and "per rev [um]:" in printed
    assert (out / "glitch_per_revolution.png").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--controller", "pid+rc"], "--duration must cover at least 2 revolutions"),
        (["--controller", "pid", "--compare", "pid+rc", "--duration", "10", "--frequency", "0.3"],
         "--frequency must give a whole number of samples"),
        (["--controller", "pid", "--compare", "pid+rc", "--duration", "30", "--rc-lead", "1e6"], "--rc-lead must"),
    ],
)
def test_validate_bad_rc_input_exits_2(design: Path, tmp_path: Path, capsys, argv, message) -> None:
    out = tmp_path / "never"
    code = main(["validate", "--model", str(design), *argv, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1, err
    assert not out.exists()

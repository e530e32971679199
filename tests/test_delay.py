"""Drive delay and first-order lag: recovery over seeds, the effect on the GMS fit, bad input."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from ident.cli import main
from ident.data.dataset import Dataset
from ident.data.delay import (
    DriveEstimate,
    acting_force,
    check_drive_setting,
    estimate_drive,
    estimate_record_drive,
    first_order_lag,
    fractional_shift,
)
from ident.data.generators import generate_presliding
from ident.data.loaders import write_csv
from ident.errors import InputError
from ident.fitting.gms import estimate_gms_drive, fit_gms, measured_friction
from ident.modelfile import model_to_dict, write_model
from ident.models import Stribeck

TS = 1e-3
TAU = 1.0 / (2.0 * np.pi * 600.0)  # a 600 Hz current loop
SHORT = {"amplitudes": (30e-6, 20e-6, 12e-6, 6e-6, 3e-6), "frequency": 0.5, "gross_amplitude": 1e-3, "gross_cycles": 1}
HELD_OUT = {"amplitudes": (25e-6, 15e-6, 8e-6, 4e-6, 2e-6), "frequency": 0.5, "gross_amplitude": 0.0}


def command_for(acting: np.ndarray, tau: float) -> np.ndarray:
    """The command whose first-order lag (interval means, :func:`first_order_lag`) is ``acting``."""
    from scipy.signal import lfilter

    if tau == 0.0:
        return acting.copy()
    a = math.exp(-TS / tau)
    b = tau / TS * (1.0 - a)
    return lfilter([1.0, -a], [1.0 - b, b * (1.0 - a) - a * (1.0 - b)], acting - acting[0]) + acting[0]


def test_command_for_inverts_the_lag() -> None:
    u = np.r_[np.zeros(3), np.random.default_rng(0).normal(size=500)]  # from rest
    assert np.allclose(first_order_lag(command_for(u, TAU), TAU, TS), u, atol=1e-12)


def inertia_record(delay_samples: float, tau: float, seed: int) -> Dataset:
    """A 20 kg mass driven by a held multisine force (exact zero-order-hold integration), the
    command logged with 0.05 N noise, the position (5 nm encoder) ``delay_samples`` late."""
    rng = np.random.default_rng(seed)
    t = np.arange(6000) * TS
    freqs = np.array([2.0, 7.0, 19.0, 41.0, 83.0, 157.0, 241.0])
    u = sum(np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi)) for f in freqs)
    v = np.r_[0.0, np.cumsum(u[:-1])] * TS / 20.0
    x = np.r_[0.0, np.cumsum(v[:-1] * TS + u[:-1] * TS**2 / 40.0)]
    x_log = np.round(fractional_shift(x, delay_samples) / 5e-9) * 5e-9
    force = command_for(np.asarray(u), tau) + 0.05 * rng.standard_normal(t.size)
    return Dataset(time=t, position=x_log, force=force, source="inertia")


@pytest.mark.parametrize("tau", [0.0, TAU])
@pytest.mark.parametrize("delay_samples", [0.0, 1.0, 2.5])
def test_delay_and_lag_recovered_over_seeds(delay_samples: float, tau: float) -> None:
    for seed in (0, 1, 2):
        e = estimate_record_drive(inertia_record(delay_samples, tau, seed), 20.0, delay="auto", lag="auto",
                                  cutoff_hz=400.0)
        print(f"truth delay {delay_samples} samples, lag {tau * 1e6:.1f} us; seed {seed}: {e.report()}")
        assert abs(e.delay_samples - delay_samples) < 0.05
        assert abs(e.lag - tau) < 15e-6
        assert e.delay_stderr is not None and e.lag_stderr is not None
        assert abs(e.delay - delay_samples * TS) < 4 * e.delay_stderr + 5e-6
        assert e.rms is not None and e.rms_uncorrected is not None and e.rms <= e.rms_uncorrected


def test_given_lag_and_the_correction_restore_the_force() -> None:
    d = inertia_record(1.0, TAU, 0)
    e = estimate_record_drive(d, 20.0, delay="auto", lag=TAU, cutoff_hz=400.0)
    assert abs(e.delay_samples - 1.0) < 0.03 and e.lag == TAU and e.lag_setting == "given"
    fixed = e.correct(d)
    assert fixed.meta["drive_correction"]["lag"] == TAU and fixed.force is not d.force
    again = estimate_record_drive(fixed, 20.0, delay="auto", cutoff_hz=400.0)
    assert abs(again.delay_samples + 0.5) < 0.03  # the corrected force is at the sample instants: the hold undone
    assert d.force.flags.writeable is False


def test_shift_and_lag_are_exact_on_simple_signals() -> None:
    t = np.arange(10) * TS
    ramp = np.arange(10.0)
    assert np.allclose(acting_force(t, ramp, 2.5e-3)[4:], ramp[4:] - 2.5)  # cubic interpolation is exact on a ramp
    step = first_order_lag(np.r_[0.0, np.ones(9)], TAU, TS)
    assert math.isclose(step[1], 1 - TAU / TS * (1 - math.exp(-TS / TAU)))  # mean of the first interval
    assert np.array_equal(first_order_lag(ramp, 0.0, TS), ramp)


def test_estimate_carries_what_it_draws() -> None:
    t = np.arange(3000) * TS
    f = np.sin(2 * np.pi * 5 * t) + 0.3 * np.sin(2 * np.pi * 60 * t)
    e = estimate_drive(t, f, acting_force(t, f, 2e-3), hold=False)
    assert abs(e.delay_samples - 2.0) < 1e-3 and e.delay_setting == "auto" and e.lag_setting == "none"
    doc = json.loads(json.dumps(e.to_dict()))
    assert doc["delay_samples"] == pytest.approx(2.0, abs=1e-3) and doc["lag"] == 0.0
    fig = e.plot()
    assert len(fig.axes) == 1 and len(fig.axes[0].lines) >= 2
    assert "delay 2 ms" in e.report() and "lag 0 (none)" in e.report()


# ----------------------------------------------------------------------------- the GMS fit


def drive_record(seed: int, delay_samples: float, tau: float, **settings: object) -> Dataset:
    """A generated pre-sliding record as a drive would log it: the command through a lag, the position late."""
    exp = generate_presliding(seed=seed, **settings)  # type: ignore[arg-type]
    r = exp.response
    rng = np.random.default_rng(seed + 1000)
    force = command_for(r.motor_force, tau) + 0.05 * rng.standard_normal(len(r.t))
    x = np.round(fractional_shift(r.position, delay_samples) / 5e-9) * 5e-9
    return replace(exp.dataset, force=force, position=x, friction=fractional_shift(r.friction, delay_samples))


def test_clean_record_estimates_no_delay() -> None:
    rec = measured_friction(generate_presliding(seed=0, **SHORT).dataset, mass=20.0)
    e = estimate_gms_drive(rec, Stribeck(), elements=4, rounds=1)
    print(e.report())
    assert abs(e.delay_samples) < 0.1 and e.lag == 0.0


def test_correction_helps_the_held_out_prediction() -> None:
    """Position 1 sample late and a 600 Hz current loop: held-out NRMSE with and without the correction."""
    rec = measured_friction(drive_record(0, 1.0, TAU, **SHORT), mass=20.0)
    held = measured_friction(drive_record(100, 1.0, TAU, **HELD_OUT), mass=20.0)
    plain = fit_gms(rec, Stribeck(), elements=4, compare=False, held_out=[("held-out", held)])
    fixed = fit_gms(rec, Stribeck(), elements=4, compare=False, held_out=[("held-out", held)], delay="auto",
                    lag=TAU)
    before, after = plain.validations["refined"][1].nrmse, fixed.validations["refined"][1].nrmse
    print(f"held-out NRMSE: {100 * before:.3f} % as logged, {100 * after:.3f} % corrected; {fixed.drive.report()}")
    assert fixed.drive is not None and abs(fixed.drive.delay_samples - 1.0) < 0.15
    assert after < 0.6 * before and after < 0.003
    assert fixed.to_dict()["drive"]["lag"] == TAU and "drive: delay" in fixed.report()
    assert plain.drive is None and "drive" not in plain.to_dict()


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("value", ["soon", "nan", True, None, [1e-3]])
def test_bad_setting_is_one_line(value: object) -> None:
    with pytest.raises(InputError, match=r"^The 'delay' parameter must be 'auto', 'none' or a delay in s\. Got "):
        check_drive_setting("delay", value)


def test_delay_longer_than_a_tenth_of_the_record() -> None:
    rec = measured_friction(generate_presliding(seed=0, amplitudes=(20e-6,), frequency=1.0,
                                                gross_amplitude=0.0).dataset, mass=20.0)
    duration = rec.time[-1] - rec.time[0] + TS
    with pytest.raises(InputError, match=r"^The 'delay' parameter must be at most a tenth of the record"):
        fit_gms(rec, Stribeck(), elements=2, delay=0.2 * duration)
    with pytest.raises(InputError, match=r"^The 'lag' parameter must be"):
        fit_gms(rec, Stribeck(), elements=2, lag=-1e-3)
    t = np.arange(100) * TS
    with pytest.raises(InputError, match="max_delay"):
        estimate_drive(t, t, t, max_delay=0.05)


def test_cli_delay_errors(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    write_model(tmp_path / "fitting" / "static.json", model_to_dict(Stribeck(), plant={"mass": 20.0}))
    exp = generate_presliding(seed=0, amplitudes=(20e-6,), frequency=1.0, gross_amplitude=0.0)
    write_csv(exp.dataset, tmp_path / "rec.csv")
    assert main(["fit-gms", "rec.csv", "--quiet", "--delay", "soon"]) == 2
    err = capsys.readouterr().err
    assert err.strip().count("\n") == 0 and "--delay soon: expected auto, none or a number of seconds" in err
    assert main(["fit-gms", "rec.csv", "--quiet", "--lag=-1e-3"]) == 2
    assert "--lag -1e-3: expected auto, none or a number of seconds >= 0" in capsys.readouterr().err
    assert main(["fit-gms", "rec.csv", "--quiet", "--delay", "10"]) == 2
    err = capsys.readouterr().err
    print(err)
    assert err.strip().count("\n") == 0 and "rec.csv: --delay: must be at most a tenth of the record" in err
    assert not (tmp_path / "fitting" / "gms.json").exists()


def test_fixed_estimate_is_identity_at_zero() -> None:
    e = DriveEstimate.fixed(0.0, 0.0, TS)
    f = np.arange(5.0)
    assert e.is_identity and np.array_equal(e.apply(np.arange(5) * TS, f), f)


def test_the_drive_delays_standard_error_carries_an_error_that_differs_from_branch_to_branch() -> None:
    # A reference whose delay is 1.3 ms on some branches and 1.7 ms on others (an error of the record
    # that changes from turn to turn): the residuals alone see a fit of small scatter, the branch
    # jackknife sees the branches disagree, and its standard error covers the mean delay.
    from ident.data.delay import acting_force, estimate_drive

    t = np.arange(8000) * 1e-3
    f = np.sin(2 * np.pi * 3 * t) + 0.5 * np.sin(2 * np.pi * 40 * t) + 0.3 * np.sin(2 * np.pi * 17 * t)
    cuts = list(range(500, 8000, 500))
    ref = np.empty_like(t)
    for j, (lo, hi) in enumerate(zip([0, *cuts], [*cuts, 8000])):
        ref[lo:hi] = acting_force(t, f, delay=1.3e-3 if j % 2 else 1.7e-3)[lo:hi]
    alone = estimate_drive(t, f, ref, hold=False)
    jack = estimate_drive(t, f, ref, hold=False, branches=cuts)
    assert jack.delay == alone.delay and jack.delay_stderr > 3.0 * alone.delay_stderr
    assert abs(jack.delay - 1.5e-3) <= 3.0 * jack.delay_stderr
    assert "jackknife" in jack.method and "jackknife" not in alone.method

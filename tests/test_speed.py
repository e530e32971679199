"""What ``ident validate`` costs: the numpy zero-phase filter of the chattering index against
scipy's, min/max decimation of the figures, imports on demand, and (marked ``benchmark``,
deselected by default) the end-to-end cost against the kernel's."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from ident.validation.metrics import (
    butter_lowpass_sos,
    chattering_index,
    chattering_indices,
    sos_filter,
    sos_filtfilt,
)
from ident.validation.plots import minmax_indices

ROOT = Path(__file__).resolve().parent.parent


def scipy_chattering(u: np.ndarray, sample_time: float, cutoff_hz: float = 100.0) -> float:
    """The chattering index as it was computed with scipy.signal (the reference)."""
    fs = 1.0 / sample_time
    sos = signal.butter(4, cutoff_hz / (0.5 * fs), output="sos")
    padlen = min(len(u) - 1, int(10 * fs / cutoff_hz))
    return float(np.sqrt(np.mean((u - signal.sosfiltfilt(sos, u, padlen=padlen)) ** 2)))


@pytest.mark.parametrize("order", [2, 4, 6, 8])
@pytest.mark.parametrize("cutoff", [1e-3, 0.02, 0.3, 0.9])
def test_butterworth_sections_are_scipys(order: int, cutoff: float) -> None:
    np.testing.assert_allclose(butter_lowpass_sos(order, cutoff), signal.butter(order, cutoff, output="sos"),
                               rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("order", [1, 3, 5])
def test_odd_orders_are_the_same_filter(order: int) -> None:
    # The sections group the zeros differently from scipy's; the transfer function is the same.
    x = np.random.default_rng(order).normal(size=3000)
    ours = sos_filter(butter_lowpass_sos(order, 0.05), x[None], np.zeros((1, 2 * ((order + 1) // 2))))[0]
    np.testing.assert_allclose(ours, signal.sosfilt(signal.butter(order, 0.05, output="sos"), x), atol=1e-12)


@pytest.mark.parametrize("n", [1, 2, 31, 32, 33, 1000, 20011])
@pytest.mark.parametrize("cutoff", [0.002, 0.02, 0.5])
def test_blocked_filter_is_the_sample_recursion(n: int, cutoff: float) -> None:
    rng = np.random.default_rng(n)
    sos = signal.butter(4, cutoff, output="sos")
    x = rng.normal(size=(3, n)).cumsum(axis=1)
    # Start from the steady state of a level near the first sample (as the zero-phase filter does).
    zi = signal.sosfilt_zi(sos).ravel() * (x[:, :1] + rng.normal(size=(3, 1)))
    ours = sos_filter(sos, x, zi)
    theirs = np.stack([signal.sosfilt(sos, row, zi=z.reshape(2, 2))[0] for row, z in zip(x, zi)])
    # Both round; near the unit circle (low corners) rounding grows like 1 / (1 - |pole|)^2.
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9 * np.abs(theirs).max())


@pytest.mark.parametrize("n, padlen", [(2, 1), (50, 49), (5000, 1000), (100003, 1000)])
def test_zero_phase_filter_is_sosfiltfilt(n: int, padlen: int) -> None:
    x = np.random.default_rng(n).normal(size=(2, n)).cumsum(axis=1)
    sos = signal.butter(4, 0.02, output="sos")
    theirs = np.stack([signal.sosfiltfilt(sos, row, padlen=padlen) for row in x])
    np.testing.assert_allclose(sos_filtfilt(sos, x, padlen), theirs, rtol=0, atol=1e-9 * np.abs(theirs).max())


@pytest.mark.parametrize("seed", range(3))
def test_chattering_index_is_the_scipy_figure(seed: int) -> None:
    rng = np.random.default_rng(seed)
    t = np.arange(60_000) * 1e-4
    # A smooth force, a switching part at a random level and noise.
    u = 20 * np.sin(2 * np.pi * 0.5 * t) + rng.uniform(0.1, 30) * np.sign(np.sin(2 * np.pi * 900 * t)) \
        + rng.normal(0, 0.5, t.size)
    both = np.stack([u, 0.3 * u[::-1]])
    ref = [scipy_chattering(row, 1e-4) for row in both]
    np.testing.assert_allclose(chattering_indices(both, 1e-4), ref, rtol=1e-12)
    assert chattering_index(u, 1e-4) == pytest.approx(ref[0], rel=1e-12)
    # A slower controller rate and another corner.
    assert chattering_index(u[::4], 4e-4, 50.0) == pytest.approx(scipy_chattering(u[::4], 4e-4, 50.0), rel=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_minmax_decimation_keeps_every_column_extreme(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, columns = int(rng.integers(1000, 200_000)), int(rng.integers(50, 900))
    v = rng.normal(size=n).cumsum()
    v[rng.integers(0, n, 5)] += rng.normal(0, 100, 5)  # glitches of one sample
    keep = minmax_indices(v, columns)
    assert np.all(np.diff(keep) > 0) and keep[0] == 0 and keep[-1] == n - 1
    assert len(keep) <= 2 * columns + 2
    # Every run of samples that falls in one pixel column shows the same range as the full line.
    run = -(-n // columns)
    for start in range(0, n, run):
        part = keep[(keep >= start) & (keep < start + run)]
        assert v[part].max() == v[start:start + run].max() and v[part].min() == v[start:start + run].min()


def test_short_lines_are_drawn_whole() -> None:
    np.testing.assert_array_equal(minmax_indices(np.arange(10.0), 5), np.arange(10))


def test_validation_loads_no_scipy_signal_and_help_no_numpy() -> None:
    # A validation run (metrics and figure) and the gain tables of the command line, in a fresh interpreter.
    code = ("import sys\n"
            "import ident.validation.gains\n"
            "assert 'numpy' not in sys.modules, 'the gain tables pull numpy'\n"
            "from ident.validation.build import ScenarioOptions\n"
            "from ident.validation.run import validate\n"
            "run = validate('fitting/gms.json', 'smc', options=ScenarioOptions(duration=3.0))\n"
            "run.result.plot()\n"
            "heavy = [m for m in ('scipy.signal', 'pandas', 'casadi') if m in sys.modules]\n"
            "assert not heavy, heavy\n")
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, timeout=120)


@pytest.mark.benchmark
def test_end_to_end_cost_per_simulated_second_is_near_the_kernels() -> None:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_validate import measure

    figures = measure(durations=(3.0, 23.0), repeat=2, python_seconds=1.0, kernel_seconds=10.0)
    print(figures.report())
    # Ratios of times taken in the same run, never a wall-clock limit: what the command adds
    # to its own simulation (start-up and figure cancel in the difference; metrics, copies
    # and drawing per sample stay), and the end to end cost against the plain-Python loop.
    assert figures.end_to_end_ms() <= 4.0 * figures.command_kernel_ms
    assert figures.python_ms >= 10.0 * figures.end_to_end_ms()

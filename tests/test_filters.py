"""The numpy filters and spectra of :mod:`ident.data.filters` against scipy.signal's own functions
(random signals, several orders, corners and lengths, records just longer than the pad), and
the fitting commands' paths running without importing scipy.signal or scipy.stats."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from ident.data import filters
from ident.data.filters import (
    butter_lowpass_sos,
    cheby1_lowpass_sos,
    cross_spectral_density,
    decimate,
    default_padlen,
    filtfilt,
    first_order_filter,
)

ROOT = Path(__file__).resolve().parent.parent


def walk(n: int, seed: int, rows: int | None = None) -> np.ndarray:
    """A random walk plus noise: a large low-frequency part and a broad spectrum."""
    rng = np.random.default_rng(seed)
    shape = (n,) if rows is None else (rows, n)
    return 1e-3 * rng.normal(size=shape).cumsum(axis=-1) + 1e-4 * rng.normal(size=shape)


def close(ours: np.ndarray, theirs: np.ndarray, rel: float) -> None:
    """Equal to ``rel`` times the size of the reference signal."""
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=rel * np.abs(theirs).max())


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5, 8])
@pytest.mark.parametrize("cutoff", [0.01, 0.08, 0.4, 0.9])
def test_chebyshev_sections_are_scipys(order: int, cutoff: float) -> None:
    ours, theirs = cheby1_lowpass_sos(order, 0.05, cutoff), signal.cheby1(order, 0.05, cutoff, output="sos")
    if order % 2 == 0:
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-14)
    # Odd orders group the zeros differently: compare the filters (their frequency responses).
    w = np.linspace(0.0, np.pi, 257)
    np.testing.assert_allclose(signal.sosfreqz(ours, w)[1], signal.sosfreqz(theirs, w)[1], rtol=0, atol=1e-12)


@pytest.mark.parametrize("order, cutoff", [(2, 0.005), (3, 0.1), (4, 0.02), (4, 0.2), (5, 0.5)])
@pytest.mark.parametrize("extra", [1, 2, 40, 5000])
def test_filtfilt_is_scipys_transfer_function_filtfilt(order: int, cutoff: float, extra: int) -> None:
    sos = butter_lowpass_sos(order, cutoff)
    b, a = signal.butter(order, cutoff)
    assert default_padlen(sos) == 3 * (order + 1)
    x = walk(default_padlen(sos) + extra, seed=order + extra)
    ours = filtfilt(sos, x)
    # The same arithmetic as scipy's sections to rounding; the (b, a) form rounds worse at low corners.
    close(ours, signal.sosfiltfilt(signal.butter(order, cutoff, output="sos"), x), 1e-11)
    close(ours, signal.filtfilt(b, a, x), 1e-8)
    padlen = min(len(x) - 1, 500)
    close(filtfilt(sos, x, padlen=padlen), signal.filtfilt(b, a, x, padlen=padlen), 1e-8)


def test_filtfilt_of_rows_and_too_short_records() -> None:
    sos = butter_lowpass_sos(4, 0.1)
    x = walk(300, seed=3, rows=3)
    close(filtfilt(sos, x), np.stack([signal.sosfiltfilt(sos, row) for row in x]), 1e-11)
    assert filtfilt(sos, x[0], padlen=0).shape == (300,)
    for padlen in (None, 300):
        with pytest.raises(ValueError):
            filtfilt(sos, x[0, :15] if padlen is None else x[0], padlen=padlen)
        with pytest.raises(ValueError):
            signal.filtfilt(*signal.butter(4, 0.1), x[0, :15] if padlen is None else x[0], padlen=padlen)


@pytest.mark.parametrize("q", [2, 5, 10, 13, 30])
@pytest.mark.parametrize("n", [28, 29, 100, 5001, 60_001])
def test_decimate_is_scipys_iir_zero_phase(q: int, n: int) -> None:
    x = walk(n, seed=q * n)
    # Rounding grows as the corner 0.8 / q approaches zero (poles near the unit circle).
    close(decimate(x, q), signal.decimate(x, q, ftype="iir", zero_phase=True), 1e-10)
    rows = np.stack([x, -0.5 * x[::-1]])
    close(decimate(rows, q), signal.decimate(rows, q, ftype="iir", zero_phase=True, axis=-1), 1e-10)


def test_decimate_by_one_is_the_signal() -> None:
    x = walk(50, seed=1)
    assert np.array_equal(decimate(x, 1), x)


@pytest.mark.parametrize("a1, zi", [(-0.9, 0.3), (-0.999, -2.0), (0.5, 0.0)])
def test_first_order_filter_is_lfilter(a1: float, zi: float) -> None:
    x = np.random.default_rng(7).normal(size=1000)
    theirs = signal.lfilter([0.1, 1.0 + a1], [1.0, a1], x, zi=[zi])[0]
    close(first_order_filter((0.1, 1.0 + a1), a1, x, zi), theirs, 1e-12)


@pytest.mark.parametrize("n, nperseg", [(64, 32), (1000, 45), (5000, 256), (60_001, 8192)])
def test_cross_spectral_density_is_csd_and_welch(n: int, nperseg: int) -> None:
    rng = np.random.default_rng(n)
    x = walk(n, seed=n) + 1e-3 * np.sin(0.3 * np.arange(n))
    y = np.convolve(x, [0.5, 0.3, 0.2], mode="same") + 1e-4 * rng.normal(size=n)
    kw = dict(fs=250.0, window="hann", nperseg=nperseg, noverlap=nperseg // 2, detrend="linear")
    freq, ours = cross_spectral_density(x, y, 250.0, nperseg)
    f_ref, theirs = signal.csd(x, y, **kw)
    np.testing.assert_allclose(freq, f_ref, rtol=1e-15)
    close(ours, theirs, 1e-12)
    _, power = cross_spectral_density(y, y, 250.0, nperseg)
    close(power.real, signal.welch(y, **kw)[1], 1e-12)
    assert np.all(power.imag == 0.0)


def test_fitting_paths_import_neither_scipy_signal_nor_stats(tmp_path: Path) -> None:
    # fit-static (plateaus, chi-square test) and fit-plant (FRF) through the command line on
    # the shipped records; the filters of fit-gms, inverse dynamics, the actuator lag and the
    # replay's measured signals on small records; the demo's command module.
    code = f"""
import sys
import numpy as np
from ident.cli import main
assert main(['fit-static', 'data/constant_velocity.csv', '--model', 'stribeck',
             '--out', {str(tmp_path / 'static.json')!r}]) == 0
assert main(['fit-plant', 'data/frf.csv', '--static', 'fitting/static.json',
             '--out', {str(tmp_path / 'plant.json')!r}]) == 0
import ident.cli.demo, ident.cli.fit_gms, ident.fitting.gms
from ident.data.dataset import Dataset
from ident.data.delay import first_order_lag
import ident.data.loop
from ident.data.preprocess import Preprocessing
from ident.fitting.static.inverse_dynamics import prepare_inverse_dynamics
t = np.arange(0.0, 2.0, 1e-3)
x = 1e-3 * np.sin(2 * np.pi * t)
Preprocessing(cutoff_hz=100.0, padlen=None, border=None, decimation=5).apply(t, x, x).decimated()
prepare_inverse_dynamics(Dataset(time=t, position=x, force=np.zeros_like(t)))
first_order_lag(np.sign(x), 2e-3, 1e-3)
heavy = [m for m in ('scipy.signal', 'scipy.stats') if m in sys.modules]
assert not heavy, heavy
"""
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, timeout=120, capture_output=True)


def test_a_reused_workspace_gives_the_bits_of_fresh_memory() -> None:
    # One workspace through calls of other lengths, row counts, pads and sections (its memory then
    # holds another call's numbers, and is larger than the next call needs): the same bits as fresh
    # memory, rows given apart the bits of the stacked rows, and scipy's numbers to rounding.
    import pickle

    from ident.data.filters import Workspace, sos_filtfilt

    work = Workspace()
    rng = np.random.default_rng(5)
    cases = [(2, 30_001, 1000, butter_lowpass_sos(4, 0.02)), (1, 777, 0, butter_lowpass_sos(3, 0.3)),
             (3, 12_345, 400, cheby1_lowpass_sos(8, 0.05, 0.08)), (2, 30_001, 1000, butter_lowpass_sos(4, 0.02)),
             (2, 65, 64, butter_lowpass_sos(4, 0.02)), (2, 30_001, 1000, butter_lowpass_sos(4, 0.02))]
    for rows, n, pad, sos in cases:
        x = walk(n, int(rng.integers(1000)), rows) + 1e-3 * np.sign(rng.normal(size=(rows, n)))
        fresh = sos_filtfilt(sos, x, pad)
        for left in work._arrays.values():  # what fresh memory may hold too
            left.fill(np.nan)
        reused = sos_filtfilt(sos, x, pad, work)
        np.testing.assert_array_equal(reused, fresh)
        np.testing.assert_array_equal(sos_filtfilt(sos, list(x), pad, work), fresh)
        close(fresh, signal.sosfiltfilt(sos, x, padlen=pad), 1e-9)
    assert not pickle.loads(pickle.dumps(work))._arrays  # a copy starts empty
    with pytest.raises(ValueError, match="one length"):
        sos_filtfilt(butter_lowpass_sos(4, 0.1), [np.zeros(100), np.zeros(99)], 10, work)


def test_bad_filter_designs_and_segments_are_refused() -> None:
    with pytest.raises(ValueError, match="order"):
        butter_lowpass_sos(0, 0.2)
    for cutoff in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match="corner"):
            cheby1_lowpass_sos(8, 0.05, cutoff)
    with pytest.raises(ValueError, match="ripple"):
        cheby1_lowpass_sos(4, 0.0, 0.2)
    x = np.zeros(100)
    for nperseg in (1, 101):
        with pytest.raises(ValueError, match="segment length"):
            cross_spectral_density(x, x, 100.0, nperseg)


def scipy_recursion(sos: np.ndarray, x: np.ndarray, pad: int) -> np.ndarray:
    """scipy.signal.sosfiltfilt's steps with our start states (odd extension, sosfilt forwards and backwards)."""
    from ident.data.filters import _steady_state

    zi = _steady_state(sos).reshape(-1, 2)
    ext = np.concatenate([2 * x[:1] - x[pad:0:-1], x, 2 * x[-1:] - x[-2:-pad - 2:-1]]) if pad else x
    y = signal.sosfilt(sos, ext, zi=zi * ext[0])[0]
    y = signal.sosfilt(sos, y[::-1], zi=zi * y[-1])[0][::-1]
    return y[pad:len(y) - pad]


@pytest.mark.parametrize("sos", [butter_lowpass_sos(4, 0.02), butter_lowpass_sos(3, 0.3), butter_lowpass_sos(1, 0.1),
                                 cheby1_lowpass_sos(8, 0.05, 0.08), butter_lowpass_sos(11, 0.4)],
                         ids=["butter4", "butter3", "butter1", "cheby8", "butter11"])
def test_the_compiled_recursion_is_scipys_sosfilt_bit_for_bit(sos: np.ndarray) -> None:
    # 1 to 9 rows (whole and partial groups of vector lanes), pads from none to the longest allowed.
    from ident.data.filters import Workspace, compiled_recursion, sos_filtfilt

    if compiled_recursion() is None:
        pytest.skip("no compiled kernel")
    work = Workspace()
    rng = np.random.default_rng(7)
    for rows, n, pad in [(1, 2000, 300), (2, 5001, 1000), (3, 40, 39), (4, 777, 0), (5, 1000, 27), (9, 300, 100)]:
        x = walk(n, int(rng.integers(1000)), rows) + 1e-3 * np.sign(rng.normal(size=(rows, n)))
        ours = sos_filtfilt(sos, list(x), pad, work, compiled=True)
        np.testing.assert_array_equal(ours, np.stack([scipy_recursion(sos, row, pad) for row in x]))
        close(ours, sos_filtfilt(sos, x, pad), 1e-9)  # the blocks, to rounding
        close(ours, signal.sosfiltfilt(sos, x, padlen=pad), 1e-9)  # scipy's own start states, to rounding


@pytest.mark.parametrize("sos", [butter_lowpass_sos(4, 0.02), butter_lowpass_sos(3, 0.3),
                                 cheby1_lowpass_sos(8, 0.05, 0.08)], ids=["butter4", "butter3", "cheby8"])
def test_the_fused_high_pass_mean_square_is_numpys_of_scipys_recursion_bit_for_bit(sos: np.ndarray) -> None:
    # 1 to 17 rows (whole and partial groups of four and eight lanes), lengths across the pairwise
    # tree's cases (under 8, up to 128, split), pads from none to the longest allowed.
    from ident.data.filters import compiled_recursion, highpass_mean_squares

    if compiled_recursion() is None:
        pytest.skip("no compiled kernel")
    rng = np.random.default_rng(11)
    for rows, n, pad in [(1, 2000, 300), (2, 7, 6), (3, 128, 0), (4, 129, 100), (5, 5001, 1000), (8, 300, 299),
                         (9, 1000, 27), (17, 40, 39)]:
        x = walk(n, int(rng.integers(1000)), rows) * 10.0 ** rng.uniform(-4, 4, (rows, 1))
        expected = np.mean(np.square(x - np.stack([scipy_recursion(sos, row, pad) for row in x])), axis=1)
        np.testing.assert_array_equal(highpass_mean_squares(sos, list(x), pad), expected)


def test_the_compiled_sums_of_squared_differences_are_numpys_bit_for_bit() -> None:
    from ident.data.filters import compiled_recursion

    lib = compiled_recursion()
    if lib is None:
        pytest.skip("no compiled kernel")
    rng = np.random.default_rng(5)
    for n in (0, 1, 7, 8, 9, 127, 128, 129, 136, 1000, 8193, 100_003):
        a, b = rng.standard_normal((2, n)) * 10.0 ** rng.uniform(-6, 6, 2)[:, None]
        assert lib.sq_diff_sums([a, b], [b, 0 * b]).tolist() == [np.add.reduce(np.square(a - b)),
                                                                 np.add.reduce(np.square(b))]


def test_the_compiled_recursion_refuses_bad_arguments() -> None:
    from ident.data.filters import compiled_recursion, sos_filtfilt

    lib = compiled_recursion()
    if lib is None:
        pytest.skip("no compiled kernel")
    sos = butter_lowpass_sos(4, 0.1)
    with pytest.raises(ValueError, match="one length"):
        sos_filtfilt(sos, [np.zeros(100), np.zeros(99)], 10, compiled=True)
    with pytest.raises(ValueError, match="padlen"):
        sos_filtfilt(sos, [np.zeros(100)], 100, compiled=True)
    with pytest.raises(ValueError, match="scratch"):
        lib.sos_filtfilt(sos, np.zeros(4), [np.zeros(100)], 10, np.empty((1, 100)), np.empty(39))
    with pytest.raises(ValueError, match="out"):
        lib.sos_filtfilt(sos, np.zeros(4), [np.zeros(100)], 10, np.empty((2, 100)), np.empty(40))
    with pytest.raises(ValueError, match="bad filter arguments"):
        lib.sos_filtfilt(np.tile(sos[:1], (17, 1)), np.zeros(34), [np.zeros(100)], 10, np.empty((1, 100)),
                         np.empty(40))
    with pytest.raises(ValueError, match="scratch must be"):
        lib.sos_highpass_ms(sos, np.zeros(4), [np.zeros(100)], 10, np.empty(100))
    with pytest.raises(ValueError, match="bad filter arguments"):
        lib.sos_highpass_ms(sos, np.zeros(4), [np.zeros(100)], 100, np.empty(5000))
    with pytest.raises(ValueError, match="as many"):
        lib.sq_diff_sums([np.zeros(3)], [np.zeros(4)])


def test_a_result_filtered_again_through_the_same_workspace_is_filtered_as_a_copy() -> None:
    # The compiled recursion keeps its forward pass in the workspace's output and reads the input
    # again for the right extension: a row that is that output must be read as it was given.
    sos = filters.butter_lowpass_sos(4, 0.1)
    x = np.random.default_rng(1).normal(size=(2, 4000))
    work = filters.Workspace()
    once = filters.sos_filtfilt(sos, x, 30, work=work, compiled=True)
    want = filters.sos_filtfilt(sos, once.copy(), 30, work=filters.Workspace(), compiled=True)
    np.testing.assert_array_equal(filters.sos_filtfilt(sos, once, 30, work=work, compiled=True), want)

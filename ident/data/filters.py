"""Zero-phase digital filters in numpy: Butterworth and Chebyshev sections, filtering in blocks.

The recursion of a cascade of second-order sections is evaluated in blocks of samples by
matrix products (a Toeplitz product inside a block, a prefix scan of the block transition
between blocks): the numbers of the sample-by-sample recursion to rounding, without a loop
over samples in Python and without importing ``scipy.signal`` (about a second of start-up).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

BLOCK = 32
"""Samples per block of :func:`sos_filter` (the length of its small Toeplitz products)."""

SMALL_PRODUCT = 2**18
"""Multiply-adds of one matrix product of :func:`sos_filter` at most: OpenBLAS runs a product
this small in one thread; spread over threads, the tall and thin products of the filter
take several times longer (much longer on a loaded machine), so they go in row chunks."""


def _product(a: NDArray[np.float64], b: NDArray[np.float64], out: NDArray[np.float64] | None = None
             ) -> NDArray[np.float64]:
    """``a @ b`` of a tall 2-D ``a``, in chunks of rows of at most :data:`SMALL_PRODUCT` multiply-adds.

    Examples
    --------
    >>> a, b = np.arange(12.0).reshape(6, 2), np.array([[1.0], [2.0]])
    >>> _product(a, b).ravel().tolist()
    [2.0, 8.0, 14.0, 20.0, 26.0, 32.0]
    """
    out = np.empty((a.shape[0], b.shape[1])) if out is None else out
    step = max(1, SMALL_PRODUCT // max(1, b.size))
    for i in range(0, a.shape[0], step):
        np.matmul(a[i:i + step], b, out=out[i:i + step])
    return out


def butter_lowpass_sos(order: int, cutoff: float) -> NDArray[np.float64]:
    """Second-order sections of a digital Butterworth low-pass (``scipy.signal.butter(..., output="sos")``).

    Parameters
    ----------
    order : int
        Filter order (even or odd) [-].
    cutoff : float
        Corner frequency as a fraction of the Nyquist frequency, in (0, 1) [-].

    Returns
    -------
    ndarray, shape (ceil(order / 2), 6)
        Rows ``[b0, b1, b2, 1, a1, a2]``; the gain is in the first section and the poles
        nearest the unit circle are in the last one (as scipy orders them; for an odd order
        the zeros are grouped differently, the filter is the same).

    Examples
    --------
    >>> butter_lowpass_sos(2, 0.5).round(4).tolist()
    [[0.2929, 0.5858, 0.2929, 1.0, -0.0, 0.1716]]
    """
    # Analog prototype poles, pre-warped corner, bilinear transform (fs = 2 as in scipy).
    k = np.arange(-order + 1, order, 2)
    poles = -np.exp(1j * np.pi * k / (2 * order)) * (4.0 * np.tan(np.pi * cutoff / 2.0))
    z_poles = (4.0 + poles) / (4.0 - poles)
    gain = float(np.real(np.prod(-poles) / np.prod(4.0 - poles)))
    upper = z_poles[z_poles.imag > 0]
    real = np.sort(z_poles[np.abs(z_poles.imag) <= 0].real)
    sections = [[1.0, 2.0, 1.0, 1.0, -2.0 * p.real, abs(p) ** 2] for p in upper]
    if real.size:
        sections.append([1.0, 1.0, 0.0, 1.0, -real[0], 0.0])
    sos = np.array(sorted(sections, key=lambda s: s[5] if s[2] else abs(s[4]) ** 2), dtype=float)
    sos[0, :3] *= gain
    return sos


def _state_space(sos: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray, float]:
    """``(A, B, C, D)`` of the cascade whose state is the sections' direct-form-II-transposed
    delays in the order of ``scipy.signal.sosfilt``'s ``zi`` (section by section)."""
    m = 2 * len(sos)
    a_mat, b_vec, c_vec, d = np.zeros((m, m)), np.zeros(m), np.zeros(m), 1.0
    for i, (b0, b1, b2, _, a1, a2) in enumerate(sos):
        j = 2 * i
        # The section's input is the output of the previous ones: C_prev s + D_prev x.
        a_mat[j:j + 2, :] = np.outer([b1 - a1 * b0, b2 - a2 * b0], c_vec)
        a_mat[j:j + 2, j:j + 2] = [[-a1, 1.0], [-a2, 0.0]]
        b_vec[j:j + 2] = np.array([b1 - a1 * b0, b2 - a2 * b0]) * d
        c_vec = b0 * c_vec
        c_vec[j] += 1.0
        d *= b0
    return a_mat, b_vec, c_vec, d


def sos_filter(sos: NDArray[np.float64], x: NDArray[np.float64], zi: NDArray[np.float64]) -> NDArray[np.float64]:
    """Filter each row of ``x`` through the sections from the state ``zi`` (``scipy.signal.sosfilt``).

    The recursion is evaluated in blocks of :data:`BLOCK` samples: a Toeplitz product of
    the impulse response inside each block, and the state carried from block to block by a
    prefix scan of the block transition matrix, so the work is a few matrix products
    instead of a loop over samples. The result equals the sample-by-sample recursion to
    rounding.

    Parameters
    ----------
    sos : ndarray, shape (n_sections, 6)
        Second-order sections.
    x : ndarray, shape (rows, n)
        Input signals.
    zi : ndarray, shape (rows, 2 * n_sections)
        Initial delays of each row.

    Returns
    -------
    ndarray, shape (rows, n)

    Examples
    --------
    >>> sos = butter_lowpass_sos(4, 0.1)
    >>> y = sos_filter(sos, np.ones((1, 500)), np.zeros((1, 4)))
    >>> round(float(y[0, -1]), 6)
    1.0
    """
    return _filter_blocks(sos, _blocks(x, 2 * len(sos)), x.shape[1], zi)


def _blocks(x: NDArray[np.float64], m: int, out: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """The rows of ``x`` in blocks of :data:`BLOCK` samples, one row of ``BLOCK + m`` per block (its
    inputs, zero-padded at the end of the last; ``m`` columns for the block's start state, which
    :func:`_filter_blocks` writes), into ``out`` when given (a buffer of the same layout)."""
    rows, n = x.shape
    length = BLOCK
    nb = -(-n // length)
    buf = np.zeros((rows * nb, length + m)) if out is None else out
    blocks, full = buf.reshape(rows, nb, length + m), n // length
    blocks[:, :full, :length] = x[:, :full * length].reshape(rows, full, length)
    if n > full * length:
        blocks[:, full, :n - full * length] = x[:, full * length:]
        blocks[:, full, n - full * length:length] = 0.0
    return buf


def _filter_blocks(sos: NDArray[np.float64], buf: NDArray[np.float64], n: int, zi: NDArray[np.float64],
                   out: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """:func:`sos_filter` of the rows that :func:`_blocks` laid out in ``buf`` (``n`` samples a row;
    ``buf``'s state columns are overwritten): a view of the first ``n`` columns of the rows of
    whole blocks, which are ``out`` when given (an earlier result of the same layout)."""
    a_mat, b_vec, c_vec, d = _state_space(sos)
    m, length = len(b_vec), BLOCK
    nb = -(-n // length)
    rows = buf.shape[0] // nb
    powers = [np.eye(m)]
    for _ in range(length):
        powers.append(a_mat @ powers[-1])
    # Impulse response h[0] = D, h[k] = C A^(k-1) B, arranged as the block's Toeplitz matrix over
    # the output of the block's start state C A^j; and each input's share of the block's end state.
    h = np.concatenate([[d], [c_vec @ p @ b_vec for p in powers[:length - 1]]])
    weights = np.zeros((length + m, length))
    for i in range(length):
        weights[i, i:] = h[:length - i]
    weights[length:] = np.array([c_vec @ p for p in powers[:length]]).T
    to_end = np.array([powers[length - 1 - i] @ b_vec for i in range(length)])
    # One row per block: its inputs, then (after the scan) its start state.
    ends = _product(buf[:, :length], to_end).reshape(rows, nb, m)
    # Start state of block b: sum over k <= b of M^(b-k) v[k], v[0] = zi, v[k] = end state of block k - 1.
    step = powers[length]
    for r in range(rows):
        state = np.empty((nb, m))
        state[0], state[1:] = zi[r], ends[r, :-1]
        shift, power = 1, step.T
        while shift < nb and np.abs(power).max() > 1e-30:
            state[shift:] += _product(state[:-shift], power)
            shift, power = 2 * shift, power @ power
        buf[r * nb:(r + 1) * nb, length:] = state
    whole = None if out is None else out.reshape(rows * nb, length)
    return _product(buf, weights, whole).reshape(rows, nb * length)[:, :n]


def sos_filtfilt(sos: NDArray[np.float64], x: NDArray[np.float64], padlen: int) -> NDArray[np.float64]:
    """Zero-phase filtering of each row of ``x`` (``scipy.signal.sosfiltfilt`` with ``padlen``).

    Odd extension by ``padlen`` samples at both ends, a forward pass from the steady state
    of the first sample, a backward pass from the steady state of the last output.

    Parameters
    ----------
    sos : ndarray, shape (n_sections, 6)
        Second-order sections.
    x : ndarray, shape (rows, n)
        Input signals, ``n > padlen``.
    padlen : int
        Samples of odd extension at each end, ``0 <= padlen < n``.

    Returns
    -------
    ndarray, shape (rows, n)

    Examples
    --------
    Away from the ends, an alternation at the Nyquist frequency is removed:

    >>> x = 3.0 + np.where(np.arange(2000) % 2 == 0, 1.0, -1.0)
    >>> y = sos_filtfilt(butter_lowpass_sos(4, 0.02), x[None], 1000)
    >>> bool(np.abs(y[0, 500:1500] - 3.0).max() < 1e-3)
    True
    """
    ext = np.concatenate([2 * x[:, :1] - x[:, padlen:0:-1], x,
                          2 * x[:, -1:] - x[:, -2:-padlen - 2:-1]], axis=1) if padlen else x
    a_mat, b_vec, _, _ = _state_space(sos)
    m, n = len(b_vec), ext.shape[1]
    steady = np.linalg.solve(np.eye(m) - a_mat, b_vec)  # the delays at unit constant input
    # The extension is freed once laid out in blocks; the backward pass reuses the forward pass'
    # blocks and output (fresh memory costs more than the arithmetic): about 2.3 records a row.
    zi, buf = steady * ext[:, :1], _blocks(ext, m)
    del ext
    y = _filter_blocks(sos, buf, n, zi)
    zi = steady * y[:, -1:]
    _blocks(y[:, ::-1], m, out=buf)
    y = _filter_blocks(sos, buf, n, zi, out=y.base)[:, ::-1]
    return y[:, padlen:y.shape[1] - padlen]

"""Zero-phase digital filters in numpy: Butterworth and Chebyshev sections, filtering in blocks.

The recursion of a cascade of second-order sections is evaluated in blocks of samples by
matrix products (a Toeplitz product inside a block, a prefix scan of the block transition
between blocks): the numbers of the sample-by-sample recursion to rounding, without a loop
over samples in Python and without importing ``scipy.signal`` (about a second of start-up).
:func:`sos_filtfilt` with ``compiled=True`` runs the recursion itself, sample by sample, in
the compiled kernel (:meth:`ident.kernels.native.KernelLibrary.sos_filtfilt`: scipy's numbers
bit for bit, a few times faster), and in blocks where no compiler works.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.kernels import native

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


def _check_lowpass(order: int, cutoff: float) -> None:
    """A ValueError unless ``order >= 1`` and ``0 < cutoff < 1`` (a fraction of Nyquist)."""
    if not (isinstance(order, (int, np.integer)) and order >= 1):
        raise ValueError(f"filter order must be an int >= 1, got {order!r}")
    if not 0.0 < cutoff < 1.0:
        raise ValueError(f"corner frequency must lie in (0, 1) of the Nyquist frequency, got {cutoff!r}")


def _lowpass_sos(poles: NDArray[np.complex128], gain: float, cutoff: float) -> NDArray[np.float64]:
    """Second-order sections of the all-pole analog low-pass prototype (``poles``, ``gain``, corner
    1 rad/s) at ``cutoff`` (a fraction of Nyquist): pre-warped corner, bilinear transform (fs = 2)
    and scipy's ``zpk2sos`` layout (the gain in the first section, the poles nearest the unit
    circle in the last one, all zeros at z = -1)."""
    warped = 4.0 * np.tan(np.pi * cutoff / 2.0)
    p = poles * warped
    z_poles = (4.0 + p) / (4.0 - p)
    k = float(np.real(gain * warped ** len(p) / np.prod(4.0 - p)))
    upper = z_poles[z_poles.imag > 0]
    real = np.sort(z_poles[np.abs(z_poles.imag) <= 0].real)
    sections = [[1.0, 2.0, 1.0, 1.0, -2.0 * q.real, abs(q) ** 2] for q in upper]
    if real.size:
        sections.append([1.0, 1.0, 0.0, 1.0, -real[0], 0.0])
    sos = np.array(sorted(sections, key=lambda s: s[5] if s[2] else abs(s[4]) ** 2), dtype=float)
    sos[0, :3] *= k
    return sos


def butter_lowpass_sos(order: int, cutoff: float) -> NDArray[np.float64]:
    """Second-order sections of a digital Butterworth low-pass (``scipy.signal.butter(..., output="sos")``).

    Parameters
    ----------
    order : int
        Filter order (even or odd) [-].
    cutoff : float
        Corner (-3 dB) frequency as a fraction of the Nyquist frequency, in (0, 1) [-].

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
    _check_lowpass(order, cutoff)
    k = np.arange(-order + 1, order, 2)
    return _lowpass_sos(-np.exp(1j * np.pi * k / (2 * order)), 1.0, cutoff)


def cheby1_lowpass_sos(order: int, ripple_db: float, cutoff: float) -> NDArray[np.float64]:
    """Sections of a digital Chebyshev type I low-pass (``scipy.signal.cheby1(..., output="sos")``).

    Parameters
    ----------
    order : int
        Filter order (even or odd) [-].
    ripple_db : float
        Peak-to-peak ripple in the pass band, > 0 [dB].
    cutoff : float
        Pass-band edge (where the gain first falls below the ripple band) as a fraction of
        the Nyquist frequency, in (0, 1) [-].

    Returns
    -------
    ndarray, shape (ceil(order / 2), 6)
        Rows ``[b0, b1, b2, 1, a1, a2]`` in scipy's order (see :func:`butter_lowpass_sos`).

    Examples
    --------
    The gain at zero frequency is 1 for an odd order, the bottom of the ripple for an even one:

    >>> sos = cheby1_lowpass_sos(8, 0.05, 0.08)
    >>> dc = np.prod(sos[:, :3].sum(axis=1) / sos[:, 3:].sum(axis=1))
    >>> round(float(-20 * np.log10(dc)), 6)
    0.05
    """
    _check_lowpass(order, cutoff)
    if not ripple_db > 0.0:
        raise ValueError(f"pass-band ripple must be > 0 dB, got {ripple_db!r}")
    eps = np.sqrt(10.0 ** (0.1 * ripple_db) - 1.0)
    mu = np.arcsinh(1.0 / eps) / order
    theta = np.pi * np.arange(-order + 1, order, 2) / (2 * order)
    poles = -np.sinh(mu + 1j * theta)
    gain = float(np.real(np.prod(-poles)))
    if order % 2 == 0:
        gain /= np.sqrt(1.0 + eps * eps)
    return _lowpass_sos(poles, gain, cutoff)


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


OUTPUT = "output"
"""Name of the output rows of the compiled :func:`sos_filtfilt` in its :class:`Workspace` (rows x samples)."""


class Workspace:
    """Reusable memory of repeated zero-phase filtering (:func:`sos_filtfilt`), kept by its caller.

    The filter's temporaries (the blocks, their states and the output: about 2.3 records a
    row) are taken from here instead of fresh memory on every call, which the system hands out
    page by page (a page fault each, often more than the arithmetic costs), and the block
    matrices of the last sections are kept. A caller that filters many records in turn (a Monte
    Carlo's task, the rows of :func:`ident.validation.metrics.chattering_indices`) keeps one;
    the numbers are the same bit for bit. Not for two threads at once: one per thread or task.
    A copy (pickle, e.g. to another process) starts empty.

    Examples
    --------
    >>> work, sos = Workspace(), butter_lowpass_sos(4, 0.1)
    >>> x = np.random.default_rng(0).standard_normal((2, 1000))
    >>> first = sos_filtfilt(sos, x, 30, work).copy()  # the result is a view of work's memory
    >>> bool(np.array_equal(sos_filtfilt(sos, x, 30, work), first)), np.array_equal(first, sos_filtfilt(sos, x, 30))
    (True, True)
    """

    def __init__(self) -> None:
        self._arrays: dict[str, NDArray[np.float64]] = {}
        self._sections: tuple[bytes, _Blocks] | None = None
        self._designs: dict[tuple[int, float], NDArray[np.float64]] = {}

    def __reduce__(self) -> tuple[type, tuple[()]]:
        return (Workspace, ())

    def take(self, name: str, shape: tuple[int, ...]) -> NDArray[np.float64]:
        """A C-contiguous float64 array of ``shape``, the memory of ``name`` (grown when too small).

        Its values are whatever the last user of ``name`` left; an earlier array of ``name``
        shares the memory (only one is in use at a time).
        """
        size = int(np.prod(shape))
        flat = self._arrays.get(name)
        if flat is None or flat.size < size:
            flat = self._arrays[name] = np.empty(size)
        return flat[:size].reshape(shape)

    def adopt(self, name: str, memory: NDArray[np.float64]) -> bool:
        """Take ``memory``, an array its owner reads no more, as the memory of ``name``: no fresh
        pages for it. Returns whether it was taken: not when it is no writeable C-contiguous
        float64 array, nor when ``name`` has as much memory already.

        The workspace then writes over it (e.g. a validation's encoder noise, dead once the last run
        is simulated, becomes the output rows of the chattering filter: :data:`OUTPUT`).

        Examples
        --------
        >>> work, spare = Workspace(), np.zeros((2, 8))
        >>> work.adopt(OUTPUT, spare), work.adopt(OUTPUT, np.zeros(4)), work.adopt("x", spare[:, ::2])
        (True, False, False)
        >>> bool(np.shares_memory(work.take(OUTPUT, (3, 5)), spare))
        True
        """
        if not (isinstance(memory, np.ndarray) and memory.dtype == np.float64 and memory.flags.c_contiguous
                and memory.flags.writeable):
            return False
        flat = memory.reshape(-1)
        kept = self._arrays.get(name)
        if kept is not None and kept.size >= flat.size:
            return False
        self._arrays[name] = flat
        return True

    def butter(self, order: int, cutoff: float) -> NDArray[np.float64]:
        """:func:`butter_lowpass_sos` ``(order, cutoff)``, designed once for this workspace (read only)."""
        key = (int(order), float(cutoff))
        sos = self._designs.get(key)
        if sos is None:
            if len(self._designs) >= 8:  # a few designs are in use at a time
                self._designs.clear()
            sos = self._designs[key] = butter_lowpass_sos(order, cutoff)
            sos.flags.writeable = False
        return sos

    def blocks(self, sos: NDArray[np.float64]) -> _Blocks:
        """The block matrices of ``sos`` (:class:`_Blocks`), kept for the next call with the same sections."""
        key = np.ascontiguousarray(sos, dtype=np.float64).tobytes()
        if self._sections is None or self._sections[0] != key:
            self._sections = (key, _Blocks.of(sos))
        return self._sections[1]


class Workspaces:
    """Workspaces lent to tasks that may run at the same time (threads): each :meth:`lend` gets one
    that no other holds, and gives it back after (a Monte Carlo's tasks share one object).

    A copy (pickle, e.g. to another process) starts empty.

    Examples
    --------
    >>> pool = Workspaces()
    >>> with pool.lend() as a:
    ...     with pool.lend() as b:
    ...         print(a is b)
    False
    >>> with pool.lend() as c:
    ...     print(c is a or c is b)
    True
    """

    def __init__(self) -> None:
        self._free: list[Workspace] = []
        self._lock = threading.Lock()

    def __reduce__(self) -> tuple[type, tuple[()]]:
        return (Workspaces, ())

    @contextmanager
    def lend(self) -> Iterator[Workspace]:
        """A workspace for the ``with`` block (a kept one, or a new one)."""
        with self._lock:
            work = self._free.pop() if self._free else Workspace()
        try:
            yield work
        finally:
            with self._lock:
                self._free.append(work)


class _Blocks:
    """The matrices of the block recursion of one cascade of sections (:func:`_filter_blocks`)."""

    def __init__(self, weights: NDArray[np.float64], to_end: NDArray[np.float64], step: NDArray[np.float64],
                 steady: NDArray[np.float64]) -> None:
        self.weights, self.to_end, self.steady = weights, to_end, steady
        self._scan = [step.T]  # the block transition's powers 1, 2, 4, ... (transposed), as the scan needs them
        self._alive = [bool(np.abs(step).max() > 1e-30)]

    @classmethod
    def of(cls, sos: NDArray[np.float64]) -> _Blocks:
        a_mat, b_vec, c_vec, d = _state_space(sos)
        m, length = len(b_vec), BLOCK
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
        return cls(weights, to_end, powers[length], _steady_state(sos))

    def scan(self, blocks: int) -> list[NDArray[np.float64]]:
        """The transition's powers ``M^(2^j)`` (transposed) that a prefix scan over ``blocks`` blocks
        adds: those with ``2^j < blocks``, up to the first that has decayed to 1e-30 (whose terms no
        longer change a state)."""
        powers, alive = self._scan, self._alive
        while (1 << (len(powers) - 1)) < blocks and alive[-1]:
            powers.append(powers[-1] @ powers[-1])
            alive.append(bool(np.abs(powers[-1]).max() > 1e-30))
        used = []
        for j, (power, ok) in enumerate(zip(powers, alive)):
            if (1 << j) >= blocks or not ok:
                break
            used.append(power)
        return used


def sos_filter(sos: NDArray[np.float64], x: NDArray[np.float64], zi: NDArray[np.float64]) -> NDArray[np.float64]:
    """Filter each row of ``x`` through the sections from the state ``zi`` (``scipy.signal.sosfilt``).

    The recursion is evaluated in blocks of :data:`BLOCK` samples: a Toeplitz product of
    the impulse response inside each block, and the state carried from block to block by a
    prefix scan of the block transition matrix, so the work is a few matrix products
    instead of a loop over samples. The result equals the sample-by-sample recursion to
    rounding.

    A NaN or infinity spoils its whole block here (scipy's recursion: only the samples from
    it on): give finite signals (the records' loaders refuse missing values).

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
    work = Workspace()
    rows, n = x.shape
    buf = _layout(work, rows, n, 2 * len(sos))
    _put(buf, rows, 0, x)
    _pad_end(buf, rows, n)
    return _filter_blocks(work.blocks(sos), buf, n, zi, work)


def _layout(work: Workspace, rows: int, n: int, m: int) -> NDArray[np.float64]:
    """``work``'s buffer of the blocks of ``rows`` signals of ``n`` samples: one row of ``BLOCK + m`` per
    block of :data:`BLOCK` samples (its inputs, then ``m`` columns for its start state, which
    :func:`_filter_blocks` writes), blocks of a signal in turn (:func:`_put` fills them)."""
    return work.take("blocks", (rows * -(-n // BLOCK), BLOCK + m))


def _put(buf: NDArray[np.float64], rows: int, start: int, values: NDArray[np.float64]) -> None:
    """Write ``values`` (rows, k) as the samples ``start:start + k`` of each signal laid out in ``buf``."""
    length = BLOCK
    blocks = buf.reshape(rows, -1, buf.shape[1])
    k, done = values.shape[1], 0
    block, offset = divmod(start, length)
    if offset:
        done = min(length - offset, k)
        blocks[:, block, offset:offset + done] = values[:, :done]
        block += 1
    full = (k - done) // length
    if full:
        blocks[:, block:block + full, :length] = values[:, done:done + full * length].reshape(rows, full, length)
        done, block = done + full * length, block + full
    if done < k:
        blocks[:, block, :k - done] = values[:, done:]


def _pad_end(buf: NDArray[np.float64], rows: int, n: int) -> None:
    """Zeros after the ``n`` samples of each signal laid out in ``buf``, to the end of its last block."""
    if n % BLOCK:
        buf.reshape(rows, -1, buf.shape[1])[:, -1, n % BLOCK:BLOCK] = 0.0


def _filter_blocks(blocks: _Blocks, buf: NDArray[np.float64], n: int, zi: NDArray[np.float64],
                   work: Workspace) -> NDArray[np.float64]:
    """:func:`sos_filter` of the rows laid out in ``buf`` (:func:`_layout`; ``n`` samples a row; its
    state columns are overwritten): a view of the first ``n`` columns of the rows of whole
    blocks, in ``work``'s memory ``"output"`` (a later call overwrites it)."""
    length, m = BLOCK, blocks.to_end.shape[1]
    nb = -(-n // length)
    rows = buf.shape[0] // nb
    # One row per block: its inputs, then (after the scan) its start state.
    ends = _product(buf[:, :length], blocks.to_end, work.take("ends", (rows * nb, m))).reshape(rows, nb, m)
    # Start state of block b: sum over k <= b of M^(b-k) v[k], v[0] = zi, v[k] = end state of block k - 1.
    scan = blocks.scan(nb)
    state, term = work.take("state", (nb, m)), work.take("term", (nb, m))
    for r in range(rows):
        state[0], state[1:] = zi[r], ends[r, :-1]
        shift = 1
        for power in scan:
            state[shift:] += _product(state[:-shift], power, term[:nb - shift])
            shift *= 2
        buf[r * nb:(r + 1) * nb, length:] = state
    out = _product(buf, blocks.weights, work.take("output", (rows * nb, length)))
    return out.reshape(rows, nb * length)[:, :n]


def _steady_state(sos: NDArray[np.float64]) -> NDArray[np.float64]:
    """The sections' delays at a unit constant input (``scipy.signal.sosfilt_zi``), section by
    section: the cascade's ``I - A`` is ill-conditioned at low cut-offs (about 1e9 for an
    order-8 Chebyshev at 0.08), each section's 2 x 2 system is not."""
    out, scale = np.empty(2 * len(sos)), 1.0
    for i, (b0, b1, b2, a0, a1, a2) in enumerate(sos):
        r1, r2 = b1 - a1 * b0, b2 - a2 * b0
        z1 = (r1 + r2) / (1.0 + a1 + a2)
        out[2 * i:2 * i + 2] = scale * z1, scale * (r2 - a2 * z1)
        scale *= (b0 + b1 + b2) / (a0 + a1 + a2)
    return out


def sos_filtfilt(sos: NDArray[np.float64], x: NDArray[np.float64] | Sequence[NDArray[np.float64]], padlen: int,
                 work: Workspace | None = None, compiled: bool = False) -> NDArray[np.float64]:
    """Zero-phase filtering of each row of ``x`` (``scipy.signal.sosfiltfilt`` with ``padlen``).

    Odd extension by ``padlen`` samples at both ends, a forward pass from the steady state
    of the first sample, a backward pass from the steady state of the last output.

    Parameters
    ----------
    sos : ndarray, shape (n_sections, 6)
        Second-order sections.
    x : ndarray, shape (rows, n), or sequence of ndarray, shape (n,)
        Input signals, ``n > padlen``; rows given apart (e.g. views of several records) are
        filtered as if stacked, with the same numbers, without a stacked copy.
    padlen : int
        Samples of odd extension at each end, ``0 <= padlen < n``.
    work : Workspace, optional
        Memory for the temporaries, reused from call to call (the same numbers); the result is
        then a view of it, valid until ``work``'s next use. Default: fresh memory.
    compiled : bool
        Run the recursion sample by sample in the compiled kernel when it loads
        (:func:`compiled_recursion`): ``scipy.signal.sosfilt``'s operation order, so its numbers
        bit for bit from these start states, several rows at once (about 3x faster for two
        rows, 6x for four). Default, or without a compiler: in blocks (the same to rounding,
        about 1e-13 of the signal).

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
    >>> bool(np.abs(sos_filtfilt(butter_lowpass_sos(4, 0.02), x[None], 1000, compiled=True) - y).max() < 1e-11)
    True
    """
    work = Workspace() if work is None else work
    lib = compiled_recursion() if compiled else None
    if lib is not None:
        return _recursion(lib, sos, x, padlen, work)
    blocks = work.blocks(sos)
    rows, width = len(x), len(x[0])
    m, n = 2 * len(sos), width + 2 * padlen
    # The odd extension goes straight into the blocks, row by row (rows given apart need no stacked
    # copy: the blocks are the same); the backward pass reuses the forward pass' blocks, and its
    # output the forward pass' (fresh memory costs more than the arithmetic).
    buf = _layout(work, rows, n, m)
    nb = buf.shape[0] // rows
    starts = []
    for r, row in enumerate(x):
        if len(row) != width:
            raise ValueError(f"the rows of x must have one length; row {r} has {len(row)} samples, not {width}")
        own = buf[r * nb:(r + 1) * nb]
        if padlen:
            _put(own, 1, 0, (2 * row[:1] - row[padlen:0:-1])[None])
            _put(own, 1, padlen + width, (2 * row[-1:] - row[-2:-padlen - 2:-1])[None])
            starts.append(2 * row[:1] - row[padlen:padlen + 1])
        else:
            starts.append(row[:1])
        _put(own, 1, padlen, np.asarray(row)[None])
    zi = blocks.steady * np.stack(starts)
    _pad_end(buf, rows, n)
    y = _filter_blocks(blocks, buf, n, zi, work)
    zi = blocks.steady * y[:, -1:]
    _put(buf, rows, 0, y[:, ::-1])
    y = _filter_blocks(blocks, buf, n, zi, work)[:, ::-1]
    return y[:, padlen:y.shape[1] - padlen]


def compiled_recursion() -> native.KernelLibrary | None:
    """The compiled kernel that runs :func:`sos_filtfilt`'s ``compiled=True`` (None: no compiler works)."""
    return native.load()


def _recursion(lib: native.KernelLibrary, sos: NDArray[np.float64],
               x: NDArray[np.float64] | Sequence[NDArray[np.float64]], padlen: int, work: Workspace
               ) -> NDArray[np.float64]:
    """:func:`sos_filtfilt` of the rows of ``x`` sample by sample in the compiled kernel, into ``work``'s memory."""
    rows = [np.ascontiguousarray(row, dtype=np.float64) for row in x]
    width = len(rows[0])
    for r, row in enumerate(rows):
        if row.shape != (width,):
            raise ValueError(f"the rows of x must have one length; row {r} has {len(row)} samples, not {width}")
    if not 0 <= padlen < width:
        raise ValueError(f"padlen must lie in [0, {width}) samples, got {padlen!r}")
    out, scratch = work.take(OUTPUT, (len(rows), width)), work.take("recursion", (4 * padlen,))
    # A row in the workspace's own output (a result filtered again) is read after the output is written.
    rows = [row.copy() if np.may_share_memory(row, out) else row for row in rows]
    return lib.sos_filtfilt(sos, _steady_state(sos), rows, padlen, out, scratch)


def highpass_mean_squares(sos: NDArray[np.float64], rows: Sequence[NDArray[np.float64]], padlen: int,
                          work: Workspace | None = None) -> NDArray[np.float64]:
    """The mean square of each row's part above the zero-phase low-pass ``sos`` [row unit squared].

    ``np.mean(np.square(row - sos_filtfilt(sos, row, padlen, compiled=True)))`` bit for bit, in
    one call of the compiled kernel (:meth:`ident.kernels.native.KernelLibrary.sos_highpass_ms`:
    the same recursion, no filtered rows kept; eight rows at a time with AVX-512F, four with
    AVX2). Its memory is each sample with its forward pass in every lane: two rows' worth a
    row when the rows fill the lanes. ``work``: the scratch memory, reused from call to call.

    Raises
    ------
    RuntimeError
        Without the compiled kernel (:func:`compiled_recursion` is None).

    Examples
    --------
    >>> x = np.random.default_rng(0).standard_normal((3, 5000))
    >>> y = sos_filtfilt(butter_lowpass_sos(4, 0.02), x, 1000, compiled=True)
    >>> compiled_recursion() is None or bool(np.array_equal(
    ...     highpass_mean_squares(butter_lowpass_sos(4, 0.02), list(x), 1000), np.mean(np.square(x - y), axis=1)))
    True
    """
    lib = compiled_recursion()
    if lib is None:
        raise RuntimeError("highpass_mean_squares needs the compiled kernel")
    rows = [np.ascontiguousarray(row, dtype=np.float64) for row in rows]
    width = len(rows[0])
    if not 0 <= padlen < width:
        raise ValueError(f"padlen must lie in [0, {width}) samples, got {padlen!r}")
    lanes = lib.highpass_lanes(len(rows))
    scratch = (work or Workspace()).take("highpass", (native.highpass_scratch(width, padlen, lanes),))
    return lib.sos_highpass_ms(sos, _steady_state(sos), rows, padlen, scratch)


def default_padlen(sos: NDArray[np.float64]) -> int:
    """scipy's default ``padlen`` of a zero-phase filter: three times its number of taps [samples].

    The taps are ``order + 1``, so this is the default of ``scipy.signal.filtfilt(b, a, x)``
    with the transfer function of the same filter and of ``scipy.signal.sosfiltfilt(sos, x)``.

    Examples
    --------
    >>> default_padlen(butter_lowpass_sos(4, 0.1)), default_padlen(butter_lowpass_sos(3, 0.1))
    (15, 12)
    """
    taps = 2 * len(sos) + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    return 3 * taps


def filtfilt(sos: NDArray[np.float64], x: ArrayLike, padlen: int | None = None) -> NDArray[np.float64]:
    """Zero-phase filtering of a signal or of each row of an array (along the last axis).

    Equals ``scipy.signal.sosfiltfilt(sos, x, padlen=padlen)`` and, to rounding, the
    transfer-function form ``scipy.signal.filtfilt(b, a, x, padlen=padlen)`` of the same
    filter (for example ``butter(order, cutoff)`` against :func:`butter_lowpass_sos`): the
    same odd extension and steady-state starts, the sections only round differently (and
    better at low cut-offs).

    Parameters
    ----------
    sos : ndarray, shape (n_sections, 6)
        Second-order sections (:func:`butter_lowpass_sos`, :func:`cheby1_lowpass_sos`).
    x : array_like, shape (n,) or (rows, n)
        Signal(s), any unit; the result has the same unit.
    padlen : int, optional
        Samples of odd extension at each end, ``0 <= padlen < n``; default
        :func:`default_padlen` (scipy's default).

    Returns
    -------
    ndarray, the shape of ``x``

    Raises
    ------
    ValueError
        A signal of ``padlen`` samples or fewer (as scipy).

    Examples
    --------
    A constant passes unchanged; away from the ends, an alternation at the Nyquist frequency
    is removed:

    >>> sos = butter_lowpass_sos(4, 0.1)
    >>> bool(np.abs(filtfilt(sos, np.full(50, 3.0)) - 3.0).max() < 1e-12)
    True
    >>> y = filtfilt(sos, 3.0 + np.where(np.arange(1000) % 2 == 0, 1e-3, -1e-3))
    >>> bool(np.abs(y[100:-100] - 3.0).max() < 1e-8)
    True
    """
    values = np.asarray(x, dtype=np.float64)
    pad = default_padlen(sos) if padlen is None else int(padlen)
    if values.shape[-1] <= pad:
        raise ValueError(f"The length of the input vector x must be greater than padlen, which is {pad}.")
    rows = values.reshape(-1, values.shape[-1])
    return sos_filtfilt(sos, rows, pad).reshape(values.shape)


def decimate(x: ArrayLike, q: int) -> NDArray[np.float64]:
    """Every ``q``-th sample of each row after a zero-phase anti-aliasing low-pass.

    ``scipy.signal.decimate(x, q, ftype="iir", zero_phase=True)`` (along the last axis):
    Chebyshev type I of order 8, 0.05 dB ripple, pass band to ``0.8 / q`` of the Nyquist
    frequency (:func:`cheby1_lowpass_sos`), run forwards and backwards (:func:`filtfilt`
    with its default pad of 27 samples).

    Parameters
    ----------
    x : array_like, shape (n,) or (rows, n)
        Signal(s) at the full rate, any unit, ``n > 27``.
    q : int
        Decimation factor, >= 1 [-]; ``q = 1`` returns a copy, unfiltered (scipy would still
        filter).

    Returns
    -------
    ndarray, shape (ceil(n / q),) or (rows, ceil(n / q))

    Examples
    --------
    >>> t = np.arange(1000) * 1e-3
    >>> y = decimate(np.sin(2 * np.pi * t), 10)
    >>> y.shape, bool(np.abs(y - np.sin(2 * np.pi * t[::10])).max() < 0.015)  # the ripple, twice
    ((100,), True)
    """
    values = np.asarray(x, dtype=np.float64)
    if q <= 1:
        return values.copy()
    return filtfilt(cheby1_lowpass_sos(8, 0.05, 0.8 / q), values)[..., ::q]


def first_order_filter(b: tuple[float, float], a1: float, x: ArrayLike, zi: float) -> NDArray[np.float64]:
    """``y[n] = b0 x[n] + b1 x[n-1] - a1 y[n-1]`` from the delay ``zi``.

    ``scipy.signal.lfilter([b0, b1], [1, a1], x, zi=[zi])[0]`` (direct form II transposed:
    ``y[0] = b0 x[0] + zi``).

    Parameters
    ----------
    b : tuple of float
        Numerator ``(b0, b1)`` [-].
    a1 : float
        Denominator ``1 + a1 z^-1``, ``|a1| < 1`` [-].
    x : array_like, shape (n,)
        Input, any unit.
    zi : float
        Initial delay, the unit of ``x``.

    Returns
    -------
    ndarray, shape (n,)

    Examples
    --------
    >>> first_order_filter((0.0, 0.5), -0.5, np.ones(4), 0.0).tolist()
    [0.0, 0.5, 0.75, 0.875]
    """
    values = np.asarray(x, dtype=np.float64)
    sos = np.array([[b[0], b[1], 0.0, 1.0, a1, 0.0]])
    return sos_filter(sos, values[None], np.array([[zi, 0.0]]))[0]


def cross_spectral_density(x: ArrayLike, y: ArrayLike, sample_rate: float, nperseg: int
                           ) -> tuple[NDArray[np.float64], NDArray[np.complex128]]:
    """Welch's averaged cross spectral density ``E[conj(X) Y]`` of two signals, one-sided.

    ``scipy.signal.csd(x, y, fs=sample_rate, window="hann", nperseg=nperseg,
    noverlap=nperseg // 2, detrend="linear")`` (density scaling, mean over the segments);
    with ``y`` the same as ``x`` its real part is ``scipy.signal.welch`` with the same settings.
    Each segment loses its least-squares line and is weighted by the periodic Hann window.

    Parameters
    ----------
    x, y : array_like, shape (n,)
        Signals of one length, units ``[x]`` and ``[y]``.
    sample_rate : float
        Sampling rate [Hz].
    nperseg : int
        Segment length, ``2 <= nperseg <= n`` [samples]; segments overlap by half.

    Returns
    -------
    frequency : ndarray, shape (nperseg // 2 + 1,)
        [Hz].
    density : ndarray of complex, shape (nperseg // 2 + 1,)
        ``[x] [y] / Hz``.

    Examples
    --------
    White noise of unit variance at 100 Hz has the density 2 / 100 one-sided:

    >>> x = np.random.default_rng(0).normal(size=100000)
    >>> f, s = cross_spectral_density(x, x, 100.0, 256)
    >>> round(float(s[1:-1].real.mean()), 3)
    0.02
    """
    a, b = _checked_pair(x, y, nperseg)
    fa = _segment_ffts(a, nperseg)
    if b is a or (b.shape == a.shape and np.array_equal(a, b)):
        products = (fa.real**2 + fa.imag**2).astype(np.complex128)  # a power: real to the bit
    else:
        products = np.conj(fa) * _segment_ffts(b, nperseg)
    density = products.mean(axis=1) / _density_scale(sample_rate, nperseg)
    density[1:-1 if nperseg % 2 == 0 else None] *= 2.0
    return np.asarray(np.fft.rfftfreq(nperseg, 1.0 / sample_rate), dtype=np.float64), density


def welch_segments(n: int, nperseg: int) -> int:
    """Segments of :func:`cross_spectral_density` in ``n`` samples: those that fit whole,
    overlapping by ``nperseg // 2`` samples.

    Examples
    --------
    >>> welch_segments(1000, 256), welch_segments(1000, 33)
    (6, 57)
    """
    return (int(n) - nperseg // 2) // (nperseg - nperseg // 2)


def segment_spectra(x: ArrayLike, y: ArrayLike, sample_rate: float, nperseg: int
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.complex128]]:
    """Each Welch segment's one-sided densities ``S_xx``, ``S_yy`` and ``S_xy`` (rows), whose means
    over the segments are :func:`cross_spectral_density`'s (to rounding): for estimates that leave
    segments out. Each signal's segments are transformed once.

    Parameters
    ----------
    x, y : array_like, shape (n,)
        Signals of one length, units ``[x]`` and ``[y]``.
    sample_rate : float
        Sampling rate [Hz].
    nperseg : int
        Segment length, ``2 <= nperseg <= n`` [samples].

    Returns
    -------
    frequency : ndarray, shape (nperseg // 2 + 1,)
        [Hz].
    xx, yy : ndarray, shape (welch_segments(n, nperseg), nperseg // 2 + 1)
        ``[x]^2 / Hz`` and ``[y]^2 / Hz``, a row per segment.
    xy : ndarray of complex, the same shape
        ``[x] [y] / Hz``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> x, y = rng.normal(size=5000), rng.normal(size=5000)
    >>> f, xx, yy, xy = segment_spectra(x, y, 100.0, 256)
    >>> xx.shape == xy.shape == (welch_segments(5000, 256), 129)
    True
    >>> bool(np.allclose(xy.mean(axis=0), cross_spectral_density(x, y, 100.0, 256)[1], rtol=1e-12))
    True
    >>> bool(np.allclose(yy.mean(axis=0), cross_spectral_density(y, y, 100.0, 256)[1].real, rtol=1e-12))
    True
    """
    a, b = _checked_pair(x, y, nperseg)
    fa, fb = _segment_ffts(a, nperseg), _segment_ffts(b, nperseg)
    scale = _density_scale(sample_rate, nperseg)

    def rows(products: NDArray[Any]) -> NDArray[Any]:
        out = products.T / scale
        out[:, 1:-1 if nperseg % 2 == 0 else None] *= 2.0
        return out

    def power(spectra: NDArray[np.complex128]) -> NDArray[np.float64]:
        # as cross_spectral_density's power, complex to the division: the same bits
        return np.asarray(rows((spectra.real**2 + spectra.imag**2).astype(np.complex128)).real)

    return (np.asarray(np.fft.rfftfreq(nperseg, 1.0 / sample_rate), dtype=np.float64), power(fa), power(fb),
            rows(np.conj(fa) * fb))


def _checked_pair(x: ArrayLike, y: ArrayLike, nperseg: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The two signals as float arrays; a segment length they cannot hold is a ValueError."""
    a, b = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if not 2 <= nperseg <= min(len(a), len(b)):
        raise ValueError(f"segment length must lie in [2, {min(len(a), len(b))}] samples, got {nperseg!r}")
    return a, b


def _hann(nperseg: int) -> NDArray[np.float64]:
    """The periodic Hann window of the Welch segments."""
    return np.asarray(0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(nperseg) / nperseg), dtype=np.float64)


def _density_scale(sample_rate: float, nperseg: int) -> float:
    """``sample_rate * sum(window^2)``: a segment's ``conj(X) Y`` over it is a density."""
    window = _hann(nperseg)
    return sample_rate * float((window * window).sum())


def _segment_ffts(s: NDArray[np.float64], nperseg: int) -> NDArray[np.complex128]:
    """rfft of each half-overlapping segment (columns), its least-squares line removed, Hann-windowed."""
    hop = nperseg - nperseg // 2
    starts = np.arange(welch_segments(len(s), nperseg)) * hop
    # Least-squares line of each segment, on scipy's abscissa (1..n)/n.
    design = np.column_stack([np.arange(1, nperseg + 1) / nperseg, np.ones(nperseg)])
    seg = s[starts[:, None] + np.arange(nperseg)].T
    seg = seg - design @ np.linalg.lstsq(design, seg, rcond=None)[0]
    return np.asarray(np.fft.rfft(seg * _hann(nperseg)[:, None], axis=0), dtype=np.complex128)

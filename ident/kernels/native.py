"""Compiled backend: build, cache and load the C kernel of the engine (``ckernel.c``).

The C source ships in the package. At first use it is compiled with the system C
compiler into a shared library in a per-user cache folder, keyed by a hash of the
source, the compiler and the flags, and loaded with :mod:`ctypes` (no new dependency:
the kernel is ~300 lines of plain C, and ctypes releases the GIL during the call, so
threads run kernels in parallel too). When no compiler works, :func:`load` returns
``None`` with a one-time :class:`CompiledBackendWarning` and the callers use the
plain-Python reference backend, which computes the same numbers to rounding a step (the
kernel keeps the reference's operation order, with its own ``exp`` and ``pow`` in the Stribeck
level and the GMS relaxation factor; see ``ckernel.c``; a loop that amplifies rounding then
differs at its noise level) 35-70x slower.

Environment variables (read at each :func:`load`, so they can be changed at run time;
each configuration is built or loaded once per process):

``IDENT_CC``
    Compiler command (default: ``cc``, else ``gcc``). ``IDENT_CC=none`` disables the
    compiled backend (the ``auto`` backend then runs the Python reference).
``IDENT_KERNEL_CACHE``
    Cache folder of the compiled library (default ``$XDG_CACHE_HOME/friction-ident``,
    else ``~/.cache/friction-ident``; when that is not writable, a private folder in the
    temp dir). Never inside site-packages.

Build safety: the compiler writes a temporary file in the cache folder, which is then
renamed into place (atomic on POSIX), so concurrent processes (a process pool's
workers, Dask workers on one host) never load a half-written library; each of them
loads the library itself, nothing ctypes-related is pickled.

Module state: ``_LOADED`` is the one explicit cache of this module: the loaded library
(or ``None`` and the reason after a failure) keyed by the values of ``IDENT_CC`` and
``IDENT_KERNEL_CACHE`` (``_ENV_KEYS``; the default folder is resolved at the first
load), so each
process builds or loads at most once per configuration and warns at most once
(``_LOCK`` serialises the first load between threads).

Examples
--------
>>> lib = load()  # compiles on the first call of a machine (about 0.3 s), then cached
>>> lib is None or lib.abi == ABI
True
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shlex
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import warnings
from collections.abc import MutableSequence, Sequence
from dataclasses import dataclass
from importlib import resources
from itertools import accumulate
from pathlib import Path
from typing import Any, NamedTuple, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.kernels.layout import c_header, controller_sizes, friction_sizes

ABI = 7
"""ABI version the Python side expects from ``ident_kernel_abi()`` of the library."""

FLAGS = ("-O2", "-shared", "-fPIC", "-ffp-contract=off", "-fno-fast-math")
"""Compiler flags: optimised, but no fused multiply-add and no value-changing math."""

SOURCE_NAME = "ckernel.c"


class CompiledBackendWarning(RuntimeWarning):
    """The compiled backend is unavailable; the plain-Python reference runs instead."""


_ENV_KEYS = ("IDENT_CC", "IDENT_KERNEL_CACHE")
_LOADED: dict[tuple[str | None, ...], tuple[KernelLibrary | None, str]] = {}
_LOCK = threading.Lock()

_D = ctypes.c_double
_P = ctypes.c_void_p
_I = ctypes.c_int
_I64 = ctypes.c_int64
_BYTE = ctypes.c_char
_F64 = np.dtype(np.float64)


MAX_LANES = 8
"""Most runs :meth:`KernelLibrary.simulate_many` steps together (``IDENT_MAX_LANES`` of ``ckernel.c``)."""


VECTOR_LANES = 4
"""Runs of one structure that :meth:`KernelLibrary.simulate_many` steps as the lanes of one vector
(``VEC_W`` of ``ckernel.c``; where the CPU has AVX2, :meth:`KernelLibrary.vector_lanes`)."""


WIDE_LANES = 8
"""Runs of one structure that :meth:`KernelLibrary.simulate_many` steps as the lanes of one 512-bit
vector (``VEC_WIDE`` of ``ckernel.c``; where the CPU has AVX-512F and DQ, :meth:`KernelLibrary.wide_lanes`)."""


MANY_ROWS = 6
"""Rows of every run's buffer of :meth:`KernelLibrary.simulate_many` (``IDENT_MANY_ROWS`` of ``ckernel.c``)."""


OUTPUTS = ("t", "x", "y", "v", "u", "f")
"""The output rows of a run in :meth:`KernelLibrary.simulate_many`, in buffer order: time [s], position,
measured position [m], velocity [m/s], command, friction [N]; bit ``i`` of an ``outputs`` mask selects
``OUTPUTS[i]`` (``IDENT_OUT_T`` ... ``IDENT_OUT_F`` of ``ckernel.c``)."""

ALL_OUTPUTS = (1 << len(OUTPUTS)) - 1
"""The ``outputs`` mask of every row (the default)."""


def many_rows(v_ref_given: bool, a_ref_given: bool, outputs: int = ALL_OUTPUTS) -> int:
    """Rows of a run's buffer in :meth:`KernelLibrary.simulate_many`: one per output of the
    ``outputs`` mask, and one more for each feedforward signal not given.

    Examples
    --------
    >>> many_rows(True, True), many_rows(False, False), many_rows(True, True, 0b10010)
    (6, 8, 2)
    """
    if type(outputs) is not int and (isinstance(outputs, bool) or not isinstance(outputs, int)) \
            or not 0 <= outputs <= ALL_OUTPUTS:
        raise ValueError(f"The 'outputs' mask must be an int in [0, {ALL_OUTPUTS}]. Got {outputs!r} instead.")
    return outputs.bit_count() + (not v_ref_given) + (not a_ref_given)


class _Run(ctypes.Structure):
    """``ident_run_t`` of ``ckernel.c``: the arguments of one closed loop (same field order)."""

    _fields_ = [(name, _P) for name in ("fp", "fs", "cp", "cs", "ob", "obs", "rp", "rs", "lp", "ls", "r", "v_ref",
                                        "a_ref", "u_ff", "f_ext", "y_noise", "out_x", "out_y", "out_v", "out_u",
                                        "out_f")] \
        + [(name, _D) for name in ("command_scale", "mass", "damping", "u_max", "Ts", "quantum", "x0")] \
        + [("n", _I64)] + [(name, ctypes.c_int32) for name in ("fk", "ck", "substeps", "per_substep", "exact",
                                                                "outputs")]


def source_text() -> str:
    """The C source compiled: the kind numbers of :func:`ident.kernels.layout.c_header`,
    then the kernel ``ckernel.c`` shipped in the package."""
    return c_header() + resources.files("ident.kernels").joinpath(SOURCE_NAME).read_text(encoding="utf-8")


def cache_dir() -> Path:
    """Folder of the compiled library (``IDENT_KERNEL_CACHE`` or the user cache)."""
    env = os.environ.get("IDENT_KERNEL_CACHE")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "friction-ident"


def compiler() -> list[str] | None:
    """Compiler command (``IDENT_CC``, else ``cc`` or ``gcc`` on the PATH), or ``None``."""
    env = os.environ.get("IDENT_CC")
    if env is not None:
        if env.strip().lower() in ("", "none", "0", "off"):
            return None
        cmd = shlex.split(env)
        return cmd if shutil.which(cmd[0]) else None
    for name in ("cc", "gcc"):
        path = shutil.which(name)
        if path:
            return [path]
    return None


def library_path(cc: list[str], source: str, folder: Path | None = None) -> Path:
    """Cache path of the library built from ``source`` by ``cc`` (hash-keyed name).

    The key covers the source, the compiler command, the flags and the machine type,
    so an edited kernel or another compiler never loads a stale library.
    """
    key = hashlib.sha256("\0".join([source, *cc, *FLAGS, platform.machine(), str(ABI)]).encode()).hexdigest()
    return (cache_dir() if folder is None else folder) / f"ckernel-{key[:20]}.so"


def build(cc: list[str], source: str, target: Path) -> None:
    """Compile ``source`` into ``target``: temp file in the same folder, then rename.

    Raises
    ------
    RuntimeError
        With the compiler's message when the build fails.
    OSError
        When the folder is not writable.
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    if sys.stderr is not None and sys.stderr.isatty():  # a wait of seconds, once: say so at a terminal
        print(f"compiling the simulation kernel once (a few seconds; cached in {target.parent})", file=sys.stderr)
    fd, src_tmp = tempfile.mkstemp(prefix=".ckernel-", suffix=".c", dir=target.parent)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(source)
    fd, lib_tmp = tempfile.mkstemp(prefix=".ckernel-", suffix=".so", dir=target.parent)
    os.close(fd)
    try:
        try:
            proc = subprocess.run([*cc, *FLAGS, "-o", lib_tmp, src_tmp, "-lm"], capture_output=True, text=True,
                                  check=False, timeout=120)
        except subprocess.SubprocessError as exc:
            raise RuntimeError(f"{' '.join(cc)} did not finish: {exc}") from exc
        if proc.returncode != 0:
            # A compiler that does not know the AVX2/AVX-512 intrinsics still builds the scalar loops.
            retry = subprocess.run([*cc, *FLAGS, "-DIDENT_NO_VECTOR_LANES", "-o", lib_tmp, src_tmp, "-lm"],
                                   capture_output=True, text=True, check=False, timeout=120)
            if retry.returncode != 0:
                raise RuntimeError(f"{' '.join(cc)} failed ({proc.returncode}): {proc.stderr.strip()[:800]}")
        os.chmod(lib_tmp, 0o755)
        os.replace(lib_tmp, target)
    finally:
        for path in (src_tmp, lib_tmp):
            if os.path.exists(path):
                os.unlink(path)


def _addr(arr: NDArray[np.float64]) -> int:
    """Address of the first element of a C-contiguous float64 array."""
    if arr.flags.writeable and arr.size:
        # Through the buffer protocol: a quarter of the time of ``__array_interface__`` (which builds a dict).
        return ctypes.addressof(_BYTE.from_buffer(arr))  # type: ignore[arg-type]
    return arr.__array_interface__["data"][0]


def _writable_f64(arr: object, n: int, name: str) -> NDArray[np.float64]:
    if not (isinstance(arr, np.ndarray) and arr.dtype == np.float64 and arr.flags.c_contiguous
            and arr.flags.writeable and arr.shape == (n,)):
        raise ValueError(f"{name} must be a writable C-contiguous float64 array of {n} samples")
    return arr


def kernel_sizes(fk: int, fp: Sequence[float], ck: int | None = None) -> tuple[int, int, int, int]:
    """Lengths ``(fp, fs, cp, cs)`` the C kernel reads for these kinds (the table of
    :mod:`ident.kernels.layout`); ``ValueError`` if malformed.

    The wrappers check them before every call: the C code trusts its buffers.

    Examples
    --------
    >>> kernel_sizes(4, [0.0] * 11 + [4.0] + [0.0] * 8, 1)  # GMS N=4 with SMC
    (20, 9, 8, 3)
    """
    sizes = friction_sizes(fk, fp)
    if ck is None:
        return (*sizes, 0, 0)
    return (*sizes, *controller_sizes(ck))


def _check_vectors(fk: int, fp: Sequence[float], fs: Sequence[float], ck: int, cp: Sequence[float],
                   cs: Sequence[float], ob: Sequence[float], obs: Sequence[float],
                   shared: dict[Any, Any] | None = None) -> None:
    """The lengths of the small vectors for these kinds (ValueError); with ``shared``, the friction
    sizes of parameter values seen before are not worked out again."""
    got = (len(fp), len(fs), len(cp), len(cs), len(ob), len(obs))
    if shared is None:
        friction = friction_sizes(fk, fp)
    else:
        # Keyed on the values, not the list's identity: a list changed in place (a GMS element count) is
        # worked out again rather than read past its end.
        key = ("friction sizes", fk, tuple(fp))
        hit = shared.get(key)
        if hit is None:
            hit = shared[key] = friction_sizes(fk, fp)
        friction = hit
    need = (*friction, *controller_sizes(ck), 6, 4)
    if got != need:
        name, size, length = next(item for item in zip(("fp", "fs", "cp", "cs", "ob", "obs"), need, got)
                                  if item[1] != item[2])
        raise ValueError(f"{name} must have {size} values for these kernel kinds; got {length}")


def _repetitive_vectors(rp: Sequence[float] | None, rs: Sequence[float] | None) -> tuple[Sequence[float], ...]:
    """``(rp, rs)`` of a repetitive controller after the size checks, or ``()`` for none."""
    if rp is None and rs is None:
        return ()
    if rp is None or rs is None:
        raise ValueError("rp and rs must be given together")
    if len(rp) < 5 or rp[0] != 1.0 or len(rp) != 5 + int(rp[4]) or int(rp[4]) % 2 != 1:
        raise ValueError(f"rp must be [1, N, lead, k_rc, nq, q (nq, odd)]; got {len(rp)} values")
    n, lead, m = int(rp[1]), int(rp[2]), int(rp[4]) // 2
    if not (n >= 2 * m + 2 and 0 <= lead <= n - m - 1):
        raise ValueError(f"rp: period {n} and lead {lead} out of range for {2 * m + 1} taps")
    size = n + m + 1
    if len(rs) != 1 + 2 * size or not 0 <= int(rs[0]) < size:
        raise ValueError(f"rs must have {1 + 2 * size} values with its slot in [0, {size}); got {len(rs)}")
    return rp, rs


def _loop_vectors(lp: Sequence[float] | None, ls: Sequence[float] | None) -> tuple[Sequence[float], ...]:
    """``(lp, ls)`` of loop properties after the size checks, or ``()`` for none."""
    if lp is None and ls is None:
        return ()
    if lp is None or ls is None:
        raise ValueError("lp and ls must be given together")
    n_taps = int(lp[4]) if len(lp) >= 5 else 0
    if n_taps < 1 or len(lp) != 5 + n_taps or int(lp[2]) < 0 or int(lp[3]) < 0:
        raise ValueError(f"lp must be [drive_gain, saturation, delay, lag, L, taps (L >= 1)]; got {len(lp)} values")
    if len(ls) != 3 + n_taps - 1 + int(lp[2]):
        raise ValueError(f"ls must have {3 + n_taps - 1 + int(lp[2])} values; got {len(ls)}")
    return lp, ls


def _signals(n: int, signals: Sequence[object]) -> tuple[NDArray[np.float64] | None, ...]:
    """Contiguous float64 copies (or views) of the per-sample signals, each of length ``n``."""
    out = tuple([None if a is None else np.ascontiguousarray(a, dtype=np.float64) for a in signals])
    shape = (n,)
    for a in out:
        if a is not None and a.shape != shape:
            raise ValueError(f"every signal needs {n} samples; got shape {a.shape}")
    return out


def _shared_signals(n: int, signals: Sequence[object], shared: dict[Any, Any]
                    ) -> tuple[tuple[NDArray[np.float64] | None, ...], tuple[int, ...]]:
    """:func:`_signals` and their addresses, with the address of an array seen before (and still a
    contiguous float64 array of ``n`` samples) from ``shared``: one reference array serves a sweep."""
    out: list[NDArray[np.float64] | None] = []
    addresses = []
    shape = (n,)
    for a in signals:
        if a is None:
            out.append(None)
            addresses.append(0)
            continue
        hit = shared.get(("signal", id(a)))
        if hit is not None and hit[0] is a and a.shape == shape and a.dtype is _F64 and a.flags.c_contiguous:
            out.append(a)
            addresses.append(hit[1])
            continue
        arr = np.ascontiguousarray(a, dtype=np.float64)
        if arr.shape != shape:
            raise ValueError(f"every signal needs {n} samples; got shape {arr.shape}")
        address = _addr(arr)
        if arr is a:
            # Kept in the entry: the array (and so its address) lives as long as the entry.
            shared["signal", id(a)] = (a, address)
        out.append(arr)
        addresses.append(address)
    return tuple(out), tuple(addresses)


_RUN_LAYOUT = struct.Struct("@" + "".join({_P: "P", _D: "d", _I64: "q", ctypes.c_int32: "i"}[field[1]]
                                          for field in _Run._fields_))
""":class:`_Run` as a :mod:`struct` format (native sizes and alignment, as the C compiler lays it out):
:meth:`KernelLibrary.simulate_many` writes the runs' fields into one buffer with it, a tenth of the time
of a ctypes constructor per run."""


class PreparedRun(NamedTuple):
    """One closed loop's arguments after the checks, laid out for :meth:`KernelLibrary.simulate_many`
    (:func:`prepare_run`): the checks are made once, and the run's states stay here.

    Attributes
    ----------
    vectors : tuple
        ``fp, fs, cp, cs, ob, obs, rp, rs, lp, ls`` as given (None: a pair not used).
    values : list of float
        Those vectors one after the other (the C kernel reads and updates a copy of them).
    offsets : tuple of int
        Where ``fp, fs, cp, cs, ob, obs`` start in ``values``, in bytes.
    extra : tuple of int or None
        Where ``rp, rs, lp, ls`` start (-1: none, a NULL pointer); None: none of them.
    signals : tuple
        ``r, v_ref, a_ref, u_ff, f_ext, y_noise``: contiguous float64 arrays of ``n`` samples or None.
    addresses : tuple of int
        Their addresses (0: none).
    scalars : tuple of float
        ``command_scale, mass, damping, u_max, Ts, quantum, x0`` (units of :meth:`KernelLibrary.simulate`).
    n : int
        Samples.
    kinds : tuple of int
        Friction kind, controller kind and sub-steps.
    """

    vectors: tuple[Sequence[float] | None, ...]
    values: list[float]
    offsets: tuple[int, ...]
    extra: tuple[int, ...] | None
    signals: tuple[NDArray[np.float64] | None, ...]
    addresses: tuple[int, ...]
    scalars: tuple[float, ...]
    n: int
    kinds: tuple[int, int, int]


def prepare_run(
    fk: int, fp: Sequence[float], fs: Sequence[float], ck: int, cp: Sequence[float], cs: Sequence[float],
    ob: Sequence[float], obs: Sequence[float], mass: float, damping: float, u_max: float, Ts: float, substeps: int,
    r: ArrayLike, v_ref: ArrayLike | None, a_ref: ArrayLike | None, u_ff: ArrayLike | None, f_ext: ArrayLike | None,
    y_noise: ArrayLike | None, quantum: float, x0: float, rp: Sequence[float] | None = None,
    rs: Sequence[float] | None = None, lp: Sequence[float] | None = None, ls: Sequence[float] | None = None,
    command_scale: float = 1.0, *, shared: dict[Any, Any] | None = None,
) -> PreparedRun:
    """The arguments of :meth:`KernelLibrary.simulate` checked (``ValueError``) and laid out for C.

    ``shared``: a dict kept over many runs whose friction parameter lists are not changed meanwhile
    (a batch's, whose runs share their plants' kernel forms): the sizes of a parameter list seen
    before and the addresses of the signal arrays seen before (kept in it) are not worked out again.

    A :meth:`KernelLibrary.simulate_many` call of prepared runs makes no checks of its own but the
    buffers' and leaves the states in the prepared run (the vectors given are not written to), so
    several runs may share their vectors (one friction model's kernel form for a whole sweep).

    Examples
    --------
    >>> run = prepare_run(0, [0.0, 0.0, 1.0, 1.0, 0.0] * 2, [], 0, [1e3, 0, 0, 1e-3, 1e3, 1.0, 0, 0],
    ...                   [0.0, 0.0, 0.0, 1.0], [0.0] * 6, [0.0] * 4, 1.0, 0.0, 1e3, 1e-3, 1, [0.0, 1.0, 4.0],
    ...                   None, None, None, None, None, 0.0, 0.0)
    >>> run.n, run.offsets, run.extra
    (3, (0, 80, 80, 144, 176, 224), None)
    """
    n = len(np.asarray(r))
    if shared is None:
        sig = _signals(n, (r, v_ref, a_ref, u_ff, f_ext, y_noise))
        addresses = tuple([0 if a is None else _addr(a) for a in sig])
    else:
        sig, addresses = _shared_signals(n, (r, v_ref, a_ref, u_ff, f_ext, y_noise), shared)
    if n < 2:
        raise ValueError("r must have at least 2 samples")
    _check_vectors(fk, fp, fs, ck, cp, cs, ob, obs, shared)
    rep = _repetitive_vectors(rp, rs) or (None, None)
    loop = _loop_vectors(lp, ls) or (None, None)
    vectors = (fp, fs, cp, cs, ob, obs, *rep, *loop)
    values = [*fp, *fs, *cp, *cs, *ob, *obs]
    offsets = tuple([8 * start for start in accumulate((0, len(fp), len(fs), len(cp), len(cs), len(ob)))])
    extra = None
    if rep[0] is not None or loop[0] is not None:
        extra = []
        for vector in (*rep, *loop):
            if vector is None:
                extra.append(-1)
            else:
                extra.append(8 * len(values))
                values.extend(vector)
    # Made as a tuple (the named tuple's own constructor is a Python function: it counts for short runs).
    return tuple.__new__(PreparedRun, (
        vectors, values, offsets, None if extra is None else tuple(extra), sig, addresses,
        (float(command_scale), float(mass), float(damping), float(u_max), float(Ts), float(quantum), float(x0)), n,
        (int(fk), int(ck), int(substeps))))


def _pack(runs: Sequence[PreparedRun], head: int = 0) -> tuple[ctypes.Array[ctypes.c_char], int, list[int]]:
    """One buffer: ``head`` bytes for the caller, then the small vectors of every run as doubles.

    Returns the buffer, its address and where each run's values start in it [bytes] (written with
    :mod:`struct`: a third of the time of a numpy or :class:`array.array` conversion of the list).
    """
    starts = []
    at = head
    for run in runs:
        starts.append(at)
        at += 8 * len(run.values)
    raw = (_BYTE * at)()
    for run, start in zip(runs, starts):
        struct.pack_into(f"@{len(run.values)}d", raw, start, *run.values)
    return raw, ctypes.addressof(raw), starts


_NO_EXTRA = (0, 0, 0, 0)
"""The NULL pointers of a run without repetitive controller and loop properties."""


def _pointers(run: PreparedRun, address: int) -> list[int]:
    """Addresses of a run's vectors ``fp ... ls`` when its values start at ``address`` (0: NULL)."""
    extra = _NO_EXTRA if run.extra is None else [address + offset if offset >= 0 else 0 for offset in run.extra]
    return [*map(address.__add__, run.offsets), *extra]


def _unpack(raw: ctypes.Array[ctypes.c_char], start: int, run: PreparedRun) -> None:
    """Write a run's states (odd positions: fs, cs, obs, rs, ls, mutable) back into its vectors from
    the buffer of :func:`_pack` where its values start at byte ``start``."""
    offsets = (*run.offsets, *(run.extra or (-1,) * 4))
    for index in range(1, len(run.vectors), 2):
        values = run.vectors[index]
        if values is not None and len(values):
            state = cast(MutableSequence[float], values)
            state[:] = struct.unpack_from(f"@{len(values)}d", raw, start + offsets[index])


@dataclass(frozen=True)
class KernelLibrary:
    """The loaded C kernel: thin typed wrappers of its entry points.

    Signals are read from numpy buffers without copies when they are C-contiguous
    float64 (else converted once); outputs are written into the caller's buffers; the
    small parameter and state vectors are packed into one buffer per call and the
    states written back into the caller's lists or arrays, like the Python reference
    (runs of :func:`prepare_run` keep theirs).
    """

    path: Path
    cdll: ctypes.CDLL
    abi: int

    @classmethod
    def open(cls, path: Path) -> KernelLibrary:
        """Load ``path`` and declare the signatures (``OSError`` if unusable or of another ABI)."""
        lib = ctypes.CDLL(str(path))
        lib.ident_kernel_abi.restype = _I
        lib.ident_kernel_abi.argtypes = []
        abi = int(lib.ident_kernel_abi())
        if abi != ABI:
            raise OSError(f"{path}: kernel ABI {abi}, expected {ABI}")
        lib.ident_closed_loop.restype = _I
        lib.ident_closed_loop.argtypes = [
            _I, _P, _P, _I, _P, _P, _P, _P, _P, _P, _P, _P, _D, _D, _D, _D, _D, _I, _I64,
            _P, _P, _P, _P, _P, _P, _D, _D, _P, _P, _P, _P, _P,
        ]
        lib.ident_drive.restype = _I
        lib.ident_drive.argtypes = [_I, _P, _P, _I64, _P, _P, _I, _P]
        lib.ident_gradient.restype = _I
        lib.ident_gradient.argtypes = [_P, _I64, _D, _P]
        lib.ident_simulate_many.restype = _I
        lib.ident_simulate_many.argtypes = [_I, _P, _P]
        lib.ident_vector_lanes.restype = _I
        lib.ident_vector_lanes.argtypes = []
        lib.ident_wide_lanes.restype = _I
        lib.ident_wide_lanes.argtypes = []
        lib.ident_sos_filtfilt.restype = _I
        lib.ident_sos_filtfilt.argtypes = [_I, _P, _P, _I, _P, _P, _I64, _I64, _P]
        lib.ident_sos_highpass_ms.restype = _I
        lib.ident_sos_highpass_ms.argtypes = [_I, _P, _P, _I, _P, _I64, _I64, _P, _P]
        lib.ident_highpass_lanes.restype = _I
        lib.ident_highpass_lanes.argtypes = [_I]
        lib.ident_sq_diff_sums.restype = None
        lib.ident_sq_diff_sums.argtypes = [_I, _P, _P, _I64, _P]
        lib.ident_simulate.restype = _I
        lib.ident_simulate.argtypes = [
            _I, _P, _P, _I, _P, _P, _P, _P, _P, _P, _P, _P, _D, _D, _D, _D, _D, _I, _I64,
            _P, _P, _P, _P, _P, _P, _D, _D, _P,
        ]
        return cls(path=path, cdll=lib, abi=abi)

    def closed_loop(
        self,
        fk: int, fp: Sequence[float], fs: MutableSequence[float],
        ck: int, cp: Sequence[float], cs: MutableSequence[float],
        ob: Sequence[float], obs: MutableSequence[float],
        mass: float, damping: float, u_max: float, Ts: float, substeps: int,
        r: ArrayLike, v_ref: ArrayLike, a_ref: ArrayLike,
        u_ff: ArrayLike | None, f_ext: ArrayLike | None, y_noise: ArrayLike | None,
        quantum: float, x0: float,
        out_x: NDArray[np.float64], out_y: NDArray[np.float64], out_v: NDArray[np.float64],
        out_u: NDArray[np.float64], out_f: NDArray[np.float64],
        rp: Sequence[float] | None = None, rs: MutableSequence[float] | None = None,
        lp: Sequence[float] | None = None, ls: MutableSequence[float] | None = None, command_scale: float = 1.0,
    ) -> None:
        """:func:`ident.simulation.engine.run_closed_loop` in C: same arguments and units.

        The per-sample signals are array-likes of ``n = len(r)`` samples (``u_ff``,
        ``f_ext`` and ``y_noise`` may be ``None``: zero); the outputs are writable
        C-contiguous float64 arrays of ``n`` samples; the states ``fs``, ``cs``,
        ``obs`` and ``rs`` (lists or float64 arrays) are updated in place. ``rp, rs``: the
        repetitive controller (:meth:`ident.control.repetitive.RepetitiveControl.kernel`), or None.

        Examples
        --------
        A unit step on a 1 kg mass with Coulomb friction under P control, against the
        plain-Python reference:

        >>> from ident.simulation.engine import run_closed_loop
        >>> lib = load()
        >>> fp = [1.0, 1.0, 1.0, 1.0, 0.0] * 2
        >>> cp = [1e3, 0.0, 0.0, 1e-3, 1e3, 1.0, 0.0, 0.0]
        >>> def run(kernel, out):
        ...     cs = [0.0, 0.0, 0.0, 1.0]
        ...     kernel(0, fp, [], 0, cp, cs, [0.0] * 6, [0.0] * 4, 1.0, 0.0, 1e3, 1e-3, 2, [1.0] * 3,
        ...            [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3, 0.0, 0.0, *out)
        ...     return [float(u) for u in out[3]], cs[2]
        >>> ref = run(run_closed_loop, [[0.0] * 3 for _ in range(5)])
        >>> ref
        ([1000.0, 999.25025, 997.5020623125], 0.9975020623125)
        >>> lib is None or run(lib.closed_loop, np.zeros((5, 3))) == ref
        True
        """
        n = len(np.asarray(r))
        outs = [_writable_f64(o, n, name) for o, name in
                zip((out_x, out_y, out_v, out_u, out_f), ("out_x", "out_y", "out_v", "out_u", "out_f"))]
        run = prepare_run(fk, fp, fs, ck, cp, cs, ob, obs, mass, damping, u_max, Ts, substeps, r, v_ref, a_ref, u_ff,
                          f_ext, y_noise, quantum, x0, rp, rs, lp, ls, command_scale)
        pack, base, starts = _pack([run])
        p = _pointers(run, base + starts[0])
        rc = self.cdll.ident_closed_loop(
            fk, p[0], p[1], ck, p[2], p[3], p[4], p[5], *p[6:], float(command_scale),
            mass, damping, u_max, Ts, substeps, n, *run.addresses, quantum, x0, *[_addr(o) for o in outs],
        )
        if rc != 0:
            raise ValueError(f"unknown friction kind {fk!r} or controller kind {ck!r}")
        _unpack(pack, starts[0], run)

    def simulate(
        self,
        fk: int, fp: Sequence[float], fs: MutableSequence[float],
        ck: int, cp: Sequence[float], cs: MutableSequence[float],
        ob: Sequence[float], obs: MutableSequence[float],
        mass: float, damping: float, u_max: float, Ts: float, substeps: int,
        r: NDArray[np.float64], v_ref: NDArray[np.float64] | None, a_ref: NDArray[np.float64] | None,
        u_ff: NDArray[np.float64] | None, f_ext: NDArray[np.float64] | None, y_noise: NDArray[np.float64] | None,
        quantum: float, x0: float,
        rp: Sequence[float] | None = None, rs: MutableSequence[float] | None = None,
        lp: Sequence[float] | None = None, ls: MutableSequence[float] | None = None, command_scale: float = 1.0,
    ) -> NDArray[np.float64]:
        """The whole of :func:`~ident.simulation.engine.run_closed_loop`'s numerics in one call (one buffer out),
        with its default ``exact=False``: a static map stepped by its friction kernel (the engine's
        runs go through :meth:`simulate_many` with ``exact=True``).

        As :meth:`closed_loop`, with ``v_ref`` and ``a_ref`` optional (``None``: the
        ``numpy.gradient`` of ``r`` and of ``v_ref``, computed in C with the same numbers).
        The signals must be 1-D float64 arrays of ``n >= 2`` samples (converted if not).

        Returns
        -------
        ndarray, shape (8, n)
            Rows ``t`` [s] (``arange(n) * Ts``), ``v_ref`` [m/s], ``a_ref`` [m/s^2],
            position, measured position [m], velocity [m/s], motor force, friction [N].

        Examples
        --------
        >>> lib = load()
        >>> out = None if lib is None else lib.simulate(
        ...     0, [0.0, 0.0, 1.0, 1.0, 0.0] * 2, [], 0, [1e3, 0, 0, 1e-3, 1e3, 1.0, 0, 0], [0.0, 0.0, 0.0, 1.0],
        ...     [0.0] * 6, [0.0] * 4, 1.0, 0.0, 1e3, 1e-3, 1, np.array([0.0, 1.0, 4.0]), None, None, None, None,
        ...     None, 0.0, 0.0)
        >>> out is None or out[:3].tolist() == [[0.0, 0.001, 0.002], [1000.0, 2000.0, 3000.0], [1e6, 1e6, 1e6]]
        True
        """
        run = prepare_run(fk, fp, fs, ck, cp, cs, ob, obs, mass, damping, u_max, Ts, substeps, r, v_ref, a_ref, u_ff,
                          f_ext, y_noise, quantum, x0, rp, rs, lp, ls, command_scale)
        pack, base, starts = _pack([run])
        p = _pointers(run, base + starts[0])
        out = np.empty((8, run.n))
        rc = self.cdll.ident_simulate(
            fk, p[0], p[1], ck, p[2], p[3], p[4], p[5], *p[6:], float(command_scale),
            mass, damping, u_max, Ts, substeps, run.n, *run.addresses, quantum, x0, _addr(out),
        )
        if rc != 0:
            raise ValueError(f"unknown friction kind {fk!r} or controller kind {ck!r}")
        _unpack(pack, starts[0], run)
        return out

    def simulate_many(self, calls: Sequence[Sequence[Any]], out: Sequence[NDArray[np.float64]] | None = None,
                      outputs: Sequence[int] | None = None,
                      vector_runs: list[int] | None = None, exact: bool = False) -> list[NDArray[np.float64]]:
        """Several closed loops stepped together in one compiled loop (lean outputs).

        The runs are independent chains (controller, plant, friction), which the core
        overlaps when their samples are stepped in turn; each gives exactly the numbers
        it gives alone (:meth:`simulate`), whatever its neighbours. Up to
        :data:`MAX_LANES` runs; they may differ in kinds, parameters and lengths. Each
        :data:`WIDE_LANES` consecutive runs of one structure (the same friction kind, GMS
        or a static map without ``exact``, element count, controller kind, PID or SMC, and switching
        law, length and sub-steps; no loop properties, observer or repetitive controller) step as the
        lanes of one 512-bit vector loop where :meth:`wide_lanes` says so, else each
        :data:`VECTOR_LANES` as the lanes of 256-bit vectors where :meth:`vector_lanes` says so,
        with the same numbers; the others in pairs.

        Parameters
        ----------
        calls : sequence of tuples or PreparedRun
            The positional arguments of :meth:`simulate`, one tuple per run (its
            optional trailing ``rp, rs, lp, ls, command_scale`` may be left out; their states
            are written back), or runs of :func:`prepare_run` (checked once; their states stay in them).
        out : sequence of ndarray, optional
            A writable C-contiguous float64 buffer per run, of shape :func:`many_rows`
            ``x n``, to fill (reused buffers spare the page faults of fresh memory);
            default: new ones.
        outputs : sequence of int, optional
            Per run, the mask of the rows of :data:`OUTPUTS` it stores (default
            :data:`ALL_OUTPUTS`): a row not selected has no place in the buffer and the
            loop does not store it (the run's numbers are the same).
        vector_runs : list, optional
            Appended with the number of the runs of ``calls`` that stepped as vector lanes.
        exact : bool
            Step a static map's plant exactly (``exact`` of
            :func:`~ident.simulation.engine.run_closed_loop`: it sticks while the force stays
            within its static level), not by the friction kernel's sub-steps.

        Returns
        -------
        list of ndarray
            Per run, in the order of ``calls``, rows ``t`` [s], position, measured
            position [m], velocity [m/s], motor force, friction [N] (:data:`MANY_ROWS`;
            those of its ``outputs`` mask, in that order),
            then ``v_ref`` [m/s] when the call has none and ``a_ref`` [m/s^2] when it has
            none (``numpy.gradient`` of ``r`` and of ``v_ref``); a given ``v_ref`` or
            ``a_ref`` is not copied.

        Examples
        --------
        >>> lib = load()
        >>> args = [0, [0.0, 0.0, 1.0, 1.0, 0.0] * 2, [], 0, [1e3, 0, 0, 1e-3, 1e3, 1.0, 0, 0]]
        >>> def call(r): return (*args, [0.0, 0.0, 0.0, 1.0], [0.0] * 6, [0.0] * 4, 1.0, 0.0, 1e3, 1e-3, 1, r,
        ...                      None, None, None, None, None, 0.0, 0.0)
        >>> rs = [np.array([0.0, 1.0, 4.0]), np.array([0.0, 2.0, 3.0, 5.0])]
        >>> together = [] if lib is None else lib.simulate_many([call(r) for r in rs])
        >>> [a.shape for a in together] in ([], [(8, 3), (8, 4)])
        True
        >>> lib is None or all(np.array_equal(a[[0, 6, 7, 1, 2, 3, 4, 5]], lib.simulate(*call(r)))
        ...                    for a, r in zip(together, rs))
        True
        """
        if not 1 <= len(calls) <= MAX_LANES:
            raise ValueError(f"simulate_many runs 1 to {MAX_LANES} calls together; got {len(calls)}")
        if out is not None and len(out) != len(calls):
            raise ValueError(f"out must have one buffer per call ({len(calls)}); got {len(out)}")
        if outputs is not None and len(outputs) != len(calls):
            raise ValueError(f"outputs must have one mask per call ({len(calls)}); got {len(outputs)}")
        runs = []
        for index, call in enumerate(calls):
            if isinstance(call, PreparedRun):
                runs.append(call)
                continue
            if not 21 <= len(call) <= 26:
                raise ValueError(f"calls[{index}] must hold the 21 to 26 arguments of simulate(); got {len(call)}")
            runs.append(prepare_run(*call))
        # One buffer: the runs' fields (the layout of ident_run_t, :data:`_RUN_LAYOUT`), the addresses
        # of their sample buffers, then their small vectors.
        size, count = _RUN_LAYOUT.size, len(runs)
        raw, address, starts = _pack(runs, (size + 8) * count)
        outs = []
        for index, run in enumerate(runs):
            mask = ALL_OUTPUTS if outputs is None else outputs[index]
            signals, n = run.signals, run.n
            shape = (many_rows(signals[1] is not None, signals[2] is not None, mask), n)
            buf = np.empty(shape) if out is None else out[index]
            if not (isinstance(buf, np.ndarray) and buf.shape == shape and (buf.dtype is _F64 or buf.dtype == _F64)
                    and buf.flags.c_contiguous and buf.flags.writeable):
                raise ValueError(f"out[{index}] must be a writable C-contiguous float64 array of shape {shape}")
            at = address + starts[index]
            _RUN_LAYOUT.pack_into(raw, size * index, *_pointers(run, at), *run.addresses, 0, 0, 0, 0, 0,
                                  *run.scalars, n, *run.kinds, 0, int(exact), mask)
            outs.append(buf)
        struct.pack_into(f"@{count}P", raw, size * count, *[_addr(b) for b in outs])
        rc = self.cdll.ident_simulate_many(count, address, address + size * count)
        if rc < 0:
            kinds = ", ".join(f"({run.kinds[0]!r}, {run.kinds[1]!r})" for run in runs)
            raise ValueError(f"unknown friction or controller kind in {kinds}")
        for index, call in enumerate(calls):
            if not isinstance(call, PreparedRun):
                _unpack(raw, starts[index], runs[index])
        if vector_runs is not None:
            vector_runs.append(int(rc))
        return outs

    def vector_lanes(self) -> int:
        """Runs of one structure that :meth:`simulate_many` steps as the lanes of vectors on this
        machine (:data:`VECTOR_LANES` with AVX2 on x86-64, else 0: every run on the scalar loops).

        Examples
        --------
        >>> lib = load()
        >>> lib is None or lib.vector_lanes() in (0, VECTOR_LANES)
        True
        """
        return int(self.cdll.ident_vector_lanes())

    def wide_lanes(self) -> int:
        """Runs of one structure that :meth:`simulate_many` steps as the lanes of one 512-bit vector loop
        on this machine (:data:`WIDE_LANES` with AVX-512F and DQ on x86-64, else 0: quads of
        :meth:`vector_lanes` at most). Eight such runs passed together step at once, at about 1.25x the
        throughput of two quads (benchmarks/RESULTS.md), with the same numbers.

        Examples
        --------
        >>> lib = load()
        >>> lib is None or lib.wide_lanes() in (0, WIDE_LANES)
        True
        >>> lib is None or lib.wide_lanes() == 0 or lib.vector_lanes() == VECTOR_LANES
        True
        """
        return int(self.cdll.ident_wide_lanes())

    def gradient(
        self, f: NDArray[np.float64], dx: float, out: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """``numpy.gradient(f, dx)`` of a 1-D signal (the same numbers, ~5x faster).

        Examples
        --------
        >>> lib = load()
        >>> f = np.array([0.0, 1.0, 4.0, 9.0])
        >>> lib is None or bool(np.array_equal(lib.gradient(f, 0.5), np.gradient(f, 0.5)))
        True
        """
        f = np.ascontiguousarray(f, dtype=np.float64)
        n = len(f)
        if f.ndim != 1 or n < 2:
            raise ValueError("f must be a 1-D array of at least 2 samples")
        out = np.empty(n) if out is None else _writable_f64(out, n, "out")
        self.cdll.ident_gradient(_addr(f), n, dx, _addr(out))
        return out

    def drive(
        self, kind: int, p: Sequence[float], st: MutableSequence[float], v: ArrayLike, h: ArrayLike, substeps: int,
    ) -> NDArray[np.float64]:
        """Forces of a model driven by ``v[j]`` held for ``substeps`` steps of ``h[j]`` [N].

        Returns ``len(v) + 1`` forces: at rest, then after each interval (the driven
        record of ``simulate_displacement`` of the dynamic models); ``st`` is updated in place.

        Examples
        --------
        >>> lib = load()
        >>> p = [0.0, 0.0, 1.0, 1.0, 0.0] * 2 + [1.0, 1e6, 5.0]  # Maxwell-slip, 1 element
        >>> st = [0.0]
        >>> lib is None or lib.drive(3, p, st, [1e-6, 1e-5], [1.0, 1.0], 1).tolist() == [0.0, 1.0, 5.0]
        True
        """
        v = np.ascontiguousarray(v, dtype=np.float64)
        h = np.ascontiguousarray(h, dtype=np.float64)
        if v.ndim != 1 or h.shape != v.shape:
            raise ValueError("v and h must be 1-D arrays of the same length")
        need = kernel_sizes(kind, p)[:2]
        if (len(p), len(st)) != need:
            raise ValueError(f"parameters and state must have {need} values for kind {kind}; got {len(p), len(st)}")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"The 'substeps' parameter must be an int >= 1. Got {substeps!r} instead.")
        pack = np.array([*p, *st], dtype=np.float64)
        base = _addr(pack)
        out = np.empty(len(v) + 1)
        rc = self.cdll.ident_drive(kind, base, base + 8 * len(p), len(v), _addr(v), _addr(h), substeps, _addr(out))
        if rc != 0:
            raise ValueError(f"unknown friction kind {kind!r} or substeps {substeps!r}")
        if len(st):
            st[:] = pack[len(p):].tolist()
        return out

    def sos_filtfilt(self, sos: NDArray[np.float64], steady: NDArray[np.float64],
                     rows: Sequence[NDArray[np.float64]], padlen: int, out: NDArray[np.float64],
                     scratch: NDArray[np.float64]) -> NDArray[np.float64]:
        """Zero-phase filtering of each of ``rows`` through second-order sections, into ``out``.

        ``scipy.signal.sosfiltfilt(sos, row, padlen=padlen)`` with the start states ``steady``
        (the sections' delays at a unit constant input, in ``sosfilt``'s ``zi`` order) times the
        first sample of each pass: every sample goes through the sections in ``sosfilt``'s own
        operation order, so each row is scipy's recursion bit for bit; four rows step together
        as the lanes of a vector (:func:`ident.data.filters.sos_filtfilt` with ``compiled=True``).

        Parameters
        ----------
        sos : ndarray, shape (n_sections, 6)
            Sections ``[b0, b1, b2, 1, a1, a2]`` (1 to 16 of them).
        steady : ndarray, shape (2 * n_sections,)
            Delays at a unit constant input [-].
        rows : sequence of ndarray, shape (n,)
            Signals, C-contiguous float64 each, any unit.
        padlen : int
            Samples of odd extension at each end, ``0 <= padlen < n``.
        out : ndarray, shape (len(rows), n)
            C-contiguous float64, overlapping no row: the filtered rows.
        scratch : ndarray
            At least ``4 * padlen`` float64 of any contents (overwritten: the forward pass over
            the right extension; over the signal it is kept in ``out``).

        Returns
        -------
        ndarray
            ``out``.

        Examples
        --------
        >>> lib = load()
        >>> sos = np.array([[0.5, 0.5, 0.0, 1.0, 0.0, 0.0]])  # the mean of two samples
        >>> x = np.array([0.0, 2.0, 0.0, 2.0])
        >>> steady = np.array([0.5, 0.0])
        >>> y = None if lib is None else lib.sos_filtfilt(sos, steady, [x], 1, np.empty((1, 4)), np.empty(4))
        >>> y is None or y.tolist() == [[0.0, 1.0, 1.0, 2.0]]
        True
        """
        sos, steady, signals = _sos_arguments(sos, steady, rows)
        count, n = len(signals), len(signals[0]) if signals else 0
        if not (isinstance(out, np.ndarray) and out.dtype == np.float64 and out.flags.c_contiguous
                and out.flags.writeable and out.shape == (count, n)):
            raise ValueError(f"out must be a writable C-contiguous float64 array of shape ({count}, {n})")
        if not (scratch.dtype == np.float64 and scratch.flags.c_contiguous and scratch.flags.writeable
                and scratch.size >= 4 * padlen):
            raise ValueError(f"scratch must be a writable C-contiguous float64 array of {4 * padlen} values")
        if any(np.may_share_memory(out, row) for row in signals):
            # The forward pass is kept in ``out`` and the input read again for the right extension.
            raise ValueError("out must not overlap a row")
        if not count:
            return out
        ins = (_P * max(1, count))(*[_addr(row) for row in signals])
        outs = (_P * max(1, count))(*[_addr(out) + 8 * n * r for r in range(count)])
        rc = self.cdll.ident_sos_filtfilt(len(sos), _addr(sos), _addr(steady), count, ins, outs, n, padlen,
                                          _addr(scratch))
        if rc != 0:
            raise ValueError(f"bad filter arguments: {len(sos)} sections, {count} rows, padlen {padlen} of {n} samples")
        return out

    def sos_highpass_ms(self, sos: NDArray[np.float64], steady: NDArray[np.float64],
                        rows: Sequence[NDArray[np.float64]], padlen: int,
                        scratch: NDArray[np.float64]) -> NDArray[np.float64]:
        """The mean square of each row's part above a zero-phase low-pass [row unit squared].

        ``np.mean(np.square(row - y))`` bit for bit, ``y`` the row filtered by
        :meth:`sos_filtfilt` (the same recursion in the same lanes), without the filtered rows:
        the forward pass is kept lane by lane in ``scratch``, the squared differences written
        over it and summed in numpy's pairwise order. Eight rows step together where the CPU
        has AVX-512F, four with AVX2.

        Parameters
        ----------
        sos, steady, rows, padlen
            As :meth:`sos_filtfilt`.
        scratch : ndarray
            At least :func:`highpass_scratch` ``(n, padlen, self.highpass_lanes(len(rows)))`` float64 of
            any contents (overwritten).

        Returns
        -------
        ndarray, shape (len(rows),)

        Examples
        --------
        >>> lib = load()
        >>> sos = np.array([[0.5, 0.5, 0.0, 1.0, 0.0, 0.0]])  # the mean of two samples
        >>> x = np.array([0.0, 2.0, 0.0, 2.0])
        >>> ms = None if lib is None else lib.sos_highpass_ms(sos, np.array([0.5, 0.0]), [x], 1, np.empty(80))
        >>> ms is None or ms.tolist() == [0.5]  # x - [0, 1, 1, 2]: squares 0, 1, 1, 0
        True
        """
        sos, steady, signals = _sos_arguments(sos, steady, rows)
        count, n = len(signals), len(signals[0]) if signals else 0
        need = highpass_scratch(n, padlen, self.highpass_lanes(count))
        if not (scratch.dtype == np.float64 and scratch.flags.c_contiguous and scratch.flags.writeable
                and scratch.size >= need):
            raise ValueError(f"scratch must be a writable C-contiguous float64 array of {need} values")
        if any(np.may_share_memory(scratch, row) for row in signals):
            raise ValueError("scratch must not overlap a row")
        ms = np.empty(count)
        if not count:
            return ms
        ins = (_P * count)(*[_addr(row) for row in signals])
        rc = self.cdll.ident_sos_highpass_ms(len(sos), _addr(sos), _addr(steady), count, ins, n, padlen,
                                             _addr(scratch), _addr(ms))
        if rc != 0:
            raise ValueError(f"bad filter arguments: {len(sos)} sections, {count} rows, padlen {padlen} of {n} samples")
        return ms

    def highpass_lanes(self, count: int) -> int:
        """Rows of ``count`` that :meth:`sos_highpass_ms` steps together on this machine: 8 with
        AVX-512F (more than four rows), 4 with AVX2 (more than one), else 1.

        Examples
        --------
        >>> lib = load()
        >>> lib is None or (lib.highpass_lanes(1), lib.highpass_lanes(8) in (1, 4, 8)) == (1, True)
        True
        """
        return int(self.cdll.ident_highpass_lanes(int(count)))

    def sq_diff_sums(self, a: Sequence[NDArray[np.float64]], b: Sequence[NDArray[np.float64]]) -> NDArray[np.float64]:
        """``np.add.reduce(np.square(a[r] - b[r]))`` of each pair of rows, bit for bit (numpy's
        pairwise order), without the arrays of the differences.

        Parameters
        ----------
        a, b : sequence of ndarray, shape (n,)
            C-contiguous float64 rows of one length.

        Returns
        -------
        ndarray, shape (len(a),)

        Examples
        --------
        >>> lib = load()
        >>> x = np.random.default_rng(0).standard_normal(10_001)
        >>> lib is None or bool(lib.sq_diff_sums([x], [0.5 * x])[0] == np.add.reduce(np.square(x - 0.5 * x)))
        True
        """
        rows_a = [np.ascontiguousarray(row, dtype=np.float64) for row in a]
        rows_b = [np.ascontiguousarray(row, dtype=np.float64) for row in b]
        n = len(rows_a[0]) if rows_a else 0
        if len(rows_a) != len(rows_b) or any(row.shape != (n,) for row in rows_a + rows_b):
            raise ValueError("a and b must be as many 1-D arrays of one length")
        out = np.empty(len(rows_a))
        if rows_a:
            count = len(rows_a)
            self.cdll.ident_sq_diff_sums(count, (_P * count)(*[_addr(r) for r in rows_a]),
                                         (_P * count)(*[_addr(r) for r in rows_b]), n, _addr(out))
        return out


def _sos_arguments(sos: NDArray[np.float64], steady: NDArray[np.float64], rows: Sequence[NDArray[np.float64]]
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64], list[NDArray[np.float64]]]:
    """The sections, start states and rows of the compiled filters as C-contiguous float64 (ValueError:
    sections without 6 columns, start states not 2 a section, rows of other lengths)."""
    sos = np.ascontiguousarray(sos, dtype=np.float64)
    steady = np.ascontiguousarray(steady, dtype=np.float64)
    signals = [np.ascontiguousarray(row, dtype=np.float64) for row in rows]
    if sos.ndim != 2 or sos.shape[1] != 6 or steady.shape != (2 * len(sos),):
        raise ValueError("sos must have 6 columns and steady 2 values a section")
    if any(row.shape != (len(signals[0]),) for row in signals):
        raise ValueError("the rows must be 1-D arrays of one length")
    return sos, steady, signals


def highpass_scratch(n: int, padlen: int, lanes: int) -> int:
    """Doubles of scratch :meth:`KernelLibrary.sos_highpass_ms` needs for rows of ``n`` samples
    stepped ``lanes`` at a time (:meth:`KernelLibrary.highpass_lanes`): each sample and its forward
    pass in every lane, and the forward pass over the right extension.

    Examples
    --------
    >>> highpass_scratch(1000, 100, 8)
    16800
    """
    return lanes * (2 * n + padlen)


def load(required: bool = False) -> KernelLibrary | None:
    """The compiled kernel, built on first use; ``None`` (one warning) when unavailable.

    Parameters
    ----------
    required : bool
        Raise ``RuntimeError`` instead of returning ``None``.
    """
    key = tuple(os.environ.get(name) for name in _ENV_KEYS)
    entry = _LOADED.get(key)
    first = False
    if entry is None:
        with _LOCK:
            if key not in _LOADED:
                _LOADED[key] = _build_and_open(compiler())
                first = True
            entry = _LOADED[key]
    lib, reason = entry
    if lib is None:
        if required:
            raise RuntimeError(f"the compiled backend is unavailable: {reason}")
        if first:
            warnings.warn(
                f"compiled simulation backend unavailable ({reason}); using the plain-Python "
                "backend (the same results to rounding, about 35-70x slower). Install a C compiler (gcc) or set "
                "IDENT_CC.",
                CompiledBackendWarning,
                stacklevel=2,
            )
    return lib


def _build_and_open(cc: list[str] | None) -> tuple[KernelLibrary | None, str]:
    if cc is None:
        return None, "no C compiler (cc/gcc not found, or IDENT_CC=none)"
    try:
        source = source_text()
    except OSError as exc:
        return None, f"kernel source missing from the package: {exc}"
    folders = [cache_dir()]
    if not os.environ.get("IDENT_KERNEL_CACHE"):
        # A read-only home (some CI containers): a private folder in the temp dir.
        folders.append(Path(tempfile.gettempdir()) / f"friction-ident-{os.getuid()}")
    last = ""
    for folder in folders:
        path = library_path(cc, source, folder)
        for attempt in range(2):
            try:
                if attempt or not path.exists():
                    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
                    build(cc, source, path)
                return KernelLibrary.open(path), ""
            except RuntimeError as exc:  # the compiler failed: another folder will not help
                return None, str(exc)
            except OSError as exc:
                # Unwritable folder, or a stale or damaged cached file: rebuild once, then next folder.
                last = f"{path}: {exc}"
    return None, last

"""Many closed-loop scenarios in one call: gain sweeps, Monte Carlo parameter draws.

A :class:`ClosedLoopRun` holds the arguments of
:func:`~ident.simulation.engine.simulate_closed_loop` as plain values (frozen
dataclasses of floats and numpy arrays: picklable, no ctypes object inside), so any
:class:`concurrent.futures.Executor` can run them: a
:class:`~concurrent.futures.ProcessPoolExecutor`, a
:class:`~concurrent.futures.ThreadPoolExecutor`, or a Dask cluster's
``distributed.Client(...).get_executor()``. Scenarios travel in chunks (one task per
chunk) to amortise the per-task overhead; each worker process loads the compiled
kernel itself (:func:`ident.kernels.native.load`, built once per machine and
cached on disk).

The default executor uses ``os.cpu_count()`` workers: threads when the compiled
backend runs (the C call releases the GIL, so threads use every core with nothing
pickled and no process to start: measured 1.2-3x the throughput of a process pool
for full responses, see benchmarks/RESULTS.md), processes for the Python backend
(which holds the GIL).

Results come back in the order of the scenarios. Full responses carry every signal of
every sample (5 to 8 arrays per scenario; a scenario's ``signals`` keeps only those named,
and the others are not stored); pass ``reduce`` (a picklable function of a
:class:`~ident.simulation.engine.ClosedLoopResponse`, defined at module level) to
return only what you need, e.g. a metric, which keeps the traffic between processes
small.

Examples
--------
>>> import numpy as np
>>> from concurrent.futures import ThreadPoolExecutor
>>> from ident.control import PIDController
>>> from ident.models import AxisPlant
>>> plant = AxisPlant()
>>> r = 1e-3 * np.minimum(np.arange(0, 0.2, 1e-3) / 0.05, 1.0)
>>> sweep = [ClosedLoopRun(plant, PIDController.from_bandwidth(plant.mass, bw), r, 1e-3) for bw in (10.0, 20.0, 40.0)]
>>> with ThreadPoolExecutor(2) as pool:
...     errors = simulate_batch(sweep, pool, reduce=final_error)
>>> [f"{abs(e):.1e}" for e in errors] == [f"{abs(s.run().error[-1]):.1e}" for s in sweep]
True
"""

from __future__ import annotations

import math
import os
import sys
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ThreadPoolExecutor
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.control import PIDController, SMCController
from ident.control.repetitive import RepetitiveControl
from ident.errors import InputError
from ident.kernels import native
from ident.models.plant import AxisPlant
from ident.simulation.engine import (
    BACKENDS,
    ClosedLoopResponse,
    _prepare,
    _run_compiled,
    check_signals,
    simulate_closed_loop,
)
from ident.simulation.replay import LoopProperties

INTERLEAVE = native.VECTOR_LANES
"""Default runs per compiled loop of :func:`simulate_batch` where the kernel has no 512-bit lanes: four
runs of one structure step as the lanes of 256-bit vectors (:data:`ident.kernels.native.VECTOR_LANES`;
the best measured there, benchmarks/RESULTS.md). See :func:`default_interleave`."""


def default_interleave(lib: native.KernelLibrary | None) -> int:
    """The default ``interleave`` of :func:`simulate_batch` with the loaded kernel ``lib``.

    Eight (:data:`ident.kernels.native.WIDE_LANES`) where the kernel steps eight runs of one structure
    as the lanes of one 512-bit vector loop (:meth:`~ident.kernels.native.KernelLibrary.wide_lanes`:
    AVX-512F and DQ; about 1.25x the throughput of two quads), else :data:`INTERLEAVE`. Eights are safe
    anywhere: the kernel steps them as two quads or in pairs, with the same numbers.

    Examples
    --------
    >>> lib = native.load()
    >>> default_interleave(lib) in (native.VECTOR_LANES, native.WIDE_LANES), default_interleave(None)
    (True, 4)
    """
    return (lib.wide_lanes() if lib is not None else 0) or INTERLEAVE


@dataclass(frozen=True, eq=False)
class ClosedLoopRun:
    """One closed-loop run: the arguments of :func:`simulate_closed_loop` as values.

    Parameters and units are those of
    :func:`~ident.simulation.engine.simulate_closed_loop` (positions [m], velocities
    [m/s], accelerations [m/s^2], forces [N], ``sample_time`` [s],
    ``observer_bandwidth_hz`` [Hz], ``repetitive`` a repetitive controller or None, ``loop``
    loop properties or None with ``command_scale`` [cmd/N], ``signals`` the response's
    signals to keep, None: all). Arrays are stored as given:
    scenarios of a sweep can share one reference array (it is then pickled once per chunk).
    """

    plant: AxisPlant
    controller: PIDController | SMCController
    reference: NDArray[np.float64]
    sample_time: float
    substeps: int = 10
    reference_velocity: NDArray[np.float64] | None = None
    reference_acceleration: NDArray[np.float64] | None = None
    feedforward_force: NDArray[np.float64] | None = None
    external_force: NDArray[np.float64] | None = None
    position_noise: NDArray[np.float64] | None = None
    encoder_resolution: float = 0.0
    x0: float = 0.0
    observer_bandwidth_hz: float = 0.0
    repetitive: RepetitiveControl | None = None
    loop: LoopProperties | None = None
    command_scale: float = 1.0
    signals: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        # Checked (InputError) and put in canonical order when the scenario is made, not in a worker.
        object.__setattr__(self, "signals", check_signals(self.signals))

    def run(self, backend: str = "auto") -> ClosedLoopResponse:
        """Simulate this scenario in this process (:func:`simulate_closed_loop`)."""
        return simulate_closed_loop(**_arguments(self), backend=backend)

    @property
    def axis_steps(self) -> int:
        """Plant integration steps of the run: samples times sub-steps."""
        return len(self.reference) * int(self.substeps)


def final_error(response: ClosedLoopResponse) -> float:
    """Tracking error at the last sample [m] (a small ``reduce`` example)."""
    return float(response.error[-1])


def rms_error(response: ClosedLoopResponse) -> float:
    """RMS tracking error over the run [m] (a ``reduce`` for sweeps).

    The numbers of ``numpy.sqrt(numpy.mean(error**2))`` (the same sum, then one division and a
    correctly rounded square root) without ``numpy.mean``'s own work, a few microseconds a run.
    """
    error = response.error
    return math.sqrt(float(np.add.reduce(error * error)) / len(error))


def structure_key(scenario: ClosedLoopRun) -> tuple[Any, ...]:
    """What runs that share a compiled loop of :func:`simulate_batch` have in common (:func:`interleaved_groups`).

    The friction model type, sub-steps, length, controller type and switching law, and which
    extras (loop properties, observer, repetitive controller) it has: runs with equal keys step
    together, :data:`ident.kernels.native.VECTOR_LANES` of them as the lanes of vectors where
    the kernel supports their structure. A caller that groups its runs by this key into groups of
    :func:`default_interleave` (a Monte Carlo) lets every run it can take the widest vector path.

    Examples
    --------
    >>> r = np.zeros(100)
    >>> a, b = (ClosedLoopRun(AxisPlant(), PIDController.from_bandwidth(20.0, bw), r, 1e-3) for bw in (10.0, 20.0))
    >>> structure_key(a) == structure_key(b), structure_key(a) == structure_key(ClosedLoopRun(
    ...     AxisPlant(), SMCController("smc-sat"), r, 1e-3))
    (True, False)
    """
    extras = (scenario.loop is not None, scenario.observer_bandwidth_hz > 0, scenario.repetitive is not None)
    return (type(scenario.plant.friction), int(scenario.substeps), len(scenario.reference),
            type(scenario.controller), getattr(scenario.controller, "switching", None), extras)


def interleaved_groups(scenarios: Sequence[ClosedLoopRun], interleave: int) -> list[list[int]]:
    """Indices of ``scenarios`` in groups of at most ``interleave`` that one compiled loop steps together.

    Only compatible runs share a loop: the same friction model type, sub-steps and length
    (the lanes then cost alike and finish together), and the same controller type and switching
    law and the same extras (loop properties, observer, repetitive controller) or none, so that
    runs of one structure meet (they step as vector lanes, :data:`ident.kernels.native.VECTOR_LANES`
    at a time); within a structure, runs of one reference array meet (their lanes then read it
    once), otherwise the scenarios' order is kept.

    Examples
    --------
    >>> r = np.zeros(100)
    >>> runs = [ClosedLoopRun(AxisPlant(), PIDController.from_bandwidth(20.0, 10.0), ref, 1e-3) for ref in
    ...         (r, r, r[:50], r, r[:50])]
    >>> interleaved_groups(runs, 2)
    [[0, 1], [2, 4], [3]]
    >>> from dataclasses import replace
    >>> x, y = np.zeros(100), np.ones(100)  # two axes' references: each axis' runs meet
    >>> interleaved_groups([replace(runs[0], reference=ref) for ref in (x, y, x, y)], 2)
    [[0, 2], [1, 3]]
    """
    if interleave < 1:
        raise InputError(f"The 'interleave' parameter must be an int >= 1. Got {interleave!r} instead.")
    by_key: dict[tuple[Any, ...], list[int]] = {}
    for index, scenario in enumerate(scenarios):
        by_key.setdefault(structure_key(scenario), []).append(index)
    groups: list[list[int]] = []
    for members in by_key.values():
        # Runs of one reference meet (a Monte Carlo's x axes, then its y axes): the compiled loop
        # then reads one array for all its lanes instead of packing each lane's samples.
        rank: dict[int, int] = {}
        for i in members:
            rank.setdefault(id(scenarios[i].reference), len(rank))
        members.sort(key=lambda i: rank[id(scenarios[i].reference)])
        groups += [members[k:k + interleave] for k in range(0, len(members), interleave)]
    groups.sort(key=lambda group: min(group))
    return groups


class SampleBuffers:
    """Spare sample buffers of the compiled loop, kept from chunk to chunk of :func:`simulate_batch` calls.

    With a ``reduce``, the buffers of finished scenarios serve the next ones (fresh memory
    costs a page fault a page, more so in threads), when nothing the reduce kept still refers
    to them. A chunk takes the spare buffers it holds at most at once when it starts and leaves its own when it ends,
    so one object may serve many calls at once in threads (it takes a lock); a copy (pickle,
    e.g. to another process) starts empty.
    """

    def __init__(self) -> None:
        self._free: dict[tuple[int, int], list[NDArray[np.float64]]] = {}
        self._lock = threading.Lock()

    def __reduce__(self) -> tuple[type, tuple[()]]:
        return (SampleBuffers, ())

    def lend(self, most: int) -> dict[tuple[int, int], list[NDArray[np.float64]]]:
        """Up to ``most`` spare buffers of each shape, taken out (shape -> buffers)."""
        with self._lock:
            lent = {shape: free[-most:] for shape, free in self._free.items() if free}
            for shape, taken in lent.items():
                del self._free[shape][-len(taken):]
        return lent

    def keep(self, spare: dict[tuple[int, int], list[NDArray[np.float64]]]) -> None:
        """Take back the buffers of ``spare`` (those :func:`_release` kept)."""
        with self._lock:
            for shape, free in spare.items():
                self._free.setdefault(shape, []).extend(free)
        spare.clear()


def _run_chunk(
    chunk: Sequence[ClosedLoopRun], backend: str, reduce: Callable[..., Any] | None, interleave: int | None = 1,
    reduce_over: int = 1, buffers: SampleBuffers | None = None,
) -> list[Any]:
    """Worker task: run a chunk of scenarios (the worker loads the kernel itself).

    Every scenario is checked and put in kernel form first (what scenarios of the same plant,
    friction model or controller share is made once); compatible scenarios go through one
    compiled loop ``interleave`` at a time; ``reduce`` takes each scenario's response, or the
    responses of each ``reduce_over`` consecutive ones; with a reduce, the sample buffers come
    from ``buffers`` and go back there. ``interleave`` None: :func:`default_interleave` of the
    worker's own kernel.
    """
    lib = None if backend == "python" else native.load(required=backend == "c")
    if interleave is None:
        interleave = default_interleave(lib)
    shared: dict[Any, Any] = {}
    calls = [_call(scenario, backend, shared) for scenario in chunk]
    responses: list[Any] = [None] * len(chunk)
    units = len(chunk) // reduce_over
    out: list[Any] = [None] * units if reduce is not None else responses
    waiting = [reduce_over] * units
    # With a reduce, the sample buffers of finished scenarios serve the next ones (fresh memory
    # costs page faults, more so in threads), when nothing the reduce kept still refers to them;
    # as many as the chunk holds at once (_peak_buffers) come from ``buffers``.
    groups = interleaved_groups(chunk, interleave if lib is not None else 1)
    recycle = reduce is not None and lib is not None
    spare = buffers.lend(_peak_buffers(groups, reduce_over, units)) if recycle and buffers is not None else {}
    owned: dict[int, NDArray[np.float64]] = {}
    for group in groups:
        members = [calls[i] for i in group]
        bufs = None
        if lib is None:
            done = [call.run_python() for call in members]
        else:
            if recycle:
                bufs = [_buffer(spare, call.shape) for call in members]
                owned.update(zip(group, bufs))
            done = _run_compiled(members, lib, bufs, shared)
        for i in reversed(group):
            responses[i] = done.pop()
        del bufs, done, members
        for i in group:
            unit = i // reduce_over
            waiting[unit] -= 1
            if reduce is not None and not waiting[unit]:
                # Reduced as soon as complete: only a few responses are alive at a time.
                span = range(unit * reduce_over, (unit + 1) * reduce_over)
                out[unit] = reduce(*[responses[j] for j in span])
                for j in span:
                    responses[j] = None
                    if recycle:
                        _release(spare, owned.pop(j))
    if buffers is not None:
        buffers.keep(spare)
    return out


def _peak_buffers(groups: Sequence[Sequence[int]], reduce_over: int, units: int) -> int:
    """Responses alive at most while :func:`_run_chunk` runs ``groups`` in turn: each unit of
    ``reduce_over`` consecutive runs is reduced, and its buffers freed, once all its runs are done
    (groups of one reference each may leave a unit waiting for the group of its other axis).

    Examples
    --------
    >>> _peak_buffers([[0, 2], [1, 3]], 2, 2)  # the x axes of two plants, then their y axes
    4
    >>> _peak_buffers([[0, 1], [2, 3]], 2, 2)
    2
    """
    waiting, alive, peak = [reduce_over] * units, 0, 0
    for group in groups:
        alive += len(group)
        peak = max(peak, alive)
        for i in group:
            waiting[i // reduce_over] -= 1
            alive -= reduce_over if not waiting[i // reduce_over] else 0
    return peak


def _call(scenario: ClosedLoopRun, backend: str, shared: dict[Any, Any]) -> Any:
    """The scenario checked and in kernel form (``shared``: what runs of the chunk have in common)."""
    s = scenario
    return _prepare(s.plant, s.controller, s.reference, s.sample_time, s.substeps, s.reference_velocity,
                    s.reference_acceleration, s.feedforward_force, s.external_force, s.position_noise,
                    s.encoder_resolution, s.x0, s.observer_bandwidth_hz, s.repetitive, s.loop, s.command_scale,
                    backend, s.signals, shared)


def _buffer(spare: dict[tuple[int, int], list[NDArray[np.float64]]], shape: tuple[int, int]) -> NDArray[np.float64]:
    """A spare sample buffer of this shape, or a new one."""
    free = spare.get(shape)
    return free.pop() if free else np.empty(shape)


def _unshared_references() -> int:
    """What ``sys.getrefcount`` reports, in :func:`_release`, of a buffer nothing else refers to:
    its argument name and getrefcount's own argument (a count that differs between Python
    versions, so it is measured the same way, not assumed)."""
    def release_like(buffer: object) -> int:
        return sys.getrefcount(buffer)

    owned = {0: np.empty(1)}
    return release_like(owned.pop(0))


_UNSHARED_REFERENCES = _unshared_references()
""":func:`_unshared_references` of this interpreter, measured once."""


def _release(spare: dict[tuple[int, int], list[NDArray[np.float64]]], buffer: NDArray[np.float64]) -> None:
    """Keep ``buffer`` for the next scenario unless something still refers to it (a view the reduce kept)."""
    if sys.getrefcount(buffer) <= _UNSHARED_REFERENCES:
        spare.setdefault(buffer.shape, []).append(buffer)


_FIELDS = tuple(f.name for f in fields(ClosedLoopRun))
"""The fields of :class:`ClosedLoopRun`: the arguments of :func:`simulate_closed_loop` but ``backend``."""


def _arguments(scenario: ClosedLoopRun) -> dict[str, Any]:
    """The keyword arguments of :func:`simulate_closed_loop` of a scenario."""
    return {name: getattr(scenario, name) for name in _FIELDS}


def simulate_batch(
    scenarios: Sequence[ClosedLoopRun],
    executor: Executor | None = None,
    *,
    reduce: Callable[..., Any] | None = None,
    chunk_size: int | None = None,
    max_workers: int | None = None,
    backend: str = "auto",
    interleave: int | None = None,
    reduce_over: int = 1,
    buffers: SampleBuffers | None = None,
) -> list[Any]:
    """Run many scenarios on all cores (or a cluster); results in scenario order.

    Parameters
    ----------
    scenarios : sequence of ClosedLoopRun
        The runs.
    executor : concurrent.futures.Executor, optional
        Where to run the chunks: any executor (thread or process pool, a Dask
        ``Client.get_executor()``). Default: a pool of ``max_workers`` workers created and
        shut down by this call, threads for the compiled backend and processes for the
        Python one; with a single chunk the call runs in this thread without a pool.
        Pass a process pool when ``reduce`` is slow pure-Python code (it holds the GIL).
    reduce : callable, optional
        Applied in the worker to each response (or, with ``reduce_over``, to each group of
        responses); its result is returned instead of the response. Must be picklable
        for process pools (a module-level function).
    chunk_size : int, optional
        Scenarios per task (rounded up to whole groups of ``reduce_over``). Default: enough
        for about four tasks per worker.
    max_workers : int, optional
        Workers of the default pool (default ``os.cpu_count()``); also sets the default
        chunking.
    backend : {"auto", "python", "c"}
        Engine backend in the workers (see :func:`simulate_closed_loop`).
    interleave : int, optional
        Compatible scenarios of a task (:func:`interleaved_groups`) stepped together in one
        compiled loop, up to this many (1 to :data:`ident.kernels.native.MAX_LANES`; 1: each
        alone). The results are the same bit for bit. Eight runs of one structure (a GMS friction
        model, a PID or SMC controller, no loop properties, observer or repetitive controller) step as
        the lanes of one 512-bit vector loop on a CPU with AVX-512F and DQ (about 1.25x the
        throughput of two quads), four as the lanes of 256-bit vectors on a CPU with AVX2 (about
        2x the throughput per core of runs alone), others in pairs whose serial chains the core
        overlaps (a static map's plant, stepped exactly, among them; see benchmarks/RESULTS.md).
        Default: :func:`default_interleave` of each worker's kernel (8 with AVX-512, else 4).
        The Python backend runs them one after the other.
    reduce_over : int
        Consecutive scenarios whose responses ``reduce`` takes together, as
        ``reduce(response_1, ..., response_k)`` (e.g. the two axes of one machine, which
        then run in one task); ``len(scenarios)`` must be a multiple of it; 1: one at a time.
    buffers : SampleBuffers, optional
        With a ``reduce``, where the compiled loop's sample buffers come from and go back to: a
        caller that makes many calls (a Monte Carlo's tasks) keeps one for all of them. Default:
        one for this call, which its chunks share in threads (each process has its own).

    Returns
    -------
    list
        One response (or ``reduce`` result) per scenario, or per group of ``reduce_over``, in order.

    Examples
    --------
    >>> import numpy as np
    >>> from ident.control import SMCController
    >>> from ident.models import AxisPlant
    >>> r = 1e-3 * np.sin(np.arange(0, 0.1, 1e-4) * 20.0)
    >>> s = [ClosedLoopRun(AxisPlant(), SMCController("smc-sat", K=k), r, 1e-4, substeps=1) for k in (20.0, 40.0)]
    >>> [len(res.position) for res in simulate_batch(s, chunk_size=2)]  # one chunk: no pool
    [1000, 1000]
    >>> def gap(a, b): return float(np.max(np.abs(a.position - b.position)))
    >>> simulate_batch(s, reduce=gap, reduce_over=2) == [gap(s[0].run(), s[1].run())]
    True
    """
    if backend not in BACKENDS:
        raise InputError(f"The 'backend' parameter must be one of {', '.join(BACKENDS)}. Got {backend!r} instead.")
    if interleave is not None and (isinstance(interleave, bool) or not isinstance(interleave, int)
                                   or not 1 <= interleave <= native.MAX_LANES):
        raise InputError(f"The 'interleave' parameter must be an int in [1, {native.MAX_LANES}]. "
                         f"Got {interleave!r} instead.")
    if isinstance(reduce_over, bool) or not isinstance(reduce_over, int) or reduce_over < 1:
        raise InputError(f"The 'reduce_over' parameter must be an int >= 1. Got {reduce_over!r} instead.")
    scenarios = list(scenarios)
    for index, scenario in enumerate(scenarios):
        if not isinstance(scenario, ClosedLoopRun):
            raise TypeError(f"scenarios[{index}] must be a ClosedLoopRun; got {type(scenario).__name__}")
    if len(scenarios) % reduce_over:
        raise InputError(f"{len(scenarios)} scenarios do not make whole groups of reduce_over={reduce_over}")
    if not scenarios:
        return []
    workers = max_workers if max_workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise InputError(f"The 'max_workers' parameter must be an int >= 1. Got {max_workers!r} instead.")
    if chunk_size is None:
        chunk_size = max(1, math.ceil(len(scenarios) / (4 * workers)))
    elif int(chunk_size) != chunk_size or chunk_size < 1:
        raise InputError(f"The 'chunk_size' parameter must be an int >= 1. Got {chunk_size!r} instead.")
    chunk_size = reduce_over * math.ceil(int(chunk_size) / reduce_over)
    chunks = [scenarios[i : i + chunk_size] for i in range(0, len(scenarios), chunk_size)]
    task = (backend, reduce, interleave, reduce_over, SampleBuffers() if buffers is None else buffers)
    if executor is None and (len(chunks) == 1 or workers == 1):
        return [item for chunk in chunks for item in _run_chunk(chunk, *task)]
    if executor is None:
        with default_pool(backend, workers) as pool:
            return _gather(pool, chunks, task)
    return _gather(executor, chunks, task)


def default_pool(backend: str = "auto", max_workers: int | None = None) -> Executor:
    """The executor :func:`simulate_batch` uses when given none: threads for the compiled
    kernel (it releases the GIL), processes for the Python one.

    Parameters
    ----------
    backend : {"auto", "c", "python"}
        The backend the runs use (``"auto"``: compiled when the library loads).
    max_workers : int, optional
        Workers; None: ``os.cpu_count()``.

    Examples
    --------
    >>> with default_pool("c", 2) as pool:
    ...     type(pool).__name__
    'ThreadPoolExecutor'
    """
    workers = max_workers if max_workers is not None else (os.cpu_count() or 1)
    if backend == "c" or (backend == "auto" and native.load() is not None):
        return ThreadPoolExecutor(max_workers=workers)
    from concurrent.futures import ProcessPoolExecutor  # here: multiprocessing would cost every start-up

    return ProcessPoolExecutor(max_workers=workers)


def _gather(executor: Executor, chunks: list[list[ClosedLoopRun]], task: tuple[Any, ...]) -> list[Any]:
    futures = [executor.submit(_run_chunk, chunk, *task) for chunk in chunks]
    try:
        return [item for future in futures for item in future.result()]
    finally:
        for future in futures:
            future.cancel()

"""Memory kept from call to call: the compiled loop's sample buffers (SampleBuffers) and the
zero-phase filter's workspaces (Workspaces), shared by the tasks of a Monte Carlo in threads.
The numbers never change; what a reduce kept is never overwritten."""

from __future__ import annotations

import pickle
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from ident.control import SMCController
from ident.data.filters import Workspaces, butter_lowpass_sos, sos_filtfilt
from ident.kernels import native
from ident.models import GMS, AxisPlant
from ident.simulation import batch
from ident.simulation.batch import ClosedLoopRun, SampleBuffers, simulate_batch

needs_c = pytest.mark.skipif(native.load() is None, reason="no C compiler")


def runs(n: int) -> list[ClosedLoopRun]:
    r = 2e-3 * np.sin(2 * np.pi * 2.0 * np.arange(2000) * 1e-4)
    return [ClosedLoopRun(AxisPlant(friction=GMS()), SMCController("smc-pseudo", K=20.0 + 5.0 * i), r, 1e-4,
                          substeps=1, signals=("position", "motor_force")) for i in range(n)]


@needs_c
def test_sample_buffers_serve_the_next_call_and_never_what_a_reduce_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    group = runs(8)
    alone = [run.run("c") for run in group]
    pool = SampleBuffers()
    fresh: list[bool] = []
    plain = batch._buffer

    def counted(spare, scenario):  # type: ignore[no-untyped-def]
        fresh.append(not any(spare.values()))
        return plain(spare, scenario)

    monkeypatch.setattr(batch, "_buffer", counted)
    total = [float(a.position.sum()) for a in alone]
    assert simulate_batch(group, reduce=lambda r: float(r.position.sum()), chunk_size=8, buffers=pool,
                          interleave=4) == total
    assert fresh == [True] * 4 + [False] * 4  # the first quad's buffers serve the second
    fresh.clear()
    assert simulate_batch(group, reduce=lambda r: float(r.position.sum()), chunk_size=8, buffers=pool,
                          interleave=4) == total
    assert fresh == [False] * 8  # and the next call's runs
    # A reduce that keeps a view: those buffers go back to no one, in this call or the next.
    fresh.clear()
    kept = simulate_batch(group, reduce=lambda r: r.position, chunk_size=8, buffers=pool)
    again = simulate_batch(group, reduce=lambda r: r.position, chunk_size=8, buffers=pool)
    for ours, theirs, other in zip(kept, alone, again):
        assert np.array_equal(ours, theirs.position) and np.array_equal(other, theirs.position)
    assert fresh[8:] == [True] * 8
    assert not pickle.loads(pickle.dumps(pool))._free  # a process' copy starts empty


@needs_c
def test_one_pool_of_buffers_for_many_calls_in_threads() -> None:
    group = runs(8)
    want = [float(a.motor_force.sum()) for a in (run.run("c") for run in group)]
    pool = SampleBuffers()
    with ThreadPoolExecutor(max_workers=4) as workers:
        calls = [workers.submit(simulate_batch, group, reduce=lambda r: float(r.motor_force.sum()), chunk_size=4,
                                buffers=pool) for _ in range(12)]
        assert all(call.result() == want for call in calls)


def test_workspaces_lend_one_to_each_thread_at_a_time() -> None:
    pool, sos = Workspaces(), butter_lowpass_sos(4, 0.05)
    x = np.random.default_rng(2).standard_normal((2, 5000)).cumsum(axis=1)
    want = sos_filtfilt(sos, x, 300)
    held: set[int] = set()
    lock = threading.Lock()

    def filtered(_: int) -> bool:
        with pool.lend() as work:
            with lock:
                assert id(work) not in held
                held.add(id(work))
            same = bool(np.array_equal(sos_filtfilt(sos, x, 300, work), want))
            with lock:
                held.discard(id(work))
        return same

    with ThreadPoolExecutor(max_workers=3) as workers:
        assert all(workers.map(filtered, range(24)))
    assert 1 <= len(pool._free) <= 3
    assert not pickle.loads(pickle.dumps(pool))._free

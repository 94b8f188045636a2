"""Many independent chains, in worker processes, with one progress bar.

Each chain gets its own integer seed (from :func:`demoskill._random.spawn_seeds` of the user's
seed, see :func:`chain_seeds`) and runs :func:`sampler.run_chain`; the result of chain ``c``
depends only on its seed, never on ``jobs`` or on scheduling. Workers are forked where the
platform can (POSIX): a forked worker starts in milliseconds with the parent's imports and
loaded numba kernels, where a spawned one re-imports everything and reloads the numba cache
(about 8 s on the shared 2-core machine, the bulk of a short run) and also requires the
caller's script to guard its entry point. The pool's workers are reused across chains, and the
parent starts its progress thread only after forking. Elsewhere the ``spawn`` method is used.
Workers limit BLAS to one thread, since the matrices are tiny and the cores are taken by the
chains. Workers report their sweeps through a
queue; the parent shows chains x sweeps (a bar on a terminal, a line every 10 s otherwise; see
:mod:`demoskill._progress`) or calls ``progress(done, total)``.
"""

from __future__ import annotations

import multiprocessing
import threading
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from threadpoolctl import threadpool_limits

from demoskill._progress import Progress, ProgressLike
from demoskill._random import SeedLike, spawn_seeds
from demoskill.segment.ardata import ARData
from demoskill.segment.sampler import ChainResult, SamplerSettings, run_chain

#: Workers report progress every this many sweeps (and at the end).
REPORT_EVERY = 10


def chain_seeds(seed: SeedLike, chains: int) -> list[int]:
    """One 63-bit integer seed per chain, derived from ``seed`` by ``SeedSequence.spawn``."""
    return [
        int(s.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
        for s in spawn_seeds(seed, chains)
    ]


def _run_one(
    data: ARData, settings: SamplerSettings, seed: int, iters: int, index: int, queue
) -> ChainResult:
    def report(sweep: int, _state: object) -> None:
        if queue is not None and ((sweep + 1) % REPORT_EVERY == 0 or sweep + 1 == iters):
            queue.put((index, sweep + 1))

    with threadpool_limits(limits=1):
        result = run_chain(data, settings, seed, iters, callback=report)
    result.state.cache.clear()  # holds a reference to the data; do not send it back
    return result


class _Progress:
    """Sweeps done per chain, shown as one count of chains x sweeps (:mod:`demoskill._progress`)."""

    def __init__(self, progress: ProgressLike, chains: int, iters: int) -> None:
        self.iters = int(iters)
        self.chains = int(chains)
        self.done_by_chain: dict[int, int] = {}
        self.shown = Progress(progress, chains * self.iters, "BP-AR-HMM sweeps", unit="sweep")

    def update(self, index: int, done: int) -> None:
        self.done_by_chain[index] = done
        finished = sum(d >= self.iters for d in self.done_by_chain.values())
        self.shown.update(
            sum(self.done_by_chain.values()), f"{finished} of {self.chains} chains done"
        )

    def close(self) -> None:
        self.shown.close()


def run_chains(
    data: ARData,
    settings: SamplerSettings,
    seeds: Sequence[int],
    iters: int,
    jobs: int = 1,
    progress: ProgressLike = False,
) -> list[ChainResult]:
    """Run one chain per seed, ``jobs`` at a time; results in seed order."""
    tracker = _Progress(progress, len(seeds), iters)
    try:
        if jobs <= 1 or len(seeds) <= 1:
            return [_run_local(data, settings, s, iters, c, tracker) for c, s in enumerate(seeds)]
        return _run_pool(data, settings, seeds, iters, jobs, tracker)
    finally:
        tracker.close()


def _run_local(data, settings, seed, iters, index, tracker) -> ChainResult:
    def report(sweep: int, _state: object) -> None:
        if (sweep + 1) % REPORT_EVERY == 0 or sweep + 1 == iters:
            tracker.update(index, sweep + 1)

    with threadpool_limits(limits=1):
        result = run_chain(data, settings, seed, iters, callback=report)
    result.state.cache.clear()
    return result


_WORKER_QUEUE = None


def _set_worker_queue(queue) -> None:
    global _WORKER_QUEUE
    _WORKER_QUEUE = queue


def _run_in_worker(data, settings, seed, iters, index) -> ChainResult:
    return _run_one(data, settings, seed, iters, index, _WORKER_QUEUE)


def _start_method() -> str:
    return "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"


def _run_pool(data, settings, seeds, iters, jobs, tracker) -> list[ChainResult]:
    context = multiprocessing.get_context(_start_method())
    queue = context.Queue()

    def drain() -> None:
        while True:
            item = queue.get()
            if item is None:
                return
            tracker.update(*item)

    reader = threading.Thread(target=drain, daemon=True)
    try:
        with ProcessPoolExecutor(
            max_workers=min(int(jobs), len(seeds)),
            mp_context=context,
            initializer=_set_worker_queue,
            initargs=(queue,),
        ) as pool:
            futures = [
                pool.submit(_run_in_worker, data, settings, s, iters, c)
                for c, s in enumerate(seeds)
            ]
            reader.start()  # after the workers exist: never fork with this thread running
            results = [f.result() for f in futures]
    finally:
        queue.put(None)
        if reader.is_alive():
            reader.join(timeout=10)
        queue.close()
        queue.join_thread()
    return results

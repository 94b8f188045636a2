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

With a dask ``client`` the chains run on the cluster's workers instead (:func:`run_chains`,
``docs/cluster.md``): the data and settings go to the cluster once (``Client.scatter``), one
task per chain runs :func:`sampler.run_chain` with the chain's seed, so a chain's result is
the same wherever it runs (a chain lost with its worker is rerun elsewhere, with the same
result). Workers report progress as events of a topic of this run
(``Worker.log_event``, at most every :data:`CLUSTER_REPORT_S` seconds per chain and at its
end); the scheduler pushes them to the client, whose handler feeds the same progress display,
so the client never polls.
"""

from __future__ import annotations

import multiprocessing
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from threadpoolctl import threadpool_limits

from demoskill._parallel import ClientLike, check_workers, using_client
from demoskill._progress import Progress, ProgressLike
from demoskill._random import SeedLike, spawn_seeds
from demoskill.segment.ardata import ARData
from demoskill.segment.sampler import ChainResult, SamplerSettings, run_chain

#: Workers report progress every this many sweeps (and at the end).
REPORT_EVERY = 10
#: On a cluster, a chain reports at most once per this many seconds (and at its end), so that
#: hundreds of chains do not load the scheduler with messages.
CLUSTER_REPORT_S = 1.0


def chain_seeds(seed: SeedLike, chains: int) -> list[int]:
    """One 63-bit integer seed per chain, derived from ``seed`` by ``SeedSequence.spawn``."""
    return [
        int(s.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
        for s in spawn_seeds(seed, chains)
    ]


def _run_reporting(
    data: ARData,
    settings: SamplerSettings,
    seed: int,
    iters: int,
    report: Callable[[int], None],
) -> ChainResult:
    """One chain, calling ``report(sweeps_done)`` every :data:`REPORT_EVERY` sweeps and at
    the end; its result without the state's cache (it holds the data: never sent back)."""

    def callback(sweep: int, _state: object) -> None:
        if (sweep + 1) % REPORT_EVERY == 0 or sweep + 1 == iters:
            report(sweep + 1)

    with threadpool_limits(limits=1):
        result = run_chain(data, settings, seed, iters, callback=callback)
    result.state.cache.clear()
    return result


class _Progress:
    """Sweeps done per chain, shown as one count of chains x sweeps (:mod:`demoskill._progress`)."""

    def __init__(self, progress: ProgressLike, chains: int, iters: int) -> None:
        self.iters = int(iters)
        self.chains = int(chains)
        self.done_by_chain: dict[int, int] = {}
        self.shown = Progress(progress, chains * self.iters, "BP-AR-HMM sweeps", unit="sweep")
        self.wanted = progress is not None and progress is not False  # anything to show
        self._lock = threading.Lock()  # a cluster's reports arrive on the client's thread

    def update(self, index: int, done: int) -> None:
        with self._lock:
            if done <= self.done_by_chain.get(index, 0):
                return  # a late or repeated report (a chain rerun after its worker was lost)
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
    client: ClientLike = None,
) -> list[ChainResult]:
    """Run one chain per seed, ``jobs`` at a time (or on ``client``'s cluster); results in
    seed order.

    Parameters
    ----------
    data : ARData
    settings : SamplerSettings
    seeds : sequence of int
        One per chain (:func:`chain_seeds`); chain ``c``'s result depends only on ``seeds[c]``.
    iters : int
        Sweeps per chain.
    jobs : int
        Local worker processes (ignored with ``client``).
    progress : bool or callable(done, total)
        Sweeps of all chains (:mod:`demoskill._progress`).
    client : distributed.Client or str, optional
        Run the chains on this dask cluster (a client or a scheduler address).

    Returns
    -------
    list of ChainResult
    """
    tracker = _Progress(progress, len(seeds), iters)
    try:
        if client is not None:
            return _run_cluster(data, settings, seeds, iters, client, tracker)
        if jobs <= 1 or len(seeds) <= 1:
            return [_run_local(data, settings, s, iters, c, tracker) for c, s in enumerate(seeds)]
        return _run_pool(data, settings, seeds, iters, jobs, tracker)
    finally:
        tracker.close()


def _run_local(data, settings, seed, iters, index, tracker) -> ChainResult:
    return _run_reporting(data, settings, seed, iters, lambda done: tracker.update(index, done))


_WORKER_QUEUE = None


def _set_worker_queue(queue) -> None:
    global _WORKER_QUEUE
    _WORKER_QUEUE = queue


def _run_in_worker(data, settings, seed, iters, index) -> ChainResult:
    queue = _WORKER_QUEUE
    return _run_reporting(data, settings, seed, iters, lambda done: queue.put((index, done)))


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


# -- on a dask cluster ------------------------------------------------------------------------
def _run_cluster(data, settings, seeds, iters, client, tracker) -> list[ChainResult]:
    with using_client(client) as connected:
        check_workers(connected)
        run = uuid.uuid4().hex[:12]
        topic = f"demoskill-chains-{run}" if tracker.wanted else None
        listening = threading.Event()

        def on_event(event: tuple[float, list[int]]) -> None:
            if listening.is_set():  # a late event after unsubscribing is dropped
                tracker.update(*event[1])

        if topic is not None:
            listening.set()
            connected.subscribe_topic(topic, on_event)
        shared: list = []
        futures: list = []
        try:
            shared = connected.scatter([data, settings], hash=False)
            futures = [
                connected.submit(
                    _run_on_cluster_worker,
                    *shared,
                    int(s),
                    int(iters),
                    c,
                    topic,
                    key=f"bparhmm-chain-{c}-{run}",
                    pure=False,
                )
                for c, s in enumerate(seeds)
            ]
            results = connected.gather(futures)
        finally:
            listening.clear()
            if topic is not None:
                connected.unsubscribe_topic(topic)
            connected.cancel(futures + shared)  # releases them; stops the rest after an error
    for c in range(len(seeds)):  # reports still in flight are not needed to finish the count
        tracker.update(c, int(iters))
    return list(results)


def _run_on_cluster_worker(
    data: ARData, settings: SamplerSettings, seed: int, iters: int, index: int, topic: str | None
) -> ChainResult:
    """Runs on a dask worker: one chain, reporting ``[index, sweeps_done]`` to ``topic`` (none
    when no progress is shown)."""
    from distributed import get_worker

    worker = get_worker()
    last = [-float("inf")]

    def report(done: int) -> None:
        now = time.monotonic()
        if topic is not None and (done == iters or now - last[0] >= CLUSTER_REPORT_S):
            last[0] = now
            worker.log_event(topic, [index, done])

    return _run_reporting(data, settings, seed, iters, report)

"""Where parallel work runs: local worker processes, or the workers of a dask cluster.

One entry point for any embarrassingly parallel work (the sampler's chains use the cluster
helpers directly, see :mod:`demoskill.segment.chains`; the experiments' trials go through
:func:`executor`)::

    with executor(jobs=4) as pool:                          # 4 local processes
        results = list(pool.map(fn, items))
    with executor(client="tcp://host:8786") as pool:        # a dask.distributed cluster
        results = list(pool.map(fn, items))

Both give a :class:`concurrent.futures.Executor` (``submit``, ``map`` in input order), and both
run ``initializer(*initargs)`` once in every worker process before its first job: the local
pool through ``ProcessPoolExecutor(initializer=...)``, the cluster by sending ``initargs`` to the
cluster once (``Client.scatter``) and calling the initializer in a worker the first time one of
its jobs runs there (also in workers that join later). ``fn`` and ``initializer`` must be
module-level functions of an installed package, so that the workers can import them.

``client`` is a :class:`distributed.Client` or a scheduler address (``"tcp://host:8786"``, then
connected for the duration and closed). Before any work, :func:`check_workers` makes sure the
cluster has workers that run the same demoskill version (and warns when their numpy, scipy or
numba differ, since the same seed then need not give the same floating-point result). The
``distributed`` package is imported only when a client is used (the ``cluster`` extra).
"""

from __future__ import annotations

import concurrent.futures
import threading
import uuid
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from demoskill.exceptions import ClusterError
from demoskill.limits import worker_count

#: Seconds to wait for the scheduler to answer when connecting to an address.
CONNECT_TIMEOUT_S = 30.0
#: Seconds to wait for a first worker when the cluster has none.
WORKER_WAIT_S = 60.0
#: Packages whose versions the workers should share with the client (floating-point results).
NUMERIC_PACKAGES = ("numpy", "scipy", "numba")

ClientLike = Any  # distributed.Client | str (an address); Any to keep distributed optional


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ClusterError(
            "running on a dask cluster needs the distributed package: "
            "pip install 'demoskill[cluster]'"
        ) from None
    return distributed


def connect(address: str) -> Any:
    """A :class:`distributed.Client` connected to the scheduler at ``address``.

    Raises
    ------
    ClusterError
        ``distributed`` missing, or no scheduler answered at ``address`` within
        :data:`CONNECT_TIMEOUT_S` seconds.
    """
    distributed = _distributed()
    try:
        return distributed.Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ClusterError(f"no dask scheduler reachable at {address!r}: {exc}") from None


def check_client(client: ClientLike) -> None:
    """``client`` must be a :class:`distributed.Client` or an address string.

    Raises
    ------
    ClusterError
        Naming the type found (or ``distributed`` missing).
    """
    if isinstance(client, str):
        if not client.strip():
            raise ClusterError("the dask scheduler address is empty")
        return
    if not isinstance(client, _distributed().Client):
        raise ClusterError(
            "client must be a distributed.Client or a scheduler address such as "
            f"'tcp://host:8786'; got {type(client).__name__}"
        )


@contextmanager
def using_client(client: ClientLike) -> Iterator[Any]:
    """``client`` itself, or a client connected to the address ``client`` (closed at exit)."""
    check_client(client)
    if not isinstance(client, str):
        yield client
        return
    connected = connect(client)
    try:
        yield connected
    finally:
        connected.close()


def _worker_environment() -> dict[str, str]:
    """Runs on each worker: the versions that decide whether results match the client's."""
    import importlib

    import demoskill

    versions = {"demoskill": demoskill.__version__}
    for name in NUMERIC_PACKAGES:
        versions[name] = importlib.import_module(name).__version__
    return versions


def check_workers(client: Any) -> dict[str, int]:
    """The cluster's workers and their threads, after checking they can run demoskill's work.

    Waits up to :data:`WORKER_WAIT_S` seconds for a first worker, then asks every worker for
    its versions (one round trip).

    Returns
    -------
    dict
        Worker address -> threads.

    Raises
    ------
    ClusterError
        No worker, a worker that cannot import demoskill, or one with another demoskill version.
    """
    threads = client.nthreads()
    if not threads:
        try:
            client.wait_for_workers(1, timeout=WORKER_WAIT_S)
        except TimeoutError:
            raise ClusterError(
                f"the dask cluster at {client.scheduler.address} has no workers "
                f"(waited {WORKER_WAIT_S:.0f} s); start some with "
                f"'dask worker {client.scheduler.address} --nworkers N --nthreads 1'"
            ) from None
        threads = client.nthreads()
    try:
        remote = client.run(_worker_environment)
    except Exception as exc:  # what a worker raised while importing demoskill
        raise ClusterError(
            f"demoskill cannot run on the dask workers: {type(exc).__name__}: {exc}; install "
            "the same demoskill version on every worker"
        ) from None
    local = _worker_environment()
    for address, versions in sorted(remote.items()):
        if versions["demoskill"] != local["demoskill"]:
            raise ClusterError(
                f"dask worker {address} runs demoskill {versions['demoskill']}; this process "
                f"runs {local['demoskill']}: install the same version on every worker"
            )
        differ = [
            f"{n} {versions[n]} (here {local[n]})"
            for n in NUMERIC_PACKAGES
            if versions[n] != local[n]
        ]
        if differ:
            warnings.warn(
                f"dask worker {address} has {', '.join(differ)}: the same seed may give "
                "another result there",
                RuntimeWarning,
                stacklevel=2,
            )
    return {str(a): int(n) for a, n in threads.items()}


# -- one executor for local processes or a cluster ------------------------------------------
@contextmanager
def executor(
    jobs: int | None = None,
    client: ClientLike = None,
    *,
    initializer: Callable[..., None] | None = None,
    initargs: tuple[Any, ...] = (),
    mp_context: Any = None,
) -> Iterator[concurrent.futures.Executor]:
    """A :class:`concurrent.futures.Executor`: ``jobs`` local processes, or a dask cluster.

    Parameters
    ----------
    jobs : int, optional
        Local worker processes (default all CPUs; at most
        :func:`demoskill.limits.max_jobs`, :func:`demoskill.limits.worker_count`); ignored with
        ``client``.
    client : distributed.Client or str, optional
        Run on this cluster (a client, or a scheduler address connected for the duration).
    initializer : callable, optional
        ``initializer(*initargs)`` runs once in every worker process before its first job
        (e.g. to keep a large, read-only state in a module global that the jobs read).
    initargs : tuple
        Sent to the workers once.
    mp_context : multiprocessing context, optional
        Start method of the local processes (default Python's); ignored with ``client``.

    Yields
    ------
    concurrent.futures.Executor
        Leaving the block waits for the submitted jobs; leaving it by an exception cancels
        those not yet finished.
    """
    if client is None:
        with concurrent.futures.ProcessPoolExecutor(
            max_workers=worker_count(jobs),
            mp_context=mp_context,
            initializer=initializer,
            initargs=initargs,
        ) as pool:
            yield pool
        return
    with using_client(client) as connected:
        check_workers(connected)
        pool = _ClusterExecutor(connected, initializer, initargs)
        try:
            yield pool
        except BaseException:
            pool.shutdown(wait=False)
            raise
        pool.shutdown(wait=True)


class _ClusterExecutor(concurrent.futures.Executor):
    """``Client.get_executor()`` with an initializer run once per worker process."""

    def __init__(self, client: Any, initializer: Callable[..., None] | None, initargs: tuple):
        self._inner = client.get_executor(pure=False)
        self._client = client
        self._initializer = initializer
        self._token = uuid.uuid4().hex
        self._initargs = None
        if initializer is not None:
            # one future for the whole tuple: scattering a tuple would scatter its items
            self._initargs = client.scatter([tuple(initargs)], hash=False)[0]

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any):
        if self._initializer is None:
            return self._inner.submit(fn, *args, **kwargs)
        return self._inner.submit(
            _initialised_call, self._token, self._initializer, self._initargs, fn, args, kwargs
        )

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._inner.shutdown(wait=wait and not cancel_futures)
        if self._initargs is not None:
            self._client.cancel([self._initargs])  # release the state on the workers
            self._initargs = None


_INITIALISED: set[str] = set()
_INIT_LOCK = threading.Lock()


def _initialised_call(
    token: str,
    initializer: Callable[..., None],
    initargs: tuple,
    fn: Callable[..., Any],
    args: tuple,
    kwargs: dict[str, Any],
) -> Any:
    """Runs on a worker: ``initializer(*initargs)`` the first time ``token`` is seen in this
    process (threads of one worker wait for it), then ``fn(*args, **kwargs)``."""
    with _INIT_LOCK:
        if token not in _INITIALISED:
            initializer(*initargs)
            _INITIALISED.add(token)
    return fn(*args, **kwargs)

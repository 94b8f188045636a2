"""demoskill._parallel: one executor for local processes or a dask cluster, with an initializer
run once per worker process, and the checks made before any work goes to a cluster."""

from __future__ import annotations

import multiprocessing
import os
import sys

import pytest

import demoskill
from demoskill import _parallel
from demoskill.exceptions import ClusterError

_KEY = "DEMOSKILL_TEST_PARALLEL"


def _initialise(value: str) -> None:
    """Counts its calls in this process (the environment: importable by any worker)."""
    os.environ[_KEY] = value
    os.environ[_KEY + "_CALLS"] = str(int(os.environ.get(_KEY + "_CALLS", "0")) + 1)


def _job(item: int) -> tuple[int, int, str, int]:
    return item * item, os.getpid(), os.environ[_KEY], int(os.environ[_KEY + "_CALLS"])


def _check_results(
    results: list[tuple[int, int, str, int]], value: str, n: int
) -> tuple[set[int], set[int]]:
    """The initializer's call counts seen by the jobs, and the processes that ran them."""
    assert [r[0] for r in results] == [i * i for i in range(n)]  # in input order
    assert {r[2] for r in results} == {value}
    by_process: dict[int, set[int]] = {}
    for _, pid, _, calls in results:
        by_process.setdefault(pid, set()).add(calls)
    return {c for calls in by_process.values() for c in calls}, set(by_process)


def test_local_processes_run_the_initializer_once_each() -> None:
    context = multiprocessing.get_context("spawn")
    with _parallel.executor(
        jobs=2, initializer=_initialise, initargs=("local",), mp_context=context
    ) as pool:
        results = list(pool.map(_job, range(8)))
    calls, processes = _check_results(results, "local", 8)
    assert calls == {1} and os.getpid() not in processes


def test_a_cluster_runs_the_initializer_once_per_worker_process(dask_client) -> None:
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import tests
    try:
        for value in ("first", "second"):  # a second executor initialises the workers again
            with _parallel.executor(
                client=dask_client, initializer=_initialise, initargs=(value,)
            ) as pool:
                results = list(pool.map(_job, range(12)))
            calls, processes = _check_results(results, value, 12)
            assert calls == ({1} if value == "first" else {2})
            assert 1 <= len(processes) <= 2 and os.getpid() not in processes
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


def test_workers_must_run_this_demoskill_version(
    dask_client, monkeypatch: pytest.MonkeyPatch
) -> None:
    threads = _parallel.check_workers(dask_client)
    assert len(threads) == 2 and set(threads.values()) == {1}
    monkeypatch.setattr(demoskill, "__version__", "0.0.0+other")
    with pytest.raises(ClusterError, match=r"runs demoskill .* this process runs 0\.0\.0\+other"):
        _parallel.check_workers(dask_client)


def test_other_numeric_versions_on_a_worker_are_a_warning(
    dask_client, monkeypatch: pytest.MonkeyPatch
) -> None:
    import numpy

    monkeypatch.setattr(numpy, "__version__", "0.1")
    with pytest.warns(RuntimeWarning, match=r"numpy .* \(here 0\.1\): the same seed may give"):
        _parallel.check_workers(dask_client)


def test_an_unreachable_scheduler_or_a_wrong_client_is_a_clear_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    pytest.importorskip("distributed")
    monkeypatch.setattr(_parallel, "CONNECT_TIMEOUT_S", 0.5)
    with pytest.raises(
        ClusterError, match=r"no dask scheduler reachable at 'tcp://127\.0\.0\.1:9'"
    ):
        _parallel.connect("tcp://127.0.0.1:9")
    with pytest.raises(ClusterError, match="got int"):
        _parallel.check_client(8786)

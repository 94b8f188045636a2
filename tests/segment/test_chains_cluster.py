"""Chains on a dask cluster: the same seed gives the same chains as the local run, progress
comes back from the workers, and the chains are spread over the workers."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from _switching import switching_demos

from demoskill.exceptions import ClusterError
from demoskill.segment import BPARHMM

pytest.importorskip("distributed")


def _demos(rng: np.random.Generator) -> list[np.ndarray]:
    return switching_demos(rng, n=2, T=40, period=12)


def test_same_seed_same_chains_local_or_on_a_cluster(rng: np.random.Generator, dask_client) -> None:
    from distributed import get_task_stream

    arrays = _demos(rng)
    local = BPARHMM(n_chains=4, n_iter=6, random_state=5, n_jobs=1).fit(arrays)
    calls: list[tuple[int, int]] = []
    with get_task_stream(dask_client) as stream:
        remote = BPARHMM(
            n_chains=4,
            n_iter=6,
            random_state=5,
            client=dask_client,
            progress=lambda done, total: calls.append((done, total)),
        ).fit(arrays)
    a, b = local.segmentation_, remote.segmentation_
    assert [c.seed for c in a.chains] == [c.seed for c in b.chains]
    for ca, cb in zip(a.chains, b.chains, strict=True):
        np.testing.assert_array_equal(ca.log_likelihood_trace, cb.log_likelihood_trace)
        np.testing.assert_array_equal(ca.n_skills_trace, cb.n_skills_trace)
        assert ca.log_posterior == cb.log_posterior
    for da, db in zip(a.demos, b.demos, strict=True):
        np.testing.assert_array_equal(da.labels, db.labels)
    assert a.best_chain == b.best_chain
    # progress from the workers: monotone, ending at all sweeps of all chains
    assert calls and calls[-1] == (24, 24)
    assert all(x[0] <= y[0] for x, y in itertools.pairwise(calls))
    # one task per chain, spread over both worker processes
    chains = [t for t in stream.data if str(t["key"]).startswith("bparhmm-chain-")]
    assert len(chains) == 4
    assert len({t["worker"] for t in chains}) == 2
    assert remote.n_jobs_ == 2


def test_a_client_that_is_not_one_is_a_clear_error(rng: np.random.Generator) -> None:
    with pytest.raises(ClusterError, match=r"client must be a distributed\.Client"):
        BPARHMM(n_chains=1, n_iter=1, client=object()).fit(_demos(rng))
    with pytest.raises(ClusterError, match="address is empty"):
        BPARHMM(n_chains=1, n_iter=1, client=" ").fit(_demos(rng))

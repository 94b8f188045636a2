"""Shared test fixtures."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

#: The shared data folder beside the repository (../shared/data), when it is there.
SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
MOCAP6 = SHARED_DATA / "mocap6"


@pytest.fixture
def seed(request: pytest.FixtureRequest) -> int:
    """A fixed seed per test, printed when the test fails."""
    value = 20121007 + sum(map(ord, request.node.name)) % 1000
    print(f"seed = {value}")
    return value


@pytest.fixture
def rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


@pytest.fixture(scope="session")
def mocap6_dir() -> Path:
    if not (MOCAP6 / "demos").is_dir():
        pytest.skip("shared/data/mocap6 is not beside the repository")
    return MOCAP6


@pytest.fixture(scope="session")
def dask_client():
    """A client of a local dask cluster of 2 worker processes (1 thread each), started once per
    session; skipped when ``distributed`` is not installed."""
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster, set_as_default=False) as client,
    ):
        yield client

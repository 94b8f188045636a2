"""Chains on a dask cluster: wall time of 40 chains on 1 and 2 local worker processes, against
the local process pool, in one run.

    python benchmarks/bench_cluster.py [--chains 40] [--iters 30] [--dataset mocap6|synthetic]
                                       [--seed 0]

Each configuration fits a fresh :class:`demoskill.segment.estimator.BPARHMM` with the same seed
on the same data: the local pool with ``n_jobs`` 1 and 2, and a ``distributed.LocalCluster`` of
1 and 2 worker processes (1 thread each) through ``BPARHMM(client=...)``, with progress on (the
workers' reports are counted). A cluster is started and warmed up (one short chain per worker,
so that its numba kernels are loaded) before its fit is timed; the start-up is shown apart.
The table gives the wall time, sweeps per second (all chains), the ratio to the 1-worker
cluster, and whether every chain's trace and the labels equal the local 1-process run's.

mocap6 is read from ``../shared/data/mocap6/demos`` beside the repository; ``synthetic`` is
mocap6-sized (6 demonstrations of 220-300 rows, 12 channels). Results, with the git commit,
versions and the load average, are written to ``benchmarks/results/`` (ignored by git).
Timings on a shared machine are noisy: give the load average with them.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from _common import environment
from demoskill.segment.estimator import BPARHMM
from demoskill.segment.synthetic import sample_bparhmm

ROOT = Path(__file__).resolve().parents[1]
MOCAP6 = ROOT.parent / "shared" / "data" / "mocap6"
RESULTS = ROOT / "benchmarks" / "results"


@dataclass
class Row:
    config: str
    workers: int
    wall_s: float
    sweeps_per_s: float
    startup_s: float
    reports: int
    same_result: bool
    ratio: float = float("nan")


def load(dataset: str) -> list:
    if dataset == "mocap6":
        from demoskill.io import load_demonstrations

        return list(load_demonstrations([str(MOCAP6 / "demos")]))
    arrays, _, _ = sample_bparhmm(6, [260, 220, 300, 240, 280, 250], 12, 8, seed=2012)
    return arrays


def fit(demos: list, args: argparse.Namespace, **kwargs) -> tuple[BPARHMM, float, int]:
    """A fresh estimator's fit: the model, wall seconds, progress reports received."""
    reports = []
    model = BPARHMM(
        n_chains=args.chains,
        n_iter=args.iters,
        random_state=args.seed,
        progress=lambda done, total: reports.append(done),
        **kwargs,
    )
    start = time.perf_counter()
    model.fit(demos)
    return model, time.perf_counter() - start, len(reports)


def same(a: BPARHMM, b: BPARHMM) -> bool:
    traces = all(
        np.array_equal(x.log_likelihood_trace, y.log_likelihood_trace)
        for x, y in zip(a.chains_, b.chains_, strict=True)
    )
    labels = all(
        np.array_equal(x.labels, y.labels)
        for x, y in zip(a.segmentation_.demos, b.segmentation_.demos, strict=True)
    )
    return traces and labels


def run_cluster(demos, args, workers: int, reference: BPARHMM) -> Row:
    from distributed import Client, LocalCluster

    start = time.perf_counter()
    with (
        LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster, set_as_default=False) as client,
    ):
        warm = argparse.Namespace(chains=workers, iters=2, seed=args.seed)
        fit(demos, warm, client=client)  # every worker loads its kernels before the timing
        startup = time.perf_counter() - start
        model, wall, reports = fit(demos, args, client=client)
    total = args.chains * args.iters
    return Row(
        f"LocalCluster, {workers} worker(s)",
        workers,
        wall,
        total / wall,
        startup,
        reports,
        same(model, reference),
    )


def print_table(rows: list[Row], args: argparse.Namespace, load: tuple) -> None:
    print(f"{args.chains} chains x {args.iters} sweeps, {args.dataset}, seed {args.seed}")
    header = (
        f"{'configuration':<28} {'wall s':>8} {'sweeps/s':>9} {'vs 1 worker':>11} "
        f"{'start-up s':>10} {'reports':>7} {'same result':>11}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r.config:<28} {r.wall_s:>8.2f} {r.sweeps_per_s:>9.1f} {r.ratio:>11.2f} "
            f"{r.startup_s:>10.1f} {r.reports:>7} {'yes' if r.same_result else 'NO':>11}"
        )
    print(
        f"load average (1 min) at start {load[0]:.2f}, at end {load[1]:.2f}; {os.cpu_count()} CPUs"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--chains", type=int, default=40)
    parser.add_argument("--iters", type=int, default=30)
    parser.add_argument("--dataset", choices=("mocap6", "synthetic"), default="mocap6")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.dataset == "mocap6" and not (MOCAP6 / "demos").is_dir():
        print("mocap6 not found beside the repository; use --dataset synthetic", file=sys.stderr)
        return 1
    demos = load(args.dataset)
    load_start = os.getloadavg()[0]
    total = args.chains * args.iters
    rows = []
    reference = None
    for jobs in (1, 2):
        model, wall, reports = fit(demos, args, n_jobs=jobs)
        reference = reference or model
        rows.append(
            Row(
                f"local pool, n_jobs={jobs}",
                jobs,
                wall,
                total / wall,
                0.0,
                reports,
                same(model, reference),
            )
        )
    for workers in (1, 2):
        rows.append(run_cluster(demos, args, workers, reference))
    base = rows[2].wall_s
    for r in rows:
        r.ratio = base / r.wall_s
    load_end = os.getloadavg()[0]
    print_table(rows, args, (load_start, load_end))
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / f"bench_cluster-{time.strftime('%Y%m%d-%H%M%S')}.json"
    payload = {
        "args": vars(args),
        "environment": environment(("demoskill", "numpy", "numba", "dask", "distributed")),
        "load_average": [load_start, load_end],
        "rows": [asdict(r) for r in rows],
    }
    out.write_text(json.dumps(payload, indent=1))
    print(f"results written to {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

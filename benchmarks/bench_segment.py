"""Speed and quality of the BP-AR-HMM segmentation, against hmmlearn's Gaussian HMM.

    python benchmarks/bench_segment.py [--chains 10] [--iters 1000] [--jobs 2] [--seeds 1]
                                       [--dataset mocap6|synthetic|both] [--baseline-seeds 5]
                                       [--preset default|paper] [--first-seed 0]
                                       [--model '{"s0_factor": 2.5}']

For each data set and seed it fits :class:`demoskill.segment.estimator.BPARHMM` (N chains,
best chain as in Niekum et al. 2012) and prints: sweeps per second per core, wall time, Hamming
distance (one-to-one matched labels, all sequences together) and NMI against the true labels,
and the number of skills found. ``--preset paper`` runs :meth:`BPARHMM.paper` (Fox's toolbox
settings, best chain by likelihood) instead of the defaults; ``--model`` overrides settings
(JSON). In the same run, as the
baseline, ``hmmlearn.hmm.GaussianHMM`` is told the true number of states and fitted on the
first differences (several seeds).

mocap6 is read from ``../shared/data/mocap6`` relative to the repository root (labels in its
``labels/`` folder). Results, with the git commit and package versions, are written to
``benchmarks/results/`` (ignored by git). Timings on a shared machine are noisy.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from _common import environment
from demoskill.segment.estimator import BPARHMM
from demoskill.segment.metrics import hamming_distance, normalized_mutual_info
from demoskill.segment.synthetic import sample_bparhmm

ROOT = Path(__file__).resolve().parents[1]
MOCAP6 = ROOT.parent / "shared" / "data" / "mocap6"
RESULTS = ROOT / "benchmarks" / "results"


@dataclass
class Row:
    dataset: str
    method: str
    seed: int
    chains: int
    iters: int
    jobs: int
    wall_s: float
    sweeps_per_s_per_core: float
    hamming: float
    nmi: float
    n_skills: int
    n_true: int


def load_mocap6() -> tuple[list, list[np.ndarray]]:
    """The six mocap6 demonstrations (in sequence-order.txt order) and their human labels."""
    names = (MOCAP6 / "labels" / "sequence-order.txt").read_text().split()
    files = [MOCAP6 / "demos" / f"{n}.dat" for n in names]
    try:
        from demoskill.io import load_demonstrations
    except ImportError:
        demos = [np.loadtxt(f) for f in files]
    else:
        demos = list(load_demonstrations([str(f) for f in files]))
    labels = [np.loadtxt(MOCAP6 / "labels" / f"{n}.dat", dtype=np.int64) for n in names]
    return demos, labels


def load_synthetic(seed: int) -> tuple[list, list[np.ndarray]]:
    """5 demonstrations, 4 skills shared unevenly, D = 2 (the recovery test's setting)."""
    ownership = np.array(
        [[1, 1, 1, 0], [1, 1, 0, 1], [0, 1, 1, 1], [1, 0, 1, 1], [1, 1, 1, 1]], dtype=bool
    )
    arrays, labels, _ = sample_bparhmm(
        5, [220, 180, 250, 200, 240], 2, 4, ownership=ownership, seed=1000 + seed
    )
    return arrays, labels


def _values(demo) -> np.ndarray:
    return np.asarray(getattr(demo, "values", demo), dtype=float)


def run_bparhmm(dataset, demos, labels, seed, args) -> Row:
    make = BPARHMM.paper if args.preset == "paper" else BPARHMM
    model = make(
        n_chains=args.chains,
        n_iter=args.iters,
        random_state=seed,
        n_jobs=args.jobs,
        **json.loads(args.model),
    )
    start = time.perf_counter()
    segmentation = model.fit_predict(demos)
    wall = time.perf_counter() - start
    cores = min(args.jobs, args.chains)
    est = segmentation.labels
    return Row(
        dataset,
        f"BP-AR-HMM {args.preset}{'' if args.model == '{}' else ' ' + args.model}",
        seed,
        args.chains,
        args.iters,
        args.jobs,
        wall,
        args.chains * args.iters / (wall * cores),
        hamming_distance(labels, est),
        normalized_mutual_info(labels, est),
        segmentation.n_skills,
        len(np.unique(np.concatenate(labels))),
    )


def run_hmmlearn(dataset, demos, labels, seed) -> Row:
    """GaussianHMM with the true number of states on first differences (label of row 0 =
    label of the first difference)."""
    from hmmlearn.hmm import GaussianHMM

    n_true = len(np.unique(np.concatenate(labels)))
    diffs = [np.diff(_values(d), axis=0) for d in demos]
    X = np.concatenate(diffs)
    lengths = [d.shape[0] for d in diffs]
    start = time.perf_counter()
    hmm = GaussianHMM(n_components=n_true, covariance_type="full", n_iter=100, random_state=seed)
    hmm.fit(X, lengths)
    pred = hmm.predict(X, lengths)
    wall = time.perf_counter() - start
    parts = np.split(pred, np.cumsum(lengths)[:-1])
    est = [np.concatenate([[p[0]], p]) for p in parts]
    return Row(
        dataset,
        f"hmmlearn GaussianHMM (K={n_true} given)",
        seed,
        1,
        int(hmm.monitor_.iter),
        1,
        wall,
        float("nan"),
        hamming_distance(labels, est),
        normalized_mutual_info(labels, est),
        len(np.unique(pred)),
        n_true,
    )


def print_table(rows: list[Row]) -> None:
    header = (
        f"{'dataset':<10} {'method':<44} {'seed':>4} {'N':>3} {'iters':>5} {'wall s':>8} "
        f"{'sw/s/core':>9} {'Hamming':>8} {'NMI':>6} {'skills':>6} {'true':>4}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r.dataset:<10} {r.method:<44} {r.seed:>4} {r.chains:>3} {r.iters:>5} "
            f"{r.wall_s:>8.2f} {r.sweeps_per_s_per_core:>9.1f} {r.hamming:>8.3f} "
            f"{r.nmi:>6.3f} {r.n_skills:>6} {r.n_true:>4}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--chains", type=int, default=10)
    parser.add_argument("--iters", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--seeds", type=int, default=1, help="BP-AR-HMM seeds 0..n-1")
    parser.add_argument("--baseline-seeds", type=int, default=5, help="hmmlearn seeds")
    parser.add_argument("--dataset", choices=("mocap6", "synthetic", "both"), default="both")
    parser.add_argument("--preset", choices=("default", "paper"), default="default")
    parser.add_argument("--model", default="{}", help="BPARHMM settings (JSON)")
    parser.add_argument("--first-seed", type=int, default=0, help="BP-AR-HMM seeds start here")
    args = parser.parse_args(argv)

    datasets = ["mocap6", "synthetic"] if args.dataset == "both" else [args.dataset]
    rows: list[Row] = []
    for name in datasets:
        if name == "mocap6" and not (MOCAP6 / "demos").is_dir():
            print(f"skipping mocap6: {MOCAP6} not found", file=sys.stderr)
            continue
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            demos, labels = load_mocap6() if name == "mocap6" else load_synthetic(seed)
            rows.append(run_bparhmm(name, demos, labels, seed, args))
            print(f"done: {rows[-1]}", file=sys.stderr, flush=True)
        demos, labels = load_mocap6() if name == "mocap6" else load_synthetic(0)
        for seed in range(args.baseline_seeds):
            rows.append(run_hmmlearn(name, demos, labels, seed))
    print_table(rows)
    RESULTS.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = RESULTS / f"bench_segment-{stamp}.json"
    out.write_text(
        json.dumps(
            {
                "args": vars(args),
                "environment": environment(
                    ("demoskill", "numpy", "scipy", "numba", "hmmlearn", "scikit-learn")
                ),
                "rows": [asdict(r) for r in rows],
            },
            indent=1,
        )
    )
    print(f"results written to {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

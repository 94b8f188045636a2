"""mocap6 as ``demoskill segment`` segments it, scored with the segments' durations.

    python benchmarks/mocap6_durations.py [--seeds 0 1 2 3 4] [--chains 10] [--iters 1000]
        [--jobs 2] [--model '{"min_duration": 10}']

The six recordings (10 Hz) go through what ``demoskill segment DIR`` runs: the preprocessing
decided from the data (``preprocess_auto``: smoothed with the 0.5 s window) and ``BPARHMM()``
with ``--model``'s settings (JSON; ``{"min_duration": 1}`` is the model without a minimum
duration). Per seed: the Hamming distance to the human labels (one-to-one matching over all
six), the skills, the segments per minute, the share of segments shorter than 1 s, the share
of those within 1 s of a labelled boundary, the best chain's ``kappa`` and the wall time. The
human labels' own segments per minute and shortest segment are printed first.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MOCAP6 = ROOT.parent / "shared" / "data" / "mocap6"


def _durations(labels: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(
        [np.diff(np.r_[0, np.flatnonzero(np.diff(lab)) + 1, lab.size]) for lab in labels]
    )


def _near_boundaries(est: list[np.ndarray], truth: list[np.ndarray], rows: int) -> float:
    """Share of the estimated segments shorter than ``rows`` that start or end within
    ``rows`` of a labelled boundary."""
    near = []
    for lab, true in zip(est, truth, strict=True):
        bounds = np.flatnonzero(np.diff(true)) + 1
        cuts = np.r_[0, np.flatnonzero(np.diff(lab)) + 1, lab.size]
        for a, b in itertools.pairwise(cuts):
            if b - a < rows:
                gap = np.min(np.abs(np.r_[bounds, -(10**9)][:, None] - np.array([a, b])))
                near.append(gap <= rows)
    return float(np.mean(near)) if near else float("nan")


def main(argv: list[str] | None = None) -> int:
    from demoskill.io import load_demonstrations
    from demoskill.preprocess import preprocess_auto
    from demoskill.segment import BPARHMM
    from demoskill.segment.metrics import hamming_distance

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--chains", type=int, default=10)
    parser.add_argument("--iters", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--model", default="{}", help="BPARHMM settings, JSON")
    args = parser.parse_args(argv)
    names = (MOCAP6 / "labels" / "sequence-order.txt").read_text().split()
    demos = preprocess_auto(
        load_demonstrations([str(MOCAP6 / "demos" / f"{n}.dat") for n in names])
    )
    truth = [np.loadtxt(MOCAP6 / "labels" / f"{n}.dat").astype(int) for n in names]
    minutes = sum(t.size for t in truth) / 10.0 / 60.0
    true_durations = _durations(truth)
    print(f"mocap6, settings {args.model}; human labels: {true_durations.size / minutes:.1f} "
          f"segments per minute, shortest {true_durations.min() / 10:.1f} s")  # fmt: skip
    print("| seed | Hamming | skills | segments / min | < 1 s | of those near a boundary | "
          "kappa | wall (s) |\n|---|---|---|---|---|---|---|---|")  # fmt: skip
    for seed in args.seeds:
        began = time.perf_counter()
        model = BPARHMM(n_chains=args.chains, n_iter=args.iters, random_state=seed,
                        n_jobs=args.jobs, **json.loads(args.model))  # fmt: skip
        est = [d.labels for d in model.fit(demos).segmentation_.demos]
        wall = time.perf_counter() - began
        durations = _durations(est)
        kappa = model.chains_[model.best_chain_].state.kappa
        skills = np.unique(np.concatenate(est)).size
        near = _near_boundaries(est, truth, 10)
        cells = [f"{hamming_distance(truth, est):.3f}", str(skills),
                 f"{durations.size / minutes:.1f}", f"{np.mean(durations < 10):.0%}",
                 f"{near:.0%}", f"{kappa:.0f}", f"{wall:.0f}"]  # fmt: skip
        print(f"| {seed} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

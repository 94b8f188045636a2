"""Cost of segmenting one new demonstration against skill libraries of growing size.

    python benchmarks/bench_library.py [--sizes 10 50 200] [--iters 50] [--length 300] [--seed 0]

For each size K a synthetic library is built from :func:`demoskill.segment.synthetic.
sample_bparhmm` (K distinct skills; K/5 library demonstrations of 750 steps, each using 5
skills, labelled with the true skills), then one new demonstration using 3 library skills is
segmented with the library's known skills (one chain). Printed: the median wall
time per sweep (after a warm-up chain, so numba compilation is excluded), its ratio to the
smallest library, the ratio of the sizes, and the share of the new demonstration's rows
labelled with their true library skill. The
cost per sweep should grow at most linearly in K (the library enters only through its K
sufficient statistics). The skills' frequencies are spread over a fixed band, so with 200 skills
neighbours are hard to tell apart and the recognised share drops; the benchmark is about time.
The table is preceded by the environment record (commit, Python, CPUs, load, versions) that
also goes, with the rows, to ``benchmarks/results/`` (ignored by git). Timings on a shared
machine are noisy.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from _common import environment, environment_lines
from demoskill.demo import Demonstration
from demoskill.library import SkillLibrary
from demoskill.preprocess import DifferenceNormalizer
from demoskill.segment.estimator import BPARHMM
from demoskill.segment.result import Segmentation
from demoskill.segment.sampler import run_chain
from demoskill.segment.synthetic import sample_bparhmm

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
SKILLS_PER_DEMO = 5
#: Library demonstrations have this many steps per skill they use (on average).
LIBRARY_STEPS_PER_SKILL = 150
CHANNELS = ("a", "b")


def synthetic_library(n_skills: int, length: int, seed: int):
    """A library of ``n_skills`` skills, one new demonstration using 3 of them, and the
    library id of each of its rows."""
    n_lib = max(1, n_skills // SKILLS_PER_DEMO)
    own = np.zeros((n_lib + 1, n_skills), dtype=bool)
    for i in range(n_lib):
        own[i, (SKILLS_PER_DEMO * i + np.arange(SKILLS_PER_DEMO)) % n_skills] = True
    own[n_lib, :3] = True
    lengths = [LIBRARY_STEPS_PER_SKILL * SKILLS_PER_DEMO] * n_lib + [length]
    arrays, labels, _ = sample_bparhmm(n_lib + 1, lengths, len(CHANNELS), n_skills, own, seed=seed)
    demos = [
        Demonstration(0.1 * np.arange(len(a)), a, CHANNELS, name=f"d{i}")
        for i, a in enumerate(arrays)
    ]
    library = SkillLibrary(CHANNELS, 1, DifferenceNormalizer().fit(demos[:n_lib]))
    names = [d.name for d in demos[:n_lib]]
    seg = Segmentation.from_labels(labels[:n_lib], names)
    mapping = library.add_task("synthetic", demos[:n_lib], seg)  # true skill -> library id
    return library, demos[n_lib], np.array([mapping[int(k)] for k in labels[n_lib]])


def time_per_sweep(library, demo, iters: int, seed: int) -> tuple[float, Segmentation]:
    """Median seconds per sweep of a second chain, and the first (warm-up) segmentation."""
    known = library.known_skills()
    model = BPARHMM(n_chains=1, n_iter=iters, random_state=seed, known_skills=known)
    seg = model.fit_predict([demo])  # warm-up too
    stamps: list[float] = []
    began = time.perf_counter()
    run_chain(model.data_, model.settings_, seed + 1, iters,
              callback=lambda _i, _s: stamps.append(time.perf_counter()))  # fmt: skip
    per_sweep = float(np.median(np.diff([began, *stamps])))
    return per_sweep, seg


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 50, 200])
    parser.add_argument("--iters", type=int, default=50)
    parser.add_argument("--length", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    record = environment(("demoskill", "numpy", "scipy", "numba"))
    print("\n".join(environment_lines(record)))
    rows = []
    print(f"{'skills':>6} {'s/sweep':>9} {'ratio':>7} {'K ratio':>8} {'recognised':>10}")
    for K in args.sizes:
        library, demo, true = synthetic_library(K, args.length, args.seed)
        per_sweep, seg = time_per_sweep(library, demo, args.iters, args.seed)
        known = {int(k): v for k, v in seg.settings["known_skills"].items()}
        ids = np.array([known.get(int(label), -1) for label in seg.demos[0].labels])
        recognised = float(np.mean(ids == true))
        base = rows[0]["s_per_sweep"] if rows else per_sweep
        rows.append({"skills": K, "s_per_sweep": per_sweep, "ratio": per_sweep / base,
                     "size_ratio": K / args.sizes[0], "recognised_rows": recognised})  # fmt: skip
        r = rows[-1]
        print(f"{K:>6} {per_sweep:>9.4f} {r['ratio']:>7.2f} {r['size_ratio']:>8.1f} "
              f"{recognised:>10.0%}")  # fmt: skip
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / f"bench_library-{time.strftime('%Y%m%d-%H%M%S')}.json"
    info = {"args": vars(args), "environment": record, "rows": rows}
    out.write_text(json.dumps(info, indent=1) + "\n")
    print(f"written {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()

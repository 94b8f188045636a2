"""Does the segmentation change with the recording rate or a channel's units? (issue 17, item 4)

    python benchmarks/rate_invariance.py --dataset pickplace|mocap6 [--chains 10] [--iters 1000]
        [--seeds 0 1] [--jobs 2] [--preset default|paper]

The same demonstrations at 10, 30 and 100 Hz and with one channel rescaled go through the
preprocessing decided from the data and the default BP-AR-HMM; every segmentation is carried
to the times of the 10 Hz version and compared with the 10 Hz one of the first seed (Hamming
distance after one-to-one label matching). The sampler's own spread is the distance of the
10 Hz segmentations of the other seeds to it (the variants run with the first seed only). Also
printed: skills, segments per minute, the share of segments shorter than 1 s and, on mocap6,
the Hamming distance to the human labels (on the 10 Hz rows).

- ``pickplace``: the scripted demonstrator's physics recordings in 5 random arrangements (the
  5th the 1st at 1.5x speed, ``PickPlace.random_demonstration_configurations``), the end
  effector's pose at the 100 Hz control rate as the simulator records it; 30 and 10 Hz are
  the same recordings sampled at those rates; the ``mm`` variant has the positions and the
  scene in millimetres (the units of a position block).
- ``mocap6``: the 10 Hz recordings as given; 30 and 100 Hz interpolated from them (PCHIP, a
  smooth stand-in for a faster recording); the ``mm`` variant has channel 0 times 1000.

Preprocessing is :func:`demoskill.learn`'s (``preprocess="auto"``,
:func:`demoskill.preprocess.preprocess_auto`): each recording above 15 Hz resampled to 10 Hz,
and every one smoothed (0.5 s Savitzky-Golay);
``equalize_speed="auto"``; every other setting the default (``--preset paper`` for Fox's).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MOCAP6 = ROOT.parent / "shared" / "data" / "mocap6"


def _sample_at(demo, rate: float):
    from demoskill.preprocess import resample

    return resample(demo, rate)


def pickplace_variants(seed: int = 1000) -> dict[str, list]:
    """Raw 100 Hz Cartesian recordings in random arrangements and their variants."""
    from demoskill.demo import ObjectPose, Scene
    from demoskill.sim.pickplace import PickPlace

    task = PickPlace()
    configs = task.random_demonstration_configurations(seed)
    raw = [task.demonstration(task.record_demonstration(c)) for c in configs]
    out = {"100 Hz": raw, "30 Hz": [_sample_at(d, 30.0) for d in raw]}
    out["10 Hz"] = [_sample_at(d, 10.0) for d in raw]
    mm = []
    for d in raw:
        values = np.array(d.values)
        cols = d.channel_index(("x", "y", "z"))
        values[:, cols] *= 1000.0
        scene = Scene(
            {n: ObjectPose(1000.0 * p.position, p.orientation) for n, p in d.scene.objects.items()}
        )
        mm.append(d.replace(values=values, scene=scene))
    out["100 Hz, x y z in mm"] = mm
    return out


def mocap6_variants() -> dict[str, list]:
    from scipy.interpolate import PchipInterpolator

    from demoskill.io import load_demonstrations

    names = (MOCAP6 / "labels" / "sequence-order.txt").read_text().split()
    given = load_demonstrations([str(MOCAP6 / "demos" / f"{n}.dat") for n in names])
    out = {"10 Hz": list(given)}
    for rate in (30.0, 100.0):
        faster = []
        for d in given:
            times = np.arange(0.0, d.times[-1] + 1e-9, 1.0 / rate)
            values = PchipInterpolator(d.times, d.values, axis=0)(times)
            faster.append(d.replace(times=times, values=values, metadata={**d.metadata}))
        out[f"{rate:g} Hz"] = faster
    scaled = []
    for d in given:
        values = np.array(d.values)
        values[:, 0] *= 1000.0
        scaled.append(d.replace(values=values))
    out["10 Hz, channel 0 x 1000"] = scaled
    return out


def preprocess(demos: list) -> list:
    """What :func:`demoskill.learn` does with ``preprocess="auto"``."""
    from demoskill.preprocess import preprocess_auto

    return preprocess_auto(demos)


def _on_times(labels: list[np.ndarray], demos: list, reference: list) -> np.ndarray:
    out = []
    for lab, d, ref in zip(labels, demos, reference, strict=True):
        idx = np.clip(np.searchsorted(d.times, ref.times), 0, len(d.times) - 1)
        out.append(np.asarray(lab)[idx])
    return out


def main() -> None:
    from demoskill.segment.estimator import BPARHMM
    from demoskill.segment.metrics import hamming_distance

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", choices=("pickplace", "mocap6"), required=True)
    parser.add_argument("--chains", type=int, default=10)
    parser.add_argument("--iters", type=int, default=1000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--preset", choices=("default", "paper"), default="default")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--model", default="{}", help="JSON BPARHMM settings")
    args = parser.parse_args()
    import json

    variants = pickplace_variants() if args.dataset == "pickplace" else mocap6_variants()
    options = {"equalize_speed": "auto", **json.loads(args.model)}
    make = BPARHMM.paper if args.preset == "paper" else BPARHMM
    ready = {name: preprocess(demos) for name, demos in variants.items()}
    reference_name = "10 Hz"
    truth = None
    if args.dataset == "mocap6":
        names = (MOCAP6 / "labels" / "sequence-order.txt").read_text().split()
        truth = [np.loadtxt(MOCAP6 / "labels" / f"{n}.dat", dtype=np.int64) for n in names]
    print(f"dataset {args.dataset}, {args.preset}, {args.chains} x {args.iters}, {options}")
    print("| input | seed | rate segmented (Hz) | skills | segments / min | segments < 1 s | "
          "Hamming to 10 Hz, first seed | Hamming to the labels |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|", flush=True)
    # the first seed on every input, then the other seeds at 10 Hz: the sampler's own spread
    runs = [(name, args.seeds[0]) for name in ready]
    runs += [(reference_name, seed) for seed in args.seeds[1:]]
    reference = None
    for name, seed in runs:
        demos = ready[name]
        seg = make(
            n_chains=args.chains, n_iter=args.iters, random_state=seed, n_jobs=args.jobs,
            **options,
        ).fit_predict(demos)  # fmt: skip
        if reference is None:
            reference = (seg, demos)
        labels = _on_times(seg.labels, demos, reference[1])
        distance = hamming_distance(reference[0].labels, labels)
        minutes = sum(d.duration for d in demos) / 60.0
        lengths = [
            (d.times[min(s.end, d.n_steps - 1)] - d.times[s.start])
            for i, d in enumerate(demos)
            for s in seg.segments(i)
        ]
        short = np.mean(np.array(lengths) < 1.0)
        to_truth = "-" if truth is None else f"{hamming_distance(truth, labels):.3f}"
        print(
            f"| {name} | {seed} | {np.median([d.rate for d in demos]):.3g} | {seg.n_skills} | "
            f"{len(lengths) / minutes:.1f} | {short:.0%} | {distance:.3f} | {to_truth} |",
            flush=True,
        )


if __name__ == "__main__":
    main()

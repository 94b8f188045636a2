"""Is Experiment 1's fast demonstration a time-scaled copy of its twin at speed 1?

    python benchmarks/fast_twin.py [--demos any|fixed] [--seeds 0 1 2] [--jobs 2]

Experiment 1's 5th demonstration is its 1st, in the same configuration, at 1.5x speed
(:meth:`demoskill.sim.pickplace.PickPlace.demonstration_configurations`). For each seed this
records the pair exactly as ``demoskill experiment pick-place --demos D --seed S`` does, maps
the fast one's clock onto the slow one's (``t -> speed t``, exact: the demonstrator's phases
are its durations divided by the speed) and prints, over all of the slow one's rows and then
over its phases, the largest difference between the two: position (mm), orientation (degrees,
the angle of the relative rotation), gripper (command units), and each channel group in the
units the segmenter sees (``DifferenceNormalizer``, fitted on the pair; an AR skill's noise is
measured in them). A pure time scaling would give zeros; what is left is the arm's tracking of
the demonstrator (its servos lag more at 1.5x), which tells a speed-invariant skill model what
it would still have to absorb (docs/segmentation.md, "Demonstrations in any arrangement").
"""

from __future__ import annotations

import argparse

import numpy as np

from _common import environment


def twin_differences(seed: int, demos: str, jobs: int) -> dict:
    """Largest differences between the fast demonstration and its twin, per channel group."""
    from demoskill.demo import POSITION_CHANNELS
    from demoskill.experiments.pickplace import PickPlaceExperiment
    from demoskill.experiments.runner import demonstrate
    from demoskill.experiments.scoring import phase_index_of_rows, true_phases
    from demoskill.preprocess import DifferenceNormalizer, preprocess_auto
    from demoskill.rotations import quaternion_conjugate, quaternion_multiply
    from demoskill.segment.mniw import ar_residual_covariance

    experiment = PickPlaceExperiment(
        "unused", seed=seed, chains=1, iters=1, jobs=jobs, progress=False, video=False,
        demos=demos,
    )  # fmt: skip
    task = experiment.sim_task()
    configs = experiment.demonstration_configurations(task, experiment.seed_streams())
    fast = next(c for c in configs if c.speed != 1.0)
    slow = next(c for c in configs if c.speed == 1.0 and c.placements == fast.placements)
    recorded, _ = demonstrate(task, [slow, fast], jobs)
    speed = fast.speed / slow.speed
    a, b, t = _on_one_clock(*recorded, speed)
    pos = recorded[0].channel_index(POSITION_CHANNELS)
    quat = recorded[0].channel_index(("qx", "qy", "qz", "qw"))
    grip = recorded[0].channel_index(("gripper",))
    relative = quaternion_multiply(quaternion_conjugate(a[:, quat]), b[:, quat])
    # what the segmenter sees: the pair preprocessed as learn does, in normalised units
    seen = preprocess_auto(recorded)
    normalizer = DifferenceNormalizer("lever").fit(seen)
    na, nb, tn = _on_one_clock(*seen, speed)
    na, nb = normalizer.transform(na), normalizer.transform(nb)
    per_row = {
        "position_mm": 1000 * np.linalg.norm(a[:, pos] - b[:, pos], axis=1),
        "orientation_deg": _angle_deg(relative),
        "gripper": np.abs(a[:, grip] - b[:, grip]).max(axis=1),
    }
    per_seen_row = {
        "position_normalised": np.linalg.norm(na[:, pos] - nb[:, pos], axis=1),
        "orientation_normalised": np.linalg.norm(na[:, quat] - nb[:, quat], axis=1),
    }
    one = recorded[0]
    phases = true_phases(one)
    rows, seen_rows = (phase_index_of_rows(times, phases) for times in (t, tn))
    by_phase = {}
    for j, (name, _, _) in enumerate(phases):
        by_phase[name] = {key: float(v[rows == j].max()) for key, v in per_row.items()} | {
            key: float(v[seen_rows == j].max()) for key, v in per_seen_row.items()
        }
    # the scale of an AR skill's noise: one AR(r) fit to the whole slow twin (docs'
    # residual scale R), per row, the norm over the position and the orientation channels
    slow_seen = normalizer.transform(seen[0].values)
    residual = {
        order: {
            group: float(
                np.sqrt(np.trace(ar_residual_covariance([slow_seen], order)[np.ix_(c, c)]))
            )
            for group, c in (("position", pos), ("orientation", quat))
        }
        for order in (1, 2)
    }
    start = np.broadcast_to(one.values[0, quat], (one.n_steps, 4))
    return {
        "all": {key: float(v.max()) for key, v in (per_row | per_seen_row).items()},
        "phases": by_phase,
        "residual": residual,
        "orientation_range_deg": float(
            _angle_deg(quaternion_multiply(quaternion_conjugate(start), one.values[:, quat])).max()
        ),
    }


def _on_one_clock(slow, fast, speed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``slow``'s rows, ``fast``'s values at the same instants of the task (its clock times
    ``speed``, PCHIP) and those times, where both are defined."""
    from scipy.interpolate import PchipInterpolator

    t = slow.times - slow.times[0]
    fast_on_slow_clock = PchipInterpolator((fast.times - fast.times[0]) * speed, fast.values)
    inside = t <= (fast.times[-1] - fast.times[0]) * speed
    return slow.values[inside], fast_on_slow_clock(t[inside]), t[inside]


def _angle_deg(relative: np.ndarray) -> np.ndarray:
    """Rotation angle (degrees) of unit quaternions ``(..., 4)``, x y z w."""
    return np.degrees(2 * np.arccos(np.clip(np.abs(relative[..., -1]), 0.0, 1.0)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demos", choices=("any", "fixed"), default="any")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    env = environment(("numpy", "mujoco"))
    print(f"commit {env['commit'][:10]}, --demos {args.demos}")
    print("| seed | phase | position (mm) | orientation (deg) | gripper | position, normalised "
          "| orientation, normalised |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for seed in args.seeds:
        r = twin_differences(seed, args.demos, args.jobs)
        for name, d in [("all rows", r["all"]), *r["phases"].items()]:
            print(
                f"| {seed} | {name} | {d['position_mm']:.1f} | {d['orientation_deg']:.2f} | "
                f"{d['gripper']:.3f} | {d['position_normalised']:.2f} | "
                f"{d['orientation_normalised']:.2f} |"
            )
        print(f"| {seed} | (the slow twin's own orientation range) | | "
              f"{r['orientation_range_deg']:.2f} | | | |")  # fmt: skip
        for order, res in r["residual"].items():
            print(f"| {seed} | (AR({order}) residual of the whole slow twin, per row) | | | | "
                  f"{res['position']:.3f} | {res['orientation']:.3f} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()

"""Experiment 1 of Niekum et al. (2012): pick and place, learned from 5 demonstrations.

The protocol (paper section V-A, in the MuJoCo scene of :mod:`demoskill.sim`):

1. *Demonstrate*: the scripted demonstrator performs the task in the 5 demonstration
   configurations (the 5th repeats the 1st at a higher speed); each recording becomes an 8-D
   demonstration (x y z qx qy qz qw gripper, 10 Hz, smoothed).
2. *Segment*: the BP-AR-HMM (10 chains x 1000 sweeps, the chain with the highest collapsed log
   posterior), the demonstrations first resampled to one speed (``equalize_speed``)
   or, as an oracle ablation, the demonstrator's true phases (``segmentation="truth"``).
3. *Score* the segmentation against the true phases, which the learner never sees: per
   demonstration, whether every true task boundary has an estimated boundary within
   :data:`BOUNDARY_TOLERANCE_S`; per phase, whether it carries the same skill in every
   demonstration.
4. *Frames*: :func:`demoskill.frames.detect_frames`; each frame is compared with the frame the
   segment's true phase acts in (reach and grasp: the red block; place: the green block;
   returns: the robot).
5. *Replay* in the 5 fixed novel scenes and ``n_random`` random ones: task replay
   (:func:`demoskill.replay.replay`), inverse kinematics and splines
   (:func:`demoskill.robot.trajectory.plan_to_joint_trajectory`), execution with physics and the
   success check (:func:`demoskill.sim.pickplace.execute`). Scenes run in ``jobs`` worker
   processes; each is deterministic, so the results do not depend on ``jobs``.
6. *Report*: ``results.json``, ``report.md`` and the figures (Figure 3: the segmentation;
   Figure 4: the start and the state after each executed DMP in every fixed novel scene;
   the configurations seen from above).
"""

from __future__ import annotations

import json
import os
import platform
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demoskill import __version__
from demoskill._atomic import write_text_atomic
from demoskill._random import spawn_seeds
from demoskill.demo import Demonstration
from demoskill.exceptions import SimulationError
from demoskill.experiments.pickplace_report import write_figures, write_report
from demoskill.experiments.pickplace_scoring import (
    BOUNDARY_TOLERANCE_S,
    ORACLE_STEPS,
    PHASE_FRAMES,
    TASK_STEPS,
    frame_report,
    phase_skills,
    score_boundaries,
    task_boundaries,
    true_phases,
    truth_segmentation,
)
from demoskill.experiments.pickplace_trials import CONTROL_RATE, run_trial, run_trials, worker_pool
from demoskill.experiments.report import StageTimer, load_average
from demoskill.frames import detect_frames, frames_for_replay
from demoskill.segment.result import Segmentation, merge_short_segments

__all__ = [
    "BOUNDARY_TOLERANCE_S",
    "CONTROL_RATE",
    "EXPERIMENT",
    "ORACLE_STEPS",
    "PHASE_FRAMES",
    "SEGMENTATIONS",
    "TASK_STEPS",
    "demonstrate",
    "run_pick_place",
    "run_trial",
    "run_trials",
    "truth_segmentation",
]

EXPERIMENT = "pick-place"
SEGMENTATIONS = ("bparhmm", "truth")


# -- the experiment ---------------------------------------------------------------------------
def _segment(
    demos: Sequence[Demonstration],
    method: str,
    chains: int,
    iters: int,
    seed: np.random.SeedSequence,
    jobs: int,
    progress: bool,
) -> Segmentation:
    if method == "truth":
        return truth_segmentation(demos)
    from demoskill.segment.estimator import BPARHMM

    # the 5th demonstration repeats the 1st 1.5 times faster: compare them at one speed
    model = BPARHMM(
        n_chains=chains,
        n_iter=iters,
        random_state=seed,
        n_jobs=jobs,
        progress=progress,
        equalize_speed=True,
    )
    seg = model.fit_predict(demos)
    # one-row segments are boundary artefacts and cannot carry a DMP (counted in the settings)
    return merge_short_segments(seg)


def _check_settings(n_random: int, chains: int, iters: int, jobs: int, segmentation: str) -> None:
    if segmentation not in SEGMENTATIONS:
        raise SimulationError(
            f"segmentation must be one of {', '.join(SEGMENTATIONS)}; got {segmentation!r}"
        )
    for name, value, low in (
        ("n_random", n_random, 0),
        ("chains", chains, 1),
        ("iters", iters, 1),
        ("jobs", jobs, 1),
    ):
        if not isinstance(value, int | np.integer) or value < low:
            raise SimulationError(f"{name} must be an integer >= {low}; got {value!r}")


def run_pick_place(
    out_dir: str | os.PathLike[str],
    n_random: int = 100,
    seed: int = 0,
    chains: int = 10,
    iters: int = 1000,
    jobs: int | None = None,
    segmentation: str = "bparhmm",
    progress: bool = True,
) -> dict[str, Any]:
    """Run Experiment 1 end to end and write its results to ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Created if needed; receives ``results.json``, ``report.md``, ``segmentation.json``,
        ``frames.json``, ``configurations.json``, the demonstrations (``demos/*.npz``) and the
        PNG figures.
    n_random : int
        Random novel scenes besides the 5 fixed ones (default 100), drawn by
        :func:`demoskill.sim.pickplace.random_configurations`.
    seed : int
        Seeds the sampler's chains and the random scenes (independent streams).
    chains, iters : int
        BP-AR-HMM chains and sweeps per chain (the paper: 10 x 1000); the best chain is kept.
    jobs : int, optional
        Worker processes for the chains and the scene executions; default ``os.cpu_count()``.
        The results do not depend on it.
    segmentation : {"bparhmm", "truth"}
        ``"truth"`` replaces the sampler by the demonstrator's true task steps (an oracle
        ablation, reported as such).
    progress : bool
        Stage lines on standard error (and progress bars on a terminal).

    Returns
    -------
    dict
        The content of ``results.json``.
    """
    if jobs is None:
        jobs = os.cpu_count() or 1
    _check_settings(n_random, chains, iters, jobs, segmentation)
    from demoskill.sim.pickplace import (
        demonstration_configurations,
        novel_configurations,
        random_configurations,
    )

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    timer = StageTimer(verbose=progress)
    load_start = load_average()
    bars = progress and sys.stderr.isatty()
    seg_seed, scene_seed = spawn_seeds(seed, 2)
    settings = {
        "n_random": n_random,
        "seed": seed,
        "chains": chains,
        "iters": iters,
        "jobs": jobs,
        "segmentation": segmentation,
    }

    demo_configs = demonstration_configurations()
    with timer.stage("demonstrate", f"({len(demo_configs)} scripted demonstrations)"):
        demos = demonstrate(demo_configs, jobs)
    detail = "(truth: oracle)" if segmentation == "truth" else f"({chains} chains x {iters} sweeps)"
    with timer.stage("segment", detail):
        seg = _segment(demos, segmentation, chains, iters, seg_seed, jobs, bars)
    with timer.stage("score and frames"):
        frames = detect_frames(seg, demos)
        scores = _score(demos, seg, frames)
        replay_frames = frames_for_replay(frames)
        scores["replay_absorbed_segments"] = sum(
            len(a.segments) - len(b.segments)
            for a, b in zip(frames.demos, replay_frames.demos, strict=True)
        )

    scenes = {
        "demonstrations": demo_configs,
        "fixed novel": novel_configurations(),
        "random novel": random_configurations(n_random, seed=scene_seed),
    }
    configs = [*scenes["fixed novel"], *scenes["random novel"]]
    with timer.stage("replay and execute", f"({len(configs)} scenes, {jobs} jobs)"):
        trials = _run_with_progress(demos, seg, replay_frames, configs, jobs, bars)
    novel, random_trials = (
        trials[: len(scenes["fixed novel"])],
        trials[len(scenes["fixed novel"]) :],
    )

    with timer.stage("figures"):
        top_view = {k: [c.scene() for c in v] for k, v in scenes.items()}
        figures = write_figures(out, demos, seg, top_view, novel)

    results = {
        **_header(settings, demos, demo_configs, seg),
        **scores,
        **_trial_summary(novel, random_trials),
        "figures": {k: v.name for k, v in figures.items()},
        **_run_info(timer, load_start),
    }
    _save_inputs(out, demos, seg, frames, [*demo_configs, *configs])
    write_text_atomic(out / "results.json", json.dumps(results, indent=1) + "\n")
    write_report(out, results, figures, timer)
    rate = results["random_success_rate"]
    timer.say(
        f"done: fixed novel {results['success_rate']:.0%}, random "
        f"{'n/a' if rate is None else f'{rate:.0%}'} of {n_random}, "
        f"{results['wall_time_s']:.0f} s; see {out / 'report.md'}"
    )
    return results


def demonstrate(configs: Sequence[Any], jobs: int = 1) -> list[Demonstration]:
    """The scripted demonstrator's 8-D demonstrations in ``configs``, in ``jobs`` processes.

    Each run is deterministic (same physics, same commands), so the result is the same for any
    ``jobs``.
    """
    from demoskill.sim.pickplace import scripted_demonstration

    if jobs <= 1 or len(configs) <= 1:
        return [scripted_demonstration(c) for c in configs]
    with worker_pool(min(jobs, len(configs))) as pool:
        return list(pool.map(scripted_demonstration, configs))


def _score(demos: Sequence[Demonstration], seg: Segmentation, frames: Any) -> dict[str, Any]:
    """The segmentation and frames scored against the true phases (results.json entries)."""
    boundaries = [
        score_boundaries(
            seg.demos[i].labels,
            d.times,
            task_boundaries(true_phases(d)),
            phase_ends=[end for _, _, end in true_phases(d)[:-1]],
        )
        for i, d in enumerate(demos)
    ]
    sharing = phase_skills(seg, demos)
    records = frame_report(seg, frames, demos)
    needs = [r for r in records if r["needs_frame"]]
    assigned = [r for r in needs if r["frame"] is not None]
    return {
        "boundaries_within_1s": [b["all_recovered"] for b in boundaries],
        "demos_with_boundaries_within_1s": int(sum(b["all_recovered"] for b in boundaries)),
        "boundaries": [{"demo": d.name, **b} for d, b in zip(demos, boundaries, strict=True)],
        "phase_skills": sharing,
        "repeated_phases_share_skills": bool(all(v["shared"] for v in sharing.values())),
        "phases_with_a_shared_skill": int(sum(v["shared"] for v in sharing.values())),
        "frames": records,
        "frames_assigned": bool(all(r["frame"] is not None for r in needs)),
        "frames_missing": int(sum(r["frame"] is None for r in needs)),
        "frames_meaningful": bool(all(r["meaningful"] for r in assigned)),
        "frames_wrong": int(sum(not r["meaningful"] for r in assigned)),
    }


def _header(
    settings: dict[str, Any],
    demos: Sequence[Demonstration],
    configs: Sequence[Any],
    seg: Segmentation,
) -> dict[str, Any]:
    method = settings["segmentation"]
    return {
        "experiment": EXPERIMENT,
        "segmentation_method": "truth (oracle ablation: the demonstrator's true task steps)"
        if method == "truth"
        else method,
        "settings": settings,
        "command": "demoskill experiment pick-place "
        + " ".join(f"--{k.replace('n_random', 'random')} {v}" for k, v in settings.items()),
        "demos": [
            {
                "name": d.name,
                "red": list(c.red),
                "green": list(c.green),
                "speed": c.speed,
                "n_steps": d.n_steps,
                "duration_s": round(d.duration, 3),
            }
            for d, c in zip(demos, configs, strict=True)
        ],
        "skills": list(seg.skills),
        "segments_per_demo": [len(seg.segments(i)) for i in range(len(demos))],
        "segments": [
            [
                {
                    **s.to_dict(),
                    "start_s": round(float(d.times[s.start]), 3),
                    "end_s": round(float(d.times[s.end - 1]), 3),
                }
                for s in seg.segments(i)
            ]
            for i, d in enumerate(demos)
        ],
        "best_chain": int(seg.best_chain),
        "chains": [
            {
                "seed": c.seed,
                "log_likelihood": c.log_likelihood,
                "log_posterior": c.log_posterior,
                "n_skills": c.n_skills,
            }
            for c in seg.chains
        ],
    }


def _trial_summary(novel: list[dict[str, Any]], random_trials: list[dict[str, Any]]) -> dict:
    def public(trial: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in trial.items() if k not in ("states", "images")}

    n_ok = int(sum(t["success"] for t in random_trials))
    return {
        "novel": [public(t) for t in novel],
        "success_rate": float(np.mean([t["success"] for t in novel])) if novel else None,
        "random_trials": len(random_trials),
        "random_successes": n_ok,
        "random_success_rate": n_ok / len(random_trials) if random_trials else None,
        "random": [public(t) for t in random_trials],
    }


def _run_info(timer: StageTimer, load_start: Any) -> dict[str, Any]:
    return {
        "timings_s": timer.to_dict(),
        "wall_time_s": round(timer.total, 2),
        "machine": {
            "cpus": os.cpu_count(),
            "load_average_start": load_start,
            "load_average_end": load_average(),
            "python": platform.python_version(),
            "demoskill": __version__,
        },
    }


def _save_inputs(
    out: Path,
    demos: Sequence[Demonstration],
    seg: Segmentation,
    frames: Any,
    configs: Sequence[Any],
) -> None:
    """What the run learned from, so it can be inspected or redone by hand: the demonstrations
    (``demos/*.npz``, with scenes and true phases), segmentation, frames and configurations."""
    from demoskill.io import save_demonstration
    from demoskill.sim.pickplace import save_configurations

    (out / "demos").mkdir(parents=True, exist_ok=True)
    for demo in demos:
        save_demonstration(demo, out / "demos" / f"{demo.name}.npz")
    seg.save(out / "segmentation.json")
    frames.save(out / "frames.json")
    save_configurations(configs, out / "configurations.json")


def _run_with_progress(demos, seg, frames, configs, jobs, bars) -> list[dict[str, Any]]:
    from tqdm import tqdm

    with tqdm(
        total=len(configs), desc="scenes", unit="scene", disable=not bars, leave=False
    ) as bar:

        def done(result: dict[str, Any]) -> None:
            bar.update(1)
            bar.set_postfix_str(f"{result['scene']}: {'ok' if result['success'] else 'FAIL'}")

        return run_trials(demos, seg, frames, configs, jobs, on_done=done)

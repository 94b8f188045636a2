"""Experiment 3 of Niekum et al. (2012): the whiteboard survey, in the MuJoCo simulation.

The protocol (paper section V-C, in the scene of :mod:`demoskill.sim.whiteboard`):

1. *Demonstrate*: the scripted demonstrator reaches for the marker, grasps and lifts it, moves
   to the "robot" checkbox and draws an X, twice in each of three configurations; a seventh
   demonstration picks the marker up and lifts it over the robot's head. Each recording becomes
   an 8-D demonstration (x y z qx qy qz qw gripper, 10 Hz, smoothed) whose scene holds the
   fiducials (``holder``, ``box_male``, ``box_female``, ``box_robot``).
2. *Segment* all seven with the BP-AR-HMM (``chains`` x ``iters``, best chain). Segments of a
   single row (which no DMP can be fitted to) join the segment before them.
3. *Frames*: :func:`demoskill.frames.detect_frames` over the fiducial frames and the robot frame.
4. *Replay* in the three fixed novel configurations and ``n_random`` random ones: task replay,
   inverse kinematics and splines, execution with physics; success means an X (two crossing
   strokes) inside the "robot" box and no ink anywhere else
   (:func:`demoskill.sim.whiteboard.check_drawing`).
5. *Robustness* (the paper: "unique in 50 out of 50 trial segmentations"): ``robust_runs``
   independent segmentations (each the best of :data:`ROBUST_CHAINS` chains of ``iters``
   sweeps, their own seeds); a run passes when the over-head lift carries a skill found in no
   other demonstration while the over-head demonstration's reach and grasp/lift carry skills
   shared with the main task. Every chain is also scored on its own.
6. *Report*: ``results.json``, ``report.md``, Figure 6 (the segmentations), Figure 7 (the replay
   in a novel configuration, one render per executed segment captioned with its frame) and the
   ink on the board for every trial.
"""

from __future__ import annotations

import concurrent.futures
import json
import os
import platform
import sys
import time
import warnings
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demoskill import __version__
from demoskill._atomic import write_text_atomic
from demoskill._random import spawn_seeds
from demoskill.demo import Demonstration
from demoskill.exceptions import DemoskillError, SimulationError
from demoskill.experiments.report import MarkdownReport, StageTimer, load_average
from demoskill.frames import FrameAssignment, detect_frames
from demoskill.segment.result import Segmentation, merge_short_segments

EXPERIMENT = "whiteboard"
#: Rate of the joint commands sent to the simulator, Hz.
CONTROL_RATE = 100.0
#: Default number of robustness segmentations.
ROBUST_RUNS = 20
#: Chains per robustness segmentation (the best kept, as in the method).
ROBUST_CHAINS = 2


# -- demonstrations ---------------------------------------------------------------------------
def demonstrate(configs: Sequence[Any], jobs: int = 1) -> list[Demonstration]:
    """The scripted demonstrations in ``configs``, in ``jobs`` processes (same result for any)."""
    from demoskill.sim.whiteboard import scripted_demonstration

    if jobs <= 1 or len(configs) <= 1:
        return [scripted_demonstration(c) for c in configs]
    with concurrent.futures.ProcessPoolExecutor(max_workers=min(jobs, len(configs))) as pool:
        return list(pool.map(scripted_demonstration, configs))


# -- segmentation -----------------------------------------------------------------------------
def _step_rows(demo: Demonstration, step: str) -> np.ndarray:
    """Row indices of ``demo`` inside its true task step ``step`` (from the metadata)."""
    for entry in demo.metadata.get("task_steps", []):
        if entry["name"] == step:
            return np.flatnonzero((demo.times >= entry["start"]) & (demo.times < entry["end"]))
    return np.array([], dtype=int)


def _majority(labels: np.ndarray) -> int | None:
    return int(Counter(labels.tolist()).most_common(1)[0][0]) if labels.size else None


def overhead_check(segmentation: Segmentation, demos: Sequence[Demonstration]) -> dict[str, Any]:
    """Does the over-head lift get a skill of its own while the other skills are recognised?

    The over-head demonstration is the one whose metadata task is ``whiteboard-overhead``. Its
    over-head step's majority skill must occur in no other demonstration (``unique``); the
    majority skills of its reach and grasp/lift steps must each be the majority skill of the
    same step in at least one main-task demonstration (``recognised``). Scoring only: the true
    steps come from the metadata the learner never sees.
    """
    over = [i for i, d in enumerate(demos) if d.metadata.get("task") == "whiteboard-overhead"]
    if len(over) != 1:
        raise SimulationError(f"expected one over-head demonstration; found {len(over)}")
    j = over[0]
    labels = segmentation.demos[j].labels
    skill = _majority(labels[_step_rows(demos[j], "overhead")])
    others = set()
    for i in range(len(demos)):
        if i != j:
            others.update(np.unique(segmentation.demos[i].labels).tolist())
    recognised = {}
    for step in ("reach", "grasp_lift"):
        mine = _majority(labels[_step_rows(demos[j], step)])
        theirs = {
            _majority(segmentation.demos[i].labels[_step_rows(demos[i], step)])
            for i in range(len(demos))
            if i != j
        }
        recognised[step] = bool(mine in theirs)
    unique = skill is not None and skill not in others
    return {
        "overhead_skill": skill,
        "unique": bool(unique),
        "recognised": recognised,
        "passed": bool(unique and all(recognised.values())),
    }


def robustness(
    demos: Sequence[Demonstration],
    runs: int = ROBUST_RUNS,
    iters: int = 1000,
    seed: Any = None,
    jobs: int = 1,
    progress: bool = False,
    chains_per_run: int = ROBUST_CHAINS,
) -> list[dict[str, Any]]:
    """The paper's robustness check: ``runs`` independent segmentations, each scored by
    :func:`overhead_check`.

    Each segmentation is the method itself at a smaller size: ``chains_per_run`` chains of
    ``iters`` sweeps (independent seeds), the one with the highest collapsed log posterior
    kept. Every chain is also scored on its own (``"chains_passed"``): a chain that has not
    mixed within ``iters`` sweeps is what the best-of rule exists for.
    """
    from demoskill.segment.estimator import BPARHMM

    n_chains = runs * chains_per_run
    estimator = BPARHMM(
        n_chains=n_chains, n_iter=iters, random_state=seed, n_jobs=jobs, progress=progress
    ).fit(demos)
    segs = [merge_short_segments(estimator.segmentation(chain=c)) for c in range(n_chains)]
    checks = [overhead_check(seg, demos) for seg in segs]
    scores = estimator.final_log_posteriors_
    results = []
    for run in range(runs):
        group = list(range(run * chains_per_run, (run + 1) * chains_per_run))
        best = max(group, key=lambda c: scores[c])
        results.append(
            {
                "run": run,
                "chain": best,
                "n_skills": len(segs[best].skills),
                **checks[best],
                "chains_passed": [bool(checks[c]["passed"]) for c in group],
                "chain_log_posteriors": [float(scores[c]) for c in group],
            }
        )
    return results


def shared_skill_frames(frames: FrameAssignment) -> dict[int, list[str]]:
    """Skills whose segments were given more than one frame: ``{skill: sorted frames}``.

    These are the skills the frames tell apart (the paper: reaching and drawing get one skill
    but two skill/frame combinations).
    """
    seen: dict[int, set[str]] = {}
    for demo in frames.demos:
        for seg in demo.segments:
            if seg.frame is not None:
                seen.setdefault(seg.skill, set()).add(seg.frame)
    return {k: sorted(v) for k, v in sorted(seen.items()) if len(v) > 1}


def _step_of_segment(demo: Demonstration, start: int, end: int) -> str:
    """The true task step covering most rows of a segment (scoring only)."""
    counts = Counter()
    for entry in demo.metadata.get("task_steps", []):
        rows = _step_rows(demo, entry["name"])
        counts[entry["name"]] = int(np.sum((rows >= start) & (rows < end)))
    return counts.most_common(1)[0][0] if counts else "?"


# -- trials -----------------------------------------------------------------------------------
_WORKER_TASK: dict[str, Any] = {}


def _payload(demos, segmentation, frames) -> dict[str, Any]:
    return {
        "demos": list(demos),
        "segmentation": segmentation.to_dict(),
        "frames": frames.to_dict(),
    }


def _init_worker(payload: Mapping[str, Any]) -> None:
    _WORKER_TASK["task"] = (
        list(payload["demos"]),
        Segmentation.from_dict(payload["segmentation"]),
        FrameAssignment.from_dict(payload["frames"]),
    )


def run_trial(task: tuple, config: Any, keep_states: bool = False) -> dict[str, Any]:
    """Replay the learned task in ``config``, execute it with physics and check the drawing.

    Returns a record: ``scene``, ``success``, ``reason``, ``demo_used``, ``frames`` and
    ``skills`` of the replayed segments, ``ink`` (list of ``[t, u, v]``), per-stage seconds and,
    with ``keep_states``, ``"states"``: the simulator ``qpos`` at the start and at the end of
    every executed segment.
    """
    from demoskill.dmp import PoseDMP
    from demoskill.replay import replay
    from demoskill.robot.panda import PandaKinematics
    from demoskill.robot.trajectory import plan_to_joint_trajectory
    from demoskill.sim.whiteboard import execute

    demos, segmentation, frames = task
    record: dict[str, Any] = {"scene": config.name, "config": config.to_dict(), "success": False}
    stage, began = "replay", time.perf_counter()
    try:
        plan = replay(demos, segmentation, frames, config.scene(), dmp_factory=PoseDMP)
        record.update(
            demo_used=plan.demo_name, frames=list(plan.frames), skills=list(plan.segment_skills)
        )
        record["replay_s"] = round(time.perf_counter() - began, 3)
        stage, began = "inverse kinematics", time.perf_counter()
        trajectory = plan_to_joint_trajectory(plan, PandaKinematics(), rate=CONTROL_RATE)
        record["ik_s"] = round(time.perf_counter() - began, 3)
        stage, began = "execution", time.perf_counter()
        execution = execute(trajectory, config)
        record["execute_s"] = round(time.perf_counter() - began, 3)
    except DemoskillError as exc:
        record["reason"] = f"{stage} failed: {exc}"
        record["ink"] = []
        return record
    record["success"] = bool(execution.success)
    record["reason"] = execution.check.reason
    record["check"] = execution.check.to_dict()
    record["ink"] = np.round(execution.ink, 5).tolist()
    if keep_states:
        samples = [0]
        for k in range(plan.n_segments):
            t = plan.times[plan.segment_end(k)] - plan.times[0]
            samples.append(int(np.argmin(np.abs(execution.times - t))))
        record["states"] = [execution.qpos(k).tolist() for k in samples]
    return record


def _trial_in_worker(args: tuple[Any, bool]) -> dict[str, Any]:
    config, keep = args
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        record = run_trial(_WORKER_TASK["task"], config, keep_states=keep)
    record["warnings"] = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
    return record


def run_trials(
    demos: Sequence[Demonstration],
    segmentation: Segmentation,
    frames: FrameAssignment,
    configs: Sequence[Any],
    jobs: int = 1,
    keep_states: Callable[[Any], bool] = lambda c: c.name.startswith("novel"),
) -> list[dict[str, Any]]:
    """:func:`run_trial` for every configuration in ``jobs`` processes, results in order."""
    payload = _payload(demos, segmentation, frames)
    work = [(c, bool(keep_states(c))) for c in configs]
    if jobs <= 1 or len(configs) <= 1:
        _init_worker(payload)
        return [_trial_in_worker(w) for w in work]
    with concurrent.futures.ProcessPoolExecutor(
        max_workers=min(jobs, len(configs)), initializer=_init_worker, initargs=(payload,)
    ) as pool:
        return list(pool.map(_trial_in_worker, work, chunksize=1))


# -- the experiment ---------------------------------------------------------------------------
def _check_settings(**values: int) -> None:
    for name, value in values.items():
        low = 0 if name == "n_random" else 1
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
            raise SimulationError(f"{name} must be an integer >= {low}; got {value!r}")


def run_whiteboard(
    out_dir: str | os.PathLike[str],
    n_random: int = 30,
    seed: int = 0,
    chains: int = 10,
    iters: int = 1000,
    jobs: int | None = None,
    progress: bool = True,
    robust_runs: int = ROBUST_RUNS,
) -> dict[str, Any]:
    """Run Experiment 3 end to end and write its results to ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Created if needed; receives ``results.json``, ``report.md``, ``segmentation.json``,
        ``frames.json``, ``configurations.json``, ``demos/*.npz`` and the PNG figures.
    n_random : int
        Random novel configurations besides the 3 fixed ones (default 30), drawn by
        :func:`demoskill.sim.whiteboard.random_configurations`.
    seed : int
        Seeds the sampler, the robustness runs and the random configurations (independent
        streams).
    chains, iters : int
        BP-AR-HMM chains and sweeps per chain for the segmentation that is replayed (the paper:
        10 x 1000); the robustness runs use ``iters`` sweeps each.
    jobs : int, optional
        Worker processes (default ``os.cpu_count()``); the results do not depend on it.
    progress : bool
        Stage lines on standard error (progress bars on a terminal).
    robust_runs : int
        Independent segmentations of the robustness check (default 20).

    Returns
    -------
    dict
        The content of ``results.json``: at least ``"novel"``, ``"success_rate"``,
        ``"random_success_rate"``, ``"overhead_unique_rate"``, ``"wall_time_s"``.
    """
    if jobs is None:
        jobs = os.cpu_count() or 1
    _check_settings(
        n_random=n_random, chains=chains, iters=iters, jobs=jobs, robust_runs=robust_runs
    )
    from demoskill.segment.estimator import BPARHMM
    from demoskill.sim.whiteboard import (
        demonstration_configurations,
        novel_configurations,
        random_configurations,
        save_configurations,
    )

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    timer = StageTimer(verbose=progress)
    load_start = load_average()
    bars = progress and sys.stderr.isatty()
    seg_seed, robust_seed, scene_seed = spawn_seeds(seed, 3)
    settings = {
        "n_random": n_random,
        "seed": seed,
        "chains": chains,
        "iters": iters,
        "jobs": jobs,
        "robust_runs": robust_runs,
    }
    demo_configs = demonstration_configurations()
    with timer.stage("demonstrate", f"({len(demo_configs)} scripted demonstrations)"):
        demos = demonstrate(demo_configs, jobs)
    with timer.stage("segment", f"({chains} chains x {iters} sweeps)"):
        raw = BPARHMM(
            n_chains=chains, n_iter=iters, random_state=seg_seed, n_jobs=jobs, progress=bars
        ).fit_predict(demos)
        seg = merge_short_segments(raw)
    with timer.stage("frames"):
        frames = detect_frames(seg, demos)
    novel, randoms = novel_configurations(), random_configurations(n_random, seed=scene_seed)
    with timer.stage("replay and execute", f"({len(novel) + n_random} scenes, {jobs} jobs)"):
        trials = run_trials(demos, seg, frames, [*novel, *randoms], jobs)
    detail = f"({robust_runs} segmentations x {ROBUST_CHAINS} chains x {iters} sweeps)"
    with timer.stage("robustness", detail):
        robust = robustness(demos, robust_runs, iters, robust_seed, jobs, bars)
    novel_trials, random_trials = trials[: len(novel)], trials[len(novel) :]
    results = _results(settings, demos, seg, frames, novel_trials, random_trials, robust)
    with timer.stage("figures"):
        figures = _figures(out, demos, seg, novel, novel_trials, randoms, random_trials)
    results["figures"] = {k: v.name for k, v in figures.items()}
    results.update(_run_info(timer, load_start))
    _save_inputs(out, demos, seg, frames)
    save_configurations([*demo_configs, *novel, *randoms], out / "configurations.json")
    write_text_atomic(out / "results.json", json.dumps(results, indent=1) + "\n")
    _write_report(out, results, figures, timer)
    timer.say(
        f"done: fixed novel {results['novel_successes']}/{len(novel)}, random "
        f"{results['random_successes']}/{n_random}, over-head unique "
        f"{results['overhead_unique_runs']}/{robust_runs}, {results['wall_time_s']:.0f} s"
    )
    return results


def _public(trial: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in trial.items() if k not in ("states", "ink")}


def _results(settings, demos, seg, frames, novel, randoms, robust) -> dict[str, Any]:
    n_ok = int(sum(t["success"] for t in randoms))
    shared = shared_skill_frames(frames)
    segments = []
    for i, demo in enumerate(demos):
        rows = []
        for s in frames.demos[i].segments:
            rows.append(
                {
                    "start": s.start,
                    "end": s.end,
                    "skill": s.skill,
                    "frame": s.frame,
                    "true_step": _step_of_segment(demo, s.start, s.end),
                }
            )
        segments.append({"demo": demo.name, "segments": rows})
    unique = int(sum(r["passed"] for r in robust))
    chains_ok = int(sum(sum(r["chains_passed"]) for r in robust))
    n_chains = int(sum(len(r["chains_passed"]) for r in robust))
    return {
        "experiment": EXPERIMENT,
        "settings": settings,
        "command": "demoskill experiment whiteboard "
        + " ".join(
            f"--{k.replace('n_random', 'random').replace('_', '-')} {v}"
            for k, v in settings.items()
        ),
        "demos": [
            {"name": d.name, "n_steps": d.n_steps, "duration_s": round(d.duration, 3)}
            for d in demos
        ],
        "skills": list(seg.skills),
        "segments": segments,
        "merged_short_segments": seg.settings.get("merged_short_segments", 0),
        "overhead": overhead_check(seg, demos),
        "skills_split_by_frames": {str(k): v for k, v in shared.items()},
        "novel": [_public(t) for t in novel],
        "novel_successes": int(sum(t["success"] for t in novel)),
        "success_rate": float(np.mean([t["success"] for t in novel])) if novel else None,
        "random_trials": len(randoms),
        "random_successes": n_ok,
        "random_success_rate": n_ok / len(randoms) if randoms else None,
        "random": [_public(t) for t in randoms],
        "robustness": robust,
        "overhead_unique_runs": unique,
        "overhead_unique_rate": unique / len(robust) if robust else None,
        "overhead_unique_chains": chains_ok,
        "overhead_unique_chain_rate": chains_ok / n_chains if n_chains else None,
    }


def _figures(out, demos, seg, novel, novel_trials, randoms, random_trials) -> dict[str, Path]:
    from demoskill.viz.scene import plot_snapshots, replay_captions
    from demoskill.viz.segmentation import plot_segmentation
    from demoskill.viz.whiteboard import plot_ink_grid, render_whiteboard_states

    figures = {"figure6": out / "figure6_segmentation.png"}
    plot_segmentation(demos, seg, figures["figure6"], channels=["x", "y", "z", "gripper"])
    shown = next((k for k, t in enumerate(novel_trials) if "states" in t), None)
    if shown is not None:
        trial = novel_trials[shown]
        images = render_whiteboard_states(novel[shown], [np.array(s) for s in trial["states"]])
        captions = replay_captions(trial["frames"], trial["skills"])
        figures["figure7"] = out / "figure7_replay.png"
        plot_snapshots(
            images,
            captions,
            figures["figure7"],
            title=f"replay in {novel[shown].name}",
            columns=min(6, len(images)),
        )

    def panels(configs, trials):
        return [
            (np.array(t["ink"]).reshape(-1, 3), c, f"{c.name}: {'ok' if t['success'] else 'FAIL'}")
            for c, t in zip(configs, trials, strict=True)
        ]

    figures["ink_novel"] = out / "ink_novel.png"
    plot_ink_grid(panels(novel, novel_trials), figures["ink_novel"], columns=3)
    if randoms:
        figures["ink_random"] = out / "ink_random.png"
        plot_ink_grid(panels(randoms, random_trials), figures["ink_random"], columns=6)
    return figures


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


def _save_inputs(out: Path, demos, seg, frames) -> None:
    from demoskill.io import save_demonstration

    (out / "demos").mkdir(parents=True, exist_ok=True)
    for demo in demos:
        save_demonstration(demo, out / "demos" / f"{demo.name}.npz")
    seg.save(out / "segmentation.json")
    frames.save(out / "frames.json")


# -- the report -------------------------------------------------------------------------------
def _write_report(out: Path, results: Mapping[str, Any], figures, timer: StageTimer) -> Path:
    report = MarkdownReport("Experiment 3: the whiteboard survey (simulated)", out)
    s = results["settings"]
    report.paragraph(
        "Niekum et al. (2012), section V-C, reproduced in MuJoCo with the Franka Panda: pick a "
        'marker out of its holder and draw an X in the checkbox labelled "robot" on a tilted '
        'whiteboard, leaving "male" and "female" alone. Each checkbox has a fiducial one inch '
        "to its left, the holder one on its front; the board, the boxes and the holder move "
        "between configurations. Six demonstrations (two in each of three configurations) and "
        "one that lifts the marker over the robot's head; the learner sees only the 8-D "
        "end-effector trajectories and the fiducial poses at the start."
    )
    report.code(results["command"], "sh")
    report.heading("Results")
    report.table(
        ["check", "result", "required"],
        [
            [
                "fixed novel configurations",
                f"{results['novel_successes']} / {len(results['novel'])}",
                "3 / 3",
            ],
            [
                "random novel configurations",
                f"{results['random_successes']} / {results['random_trials']}",
                ">= 90 %",
            ],
            [
                "over-head lift unique (and other skills recognised)",
                f"{results['overhead_unique_runs']} / {s['robust_runs']}",
                ">= 19 / 20",
            ],
            ["wall time (s)", results["wall_time_s"], ""],
        ],
    )
    report.heading("Segmentation (Figure 6)")
    if "figure6" in figures:
        report.figure(
            figures["figure6"], "Figure 6: BP-AR-HMM segmentation of the 7 demonstrations"
        )
    rows = []
    for demo in results["segments"]:
        rows.append(
            [
                demo["demo"],
                " ".join(f"{r['skill']}:{r['frame'] or '-'}" for r in demo["segments"]),
            ]
        )
    report.paragraph(
        "Segments per demonstration as skill:frame, in order (``-`` = no frame). "
        f"{results['merged_short_segments']} one-row segments were joined to the segment before "
        "them (a DMP needs two rows)."
    )
    report.table(["demo", "segments (skill:frame)"], rows)
    shared = results["skills_split_by_frames"]
    if shared:
        items = [f"skill {k}: frames {', '.join(v)}" for k, v in shared.items()]
        report.paragraph(
            "The sampler gave segments acting in different frames one skill; the frames tell "
            "them apart, as the paper observed for reaching and drawing:"
        )
        report.bullets(items)
    else:
        report.paragraph(
            "In this run no skill was shared between segments in different frames (reaching "
            "and drawing got skills of their own), so the frames had nothing to disambiguate."
        )
    over = results["overhead"]
    report.paragraph(
        f"Over-head lift in the replayed segmentation: skill {over['overhead_skill']}, unique: "
        f"{over['unique']}, reach and grasp/lift recognised: {over['recognised']}."
    )
    report.heading("Robustness of the over-head skill")
    runs = results["robustness"]
    n_chains = sum(len(r["chains_passed"]) for r in runs)
    per_run = len(runs[0]["chains_passed"]) if runs else ROBUST_CHAINS
    report.paragraph(
        f"{s['robust_runs']} independent segmentations, each the method at a smaller size: "
        f"{per_run} chains of {s['iters']} sweeps with their own seeds, the one with the "
        "highest collapsed log posterior kept. A run passes when the majority skill of the "
        "over-head lift occurs in no other demonstration and the over-head demonstration's "
        "reach and grasp/lift carry the skills of the same steps in the main task. Scored on "
        f"their own, {results['overhead_unique_chains']} of {n_chains} chains pass; the runs "
        "table shows which chain each run kept."
    )
    report.table(
        [
            "run",
            "chain kept",
            "skills",
            "over-head skill",
            "unique",
            "reach recognised",
            "grasp/lift recognised",
            "chains passing",
        ],
        [
            [
                r["run"],
                r["chain"],
                r["n_skills"],
                r["overhead_skill"],
                r["unique"],
                r["recognised"]["reach"],
                r["recognised"]["grasp_lift"],
                f"{sum(r['chains_passed'])} / {len(r['chains_passed'])}",
            ]
            for r in results["robustness"]
        ],
    )
    report.heading("Replay (Figure 7)")
    if "figure7" in figures:
        report.figure(
            figures["figure7"],
            "Figure 7: the replay in a novel configuration; each "
            "panel is the state after one executed DMP, with the frame it used",
        )
    report.table(
        ["scene", "success", "reason", "demo used"],
        [[t["scene"], t["success"], t["reason"], t.get("demo_used", "")] for t in results["novel"]],
    )
    report.figure(figures["ink_novel"], "Ink on the board in the fixed novel configurations")
    if "ink_random" in figures:
        failures = [t for t in results["random"] if not t["success"]]
        if failures:
            report.table(["scene", "reason"], [[t["scene"], t["reason"]] for t in failures])
        report.figure(figures["ink_random"], "Ink on the board in the random configurations")
    report.timings(timer, "The machine is shared; times are upper bounds.")
    return report.write()

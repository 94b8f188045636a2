"""Experiment 3 of Niekum et al. (2012): the whiteboard survey, in the MuJoCo simulation.

The protocol (paper section V-C, in the simulated task :class:`demoskill.sim.whiteboard.
Whiteboard`):

1. *Demonstrate*: the scripted demonstrator reaches for the marker, grasps and lifts it, moves
   to the "robot" checkbox and draws an X, twice in each of three configurations; a seventh
   demonstration picks the marker up and lifts it over the robot's head. Recorded raw at
   100 Hz; each scene holds the fiducials (``holder``, ``box_male``, ``box_female``,
   ``box_robot``).
2. *Learn* through :func:`demoskill.learn` (``chains`` x ``iters``, best chain).
3. *Replay* through ``task.plan(scene)`` in the three fixed novel configurations and
   ``n_random`` random ones, with physics; success means an X (two crossing strokes) inside the
   "robot" box and no ink anywhere else (:func:`demoskill.sim.drawing.check_x`).
4. *Robustness* (the paper: "unique in 50 out of 50 trial segmentations"): ``robust_runs``
   independent learns (each the best of :data:`ROBUST_CHAINS` chains of ``iters`` sweeps, its
   own seed); a run passes when the over-head lift carries a skill found in no other
   demonstration while the over-head demonstration's reach and grasp/lift carry skills shared
   with the main task (:func:`overhead_check`).
5. *Report*: ``results.json``, ``report.md``, Figure 6 (the segmentations), Figure 7 (the replay
   in a novel configuration), the ink on the board for every trial, and two videos.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from demoskill._random import spawn_seeds
from demoskill.demo import Demonstration
from demoskill.exceptions import SimulationError
from demoskill.experiments.protocol import TaskExperiment
from demoskill.experiments.report import MarkdownReport, StageTimer, fraction, segmenter_row
from demoskill.experiments.runner import ExperimentRun, make_segmenter
from demoskill.frames import FrameAssignment
from demoskill.segment.result import Segmentation

#: Default number of robustness segmentations.
ROBUST_RUNS = 20
#: Chains per robustness segmentation (the best kept, as in the method).
ROBUST_CHAINS = 2


# -- scoring ----------------------------------------------------------------------------------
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


def robustness(
    demos: Sequence[Demonstration],
    runs: int,
    iters: int,
    seed: Any,
    jobs: int,
    bars: bool,
    segmenter: Any = None,
) -> list[dict[str, Any]]:
    """The paper's robustness check: ``runs`` independent learns, each the best of
    :data:`ROBUST_CHAINS` chains of ``iters`` sweeps with its own seed (and ``segmenter``'s
    settings, default ``BPARHMM()``'s), scored by :func:`overhead_check`."""
    import demoskill

    results = []
    for run, run_seed in enumerate(spawn_seeds(seed, runs)):
        learned = demoskill.learn(demos, chains=ROBUST_CHAINS, iters=iters, seed=run_seed,
                                  jobs=jobs, progress=bars, segmenter=segmenter)  # fmt: skip
        check = overhead_check(learned.segmentation, learned.demos)
        results.append({"run": run, "n_skills": len(learned.segmentation.skills), **check})
    return results


# -- the experiment ---------------------------------------------------------------------------
@dataclass
class WhiteboardExperiment(TaskExperiment):
    """Experiment 3 (:class:`~demoskill.experiments.protocol.TaskExperiment`), with
    ``robust_runs`` independent learns for the robustness check."""

    n_random: int = 30
    robust_runs: int = ROBUST_RUNS
    name: ClassVar[str] = "whiteboard"
    streams: ClassVar[tuple[str, ...]] = ("learn", "robustness", "scenes")
    figure_scenes: ClassVar[int | None] = 1
    extra_settings: ClassVar[tuple[str, ...]] = ("robust_runs",)

    def extra(self, run: ExperimentRun, demos: list, learned: Any, seeds: dict) -> dict:
        """The segments with their true steps, the over-head check, the robustness runs."""
        detail = f"({self.robust_runs} learns x {ROBUST_CHAINS} chains x {self.iters} sweeps)"
        with run.stage("robustness", detail):
            robust = robustness(demos, self.robust_runs, self.iters, seeds["robustness"],
                                self.jobs, run.bars, make_segmenter(self.segmenter))  # fmt: skip
        seg, frames, demos = learned.segmentation, learned.frames, learned.demos
        segments = [
            {"demo": demo.name, "segments": [
                {"start": s.start, "end": s.end, "skill": s.skill, "frame": s.frame,
                 "true_step": _step_of_segment(demo, s.start, s.end)}
                for s in frames.demos[i].segments]}
            for i, demo in enumerate(demos)
        ]  # fmt: skip
        unique = int(sum(r["passed"] for r in robust))
        return {
            "segments": segments,
            "merged_short_segments": seg.settings.get("merged_short_segments", 0),
            "overhead": overhead_check(seg, demos),
            "skills_split_by_frames": {str(k): v for k, v in shared_skill_frames(frames).items()},
            "robustness": robust,
            "overhead_unique_runs": unique,
            "overhead_unique_rate": unique / len(robust),
        }

    def figures(self, run: ExperimentRun, learned: Any, groups: dict, trials: list) -> dict:
        """Figure 6 (the segmentation), Figure 7 (the replay in the first novel configuration)
        and the ink on the board of every trial."""
        from demoskill.viz.scene import plot_snapshots, replay_captions
        from demoskill.viz.segmentation import plot_segmentation
        from demoskill.viz.whiteboard import plot_ink_grid

        out, figures = run.out, {"figure6": "figure6_segmentation.png"}
        plot_segmentation(learned.demos, learned.segmentation, out / figures["figure6"],
                          channels=["x", "y", "z", "gripper"])  # fmt: skip
        shown = trials[0]
        if "images" in shown:  # the replay reached execution
            figures["figure7"] = "figure7_replay.png"
            plot_snapshots(shown["images"], replay_captions(shown["frames"], shown["skills"]),
                           out / figures["figure7"], title=f"replay in {shown['scene']}",
                           columns=min(6, len(shown["images"])))  # fmt: skip
        configs = [*groups["fixed novel"], *groups["random novel"]]
        panels = [(np.array(t["sensed"]).reshape(-1, 3), c,
                   f"{c.name}: {'ok' if t['success'] else 'FAIL'}")
                  for c, t in zip(configs, trials, strict=True)]  # fmt: skip
        n = len(groups["fixed novel"])
        for key, part, columns in (("ink_novel", panels[:n], 3), ("ink_random", panels[n:], 6)):
            if part:
                figures[key] = f"{key}.png"
                plot_ink_grid(part, out / figures[key], columns=columns)
        return figures

    @staticmethod
    def write_report(out: Path, results: dict[str, Any], timer: StageTimer) -> Path:
        """``out/report.md`` from ``results`` (the content of ``results.json``)."""
        s, fig, over = results["settings"], results["figures"], results["overhead"]
        report = MarkdownReport("Experiment 3: the whiteboard survey (simulated)", out)
        report.paragraph(
            "Niekum et al. (2012), section V-C, in MuJoCo with the Franka Panda: pick a marker "
            'out of its holder and draw an X in the checkbox labelled "robot" on a tilted '
            'whiteboard, leaving "male" and "female" alone. Each checkbox has a fiducial one inch '
            "to its left, the holder one on its front; board, boxes and holder move between "
            "configurations. Six demonstrations (two in each of three configurations) and one "
            "that lifts the marker over the robot's head, recorded raw at 100 Hz; "
            "`demoskill.learn` sees the end-effector trajectories and the fiducial poses at the "
            "start; `Task.plan` replays."
        )
        report.code(results["command"], "sh")
        report.heading("Results")
        report.table(["check", "result", "required"], [
            ["fixed novel configurations", fraction(results["novel"]), "3 / 3"],
            ["random novel configurations", fraction(results["random"]), ">= 90 %"],
            ["over-head lift unique (other skills recognised)",
             f"{results['overhead_unique_runs']} / {s['robust_runs']}", ">= 19 / 20"],
            [*segmenter_row(results), ""],
            ["wall time (s)", results["wall_time_s"], ""],
        ])  # fmt: skip
        report.video(fig.get("demos_video"), "The 7 demonstrations (2x real time)")
        report.figure(out / fig["figure6"], "Figure 6: the segmentation of the 7 demonstrations")
        report.paragraph(
            "Segments as skill:frame (`-` = no frame), in order; "
            f"{results['merged_short_segments']} one-row segments were joined to a neighbour. "
            "Skills the frames tell apart (one skill, several frames, as the paper's reaching "
            f"and drawing): {results['skills_split_by_frames'] or 'none'}. Over-head lift: skill "
            f"{over['overhead_skill']}, unique {over['unique']}, recognised {over['recognised']}."
        )
        pairs = {"demo": "demo", "segments (skill:frame)": lambda d: " ".join(
            f"{r['skill']}:{r['frame'] or '-'}" for r in d["segments"])}  # fmt: skip
        report.records(results["segments"], pairs)
        report.heading("Robustness of the over-head skill")
        report.paragraph(
            f"{s['robust_runs']} independent learns, each the best of {ROBUST_CHAINS} chains of "
            f"{s['iters']} sweeps with its own seed. A run passes when the over-head lift's "
            "majority skill occurs in no other demonstration and the over-head demonstration's "
            "reach and grasp/lift carry the skills of the same steps in the main task."
        )
        report.records(results["robustness"], {
            "run": "run", "skills": "n_skills", "over-head skill": "overhead_skill",
            "unique": "unique", "reach recognised": lambda r: r["recognised"]["reach"],
            "grasp/lift recognised": lambda r: r["recognised"]["grasp_lift"], "passed": "passed",
        })  # fmt: skip
        report.heading("Replay (Figure 7)")
        report.video(fig.get("replay_video"), "The replay in novel1, real time")
        if "figure7" in fig:
            report.figure(out / fig["figure7"], "Figure 7: the state after each executed DMP")
        failures = [t for t in results["random"]["records"] if not t["success"]]
        report.records(results["novel"]["records"] + failures,
                       {"scene": "scene", "success": "success", "reason": "reason",
                        "demo used": "demo_used"})  # fmt: skip
        for key in (k for k in ("ink_novel", "ink_random") if k in fig):
            report.figure(out / fig[key], f"Ink on the board ({key[4:]} configurations)")
        report.timings(timer, "The machine is shared; times are upper bounds.")
        return report.write()


def run_whiteboard(out_dir: Any, **settings: Any) -> dict[str, Any]:
    """Run Experiment 3 end to end into ``out_dir`` (settings: :class:`WhiteboardExperiment`);
    returns the content of ``results.json``."""
    return WhiteboardExperiment(out_dir, **settings).run()

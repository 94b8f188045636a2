"""Stacking three blocks (red on green, then blue on red), learned from 5 demonstrations in
random arrangements through the same protocol as Experiment 1
(:mod:`demoskill.experiments.protocol`, the task :class:`demoskill.sim.stack.Stack`).

The demonstrations' arrangements are drawn from the task's random distribution with their own
seed stream. An AR skill of positions is a direction of motion, so demonstrations in random
arrangements need not share skills: reaching left and reaching right can be two skills, and a
skill seen in one demonstration only gets no frame. The report measures how much of the task
the five demonstrations share, and which demonstration each novel scene replays.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from demoskill.experiments.protocol import TaskExperiment
from demoskill.experiments.report import MarkdownReport, StageTimer, xy


@dataclass
class StackExperiment(TaskExperiment):
    """The stacking experiment (:class:`~demoskill.experiments.protocol.TaskExperiment`);
    ``seed`` also draws the demonstrations' arrangements."""

    name: ClassVar[str] = "stack"
    streams: ClassVar[tuple[str, ...]] = ("learn", "scenes", "demonstrations")
    figure_scenes: ClassVar[int | None] = 1

    def demonstration_configurations(self, task: Any, seeds: dict[str, Any]) -> list[Any]:
        return task.demonstration_configurations(seeds["demonstrations"])

    @staticmethod
    def write_report(out: Path, results: dict[str, Any], timer: StageTimer) -> Path:
        """``out/report.md`` from ``results`` (the content of ``results.json``)."""
        s, fig, novel = results["settings"], results["figures"], results["novel"]["records"]
        report = MarkdownReport("Stacking three blocks: red on green, then blue on red", out)
        report.paragraph(
            "A simulated Franka Panda learns to stack three blocks from 5 unsegmented "
            "demonstrations in random arrangements (drawn from the distribution of the random "
            "test scenes), recorded raw at 100 Hz. `demoskill.learn` segments them "
            f"({s['chains']} chains x {s['iters']} sweeps), finds each segment's frame and fits "
            f"its DMP; `Task.plan` replays it in 5 fixed and {s['n_random']} random "
            f"arrangements (seed {s['seed']}), executed with physics. Success: red rests on "
            "green and blue on red, inside their footprints, for 1 s after the arm is home. "
            "No code beyond the task (`demoskill/sim/stack.py`) and this experiment "
            "(`demoskill/experiments/stack.py`)."
        )
        report.code(results["command"], "sh")
        report.task_results(results, "arrangements")
        report.paragraph(
            "What limits this: an AR skill of positions is a direction of motion, so "
            "demonstrations in random arrangements share a skill only where their motions point "
            "alike; a skill of one demonstration gets no frame, and only demonstrations with a "
            "frame for every segment (or whose frameless segments can join the next) can be "
            "replayed. The tables show which phases the demonstrations share, and the frames."
        )
        report.video(fig.get("demos_video"), "The 5 demonstrations (2x real time)")
        report.figure(out / fig["configurations"], "Arrangements from above")
        report.figure(out / fig["segmentation"], "Segmentation of the 5 demonstrations")
        report.scoring(results)
        report.heading("Replay")
        report.video(fig.get("replay_video"), f"Replay in {novel[0]['scene']} (real time)")
        if f"figure4_{novel[0]['scene']}" in fig:
            report.figure(out / fig[f"figure4_{novel[0]['scene']}"], "The state after each DMP")
        failures = [t for t in results["random"]["records"] if not t["success"]]
        blocks = ("red_block", "green_block", "blue_block")
        report.records(novel + failures, {"scene": "scene"} | {
            b.split("_")[0]: (lambda t, b=b: xy(t["config"][b])) for b in blocks
        } | {"demo used": "demo_used", "outcome": "reason"})  # fmt: skip
        report.timings(timer, "The machine is shared; times are upper bounds.")
        return report.write()


def run_stack(out_dir: Any, **settings: Any) -> dict[str, Any]:
    """Run the stacking experiment end to end into ``out_dir`` (settings:
    :class:`StackExperiment`); returns the content of ``results.json``."""
    return StackExperiment(out_dir, **settings).run()

"""Experiment 1 of Niekum et al. (2012): pick and place, learned from 5 demonstrations.

The protocol of :mod:`demoskill.experiments.protocol` (paper section V-A) on the simulated task
:class:`demoskill.sim.pickplace.PickPlace`: 5 demonstrations (the 5th repeats the 1st at a
higher speed), learned through :func:`demoskill.learn`, replayed through ``task.plan(scene)``
in 5 fixed novel scenes and ``n_random`` random ones; or, as an oracle ablation
(``segmentation="truth"``), learned with the demonstrator's true steps as the segmentation.
The demonstrations are the task's fixed set (the red block left of the green one,
``demos="fixed"``) or drawn like the random novel scenes from a seed stream of their own
(``demos="any"``). The report holds the paper's Figures 2, 3 and 4.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from demoskill.experiments.protocol import TaskExperiment
from demoskill.experiments.report import MarkdownReport, StageTimer, xy
from demoskill.experiments.runner import check_choice
from demoskill.experiments.scoring import truth_segmentation

SEGMENTATIONS = ("bparhmm", "truth")
#: Demonstration sets (``PickPlaceExperiment(demos=...)``, ``--demos``): the task's fixed
#: configurations, or configurations in any arrangement drawn from the run's seed.
DEMONSTRATION_SETS = ("fixed", "any")
#: The oracle segmentation of the ``truth`` ablation: the task steps split where the hand
#: stops above a block, so that every segment ends at a pose fixed in one frame (above the red
#: block, home, above the green block). Steps with the same name (the returns home) share a
#: skill.
ORACLE_STEPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("reach_red", ("reach_red",)),
    ("pick_red", ("descend_red", "grasp", "lift_red")),
    ("home", ("home_1",)),
    ("reach_green", ("reach_green",)),
    ("place_green", ("descend_green", "release", "lift_green")),
    ("home", ("home_2",)),
)


#: What the report says of each demonstration set.
DEMO_SET_TEXT = {
    "fixed": "Demonstrations: the fixed set (`--demos fixed`), which keeps one arrangement "
    "(red left of green).",
    "any": "Demonstrations: **in any arrangement** (`--demos any`), their first 4 "
    "configurations drawn like the random novel scenes from a seed stream of their own, the "
    "5th the 1st at 1.5x speed.",
}


@dataclass
class PickPlaceExperiment(TaskExperiment):
    """Experiment 1 (:class:`~demoskill.experiments.protocol.TaskExperiment`).

    ``segmentation`` is ``"bparhmm"`` (the sampler) or ``"truth"`` (the oracle ablation).
    ``demos`` is ``"fixed"`` (:meth:`~demoskill.sim.pickplace.PickPlace.
    demonstration_configurations`: the red block always left of the green one) or ``"any"``
    (:meth:`~demoskill.sim.pickplace.PickPlace.random_demonstration_configurations`: drawn
    like the random novel scenes from the ``"demonstrations"`` stream of ``seed``, the 5th
    again the 1st at 1.5x speed; the sampler's and the random novel scenes' streams are the
    same as with ``"fixed"``).
    """

    segmentation: str = "bparhmm"
    demos: str = "fixed"
    name: ClassVar[str] = "pick-place"
    extra_settings: ClassVar[tuple[str, ...]] = ("segmentation", "demos")
    streams: ClassVar[tuple[str, ...]] = ("learn", "scenes", "demonstrations")

    def check(self) -> None:
        super().check()
        check_choice("segmentation", self.segmentation, SEGMENTATIONS)
        check_choice("demos", self.demos, DEMONSTRATION_SETS)

    def demonstration_configurations(self, task: Any, seeds: dict[str, Any]) -> list[Any]:
        if self.demos == "any":
            return task.random_demonstration_configurations(seeds["demonstrations"])
        return task.demonstration_configurations()

    def learn(self, demos: Sequence[Any], seeds: dict[str, Any], bars: bool) -> Any:
        """:func:`demoskill.learn`; for the oracle, with the true steps as the segmentation of
        the rows it segments (the recordings preprocessed as the paper does)."""
        if self.segmentation != "truth":
            return super().learn(demos, seeds, bars)
        import demoskill
        from demoskill.experiments.runner import make_segmenter
        from demoskill.preprocess import preprocess_paper

        oracle = truth_segmentation(preprocess_paper(demos), ORACLE_STEPS)
        return demoskill.learn(demos, segmentation=oracle, name=self.name,
                               segmenter=make_segmenter(self.segmenter))  # fmt: skip

    @staticmethod
    def write_report(out: Path, results: dict[str, Any], timer: StageTimer) -> Path:
        """``out/report.md`` from ``results`` (the content of ``results.json``)."""
        s, fig, novel = results["settings"], results["figures"], results["novel"]["records"]
        report = MarkdownReport("Experiment 1: pick and place (Niekum et al. 2012, V-A)", out)
        how = f"the BP-AR-HMM ({s['chains']} chains x {s['iters']} sweeps, best chain)"
        if s["segmentation"] == "truth":
            how = "**the demonstrator's true steps (oracle ablation: no BP-AR-HMM)**"
        report.paragraph(
            "A simulated Franka Panda learns to put a small red block on a larger green block "
            "from 5 unsegmented demonstrations by a scripted demonstrator (the 5th repeats the "
            f"1st at 1.5x speed), recorded raw at 100 Hz. `demoskill.learn` segments them with "
            f"{how}, finds each segment's frame and fits its DMP; `Task.plan` replays the task "
            f"in 5 fixed novel scenes and {s['n_random']} random ones (seed {s['seed']}), "
            "executed with physics. Success: the red block rests on the green one's top face, "
            f"inside its footprint, for 1 s after the arm is home. {DEMO_SET_TEXT[s['demos']]}"
        )
        report.code(results["command"], "sh")
        report.task_results(results)
        report.video(fig.get("demos_video"), "The 5 demonstrations (2x real time)")
        report.figure(out / fig["configurations"], "Configurations from above (Figure 2)")
        report.heading("Segmentation and frames")
        report.figure(out / fig["segmentation"], "Segmentation of the demonstrations (Figure 3)")
        report.scoring(results)
        report.heading("Replay in novel scenes")
        report.video(fig.get("replay_video"), f"Replay in {novel[0]['scene']} (real time)")
        failures = [t for t in results["random"]["records"] if not t["success"]]
        report.records(novel + failures, {
            "scene": "scene", "red": lambda t: xy(t["config"]["red_block"]),
            "green": lambda t: xy(t["config"]["green_block"]), "demo used": "demo_used",
            "frames": lambda t: ", ".join(map(str, t.get("frames", []))), "outcome": "reason",
        })  # fmt: skip
        for t in novel:  # a trial that failed before it ran (no plan) has no snapshots
            if f"figure4_{t['scene']}" in fig:
                report.figure(out / fig[f"figure4_{t['scene']}"], f"{t['scene']}: after each DMP")
        report.timings(timer, "The machine is shared; times are upper bounds.")
        return report.write()


def run_pick_place(out_dir: Any, **settings: Any) -> dict[str, Any]:
    """Run Experiment 1 end to end into ``out_dir`` (settings: :class:`PickPlaceExperiment`);
    returns the content of ``results.json``."""
    return PickPlaceExperiment(out_dir, **settings).run()

"""The protocol every experiment on a simulated task follows (the paper's Experiments 1 and 3,
and the stacking task).

1. *Demonstrate*: the task's scripted demonstrator in its demonstration configurations,
   recorded raw at 100 Hz (:func:`~demoskill.experiments.runner.demonstrate`).
2. *Learn* through the public path, :func:`demoskill.learn`.
3. *Replay* through ``task.plan(scene)`` in the task's fixed novel configurations and
   ``n_random`` random ones, with inverse kinematics and physics, and the task's success check
   (:func:`~demoskill.experiments.runner.run_trials`).
4. *Score* what was learned against the demonstrator's true phases, which the learner never
   sees (:func:`~demoskill.experiments.scoring.score_task`), plus what the experiment adds.
5. *Report*: ``results.json``, ``report.md``, the figures and two videos (the demonstrations
   side by side, a replay in the first fixed novel configuration).

An experiment is a subclass of :class:`TaskExperiment` naming its task and report and
overriding the steps it does differently.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from demoskill._random import spawn_seeds
from demoskill.experiments.report import StageTimer, fraction
from demoskill.experiments.runner import (
    ExperimentRun,
    check_segmenter,
    check_settings,
    demonstrate,
    make_segmenter,
    run_trials,
    segmenter_name,
    trial_summary,
)
from demoskill.experiments.scoring import score_task
from demoskill.limits import worker_count


@dataclass
class TaskExperiment:
    """Settings of an experiment on a simulated task, and its protocol (:meth:`run`).

    Parameters
    ----------
    out_dir : path
        Receives ``results.json``, ``report.md``, ``configurations.json``, the raw recordings
        (``demos/*.npz``), the learned task (``task/``, :meth:`demoskill.Task.load` reads it),
        the figures and the videos.
    n_random : int
        Random novel configurations besides the fixed ones.
    seed : int
        Seeds the sampler and the random configurations (independent streams).
    chains, iters : int
        BP-AR-HMM chains and sweeps per chain (the paper: 10 x 1000); the best chain is kept.
    jobs : int, optional
        Worker processes; default all CPUs, at most :func:`demoskill.limits.max_jobs`
        (:func:`demoskill.limits.worker_count`, the segmenter's rule). The results do not
        depend on it.
    progress : bool
        Stage lines on standard error (and progress bars on a terminal).
    video : bool
        Render and encode the videos (rendering is slow on a machine without a GPU).
    segmenter : {"default", "paper", "framed", "tabletop"} or BPARHMM
        The segmenter settings :func:`demoskill.learn` uses
        (:func:`~demoskill.experiments.runner.make_segmenter`): ``BPARHMM()``,
        ``BPARHMM.paper()``, ``BPARHMM.framed()`` or ``BPARHMM.tabletop()``.
    """

    out_dir: str | os.PathLike[str]
    n_random: int = 100
    seed: int = 0
    chains: int = 10
    iters: int = 1000
    jobs: int | None = None
    progress: bool = True
    video: bool = True
    segmenter: Any = "default"

    #: The experiment's name (``demoskill experiment NAME``), also its simulated task's
    #: (:func:`demoskill.sim.tasks.get_task`).
    name: ClassVar[str] = ""
    #: Settings of the experiment's own (its fields) in ``results["settings"]``; the whole
    #: numbers of them must be >= 1.
    extra_settings: ClassVar[tuple[str, ...]] = ()
    #: The random streams drawn from ``seed``, in order (a stream keeps its seed whatever
    #: follows it).
    streams: ClassVar[tuple[str, ...]] = ("learn", "scenes")
    #: Fixed novel configurations whose replay gets a Figure 4 (default: all of them).
    figure_scenes: ClassVar[int | None] = None

    # -- what an experiment names and may change ---------------------------------------------
    def sim_task(self) -> Any:
        """The simulated task (:class:`~demoskill.sim.task.SimTask`) of the same name."""
        from demoskill.sim.tasks import get_task

        return get_task(self.name)

    def settings(self) -> dict[str, Any]:
        """What the run was asked (``results["settings"]``, the command in the report)."""
        keys = ("n_random", "seed", "chains", "iters", "jobs", "segmenter", *self.extra_settings)
        return {k: getattr(self, k) for k in keys} | {"segmenter": segmenter_name(self.segmenter)}

    def check(self) -> None:
        """Refuse bad settings before any work."""
        counts = {k: (getattr(self, k), 1) for k in ("chains", "iters")}
        if self.jobs is not None:
            counts["jobs"] = (self.jobs, 1)
        counts |= {k: (v, 1) for k in self.extra_settings if isinstance(v := getattr(self, k), int)}
        check_settings(n_random=(self.n_random, 0), **counts)
        check_segmenter(self.segmenter)

    def seed_streams(self) -> dict[str, Any]:
        """``{stream: SeedSequence}`` for every name of :attr:`streams`, spawned from
        ``seed`` in that order."""
        return dict(zip(self.streams, spawn_seeds(self.seed, len(self.streams)), strict=True))

    def demonstration_configurations(self, task: Any, seeds: dict[str, Any]) -> list[Any]:
        return task.demonstration_configurations()

    def learn(self, demos: Sequence[Any], seeds: dict[str, Any], bars: bool) -> Any:
        """:func:`demoskill.learn` with the run's segmenter and sampler settings, nothing
        else."""
        import demoskill

        return demoskill.learn(demos, chains=self.chains, iters=self.iters, seed=seeds["learn"],
                               jobs=self.jobs, progress=bars, name=self.name,
                               segmenter=make_segmenter(self.segmenter))  # fmt: skip

    def extra(self, run: ExperimentRun, demos: list, learned: Any, seeds: dict) -> dict:
        """Stages of the experiment's own after the replays (``demos``: the raw recordings);
        their results."""
        return {}

    def figures(self, run: ExperimentRun, learned: Any, groups: dict, trials: list) -> dict:
        """Figure 3 (the segmentation), the configurations from above (Figure 2) and a Figure
        4 per trial holding ``"images"``; ``{key: file name}``."""
        from demoskill.sim.scene import TABLE_REGION
        from demoskill.viz.scene import plot_configurations, plot_snapshots, replay_captions
        from demoskill.viz.segmentation import plot_segmentation

        task = self.sim_task()
        figures = {"segmentation": "segmentation.png", "configurations": "configurations.png"}
        plot_segmentation(learned.demos, learned.segmentation, path=run.out / "segmentation.png")
        scenes = {k: [task.scene(c) for c in v] for k, v in groups.items()}
        plot_configurations(scenes, path=run.out / "configurations.png", region=TABLE_REGION)
        for trial in (t for t in trials if "images" in t):
            figures[f"figure4_{trial['scene']}"] = file = f"figure4_{trial['scene']}.png"
            outcome = "success" if trial["success"] else f"failure: {trial['reason']}"
            plot_snapshots(
                trial["images"],
                replay_captions(trial["frames"], trial["skills"]),
                path=run.out / file,
                columns=min(len(trial["images"]), 6),
                title=f"{trial['scene']} (replaying {trial['demo_used']}): {outcome}",
            )
        return figures  # fmt: skip

    @staticmethod
    def write_report(out: Path, results: dict[str, Any], timer: StageTimer) -> Path:
        raise NotImplementedError

    # -- the protocol ------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        """Run the experiment end to end; returns the content of ``results.json``."""
        self.check()
        self.jobs = worker_count(self.jobs)
        run = ExperimentRun(self.name, self.out_dir, self.settings(), self.progress)
        task = self.sim_task()
        seeds = self.seed_streams()
        demo_configs = self.demonstration_configurations(task, seeds)
        with run.stage("demonstrate", f"({len(demo_configs)} scripted demonstrations)"):
            demos, clips = demonstrate(task, demo_configs, self.jobs, video=self.video)
        with run.stage("learn", f"({self.chains} chains x {self.iters} sweeps)"):
            learned = self.learn(demos, seeds, run.bars)
        saved = run.save_learned(learned)  # the workers replay the saved task, as a user would
        novel = task.novel_configurations()
        randoms = task.random_configurations(self.n_random, seeds["scenes"])
        shown = [c.name for c in novel[: self.figure_scenes]]
        with run.stage("replay and execute", f"({len(novel) + len(randoms)} scenes)"):
            trials = run_trials(
                task,
                saved,
                [*novel, *randoms],
                self.jobs,
                figures=shown,
                video=novel[0].name if self.video else None,
                progress=run.bars,
            )
        results = run.header() | learned_summary(learned) | {
            "novel": trial_summary(trials[: len(novel)]),
            "random": trial_summary(trials[len(novel) :]),
        } | self.extra(run, demos, learned, seeds)  # fmt: skip
        with run.stage("figures and videos"):
            groups = {"demonstrations": demo_configs, "fixed novel": novel, "random novel": randoms}
            results["figures"] = self.figures(run, learned, groups, trials)
            if self.video:
                results["figures"] |= run.save_videos(clips, trials[0])
        run.save_demos(demos)
        task.save_configurations([*demo_configs, *novel, *randoms], run.out / "configurations.json")
        run.finish(results, self.write_report)
        run.timer.say(
            f"done: fixed novel {fraction(results['novel'])}, random "
            f"{fraction(results['random'])}, {results['wall_time_s']:.0f} s; see "
            f"{run.out / 'report.md'}"
        )
        return results


def learned_summary(learned: Any) -> dict[str, Any]:
    """What was learned (the demonstrations as segmented, their segments, the chains) and
    how it scores against the true phases."""
    seg = learned.segmentation
    return {
        "demos": [
            {"name": d.name, "config": d.metadata["config"], "duration_s": round(d.duration, 3)}
            for d in learned.demos
        ],
        "skills": list(seg.skills),
        "segments_per_demo": [len(seg.segments(i)) for i in range(len(learned.demos))],
        "segmentation_method": seg.settings.get("method", "bparhmm"),
        "chains": [
            {"seed": c.seed, "log_posterior": c.log_posterior, "n_skills": c.n_skills}
            for c in seg.chains
        ],
        "best_chain": int(seg.best_chain),
        "segmenter_settings": learned.settings.get("segmenter"),
        "decisions": learned.decisions,
    } | score_task(learned.demos, seg, learned.frames)
